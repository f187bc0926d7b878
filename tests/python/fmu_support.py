"""Helpers of the FMU tests: where the FMUs are, an FMPy logger that keeps the
messages, and the paper's Pendubot (model (1), RK4) written in Python."""

import math
import os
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

REPO = Path(__file__).resolve().parents[2]
TS = 0.001


def target_dir() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))


def fmu_path(name: str) -> Path:
    """target/fmu/<name>.fmu, built by `cargo run -p fmu-package --release`."""
    return target_dir() / "fmu" / f"{name}.fmu"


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
    unzipdir = unzipdir or extract(str(path))
    s = FMU2Slave(
        guid=guid or md.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    return s, md, vrs


def started(path: Path, name: str = "instance", log: Logged | None = None, unzipdir=None):
    s, md, vrs = slave(path, name, unzipdir=unzipdir)
    s.instantiate(callbacks=log.callbacks if log else None)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s, vrs


# --- The Pendubot of the paper, as the plant crate integrates it ------------------

L1, L2 = 0.33, 0.55
M1, M2 = 1.64, 0.141
LC1, LC2 = L1 / 2.0, L2 / 2.0
I1, I2 = 0.0481, 0.0036
G = 9.81
B1 = M1 * LC1 * LC1 + M2 * L1 * L1 + I1
B2 = M2 * LC2 * LC2 + I2
B3 = M2 * L1 * LC2
B4 = M1 * LC1 + M2 * L1
B5 = M2 * LC2
SUBSTEPS = 4
PULSES = [(22.0, 0.2, 0.05), (30.0, 0.2, -0.05)]


def derivative(x, tau1, tau2):
    """Model (1) with the Coriolis matrix of ERRATA.md, no friction."""
    t1, t2, w1, w2 = x
    s2, c2 = math.sin(t2), math.cos(t2)
    c1 = math.cos(t1)
    c12 = math.cos(t1 + t2)
    m11 = B1 + B2 + 2.0 * B3 * c2
    m12 = B2 + B3 * c2
    m22 = B2
    h = B3 * s2
    cq1 = -h * w2 * w1 - h * (w1 + w2) * w2
    cq2 = h * w1 * w1
    g1 = B4 * G * c1 + B5 * G * c12
    g2 = B5 * G * c12
    r1 = tau1 - cq1 - g1
    r2 = tau2 - cq2 - g2
    det = m11 * m22 - m12 * m12
    return [w1, w2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det]


def rk4(x, tau1, tau2, h, substeps=SUBSTEPS):
    dt = h / substeps
    for _ in range(substeps):
        k1 = derivative(x, tau1, tau2)
        k2 = derivative([x[i] + 0.5 * dt * k1[i] for i in range(4)], tau1, tau2)
        k3 = derivative([x[i] + 0.5 * dt * k2[i] for i in range(4)], tau1, tau2)
        k4 = derivative([x[i] + dt * k3[i] for i in range(4)], tau1, tau2)
        x = [x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(4)]
    return x


def disturbance(t):
    return sum(torque for start, length, torque in PULSES if start <= t < start + length)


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
