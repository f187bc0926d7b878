"""Helpers of the FMU tests: where the FMUs are, an FMPy logger that keeps the
messages, and the paper's Pendubot (model (1), RK4) written in Python."""

import atexit
import math
import os
import shutil
import struct
import time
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
from fmpy.fmi1 import calloc, free
from fmpy.logging import addLoggerProxy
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


class Logged:
    """FMI callbacks whose logger keeps (status, category, message)."""

    def __init__(self):
        self.messages = []

        def log(env, instance, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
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
