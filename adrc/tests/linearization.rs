//! The numerically computed linearisation against the paper's closed forms
//! (4), (10)–(20), with Γ as in ERRATA.md.

use adrc::{Linearization, ModelError, PhysicalParams};
use approx::assert_relative_eq;
use nalgebra::{RowVector4, Vector4};

fn paper() -> (PhysicalParams, Linearization) {
    let p = PhysicalParams::default();
    let lin = Linearization::new(&p).unwrap();
    (p, lin)
}

#[test]
fn paper_parameters_read_as_in_errata() {
    let p = PhysicalParams::default();
    assert_eq!(p.l1, 0.33);
    assert_eq!(p.lc1, 0.165);
    assert_eq!(p.lc2, 0.275);
    // I2 ≈ m2 l2² / 12: link 2 is a uniform rod.
    assert_relative_eq!(p.i2, p.m2 * p.l2 * p.l2 / 12.0, max_relative = 0.02);
}

#[test]
fn a_and_b_match_closed_form_of_4() {
    let (p, lin) = paper();
    let b = p.betas();
    let (b1, b2, b3, b4, b5, g) = (b.b1, b.b2, b.b3, b.b4, b.b5, p.g);
    let den = b3 * b3 - b1 * b2;
    let a_expected = [
        [0.0, 1.0, 0.0, 0.0],
        [(b3 * b5 - b2 * b4) * g / den, 0.0, b3 * b5 * g / den, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [
            ((b2 + b3) * b4 - (b1 + b3) * b5) * g / den,
            0.0,
            -(b1 + b3) * b5 * g / den,
            0.0,
        ],
    ];
    for (i, row) in a_expected.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            assert_relative_eq!(lin.a[(i, j)], *v, max_relative = 1e-12, epsilon = 1e-12);
        }
    }
    let b_expected = Vector4::new(0.0, -b2 / den, 0.0, (b2 + b3) / den);
    assert_relative_eq!(lin.b, b_expected, max_relative = 1e-12);
    // The controllability matrix is [b Ab A²b A³b].
    let a = lin.a;
    for k in 0..4 {
        let col = a.pow(k as u32) * lin.b;
        assert_relative_eq!(
            lin.controllability.column(k).into_owned(),
            col,
            max_relative = 1e-12
        );
    }
}

#[test]
fn gamma_matches_errata_and_is_negative() {
    let (p, lin) = paper();
    let b = p.betas();
    let gamma = b.b2 * (b.b3 * b.b3 - b.b1 * b.b2) / (b.b3 * b.b5 * p.g);
    assert_relative_eq!(lin.gamma, gamma, max_relative = 1e-12);
    assert!(lin.gamma < 0.0, "β3² < β1β2 for the rig, so Γ < 0");
}

#[test]
fn flat_output_and_derivatives_match_10_to_13() {
    let (p, lin) = paper();
    let b = p.betas();
    let o = lin.flat_observability();
    let k = (b.b2 + b.b3) / b.b2;
    let q = p.g * b.b5 / b.b2;
    // (10) f = k θδ1 + θδ2; (11) ḟ = k θ̇δ1 + θ̇δ2; (12) f̈ = q(θδ1+θδ2); (13) f⁽³⁾ = q(θ̇δ1+θ̇δ2).
    let expected = [
        RowVector4::new(k, 0.0, 1.0, 0.0),
        RowVector4::new(0.0, k, 0.0, 1.0),
        RowVector4::new(q, 0.0, q, 0.0),
        RowVector4::new(0.0, q, 0.0, q),
    ];
    for (i, row) in expected.iter().enumerate() {
        assert_relative_eq!(o.row(i).into_owned(), *row, max_relative = 1e-10, epsilon = 1e-9);
    }
    assert_relative_eq!(lin.flat_theta1_coefficient(), k, max_relative = 1e-12);
    assert_relative_eq!(lin.flat_ddot_coefficient(), q, max_relative = 1e-10);
}

#[test]
fn fourth_derivative_matches_14_and_20() {
    let (p, lin) = paper();
    let b = p.betas();
    let g = p.g;
    let gamma = lin.gamma;
    let c3 = lin.c_f * lin.a.pow(3);
    // (14): f⁽⁴⁾ = (1/Γ)τ + c_f A⁴ x with c_f A⁴ x = (β4 g/Γ) θδ1 − (β1β5g/(β3Γ))(θδ1+θδ2).
    assert_relative_eq!((c3 * lin.b)[0], 1.0 / gamma, max_relative = 1e-10);
    let c4 = c3 * lin.a;
    let s = b.b1 * b.b5 * g / (b.b3 * gamma);
    assert_relative_eq!(c4[0], b.b4 * g / gamma - s, max_relative = 1e-9);
    assert_relative_eq!(c4[2], -s, max_relative = 1e-9);
    // (20): the same in flat coordinates, f⁽⁴⁾ = τ/Γ − ((β1β5+β2β4)g/den) f̈ + (β4β5g²/den) f.
    let den = b.b3 * b.b3 - b.b1 * b.b2;
    let o = lin.flat_observability();
    let x = Vector4::new(0.13, -0.4, -0.07, 0.9);
    let (f, f2) = ((o.row(0) * x)[0], (o.row(2) * x)[0]);
    let via_20 = -((b.b1 * b.b5 + b.b2 * b.b4) * g / den) * f2 + (b.b4 * b.b5 * g * g / den) * f;
    assert_relative_eq!((c4 * x)[0], via_20, max_relative = 1e-9);
}

#[test]
fn state_parametrisation_matches_15_to_18() {
    let (p, lin) = paper();
    let b = p.betas();
    let g = p.g;
    let o_inv = lin.flat_observability().try_inverse().unwrap();
    // (15) θδ1 = (β2/β3) f − (β2²/(β3β5g)) f̈ ; (17) θδ2 = (β2(β2+β3)/(β3β5g)) f̈ − (β2/β3) f.
    assert_relative_eq!(o_inv[(0, 0)], b.b2 / b.b3, max_relative = 1e-9);
    assert_relative_eq!(
        o_inv[(0, 2)],
        -b.b2 * b.b2 / (b.b3 * b.b5 * g),
        max_relative = 1e-9
    );
    assert_relative_eq!(
        o_inv[(2, 2)],
        b.b2 * (b.b2 + b.b3) / (b.b3 * b.b5 * g),
        max_relative = 1e-9
    );
    assert_relative_eq!(o_inv[(2, 0)], -b.b2 / b.b3, max_relative = 1e-9);
    // (16), (18): the rates, from ḟ and f⁽³⁾ with the same coefficients.
    assert_relative_eq!(o_inv[(1, 1)], b.b2 / b.b3, max_relative = 1e-9);
    assert_relative_eq!(
        o_inv[(3, 3)],
        b.b2 * (b.b2 + b.b3) / (b.b3 * b.b5 * g),
        max_relative = 1e-9
    );
}

#[test]
fn uncoupled_links_are_not_controllable() {
    // With lc2 = 0 link 2 feels no gravity and no coupling to τ through β3, β5:
    // the linearisation has no flat output.
    let p = PhysicalParams {
        lc2: 0.0,
        ..PhysicalParams::default()
    };
    match Linearization::new(&p) {
        Err(ModelError::NotControllable { .. }) => {}
        other => panic!("expected NotControllable, got {other:?}"),
    }
}
