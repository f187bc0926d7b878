//! The replanning variant of [`Controller`] (`[controller] variant =
//! "replanning"`) on a Pendubot with joint-2 Coulomb friction, in closed loop:
//! it is the replanning controller ([`Replanning`]) to the bit, a state taken while
//! a replan is pending or followed continues to the bit (in the same controller
//! and in a fresh one, which builds the plans' trackers again), so does one taken
//! while the viscous path's tracker is built in pieces (on a viscous joint 2), and
//! a sample committed with another applied torque is advanced with that torque.

use std::f64::consts::FRAC_PI_2;

use adrc::model::{rk4, Friction, Pendubot, State};
use adrc::preview::replanning::ReplanningLaw;
use adrc::preview::{Replanning, ReplanningTuning};
use adrc::{Controller, ControllerConfig, ControllerState, Measurement, Schedule, StepError, Variant};

/// The suite's command limit (N·m).
const LIMIT: f64 = 5.5;
/// Samples of each run: past the first replans (decided from 1.8 s on).
const SAMPLES: u64 = 3_000;

fn config() -> ControllerConfig {
    ControllerConfig {
        variant: Variant::Replanning,
        torque_limit: Some(LIMIT),
        ..ControllerConfig::default()
    }
}

fn schedule() -> Schedule {
    Schedule::paper(&ControllerConfig::default().model.betas())
}

/// The plant: the controller's model with a joint-2 Coulomb friction of 0.0076
/// N·m (a row of the suite, on which the controller replans from 1.8 s on).
fn plant() -> Pendubot {
    Pendubot::new(
        &ControllerConfig::default().model,
        Friction {
            coulomb: [0.0, 0.0076],
            coulomb_velocity: 0.01,
            ..Friction::default()
        },
    )
}

/// A plant with a joint-2 viscous friction of 0.012 N·m·s/rad (a row of the
/// suite, on which the controller builds its tracker in pieces after the probe).
fn viscous_plant() -> Pendubot {
    Pendubot::new(
        &ControllerConfig::default().model,
        Friction {
            viscous: [0.0, 0.012],
            ..Friction::default()
        },
    )
}

fn measured(x: &State) -> Measurement {
    Measurement {
        theta1: x[0],
        theta2: x[1],
    }
}

/// Runs `controller` in closed loop from `x` at its sample to [`SAMPLES`]; the
/// torques' bits, and `at` called before each sample.
fn closed_loop(controller: &mut Controller, x: &mut State, at: impl FnMut(&Controller, &State)) -> Vec<u64> {
    closed_loop_on(&plant(), controller, x, at)
}

/// [`closed_loop`] on `plant`.
fn closed_loop_on(
    plant: &Pendubot,
    controller: &mut Controller,
    x: &mut State,
    mut at: impl FnMut(&Controller, &State),
) -> Vec<u64> {
    let mut taus = Vec::new();
    while controller.sample_index() < SAMPLES {
        at(controller, x);
        let tau = controller.step(measured(x)).unwrap().tau1;
        rk4(plant, x, tau, 0.0, 1e-3, 4);
        taus.push(tau.to_bits());
    }
    taus
}

#[test]
fn the_variant_is_the_replanning_controller_to_the_bit() {
    let mut controller = Controller::new(&config(), schedule()).unwrap();
    let mut x = [FRAC_PI_2, 0.0, 0.0, 0.0];
    let got = closed_loop(&mut controller, &mut x, |_, _| {});
    let mut alone = Replanning::new(
        ReplanningLaw::new(
            &ControllerConfig::default().model,
            schedule(),
            1e-3,
            LIMIT,
            ReplanningTuning::default(),
        )
        .unwrap(),
    );
    let plant = plant();
    let mut y = [FRAC_PI_2, 0.0, 0.0, 0.0];
    let want: Vec<u64> = (0..SAMPLES)
        .map(|_| {
            let tau = alone.step(measured(&y)).unwrap().tau1;
            rk4(&plant, &mut y, tau, 0.0, 1e-3, 4);
            tau.to_bits()
        })
        .collect();
    assert_eq!(got, want);
    let state = controller.state().replanning.as_ref().unwrap();
    assert_eq!(state.takes_coulomb(), Some(true));
    assert!(state.replans() > 0, "no replan in {SAMPLES} samples");
}

#[test]
fn a_state_taken_mid_replan_continues_to_the_bit() {
    let mut controller = Controller::new(&config(), schedule()).unwrap();
    let mut x = [FRAC_PI_2, 0.0, 0.0, 0.0];
    // The first sample with a replan pending, and the first that follows one.
    let mut saved: Vec<(ControllerState, State)> = Vec::new();
    let mut seen = [false; 2];
    let want = closed_loop(&mut controller, &mut x, |c, x| {
        let r = c.state().replanning.as_ref().unwrap();
        for (i, now) in [r.pending_handover().is_some(), r.follows_replan()]
            .into_iter()
            .enumerate()
        {
            if now && !seen[i] {
                seen[i] = true;
                saved.push((c.state().clone(), *x));
            }
        }
    });
    assert_eq!(
        seen,
        [true, true],
        "no replan pending or followed in {SAMPLES} samples"
    );
    let mut fresh = Controller::new(&config(), schedule()).unwrap();
    for (state, x) in &saved {
        let from = state.sample as usize;
        for (which, c) in [("the same", &mut controller), ("a fresh", &mut fresh)] {
            c.set_state(state.clone()).unwrap();
            let mut x = *x;
            let again = closed_loop(c, &mut x, |_, _| {});
            assert_eq!(
                &want[from..],
                &again[..],
                "from sample {from}, in {which} controller"
            );
        }
    }
}

#[test]
fn a_state_taken_while_the_tracker_is_built_continues_to_the_bit() {
    let plant = viscous_plant();
    let mut controller = Controller::new(&config(), schedule()).unwrap();
    let mut x = [FRAC_PI_2, 0.0, 0.0, 0.0];
    // The first sample of the build, one in its middle and its last.
    let mut building = Vec::new();
    let want = closed_loop_on(&plant, &mut controller, &mut x, |c, x| {
        if c.state().replanning.as_ref().unwrap().builds_tracker() {
            building.push((c.state().clone(), *x));
        }
    });
    assert_eq!(building.len(), 500, "samples of the hold law");
    let mut fresh = Controller::new(&config(), schedule()).unwrap();
    for (state, x) in [&building[0], &building[250], &building[499]] {
        let from = state.sample as usize;
        for (which, c) in [("the same", &mut controller), ("a fresh", &mut fresh)] {
            c.set_state(state.clone()).unwrap();
            let mut x = *x;
            let again = closed_loop_on(&plant, c, &mut x, |_, _| {});
            assert_eq!(
                &want[from..],
                &again[..],
                "from sample {from}, in {which} controller"
            );
        }
    }
    // A state whose build is due after the probe's takeover is not one of this
    // controller's (serialized and edited as a client could).
    let (state, _) = &building[0];
    let mut json = serde_json::to_value(state).unwrap();
    let build = &mut json["replanning"]["Following"]["build"];
    assert!(build["takeover"].is_u64(), "{build}");
    build["takeover"] = serde_json::json!(3300);
    let edited: ControllerState = serde_json::from_value(json).unwrap();
    assert_eq!(controller.set_state(edited), Err(StepError::InvalidState));
}

#[test]
fn a_state_that_is_not_the_variants_is_refused_and_changes_nothing() {
    let mut controller = Controller::new(&config(), schedule()).unwrap();
    let before = controller.state().clone();
    // The paper's state has no replanning part.
    assert_eq!(
        controller.set_state(ControllerState::INITIAL),
        Err(StepError::InvalidState)
    );
    assert_eq!(*controller.state(), before);
    // And the paper's controller takes no replanning part.
    let mut paper = Controller::new(&ControllerConfig::default(), schedule()).unwrap();
    assert_eq!(paper.set_state(before), Err(StepError::InvalidState));
    assert_eq!(*paper.state(), ControllerState::INITIAL);
}

#[test]
fn a_sample_is_advanced_with_the_torque_applied() {
    let mut a = Controller::new(&config(), schedule()).unwrap();
    let mut b = a.clone();
    let m = Measurement {
        theta1: FRAC_PI_2 + 1e-3,
        theta2: -1e-3,
    };
    let pa = a.prepare(m).unwrap();
    let pb = b.prepare(m).unwrap();
    assert_eq!(pa, pb);
    // The applied torque equal to τ_k is `commit`, to the bit.
    a.commit(&pa).unwrap();
    b.commit_with_torque(&pb, pb.sample.tau1).unwrap();
    assert_eq!(a.state(), b.state());
    // Another applied torque gives another estimate.
    let (pa, pb) = (a.prepare(m).unwrap(), b.prepare(m).unwrap());
    a.commit(&pa).unwrap();
    b.commit_with_torque(&pb, pb.sample.tau1 + 0.1).unwrap();
    assert_ne!(a.state(), b.state());
    assert!(matches!(
        b.commit_with_torque(&pb, f64::NAN),
        Err(StepError::NonFiniteAppliedTorque { .. })
    ));
}

#[test]
fn the_variant_needs_a_torque_limit_and_no_external_reference() {
    let unlimited = ControllerConfig {
        torque_limit: None,
        ..config()
    };
    let e = Controller::new(&unlimited, schedule()).unwrap_err();
    assert!(e.to_string().contains("controller.torque_limit"), "{e}");
    let c = Controller::new(&config(), schedule()).unwrap();
    let m = Measurement {
        theta1: FRAC_PI_2,
        theta2: 0.0,
    };
    assert_eq!(
        c.prepare_with_reference(m, 0.0, 0.0).unwrap_err(),
        StepError::ExternalReference
    );
}
