//! The sampled controller: the control law (38), the discretisation of ERRATA.md,
//! refusal of bad input, and the closed loop on the linearised plant.

use std::f64::consts::FRAC_PI_2;

use adrc::{
    ControlGains, ControlTuning, Controller, ControllerConfig, ControllerError, Measurement, Schedule,
    StepError, MAX_ESO_ORDER,
};
use approx::assert_relative_eq;

mod common;

fn paper() -> Controller {
    let config = ControllerConfig::default();
    Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap()
}

fn upright() -> Measurement {
    Measurement {
        theta1: FRAC_PI_2,
        theta2: 0.0,
    }
}

#[test]
fn kappa_is_the_square_of_the_second_order_polynomial() {
    let t = ControlTuning::default();
    let k = ControlGains::new(&t, "control").unwrap().kappa;
    let (z, w) = (t.zeta_c, t.omega_c);
    // (s² + 2ζωs + ω²)² = s⁴ + 4ζω s³ + (2ω² + 4ζ²ω²) s² + 4ζω³ s + ω⁴ (ERRATA.md).
    assert_relative_eq!(k[3], 4.0 * z * w);
    assert_relative_eq!(k[2], 2.0 * w * w + 4.0 * z * z * w * w);
    assert_relative_eq!(k[1], 4.0 * z * w.powi(3));
    assert_relative_eq!(k[0], w.powi(4));
    // Check the expansion at a point.
    let s = 0.37;
    let p2 = s * s + 2.0 * z * w * s + w * w;
    let p4 = s.powi(4) + k[3] * s.powi(3) + k[2] * s * s + k[1] * s + k[0];
    assert_relative_eq!(p4, p2 * p2, max_relative = 1e-13);
}

#[test]
fn at_rest_on_the_reference_gives_no_torque() {
    let mut c = paper();
    for _ in 0..1000 {
        let s = c.step(upright()).unwrap();
        assert_eq!(s.tau1, 0.0);
        assert_eq!(s.tracking_error, 0.0);
    }
    assert_eq!(c.sample_index(), 1000);
    assert_eq!(c.time(), 1.0);
}

#[test]
fn the_control_law_38_by_hand() {
    let mut c = paper();
    // Drive the estimates away from zero.
    for k in 0..500 {
        c.step(Measurement {
            theta1: FRAC_PI_2 + 0.01 * (k as f64 * 0.01).sin(),
            theta2: -0.004,
        })
        .unwrap();
    }
    let m = Measurement {
        theta1: FRAC_PI_2 + 0.02,
        theta2: -0.01,
    };
    let s = c.evaluate(m).unwrap();
    let lin = c.linearization();
    let r = c.scheduled_reference();
    let e0 = lin.c_f[0] * 0.02 + -0.01 - r.value();
    let e2 = lin.flat_ddot_coefficient() * (0.02 - 0.01) - r.second_derivative();
    let st = c.state();
    let k = c.gains().kappa;
    let tau = -lin.gamma * (k[3] * st.eso[1] + k[2] * e2 + k[1] * st.luenberger[1] + k[0] * e0 + st.eso[2]);
    assert_relative_eq!(s.tau1, tau, max_relative = 1e-12);
    assert_relative_eq!(s.tracking_error, e0, max_relative = 1e-12);
    assert_eq!(s.disturbance_estimate, st.eso[2]);
}

#[test]
fn evaluate_does_not_advance_and_step_returns_the_same_sample() {
    let mut c = paper();
    let m = Measurement {
        theta1: FRAC_PI_2 + 0.1,
        theta2: -0.05,
    };
    let before = c.state().clone();
    let a = c.evaluate(m).unwrap();
    let b = c.evaluate(m).unwrap();
    assert_eq!(a, b);
    assert_eq!(c.state().clone(), before);
    let s = c.step(m).unwrap();
    assert_eq!(s, a);
    assert_ne!(c.state().clone(), before);
    assert_eq!(c.sample_index(), 1);
}

#[test]
fn non_finite_measurements_are_refused_and_change_nothing() {
    let mut c = paper();
    for _ in 0..10 {
        c.step(Measurement {
            theta1: FRAC_PI_2 + 0.01,
            theta2: 0.0,
        })
        .unwrap();
    }
    let before = c.state().clone();
    for (t1, t2) in [
        (f64::NAN, 0.0),
        (FRAC_PI_2, f64::INFINITY),
        (f64::NEG_INFINITY, f64::NAN),
    ] {
        let err = c
            .step(Measurement {
                theta1: t1,
                theta2: t2,
            })
            .unwrap_err();
        assert!(matches!(err, StepError::NonFiniteMeasurement { .. }), "{err}");
        assert!(c
            .evaluate(Measurement {
                theta1: t1,
                theta2: t2
            })
            .is_err());
        assert_eq!(c.state().clone(), before);
    }
    let err = c.step_with_reference(upright(), f64::NAN, 0.0).unwrap_err();
    assert!(matches!(err, StepError::NonFiniteReference { .. }));
    assert_eq!(c.state().clone(), before);
}

#[test]
fn the_eso_is_fed_the_limited_torque() {
    let limit = 0.05;
    let config = ControllerConfig {
        torque_limit: Some(limit),
        ..ControllerConfig::default()
    };
    let mut limited = Controller::new(&config, Schedule::constant(0.0)).unwrap();
    let m = Measurement {
        theta1: FRAC_PI_2 + 0.2,
        theta2: 0.0,
    };
    let s = limited.step(m).unwrap();
    // Γ < 0: a positive error asks for a positive torque (f⁽⁴⁾ = τ/Γ + …).
    assert_eq!(s.tau1, limit);
    // By hand, (28) line 4 from rest: ê_f3 = h (τ/Γ + λ6 e_f2) with the limited τ.
    let h = config.sample_time;
    let gamma = limited.linearization().gamma;
    let e2 = limited.linearization().flat_ddot_coefficient() * 0.2;
    let lambda6 = limited.eso().gains()[6];
    assert_relative_eq!(
        limited.state().eso[1],
        h * (limit / gamma + lambda6 * e2),
        max_relative = 1e-12
    );
    let mut unlimited = Controller::new(&ControllerConfig::default(), Schedule::constant(0.0)).unwrap();
    let u = unlimited.step(m).unwrap();
    assert!(u.tau1 > limit);
    assert_ne!(unlimited.state().eso[1], limited.state().eso[1]);
}

#[test]
fn state_round_trip_and_refusal() {
    let mut a = paper();
    for k in 0..300 {
        a.step(Measurement {
            theta1: FRAC_PI_2 + 1e-3 * k as f64,
            theta2: 0.0,
        })
        .unwrap();
    }
    let saved = a.state().clone();
    let mut b = paper();
    b.set_state(saved.clone()).unwrap();
    let m = Measurement {
        theta1: FRAC_PI_2 + 0.3,
        theta2: -0.1,
    };
    assert_eq!(a.step(m).unwrap(), b.step(m).unwrap());
    let mut bad = saved.clone();
    bad.eso[MAX_ESO_ORDER - 1] = 1.0; // beyond the ESO's order
    assert_eq!(b.set_state(bad), Err(StepError::InvalidState));
    bad = saved;
    bad.luenberger[0] = f64::NAN;
    assert_eq!(b.set_state(bad), Err(StepError::InvalidState));
    b.reset();
    assert_eq!(b.sample_index(), 0);
}

#[test]
fn configuration_errors_name_the_key() {
    let cases: Vec<(ControllerConfig, &str)> = vec![
        (
            ControllerConfig {
                sample_time: 0.0,
                ..Default::default()
            },
            "controller.sample_time",
        ),
        (
            ControllerConfig {
                torque_limit: Some(-1.0),
                ..Default::default()
            },
            "controller.torque_limit",
        ),
        {
            let mut c = ControllerConfig::default();
            c.eso.alpha1 = 1.9;
            (c, "controller.eso.alpha1")
        },
        {
            let mut c = ControllerConfig::default();
            c.eso.t = -10.0;
            (c, "controller.eso.T")
        },
        {
            let mut c = ControllerConfig::default();
            c.control.omega_c = f64::NAN;
            (c, "controller.control.omega_c")
        },
        {
            let mut c = ControllerConfig::default();
            c.model.m2 = 0.0;
            (c, "controller.model.m2")
        },
    ];
    for (config, key) in cases {
        match Controller::new(&config, Schedule::constant(0.0)) {
            Err(ControllerError::Config(e)) => assert_eq!(e.key, key, "{e}"),
            other => panic!("expected an error for {key}, got {other:?}"),
        }
    }
}

/// The closed loop on the tangent linearisation (4): the plant the design is
/// exact for.
#[test]
fn closed_loop_on_the_linearised_plant_tracks_the_schedule() {
    let mut c = paper();
    let errors = common::linear_closed_loop(&mut c, 25_000);
    let max_error = errors.iter().map(|e| e.abs()).fold(0.0, f64::max);
    let last_error = *errors.last().unwrap();
    let amplitude = adrc::trajectory::paper_amplitude(&c.config().model.betas());
    assert!(
        max_error < 0.1 * amplitude,
        "max |e| = {max_error} for moves of {amplitude}"
    );
    assert!(last_error.abs() < 1e-4, "final error {last_error}");
}

/// `prepare` then `commit` is `step`, to the bit, and a prepared sample that is
/// no longer the controller's is refused without changing anything.
#[test]
fn prepare_then_commit_is_step() {
    let config = ControllerConfig::default();
    let schedule = Schedule::paper(&config.model.betas());
    let mut stepped = Controller::new(&config, schedule.clone()).unwrap();
    let mut split = Controller::new(&config, schedule).unwrap();
    for k in 0..5000u64 {
        let m = Measurement {
            theta1: std::f64::consts::FRAC_PI_2 + 0.02 * (k as f64 * 1e-3).sin(),
            theta2: -0.01 * (k as f64 * 2e-3).cos(),
        };
        let want = stepped.step(m).unwrap();
        let pending = split.prepare(m).unwrap();
        assert_eq!(
            pending.sample.to_array().map(f64::to_bits),
            want.to_array().map(f64::to_bits)
        );
        let got = split.commit(&pending).unwrap();
        assert_eq!(
            got.to_array().map(f64::to_bits),
            want.to_array().map(f64::to_bits)
        );
        assert_eq!(split.state(), stepped.state());
        if k == 100 {
            let state = split.state().clone();
            assert!(matches!(
                split.commit(&pending),
                Err(adrc::StepError::StaleSample { .. })
            ));
            assert_eq!(*split.state(), state);
        }
    }
}

/// `Variant::name` is the `[controller] variant` value serde reads and writes, for
/// every variant of the interface table.
#[test]
fn the_variant_names_are_the_configs() {
    for (variant, _) in adrc::interface::VARIANTS {
        assert_eq!(serde_json::to_value(variant).unwrap(), variant.name());
    }
}
