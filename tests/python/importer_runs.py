"""The two FMUs connected (plant theta1, theta2 -> controller; controller tau1 ->
plant tau1; the pushes of examples/cosim_fmpy.py on the plant's tau2_disturbance)
and run by other co-simulation masters, for tests/python/test_importers.py, and
the SSP of the same loop, target/fmu/PendubotLoop.ssp, for tests/python/test_ssp.py
(docs/SSP.md):

    libcosim         libcosim's fixed-step master (PyPI libcosimpy), 1 ms
    ecos             Ecos's fixed-step master (PyPI ecospy), 1 ms
    jacobi-libcosim  FMPy as a Jacobi master, on libcosim's time grid
    jacobi-ecos      FMPy as a Jacobi master, on Ecos's time grid
    ssp-libcosim     PendubotLoop.ssp in libcosim (CosimExecution.from_ssp_file)
    ssp-fmpy         PendubotLoop.ssp in FMPy (fmpy.ssp.simulate_ssp)
    jacobi-ssp-fmpy  FMPy as a Jacobi master in simulate_ssp's order, three FMUs

    .venv/bin/python tests/python/importer_runs.py libcosim --out run.npz

Each writes an .npz: `rows`, one row per step k = 0 .. n-1, as the master sees the
variables once the step from t_k to t_k+1 is done: the plant's theta1 theta2 omega1
omega2 (its state at t_k+1) and the controller's tau1 flat_output flat_reference
tracking_error disturbance_estimate; and `end_time`, the master's time at the end.
With the pushes FMU (the ssp-* masters, jacobi-ssp-fmpy, and jacobi-libcosim or
jacobi-ecos given --pushes) also `pushes`, its tau2_disturbance after step k; the
ssp-fmpy and jacobi-ssp-fmpy runs also write `times`, the t_k passed to fmi2DoStep,
and ssp-fmpy `inputs`, its input connectors after step k (controller theta1 theta2,
plant tau1 tau2_disturbance).

All of them are Jacobi masters: they step every FMU from the inputs set before the
step, then pass the outputs read after it along the connections. So the plant
integrates [t_k, t_k+1) with the tau1 the controller returned at the end of its
previous step, before theta(t_k) was set (one sample of extra delay on tau1), while
examples/cosim_fmpy.py and `pendubot run` are Gauss-Seidel (README.md, "Jacobi
master"). The masters differ only in details that the Jacobi references here
repeat:
  - libcosim counts time in integer nanoseconds and passes t_k = k * 1e6 / 1e9 and
    h = t_k+1 - t_k to fmi2DoStep (which is not always 0.001 to the bit), and its
    observer reads the outputs right after each step; in initialisation mode it
    passes the values along the connections (as many rounds as it has FMUs), so
    the first step already has theta(t_0) and the torque computed from it. From
    PendubotLoop.ssp it does the same (the annotation's baseStepSize is its step);
  - Ecos sums t += 0.001 and passes h = 0.001, and after passing the outputs along
    the connections it sets the inputs and reads the outputs again, so the
    controller's outputs it shows are those with theta(t_k+1) already set;
  - FMPy's simulate_ssp passes nothing in initialisation mode: every connector
    starts at 0.0, so the controller's first step has theta = (0, 0) and the
    plant's tau1 = tau2_disturbance = 0.0; it sums t += h and steps while t < the
    stop time (50 s: 50 001 steps, the sum stays below 50 after 50 000), and sets
    each FMU's inputs, steps it and reads its outputs, FMU by FMU in the SSD's
    order, before it passes the outputs along the connections.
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


# The SSD's namespaces (SSP 1.0) and libcosim's annotation (docs/SSP.md).
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSC = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"
OSP = "{http://opensimulationplatform.com/SSP/OSPAnnotations}"


def default_experiment(ssp):
    """The SSD's DefaultExperiment: (start time, stop time, the baseStepSize of its
    `com.opensimulationplatform` annotation), as written in the archive."""
    import xml.etree.ElementTree as ET
    import zipfile

    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    experiment = root.find(f"{SSD}DefaultExperiment")
    annotation = experiment.find(f"{SSD}Annotations/{SSC}Annotation[@type='com.opensimulationplatform']")
    algorithm = annotation.find(f"{OSP}Algorithm/{OSP}FixedStepAlgorithm")
    return (float(experiment.get("startTime")), float(experiment.get("stopTime")),
            float(algorithm.get("baseStepSize")))


def run_ssp_libcosim(ssp):
    """PendubotLoop.ssp in libcosim: CosimExecution.from_ssp_file with no step size,
    so that the fixed-step algorithm is the annotation's; stopTime / baseStepSize
    steps, a last-value observer read after each."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    start, stop, step = default_experiment(ssp)
    steps = round((stop - start) / step)
    execution = CosimExecution.from_ssp_file(str(ssp))
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    assert sorted(index) == ["controller", "plant", "pushes"], index

    def reals(name):
        return {v.name.decode(): v.reference for v in execution.slave_variables(index[name])
                if v.type == CosimVariableType.REAL.value}

    c, p, q = reals("controller"), reals("plant"), reals("pushes")
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    plant_out = [p[n] for n in PLANT_OUT]
    controller_out = [c[n] for n in CONTROLLER_OUT]
    rows, pushes = np.empty((steps, 9)), np.empty(steps)
    for k in range(steps):
        if not execution.step():
            raise RuntimeError(f"libcosim: step {k} failed: {execution.status()}")
        rows[k, :4] = observer.last_real_values(index["plant"], plant_out)
        rows[k, 4:] = observer.last_real_values(index["controller"], controller_out)
        pushes[k], = observer.last_real_values(index["pushes"], [q["tau2_disturbance"]])
    end_time = execution.status().current_time / 1e9  # integer nanoseconds
    execution.stop()
    return {"rows": rows, "pushes": pushes, "end_time": end_time}


def run_ssp_fmpy(ssp):
    """PendubotLoop.ssp in FMPy's simulate_ssp, over the SSD's DefaultExperiment at
    its annotation's step (simulate_ssp reads neither: without arguments it would
    run 1 s at 10 ms)."""
    from fmpy.ssp.simulation import simulate_ssp

    start, stop, step = default_experiment(ssp)
    result = simulate_ssp(str(ssp), start_time=start, stop_time=stop, step_size=step)
    columns = [f"plant.{n}" for n in PLANT_OUT] + [f"controller.{n}" for n in CONTROLLER_OUT]
    inputs = ["controller.theta1", "controller.theta2", "plant.tau1", "plant.tau2_disturbance"]
    times = np.array(result["time"])
    return {"rows": np.column_stack([result[n] for n in columns]),
            "pushes": np.array(result["pushes.tau2_disturbance"]),
            "inputs": np.column_stack([result[n] for n in inputs]),
            "times": times,
            # simulate_ssp's time once its loop ends: the same sum, one step more
            "end_time": times[-1] + step}


def grid_points(grid, duration):
    """The (t_k, h) each master passes to fmi2DoStep, and its time at the end."""
    steps = round(duration / TS)
    if grid == "libcosim":  # t_k and h from integer nanoseconds
        grid_t = [k * NS / 1e9 for k in range(steps + 1)]
        return [(grid_t[k], grid_t[k + 1] - grid_t[k]) for k in range(steps)], grid_t[steps]
    points, t = [], 0.0
    if grid == "ecos":  # t += h, a fixed number of steps
        for _ in range(steps):
            points.append((t, TS))
            t += TS
    else:  # FMPy's simulate_ssp: t += h while t < the stop time
        while t < duration:
            points.append((t, TS))
            t += TS
    return points, t


def run_jacobi(controller_fmu, plant_fmu, duration, grid, pushes_fmu=None, initial="exchange"):
    """FMPy as a Jacobi master in the order of libcosim's, Ecos's or simulate_ssp's
    (see above). With initial "exchange" (libcosim, Ecos) initialisation passes
    theta(t_0) to the controller and the controller's tau1 (and the pushes', if
    any) to the plant in initialisation mode; with "zero" (simulate_ssp) nothing is
    passed and every connector starts at 0.0. Then each step sets the inputs,
    steps the FMUs, and reads the outputs that go along the connections. Without
    the pushes FMU the plant's tau2_disturbance is push(k * TS), set before step k
    (as libcosim's and Ecos's runs set it); with it, the pushes' output."""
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
    fmus = [controller, plant]
    pushes = None
    if pushes_fmu is not None:
        pushes, q = instantiate(pushes_fmu, "pushes")
        fmus.append(pushes)
        pushes_out = [q["tau2_disturbance"]]
    theta_in, plant_in = [c["theta1"], c["theta2"]], [p["tau1"], p["tau2_disturbance"]]
    plant_out, controller_out = [p[n] for n in PLANT_OUT], [c[n] for n in CONTROLLER_OUT]

    if initial == "exchange":
        y = plant.getReal(plant_out)
        controller.setReal(theta_in, y[:2])
        u = controller.getReal(controller_out)
        d = pushes.getReal(pushes_out)[0] if pushes is not None else None
    elif initial == "zero":
        y, u, d = [0.0] * len(plant_out), [0.0] * len(controller_out), 0.0
    else:
        raise ValueError(f"initial: {initial!r}")
    for fmu in fmus:
        fmu.exitInitializationMode()

    points, end_time = grid_points(grid, duration)
    rows, pushes_rows = np.empty((len(points), 9)), np.empty(len(points))
    for k, (t, h) in enumerate(points):
        plant.setReal(plant_in, [u[0], d if pushes is not None else push(k * TS)])
        controller.setReal(theta_in, y[:2])
        controller.doStep(t, h)
        plant.doStep(t, h)
        if pushes is not None:
            pushes.doStep(t, h)
            d = pushes_rows[k] = pushes.getReal(pushes_out)[0]
        y = plant.getReal(plant_out)
        u = controller.getReal(controller_out)  # what goes to the plant's tau1
        if grid != "ecos":
            rows[k] = [*y, *u]
        else:  # Ecos sets theta(t_k+1) at once and reads the outputs again
            controller.setReal(theta_in, y[:2])
            rows[k] = [*y, *controller.getReal(controller_out)]
    for fmu in fmus:
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(fmu.unzipDirectory, ignore_errors=True)
    run = {"rows": rows, "end_time": end_time}
    if pushes is not None:
        run["pushes"] = pushes_rows
    if grid == "fmpy":
        run["times"] = np.array([t for t, _ in points])
    return run


MASTERS = ["libcosim", "ecos", "jacobi-libcosim", "jacobi-ecos", "ssp-libcosim", "ssp-fmpy", "jacobi-ssp-fmpy"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("master", choices=MASTERS)
    fmus = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / "fmu"
    parser.add_argument("--controller", default=str(fmus / "PendubotADRC.fmu"))
    parser.add_argument("--plant", default=str(fmus / "PendubotPlant.fmu"))
    parser.add_argument("--pushes", help="the pushes FMU as a third FMU of a jacobi-* run "
                        f"(jacobi-ssp-fmpy: default {fmus / 'PendubotPushes.fmu'})")
    parser.add_argument("--initial", choices=["exchange", "zero"],
                        help="a jacobi-* run's initial connector values (default: the master's)")
    parser.add_argument("--ssp", default=str(fmus / "PendubotLoop.ssp"), help="for the ssp-* masters")
    parser.add_argument("--duration", type=float, default=50.0,
                        help="not for the ssp-* masters, which run the SSD's DefaultExperiment")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    steps = round(args.duration / TS)
    if args.master == "libcosim":
        rows, end_time = run_libcosim(args.controller, args.plant, steps)
        run = {"rows": rows, "end_time": end_time}
    elif args.master == "ecos":
        rows, end_time = run_ecos(args.controller, args.plant, steps)
        run = {"rows": rows, "end_time": end_time}
    elif args.master == "ssp-libcosim":
        run = run_ssp_libcosim(args.ssp)
    elif args.master == "ssp-fmpy":
        run = run_ssp_fmpy(args.ssp)
    elif args.master == "jacobi-ssp-fmpy":
        run = run_jacobi(args.controller, args.plant, args.duration, "fmpy",
                         pushes_fmu=args.pushes or fmus / "PendubotPushes.fmu", initial=args.initial or "zero")
    else:
        run = run_jacobi(args.controller, args.plant, args.duration, args.master.split("-")[1],
                         pushes_fmu=args.pushes, initial=args.initial or "exchange")
    np.savez(args.out, **run)


if __name__ == "__main__":
    main()
