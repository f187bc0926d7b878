"""Two FMUs in lockstep with FMPy: the controller PendubotADRC.fmu and the plant
PendubotPlant.fmu run the paper's experiment at 1 ms, in the order of the
controller FMU's documented semantics, and write the same trace.csv and
metrics.json as `pendubot run`.

    cargo run -p fmu-package --release          # builds target/fmu/*.fmu
    .venv/bin/python examples/cosim_fmpy.py --out out/cosim

Each sample k (t_k = k * 1 ms): read the plant's angles, set them on the
controller, get the controller's torque tau_k, set it (and the push on link 2) on
the plant, then step both FMUs from t_k by 1 ms.
"""

import argparse
import json
import math
import os
import shutil
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

TS = 0.001  # the controller's sample period [s]
PUSHES = [(22.0, 0.2, 0.05), (30.0, 0.2, -0.05)]  # (start s, length s, torque N.m) on joint 2
COLUMNS = ["t", "theta1", "theta2", "omega1", "omega2", "tau1",
           "flat_output", "flat_reference", "tracking_error", "disturbance_estimate", "applied"]


def start(path, name):
    """Instantiates and initialises the FMU at `path`; returns it and its value references."""
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def push(t):
    """The disturbance torque on joint 2 at t (summed as the plant crate does)."""
    return sum((torque for begin, length, torque in PUSHES if begin <= t < begin + length), -0.0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    fmus = Path(os.environ.get("CARGO_TARGET_DIR", "target")) / "fmu"  # where fmu-package puts them
    parser.add_argument("--controller", default=str(fmus / "PendubotADRC.fmu"))
    parser.add_argument("--plant", default=str(fmus / "PendubotPlant.fmu"))
    parser.add_argument("--out", default="out/cosim")
    parser.add_argument("--duration", type=float, default=50.0)
    args = parser.parse_args()

    controller, c = start(args.controller, "controller")
    plant, p = start(args.plant, "plant")
    plant_out = [p["theta1"], p["theta2"], p["omega1"], p["omega2"]]
    controller_out = [c["tau1"], c["flat_output"], c["flat_reference"], c["tracking_error"],
                      c["disturbance_estimate"]]

    rows = []
    began = time.perf_counter()
    for k in range(round(args.duration / TS)):
        t = k * TS
        theta1, theta2, omega1, omega2 = plant.getReal(plant_out)       # the plant at t_k
        controller.setReal([c["theta1"], c["theta2"]], [theta1, theta2])
        tau1, *signals = controller.getReal(controller_out)             # tau_k
        plant.setReal([p["tau1"], p["tau2_disturbance"]], [tau1, push(t)])
        controller.doStep(t, TS)                                        # observers advance with tau_k
        plant.doStep(t, TS)                                             # model (1) over [t_k, t_k+1)
        rows.append([t, theta1, theta2, omega1, omega2, tau1, *signals])
    wall_time = time.perf_counter() - began
    for fmu in (controller, plant):
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(fmu.unzipDirectory, ignore_errors=True)  # what extract() unpacked

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "trace.csv", "w") as f:
        f.write(",".join(COLUMNS) + "\n")
        for row in rows:
            # repr: reads back to the same bits; `applied` is 1: lockstep applies every torque.
            f.write(",".join(repr(v) for v in row) + ",1\n")
    e = [r[8] for r in rows]
    metrics = {
        "max_abs_tracking_error": max(abs(v) for v in e),
        "max_abs_tracking_error_before_disturbance": max(abs(r[8]) for r in rows if r[0] < PUSHES[0][0]),
        "rms_tracking_error": math.sqrt(sum(v * v for v in e) / len(e)),
        "max_abs_torque": max(abs(r[5]) for r in rows),
        "theta1_range": [min(r[1] for r in rows), max(r[1] for r in rows)],
        "theta2_range": [min(r[2] for r in rows), max(r[2] for r in rows)],
        "steps": len(rows),
        "wall_time_s": wall_time,
    }
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    print(json.dumps(metrics, indent=2))


if __name__ == "__main__":
    main()
