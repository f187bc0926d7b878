//! The controller FMU's time, owned by the fmu-export plumbing, through its C
//! ABI: what real masters do is accepted (FMUComplianceChecker's summed
//! communication points and clipped last step) and stays bit-identical to the
//! in-process controller; half a period off is refused without changing
//! anything; a step of n periods is n steps of one to the bit; a huge step is
//! refused at once.

mod common;

use std::f64::consts::FRAC_PI_2;
use std::time::{Duration, Instant};

use adrc::{sample_instant, Controller, ControllerConfig, Measurement, Schedule};
use fmu_export::conformance::{assert_refused, last_message, last_successful_time};
use fmu_export::MAX_SAMPLES_PER_STEP;
use fmu_import::{Instance, Status};

const TS: f64 = 1e-3;

/// Measurements that move the observers: a slow oscillation about upright.
fn measurement(k: u64) -> Measurement {
    let t = k as f64 * 1e-3;
    Measurement {
        theta1: FRAC_PI_2 + 0.05 * (2.0 * t).sin(),
        theta2: -0.03 * (3.0 * t).cos(),
    }
}

/// The in-process controller of the FMU's start values.
fn reference() -> Controller {
    let config = ControllerConfig::default();
    Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap()
}

struct Vrs {
    inputs: [u32; 2],
    outputs: [u32; 5],
}

fn vrs(c: &Instance) -> Vrs {
    let f = c.fmu();
    let real = |n: &str| f.real_vr(n).unwrap();
    Vrs {
        inputs: [real("theta1"), real("theta2")],
        outputs: [
            "tau1",
            "flat_output",
            "flat_reference",
            "tracking_error",
            "disturbance_estimate",
        ]
        .map(real),
    }
}

fn started(name: &str, stop: Option<f64>) -> (Instance, Vrs) {
    let mut c = common::fmu().instantiate(name, false).unwrap();
    c.setup_experiment(0.0, stop).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    let v = vrs(&c);
    (c, v)
}

/// Sets the measurement, returns the outputs' bits (τ_k and the rest of the
/// sample).
fn sample(c: &mut Instance, v: &Vrs, m: Measurement) -> [u64; 5] {
    c.set_real(&v.inputs, &[m.theta1, m.theta2]).unwrap();
    let mut y = [0.0; 5];
    c.get_real(&v.outputs, &mut y).unwrap();
    y.map(f64::to_bits)
}

fn bits(s: &adrc::Sample) -> [u64; 5] {
    s.to_array().map(f64::to_bits)
}

/// FMUComplianceChecker's loop (fmi2_cs_sim.c): `tnext = tcur + h`; when
/// `tnext > tend − 1e-3·h` the step is clipped to `tend − tcur`; the inputs are
/// set at `tcur` before each step; `tcur = tnext`.
fn fmu_check_run(stop: Option<f64>) {
    let (tend, mut h) = (50.0, 0.001);
    let (mut c, v) = started("fmuCheck", stop);
    let mut ctrl = reference();
    let (mut tcur, mut k) = (0.0f64, 0u64);
    let mut worst_offset = 0.0f64;
    while tcur < tend {
        let mut tnext = tcur + h;
        if tnext > tend - 1e-3 * h {
            h = tend - tcur;
            tnext = tend;
        }
        worst_offset = worst_offset.max((tcur - sample_instant(k, TS)).abs());
        let m = measurement(k);
        let got = sample(&mut c, &v, m);
        assert_eq!(got, bits(&ctrl.step(m).unwrap()), "k = {k}, t = {tcur}");
        c.do_step(tcur, h)
            .unwrap_or_else(|e| panic!("k = {k}: fmi2DoStep({tcur}, {h}): {e}"));
        tcur = tnext;
        k += 1;
    }
    assert_eq!(k, 50_000);
    // What the tolerance has to accept: the summed communication points are off
    // the exact grid, and the clipped last step is not one period to 1e-9.
    assert!(worst_offset > 1e-11, "{worst_offset}");
    assert_eq!(h, 0.0010000000258258979);
    assert!(((h - TS) / TS).abs() > 1e-8);
    assert_eq!(last_successful_time(&c).unwrap(), sample_instant(50_000, TS));
    c.terminate().unwrap();
}

#[test]
fn fmu_check_time_arithmetic_runs_50_s_bit_identical_to_the_in_process_controller() {
    // As fmuCheck calls it: no stopTime.
    fmu_check_run(None);
}

#[test]
fn fmu_check_time_arithmetic_ends_on_the_stop_time() {
    fmu_check_run(Some(50.0));
}

/// `k0` samples with moving inputs in a fresh instance, the reference
/// controller beside it.
fn run_to(name: &str, k0: u64) -> (Instance, Vrs, Controller) {
    let (mut c, v) = started(name, None);
    let mut ctrl = reference();
    for k in 0..k0 {
        let m = measurement(k);
        sample(&mut c, &v, m);
        ctrl.step(m).unwrap();
        c.do_step(sample_instant(k, TS), TS).unwrap();
    }
    (c, v, ctrl)
}

#[test]
fn half_a_period_off_is_refused_and_changes_nothing() {
    // At 4 s the reference f* moves (the paper's first segment, 3.5 s to 5.5 s),
    // so an output of a sample taken too early or too late would differ.
    let k0 = 4000;
    let t = sample_instant(k0, TS);
    for (t_bad, h_bad, words) in [
        (
            t,
            0.5e-3,
            &["communicationStepSize 0.0005", "not a positive integer multiple"][..],
        ),
        (
            t,
            1.5e-3,
            &["communicationStepSize", "not a positive integer multiple"][..],
        ),
        (t + 0.5e-3, TS, &["currentCommunicationPoint"][..]),
        (t - 0.5e-3, TS, &["currentCommunicationPoint"][..]),
    ] {
        let (mut c, v, mut ctrl) = run_to("refused", k0);
        let m = measurement(k0);
        let before = sample(&mut c, &v, m);
        let saved = c.get_state().unwrap();
        let r = c.do_step(t_bad, h_bad);
        assert_refused(&c, r, words);
        assert!(
            last_message(&c).starts_with("fmi2DoStep: "),
            "{}",
            last_message(&c)
        );
        // In state Error the outputs can still be read: the sample they belong
        // to, its estimates and its reference are those of sample k0 still.
        let mut y = [0.0; 5];
        c.get_real(&v.outputs, &mut y).unwrap();
        assert_eq!(y.map(f64::to_bits), before, "{t_bad} {h_bad}");
        assert_eq!(before, bits(&ctrl.evaluate(m).unwrap()));
        // FMI 2.0 lets only fmi2SetFMUstate (or fmi2Reset) leave state Error: with
        // the state taken before the call, the next correct steps give what a run
        // that never saw the bad call gives.
        c.set_state(&saved).unwrap();
        c.free_state(saved).unwrap();
        assert_eq!(last_successful_time(&c).unwrap(), t);
        let (mut clean, vc, _) = run_to("clean", k0);
        for k in k0..k0 + 500 {
            let m = measurement(k);
            let expected = bits(&ctrl.step(m).unwrap());
            assert_eq!(sample(&mut c, &v, m), expected, "k = {k}");
            assert_eq!(sample(&mut clean, &vc, m), expected, "k = {k}");
            c.do_step(sample_instant(k, TS), TS).unwrap();
            clean.do_step(sample_instant(k, TS), TS).unwrap();
        }
        let (a, b) = (c.get_state().unwrap(), clean.get_state().unwrap());
        assert_eq!(c.serialize_state(&a).unwrap(), clean.serialize_state(&b).unwrap());
    }
}

#[test]
fn a_step_of_n_periods_equals_n_steps_of_one_to_the_bit() {
    for n in [2u64, 3, 7, 64, 1000] {
        let k0 = 3700;
        let (mut one, v1, _) = run_to("one", k0);
        let (mut many, v2, _) = run_to("many", k0);
        let m = measurement(k0);
        sample(&mut one, &v1, m);
        sample(&mut many, &v2, m);
        for k in k0..k0 + n {
            one.do_step(sample_instant(k, TS), TS).unwrap();
        }
        many.do_step(sample_instant(k0, TS), n as f64 * TS).unwrap();
        assert_eq!(sample(&mut one, &v1, m), sample(&mut many, &v2, m), "n = {n}");
        let t = sample_instant(k0 + n, TS);
        assert_eq!(last_successful_time(&one).unwrap().to_bits(), t.to_bits());
        assert_eq!(last_successful_time(&many).unwrap().to_bits(), t.to_bits());
        // The whole instance — values, time, controller — is the same.
        let (a, b) = (one.get_state().unwrap(), many.get_state().unwrap());
        assert_eq!(
            one.serialize_state(&a).unwrap(),
            many.serialize_state(&b).unwrap(),
            "n = {n}"
        );
        // And both go on alike from the same grid point.
        one.do_step(t, TS).unwrap();
        many.do_step(t, TS).unwrap();
        assert_eq!(sample(&mut one, &v1, m), sample(&mut many, &v2, m));
    }
}

#[test]
fn a_failing_sample_in_a_step_of_n_periods_undoes_the_step() {
    // A non-finite input fails the first sample: nothing is run, nothing moves.
    let (mut c, v, mut ctrl) = run_to("undo", 1000);
    let saved = c.get_state().unwrap();
    c.set_real(&v.inputs[..1], &[f64::NAN]).unwrap();
    let r = c.do_step(sample_instant(1000, TS), 5.0 * TS);
    assert_refused(&c, r, &["`theta1` is not finite"]);
    c.set_state(&saved).unwrap();
    assert_eq!(last_successful_time(&c).unwrap(), sample_instant(1000, TS));
    let m = measurement(1000);
    assert_eq!(sample(&mut c, &v, m), bits(&ctrl.step(m).unwrap()));
}

#[test]
fn a_huge_step_is_refused_at_once_and_changes_nothing() {
    let (mut c, v, ctrl) = run_to("huge", 100);
    let m = measurement(100);
    let before = sample(&mut c, &v, m);
    for h in [1e9, (MAX_SAMPLES_PER_STEP + 1) as f64 * TS, f64::MAX] {
        let saved = c.get_state().unwrap();
        let begun = Instant::now();
        let r = c.do_step(sample_instant(100, TS), h);
        let took = begun.elapsed();
        assert!(took < Duration::from_millis(100), "{h}: {took:?}");
        let err = r.as_ref().unwrap_err();
        assert_eq!(err.status, Status::Error);
        assert_refused(
            &c,
            r,
            &[
                "communicationStepSize",
                &format!("at most {MAX_SAMPLES_PER_STEP} samples"),
            ],
        );
        let mut y = [0.0; 5];
        c.get_real(&v.outputs, &mut y).unwrap();
        assert_eq!(y.map(f64::to_bits), before);
        c.set_state(&saved).unwrap();
        c.free_state(saved).unwrap();
    }
    assert_eq!(before, bits(&ctrl.evaluate(m).unwrap()));
    // fmi2DoStep(0, 1e9) from the start, as in the brief.
    let (mut c, _) = started("huge0", None);
    let begun = Instant::now();
    assert!(c.do_step(0.0, 1e9).is_err());
    assert!(begun.elapsed() < Duration::from_millis(100));
    // A long but bounded step is run: 10^4 samples.
    let (mut c, _) = started("long", None);
    c.do_step(0.0, 10.0).unwrap();
    assert_eq!(last_successful_time(&c).unwrap(), sample_instant(10_000, TS));
}
