"""The plant FMU (target/fmu/PendubotPlant.fmu): validation, energy conservation,
state round trip, refusal of non-finite inputs, and the two-FMU loop of
examples/cosim_fmpy.py against `pendubot run`."""

import csv
import json
import os
import subprocess
import sys

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmu_support import REPO, Logged, bits, built_fmu, fmu_path, slave, unpacked

EXAMPLE = REPO / "examples" / "cosim_fmpy.py"


@pytest.fixture(scope="session")
def plant_fmu():
    return built_fmu("PendubotPlant")


@pytest.fixture(scope="session")
def plant_dir(plant_fmu):
    yield from unpacked(plant_fmu)


def plant(path, unzipdir, log=None, **parameters):
    s, md, vrs = slave(path, "plant", unzipdir=unzipdir)
    s.instantiate(callbacks=log.callbacks if log else None)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    for name, value in parameters.items():
        if isinstance(value, int):
            s.setInteger([vrs[name]], [value])
        else:
            s.setReal([vrs[name]], [value])
    s.exitInitializationMode()
    return s, vrs


def read(path):
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        return header, [[float(v) for v in row] for row in reader]


def test_validate_fmu_reports_nothing_for_the_plant(plant_fmu):
    assert validate_fmu(str(plant_fmu)) == []


def test_the_two_fmu_loop_writes_pendubot_runs_trace_to_the_bit(plant_fmu, paper_run, tmp_path):
    out, printed = paper_run
    scratch = tmp_path / "tmp"  # where FMPy's extract() unpacks the FMUs
    scratch.mkdir()
    subprocess.run(
        [sys.executable, str(EXAMPLE), "--controller", str(fmu_path("PendubotADRC")),
         "--plant", str(plant_fmu), "--out", str(tmp_path)],
        check=True, capture_output=True, text=True, stdin=subprocess.DEVNULL,
        env={**os.environ, "TMPDIR": str(scratch)},
    )
    assert list(scratch.iterdir()) == [], "the example leaves unpacked FMUs behind"
    header, rows = read(tmp_path / "trace.csv")
    expected_header, expected = read(out / "trace.csv")
    assert header == expected_header
    assert len(rows) == len(expected) == 50_000
    for r, e in zip(rows, expected):
        assert [bits(v) for v in r] == [bits(v) for v in e], r[0]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(metrics) == set(printed)
    assert {k: v for k, v in metrics.items() if k != "wall_time_s"} == {
        k: v for k, v in printed.items() if k != "wall_time_s"
    }


def test_without_torque_and_friction_the_energy_is_conserved(plant_fmu, plant_dir):
    s, vrs = plant(plant_fmu, plant_dir, theta1_initial=1.2, theta2_initial=0.4, omega2_initial=0.5)
    (e0,) = s.getReal([vrs["energy"]])
    worst = 0.0
    for k in range(10_000):
        s.doStep(k * 0.001, 0.001)
        (e,) = s.getReal([vrs["energy"]])
        worst = max(worst, abs(e - e0) / abs(e0))
    theta = s.getReal([vrs["theta1"], vrs["theta2"]])
    assert theta != [1.2, 0.4]  # it moved
    assert worst < 1e-9
    s.freeInstance()


def test_the_plant_state_round_trip_is_bit_exact(plant_fmu, plant_dir):
    s, vrs = plant(plant_fmu, plant_dir, theta1_initial=1.0)
    outputs = [vrs[n] for n in ("theta1", "theta2", "omega1", "omega2", "energy")]

    def run(ks):
        got = []
        for k in ks:
            s.setReal([vrs["tau1"], vrs["tau2_disturbance"]], [0.1 * (k % 7), 0.01])
            s.doStep(k * 0.001, 0.001)
            got.append([bits(v) for v in s.getReal(outputs)])
        return got

    run(range(0, 1000))
    blob = s.serializeFMUstate(s.getFMUstate())
    straight = run(range(1000, 2000))
    s.setFMUstate(s.deSerializeFMUstate(blob))
    assert run(range(1000, 2000)) == straight
    s.freeInstance()


@pytest.mark.parametrize("name,value", [("tau1", float("nan")), ("tau2_disturbance", float("inf"))])
def test_the_plant_refuses_non_finite_inputs(plant_fmu, plant_dir, name, value):
    log = Logged()
    s, vrs = plant(plant_fmu, plant_dir, log=log)
    before = s.getReal([vrs["theta1"], vrs["omega1"]])
    s.setReal([vrs[name]], [value])
    with pytest.raises(FMICallException):
        s.doStep(0.0, 0.001)
    assert f"`{name}` is not finite" in log.last()
    assert s.getReal([vrs["theta1"], vrs["omega1"]]) == before
    s.freeInstance()


def test_a_step_past_the_stop_time_is_refused(plant_fmu, plant_dir):
    log = Logged()
    s, _, _ = slave(plant_fmu, "stop", unzipdir=plant_dir)
    s.instantiate(callbacks=log.callbacks)
    s.setupExperiment(startTime=0.0, stopTime=0.002)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.002)
    with pytest.raises(FMICallException):
        s.doStep(0.002, 0.001)
    assert "past the stopTime" in log.last()
    s.freeInstance()


def test_a_state_of_the_other_fmu_is_refused_as_foreign(plant_fmu, plant_dir):
    s, _ = plant(plant_fmu, plant_dir)
    state = s.getFMUstate()
    blob = s.serializeFMUstate(state)
    s.freeFMUstate(state)
    s.freeInstance()
    log = Logged()
    c, _, _ = slave(fmu_path("PendubotADRC"), "controller")
    c.instantiate(callbacks=log.callbacks)
    with pytest.raises(FMICallException):
        c.deSerializeFMUstate(blob)
    assert "belongs to another FMU" in log.last()
    c.freeInstance()
