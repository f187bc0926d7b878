//! Identification of the joint-2 viscous coefficient b from a short probe, by
//! modulating functions: no derivative of a measured angle is taken, so position
//! noise averages out instead of being amplified.
//!
//! # Equations
//!
//! Before any push, joint 2 obeys Lagrange's equation with its friction b θ̇2:
//!
//! ```text
//! ṗ2 − ∂L/∂θ2 = −b θ̇2,   p2 = ∂L/∂θ̇2 = β2 (θ̇1 + θ̇2) + β3 cos θ2 θ̇1,
//! ∂L/∂θ2 = −β3 sin θ2 (θ̇1² + θ̇1 θ̇2) − G2(q).
//! ```
//!
//! Multiply by a test function φ that vanishes with φ̇ at both ends of a window
//! [t0, t1] (here φ = sin²(π (t − t0)/(t1 − t0))) and integrate by parts. With
//! cos θ2 θ̇1 = d/dt (cos θ2 θ_δ1) + sin θ2 θ̇2 θ_δ1 (θ_δ1 = θ1 − π/2):
//!
//! ```text
//! ∫ φ̈ [β2 (θ1 + θ2) + β3 cos θ2 θ_δ1] − ∫ φ̇ β3 sin θ2 θ_δ1 θ̇2 − ∫ φ ∂L/∂θ2  =  b ∫ φ̇ θ2 .
//! ```
//!
//! The angles enter through φ̈, φ and G2 only; the rates (an estimate) only in the
//! terms with sin θ2, small near upright. Each window gives n_i = b d_i; b̂ is the
//! least-squares Σ n_i d_i / Σ d_i². The windows must see θ2 move (d_i ≠ 0): a
//! rest-to-rest probe of the flat output and back, with one window on each move (a
//! window over both would give d = 0 by symmetry).

use std::f64::consts::{FRAC_PI_2, PI};

use crate::{Betas, Schedule, Segment};

/// The probe: f* from its rest to `amplitude` over `up`, and back over `down`
/// (s), before the schedule's first move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    /// The excursion of the flat output (rad).
    pub amplitude: f64,
    /// Start and end of the move out (s).
    pub up: (f64, f64),
    /// Start and end of the move back (s).
    pub down: (f64, f64),
    /// The estimator's windows (s), one on each move.
    pub windows: [(f64, f64); 2],
    /// When the estimate is taken (s): the tracker for it is built from then on.
    pub decision: f64,
    /// When the tracker for the estimate takes over from the probe's (s); the
    /// schedule must rest until then.
    pub takeover: f64,
}

impl Default for Probe {
    /// 0.03 rad out over [0.3, 1.3] s and back over [1.3, 2.3] s, windows
    /// [0.2, 1.35] and [1.25, 2.6] s, the decision at 2.8 s and the takeover at
    /// 3.2 s: before the paper's first move at 3.5 s, whose preview starts after
    /// it (the first move leaves upright, where f has no zeros).
    fn default() -> Self {
        Self {
            amplitude: 0.03,
            up: (0.3, 1.3),
            down: (1.3, 2.3),
            windows: [(0.2, 1.35), (1.25, 2.6)],
            decision: 2.8,
            takeover: 3.2,
        }
    }
}

impl Probe {
    /// The probe as a schedule from the rest `initial` (rad).
    pub fn schedule(&self, initial: f64) -> Schedule {
        Schedule {
            initial,
            segments: vec![
                Segment {
                    start: self.up.0,
                    end: self.up.1,
                    target: initial + self.amplitude,
                },
                Segment {
                    start: self.down.0,
                    end: self.down.1,
                    target: initial,
                },
            ],
        }
    }
}

/// The running integrals n_i and d_i of the module docs, window by window: the
/// estimator's whole state, kept by its caller.
pub type WindowSums = [[f64; 2]; 2];

/// The estimate of b from the probe's windows (module docs). It keeps no state:
/// the sums are the caller's ([`WindowSums`], zero at the start).
#[derive(Debug, Clone, PartialEq)]
pub struct ViscousEstimator {
    betas: Betas,
    g: f64,
    sample_time: f64,
    windows: [(f64, f64); 2],
}

impl ViscousEstimator {
    /// An estimator for the model β1..β5, gravity `g`, sample time `sample_time`,
    /// over the probe's windows.
    pub fn new(betas: Betas, g: f64, sample_time: f64, probe: &Probe) -> Self {
        Self {
            betas,
            g,
            sample_time,
            windows: probe.windows,
        }
    }

    /// Adds the sample at `t` to `sums`: the measured angles and the estimated rates
    /// [θ̇1, θ̇2] (rectangle rule).
    pub fn update(&self, sums: &mut WindowSums, t: f64, theta1: f64, theta2: f64, rates: [f64; 2]) {
        let Betas { b2, b3, b5, .. } = self.betas;
        let delta1 = theta1 - FRAC_PI_2;
        let (s2, c2) = theta2.sin_cos();
        let [w1, w2] = rates;
        let g2 = b5 * self.g * (theta1 + theta2).cos();
        let dl_dtheta2 = -b3 * s2 * (w1 * w1 + w1 * w2) - g2;
        let q = b2 * (theta1 + theta2) + b3 * c2 * delta1;
        for (&(t0, t1), [n, d]) in self.windows.iter().zip(sums.iter_mut()) {
            if !(t0..=t1).contains(&t) {
                continue;
            }
            let omega = PI / (t1 - t0);
            let a = omega * (t - t0);
            let phi = a.sin().powi(2);
            let dphi = omega * (2.0 * a).sin();
            let ddphi = 2.0 * omega * omega * (2.0 * a).cos();
            *n += (ddphi * q - dphi * b3 * s2 * delta1 * w2 - phi * dl_dtheta2) * self.sample_time;
            *d += dphi * theta2 * self.sample_time;
        }
    }

    /// b̂ (N·m·s/rad) from `sums`, or None while the windows have seen no motion of
    /// θ2.
    pub fn estimate(&self, sums: &WindowSums) -> Option<f64> {
        let (n, d) = sums
            .iter()
            .fold((0.0, 0.0), |(n, d), [wn, wd]| (n + wn * wd, d + wd * wd));
        (d > 0.0).then(|| n / d)
    }
}
