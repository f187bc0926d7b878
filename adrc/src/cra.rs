//! Characteristic ratio assignment (Kim), (32)–(37), as read in ERRATA.md.
//!
//! For p(s) = a_n sⁿ + … + a_1 s + a_0 (32) the characteristic ratios are
//! α_i = a_i² / (a_{i−1} a_{i+1}), i = 1..n−1, and the generalised time constant is
//! T = a_1/a_0. Choosing α_1 > 2 (33) and α_k by (34) gives a Hurwitz polynomial.

use std::f64::consts::PI;

use crate::ConfigError;

/// The result of characteristic ratio assignment for order n.
#[derive(Debug, Clone, PartialEq)]
pub struct CraPolynomial {
    /// Coefficients a_0..a_n of (32), lowest power first (length n + 1).
    pub coefficients: Vec<f64>,
    /// The characteristic ratios α_1..α_{n−1} of (34) (length n − 1).
    pub ratios: Vec<f64>,
}

impl CraPolynomial {
    /// Builds p(s) of order `n` from the generalised time constant `t`, `a0` and
    /// `alpha1`.
    ///
    /// (35): a_1 = a_0 T. (36), corrected in ERRATA.md (the printed "Γ a_0" is a
    /// misprint): a_i = a_0 Tⁱ / (α_{i−1} α_{i−2}² ⋯ α_1^{i−1}), i = 2..n.
    pub fn new(n: usize, t: f64, a0: f64, alpha1: f64) -> Result<Self, ConfigError> {
        if n < 2 {
            return Err(ConfigError::new("order", "must be at least 2", n as f64));
        }
        if !(t.is_finite() && t > 0.0) {
            return Err(ConfigError::new("T", "must be positive and finite", t));
        }
        if !(a0.is_finite() && a0 > 0.0) {
            return Err(ConfigError::new("a0", "must be positive and finite", a0));
        }
        if !(alpha1.is_finite() && alpha1 > 2.0) {
            return Err(ConfigError::new(
                "alpha1",
                "must be finite and greater than 2 (condition (33))",
                alpha1,
            ));
        }
        let ratios = ratios(n, alpha1);
        let mut coefficients = Vec::with_capacity(n + 1);
        coefficients.push(a0);
        coefficients.push(a0 * t);
        for i in 2..=n {
            // Product α_{i−1}¹ α_{i−2}² ⋯ α_1^{i−1}: α_j appears with power i − j.
            let denominator: f64 = (1..i).map(|j| ratios[j - 1].powi((i - j) as i32)).product();
            coefficients.push(a0 * t.powi(i as i32) / denominator);
        }
        if let Some(bad) = coefficients.iter().find(|c| !(c.is_finite() && **c > 0.0)) {
            return Err(ConfigError::new(
                "T",
                "gives polynomial coefficients that overflow or underflow f64",
                *bad,
            ));
        }
        Ok(Self { coefficients, ratios })
    }

    /// The order n of the polynomial.
    pub fn order(&self) -> usize {
        self.coefficients.len() - 1
    }

    /// (37): the monic gains λ_j = a_j / a_n, j = 0..n−1 (lowest power first).
    pub fn monic_gains(&self) -> Vec<f64> {
        let an = self.coefficients[self.order()];
        self.coefficients[..self.order()].iter().map(|a| a / an).collect()
    }

    /// The characteristic ratios a_i²/(a_{i−1}a_{i+1}), i = 1..n−1, recomputed from
    /// the coefficients.
    pub fn measured_ratios(&self) -> Vec<f64> {
        let a = &self.coefficients;
        (1..self.order())
            .map(|i| a[i] * a[i] / (a[i - 1] * a[i + 1]))
            .collect()
    }

    /// The generalised time constant a_1/a_0.
    pub fn time_constant(&self) -> f64 {
        self.coefficients[1] / self.coefficients[0]
    }
}

/// (34): α_k = (sin(kπ/n) + sin(π/n)) / (2 sin(kπ/n)) · α_1 for k = 2..n−1, with α_1
/// itself first. Returns α_1..α_{n−1}.
fn ratios(n: usize, alpha1: f64) -> Vec<f64> {
    let nf = n as f64;
    let s1 = (PI / nf).sin();
    std::iter::once(alpha1)
        .chain((2..n).map(|k| {
            let sk = (k as f64 * PI / nf).sin();
            (sk + s1) / (2.0 * sk) * alpha1
        }))
        .collect()
}
