"""Helpers of the FMU tests: where the FMUs are, an FMPy logger that keeps the
messages, the paper's Pendubot (model (1), RK4) written in Python, and the runs of
importer_runs.py with the lockstep they are measured against."""

import atexit
import itertools
import math
import os
import shutil
import struct
import subprocess
import sys
import time
import weakref
from ctypes import byref
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi1 import calloc, free, printLogMessage
from fmpy.logging import addLoggerProxy
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
TS = 0.001

# The folders `slave` unpacked an FMU into itself (no `unzipdir` given): FMPy's
# `extract` makes a temporary folder that nothing removes, so they are removed
# when the test process ends.
_unpacked_by_slave: list[str] = []
atexit.register(lambda: [shutil.rmtree(d, ignore_errors=True) for d in _unpacked_by_slave])


def target_dir() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))


def fmu_path(name: str) -> Path:
    """target/fmu/<name>.fmu, built by `cargo run -p fmu-package --release`."""
    return target_dir() / "fmu" / f"{name}.fmu"


def built_fmu(name: str) -> Path:
    """fmu_path(name); fails the test with how to build it when it is missing."""
    path = fmu_path(name)
    if not path.exists():
        pytest.fail(f"{path} is missing: build it with `cargo run -p fmu-package --release`")
    return path


def unpacked(path: Path):
    """For a fixture (`yield from`): the FMU unpacked into a temporary folder,
    removed afterwards."""
    d = extract(str(path))
    yield d
    shutil.rmtree(d, ignore_errors=True)


def bits(x: float) -> bytes:
    """The IEEE 754 bytes of x, to compare floats to the bit."""
    return struct.pack("<d", x)


# FMPy's native logger proxy (fmpy/logging, addLoggerProxy) keeps one pointer for
# the whole process, to the Python logger of the latest addLoggerProxy call, and every
# proxied callbacks struct (FMPy's default ones too) calls through it: a logger that
# is freed leaves it dangling, and the next message of any FMU jumps into a freed
# libffi closure (a segfault in fmi2DoStep). So every Logged proxies the one logger
# below, which lives as long as the process, and tells the instances apart by their
# componentEnvironment; NULL (FMPy's default callbacks) goes to FMPy's printLogMessage.
_logged: "weakref.WeakValueDictionary[int, Logged]" = weakref.WeakValueDictionary()
_environments = itertools.count(1)


def _dispatch(env, instance, status, category, message):
    target = _logged.get(env) if env else None
    if target is None:
        printLogMessage(env, instance, status, category, message)
    else:
        target.messages.append((status, category.decode(), message.decode()))


_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)


class Logged:
    """FMI callbacks whose logger keeps (status, category, message)."""

    def __init__(self):
        self.messages = []
        self.environment = next(_environments)
        _logged[self.environment] = self
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = _DISPATCH
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks.componentEnvironment = self.environment
        # FMPy's native proxy formats the variadic message before Python sees it.
        addLoggerProxy(byref(self.callbacks))

    def last(self) -> str:
        return self.messages[-1][2] if self.messages else ""


def slave(path: Path, name: str = "instance", guid: str | None = None, unzipdir=None):
    """An FMU2Slave of the FMU at `path` (not yet instantiated), its model
    description, and a value-reference lookup by name."""
    md = read_model_description(str(path))
    if unzipdir is None:
        unzipdir = extract(str(path))
        _unpacked_by_slave.append(unzipdir)
    s = FMU2Slave(
        guid=guid or md.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    return s, md, vrs


def started(path: Path, name: str = "instance", log: Logged | None = None, unzipdir=None, integers=None, reals=None):
    """An instance initialised at its start values, but the Integer parameters
    `integers` and the Real parameters `reals` ({name: value})."""
    s, md, vrs = slave(path, name, unzipdir=unzipdir)
    s.instantiate(callbacks=log.callbacks if log else None)
    for variable, value in (integers or {}).items():
        s.setInteger([vrs[variable]], [value])
    for variable, value in (reals or {}).items():
        s.setReal([vrs[variable]], [value])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s, vrs


# --- The Pendubot of the paper: the Python plant of pendubot_plant.py ---------------

from pendubot_plant import disturbance, rk4  # noqa: E402  (model (1), RK4, the pulses)


def closed_loop(path: Path, steps: int = 50_000):
    """The paper's experiment: the Python plant drives the controller FMU through
    FMPy in lockstep (set theta, get tau, step). Returns the rows of trace.csv and
    (seconds in total, seconds inside the FMU's calls)."""
    s, vrs = started(path, "closed-loop")
    inputs = [vrs["theta1"], vrs["theta2"]]
    outputs = [vrs[n] for n in ("tau1", "flat_output", "flat_reference", "tracking_error", "disturbance_estimate")]
    x = [math.pi / 2, 0.0, 0.0, 0.0]
    rows = []
    in_fmu = 0.0
    clock = time.perf_counter
    begin = clock()
    for k in range(steps):
        t = k * TS
        c0 = clock()
        s.setReal(inputs, [x[0], x[1]])
        y = s.getReal(outputs)
        s.doStep(t, TS)
        in_fmu += clock() - c0
        rows.append([t, x[0], x[1], x[2], x[3], *y])
        x = rk4(x, y[0], disturbance(t), TS)
    total = clock() - begin
    s.terminate()
    s.freeInstance()
    return rows, (total, in_fmu)


def metrics(rows, onset=22.0):
    e = [r[8] for r in rows]
    return {
        "max_abs_tracking_error": max(abs(v) for v in e),
        "max_abs_tracking_error_before_disturbance": max(abs(r[8]) for r in rows if r[0] < onset),
        "rms_tracking_error": math.sqrt(sum(v * v for v in e) / len(e)),
        "max_abs_torque": max(abs(r[5]) for r in rows),
        "theta1_range": [min(r[1] for r in rows), max(r[1] for r in rows)],
        "theta2_range": [min(r[2] for r in rows), max(r[2] for r in rows)],
        "steps": len(rows),
    }


# --- The importer runs (tests/python/importer_runs.py), for test_importers.py and
# test_ssp.py: the masters in subprocesses, the lockstep they are measured against.

EXAMPLE = REPO / "examples" / "cosim_fmpy.py"
RUNS = Path(__file__).resolve().parent / "importer_runs.py"
STEPS = 50_000
# The columns of importer_runs.py's rows, and where trace.csv has the same values.
THETA2, TRACKING_ERROR = 1, 7
ONSET = 22.0  # the first push on link 2


def built_ssp() -> Path:
    """target/fmu/PendubotLoop.ssp; fails the test with how to build it when it is missing."""
    path = target_dir() / "fmu" / "PendubotLoop.ssp"
    if not path.exists():
        pytest.fail(f"{path} is missing: build it with `cargo run -p fmu-package --release`")
    return path


def run(args, tmp, **kwargs):
    """Runs `args` with TMPDIR in `tmp`; fails the test with its output if it fails,
    and if it leaves files behind in TMPDIR."""
    scratch = tmp / "tmpdir"
    scratch.mkdir(exist_ok=True)
    done = subprocess.run([str(a) for a in args], capture_output=True, text=True, stdin=subprocess.DEVNULL,
                          env={**os.environ, "TMPDIR": str(scratch)}, **kwargs)
    if done.returncode != 0:
        pytest.fail(f"{args[0]} exited with {done.returncode}:\n{done.stdout}\n{done.stderr}")
    assert list(scratch.iterdir()) == [], f"{args} left files behind in TMPDIR"
    return done


def read_trace(path: Path):
    """trace.csv as an array (the float repr reads back to the same bits)."""
    return np.loadtxt(path, delimiter=",", skiprows=1)


def master_run(master: str, tmp: Path, *args):
    """importer_runs.py's run of `master` (with the packaged controller and plant,
    and `args`): the arrays of its .npz by name."""
    run([sys.executable, RUNS, master, "--controller", built_fmu("PendubotADRC"),
         "--plant", built_fmu("PendubotPlant"), *args, "--out", tmp / "run.npz"], tmp)
    with np.load(tmp / "run.npz") as f:
        return {name: f[name] for name in f.files}


def error_maxima(e, t):
    """max |tracking error| overall and before the first push."""
    return np.max(np.abs(e)), np.max(np.abs(e[t < ONSET]))


def assert_tracks_like_the_lockstep(rows, trace, after: float = 0.0):
    """A Jacobi run (importer_runs.py's rows) against the lockstep's trace.csv (that
    of `pendubot run`): not the same, but tracking as well, from t >= `after`."""
    assert trace.shape == (STEPS, 11)  # the columns of trace.csv, `applied` last
    rows = rows[:STEPS]  # simulate_ssp steps once more, to 50.001 s
    t = trace[1:, 0]
    keep = t >= after
    # The plant's state at t_k+1 against the lockstep's: the extra sample of delay
    # on tau1 makes them differ, and only a little (the two FMUs stay connected).
    dtheta2 = np.abs(rows[:-1, THETA2] - trace[1:, 1 + THETA2])[keep]
    assert np.count_nonzero(dtheta2) > len(dtheta2) // 2
    assert np.max(dtheta2) < 1e-3, np.max(dtheta2)
    # The tracking error: one sample (1 ms) of extra delay costs little phase at
    # omega_c = 6.3 rad/s; README.md measured 0.076641 / 0.223027 rad against the
    # lockstep's 0.076634 / 0.223018, so 1e-4 rad holds with ten times the margin,
    # while a lost connection or a step of delay more would break the bound.
    got = error_maxima(rows[:-1, TRACKING_ERROR][keep], t[keep])
    expected = error_maxima(trace[1:, 8][keep], t[keep])
    assert np.allclose(got, expected, rtol=0, atol=1e-4), (got, expected)
    assert got[0] < 0.25 and got[1] < 0.08
