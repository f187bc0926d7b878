//! Hostile but finite input never hangs the controller, never panics it and
//! never poisons it (issue "Hostile input never hangs, panics or poisons").
//! Each case runs under a watchdog, so that a hang fails the test instead of
//! stalling the suite.

use std::f64::consts::FRAC_PI_2;
use std::sync::mpsc;
use std::time::Duration;

use adrc::{
    Controller, ControllerConfig, ControllerError, Discretisation, Measurement, Schedule, Segment, StepError,
};

/// Runs `f` on a thread and fails if it takes longer than 20 s.
fn within_watchdog<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(20))
        .unwrap_or_else(|_| panic!("{what}: no answer within 20 s (a hang)"))
}

fn build(config: ControllerConfig, schedule: Option<Schedule>) -> Result<Controller, ControllerError> {
    let schedule = schedule.unwrap_or_else(|| Schedule::paper(&ControllerConfig::default().model.betas()));
    Controller::new(&config, schedule)
}

fn refused_naming(what: &str, config: ControllerConfig, schedule: Option<Schedule>, key: &str) {
    let result = within_watchdog(what, move || build(config, schedule).map(|_| ()));
    match result {
        Err(ControllerError::Config(e)) => assert_eq!(e.key, key, "{what}: {e}"),
        other => panic!("{what}: expected a configuration error naming {key}, got {other:?}"),
    }
}

#[test]
fn absurd_parameters_are_refused_naming_the_key() {
    let with = |f: fn(&mut ControllerConfig)| {
        let mut c = ControllerConfig::default();
        f(&mut c);
        c
    };
    refused_naming(
        "g = 1e308",
        with(|c| c.model.g = 1e308),
        None,
        "controller.model.g",
    );
    refused_naming(
        "l1 = lc1 = 1e200",
        with(|c| {
            c.model.l1 = 1e200;
            c.model.lc1 = 1e200
        }),
        None,
        "controller.model.l1",
    );
    refused_naming(
        "sample_time = 1e-300",
        with(|c| c.sample_time = 1e-300),
        None,
        "controller.sample_time",
    );
    refused_naming(
        "sample_time = 1e300",
        with(|c| c.sample_time = 1e300),
        None,
        "controller.sample_time",
    );
    refused_naming(
        "omega_c = 1e100",
        with(|c| c.control.omega_c = 1e100),
        None,
        "controller.control.omega_c",
    );
    refused_naming(
        "omega_o = 1e200",
        with(|c| c.luenberger.omega_o = 1e200),
        None,
        "controller.luenberger.omega_o",
    );
    refused_naming(
        "zero-order hold with sample_time = 1e100",
        with(|c| {
            c.discretisation = Discretisation::ZeroOrderHold;
            c.sample_time = 1e100
        }),
        None,
        "controller.sample_time",
    );
    refused_naming(
        "torque_limit = 1e300",
        with(|c| c.torque_limit = Some(1e300)),
        None,
        "controller.torque_limit",
    );
}

#[test]
fn observers_unstable_at_the_sample_time_are_refused() {
    // In range, but explicit Euler at 1 ms cannot keep a 5000 rad/s observer stable.
    let mut c = ControllerConfig::default();
    c.luenberger.omega_o = 5000.0;
    refused_naming(
        "omega_o = 5000 at 1 ms",
        c.clone(),
        None,
        "controller.luenberger.omega_o",
    );
    // The same observer sampled at 10 µs is stable.
    c.sample_time = 1e-5;
    within_watchdog("omega_o = 5000 at 10 us", move || build(c, None).map(|_| ())).unwrap();
    // An ESO far too fast for its sample time.
    let mut c = ControllerConfig::default();
    c.eso.t = 1e-3;
    refused_naming("eso T = 1e-3", c, None, "controller.eso.T");
}

#[test]
fn a_segment_shorter_than_a_sample_is_refused() {
    let schedule = Schedule {
        initial: 0.0,
        segments: vec![Segment {
            start: 0.0,
            end: 1e-300,
            target: -0.3,
        }],
    };
    refused_naming(
        "a segment 1e-300 s long",
        ControllerConfig::default(),
        Some(schedule),
        "trajectory.segments[0].end",
    );
}

fn upright(k: u64) -> Measurement {
    Measurement {
        theta1: FRAC_PI_2 + 1e-3 * (k as f64 * 0.01).sin(),
        theta2: 1e-3 * (k as f64 * 0.02).cos(),
    }
}

/// After any refused sample the next honest one succeeds and everything is
/// bit-identical to a controller that never saw the bad one.
#[test]
fn a_refused_sample_poisons_nothing() {
    let limited = ControllerConfig {
        torque_limit: Some(2.0),
        ..ControllerConfig::default()
    };
    for config in [ControllerConfig::default(), limited] {
        let mut hostile = build(config.clone(), None).unwrap();
        let mut clean = build(config, None).unwrap();
        for k in 0..3000u64 {
            if k % 500 == 3 {
                for (bad, want) in [
                    (1e300, "ImplausibleMeasurement"),
                    (1e308, "ImplausibleMeasurement"),
                    (-30.0, "ImplausibleMeasurement"),
                    (f64::NAN, "NonFiniteMeasurement"),
                    (f64::INFINITY, "NonFiniteMeasurement"),
                ] {
                    for m in [
                        Measurement {
                            theta1: bad,
                            ..upright(k)
                        },
                        Measurement {
                            theta2: bad,
                            ..upright(k)
                        },
                        Measurement {
                            theta1: bad,
                            theta2: bad,
                        },
                    ] {
                        let before = hostile.state().clone();
                        let err = hostile.step(m).unwrap_err();
                        assert!(format!("{err:?}").starts_with(want), "{m:?}: {err:?}");
                        assert!(hostile.evaluate(m).is_err());
                        assert_eq!(hostile.state().clone(), before);
                    }
                }
            }
            let a = hostile.step(upright(k)).unwrap();
            let b = clean.step(upright(k)).unwrap();
            assert_eq!(
                a.to_array().map(f64::to_bits),
                b.to_array().map(f64::to_bits),
                "sample {k}"
            );
            assert_eq!(hostile.state(), clean.state());
        }
    }
}

/// The largest plausible measurements still give finite outputs and a finite
/// state, with or without a torque limit.
#[test]
fn extreme_plausible_measurements_stay_finite() {
    let limited = ControllerConfig {
        torque_limit: Some(2.0),
        ..ControllerConfig::default()
    };
    for config in [ControllerConfig::default(), limited] {
        let mut c = build(config, None).unwrap();
        let edge = adrc::interface::MAX_ABS_ANGLE;
        for k in 0..2000u64 {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            match c.step(Measurement {
                theta1: sign * edge,
                theta2: -sign * edge,
            }) {
                Ok(s) => assert!(s.to_array().iter().all(|v| v.is_finite())),
                Err(
                    StepError::NonFiniteState
                    | StepError::NonFiniteOutput { .. }
                    | StepError::NonFiniteTorque,
                ) => {}
                Err(e) => panic!("{e}"),
            }
            assert!(c
                .state()
                .luenberger
                .iter()
                .chain(&c.state().eso)
                .all(|v| v.is_finite()));
        }
    }
}

/// Found by the FMI fuzzer: a zero-order hold whose matrix exponential
/// overflows (T_s = 0.3545 s, α1 = 100, 14 extended states) made nalgebra's `exp`
/// loop without end; it is refused at once.
#[test]
fn a_zero_order_hold_whose_exponential_overflows_is_refused() {
    let mut c = ControllerConfig {
        sample_time: 0.3545258910473927,
        discretisation: Discretisation::ZeroOrderHold,
        ..ControllerConfig::default()
    };
    c.eso.alpha1 = 100.0;
    c.eso.extended_states = 14;
    refused_naming(
        "ZOH of an overflowing exponential",
        c,
        None,
        "controller.discretisation",
    );
}
