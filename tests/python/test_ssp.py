"""PendubotLoop.ssp (docs/SSP.md): the closed loop of the paper's experiment as an
SSP 1.0 system of the three packaged FMUs (the controller, the plant and the
pushes on link 2), as `cargo run -p fmu-package --release` writes it to
target/fmu/. The archive is checked against the FMUs beside it and the SSP 1.0
XSD, and run for its 50 s in two masters written independently of this
repository:

- FMPy's `fmpy.ssp.simulate_ssp`;
- libcosim's `CosimExecution.from_ssp_file` (PyPI libcosimpy), whose fixed-step
  algorithm is the SSD's `com.opensimulationplatform` annotation.

Both are Jacobi masters. Each run must equal, to the bit, a Jacobi reference run
with FMPy's FMU2Slave in that master's order, time arithmetic and initial values
(importer_runs.py), and that reference must track the paper's experiment as
`pendubot run` does (the lockstep's trace.csv; test_importers.py's bounds).
"""

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from fmu_support import (
    STEPS,
    TRACKING_ERROR,
    assert_tracks_like_the_lockstep,
    built_fmu,
    built_ssp,
    error_maxima,
    read_trace,
    started,
)
from importer_runs import CONTROLLER_OUT, OSP, SSC, SSD, TS, default_experiment, push

MODELS = {"controller": "PendubotADRC", "plant": "PendubotPlant", "pushes": "PendubotPushes"}
CONNECTIONS = [
    ("plant", "theta1", "controller", "theta1"),
    ("plant", "theta2", "controller", "theta2"),
    ("controller", "tau1", "plant", "tau1"),
    ("pushes", "tau2_disturbance", "plant", "tau2_disturbance"),
]
SSD_XSD = Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"
# FMPy's simulate_ssp steps while its sum t += 0.001 is below 50: 50 001 times.
FMPY_STEPS = STEPS + 1


def ssd_text() -> bytes:
    with zipfile.ZipFile(built_ssp()) as z:
        return z.read("SystemStructure.ssd")


# --- the archive --------------------------------------------------------------

def test_the_archive_holds_the_ssd_and_the_three_fmus_packaged_beside_it():
    with zipfile.ZipFile(built_ssp()) as z:
        assert sorted(z.namelist()) == ["SystemStructure.ssd"] + [f"resources/{m}.fmu" for m in sorted(MODELS.values())]
        for model in MODELS.values():
            assert z.read(f"resources/{model}.fmu") == built_fmu(model).read_bytes(), model


def test_the_ssd_is_valid_ssp_1_0(tmp_path):
    import shutil
    import subprocess

    from fmpy.ssp.ssd import read_ssd

    root = ET.fromstring(ssd_text())
    assert root.tag == f"{SSD}SystemStructureDescription" and root.get("version") == "1.0"
    assert root.get("name") == "PendubotLoop"
    # FMPy validates against its copy of the SSP 1.0 XSD (lxml), and so does xmllint.
    ssd = read_ssd(str(built_ssp()), validate=True)
    assert [e.name for e in ssd.system.elements] == list(MODELS)
    if shutil.which("xmllint") is None:
        pytest.fail("xmllint is missing: scripts/setup.sh installs Debian's libxml2-utils")

    def xmllint(xml: bytes):
        path = tmp_path / "SystemStructure.ssd"
        path.write_bytes(xml)
        return subprocess.run(["xmllint", "--noout", "--schema", str(SSD_XSD), str(path)],
                              capture_output=True, text=True, stdin=subprocess.DEVNULL)

    done = xmllint(ssd_text())
    assert done.returncode == 0 and done.stderr.strip().endswith("validates"), done.stderr
    # and the XSD is strict enough to refuse a connection without its end connector
    broken = ssd_text().replace(b' endConnector="tau1"', b"", 1)
    assert broken != ssd_text()
    done = xmllint(broken)
    assert done.returncode != 0 and "endConnector" in done.stderr, done.stderr


def test_the_connections_close_the_loop_between_the_fmus_variables():
    root = ET.fromstring(ssd_text())
    system = root.find(f"{SSD}System")
    components = {c.get("name"): c for c in system.find(f"{SSD}Elements")}
    assert list(components) == list(MODELS)
    for name, model in MODELS.items():
        component = components[name]
        assert component.get("source") == f"resources/{model}.fmu"
        assert component.get("type") == "application/x-fmu-sharedlibrary"
        variables = {v.name: v for v in fmpy.read_model_description(str(built_fmu(model))).modelVariables}
        for connector in component.find(f"{SSD}Connectors"):
            v = variables[connector.get("name")]
            assert connector.get("kind") == v.causality, (name, v.name)
            assert [child.tag for child in connector] == [f"{SSC}{v.type}"], (name, v.name)
    connections = [tuple(c.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector"))
                   for c in system.find(f"{SSD}Connections")]
    assert connections == CONNECTIONS
    # Every input connector is driven, and only those are listed: FMPy 0.3.32
    # connects a listed input that no connection ends at to the source of the
    # input listed before it (the pushes' `scale` would get their own output).
    inputs = {(name, c.get("name")) for name, comp in components.items()
              for c in comp.find(f"{SSD}Connectors") if c.get("kind") == "input"}
    assert inputs == {(e, c) for _, _, e, c in CONNECTIONS}


def test_the_default_experiment_is_the_papers_50_s_with_libcosims_1_ms_fixed_step():
    root = ET.fromstring(ssd_text())
    experiment = root.find(f"{SSD}DefaultExperiment")
    annotation = experiment.find(f"{SSD}Annotations/{SSC}Annotation")
    assert annotation.get("type") == "com.opensimulationplatform"
    assert [a.tag for a in annotation.find(f"{OSP}Algorithm")] == [f"{OSP}FixedStepAlgorithm"]
    assert default_experiment(built_ssp()) == (0.0, 50.0, TS)


# --- the runs ------------------------------------------------------------------

def ssp_args():
    return ["--ssp", built_ssp()]


def pushes_args():
    return ["--pushes", built_fmu("PendubotPushes")]


@pytest.fixture(scope="module")
def trace(lockstep):
    return read_trace(lockstep)


def test_the_pushes_fmu_outputs_push_k_ts_after_k_steps_in_both_masters(runs):
    """So that the pushes FMU is the same as importer_runs.py's push(k * TS) set on
    the plant before step k: its output after step k is push((k + 1) * TS)."""
    for master, steps in [("ssp-fmpy", FMPY_STEPS), ("ssp-libcosim", STEPS)]:
        expected = np.array([push((k + 1) * TS) for k in range(steps)])
        assert runs(master, *ssp_args())["pushes"].tobytes() == expected.tobytes(), master
    assert np.count_nonzero(expected) == 400  # two pulses of 0.2 s


# --- FMPy: fmpy.ssp.simulate_ssp

def test_fmpy_runs_the_ssp_for_50_s_at_1_ms(runs):
    result = runs("ssp-fmpy", *ssp_args())
    rows, times, inputs = result["rows"], result["times"], result["inputs"]
    assert rows.shape == (FMPY_STEPS, 9) and np.all(np.isfinite(rows))
    # t_k is FMPy's sum t += 0.001: the last step starts just below 50 s.
    assert times[0] == 0.0 and times[-1] < 50.0 and float(result["end_time"]) > 50.0
    assert abs(times[-1] - 50.0) < 1e-9
    # Its input connectors hold the outputs they are connected to.
    connected = np.column_stack([rows[:, 0], rows[:, 1], rows[:, 4], result["pushes"]])
    assert inputs.tobytes() == connected.tobytes()


def test_fmpy_is_a_jacobi_master_in_its_order_to_the_bit(runs):
    got = runs("ssp-fmpy", *ssp_args())
    reference = runs("jacobi-ssp-fmpy", *pushes_args())
    for name in ("rows", "pushes", "times", "end_time"):
        assert got[name].dtype == reference[name].dtype == np.float64, name
        assert got[name].shape == reference[name].shape, name
        assert got[name].tobytes() == reference[name].tobytes(), name


def test_fmpys_first_step_gives_the_controller_zero_angles(runs, trace):
    """simulate_ssp passes nothing in initialisation mode: every connector starts
    at 0.0, so the controller's first step has theta = (0, 0) instead of the
    plant's (pi/2, 0). Its first row is a fresh controller's answer to that."""
    rows = runs("ssp-fmpy", *ssp_args())["rows"]
    controller, vrs = started(built_fmu("PendubotADRC"), "zero-angles")
    try:
        controller.setReal([vrs["theta1"], vrs["theta2"]], [0.0, 0.0])
        controller.doStep(0.0, TS)
        first = controller.getReal([vrs[n] for n in CONTROLLER_OUT])
    finally:
        controller.terminate()
        controller.freeInstance()
    assert np.array(first).tobytes() == rows[0, 4:].tobytes()
    assert abs(rows[0, TRACKING_ERROR]) > 1.0  # not a tracking error of the loop
    # The same order on the same grid, with the values passed in initialisation
    # mode as libcosim passes them, tracks as the lockstep from the first step.
    exchanged = runs("jacobi-ssp-fmpy", *pushes_args(), "--initial", "exchange")["rows"]
    assert exchanged.tobytes() != rows.tobytes()
    assert_tracks_like_the_lockstep(exchanged, trace)


def test_fmpys_run_tracks_like_pendubot_run_once_its_first_step_is_over(runs, trace):
    """The first step's torque (computed from theta = (0, 0), about -1157 N.m, that
    the plant applies over [1 ms, 2 ms)) kicks link 2 by up to 0.2 rad; the loop
    brings it back: from 3 s on, the plant's state is within the bounds of
    test_importers.py's Jacobi runs. The paper's metrics, max |tracking error|
    overall and before the first push, are within them over every step but the
    first (docs/SSP.md has the numbers)."""
    rows = runs("ssp-fmpy", *ssp_args())["rows"]
    assert_tracks_like_the_lockstep(rows, trace, after=3.0)
    t = trace[2:, 0]
    got = error_maxima(rows[1:STEPS - 1, TRACKING_ERROR], t)
    expected = error_maxima(trace[2:, 8], t)
    assert np.allclose(got, expected, rtol=0, atol=1e-4), (got, expected)


# --- libcosim: CosimExecution.from_ssp_file

def test_libcosim_runs_the_ssp_for_50_s_at_the_annotations_step(runs):
    result = runs("ssp-libcosim", *ssp_args())
    assert result["rows"].shape == (STEPS, 9) and np.all(np.isfinite(result["rows"]))
    # 50 000 steps of the annotation's baseStepSize, in integer nanoseconds
    assert float(result["end_time"]) == 50.0


def test_libcosim_is_the_same_jacobi_master_as_with_its_own_connections_to_the_bit(runs):
    """From the SSP libcosim runs the loop as test_importers.py's libcosim run, with
    the slaves and connections made by its API and the pushes set by a
    manipulator: equal to the bit to the Jacobi reference on libcosim's grid, with
    push(k * TS) or with the pushes FMU as a third FMU."""
    got = runs("ssp-libcosim", *ssp_args())
    reference = runs("jacobi-libcosim")
    with_pushes = runs("jacobi-libcosim", *pushes_args())
    assert got["rows"].tobytes() == reference["rows"].tobytes()
    assert with_pushes["rows"].tobytes() == reference["rows"].tobytes()
    assert got["pushes"].tobytes() == with_pushes["pushes"].tobytes()
    assert float(got["end_time"]) == float(reference["end_time"]) == 50.0


def test_libcosims_run_tracks_like_pendubot_run(runs, trace):
    assert_tracks_like_the_lockstep(runs("ssp-libcosim", *ssp_args())["rows"], trace)
