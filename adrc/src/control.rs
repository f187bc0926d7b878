//! The control law (38) with the gains of (40).

use serde::{Deserialize, Serialize};

use crate::ConfigError;

/// Tuning of the closed-loop polynomial (40): (s² + 2ζ_c ω_c s + ω_c²)².
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlTuning {
    /// Damping ratio ζ_c.
    pub zeta_c: f64,
    /// Natural frequency ω_c (rad/s).
    pub omega_c: f64,
}

impl Default for ControlTuning {
    /// The paper's tuning: ζ_c = 0.9, ω_c = 6.3.
    fn default() -> Self {
        Self {
            zeta_c: 0.9,
            omega_c: 6.3,
        }
    }
}

/// κ_0..κ_3 of s⁴ + κ_3 s³ + κ_2 s² + κ_1 s + κ_0 (40).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlGains {
    /// κ_0..κ_3, lowest power first.
    pub kappa: [f64; 4],
}

impl ControlGains {
    /// The coefficients of (s² + 2ζ_cω_c s + ω_c²)²: κ0 = ω_c⁴, κ1 = 4ζ_cω_c³,
    /// κ2 = 2ω_c² + 4ζ_c²ω_c² (ERRATA.md: the printed "ω_c² + 4ζ_c²ω_c²" drops a
    /// factor 2), κ3 = 4ζ_cω_c (printed as "κ4"). `path` prefixes the key.
    pub fn new(tuning: &ControlTuning, path: &str) -> Result<Self, ConfigError> {
        ConfigError::require_positive(path, &[("zeta_c", tuning.zeta_c), ("omega_c", tuning.omega_c)])?;
        let (z, w) = (tuning.zeta_c, tuning.omega_c);
        Ok(Self {
            kappa: [
                w.powi(4),
                4.0 * z * w.powi(3),
                2.0 * w * w + 4.0 * z * z * w * w,
                4.0 * z * w,
            ],
        })
    }

    /// (38): τ_δ1 = −Γ [κ3 ê_f3 + κ2 e_f2 + κ1 ê_f1 + κ0 e_f0 + ẑ_1], with the
    /// measured e_f0, e_f2 in place of their estimates.
    #[inline]
    pub fn torque(&self, gamma: f64, e_f0: f64, e1_hat: f64, e_f2: f64, e3_hat: f64, z1_hat: f64) -> f64 {
        let [k0, k1, k2, k3] = self.kappa;
        -gamma * (k3 * e3_hat + k2 * e_f2 + k1 * e1_hat + k0 * e_f0 + z1_hat)
    }
}
