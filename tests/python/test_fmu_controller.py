"""The controller FMU (target/fmu/PendubotADRC.fmu) as FMI tools see it: FMPy
validation, bit-exact replay of `pendubot run`, a closed
loop with a Python plant, simulate_fmu, FMU states and illegal sequences."""

import csv
import json
import math
import subprocess

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmu_support import Logged, bits, built_fmu, closed_loop, fmu_path, metrics, slave, started, unpacked



@pytest.fixture(scope="session")
def fmu():
    return built_fmu("PendubotADRC")


@pytest.fixture(scope="session")
def unzipped(fmu):
    yield from unpacked(fmu)


@pytest.fixture(scope="session")
def trace(paper_run):
    out, _ = paper_run
    return read_trace(out / "trace.csv")


def test_validate_fmu_reports_nothing(fmu):
    assert validate_fmu(str(fmu)) == []


def read_trace(path):
    """The header and the rows (as floats) of a trace.csv."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        return header, [[float(v) for v in row] for row in reader]


def replay_mismatches(fmu, unzipped, name, header, rows, integers=None, reals=None):
    """The number of samples at which the FMU (at its start values but the Integer
    parameters `integers` and the Real parameters `reals`), given the trace's angles,
    gives another τ1 than the trace's, bit for bit."""
    i1, i2, itau = header.index("theta1"), header.index("theta2"), header.index("tau1")
    s, vrs = started(fmu, name, unzipdir=unzipped, integers=integers, reals=reals)
    inputs, tau1 = [vrs["theta1"], vrs["theta2"]], [vrs["tau1"]]
    mismatches = 0
    for k, r in enumerate(rows):
        s.setReal(inputs, [r[i1], r[i2]])
        (tau,) = s.getReal(tau1)
        mismatches += bits(tau) != bits(r[itau])
        s.doStep(k * 0.001, 0.001)
    s.terminate()
    s.freeInstance()
    return mismatches


def test_replay_of_the_trace_gives_every_torque_to_the_bit(fmu, unzipped, trace):
    header, rows = trace
    assert len(rows) == 50_000
    assert replay_mismatches(fmu, unzipped, "replay", header, rows) == 0


def test_the_preview_variant_replays_pendubot_run_to_the_bit(fmu, unzipped, pendubot_bin, tmp_path):
    """`variant` = 1 is `[controller] variant = "preview"` of `pendubot run`: FMPy
    replaying that run's angles gets every torque to the bit, through the probe,
    the building of the tracker for b̂ and the takeover."""
    config = tmp_path / "preview.toml"
    config.write_text('[controller]\nvariant = "preview"\n')
    out = tmp_path / "run"
    subprocess.run(
        [str(pendubot_bin), "run", "--config", str(config), "--out", str(out), "--no-plots"],
        check=True,
        capture_output=True,
        stdin=subprocess.DEVNULL,
    )
    header, rows = read_trace(out / "trace.csv")
    assert len(rows) == 50_000
    assert replay_mismatches(fmu, unzipped, "preview", header, rows, integers={"variant": 1}) == 0
    # The paper's controller gives other torques for the same angles.
    assert replay_mismatches(fmu, unzipped, "paper", header, rows[:5000]) > 0


def test_the_replanning_variant_replays_pendubot_run_to_the_bit(fmu, unzipped, pendubot_bin, tmp_path):
    """`variant` = 2 with `torque_limit` = 5.5 is `[controller] variant =
    "replanning"` of `pendubot run`: on a plant with 0.0152 N·m of joint-2 Coulomb
    friction, FMPy replaying that run's angles gets every torque to the bit, through
    the probe, the schedule's plan through stick and slip and the replans."""
    config = tmp_path / "replanning.toml"
    config.write_text(
        '[plant.friction]\ncoulomb = [0.0, 0.0152]\ncoulomb_velocity = 0.01\n'
        '[controller]\nvariant = "replanning"\ntorque_limit = 5.5\n'
    )
    out = tmp_path / "run"
    done = subprocess.run(
        [str(pendubot_bin), "run", "--config", str(config), "--out", str(out), "--no-plots"],
        check=True,
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    assert "Coulomb (plan through stick and slip, replans)" in done.stdout
    header, rows = read_trace(out / "trace.csv")
    assert len(rows) == 50_000
    replanning = {"integers": {"variant": 2}, "reals": {"torque_limit": 5.5}}
    assert replay_mismatches(fmu, unzipped, "replanning", header, rows, **replanning) == 0


def test_pendubot_run_with_the_fmu_writes_the_same_trace(fmu, pendubot_bin, paper_run, tmp_path):
    out, printed = paper_run
    done = subprocess.run(
        [str(pendubot_bin), "run", "--controller", "fmu", "--fmu", str(fmu), "--out", str(tmp_path), "--json"],
        check=True,
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    assert (tmp_path / "trace.csv").read_bytes() == (out / "trace.csv").read_bytes()
    via_fmu = json.loads(done.stdout)
    assert {k: v for k, v in via_fmu.items() if k != "wall_time_s"} == {
        k: v for k, v in printed.items() if k != "wall_time_s"
    }


def test_a_python_plant_in_closed_loop_agrees_with_pendubot_run(fmu, paper_run):
    _, expected = paper_run
    rows, _ = closed_loop(fmu)
    got = metrics(rows)
    assert got["steps"] == expected["steps"] == 50_000
    for key in ("max_abs_tracking_error", "max_abs_tracking_error_before_disturbance",
                "rms_tracking_error", "max_abs_torque"):
        assert abs(got[key] - expected[key]) <= 1e-6, key
    for key in ("theta1_range", "theta2_range"):
        assert all(abs(a - b) <= 1e-6 for a, b in zip(got[key], expected[key])), key


def test_simulate_fmu_with_inputs_from_a_file_runs_to_the_end(fmu, trace, tmp_path):
    header, rows = trace
    i1, i2 = header.index("theta1"), header.index("theta2")
    inputs = tmp_path / "inputs.csv"
    with open(inputs, "w") as f:
        f.write('"time","theta1","theta2"\n')
        for r in rows:
            f.write(f"{r[0]!r},{r[i1]!r},{r[i2]!r}\n")
    from fmpy.util import read_csv

    signals = read_csv(str(inputs))
    # FMPy's default output interval: the default experiment's 1 ms doubled until
    # there are at most 1000 points (64 ms, i.e. 64 controller samples per step);
    # the last step is shortened to reach the stop time (16 samples).
    result = simulate_fmu(str(fmu), input=signals, stop_time=50.0)
    assert math.isclose(result["time"][-1], 50.0)
    assert np.allclose(np.diff(result["time"][:-1]), 0.064)
    assert np.all(np.isfinite(result["tau1"]))
    # With a 1 ms output interval, every communication point is one sample.
    fine = simulate_fmu(str(fmu), input=signals, stop_time=5.0, output_interval=0.001)
    assert len(fine) == 5001 and np.all(np.isfinite(fine["tau1"]))
    # At t = 0 the outputs belong to the first sample of the trace.
    assert bits(float(result["tau1"][0])) == bits(rows[0][header.index("tau1")])


def test_simulate_fmu_with_the_default_experiment_runs_to_the_end(fmu):
    result = simulate_fmu(str(fmu))
    assert result["time"][0] == 0.0 and math.isclose(result["time"][-1], 50.0)
    # At rest upright on a reference that moves, the controller acts.
    assert np.all(np.isfinite(result["tau1"]))
    assert np.max(np.abs(result["flat_reference"])) > 0.1


def test_simulate_fmu_start_values_and_output_interval_reach_the_fmu(fmu, unzipped):
    free = simulate_fmu(str(fmu), stop_time=30.0, output_interval=0.008)
    assert np.allclose(np.diff(free["time"]), 0.008)
    assert np.max(np.abs(free["tau1"])) > 0.5  # open loop: the torque grows
    limited = simulate_fmu(str(fmu), stop_time=30.0, output_interval=0.008,
                           start_values={"torque_limit": 0.5, "external_reference": False})
    assert np.max(np.abs(limited["tau1"])) == 0.5
    # From the unpacked folder: FMPy removes a folder it unpacked itself only when
    # the simulation returns, and this one raises.
    with pytest.raises(FMICallException):
        simulate_fmu(unzipped, stop_time=1.0, output_interval=0.0015)  # not a multiple of 1 ms


def _replay(s, vrs, rows, ks):
    out = []
    for k in ks:
        s.setReal([vrs["theta1"], vrs["theta2"]], [rows[k][1], rows[k][2]])
        out.append([bits(v) for v in s.getReal([vrs[n] for n in (
            "tau1", "flat_output", "flat_reference", "tracking_error", "disturbance_estimate")])])
        s.doStep(k * 0.001, 0.001)
    return out


def test_a_serialized_state_round_trip_continues_to_the_bit(fmu, unzipped, trace):
    _, rows = trace
    s, vrs = started(fmu, "state", unzipdir=unzipped)
    _replay(s, vrs, rows, range(0, 3000))
    state = s.getFMUstate()
    blob = s.serializeFMUstate(state)
    s.freeFMUstate(state)
    straight = _replay(s, vrs, rows, range(3000, 5000))
    restored = s.deSerializeFMUstate(blob)
    s.setFMUstate(restored)
    s.freeFMUstate(restored)
    again = _replay(s, vrs, rows, range(3000, 5000))
    assert again == straight
    s.terminate()
    s.freeInstance()


def test_a_garbage_or_truncated_blob_is_refused(fmu, unzipped):
    log = Logged()
    s, _ = started(fmu, "garbage", log=log, unzipdir=unzipped)
    state = s.getFMUstate()
    blob = s.serializeFMUstate(state)
    s.freeFMUstate(state)
    with pytest.raises(FMICallException):
        s.deSerializeFMUstate(b"\x00garbage" * 10)
    assert "serialized FMU state" in log.last()
    s.reset()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    with pytest.raises(FMICallException):
        s.deSerializeFMUstate(bytes(blob[:-3]))
    assert "truncated" in log.last()
    s.freeInstance()


def _expect_error(log, call, *words):
    with pytest.raises(FMICallException) as e:
        call()
    assert e.value.status == 3  # fmi2Error
    for w in words:
        assert w in log.last(), (w, log.last())


def test_illegal_sequences_give_fmi2error_with_a_reason(fmu, unzipped):
    # doStep before initialisation.
    log = Logged()
    s, _, _ = slave(fmu, "early", unzipdir=unzipped)
    s.instantiate(callbacks=log.callbacks)
    _expect_error(log, lambda: s.doStep(0.0, 0.001), "fmi2DoStep", "illegal call sequence")
    # After an error only Get, Reset and Free (and FMU states) are allowed.
    _expect_error(log, lambda: s.setupExperiment(startTime=0.0), "fmi2SetupExperiment", "illegal call sequence")
    s.reset()
    s.freeInstance()

    # setupExperiment after initialisation.
    log = Logged()
    s, vrs = started(fmu, "late", log=log, unzipdir=unzipped)
    _expect_error(log, lambda: s.setupExperiment(startTime=0.0), "fmi2SetupExperiment", "illegal call sequence")
    s.freeInstance()

    # A step that is not a multiple of the sample period.
    log = Logged()
    s, vrs = started(fmu, "step", log=log, unzipdir=unzipped)
    _expect_error(log, lambda: s.doStep(0.0, 0.0015), "integer multiple")
    s.freeInstance()

    # A wrong currentCommunicationPoint.
    log = Logged()
    s, vrs = started(fmu, "time", log=log, unzipdir=unzipped)
    s.doStep(0.0, 0.001)
    _expect_error(log, lambda: s.doStep(0.5, 0.001), "currentCommunicationPoint")
    # ... and then every call but Get, Reset, Free is illegal.
    assert len(s.getReal([vrs["disturbance_estimate"]])) == 1
    _expect_error(log, lambda: s.setReal([vrs["theta1"]], [1.0]), "fmi2SetReal", "illegal call sequence")
    _expect_error(log, lambda: s.doStep(0.001, 0.001), "fmi2DoStep", "illegal call sequence")
    s.reset()
    s.setupExperiment(startTime=0.0)
    s.freeInstance()

    # NaN inputs: refused at doStep, the state does not advance.
    log = Logged()
    s, vrs = started(fmu, "nan", log=log, unzipdir=unzipped)
    s.setReal([vrs["theta1"]], [float("nan")])
    _expect_error(log, lambda: s.doStep(0.0, 0.001), "theta1", "not finite")
    s.freeInstance()

    # A wrong GUID: fmi2Instantiate gives NULL.
    log = Logged()
    s, _, _ = slave(fmu, "guid", guid="{00000000-0000-0000-0000-000000000000}", unzipdir=unzipped)
    with pytest.raises(Exception, match="Failed to instantiate"):
        s.instantiate(callbacks=log.callbacks)
    assert "wrong GUID" in log.last()


def test_an_invalid_parameter_is_refused_naming_it(fmu, unzipped):
    log = Logged()
    s, _, _ = slave(fmu, "param", unzipdir=unzipped)
    md_vrs = {v.name: v.valueReference for v in slave(fmu, "x", unzipdir=unzipped)[1].modelVariables}
    s.instantiate(callbacks=log.callbacks)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([md_vrs["omega_o"]], [-1.0])
    _expect_error(log, s.exitInitializationMode, "`omega_o`")
    s.freeInstance()
