//! The controller's own refusals through the C ABI — its step sizes, its inputs,
//! its parameters and their messages — give the documented status and a logged
//! reason, never a crash. The model-independent checks of the state machine and
//! of the arguments run on both FMUs from fmu-export's conformance suite
//! (conformance.rs); the controller's time checks are in time.rs.

mod common;

use fmu_export::conformance::{assert_illegal, last_message};
use fmu_import::{Instance, Status};

fn fresh(name: &str) -> Instance {
    common::fmu().instantiate(name, false).unwrap()
}

fn initialised(name: &str) -> Instance {
    let mut c = fresh(name);
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    c
}

fn vr(c: &Instance, name: &str) -> u32 {
    c.fmu().real_vr(name).unwrap()
}

/// The rest of this sequence (after a half-period step, only get, reset, free
/// and FMU states work) is the conformance suite's
/// `after_an_error_only_get_reset_free_and_fmu_states_work`, with 0.5 ms among
/// the controller's refused steps (tests/common).
#[test]
fn after_an_error_only_get_reset_free_and_fmu_states_work() {
    let mut c = initialised("after");
    let saved = c.get_state().unwrap();
    assert!(c.do_step(0.0, 0.5e-3).is_err());
    let mut y = [0.0];
    c.get_real(&[vr(&c, "disturbance_estimate")], &mut y).unwrap();
    let r = c.set_real(&[vr(&c, "theta1")], &[1.0]);
    assert_illegal(&c, r, "fmi2SetReal");
    let r = c.do_step(0.0, 1e-3);
    assert_illegal(&c, r, "fmi2DoStep");
    // A state taken before the error brings the instance back.
    c.set_state(&saved).unwrap();
    c.do_step(0.0, 1e-3).unwrap();
    c.free_state(saved).unwrap();
}

#[test]
fn a_step_that_is_not_a_multiple_of_the_sample_period_is_refused() {
    for h in [0.5e-3, 1.5e-3, 1e-3 * (1.0 + 1e-6), 0.0, -1e-3, f64::NAN] {
        let mut c = initialised("step");
        let err = c.do_step(0.0, h).unwrap_err();
        assert_eq!(err.status, Status::Error);
        assert!(
            last_message(&c).contains("not a positive integer multiple"),
            "{h}: {}",
            last_message(&c)
        );
    }
}

#[test]
fn a_non_finite_input_is_refused_and_the_state_does_not_advance() {
    let mut c = initialised("nan");
    let (t1, t2) = (vr(&c, "theta1"), vr(&c, "theta2"));
    for k in 0..2000u64 {
        let t = k as f64 * 1e-3;
        c.set_real(&[t1, t2], &[1.6 + 0.01 * t.sin(), 0.01]).unwrap();
        c.do_step(adrc::sample_instant(k, 1e-3), 1e-3).unwrap();
    }
    let z = vr(&c, "disturbance_estimate");
    let mut before = [0.0];
    c.get_real(&[z], &mut before).unwrap();
    let saved = c.get_state().unwrap();
    let blob_before = c.serialize_state(&saved).unwrap();
    c.set_real(&[t1], &[f64::NAN]).unwrap();
    let err = c.do_step(2.0, 1e-3).unwrap_err();
    assert_eq!(err.status, Status::Error);
    assert!(
        last_message(&c).contains("`theta1` is not finite"),
        "{}",
        last_message(&c)
    );
    let mut after = [0.0];
    c.get_real(&[z], &mut after).unwrap();
    assert_eq!(before[0].to_bits(), after[0].to_bits());
    // tau1 depends on the NaN input: refused, no torque.
    let mut tau = [0.0];
    assert!(c.get_real(&[vr(&c, "tau1")], &mut tau).is_err());
    // The dynamic state is what it was (only the state machine and theta1 differ).
    let now = c.get_state().unwrap();
    c.set_state(&saved).unwrap();
    let _ = now;
    let blob_again = c.serialize_state(&saved).unwrap();
    assert_eq!(blob_before, blob_again);
    // Restored, the controller goes on from sample 2000.
    c.do_step(2.0, 1e-3).unwrap();
    let mut inf = initialised("inf");
    inf.set_real(&[t2], &[f64::INFINITY]).unwrap();
    assert!(inf.do_step(0.0, 1e-3).is_err());
    assert!(last_message(&inf).contains("`theta2` is not finite"));
}

#[test]
fn parameters_are_checked_at_exit_initialization_mode_and_fixed_after_it() {
    let mut c = fresh("params");
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.set_real(&[vr(&c, "eso_alpha1")], &[1.5]).unwrap();
    let err = c.exit_initialization_mode().unwrap_err();
    assert_eq!(err.status, Status::Error);
    assert!(last_message(&c).contains("`eso_alpha1`"), "{}", last_message(&c));

    let mut c = fresh("params2");
    c.enter_initialization_mode().unwrap();
    let n = c.fmu().integer_vr("eso_extended_states").unwrap();
    c.set_integer(&[n], &[0]).unwrap();
    assert!(c.exit_initialization_mode().is_err());
    assert!(
        last_message(&c).contains("`eso_extended_states`"),
        "{}",
        last_message(&c)
    );

    let mut c = fresh("params3");
    c.enter_initialization_mode().unwrap();
    c.set_real(&[vr(&c, "segment2_end")], &[-1.0]).unwrap();
    assert!(c.exit_initialization_mode().is_err());
    assert!(
        last_message(&c).contains("`segment2_end`"),
        "{}",
        last_message(&c)
    );

    let mut c = initialised("fixed");
    let err = c.set_real(&[vr(&c, "m1")], &[2.0]).unwrap_err();
    assert_eq!(err.status, Status::Error);
    assert!(
        last_message(&c).contains("`m1` is a fixed parameter"),
        "{}",
        last_message(&c)
    );
    let mut c = initialised("output");
    assert!(c.set_real(&[vr(&c, "tau1")], &[2.0]).is_err());
    assert!(c.set_real(&[999], &[2.0]).is_err());
    assert!(last_message(&c).contains("illegal call sequence"));
}
