//! The Pendubot model (1) and its integrator.

use adrc::PhysicalParams;
use approx::assert_relative_eq;
use nalgebra::Vector2;
use plant::integrator::rk4;
use plant::{Friction, Pendubot, Plant, PlantConfig, State};
use proptest::prelude::*;

fn model() -> Pendubot {
    Pendubot::new(&PhysicalParams::default(), Friction::default())
}

proptest! {
    /// Ṁ(q) − 2C(q, q̇) is skew-symmetric (the C of ERRATA.md).
    #[test]
    fn m_dot_minus_two_c_is_skew_symmetric(t2 in -3.2f64..3.2, w1 in -20.0f64..20.0, w2 in -20.0f64..20.0) {
        let m = model();
        // Ṁ = ∂M/∂θ2 · θ̇2, by central difference.
        let h = 1e-6;
        let m_dot = (m.mass_matrix(t2 + h) - m.mass_matrix(t2 - h)) / (2.0 * h) * w2;
        let n = m_dot - m.coriolis_matrix(t2, [w1, w2]) * 2.0;
        let scale = 1e-6 * (1.0 + w1.abs() + w2.abs());
        prop_assert!((n + n.transpose()).abs().max() < scale, "N + Nᵀ = {}", n + n.transpose());
    }

    /// The model's derivative is M⁻¹(τ − C q̇ − G).
    #[test]
    fn derivative_solves_1(t1 in 0.0f64..3.2, t2 in -3.2f64..3.2, w1 in -10.0f64..10.0, w2 in -10.0f64..10.0, tau in -3.0f64..3.0) {
        let m = model();
        let x: State = [t1, t2, w1, w2];
        let d = m.derivative(&x, tau, 0.0);
        let q_dot = Vector2::new(w1, w2);
        let lhs = m.mass_matrix(t2) * Vector2::new(d[2], d[3]) + m.coriolis_matrix(t2, [w1, w2]) * q_dot + m.gravity(t1, t2);
        prop_assert!((lhs - Vector2::new(tau, 0.0)).abs().max() < 1e-9);
        prop_assert_eq!(d[0], w1);
        prop_assert_eq!(d[1], w2);
    }
}

/// With τ = 0 and no friction the energy drifts less than 1e-9 (relative) over
/// 10 s, from a state that swings through large angles.
#[test]
fn energy_is_conserved_without_torque_and_friction() {
    let mut plant = Plant::new(PlantConfig {
        initial_state: [std::f64::consts::FRAC_PI_2 + 0.6, -0.9, 0.5, -1.0],
        ..PlantConfig::default()
    })
    .unwrap();
    let e0 = plant.energy();
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        plant.advance(0.0, 0.0, 1e-3);
        worst = worst.max((plant.energy() - e0).abs() / e0.abs());
    }
    // It really swung: far from the start.
    assert!(
        (plant.state()[0] - (std::f64::consts::FRAC_PI_2 + 0.6)).abs() > 0.1 || plant.state()[2].abs() > 0.5
    );
    eprintln!("relative energy drift {worst:e}");
    assert!(worst < 1e-9, "relative energy drift {worst:e}");
}

#[test]
fn friction_dissipates_energy() {
    let mut plant = Plant::new(PlantConfig {
        initial_state: [0.0, 0.0, 0.0, 0.0],
        friction: Friction {
            viscous: [0.01, 0.002],
            coulomb: [0.01, 0.001],
            ..Friction::default()
        },
        ..PlantConfig::default()
    })
    .unwrap();
    let mut last = plant.energy();
    for _ in 0..200 {
        for _ in 0..10 {
            plant.advance(0.0, 0.0, 1e-3);
        }
        let e = plant.energy();
        assert!(e <= last + 1e-12, "energy rose from {last} to {e}");
        last = e;
    }
}

#[test]
fn rk4_converges_at_fourth_order() {
    let m = model();
    let x0: State = [1.0, 0.5, 0.0, 0.0];
    let run = |substeps: u32| {
        let mut x = x0;
        for _ in 0..1000 {
            rk4(&m, &mut x, 0.1, 0.0, 1e-3, substeps);
        }
        x
    };
    let reference = run(64);
    let e1 = (run(1)[0] - reference[0]).abs();
    let e2 = (run(2)[0] - reference[0]).abs();
    // Halving the step divides the error by about 2⁴.
    assert!(e1 / e2 > 10.0 && e1 / e2 < 24.0, "error ratio {}", e1 / e2);
}

#[test]
fn actuator_saturates() {
    let plant = Plant::new(PlantConfig {
        torque_limit: Some(0.5),
        ..PlantConfig::default()
    })
    .unwrap();
    assert_eq!(plant.actuator_torque(3.0), 0.5);
    assert_eq!(plant.actuator_torque(-3.0), -0.5);
    assert_eq!(plant.actuator_torque(0.2), 0.2);
}

#[test]
fn upright_equilibrium_is_an_equilibrium() {
    let d = model().derivative(&[std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0], 0.0, 0.0);
    for v in d {
        assert_relative_eq!(v, 0.0, epsilon = 1e-14);
    }
}

/// The tangent linearisation at upright without friction is the controller's (4)
/// (reordered: the plant's state is [θ1, θ2, θ̇1, θ̇2]); viscous friction on joint
/// 2 adds −M⁻¹[0, b]ᵀ to the θ̇2 column; a locked joint 2 leaves link 1 with the
/// inertia M11 and the gravity stiffness of both links.
#[test]
fn jacobians_are_the_tangent_linearisations() {
    let params = PhysicalParams::default();
    let lin = adrc::Linearization::new(&params).unwrap();
    let free = Pendubot::new(&params, Friction::default());
    let (x, tau) = free.upright_rest(0.0);
    assert!(tau.abs() < 1e-12, "no torque holds the upright rest: {tau}");
    let (a, b) = free.jacobian(&x, tau);
    // plant index of x_δ's: θ_δ1 → 0, θ̇_δ1 → 2, θ_δ2 → 1, θ̇_δ2 → 3.
    let map = [0, 2, 1, 3];
    for i in 0..4 {
        assert!((b[map[i]] - lin.b[i]).abs() < 1e-9, "b[{i}]");
        for j in 0..4 {
            assert!((a[(map[i], map[j])] - lin.a[(i, j)]).abs() < 1e-6, "A[{i},{j}]");
        }
    }

    let viscous = 0.02;
    let damped = Pendubot::new(
        &params,
        Friction {
            viscous: [0.0, viscous],
            ..Friction::default()
        },
    );
    let (ad, _) = damped.jacobian(&x, tau);
    let m_inv = free.mass_matrix(0.0).try_inverse().unwrap();
    assert!((ad[(2, 3)] - (a[(2, 3)] - m_inv[(0, 1)] * viscous)).abs() < 1e-7);
    assert!((ad[(3, 3)] - (a[(3, 3)] - m_inv[(1, 1)] * viscous)).abs() < 1e-7);

    // A Coulomb term enters with its slope at zero rate, c / v.
    let coulomb = Pendubot::new(
        &params,
        Friction {
            coulomb: [0.0, 0.01],
            coulomb_velocity: 0.01,
            ..Friction::default()
        },
    );
    let (ac, _) = coulomb.jacobian(&x, tau);
    assert!(
        (ac[(3, 3)] - (a[(3, 3)] - m_inv[(1, 1)] * 1.0)).abs() < 1e-6,
        "{}",
        ac[(3, 3)]
    );

    let (al, bl) = free.locked_jacobian(&x, tau);
    let betas = params.betas();
    let m11 = betas.b1 + betas.b2 + 2.0 * betas.b3;
    assert!((bl[1] - 1.0 / m11).abs() < 1e-12);
    assert!((al[(1, 0)] - (betas.b4 + betas.b5) * params.g / m11).abs() < 1e-6);
    assert_eq!((al[(0, 1)], al[(1, 1)]), (1.0, 0.0));
}
