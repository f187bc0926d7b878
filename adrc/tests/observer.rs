//! The cascade observers (28) on the systems they are built for.

use adrc::{Eso, EsoTuning, Luenberger, LuenbergerTuning, MAX_ESO_ORDER};

/// The ESO on a pure chain x2' = x3, x3' = u/Γ + ψ(t) with a quadratic ψ: with
/// enough extended states it reconstructs x3 and ψ.
#[test]
fn eso_converges_on_a_chain_with_polynomial_disturbance() {
    let gamma = -0.004;
    let tuning = EsoTuning {
        extended_states: 6,
        t: 1.0,
        a0: 4.0,
        alpha1: 4.4,
    };
    let eso = Eso::new(&tuning, 1.0 / gamma, "eso").unwrap();
    let psi = |t: f64| 0.5 + 0.2 * t - 0.01 * t * t;
    // The chain integrated in closed form for u = 0.
    let x3 = |t: f64| 0.5 * t + 0.1 * t * t - t * t * t / 300.0;
    let x2 = |t: f64| 0.25 * t * t + t * t * t / 30.0 - t.powi(4) / 1200.0;
    let h = 1e-4;
    let mut state = [0.0; MAX_ESO_ORDER];
    let steps = 200_000; // 20 s
    for k in 0..steps {
        eso.advance(&mut state, x2(k as f64 * h), 0.0, h);
    }
    let t = steps as f64 * h;
    let (e2, e3, z1) = (state[0] - x2(t), state[1] - x3(t), state[2] - psi(t));
    assert!(e2.abs() < 1e-4, "ê_f2 error {e2}");
    assert!(e3.abs() < 1e-3, "ê_f3 error {e3}");
    assert!(
        z1.abs() < 1e-2 * psi(t).abs().max(1.0),
        "ẑ1 error {z1} (ψ = {})",
        psi(t)
    );
    // ẑ2 estimates ψ' = 0.2 − 0.02 t.
    let dz = state[3] - (0.2 - 0.02 * t);
    assert!(dz.abs() < 2e-2, "ẑ2 error {dz}");
}

/// The input channel: with a known input and no disturbance the ESO's ψ estimate
/// stays at zero, i.e. 1/Γ is applied where (28) says.
#[test]
fn eso_input_gain_enters_the_third_state() {
    let gamma = -0.004;
    let eso = Eso::new(&EsoTuning::default(), 1.0 / gamma, "eso").unwrap();
    let h = 1e-3;
    let mut state = [0.0; MAX_ESO_ORDER];
    let tau = 1e-3;
    // x3' = τ/Γ, x2 = τ/(2Γ) t².
    for k in 0..20_000 {
        let t = k as f64 * h;
        eso.advance(&mut state, tau / gamma * t * t / 2.0, tau, h);
    }
    let t = 20.0;
    assert!((state[1] - tau / gamma * t).abs() < 1e-3 * (tau / gamma * t).abs());
    assert!(state[2].abs() < 1e-3 * (tau / gamma).abs(), "ẑ1 = {}", state[2]);
}

#[test]
fn luenberger_reconstructs_the_rate() {
    let obs = Luenberger::new(&LuenbergerTuning::default(), "luenberger").unwrap();
    // e0 = sin t, e1 = cos t, e2 = −sin t.
    let h = 1e-4;
    let mut state = [0.0; 2];
    for k in 0..50_000 {
        let t = k as f64 * h;
        obs.advance(&mut state, t.sin(), -t.sin(), h);
    }
    let t: f64 = 5.0;
    assert!(
        (state[0] - t.sin()).abs() < 1e-3,
        "ê0 {} vs {}",
        state[0],
        t.sin()
    );
    assert!(
        (state[1] - t.cos()).abs() < 1e-3,
        "ê1 {} vs {}",
        state[1],
        t.cos()
    );
}

#[test]
fn bad_tuning_names_the_key() {
    let t = EsoTuning {
        alpha1: 2.0,
        ..EsoTuning::default()
    };
    assert_eq!(
        Eso::new(&t, 1.0, "controller.eso").unwrap_err().key,
        "controller.eso.alpha1"
    );
    let t = EsoTuning {
        extended_states: 0,
        ..EsoTuning::default()
    };
    assert_eq!(
        Eso::new(&t, 1.0, "controller.eso").unwrap_err().key,
        "controller.eso.extended_states"
    );
    let l = LuenbergerTuning {
        omega_o: -1.0,
        ..LuenbergerTuning::default()
    };
    assert_eq!(
        Luenberger::new(&l, "controller.luenberger").unwrap_err().key,
        "controller.luenberger.omega_o"
    );
}

/// The branch-free ESO step over the whole fixed array gives, row by row and
/// to the bit, the equations of (28) as written (one row at a time, only the
/// first n rows, ẑ_m without a state above it), and leaves the rows past the
/// order at zero: for every order and for random states and inputs.
mod eso_step_is_the_equations_of_28 {
    use super::*;
    use proptest::prelude::*;

    fn by_the_equations(
        eso: &Eso,
        x: &[f64; MAX_ESO_ORDER],
        e_f2: f64,
        tau: f64,
        h: f64,
        gamma_inv: f64,
    ) -> [f64; MAX_ESO_ORDER] {
        let n = eso.order();
        let lambda = eso.gains();
        let innovation = e_f2 - x[0];
        let mut next = *x;
        for i in 0..n {
            let above = if i + 1 < n { x[i + 1] } else { 0.0 };
            let input = if i == 1 { gamma_inv * tau } else { 0.0 };
            next[i] = x[i] + h * (above + input + lambda[n - 1 - i] * innovation);
        }
        next
    }

    proptest! {
        #[test]
        fn for_any_order_state_and_input(
            extended in 1usize..=MAX_ESO_ORDER - 2,
            values in proptest::array::uniform16(-1e3f64..1e3),
            e_f2 in -10.0f64..10.0,
            tau in -5.0f64..5.0,
        ) {
            let tuning = EsoTuning { extended_states: extended, ..EsoTuning::default() };
            let gamma_inv = -250.0;
            let eso = Eso::new(&tuning, gamma_inv, "eso").unwrap();
            let mut x = values;
            x[eso.order()..].fill(0.0);
            let fast = eso.advanced(&x, e_f2, tau, 1e-3);
            let expected = by_the_equations(&eso, &x, e_f2, tau, 1e-3, gamma_inv);
            for i in 0..MAX_ESO_ORDER {
                prop_assert_eq!(fast[i].to_bits(), expected[i].to_bits(), "row {}", i);
            }
        }
    }
}
