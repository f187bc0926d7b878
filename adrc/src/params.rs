//! Physical parameters of the Pendubot and the minimal parameter set β1..β5
//! (Section II-A of the paper).

use serde::{Deserialize, Serialize};

/// Physical parameters of the two links (SI units).
///
/// Defaults are the rig of Section V. ERRATA.md: the printed "I_1 = 0.33 m" is `l1`,
/// and the centres of mass sit at mid-link (`lc1 = l1/2`, `lc2 = l2/2`); I2 = 0.0036
/// ≈ m2·l2²/12 confirms a uniform rod with the inertia about its centre of mass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicalParams {
    /// Mass of link 1 (kg).
    pub m1: f64,
    /// Length of link 1 (m).
    pub l1: f64,
    /// Distance from joint 1 to the centre of mass of link 1 (m).
    pub lc1: f64,
    /// Moment of inertia of link 1 about its centre of mass (kg·m²).
    #[serde(rename = "I1")]
    pub i1: f64,
    /// Mass of link 2 (kg).
    pub m2: f64,
    /// Length of link 2 (m).
    pub l2: f64,
    /// Distance from joint 2 to the centre of mass of link 2 (m).
    pub lc2: f64,
    /// Moment of inertia of link 2 about its centre of mass (kg·m²).
    #[serde(rename = "I2")]
    pub i2: f64,
    /// Gravitational acceleration (m/s²).
    pub g: f64,
}

impl Default for PhysicalParams {
    fn default() -> Self {
        let l1 = 0.33;
        let l2 = 0.55;
        Self {
            m1: 1.64,
            l1,
            lc1: l1 / 2.0,
            i1: 0.0481,
            m2: 0.141,
            l2,
            lc2: l2 / 2.0,
            i2: 0.0036,
            g: 9.81,
        }
    }
}

/// The minimal parameter set of the model (1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Betas {
    /// β1 = m1·lc1² + m2·l1² + I1
    pub b1: f64,
    /// β2 = m2·lc2² + I2
    pub b2: f64,
    /// β3 = m2·l1·lc2
    pub b3: f64,
    /// β4 = m1·lc1 + m2·l1
    pub b4: f64,
    /// β5 = m2·lc2
    pub b5: f64,
}

impl PhysicalParams {
    /// β1..β5 of Section II-A.
    pub fn betas(&self) -> Betas {
        let p = self;
        Betas {
            b1: p.m1 * p.lc1 * p.lc1 + p.m2 * p.l1 * p.l1 + p.i1,
            b2: p.m2 * p.lc2 * p.lc2 + p.i2,
            b3: p.m2 * p.l1 * p.lc2,
            b4: p.m1 * p.lc1 + p.m2 * p.l1,
            b5: p.m2 * p.lc2,
        }
    }
}
