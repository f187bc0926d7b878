"""The two FMUs connected (plant theta1, theta2 -> controller; controller tau1 ->
plant tau1; the pushes of examples/cosim_fmpy.py on the plant's tau2_disturbance)
and run by other co-simulation masters, for tests/python/test_importers.py:

    libcosim         libcosim's fixed-step master (PyPI libcosimpy), 1 ms
    ecos             Ecos's fixed-step master (PyPI ecospy), 1 ms
    jacobi-libcosim  FMPy as a Jacobi master, on libcosim's time grid
    jacobi-ecos      FMPy as a Jacobi master, on Ecos's time grid

    .venv/bin/python tests/python/importer_runs.py libcosim --out run.npz

Each writes an .npz: `rows`, one row per step k = 0 .. n-1, as the master sees the
variables once the step from t_k to t_k+1 is done: the plant's theta1 theta2 omega1
omega2 (its state at t_k+1) and the controller's tau1 flat_output flat_reference
tracking_error disturbance_estimate; and `end_time`, the master's time at the end.

Both masters are Jacobi masters: they step every FMU from the inputs set before the
step, then pass the outputs read after it along the connections. So the plant
integrates [t_k, t_k+1) with the tau1 the controller returned at the end of its
previous step, before theta(t_k) was set (one sample of extra delay on tau1), while
examples/cosim_fmpy.py and `pendubot run` are Gauss-Seidel (README.md, "Jacobi
master"). The two masters differ only in details that the Jacobi references here
repeat:
  - libcosim counts time in integer nanoseconds and passes t_k = k * 1e6 / 1e9 and
    h = t_k+1 - t_k to fmi2DoStep (which is not always 0.001 to the bit), and its
    observer reads the outputs right after each step;
  - Ecos sums t += 0.001 and passes h = 0.001, and after passing the outputs along
    the connections it sets the inputs and reads the outputs again, so the
    controller's outputs it shows are those with theta(t_k+1) already set.
"""

import argparse
import os
import shutil
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "examples"))
from cosim_fmpy import TS, push  # noqa: E402  (the sample time, the pushes on link 2)

PLANT_OUT = ["theta1", "theta2", "omega1", "omega2"]
CONTROLLER_OUT = ["tau1", "flat_output", "flat_reference", "tracking_error", "disturbance_estimate"]
NS = 1_000_000  # 1 ms in libcosim's nanoseconds


def run_libcosim(controller_fmu, plant_fmu, steps):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=NS)  # the default: fixed-step master
    ci = execution.add_local_slave(CosimLocalSlave(fmu_path=str(controller_fmu), instance_name="controller"))
    pi = execution.add_local_slave(CosimLocalSlave(fmu_path=str(plant_fmu), instance_name="plant"))
    assert ci >= 0 and pi >= 0, "libcosim did not load the FMUs"

    def reals(index):
        return {v.name.decode(): v.reference for v in execution.slave_variables(index)
                if v.type == CosimVariableType.REAL.value}

    c, p = reals(ci), reals(pi)
    for out_index, out_name, in_index, in_name in [(pi, p["theta1"], ci, c["theta1"]),
                                                   (pi, p["theta2"], ci, c["theta2"]),
                                                   (ci, c["tau1"], pi, p["tau1"])]:
        assert execution.connect_real_variables(out_index, out_name, in_index, in_name) == 0
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    manipulator = CosimManipulator.create_override()  # the pushes, set before each step
    execution.add_manipulator(manipulator)

    plant_out = [p[n] for n in PLANT_OUT]
    controller_out = [c[n] for n in CONTROLLER_OUT]
    rows = np.empty((steps, 9))
    for k in range(steps):
        assert manipulator.slave_real_values(pi, [p["tau2_disturbance"]], [push(k * TS)])
        if not execution.step():
            raise RuntimeError(f"libcosim: step {k} failed: {execution.status()}")
        rows[k, :4] = observer.last_real_values(pi, plant_out)
        rows[k, 4:] = observer.last_real_values(ci, controller_out)
    end_time = execution.status().current_time / 1e9  # integer nanoseconds
    execution.stop()
    return rows, end_time


def run_ecos(controller_fmu, plant_fmu, steps):
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    EcosLib.set_log_level("warn")
    structure = EcosSimulationStructure()
    structure.add_model("controller", str(controller_fmu))
    structure.add_model("plant", str(plant_fmu))
    structure.make_real_connection("plant::theta1", "controller::theta1")
    structure.make_real_connection("plant::theta2", "controller::theta2")
    structure.make_real_connection("controller::tau1", "plant::tau1")
    sim = EcosSimulation(structure=structure, step_size=TS)
    sim.init()
    names = [f"plant::{n}" for n in PLANT_OUT] + [f"controller::{n}" for n in CONTROLLER_OUT]
    rows = np.empty((steps, 9))
    for k in range(steps):
        sim.set_real("plant::tau2_disturbance", push(k * TS))
        sim.step()
        rows[k] = [sim.get_real(n) for n in names]
    end_time = sim.get_time()
    sim.terminate()
    sim.free()
    structure.free()
    return rows, end_time


def run_jacobi(controller_fmu, plant_fmu, steps, grid):
    """FMPy as a Jacobi master in the order of libcosim's and Ecos's (see above):
    initialisation passes theta(t_0) to the controller and the controller's tau1
    to the plant in initialisation mode; then each step sets the inputs, steps
    both FMUs, and reads the outputs that go along the connections."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    def instantiate(path, name):
        md = read_model_description(str(path))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        return fmu, {v.name: v.valueReference for v in md.modelVariables}

    controller, c = instantiate(controller_fmu, "controller")
    plant, p = instantiate(plant_fmu, "plant")
    theta_in, plant_in = [c["theta1"], c["theta2"]], [p["tau1"], p["tau2_disturbance"]]
    plant_out, controller_out = [p[n] for n in PLANT_OUT], [c[n] for n in CONTROLLER_OUT]

    y = plant.getReal(plant_out)
    controller.setReal(theta_in, y[:2])
    u = controller.getReal(controller_out)
    controller.exitInitializationMode()
    plant.exitInitializationMode()

    if grid == "libcosim":  # t_k and h from integer nanoseconds
        grid_t = [k * NS / 1e9 for k in range(steps + 1)]
        points = [(grid_t[k], grid_t[k + 1] - grid_t[k]) for k in range(steps)]
        end_time = grid_t[steps]
    else:  # Ecos: t += h
        points, end_time = [], 0.0
        for _ in range(steps):
            points.append((end_time, TS))
            end_time += TS
    rows = np.empty((steps, 9))
    for k, (t, h) in enumerate(points):
        plant.setReal(plant_in, [u[0], push(k * TS)])
        controller.setReal(theta_in, y[:2])
        controller.doStep(t, h)
        plant.doStep(t, h)
        y = plant.getReal(plant_out)
        u = controller.getReal(controller_out)  # what goes to the plant's tau1
        if grid == "libcosim":
            rows[k] = [*y, *u]
        else:  # Ecos sets theta(t_k+1) at once and reads the outputs again
            controller.setReal(theta_in, y[:2])
            rows[k] = [*y, *controller.getReal(controller_out)]
    for fmu in (controller, plant):
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(fmu.unzipDirectory, ignore_errors=True)
    return rows, end_time


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("master", choices=["libcosim", "ecos", "jacobi-libcosim", "jacobi-ecos"])
    fmus = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / "fmu"
    parser.add_argument("--controller", default=str(fmus / "PendubotADRC.fmu"))
    parser.add_argument("--plant", default=str(fmus / "PendubotPlant.fmu"))
    parser.add_argument("--duration", type=float, default=50.0)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    steps = round(args.duration / TS)
    if args.master == "libcosim":
        rows, end_time = run_libcosim(args.controller, args.plant, steps)
    elif args.master == "ecos":
        rows, end_time = run_ecos(args.controller, args.plant, steps)
    else:
        rows, end_time = run_jacobi(args.controller, args.plant, steps, args.master.split("-")[1])
    np.savez(args.out, rows=rows, end_time=end_time)


if __name__ == "__main__":
    main()
