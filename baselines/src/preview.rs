//! `preview`: a tracker that uses the schedule's future. The reference state x*(t)
//! and torque τ*(t) are the stable inversion of the nonlinear model (1) for the flat
//! output's schedule f*(t), and a time-varying LQR tracks them, with a Kalman-gain
//! velocity estimator: positions only, 1 ms, the torque limit of the suite. It is the
//! experiment of docs/FRICTION.md ("What the schedule's future buys"): given the
//! joint-2 viscous coefficient b of the plant, it tracks the schedule through every
//! viscous row of the suite; given a wrong one, it does not.
//!
//! # Equations
//!
//! **Stable inversion.** Hold f = c_f1 θ_δ1 + θ_δ2 (6) on f*(t) exactly:
//! θ_δ2 = f* − c_f1 θ_δ1, θ̇2 = ḟ* − c_f1 θ̇1, θ̈2 = f̈* − c_f1 θ̈1. The passive row of
//! (1), with the model's joint-2 friction τ_f2(θ̇2),
//!
//! ```text
//! [M(θ2) q̈ + C(q, q̇) q̇ + G(q)]_2 + τ_f2(θ̇2) = 0,
//! ```
//!
//! then becomes a second-order equation in θ1(t) alone (c_f1 β2 = β2 + β3):
//!
//! ```text
//! −β3 (1 − cos θ2) θ̈1 + β2 f̈* + β3 sin θ2 θ̇1² + G2(q) + τ_f2(θ̇2) = 0.
//! ```
//!
//! At a rest with link 2 upright and θ2 ≠ 0 its tangent is ε θ̈_δ1 = κ θ_δ1 with
//! ε = β3 (1 − cos θ2) and κ = gβ5 (c_f1 − 1) > 0: a saddle, the pair of zeros
//! ±√(κ/ε) of τ1 → f (±11.8 rad/s at the schedule's rests θ_δ1 = ±π/5, where
//! the paper's upright design has none), and a viscous b adds the zero 0.180/b of
//! docs/FRICTION.md. A causal controller of f must live with the right-half-plane one;
//! with the whole schedule known, the bounded solution is the one of the two-point
//! boundary-value problem with θ_δ1 at its rest value f*/(c_f1 − 1) at both ends of
//! the horizon (stable inversion, Devasia, Chen and Paden, IEEE TAC 41(7), 1996).
//! It is discretised by central differences at the sample instants t_k = k T_s and
//! solved by Newton's method (the Jacobian is tridiagonal). Then
//! τ*_k = [M q̈ + C q̇ + G]_1 + τ_f1 at the reference.
//!
//! **TV-LQR.** Φ_k, Ψ_k: the zero-order hold of the tangent linearisation at
//! (x*_k, τ*_k) to third order in T_s; P_N the DARE solution at the final rest;
//! K_k = (R + Ψ_kᵀ P_{k+1} Ψ_k)⁻¹ Ψ_kᵀ P_{k+1} Φ_k and
//! P_k = Q + Φ_kᵀ P_{k+1} (Φ_k − Ψ_k K_k), for Σ δx_kᵀ Q δx_k + R δτ_k² with
//! δx = x − x*, x = [θ1, θ2, θ̇1, θ̇2], and Q = diag(q) + q_f c_fᵀ c_f (a weight on
//! the flat output's deviation).
//!
//! **Estimator** (current-estimate Kalman form, as [`crate::lqr`]) on [δx; d1], d1 a
//! torque disturbance at joint 1 (a random walk, the extended state of an ESO): with
//! y_k the measured angles less the reference's, x̄_k = x̂_k + M (y_k − C x̂_k) and
//! x̂_{k+1} = [Φ_k δx̄_k + Ψ_k (τ_k − τ*_k + d̄1_k); d̄1_k], M the steady-state gain
//! of the augmented pair at the first reference point. **Law:**
//! τ_k = sat(τ*_k − K_k δx̄_k − d̄1_k). The estimate of d1 takes up what is matched
//! (joint-1 friction, an error of β4's gravity torque); joint-2 friction is not
//! matched, and only the inversion can take it into account.
//!
//! The model is the controller's (`[controller.model]`), never the plant's; the only
//! knowledge of friction is the one it is given ([`PreviewLqr::new`]'s `friction`).

use std::f64::consts::FRAC_PI_2;

use nalgebra::{DMatrix, Matrix2x4, Matrix4, RowVector4, SMatrix, SVector, Vector2, Vector4};

use adrc::{Measurement, PhysicalParams, Sample, Schedule};
use lockstep::{ControllerLink, LinkError};
use plant::{Friction, Pendubot, State};

use crate::riccati::{dare, kalman_gain, RiccatiError};

/// Newton iterations of the stable inversion, at most.
const NEWTON_ITERATIONS: usize = 60;
/// The Newton step is scaled down so that no θ1 moves by more than this (rad).
const NEWTON_MAX_STEP: f64 = 0.05;
/// Convergence: the passive row's largest residual (N·m).
const NEWTON_TOLERANCE: f64 = 1e-10;

/// Why the preview tracker could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PreviewError {
    /// The model has no flat linearisation.
    #[error(transparent)]
    Model(#[from] adrc::ModelError),
    /// A Riccati equation has no solution.
    #[error(transparent)]
    Riccati(#[from] RiccatiError),
    /// The schedule is not at rest where the inversion needs it.
    #[error("the schedule must be at rest at t = {0} s (the ends of the inversion's horizon)")]
    NotAtRest(f64),
    /// The horizon is not a positive number of samples.
    #[error("the horizon ({horizon} s) must be positive and finite, at sample time {sample_time} s")]
    Horizon {
        /// The horizon (s).
        horizon: f64,
        /// The sample time (s).
        sample_time: f64,
    },
    /// Newton's method did not converge.
    #[error("the stable inversion did not converge: largest residual {0:e} N·m after {NEWTON_ITERATIONS} iterations")]
    NoConvergence(f64),
}

/// The reference of the stable inversion at the sample instants t_k = k T_s,
/// k = 0..=N.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// x*_k = [θ1, θ2, θ̇1, θ̇2] (rad, rad/s).
    pub states: Vec<State>,
    /// τ*_k (N·m).
    pub torques: Vec<f64>,
    /// f*(t_k) of the schedule (rad).
    pub flat: Vec<f64>,
    /// The largest residual of the passive row at convergence (N·m).
    pub residual: f64,
}

impl Reference {
    /// The index of sample `k`: k itself, or the last point after the horizon.
    pub fn index(&self, k: u64) -> usize {
        let last = self.states.len() - 1;
        usize::try_from(k).map_or(last, |k| k.min(last))
    }
}

/// The passive row's residual and joint 1's torque at θ1 with rate `w1` and
/// acceleration `a1`, θ2 from the flat output (`f`: f* and its derivatives).
fn rows(model: &Pendubot, c_f1: f64, f: &[f64; 5], theta1: f64, w1: f64, a1: f64) -> (Vector2<f64>, State) {
    let theta2 = f[0] - c_f1 * (theta1 - FRAC_PI_2);
    let w2 = f[1] - c_f1 * w1;
    let a2 = f[2] - c_f1 * a1;
    let rates = [w1, w2];
    let friction = model.friction().torque(rates);
    let r = model.mass_matrix(theta2) * Vector2::new(a1, a2)
        + model.coriolis_matrix(theta2, rates) * Vector2::new(w1, w2)
        + model.gravity(theta1, theta2)
        + Vector2::new(friction[0], friction[1]);
    (r, [theta1, theta2, w1, w2])
}

/// The stable inversion of the model `params` with joint friction `friction`
/// for `schedule` over [0, `horizon`] at `sample_time` (module docs). The schedule
/// must be at rest at both ends.
pub fn stable_inversion(
    params: &PhysicalParams,
    friction: Friction,
    schedule: &Schedule,
    sample_time: f64,
    horizon: f64,
) -> Result<Reference, PreviewError> {
    let h = sample_time;
    let steps = horizon / h;
    if !(steps.is_finite() && steps >= 2.0) {
        return Err(PreviewError::Horizon { horizon, sample_time });
    }
    let n = steps.round() as usize;
    let model = &Pendubot::new(params, friction);
    let b = params.betas();
    // (6) in closed form. `adrc::Linearization` computes the same coefficient
    // numerically; it differs in the last bits, and the reference is kept as it was
    // first measured.
    let c_f1 = (b.b2 + b.b3) / b.b2;
    let f: Vec<[f64; 5]> = (0..=n)
        .map(|k| schedule.evaluate(k as f64 * h).derivatives)
        .collect();
    for (k, t) in [(0, 0.0), (n, n as f64 * h)] {
        if f[k][1..].iter().any(|d| *d != 0.0) {
            return Err(PreviewError::NotAtRest(t));
        }
    }
    // The first guess: the linear parametrisation (12), β2 f̈ = gβ5 (θ_δ1 + θ_δ2).
    let g = params.g;
    let mut theta1: Vec<f64> = f
        .iter()
        .map(|f| FRAC_PI_2 + (f[0] - b.b2 * f[2] / (g * b.b5)) / (c_f1 - 1.0))
        .collect();
    let largest = newton(model, c_f1, &f, h, &mut theta1);
    if largest.is_nan() || largest >= NEWTON_TOLERANCE {
        return Err(PreviewError::NoConvergence(largest));
    }
    let mut reference = Reference {
        states: Vec::with_capacity(n + 1),
        torques: Vec::with_capacity(n + 1),
        flat: f.iter().map(|f| f[0]).collect(),
        residual: largest,
    };
    for k in 0..=n {
        // The ends are at rest: their neighbours outside the horizon equal them.
        let t = if k == 0 || k == n {
            [theta1[k]; 3]
        } else {
            [theta1[k - 1], theta1[k], theta1[k + 1]]
        };
        let (w1, a1) = differences(t, h);
        let (r, x) = rows(model, c_f1, &f[k], theta1[k], w1, a1);
        reference.states.push(x);
        reference.torques.push(r[0]);
    }
    Ok(reference)
}

/// The passive row's residual at every interior sample for θ1 = `theta1`.
fn residuals(model: &Pendubot, c_f1: f64, f: &[[f64; 5]], h: f64, theta1: &[f64]) -> Vec<f64> {
    let n = theta1.len() - 1;
    let mut r = vec![0.0; n + 1];
    for k in 1..n {
        r[k] = passive_residual(model, c_f1, &f[k], h, [theta1[k - 1], theta1[k], theta1[k + 1]]);
    }
    r
}

/// θ̇1 and θ̈1 at a sample from θ1 at k − 1, k, k + 1 (central differences).
fn differences(t: [f64; 3], h: f64) -> (f64, f64) {
    ((t[2] - t[0]) / (2.0 * h), (t[2] - 2.0 * t[1] + t[0]) / (h * h))
}

/// The passive row at sample k from θ1 at k − 1, k, k + 1.
fn passive_residual(model: &Pendubot, c_f1: f64, f: &[f64; 5], h: f64, t: [f64; 3]) -> f64 {
    let (w1, a1) = differences(t, h);
    rows(model, c_f1, f, t[1], w1, a1).0[1]
}

fn largest_of(r: &[f64]) -> f64 {
    r.iter()
        .fold(0.0_f64, |m, v| if v.is_nan() { f64::NAN } else { m.max(v.abs()) })
}

/// Newton's method on the passive row for θ1 at the interior samples (the ends
/// stay), each step scaled to move no θ1 by more than [`NEWTON_MAX_STEP`]. Returns
/// the largest residual at the end (N·m).
fn newton(model: &Pendubot, c_f1: f64, f: &[[f64; 5]], h: f64, theta1: &mut [f64]) -> f64 {
    let n = theta1.len() - 1;
    let (mut lower, mut diag, mut upper) = (vec![0.0; n + 1], vec![1.0; n + 1], vec![0.0; n + 1]);
    let mut r = residuals(model, c_f1, f, h, theta1);
    let mut largest = largest_of(&r);
    for _ in 0..NEWTON_ITERATIONS {
        if largest.is_nan() || largest < NEWTON_TOLERANCE {
            break;
        }
        for k in 1..n {
            let t = [theta1[k - 1], theta1[k], theta1[k + 1]];
            let e = 1e-7;
            for (j, slot) in [&mut lower[k], &mut diag[k], &mut upper[k]]
                .into_iter()
                .enumerate()
            {
                let mut d = t;
                d[j] += e;
                *slot = (passive_residual(model, c_f1, &f[k], h, d) - r[k]) / e;
            }
        }
        let rhs: Vec<f64> = r.iter().map(|v| -v).collect();
        let step = solve_tridiagonal(&lower, &diag, &upper, &rhs);
        let biggest = step.iter().fold(0.0_f64, |m, s| m.max(s.abs()));
        let scale = if biggest > NEWTON_MAX_STEP {
            NEWTON_MAX_STEP / biggest
        } else {
            1.0
        };
        for (t, s) in theta1.iter_mut().zip(&step) {
            *t += scale * s;
        }
        r = residuals(model, c_f1, f, h, theta1);
        largest = largest_of(&r);
    }
    largest
}

/// Solves the tridiagonal system with sub-, main and super-diagonals `lower`,
/// `diag`, `upper` and right-hand side `rhs` (Thomas' algorithm; the system of the
/// inversion is diagonally dominant).
fn solve_tridiagonal(lower: &[f64], diag: &[f64], upper: &[f64], rhs: &[f64]) -> Vec<f64> {
    let n = diag.len();
    let (mut c, mut d) = (vec![0.0; n], vec![0.0; n]);
    c[0] = upper[0] / diag[0];
    d[0] = rhs[0] / diag[0];
    for k in 1..n {
        let m = diag[k] - lower[k] * c[k - 1];
        c[k] = upper[k] / m;
        d[k] = (rhs[k] - lower[k] * d[k - 1]) / m;
    }
    let mut x = vec![0.0; n];
    x[n - 1] = d[n - 1];
    for k in (0..n - 1).rev() {
        x[k] = d[k] - c[k] * x[k + 1];
    }
    x
}

/// The zero-order hold of ẋ = A x + B τ over `h`, to third order in h.
fn hold(a: &Matrix4<f64>, b: &Vector4<f64>, h: f64) -> (Matrix4<f64>, Vector4<f64>) {
    let ah = a * h;
    let ah2 = ah * ah;
    let phi = Matrix4::identity() + ah + ah2 / 2.0 + ah2 * ah / 6.0;
    let psi = (Matrix4::identity() + ah / 2.0 + ah2 / 6.0) * b * h;
    (phi, psi)
}

/// Weights of the TV-LQR and of its estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewTuning {
    /// Diagonal of Q on δx = [θ1, θ2, θ̇1, θ̇2] (1/rad², 1/(rad/s)²).
    pub q: [f64; 4],
    /// Weight q_f on the flat output's deviation (c_f δx)² (1/rad²).
    pub q_flat: f64,
    /// Weight on δτ1 (1/(N·m)²).
    pub r: f64,
    /// The estimator's process noise on each rate (per sample).
    pub qo_rate: f64,
    /// The estimator's measurement noise variance of each angle (rad²).
    pub ro_angle: f64,
    /// The estimator's process noise on a torque disturbance d1 at joint 1, which
    /// the law cancels (per sample, (N·m)²); 0: no such estimate.
    pub qo_torque: f64,
}

impl Default for PreviewTuning {
    /// [`PreviewTuning::heavy`].
    fn default() -> Self {
        Self::heavy()
    }
}

impl PreviewTuning {
    /// A heavy weight on link 1's rate and on the flat output: with it the tracker
    /// that knows b = 0.024 N·m·s/rad recovers from the suite's push at 22 s
    /// (docs/FRICTION.md; q_θ̇1 = q_f = 100 loses the row at 0.024). The estimator is
    /// [`crate::lqr`]'s, with a joint-1 torque disturbance (process noise 10⁻⁴).
    pub fn heavy() -> Self {
        Self {
            q: [1.0, 1.0, 1000.0, 1.0],
            q_flat: 1000.0,
            ..Self::light()
        }
    }

    /// The weights of [`crate::lqr`] (Q = diag(1, 1, 0.01, 0.01), R = 1), for little
    /// or no joint-2 friction: gentler on noise and delay than [`Self::heavy`].
    pub fn light() -> Self {
        Self {
            q: [1.0, 1.0, 0.01, 0.01],
            q_flat: 0.0,
            r: 1.0,
            qo_rate: 1e-2,
            ro_angle: 1e-6,
            qo_torque: 1e-4,
        }
    }

    /// `self` + s (`other` − `self`), weight by weight.
    pub fn towards(&self, other: &Self, s: f64) -> Self {
        let mix = |a: f64, b: f64| a + s * (b - a);
        Self {
            q: std::array::from_fn(|i| mix(self.q[i], other.q[i])),
            q_flat: mix(self.q_flat, other.q_flat),
            r: mix(self.r, other.r),
            qo_rate: mix(self.qo_rate, other.qo_rate),
            ro_angle: mix(self.ro_angle, other.ro_angle),
            qo_torque: mix(self.qo_torque, other.qo_torque),
        }
    }
}

/// The preview tracker (module docs give the equations).
#[derive(Debug, Clone)]
pub struct PreviewLqr {
    c_f1: f64,
    torque_limit: Option<f64>,
    reference: Reference,
    /// Φ_k, Ψ_k: the zero-order hold of the tangent model at each reference point.
    holds: Vec<(Matrix4<f64>, Vector4<f64>)>,
    gains: Vec<RowVector4<f64>>,
    estimator_gain: SMatrix<f64, 5, 2>,
    x_hat: SVector<f64, 5>,
    sample: u64,
}

impl PreviewLqr {
    /// The tracker for the controller's model `model`, told the joint friction
    /// `friction` (`Friction::default()`: none), for `schedule` over [0, `horizon`] s
    /// at `sample_time`, with the command limit `torque_limit`. After the horizon it
    /// holds the last reference point and gain.
    pub fn new(
        model: &PhysicalParams,
        friction: Friction,
        schedule: &Schedule,
        sample_time: f64,
        horizon: f64,
        torque_limit: Option<f64>,
        tuning: &PreviewTuning,
    ) -> Result<Self, PreviewError> {
        let lin = adrc::Linearization::new(model)?;
        let reference = stable_inversion(model, friction, schedule, sample_time, horizon)?;
        let tangent = Pendubot::new(model, friction);
        let holds: Vec<_> = reference
            .states
            .iter()
            .zip(&reference.torques)
            .map(|(x, tau)| {
                let (a, b) = tangent.jacobian(x, *tau);
                hold(&a, &b, sample_time)
            })
            .collect();
        let c_f1 = lin.flat_theta1_coefficient();
        let c_f = RowVector4::new(c_f1, 1.0, 0.0, 0.0);
        let q = Matrix4::from_diagonal(&Vector4::from(tuning.q)) + c_f.transpose() * c_f * tuning.q_flat;
        let n = holds.len();
        let to_d = |m: &Matrix4<f64>| DMatrix::from_fn(4, 4, |i, j| m[(i, j)]);
        let (phi_end, psi_end) = &holds[n - 1];
        let r = DMatrix::from_element(1, 1, tuning.r);
        let psi_end_d = DMatrix::from_fn(4, 1, |i, _| psi_end[i]);
        let p_end = dare(&to_d(phi_end), &psi_end_d, &to_d(&q), &r)?;
        let mut p = Matrix4::from_fn(|i, j| p_end[(i, j)]);
        let mut gains = vec![RowVector4::zeros(); n];
        for (k, (phi, psi)) in holds.iter().enumerate().rev() {
            let s = tuning.r + (psi.transpose() * p * psi)[0];
            let gain = psi.transpose() * p * phi / s;
            p = q + phi.transpose() * p * (phi - psi * gain);
            p = (p + p.transpose()) / 2.0;
            gains[k] = gain;
        }
        // The estimator: steady-state Kalman gain at the first reference point, on
        // [δx; d1] with d1 a torque at joint 1 (a random walk).
        let (phi0, psi0) = &holds[0];
        let phi_a = DMatrix::from_fn(5, 5, |i, j| match (i < 4, j < 4) {
            (true, true) => phi0[(i, j)],
            (true, false) => psi0[i],
            (false, false) => 1.0,
            (false, true) => 0.0,
        });
        let c = DMatrix::from_row_slice(2, 5, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        let qo = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
            0.0,
            0.0,
            tuning.qo_rate,
            tuning.qo_rate,
            tuning.qo_torque,
        ]));
        let ro = DMatrix::<f64>::identity(2, 2) * tuning.ro_angle;
        let m = kalman_gain(&phi_a, &c, &qo, &ro)?;
        Ok(Self {
            c_f1,
            torque_limit,
            reference,
            holds,
            gains,
            estimator_gain: SMatrix::<f64, 5, 2>::from_fn(|i, j| m[(i, j)]),
            x_hat: SVector::<f64, 5>::zeros(),
            sample: 0,
        })
    }

    /// The reference the tracker follows.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// Takes over from `other` at its next sample: the same sample index, and its
    /// prediction of the state and of the joint-1 torque disturbance, now as a
    /// deviation from this tracker's reference.
    pub fn take_over(&mut self, other: &PreviewLqr) {
        let theirs = other.reference.states[other.reference.index(other.sample)];
        let ours = self.reference.states[self.reference.index(other.sample)];
        let mut x_hat = other.x_hat;
        for i in 0..4 {
            x_hat[i] += theirs[i] - ours[i];
        }
        self.x_hat = x_hat;
        self.sample = other.sample;
    }

    /// One sample: τ_k from the measured angles, then the estimator advanced.
    pub fn step(&mut self, m: Measurement) -> Result<Sample, LinkError> {
        if !(m.theta1.is_finite() && m.theta2.is_finite()) {
            return Err(format!("preview: measurement not finite ({}, {})", m.theta1, m.theta2).into());
        }
        let k = self.reference.index(self.sample);
        let x_ref = self.reference.states[k];
        let tau_ref = self.reference.torques[k];
        let c = Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let y = Vector2::new(m.theta1 - x_ref[0], m.theta2 - x_ref[1]);
        let predicted: Vector4<f64> = self.x_hat.fixed_rows::<4>(0).into_owned();
        let x_bar = self.x_hat + self.estimator_gain * (y - c * predicted);
        let dx: Vector4<f64> = x_bar.fixed_rows::<4>(0).into_owned();
        let d1 = x_bar[4];
        let demanded = tau_ref - (self.gains[k] * dx)[0] - d1;
        let tau1 = match self.torque_limit {
            Some(l) => demanded.clamp(-l, l),
            None => demanded,
        };
        if !tau1.is_finite() {
            return Err("preview: the torque is not finite".into());
        }
        let (phi, psi) = &self.holds[k];
        let next = phi * dx + psi * (tau1 - tau_ref + d1);
        self.x_hat = SVector::<f64, 5>::new(next[0], next[1], next[2], next[3], d1);
        self.sample += 1;
        let flat_output = self.c_f1 * (m.theta1 - FRAC_PI_2) + m.theta2;
        let flat_reference = self.reference.flat[k];
        Ok(Sample {
            tau1,
            flat_output,
            flat_reference,
            tracking_error: flat_output - flat_reference,
            disturbance_estimate: 0.0,
        })
    }
}

impl ControllerLink for PreviewLqr {
    fn exchange(&mut self, k: u64, _t: f64, measurement: Measurement) -> Result<Sample, LinkError> {
        if k != self.sample {
            return Err(format!(
                "sample {k} out of sequence: the preview tracker is at {}",
                self.sample
            )
            .into());
        }
        self.step(measurement)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> (PhysicalParams, Schedule) {
        let params = PhysicalParams::default();
        let schedule = Schedule::paper(&params.betas());
        (params, schedule)
    }

    /// The reference holds f on f* at every sample and satisfies the passive row;
    /// at the rests τ* is the gravity torque; and it moves before the schedule does
    /// (the preview a causal controller has not got).
    #[test]
    fn the_inversion_holds_the_flat_output_and_the_passive_row() {
        let (params, schedule) = paper();
        let model = Pendubot::new(&params, Friction::default());
        let r = stable_inversion(&params, Friction::default(), &schedule, 1e-3, 25.0).unwrap();
        assert_eq!(r.states.len(), 25_001);
        assert!(r.residual < NEWTON_TOLERANCE);
        let c_f1 = adrc::Linearization::new(&params)
            .unwrap()
            .flat_theta1_coefficient();
        for (x, f) in r.states.iter().zip(&r.flat) {
            assert!((c_f1 * (x[0] - FRAC_PI_2) + x[1] - f).abs() < 1e-12);
        }
        for k in [0, 2_000, 8_000, 16_000, 24_000] {
            let x = r.states[k];
            let g1 = model.gravity(x[0], x[1])[0];
            assert!(
                (r.torques[k] - g1).abs() < 1e-6,
                "k = {k}: {} against {g1}",
                r.torques[k]
            );
        }
        // At the first target, link 2 is upright: θ_δ1 = π/5 (Section V).
        let rest = r.states[8_000];
        assert!(
            (rest[0] - FRAC_PI_2 - std::f64::consts::PI / 5.0).abs() < 1e-9,
            "{rest:?}"
        );
        // The big move starts at 10.5 s from the tilted rest, where f has the zeros
        // ±√(κ/ε): the reference's θ1 leaves its rest before it. The first move
        // starts from upright (θ2 = 0, ε = 0, no zeros): nothing before it.
        let early = r.states[10_300][0] - rest[0];
        assert!(early.abs() > 1e-4, "θ_δ1 − π/5 at 10.3 s: {early}");
        assert_eq!(r.flat[10_300], r.flat[8_000]);
        assert!((r.states[3_300][0] - FRAC_PI_2).abs() < 1e-9);
        let swing = r.states.iter().map(|x| x[1].abs()).fold(0.0, f64::max);
        assert!((0.6..0.8).contains(&swing), "max |θ2*| = {swing}");
    }

    /// A viscous joint 2 changes the reference (the zero 0.180/b moves the
    /// pre-actuation); the inversion converges for it as for none.
    #[test]
    fn viscous_friction_changes_the_reference() {
        let (params, schedule) = paper();
        let none = stable_inversion(&params, Friction::default(), &schedule, 1e-3, 25.0).unwrap();
        let friction = Friction {
            viscous: [0.0, 0.024],
            ..Friction::default()
        };
        let damped = stable_inversion(&params, friction, &schedule, 1e-3, 25.0).unwrap();
        assert!(damped.residual < NEWTON_TOLERANCE);
        let apart = none
            .states
            .iter()
            .zip(&damped.states)
            .map(|(a, b)| (a[0] - b[0]).abs())
            .fold(0.0, f64::max);
        assert!(apart > 0.05, "max |Δθ1*| = {apart}");
        assert_eq!(none.flat, damped.flat);
    }

    #[test]
    fn the_horizon_must_end_at_rest() {
        let (params, schedule) = paper();
        let none = Friction::default();
        assert_eq!(
            stable_inversion(&params, none, &schedule, 1e-3, 4.5).unwrap_err(),
            PreviewError::NotAtRest(4.5)
        );
        assert!(matches!(
            stable_inversion(&params, none, &schedule, 1e-3, f64::NAN),
            Err(PreviewError::Horizon { .. })
        ));
    }

    /// Out of sequence and non-finite measurements are refused, and nothing moves.
    #[test]
    fn bad_input_is_refused() {
        let (params, schedule) = paper();
        let mut p = PreviewLqr::new(
            &params,
            Friction::default(),
            &schedule,
            1e-3,
            5.0,
            Some(5.5),
            &PreviewTuning::default(),
        );
        let Err(PreviewError::NotAtRest(_)) = p else {
            panic!("5 s is inside the first move");
        };
        p = PreviewLqr::new(
            &params,
            Friction::default(),
            &schedule,
            1e-3,
            3.0,
            Some(5.5),
            &PreviewTuning::default(),
        );
        let mut p = p.unwrap();
        let upright = Measurement {
            theta1: FRAC_PI_2,
            theta2: 0.0,
        };
        assert!(p.exchange(1, 0.0, upright).is_err());
        let nan = Measurement {
            theta1: f64::NAN,
            theta2: 0.0,
        };
        assert!(p.exchange(0, 0.0, nan).is_err());
        let s = p.exchange(0, 0.0, upright).unwrap();
        assert!(s.tau1.abs() < 1e-9, "{}", s.tau1);
        assert_eq!(s.flat_reference, 0.0);
    }
}
