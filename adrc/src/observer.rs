//! The cascade observers of (28): a 2nd-order Luenberger observer for the chain
//! (26) and an Extended State Observer for (27), each advanced by one explicit-Euler
//! step per sample (ERRATA.md, "Discretisation").

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::cra::CraPolynomial;
use crate::ConfigError;

/// Largest ESO order supported (2 + extended states). The state lives in a fixed
/// array of this size so that a sample never allocates.
pub const MAX_ESO_ORDER: usize = 16;

/// Tuning of the Luenberger observer (30): s² + 2ζ_o ω_o s + ω_o².
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LuenbergerTuning {
    /// Damping ratio ζ_o.
    pub zeta_o: f64,
    /// Natural frequency ω_o (rad/s).
    pub omega_o: f64,
}

impl Default for LuenbergerTuning {
    /// The paper's tuning: ζ_o = 2, ω_o = 20.
    fn default() -> Self {
        Self {
            zeta_o: 2.0,
            omega_o: 20.0,
        }
    }
}

/// Tuning of the ESO by characteristic ratio assignment (32)–(37).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EsoTuning {
    /// Number of extended states z_1..z_m (the paper's 6). The ESO's order is m + 2.
    pub extended_states: usize,
    /// Generalised time constant T = a_1/a_0 (35).
    #[serde(rename = "T")]
    pub t: f64,
    /// a_0 of (35).
    pub a0: f64,
    /// First characteristic ratio α_1 (33), > 2.
    pub alpha1: f64,
}

impl Default for EsoTuning {
    /// The paper's tuning: n = 8 (6 extended states), T = 10, a0 = 4, α1 = 4.4.
    fn default() -> Self {
        Self {
            extended_states: 6,
            t: 10.0,
            a0: 4.0,
            alpha1: 4.4,
        }
    }
}

impl EsoTuning {
    /// The order n = m + 2 of the ESO (8 for the paper).
    pub fn order(&self) -> usize {
        self.extended_states + 2
    }
}

/// The Luenberger observer of (28), first two lines, for ê_f0 and ê_f1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Luenberger {
    /// γ_0 = ω_o² (30).
    pub gamma0: f64,
    /// γ_1 = 2ζ_oω_o (30).
    pub gamma1: f64,
}

impl Luenberger {
    /// Gains from (30). `path` prefixes the key of a configuration error.
    pub fn new(tuning: &LuenbergerTuning, path: &str) -> Result<Self, ConfigError> {
        ConfigError::require_positive(path, &[("zeta_o", tuning.zeta_o), ("omega_o", tuning.omega_o)])?;
        Ok(Self {
            gamma0: tuning.omega_o * tuning.omega_o,
            gamma1: 2.0 * tuning.zeta_o * tuning.omega_o,
        })
    }

    /// (28), lines 1–2, as ẋ = A x + B u with x = [ê_f0, ê_f1], u = [e_f0, e_f2].
    pub fn continuous(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let a = DMatrix::from_row_slice(2, 2, &[-self.gamma1, 1.0, -self.gamma0, 0.0]);
        let b = DMatrix::from_row_slice(2, 2, &[self.gamma1, 0.0, self.gamma0, 1.0]);
        (a, b)
    }

    /// One explicit-Euler step of length `h` of
    /// d/dt ê_f0 = ê_f1 + γ1 (e_f0 − ê_f0),
    /// d/dt ê_f1 = e_f2 + γ0 (e_f0 − ê_f0)        (28, lines 1–2; ERRATA.md)
    /// with the measured e_f0 and e_f2 of this sample.
    #[inline]
    pub fn advance(&self, state: &mut [f64; 2], e_f0: f64, e_f2: f64, h: f64) {
        *state = self.advanced(state, e_f0, e_f2, h);
    }

    /// [`Self::advance`] into a new state, `state` unchanged.
    #[inline]
    pub fn advanced(&self, state: &[f64; 2], e_f0: f64, e_f2: f64, h: f64) -> [f64; 2] {
        let [e0_hat, e1_hat] = *state;
        let innovation = e_f0 - e0_hat;
        [
            e0_hat + h * (e1_hat + self.gamma1 * innovation),
            e1_hat + h * (e_f2 + self.gamma0 * innovation),
        ]
    }
}

/// The Extended State Observer of (28), lines 3–6, with state
/// [ê_f2, ê_f3, ẑ_1, …, ẑ_m].
#[derive(Debug, Clone, PartialEq)]
pub struct Eso {
    order: usize,
    /// λ_0..λ_{n−1} of (37), lowest power first; unused tail entries are zero.
    lambda: [f64; MAX_ESO_ORDER],
    /// λ_{n−1−i} at row i (the gain of ẽ in the equation of state i), zero past
    /// the order: the order in which [`Self::advance`] uses them.
    row_gain: [f64; MAX_ESO_ORDER],
    /// 1/Γ: the input gain of the chain (23).
    input_gain: f64,
}

impl Eso {
    /// Gains by characteristic ratio assignment; `input_gain` is 1/Γ. `path`
    /// prefixes the key of a configuration error.
    pub fn new(tuning: &EsoTuning, input_gain: f64, path: &str) -> Result<Self, ConfigError> {
        let max_extended = MAX_ESO_ORDER - 2;
        if tuning.extended_states == 0 || tuning.extended_states > max_extended {
            return Err(ConfigError::new(
                format!("{path}.extended_states"),
                &format!("must be between 1 and {max_extended}"),
                tuning.extended_states as f64,
            ));
        }
        let poly = CraPolynomial::new(tuning.order(), tuning.t, tuning.a0, tuning.alpha1)
            .map_err(|e| e.within(path))?;
        let mut lambda = [0.0; MAX_ESO_ORDER];
        lambda[..tuning.order()].copy_from_slice(&poly.monic_gains());
        let mut row_gain = [0.0; MAX_ESO_ORDER];
        for (i, g) in row_gain.iter_mut().enumerate().take(tuning.order()) {
            *g = lambda[tuning.order() - 1 - i];
        }
        Ok(Self {
            order: tuning.order(),
            lambda,
            row_gain,
            input_gain,
        })
    }

    /// The order n of the ESO (number of states).
    pub fn order(&self) -> usize {
        self.order
    }

    /// The gains λ_0..λ_{n−1} (37).
    pub fn gains(&self) -> &[f64] {
        &self.lambda[..self.order]
    }

    /// (28), lines 3–6, as ẋ = A x + B u with x = [ê_f2, ê_f3, ẑ_1, …, ẑ_m],
    /// u = [e_f2, τ].
    pub fn continuous(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = self.order;
        let mut a = DMatrix::zeros(n, n);
        let mut b = DMatrix::zeros(n, 2);
        for i in 0..n {
            let gain = self.lambda[n - 1 - i];
            a[(i, 0)] -= gain;
            if i + 1 < n {
                a[(i, i + 1)] += 1.0;
            }
            b[(i, 0)] = gain;
        }
        b[(1, 1)] = self.input_gain;
        (a, b)
    }

    /// One explicit-Euler step of length `h` of (28), lines 3–6:
    /// d/dt ê_f2 = ê_f3 + λ_{n−1} ẽ,
    /// d/dt ê_f3 = τ/Γ + ẑ_1 + λ_{n−2} ẽ,
    /// d/dt ẑ_i = ẑ_{i+1} + λ_{n−2−i} ẽ (i = 1..m−1),   d/dt ẑ_m = λ_0 ẽ,
    /// with ẽ = e_f2 − ê_f2 and τ the torque applied in this sample.
    ///
    /// The entries past the order must be zero (as every state the controller
    /// accepts has them); they stay zero.
    #[inline]
    pub fn advance(&self, state: &mut [f64; MAX_ESO_ORDER], e_f2: f64, tau: f64, h: f64) {
        *state = self.advanced(state, e_f2, tau, h);
    }

    /// [`Self::advance`] into a new state, `x` unchanged: every row as
    /// x_i + h·((x_{i+1} + u_i) + λ_{n−1−i}·ẽ), with u_1 = τ/Γ, u_i = 0 otherwise
    /// and x_n = 0, over the whole fixed array (the rows past the order give
    /// 0 + h·(0 + 0·ẽ) = 0), so that it runs without a branch.
    #[inline]
    pub fn advanced(&self, x: &[f64; MAX_ESO_ORDER], e_f2: f64, tau: f64, h: f64) -> [f64; MAX_ESO_ORDER] {
        let innovation = e_f2 - x[0];
        let mut input = [0.0; MAX_ESO_ORDER];
        input[1] = self.input_gain * tau;
        let mut next = [0.0; MAX_ESO_ORDER];
        for i in 0..MAX_ESO_ORDER {
            let above = if i + 1 < MAX_ESO_ORDER { x[i + 1] } else { 0.0 };
            next[i] = x[i] + h * ((above + input[i]) + self.row_gain[i] * innovation);
        }
        next
    }
}
