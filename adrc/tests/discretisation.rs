//! The discretisations of the observers: ERRATA.md's explicit Euler (the default)
//! and the exact zero-order hold offered as an option.

use adrc::discrete::ZohStep;
use adrc::{
    Controller, ControllerConfig, Discretisation, Eso, EsoTuning, Luenberger, LuenbergerTuning, Schedule,
    MAX_ESO_ORDER,
};
use nalgebra::DVector;

mod common;

fn eso() -> Eso {
    Eso::new(&EsoTuning::default(), 1.0 / -0.004, "eso").unwrap()
}

/// The matrices the zero-order hold is built from are those of the Euler update.
#[test]
fn continuous_matrices_match_the_euler_update() {
    let eso = eso();
    let (a, b) = eso.continuous();
    let mut x = [0.0; MAX_ESO_ORDER];
    for (i, v) in x.iter_mut().take(8).enumerate() {
        *v = 0.1 * (i as f64 + 1.0).sin();
    }
    let (e2, tau, h) = (0.3, -0.02, 1e-3);
    let xv = DVector::from_column_slice(&x[..8]);
    let expected = &xv + (&a * &xv + &b * DVector::from_column_slice(&[e2, tau])) * h;
    eso.advance(&mut x, e2, tau, h);
    for i in 0..8 {
        assert!(
            (x[i] - expected[i]).abs() <= 1e-9 * expected[i].abs().max(1.0),
            "state {i}"
        );
    }

    let l = Luenberger::new(&LuenbergerTuning::default(), "l").unwrap();
    let (a, b) = l.continuous();
    let mut x = [0.2, -0.1];
    let xv = DVector::from_column_slice(&x);
    let expected = &xv + (&a * &xv + &b * DVector::from_column_slice(&[0.05, 0.4])) * h;
    l.advance(&mut x, 0.05, 0.4, h);
    assert!((x[0] - expected[0]).abs() < 1e-15 && (x[1] - expected[1]).abs() < 1e-14);
}

/// One zero-order-hold step equals the continuous system integrated finely with
/// the input held.
#[test]
fn zero_order_hold_is_exact_for_held_inputs() {
    let (a, b) = eso().continuous();
    let h = 1e-3;
    let zoh = ZohStep::new(&a, &b, h).unwrap();
    let x0: Vec<f64> = (0..8).map(|i| 0.01 * (i as f64 - 3.0)).collect();
    let u = [0.2, 0.01];
    let mut x = [0.0; MAX_ESO_ORDER];
    x[..8].copy_from_slice(&x0);
    zoh.advance(&mut x, u);
    // RK4 with 1000 sub-steps as the reference.
    let uv = DVector::from_column_slice(&u);
    let f = |x: &DVector<f64>| &a * x + &b * &uv;
    let mut r = DVector::from_column_slice(&x0);
    let dt = h / 1000.0;
    for _ in 0..1000 {
        let k1 = f(&r);
        let k2 = f(&(&r + &k1 * (dt / 2.0)));
        let k3 = f(&(&r + &k2 * (dt / 2.0)));
        let k4 = f(&(&r + &k3 * dt));
        r += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
    }
    for i in 0..8 {
        assert!(
            (x[i] - r[i]).abs() <= 1e-9 * r[i].abs().max(1.0),
            "state {i}: {} vs {}",
            x[i],
            r[i]
        );
    }
    // And the identity for h → 0.
    let tiny = ZohStep::new(&a, &b, 0.0).unwrap();
    let mut y = [0.0; MAX_ESO_ORDER];
    y[..8].copy_from_slice(&x0);
    tiny.advance(&mut y, u);
    assert_eq!(&y[..8], &x0[..]);
}

/// With the zero-order hold the closed loop on the linearisation tracks as well,
/// and the two discretisations differ (the option does something).
#[test]
fn zero_order_hold_controller_tracks_the_linearised_plant() {
    let run = |d: Discretisation| {
        let config = ControllerConfig {
            discretisation: d,
            ..ControllerConfig::default()
        };
        let mut c = Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap();
        common::linear_closed_loop(&mut c, 25_000)
    };
    let euler = run(Discretisation::ForwardEuler);
    let zoh = run(Discretisation::ZeroOrderHold);
    let max = |e: &[f64]| e.iter().map(|v| v.abs()).fold(0.0, f64::max);
    assert!(max(&zoh) < 0.06, "max |e| with ZOH {}", max(&zoh));
    assert!(zoh.last().unwrap().abs() < 1e-4);
    assert_ne!(euler, zoh);
    // Close to each other: both are discretisations of the same observers at 1 ms.
    assert!((max(&euler) - max(&zoh)).abs() < 0.5 * max(&euler));
}
