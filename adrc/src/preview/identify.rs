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
//!
//! # Coulomb friction: only where joint 2 slides
//!
//! A Coulomb joint, τ_f2 = c tanh(θ̇2/v), tells c only while it slides: stuck, its
//! friction is whatever holds it, anything in (−c, c). [`CoulombEstimator`]
//! therefore takes short windows (30 samples, one every 10) in which the rate of
//! joint 2 keeps one sign and |θ̇2| > 1.5 v throughout, and in each integrates the
//! joint-2 row once by parts, with φ = sin⁴(π (t − t0)/(t1 − t0)) and the rates from
//! fourth-order central differences of the angles:
//!
//! ```text
//! ∫ φ̇ p2 + ∫ φ ∂L/∂θ2  =  c ∫ φ tanh(θ̇2/v)   (n_w = c e_w),
//! ```
//!
//! and ĉ = Σ n_w e_w / Σ e_w². With a viscous term too, n_w = b d_w + c e_w with
//! d_w = ∫ φ θ̇2, and [`CoulombEstimator::estimate_with_viscous`] solves the 2 × 2
//! least squares for (b̂, ĉ), from windows that slide at different speeds.
//! [`CoulombEstimator::estimate_with_model_error`] adds the model's error δβ2 of
//! link 2's inertia as a third unknown (n_w is linear in β2, through
//! a_w = ∫ φ̇ (θ̇1 + θ̇2)), so that a wrong β2 or β3 is not read as friction. A long
//! window across a stick (the viscous estimator's)
//! takes the stuck joint's creep for friction: with the stuck probe of
//! docs/FRICTION.md it read c 9–26 % low. φ is sin⁴, not sin², so that φ̈ too vanishes
//! at the window's ends: the sum over the samples is then exact to O(h⁴), where with
//! sin² it read c 1 % low. The rates are differentiated angles: this is for exact or
//! encoder angles, not for noisy ones.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::{Betas, Schedule, Segment};

/// Samples in a window of [`CoulombEstimator`].
pub const COULOMB_WINDOW: usize = 30;
/// Samples between the starts of two windows of [`CoulombEstimator`].
pub const COULOMB_STRIDE: u64 = 10;
/// |θ̇2| / v above which a sample slides, for [`CoulombEstimator`].
pub const COULOMB_SLIDING: f64 = 1.5;
/// The angles a window needs: its own and two more on each side for the rates.
const COULOMB_HISTORY: usize = COULOMB_WINDOW + 5;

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

/// ∂L/∂θ2 = −β3 sin θ2 (θ̇1² + θ̇1 θ̇2) − G2(q) of the joint-2 row (module docs),
/// with `s2` = sin θ2 and the rates [θ̇1, θ̇2]: what both estimators integrate.
fn lagrangian_theta2(betas: &Betas, g: f64, theta1: f64, theta2: f64, s2: f64, rates: [f64; 2]) -> f64 {
    let [w1, w2] = rates;
    -betas.b3 * s2 * (w1 * w1 + w1 * w2) - betas.b5 * g * (theta1 + theta2).cos()
}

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
        let Betas { b2, b3, .. } = self.betas;
        let delta1 = theta1 - FRAC_PI_2;
        let (s2, c2) = theta2.sin_cos();
        let [_, w2] = rates;
        let dl_dtheta2 = lagrangian_theta2(&self.betas, self.g, theta1, theta2, s2, rates);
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

/// The running state of [`CoulombEstimator`]: the last angles, and the sums over the
/// windows taken so far. Zero ([`Default`]) at the start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoulombSums {
    /// The last angles [θ1, θ2], a ring indexed by the sample count.
    #[serde(with = "ring")]
    angles: [[f64; 2]; COULOMB_HISTORY],
    /// Samples seen.
    samples: u64,
    /// The normal equations of n_w on r_w = [e_w, d_w, a_w]: Coulomb's regressor,
    /// the viscous term's d_w = ∫ φ θ̇2, and β2's a_w. Σ r rᵀ and Σ n_w r. Each
    /// estimate takes the part of them it needs.
    normal: Matrix3<f64>,
    rhs: Vector3<f64>,
    /// Windows taken.
    windows: u32,
}

/// The regressors of [`CoulombSums`]' normal equations.
const REGRESSORS: u32 = 3;

impl Default for CoulombSums {
    fn default() -> Self {
        Self {
            angles: [[0.0; 2]; COULOMB_HISTORY],
            samples: 0,
            normal: Matrix3::zeros(),
            rhs: Vector3::zeros(),
            windows: 0,
        }
    }
}

impl CoulombSums {
    /// The windows in which joint 2 slid, so far.
    pub fn windows(&self) -> u32 {
        self.windows
    }

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        self.angles.iter().all(|a| a.iter().all(|v| v.is_finite()))
            && self.normal.iter().chain(self.rhs.iter()).all(|v| v.is_finite())
    }
}

/// (De)serializes the ring of [`CoulombSums`] as a sequence of its length (serde
/// derives arrays to 32 elements only).
mod ring {
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use super::COULOMB_HISTORY;

    type Ring = [[f64; 2]; COULOMB_HISTORY];

    pub fn serialize<S: Serializer>(ring: &Ring, serializer: S) -> Result<S::Ok, S::Error> {
        ring.as_slice().serialize(serializer)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Ring, D::Error> {
        let angles = Vec::<[f64; 2]>::deserialize(deserializer)?;
        let n = angles.len();
        angles
            .try_into()
            .map_err(|_| D::Error::invalid_length(n, &"the ring of the last angles"))
    }
}

/// The estimate of a joint-2 Coulomb friction c from the windows in which joint 2
/// slides (module docs). Like [`ViscousEstimator`] it keeps no state of its own.
#[derive(Debug, Clone, PartialEq)]
pub struct CoulombEstimator {
    betas: Betas,
    g: f64,
    sample_time: f64,
    velocity: f64,
}

impl CoulombEstimator {
    /// An estimator for the model β1..β5, gravity `g`, sample time `sample_time` and
    /// the Coulomb smoothing velocity `velocity` (v of c tanh(θ̇2/v), rad/s).
    pub fn new(betas: Betas, g: f64, sample_time: f64, velocity: f64) -> Self {
        Self {
            betas,
            g,
            sample_time,
            velocity,
        }
    }

    /// Adds the measured angles of the next sample to `sums`, and, every
    /// [`COULOMB_STRIDE`] samples, the window that ends two samples before them if
    /// joint 2 slid throughout it.
    pub fn update(&self, sums: &mut CoulombSums, theta1: f64, theta2: f64) {
        sums.angles[(sums.samples % COULOMB_HISTORY as u64) as usize] = [theta1, theta2];
        sums.samples += 1;
        let history = COULOMB_HISTORY as u64;
        if sums.samples < history || (sums.samples - history) % COULOMB_STRIDE != 0 {
            return;
        }
        // angle(j): the j-th of the last COULOMB_HISTORY samples, oldest first.
        let oldest = sums.samples - history;
        let angle = |j: usize| sums.angles[((oldest + j as u64) % history) as usize];
        let h = self.sample_time;
        let rate = |j: usize, i: usize| {
            (8.0 * (angle(j + 1)[i] - angle(j - 1)[i]) - (angle(j + 2)[i] - angle(j - 2)[i])) / (12.0 * h)
        };
        // The rates of the window's samples (sample i is angle(i + 2)), once.
        let rates: [[f64; 2]; COULOMB_WINDOW + 1] = std::array::from_fn(|i| [rate(i + 2, 0), rate(i + 2, 1)]);
        let sign = rates[0][1].signum();
        let slides = rates
            .iter()
            .all(|&[_, w2]| w2.abs() > COULOMB_SLIDING * self.velocity && w2.signum() == sign);
        if !slides {
            return;
        }
        let Betas { b2, b3, .. } = self.betas;
        let omega = PI / (COULOMB_WINDOW as f64 * h);
        let (mut n, mut e, mut d) = (0.0, 0.0, 0.0);
        // a_w = ∂n_w/∂β2: n_w is linear in β2.
        let mut a = 0.0;
        for (i, &[w1, w2]) in rates.iter().enumerate() {
            let (sin, cos) = (omega * i as f64 * h).sin_cos();
            let phi = sin.powi(4);
            let dphi = 4.0 * omega * sin.powi(3) * cos;
            let [theta1, theta2] = angle(i + 2);
            let (s2, c2) = theta2.sin_cos();
            let p2 = b2 * (w1 + w2) + b3 * c2 * w1;
            let dl_dtheta2 = lagrangian_theta2(&self.betas, self.g, theta1, theta2, s2, [w1, w2]);
            n += (dphi * p2 + phi * dl_dtheta2) * h;
            e += phi * (w2 / self.velocity).tanh() * h;
            d += phi * w2 * h;
            a += dphi * (w1 + w2) * h;
        }
        let r = Vector3::new(e, d, a);
        sums.normal += r * r.transpose();
        sums.rhs += r * n;
        sums.windows += 1;
    }

    /// ĉ (N·m) from `sums`, or None while joint 2 has not slid through a window.
    pub fn estimate(&self, sums: &CoulombSums) -> Option<f64> {
        (sums.windows > 0).then(|| sums.rhs[0] / sums.normal[(0, 0)])
    }

    /// (b̂, ĉ) (N·m·s/rad, N·m) of a joint 2 with viscous and Coulomb friction from
    /// the same windows, n_w = b d_w + c e_w with d_w = ∫ φ θ̇2, by least squares; or
    /// None while the windows cannot tell the two apart: fewer than two, or a
    /// normal matrix whose determinant is below 10⁻⁶ of the product of its diagonal
    /// (the windows' rates nearly in proportion to their tanh, as where every window
    /// slides at one speed).
    pub fn estimate_with_viscous(&self, sums: &CoulombSums) -> Option<(f64, f64)> {
        let (m, [ne, nd, _]) = (&sums.normal, sums.rhs.into());
        let (ee, de, dd) = (m[(0, 0)], m[(0, 1)], m[(1, 1)]);
        let det = dd * ee - de * de;
        let separable = sums.windows >= 2 && det > 1e-6 * dd * ee;
        separable.then(|| ((nd * ee - ne * de) / det, (ne * dd - nd * de) / det))
    }
}

impl CoulombEstimator {
    /// (b̂, ĉ) as [`Self::estimate_with_viscous`], with an error δβ2 of the model's
    /// β2 (link 2's inertia about its joint) as a third unknown. n_w is linear in
    /// β2, with the regressor a_w = ∫ φ̇ (θ̇1 + θ̇2), so the windows' least squares
    /// n_w = c e_w + b d_w − δβ2 a_w is not led to read an error of joint 2's
    /// inertia as friction. Near upright β3 enters n_w through nearly the same
    /// regressor (β3 cos θ2 θ̇1), and its error is taken up too. None with fewer
    /// than three windows, or while the normal matrix is singular.
    pub fn estimate_with_model_error(&self, sums: &CoulombSums) -> Option<(f64, f64)> {
        if sums.windows < REGRESSORS {
            return None;
        }
        let m = &sums.normal;
        // Scaled to a unit diagonal: the regressors differ by orders of magnitude.
        let scale = Vector3::from_fn(|i, _| m[(i, i)].sqrt());
        if !scale.iter().all(|s| *s > 0.0) {
            return None;
        }
        let scaled = Matrix3::from_fn(|i, j| m[(i, j)] / (scale[i] * scale[j]));
        let rhs = Vector3::from_fn(|i, _| sums.rhs[i] / scale[i]);
        let x = scaled.cholesky()?.solve(&rhs);
        Some((x[1] / scale[1], x[0] / scale[0]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{rk4, Friction, Pendubot};

    /// The estimator and its sums for a plant with joint-2 viscous friction `b` and
    /// Coulomb friction `c`, driven from the upright rest by
    /// τ1 = `amplitude` sin(2π t / 0.4 s) over 0.8 s.
    fn driven(b: f64, c: f64, amplitude: f64) -> (CoulombEstimator, CoulombSums) {
        driven_with(b, c, amplitude, 1.0)
    }

    /// [`driven`] on a plant whose β2 is the model's times `b2_scale`.
    fn driven_with(b: f64, c: f64, amplitude: f64, b2_scale: f64) -> (CoulombEstimator, CoulombSums) {
        let params = crate::PhysicalParams::default();
        let friction = Friction {
            viscous: [0.0, b],
            coulomb: [0.0, c],
            coulomb_velocity: 0.01,
        };
        let mut betas = params.betas();
        betas.b2 *= b2_scale;
        let plant = Pendubot::from_betas(betas, params.g, friction);
        let (mut x, tau_rest) = plant.upright_rest(0.0);
        let estimator = CoulombEstimator::new(params.betas(), params.g, 1e-3, 0.01);
        let mut sums = CoulombSums::default();
        for k in 0..800 {
            estimator.update(&mut sums, x[0], x[1]);
            let tau = tau_rest + amplitude * (std::f64::consts::TAU * f64::from(k) * 1e-3 / 0.4).sin();
            rk4(&plant, &mut x, tau, 0.0, 1e-3, 4);
        }
        (estimator, sums)
    }

    /// ĉ and the windows taken, for a plant with joint-2 Coulomb friction `c` only.
    fn estimate(c: f64, amplitude: f64) -> (Option<f64>, u32) {
        let (estimator, sums) = driven(0.0, c, amplitude);
        (estimator.estimate(&sums), sums.windows())
    }

    #[test]
    fn an_error_of_beta2_is_not_read_as_friction() {
        // A frictionless joint 2 of β2 × 0.8: the two-regressor least squares reads
        // the inertia's error as viscous friction, the three-regressor one does not.
        let (estimator, sums) = driven_with(0.0, 0.0, 1.5, 0.8);
        let (b_two, _) = estimator.estimate_with_viscous(&sums).unwrap();
        let (b_hat, c_hat) = estimator.estimate_with_model_error(&sums).unwrap();
        assert!(b_two.abs() > 0.001, "b̂ of two regressors {b_two}");
        assert!(
            b_hat.abs() < 0.1 * b_two.abs(),
            "b̂ {b_hat}, two regressors {b_two}"
        );
        assert!(c_hat.abs() < 2e-4, "ĉ {c_hat}");
        // And the frictions themselves still come out, with the model exact.
        for (b, c) in [(0.012, 0.0304), (0.024, 0.0038)] {
            let (estimator, sums) = driven(b, c, 1.5);
            let (b_hat, c_hat) = estimator.estimate_with_model_error(&sums).unwrap();
            assert!((b_hat - b).abs() < 0.01 * b, "b = {b}, c = {c}: b̂ = {b_hat}");
            assert!((c_hat - c).abs() < 0.01 * c, "b = {b}, c = {c}: ĉ = {c_hat}");
        }
    }

    #[test]
    fn viscous_and_coulomb_friction_together_are_told_apart() {
        for (b, c) in [(0.012, 0.0304), (0.024, 0.0038), (0.0024, 0.076)] {
            let (estimator, sums) = driven(b, c, 1.5);
            let (b_hat, c_hat) = estimator.estimate_with_viscous(&sums).expect("separable windows");
            assert!((b_hat - b).abs() < 0.01 * b, "b = {b}, c = {c}: b̂ = {b_hat}");
            assert!((c_hat - c).abs() < 0.01 * c, "b = {b}, c = {c}: ĉ = {c_hat}");
            // The Coulomb-only estimate takes the viscous torque for Coulomb's.
            let alone = estimator.estimate(&sums).unwrap();
            assert!(
                (alone - c).abs() > 0.05 * c,
                "b = {b}, c = {c}: ĉ alone = {alone}"
            );
        }
        // Coulomb friction alone: b̂ ≈ 0.
        let (estimator, sums) = driven(0.0, 0.0304, 1.5);
        let (b_hat, c_hat) = estimator.estimate_with_viscous(&sums).unwrap();
        assert!(
            b_hat.abs() < 1e-4 && (c_hat - 0.0304).abs() < 1e-4 * 3.0,
            "b̂ {b_hat}, ĉ {c_hat}"
        );
    }

    #[test]
    fn a_sliding_joint_gives_its_coulomb_friction() {
        for c in [0.0038, 0.0304, 0.076, 0.12] {
            let (c_hat, windows) = estimate(c, 1.0);
            let c_hat = c_hat.expect("windows in which joint 2 slides");
            assert!(windows >= 10, "c = {c}: {windows} windows");
            assert!((c_hat - c).abs() < 0.002 * c, "c = {c}: ĉ = {c_hat}");
        }
    }

    #[test]
    fn a_stuck_joint_gives_no_estimate() {
        // τ1 of 0.05 N·m asks at most about 0.01 N·m of joint 2, below its 0.076.
        assert_eq!(estimate(0.076, 0.05), (None, 0));
    }
}
