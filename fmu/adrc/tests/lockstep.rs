//! The controller FMU through its C ABI gives the in-process controller's
//! results to the bit: in the plant's experiment, two instances interleaved, two
//! in parallel threads, with multi-sample steps, and across a state round trip.

mod common;

use std::f64::consts::FRAC_PI_2;

use adrc::{sample_instant, Controller, ControllerConfig, Measurement, Schedule};
use fmu_import::{ControllerFmu, Instance};
use lockstep::{ExperimentConfig, InProcess};

fn experiment(duration: f64) -> ExperimentConfig {
    let mut c = ExperimentConfig::default();
    c.experiment.duration = duration;
    c
}

fn fmu_link(config: &ExperimentConfig) -> ControllerFmu {
    let params = fmu_models::controller::parameters(&config.controller, &config.schedule()).unwrap();
    ControllerFmu::new(&common::fmu(), &params, config.controller.sample_time).unwrap()
}

#[test]
fn the_experiment_through_the_fmu_equals_the_in_process_run() {
    let config = experiment(12.0);
    let inproc = lockstep::run(&config, &mut InProcess(config.controller().unwrap())).unwrap();
    let via_fmu = lockstep::run(&config, &mut fmu_link(&config)).unwrap();
    assert_eq!(inproc.trace.rows.len(), via_fmu.trace.rows.len());
    for (a, b) in inproc.trace.rows.iter().zip(&via_fmu.trace.rows) {
        assert_eq!(
            a.values().map(f64::to_bits),
            b.values().map(f64::to_bits),
            "at t = {}",
            a.t
        );
    }
}

#[test]
fn a_changed_configuration_reaches_the_fmu() {
    let mut config = experiment(6.0);
    config.controller.eso.alpha1 = 5.0;
    config.controller.torque_limit = Some(0.05);
    config.controller.discretisation = adrc::Discretisation::ZeroOrderHold;
    let inproc = lockstep::run(&config, &mut InProcess(config.controller().unwrap())).unwrap();
    let via_fmu = lockstep::run(&config, &mut fmu_link(&config)).unwrap();
    assert_eq!(inproc.trace, via_fmu.trace);
}

/// Measurements that move the observers: a slow oscillation about upright.
fn measurement(k: u64, phase: f64) -> Measurement {
    let t = k as f64 * 1e-3;
    Measurement {
        theta1: FRAC_PI_2 + 0.05 * (2.0 * t + phase).sin(),
        theta2: -0.03 * (3.0 * t + phase).cos(),
    }
}

fn started(name: &str) -> (Instance, [u32; 2], u32) {
    let fmu = common::fmu();
    let mut c = fmu.instantiate(name, false).unwrap();
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    let inputs = [fmu.real_vr("theta1").unwrap(), fmu.real_vr("theta2").unwrap()];
    (c, inputs, fmu.real_vr("tau1").unwrap())
}

fn one_sample(c: &mut Instance, inputs: [u32; 2], tau1: u32, k: u64, m: Measurement) -> f64 {
    c.set_real(&inputs, &[m.theta1, m.theta2]).unwrap();
    let mut tau = [0.0];
    c.get_real(&[tau1], &mut tau).unwrap();
    c.do_step(sample_instant(k, 1e-3), 1e-3).unwrap();
    tau[0]
}

fn reference(phase: f64, n: u64) -> Vec<u64> {
    let config = ControllerConfig::default();
    let mut ctrl = Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap();
    (0..n)
        .map(|k| ctrl.step(measurement(k, phase)).unwrap().tau1.to_bits())
        .collect()
}

#[test]
fn two_instances_interleaved_give_the_results_of_separate_runs() {
    let n = 5000;
    let (mut a, ia, ta) = started("a");
    let (mut b, ib, tb) = started("b");
    let (mut out_a, mut out_b) = (Vec::new(), Vec::new());
    for k in 0..n {
        out_a.push(one_sample(&mut a, ia, ta, k, measurement(k, 0.0)).to_bits());
        out_b.push(one_sample(&mut b, ib, tb, k, measurement(k, 1.0)).to_bits());
    }
    assert_eq!(out_a, reference(0.0, n));
    assert_eq!(out_b, reference(1.0, n));
    assert_ne!(out_a, out_b);
}

#[test]
fn two_instances_in_parallel_threads_give_the_results_of_separate_runs() {
    let n = 20000;
    let run = move |phase: f64| {
        std::thread::spawn(move || {
            let (mut c, i, t) = started(&format!("thread{phase}"));
            (0..n)
                .map(|k| one_sample(&mut c, i, t, k, measurement(k, phase)).to_bits())
                .collect::<Vec<_>>()
        })
    };
    let (ha, hb) = (run(0.0), run(2.0));
    let (a, b) = (ha.join().unwrap(), hb.join().unwrap());
    assert_eq!(a, reference(0.0, n));
    assert_eq!(b, reference(2.0, n));
}

#[test]
fn a_step_of_n_samples_is_n_steps_with_the_inputs_held() {
    let (mut one, i1, t1) = started("single");
    let (mut many, i2, t2) = started("multi");
    let m = measurement(0, 0.3);
    for k in 0..10 {
        one_sample(&mut one, i1, t1, k, m);
    }
    many.set_real(&i2, &[m.theta1, m.theta2]).unwrap();
    many.do_step(0.0, 5e-3).unwrap();
    many.do_step(5e-3, 5e-3 * (1.0 + 1e-12)).unwrap();
    let (mut y1, mut y2) = ([0.0; 1], [0.0; 1]);
    one.get_real(&[t1], &mut y1).unwrap();
    many.get_real(&[t2], &mut y2).unwrap();
    assert_eq!(y1[0].to_bits(), y2[0].to_bits());
    let mut status = [0.0];
    // fmi2LastSuccessfulTime is the controller's time.
    let s = unsafe {
        many.fmu().binding().fmi2GetRealStatus(
            many.component(),
            fmu_import::fmi2::fmi2StatusKind_fmi2LastSuccessfulTime,
            status.as_mut_ptr(),
        )
    };
    assert_eq!(s, fmu_import::fmi2::fmi2Status_fmi2OK);
    assert_eq!(status[0], sample_instant(10, 1e-3));
}

#[test]
fn a_serialized_state_round_trip_continues_to_the_bit() {
    let (mut c, i, t) = started("state");
    for k in 0..3000 {
        one_sample(&mut c, i, t, k, measurement(k, 0.0));
    }
    let saved = c.get_state().unwrap();
    let blob = c.serialize_state(&saved).unwrap();
    c.free_state(saved).unwrap();
    let straight: Vec<u64> = (3000..4000)
        .map(|k| one_sample(&mut c, i, t, k, measurement(k, 0.0)).to_bits())
        .collect();
    let restored = c.deserialize_state(&blob).unwrap();
    c.set_state(&restored).unwrap();
    c.free_state(restored).unwrap();
    let again: Vec<u64> = (3000..4000)
        .map(|k| one_sample(&mut c, i, t, k, measurement(k, 0.0)).to_bits())
        .collect();
    assert_eq!(straight, again);
    assert_eq!(&reference(0.0, 4000)[3000..], &straight[..]);

    // The same blob in a fresh instance, still in state Instantiated.
    let (mut other, i2, t2) = started("other");
    let st = other.deserialize_state(&blob).unwrap();
    other.set_state(&st).unwrap();
    let in_other: Vec<u64> = (3000..4000)
        .map(|k| one_sample(&mut other, i2, t2, k, measurement(k, 0.0)).to_bits())
        .collect();
    assert_eq!(in_other, straight);
}

#[test]
fn reset_returns_to_the_start_values() {
    let (mut c, i, t) = started("reset");
    let first: Vec<u64> = (0..500)
        .map(|k| one_sample(&mut c, i, t, k, measurement(k, 0.5)).to_bits())
        .collect();
    c.reset().unwrap();
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    // The start values are back: theta1 = pi/2, theta2 = 0.
    let mut y = [0.0; 2];
    c.get_real(&i, &mut y).unwrap();
    assert_eq!(y, [FRAC_PI_2, 0.0]);
    c.exit_initialization_mode().unwrap();
    let second: Vec<u64> = (0..500)
        .map(|k| one_sample(&mut c, i, t, k, measurement(k, 0.5)).to_bits())
        .collect();
    assert_eq!(first, second);
}

#[test]
fn reset_brings_back_the_start_values_of_parameters_and_inputs_too() {
    let fmu = common::fmu();
    let vr = |n: &str| fmu.real_vr(n).unwrap();
    let mut c = fmu.instantiate("reset-parameters", false).unwrap();
    c.setup_experiment(2.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.set_real(&[vr("omega_c"), vr("theta1")], &[5.0, 1.2]).unwrap();
    c.set_integer(&[fmu.integer_vr("eso_extended_states").unwrap()], &[3])
        .unwrap();
    c.set_boolean(&[fmu.boolean_vr("external_reference").unwrap()], &[true])
        .unwrap();
    c.exit_initialization_mode().unwrap();
    c.do_step(2.0, 5e-3).unwrap();
    c.reset().unwrap();
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    let (mut r, mut i, mut b) = ([0.0; 2], [0], [true]);
    c.get_real(&[vr("omega_c"), vr("theta1")], &mut r).unwrap();
    c.get_integer(&[fmu.integer_vr("eso_extended_states").unwrap()], &mut i)
        .unwrap();
    c.get_boolean(&[fmu.boolean_vr("external_reference").unwrap()], &mut b)
        .unwrap();
    let config = ControllerConfig::default();
    assert_eq!(r, [config.control.omega_c, FRAC_PI_2]);
    assert_eq!(i, [config.eso.extended_states as i32]);
    assert_eq!(b, [false]);
    c.exit_initialization_mode().unwrap();
    // The start time is the new one, and the controller the default one.
    let inputs = [vr("theta1"), vr("theta2")];
    let got: Vec<u64> = (0..500)
        .map(|k| one_sample(&mut c, inputs, vr("tau1"), k, measurement(k, 0.5)).to_bits())
        .collect();
    assert_eq!(got, reference(0.5, 500));
}

#[test]
fn an_external_reference_is_used_when_switched_on() {
    let fmu = common::fmu();
    let mut c = fmu.instantiate("external", false).unwrap();
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.set_boolean(&[fmu.boolean_vr("external_reference").unwrap()], &[true])
        .unwrap();
    c.exit_initialization_mode().unwrap();
    let vr = |n: &str| fmu.real_vr(n).unwrap();
    let config = ControllerConfig::default();
    let mut ctrl = Controller::new(&config, Schedule::constant(0.0)).unwrap();
    for k in 0..2000u64 {
        let m = measurement(k, 0.0);
        let (f, fdd) = (0.01 * (k as f64 * 1e-3).sin(), -0.01 * (k as f64 * 1e-3).sin());
        c.set_real(
            &[
                vr("theta1"),
                vr("theta2"),
                vr("flat_reference_in"),
                vr("flat_reference_ddot_in"),
            ],
            &[m.theta1, m.theta2, f, fdd],
        )
        .unwrap();
        let mut y = [0.0; 2];
        c.get_real(&[vr("tau1"), vr("flat_reference")], &mut y).unwrap();
        let s = ctrl.step_with_reference(m, f, fdd).unwrap();
        assert_eq!([y[0].to_bits(), y[1].to_bits()], [s.tau1.to_bits(), f.to_bits()]);
        c.do_step(sample_instant(k, 1e-3), 1e-3).unwrap();
    }
}

#[test]
fn outputs_in_initialization_mode_use_the_parameters_set_so_far() {
    let fmu = common::fmu();
    let mut c = fmu.instantiate("init", false).unwrap();
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    let vr = |n: &str| fmu.real_vr(n).unwrap();
    c.set_real(&[vr("theta1"), vr("theta2"), vr("zeta_c")], &[1.6, -0.02, 1.2])
        .unwrap();
    let mut y = [0.0];
    c.get_real(&[vr("tau1")], &mut y).unwrap();
    let mut config = ControllerConfig::default();
    config.control.zeta_c = 1.2;
    let ctrl = Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap();
    let m = Measurement {
        theta1: 1.6,
        theta2: -0.02,
    };
    assert_eq!(y[0].to_bits(), ctrl.evaluate(m).unwrap().tau1.to_bits());
    // A parameter set after that is taken into account at the next read.
    c.set_real(&[vr("omega_c")], &[5.0]).unwrap();
    c.get_real(&[vr("tau1")], &mut y).unwrap();
    config.control.omega_c = 5.0;
    let ctrl = Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap();
    assert_eq!(y[0].to_bits(), ctrl.evaluate(m).unwrap().tau1.to_bits());
    c.exit_initialization_mode().unwrap();
    c.get_real(&[vr("tau1")], &mut y).unwrap();
    assert_eq!(y[0].to_bits(), ctrl.evaluate(m).unwrap().tau1.to_bits());
}

/// The controller variant `variant` in an instance at its start values but the
/// Real parameters `reals` (by name).
fn started_variant(name: &str, variant: adrc::Variant, reals: &[(&str, f64)]) -> (Instance, [u32; 2], u32) {
    let fmu = common::fmu();
    let mut c = fmu.instantiate(name, false).unwrap();
    let index = adrc::interface::variant_index(variant);
    c.set_integer(&[fmu.integer_vr("variant").unwrap()], &[index])
        .unwrap();
    for (variable, value) in reals {
        c.set_real(&[fmu.real_vr(variable).unwrap()], &[*value]).unwrap();
    }
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    let inputs = [fmu.real_vr("theta1").unwrap(), fmu.real_vr("theta2").unwrap()];
    (c, inputs, fmu.real_vr("tau1").unwrap())
}

/// The preview variant, `variant` = 1, in an instance at its start values
/// otherwise.
fn started_preview(name: &str) -> (Instance, [u32; 2], u32) {
    started_variant(name, adrc::Variant::Preview, &[])
}

/// τ_k of the in-process preview variant for [`measurement`], and its b̂.
fn preview_reference(n: u64) -> (Vec<u64>, Option<f64>) {
    let config = ControllerConfig {
        variant: adrc::Variant::Preview,
        ..ControllerConfig::default()
    };
    let mut ctrl = Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap();
    let taus = (0..n)
        .map(|k| ctrl.step(measurement(k, 0.0)).unwrap().tau1.to_bits())
        .collect();
    (taus, ctrl.state().preview.viscous)
}

/// The preview variant's state, saved while its tracker for b̂ is being built
/// (3.0 s) and after the takeover (5.0 s), continues to the bit when restored, in
/// the same instance and in a fresh one (which builds the tracker it needs).
#[test]
fn a_preview_state_round_trip_continues_to_the_bit() {
    let n = 6000;
    let (want, viscous) = preview_reference(n);
    let b = viscous.expect("decided at 2.8 s");
    assert!(b > 0.0, "b̂ = {b}: the measurements must give a tracker to build");
    let (mut c, i, t) = started_preview("preview");
    let mut got = Vec::new();
    let mut blobs = Vec::new();
    for k in 0..n {
        if k == 3000 || k == 5000 {
            let saved = c.get_state().unwrap();
            blobs.push((k, c.serialize_state(&saved).unwrap()));
            c.free_state(saved).unwrap();
        }
        got.push(one_sample(&mut c, i, t, k, measurement(k, 0.0)).to_bits());
    }
    assert_eq!(got, want);
    let (mut fresh, i2, t2) = started_preview("fresh");
    for (from, blob) in &blobs {
        for (other, i, t, which) in [(&mut c, i, t, "the same"), (&mut fresh, i2, t2, "a fresh")] {
            let st = other.deserialize_state(blob).unwrap();
            other.set_state(&st).unwrap();
            other.free_state(st).unwrap();
            let again: Vec<u64> = (*from..n)
                .map(|k| one_sample(other, i, t, k, measurement(k, 0.0)).to_bits())
                .collect();
            assert_eq!(
                &want[*from as usize..],
                &again[..],
                "from sample {from}, in {which} instance"
            );
        }
    }
}

/// The replanning variant, `variant` = 2 with the suite's torque limit, 5.5 N·m,
/// in an instance at its start values otherwise.
fn started_replanning(name: &str) -> (Instance, [u32; 2], u32) {
    started_variant(name, adrc::Variant::Replanning, &[("torque_limit", 5.5)])
}

/// The replanning variant's state, saved in closed loop on a joint-2 Coulomb
/// friction of 0.0076 N·m (replans from 1.8 s on) at the first sample with a replan pending and the first
/// that follows one, continues to the bit when restored from its serialized form,
/// in the same instance and in a fresh one (which builds the schedule's plan and
/// the replan's tracker again).
#[test]
fn a_replanning_state_round_trip_continues_to_the_bit() {
    use adrc::model::{rk4, Friction, Pendubot};
    let n = 3000;
    let plant = Pendubot::new(
        &ControllerConfig::default().model,
        Friction {
            coulomb: [0.0, 0.0076],
            coulomb_velocity: 0.01,
            ..Friction::default()
        },
    );
    // The samples to save at, from the in-process variant.
    let config = ControllerConfig {
        variant: adrc::Variant::Replanning,
        torque_limit: Some(5.5),
        ..ControllerConfig::default()
    };
    let mut ctrl = Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap();
    let mut x = [FRAC_PI_2, 0.0, 0.0, 0.0];
    let (mut pending, mut following) = (None, None);
    let mut want = Vec::new();
    for k in 0..n {
        let r = ctrl.state().replanning.as_ref().unwrap();
        if pending.is_none() && r.pending_handover().is_some() {
            pending = Some(k);
        }
        if following.is_none() && r.follows_replan() {
            following = Some(k);
        }
        let tau = ctrl
            .step(Measurement {
                theta1: x[0],
                theta2: x[1],
            })
            .unwrap()
            .tau1;
        rk4(&plant, &mut x, tau, 0.0, 1e-3, 4);
        want.push(tau.to_bits());
    }
    let saves = [
        pending.expect("a replan pending"),
        following.expect("a replan followed"),
    ];
    let (mut c, i, t) = started_replanning("replanning");
    let mut x = [FRAC_PI_2, 0.0, 0.0, 0.0];
    let mut got = Vec::new();
    let mut blobs = Vec::new();
    for save in saves {
        got.extend(closed_loop(&mut c, i, t, got.len() as u64..save, &mut x, &plant));
        let saved = c.get_state().unwrap();
        blobs.push((save, x, c.serialize_state(&saved).unwrap()));
        c.free_state(saved).unwrap();
    }
    got.extend(closed_loop(&mut c, i, t, got.len() as u64..n, &mut x, &plant));
    assert_eq!(got, want);
    let (mut fresh, i2, t2) = started_replanning("fresh");
    for (from, x, blob) in &blobs {
        for (other, i, t, which) in [(&mut c, i, t, "the same"), (&mut fresh, i2, t2, "a fresh")] {
            let st = other.deserialize_state(blob).unwrap();
            other.set_state(&st).unwrap();
            other.free_state(st).unwrap();
            let again = closed_loop(other, i, t, *from..n, &mut x.clone(), &plant);
            assert_eq!(
                &want[*from as usize..],
                &again[..],
                "from sample {from}, in {which} instance"
            );
        }
    }
}

/// The samples `samples` of `c` in closed loop with `plant` from `x`: the torques'
/// bits.
fn closed_loop(
    c: &mut Instance,
    i: [u32; 2],
    t: u32,
    samples: std::ops::Range<u64>,
    x: &mut adrc::model::State,
    plant: &adrc::model::Pendubot,
) -> Vec<u64> {
    samples
        .map(|k| {
            let m = Measurement {
                theta1: x[0],
                theta2: x[1],
            };
            let tau = one_sample(c, i, t, k, m);
            adrc::model::rk4(plant, x, tau, 0.0, 1e-3, 4);
            tau.to_bits()
        })
        .collect()
}
