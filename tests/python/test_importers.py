"""The importer matrix (README.md, "Importer matrix"): both packaged FMUs,
target/fmu/PendubotADRC.fmu and PendubotPlant.fmu, through tools written
independently of this repository, all installed by scripts/setup.sh from the
package registries and run offline:

- xmllint (Debian's libxml2-utils) against FMPy's copy of the FMI 2.0 XSD;
- FMPy's simulate_fmu of the plant (validate_fmu of both FMUs and simulate_fmu of
  the controller are in test_fmu_controller.py and test_fmu_plant.py);
- libcosim (PyPI libcosimpy) and Ecos (PyPI ecospy): the two FMUs connected for
  50 s at 1 ms, each to the bit as the Jacobi master it is (importer_runs.py);
- the Rust `fmi` crate (tests/fmi-crate): the lockstep of examples/cosim_fmpy.py,
  whose trace.csv it writes byte for byte;
- FMU Manipulation Toolbox's `fmutool -check`.
"""

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import simulate_fmu

from fmu_support import REPO, STEPS, assert_tracks_like_the_lockstep, built_fmu, read_trace, run

FMUS = ["PendubotADRC", "PendubotPlant", "PendubotPushes"]


def model_description(name: str) -> bytes:
    with zipfile.ZipFile(built_fmu(name)) as z:
        return z.read("modelDescription.xml")


# The fixtures `lockstep` (examples/cosim_fmpy.py's trace.csv) and `runs` (the runs
# of importer_runs.py, each once) are in conftest.py, shared with test_ssp.py.


# --- xmllint and the FMI 2.0 XSD -------------------------------------------------

FMI2_XSD = Path(fmpy.__file__).parent / "schema" / "fmi2" / "fmi2ModelDescription.xsd"


def xmllint(xml: bytes, tmp: Path):
    if shutil.which("xmllint") is None:
        pytest.fail("xmllint is missing: scripts/setup.sh installs Debian's libxml2-utils")
    assert FMI2_XSD.exists(), f"FMPy no longer ships {FMI2_XSD}"
    path = tmp / "modelDescription.xml"
    path.write_bytes(xml)
    return subprocess.run(["xmllint", "--noout", "--schema", str(FMI2_XSD), str(path)],
                          capture_output=True, text=True, stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("name", FMUS)
def test_xmllint_validates_the_model_description_against_the_fmi2_xsd(name, tmp_path):
    done = xmllint(model_description(name), tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stderr.strip().endswith("modelDescription.xml validates")


def test_xmllint_refuses_a_model_description_the_xsd_does_not_allow(tmp_path):
    xml = model_description("PendubotPlant").decode()
    no_guid = re.sub(r' guid="[^"]*"', "", xml, count=1)
    assert no_guid != xml
    done = xmllint(no_guid.encode(), tmp_path)
    assert done.returncode != 0 and "guid" in done.stderr
    bad_causality = xml.replace('causality="output"', 'causality="outlet"', 1)
    assert bad_causality != xml
    done = xmllint(bad_causality.encode(), tmp_path)
    assert done.returncode != 0 and "outlet" in done.stderr


# --- FMPy: simulate_fmu of the plant ---------------------------------------------

def test_simulate_fmu_runs_the_plant_through_its_default_experiment():
    fmu = str(built_fmu("PendubotPlant"))
    experiment = fmpy.read_model_description(fmu).defaultExperiment
    result = simulate_fmu(fmu)
    assert result["time"][0] == 0.0 and np.isclose(result["time"][-1], float(experiment.stopTime))
    for name in ("theta1", "theta2", "omega1", "omega2", "energy"):
        assert np.all(np.isfinite(result[name])), name


def test_simulate_fmu_start_values_reach_the_plant_and_its_energy_is_conserved():
    start = {"theta1_initial": 1.2, "theta2_initial": 0.4, "omega2_initial": 0.5}
    result = simulate_fmu(str(built_fmu("PendubotPlant")), stop_time=10.0, output_interval=0.001,
                          start_values=start)
    assert len(result) == 10_001
    assert (result["theta1"][0], result["theta2"][0], result["omega2"][0]) == (1.2, 0.4, 0.5)
    assert np.ptp(result["theta2"]) > 0.5  # it swings
    e = result["energy"]
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-9  # no torque, no friction by default


# --- libcosim and Ecos: both FMUs connected, Jacobi masters ---------------------

@pytest.mark.parametrize("master", ["libcosim", "ecos"])
def test_the_master_runs_both_fmus_connected_for_50_s(master, runs):
    result = runs(master)
    rows, end_time = result["rows"], float(result["end_time"])
    assert rows.shape == (STEPS, 9)
    assert np.all(np.isfinite(rows))
    # libcosim counts integer nanoseconds; Ecos sums t += 0.001 (50000 roundings).
    if master == "libcosim":
        assert end_time == 50.0
    else:
        assert abs(end_time - 50.0) < 1e-9


@pytest.mark.parametrize("master", ["libcosim", "ecos"])
def test_the_master_is_a_jacobi_master_to_the_bit(master, runs):
    rows = runs(master)["rows"]
    reference = runs(f"jacobi-{master}")["rows"]
    assert rows.tobytes() == reference.tobytes()


@pytest.mark.parametrize("master", ["libcosim", "ecos"])
def test_the_jacobi_run_is_not_the_lockstep_but_tracks_as_well(master, runs, lockstep):
    assert_tracks_like_the_lockstep(runs(master)["rows"], read_trace(lockstep))


# --- The Rust `fmi` crate: the lockstep of cosim_fmpy.py, to the byte -----------

def test_the_fmi_crate_importer_writes_cosim_fmpys_trace_byte_for_byte(lockstep, tmp_path):
    out = tmp_path / "out"
    # Built here, the first time in about a minute on 2 cores (the feature `importer`
    # brings in the `fmi` crate, which no workspace build has); fresh after that.
    done = run(["cargo", "run", "--release", "--locked", "-q", "-p", "fmi-crate-importer",
                "--features", "importer", "--",
                "--controller", built_fmu("PendubotADRC"), "--plant", built_fmu("PendubotPlant"),
                "--out", out], tmp_path, cwd=REPO, timeout=1800)
    # cargo replays a fresh build's warnings too: the program compiles without any.
    assert "warning" not in done.stderr, done.stderr
    got, expected = (out / "trace.csv").read_bytes(), lockstep.read_bytes()
    assert got.count(b"\n") == STEPS + 1
    assert got == expected


# --- FMU Manipulation Toolbox: fmutool -check ------------------------------------

FMUTOOL = Path(sys.executable).parent / "fmutool"


def fmutool_check(path: Path, tmp: Path):
    return subprocess.run([str(FMUTOOL), "-input", str(path), "-check"], capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, cwd=tmp)


@pytest.mark.parametrize("name", FMUS)
def test_fmutool_check_finds_no_error(name, tmp_path):
    done = fmutool_check(built_fmu(name), tmp_path)
    log = done.stdout + done.stderr
    assert done.returncode == 0, log
    assert "This FMU seems to be compliant with FMI-2.0." in log
    assert "No semantic error against the FMI-2 standard." in log
    assert "ERROR" not in log


def test_fmutool_check_reports_a_semantic_error(tmp_path):
    """An <Outputs> list naming an input: valid XML for the XSD, wrong for FMI 2.0."""
    src = built_fmu("PendubotPlant")
    xml = model_description("PendubotPlant").decode()
    bad = re.sub(r'(<Outputs>\s*<Unknown index=")3(")', r"\g<1>1\g<2>", xml, count=1)  # 1: tau1, an input
    assert bad != xml
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(broken, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = bad.encode() if item.filename == "modelDescription.xml" else zin.read(item.filename)
            zout.writestr(item, data)
    done = fmutool_check(broken, tmp_path)
    assert done.returncode != 0
    assert "'tau1', which is not an output" in done.stdout + done.stderr
