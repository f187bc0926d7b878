//! The preview tracker: a tracker that uses the schedule's future. The reference state x*(t)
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
//! **Estimator** (current-estimate Kalman form, as the `lqr` baseline of `pendubot robustness`) on [δx; d1], d1 a
//! torque disturbance at joint 1 (a random walk, the extended state of an ESO): with
//! y_k the measured angles less the reference's, x̄_k = x̂_k + M (y_k − C x̂_k) and
//! x̂_{k+1} = [Φ_k δx̄_k + Ψ_k (τ_k − τ*_k + d̄1_k); d̄1_k], M the steady-state gain
//! of the augmented pair at the first reference point. **Law:**
//! τ_k = sat(τ*_k − K_k δx̄_k − d̄1_k). The estimate of d1 takes up what is matched
//! (joint-1 friction, an error of β4's gravity torque); joint-2 friction is not
//! matched, and only the inversion can take it into account.
//!
//! The model is the controller's (`[controller.model]`), never the plant's; the only
//! knowledge of friction is the one it is given ([`TrackerSpec::friction`]).
//!
//! # Work in pieces
//!
//! Building a tracker for the paper's 25 s horizon takes tens of milliseconds: far
//! more than one 1 ms sample. [`TrackerJob`] does the same computation, in the same
//! order and so to the same bits, in pieces of a given amount of work
//! ([`TrackerJob::work`]), so that a controller can build one over many samples
//! without making a rig wait; [`PreviewLqr::new`] runs the job to its end at once.
//! A unit of work is one sample of one pass (a Newton residual, a row of the
//! tridiagonal solve, a tangent, a Riccati step), weighted by its cost.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{DMatrix, Matrix2x4, Matrix4, RowVector4, SMatrix, SVector, Vector2, Vector4};
use serde::{Deserialize, Serialize};

use super::plan::Plan;
use crate::finite::finite_measurement;
use crate::model::{Friction, Pendubot, State};
use crate::riccati::{dare, kalman_gain, RiccatiError};
use crate::{Measurement, PhysicalParams, Sample, Schedule, StepError};

/// Newton iterations of the stable inversion, at most.
const NEWTON_ITERATIONS: usize = 60;
/// The Newton step is scaled down so that no θ1 moves by more than this (rad).
const NEWTON_MAX_STEP: f64 = 0.05;
/// Convergence: the passive row's largest residual (N·m).
pub const NEWTON_TOLERANCE: f64 = 1e-10;
/// The most sample instants a reference may have: 200 s at 1 ms. A tracker keeps
/// about 250 bytes a point (50 MB at this bound), and the inversion's work grows with
/// them, so a schedule or sample time that asks for more is refused, not attempted.
pub const MAX_POINTS: usize = 200_000;

/// Work units of one sample of each pass, in proportion to its time: a unit is
/// about 8 ns on the development machine (each pass timed over the paper's
/// schedule, whose inversion takes six Newton iterations).
pub mod cost {
    /// f*(t_k) of the schedule.
    pub const FLAT: u64 = 3;
    /// The first guess of θ1.
    pub const GUESS: u64 = 1;
    /// A residual of the passive row.
    pub const RESIDUAL: u64 = 3;
    /// The three residuals of a Jacobian row.
    pub const JACOBIAN: u64 = 8;
    /// A row of either tridiagonal sweep, or an update of θ1.
    pub const SWEEP: u64 = 1;
    /// A reference point.
    pub const POINT: u64 = 4;
    /// A tangent (eight evaluations of the model) and its hold.
    pub const HOLD: u64 = 31;
    /// A Riccati step.
    pub const RICCATI: u64 = 16;
    /// A DARE by doubling (the final rest's, and the estimator's), done at once.
    pub const DARE: u64 = 5000;
    /// A reference point, all passes, for an inversion of `newton_iterations`.
    pub const fn per_point(newton_iterations: u64) -> u64 {
        FLAT + GUESS
            + RESIDUAL
            + newton_iterations * (JACOBIAN + 3 * SWEEP + RESIDUAL)
            + POINT
            + HOLD
            + RICCATI
    }
}

/// Takes `unit` from the budget of one call of `work`, if it is there; the first
/// unit of a call is taken even if the budget is smaller (it then ends at 0), so
/// that every call makes progress, whatever its budget.
fn take(budget: &mut Budget, unit: u64) -> bool {
    if budget.left < unit && budget.used {
        return false;
    }
    budget.left = budget.left.saturating_sub(unit);
    budget.used = true;
    true
}

/// The budget of one call of `work`: what is left, and whether anything was done.
struct Budget {
    left: u64,
    used: bool,
}

/// Why the preview tracker could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PreviewError {
    /// The model has no flat linearisation.
    #[error(transparent)]
    Model(#[from] crate::ModelError),
    /// A Riccati equation has no solution.
    #[error(transparent)]
    Riccati(#[from] RiccatiError),
    /// The schedule is not at rest where the inversion needs it.
    #[error(
        "the schedule must be at rest at t = {0} s (the ends of the inversion's horizon, and the probe)"
    )]
    NotAtRest(f64),
    /// The horizon is not a positive number of samples, or more than [`MAX_POINTS`].
    #[error(
        "the horizon ({horizon} s) must be at least two samples and at most {MAX_POINTS} samples of {sample_time} s"
    )]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

    /// max |c_f1 θ_δ1 + θ_δ2 − f*| over the points: how far the reference's own flat
    /// output (6) leaves the schedule's (0 for the stable inversion).
    pub fn max_flat_error(&self, c_f1: f64) -> f64 {
        self.states
            .iter()
            .zip(&self.flat)
            .map(|(x, f)| (c_f1 * (x[0] - FRAC_PI_2) + x[1] - f).abs())
            .fold(0.0, f64::max)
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

/// θ̇1 and θ̈1 at a sample from θ1 at k − 1, k, k + 1 (central differences).
fn differences(t: [f64; 3], h: f64) -> (f64, f64) {
    ((t[2] - t[0]) / (2.0 * h), (t[2] - 2.0 * t[1] + t[0]) / (h * h))
}

/// The passive row at sample k from θ1 at k − 1, k, k + 1.
fn passive_residual(model: &Pendubot, c_f1: f64, f: &[f64; 5], h: f64, t: [f64; 3]) -> f64 {
    let (w1, a1) = differences(t, h);
    rows(model, c_f1, f, t[1], w1, a1).0[1]
}

/// One step of the fold that gives the largest residual (as `f64::max`: a NaN is
/// dropped by the next number).
fn largest_with(m: f64, v: f64) -> f64 {
    if v.is_nan() {
        f64::NAN
    } else {
        m.max(v.abs())
    }
}

/// N, the last sample index of a horizon, if the horizon has from 2 to
/// [`MAX_POINTS`] samples.
pub fn last_sample(horizon: f64, sample_time: f64) -> Result<usize, PreviewError> {
    let steps = horizon / sample_time;
    if !(steps.is_finite() && (2.0..MAX_POINTS as f64).contains(&steps)) {
        return Err(PreviewError::Horizon { horizon, sample_time });
    }
    Ok(steps.round() as usize)
}

/// Where the inversion is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    /// f*(t_k) of the schedule.
    Flat,
    /// The first guess of θ1.
    Guess,
    /// The passive row's residual at every interior sample, and the largest.
    Residuals,
    /// The tridiagonal Jacobian's rows.
    Jacobian,
    /// Thomas' forward sweep on −r.
    Forward,
    /// Thomas' back substitution, and the largest step.
    Backward,
    /// θ1 += scale · step.
    Update,
    /// The reference points.
    Points,
    /// Finished.
    Done,
}

/// The stable inversion of module docs, as a job that can be done in pieces
/// (in a [`TrackerJob`]); Newton's method on the passive row for θ1 at the
/// interior samples (the ends stay), each step scaled to move no θ1 by more than
/// 0.05 rad, then the reference points.
#[derive(Debug, Clone)]
pub struct InversionJob {
    model: Pendubot,
    schedule: Schedule,
    c_f1: f64,
    h: f64,
    /// The last sample index N.
    n: usize,
    f: Vec<[f64; 5]>,
    theta1: Vec<f64>,
    r: Vec<f64>,
    lower: Vec<f64>,
    diag: Vec<f64>,
    upper: Vec<f64>,
    /// Thomas' modified super-diagonal and right-hand side; then the step.
    sweep_c: Vec<f64>,
    sweep_d: Vec<f64>,
    step: Vec<f64>,
    largest: f64,
    biggest: f64,
    iterations: usize,
    stage: Stage,
    cursor: usize,
    reference: Option<Reference>,
}

impl InversionJob {
    /// The job for the model `params` with joint friction `friction`, for
    /// `schedule` over [0, `horizon`] at `sample_time` (module docs). The schedule
    /// must be at rest at both ends (checked as the job goes).
    pub fn new(
        params: &PhysicalParams,
        friction: Friction,
        schedule: &Schedule,
        sample_time: f64,
        horizon: f64,
    ) -> Result<Self, PreviewError> {
        let h = sample_time;
        let n = last_sample(horizon, sample_time)?;
        let b = params.betas();
        // (6) in closed form. `crate::Linearization` computes the same coefficient
        // numerically; it differs in the last bits, and the reference is kept as it
        // was first measured.
        let c_f1 = (b.b2 + b.b3) / b.b2;
        Ok(Self {
            model: Pendubot::new(params, friction),
            schedule: schedule.clone(),
            c_f1,
            h,
            n,
            f: Vec::with_capacity(n + 1),
            theta1: Vec::with_capacity(n + 1),
            r: vec![0.0; n + 1],
            lower: vec![0.0; n + 1],
            diag: vec![1.0; n + 1],
            upper: vec![0.0; n + 1],
            sweep_c: vec![0.0; n + 1],
            sweep_d: vec![0.0; n + 1],
            step: vec![0.0; n + 1],
            largest: 0.0,
            biggest: 0.0,
            iterations: 0,
            stage: Stage::Flat,
            cursor: 0,
            reference: None,
        })
    }

    /// Whether the reference is computed.
    pub fn is_done(&self) -> bool {
        self.stage == Stage::Done
    }

    /// Runs the job to its end.
    pub fn run(mut self) -> Result<Reference, PreviewError> {
        self.work_within(&mut Budget {
            left: u64::MAX,
            used: false,
        })?;
        Ok(self
            .reference
            .take()
            .expect("a finished inversion has its reference"))
    }

    /// Does at most `budget`'s units of work (module docs).
    fn work_within(&mut self, budget: &mut Budget) -> Result<(), PreviewError> {
        let n = self.n;
        let h = self.h;
        while self.stage != Stage::Done {
            let unit = match self.stage {
                Stage::Flat => cost::FLAT,
                Stage::Guess => cost::GUESS,
                Stage::Residuals => cost::RESIDUAL,
                Stage::Jacobian => cost::JACOBIAN,
                Stage::Forward | Stage::Backward | Stage::Update => cost::SWEEP,
                Stage::Points => cost::POINT,
                Stage::Done => 0,
            };
            if !take(budget, unit) {
                return Ok(());
            }
            let k = self.cursor;
            match self.stage {
                Stage::Flat => {
                    self.f.push(self.schedule.evaluate(k as f64 * h).derivatives);
                    if k == n {
                        for (k, t) in [(0, 0.0), (n, n as f64 * h)] {
                            if self.f[k][1..].iter().any(|d| *d != 0.0) {
                                return Err(PreviewError::NotAtRest(t));
                            }
                        }
                        self.next(Stage::Guess);
                        continue;
                    }
                }
                Stage::Guess => {
                    // The first guess: the linear parametrisation (12),
                    // β2 f̈ = gβ5 (θ_δ1 + θ_δ2).
                    let (b2, g, b5) = (self.model.betas().b2, self.model.g(), self.model.betas().b5);
                    let f = &self.f[k];
                    self.theta1
                        .push(FRAC_PI_2 + (f[0] - b2 * f[2] / (g * b5)) / (self.c_f1 - 1.0));
                    if k == n {
                        self.largest = 0.0;
                        self.next(Stage::Residuals);
                        continue;
                    }
                }
                Stage::Residuals => {
                    if k > 0 && k < n {
                        let t = [self.theta1[k - 1], self.theta1[k], self.theta1[k + 1]];
                        self.r[k] = passive_residual(&self.model, self.c_f1, &self.f[k], h, t);
                    }
                    self.largest = largest_with(self.largest, self.r[k]);
                    if k == n {
                        let converged = self.largest.is_nan() || self.largest < NEWTON_TOLERANCE;
                        if converged || self.iterations == NEWTON_ITERATIONS {
                            if self.largest.is_nan() || self.largest >= NEWTON_TOLERANCE {
                                return Err(PreviewError::NoConvergence(self.largest));
                            }
                            self.next(Stage::Points);
                        } else {
                            self.iterations += 1;
                            self.next(Stage::Jacobian);
                        }
                        continue;
                    }
                }
                Stage::Jacobian => {
                    if k > 0 && k < n {
                        let t = [self.theta1[k - 1], self.theta1[k], self.theta1[k + 1]];
                        let e = 1e-7;
                        for j in 0..3 {
                            let mut d = t;
                            d[j] += e;
                            let slope =
                                (passive_residual(&self.model, self.c_f1, &self.f[k], h, d) - self.r[k]) / e;
                            match j {
                                0 => self.lower[k] = slope,
                                1 => self.diag[k] = slope,
                                _ => self.upper[k] = slope,
                            }
                        }
                    }
                    if k == n {
                        self.next(Stage::Forward);
                        continue;
                    }
                }
                Stage::Forward => {
                    // Thomas' algorithm on the right-hand side −r (the system of
                    // the inversion is diagonally dominant).
                    let rhs = -self.r[k];
                    if k == 0 {
                        self.sweep_c[0] = self.upper[0] / self.diag[0];
                        self.sweep_d[0] = rhs / self.diag[0];
                    } else {
                        let m = self.diag[k] - self.lower[k] * self.sweep_c[k - 1];
                        self.sweep_c[k] = self.upper[k] / m;
                        self.sweep_d[k] = (rhs - self.lower[k] * self.sweep_d[k - 1]) / m;
                    }
                    if k == n {
                        self.biggest = 0.0;
                        self.next(Stage::Backward);
                        continue;
                    }
                }
                Stage::Backward => {
                    // The cursor counts down from N.
                    let i = n - k;
                    self.step[i] = if i == n {
                        self.sweep_d[n]
                    } else {
                        self.sweep_d[i] - self.sweep_c[i] * self.step[i + 1]
                    };
                    self.biggest = self.biggest.max(self.step[i].abs());
                    if i == 0 {
                        self.next(Stage::Update);
                        continue;
                    }
                }
                Stage::Update => {
                    let scale = if self.biggest > NEWTON_MAX_STEP {
                        NEWTON_MAX_STEP / self.biggest
                    } else {
                        1.0
                    };
                    self.theta1[k] += scale * self.step[k];
                    if k == n {
                        self.r.iter_mut().for_each(|r| *r = 0.0);
                        self.largest = 0.0;
                        self.next(Stage::Residuals);
                        continue;
                    }
                }
                Stage::Points => {
                    let reference = self.reference.get_or_insert_with(|| Reference {
                        states: Vec::with_capacity(n + 1),
                        torques: Vec::with_capacity(n + 1),
                        flat: Vec::with_capacity(n + 1),
                        residual: 0.0,
                    });
                    // The ends are at rest: their neighbours outside the horizon
                    // equal them.
                    let theta1 = &self.theta1;
                    let t = if k == 0 || k == n {
                        [theta1[k]; 3]
                    } else {
                        [theta1[k - 1], theta1[k], theta1[k + 1]]
                    };
                    let (w1, a1) = differences(t, h);
                    let (r, x) = rows(&self.model, self.c_f1, &self.f[k], theta1[k], w1, a1);
                    reference.states.push(x);
                    reference.torques.push(r[0]);
                    reference.flat.push(self.f[k][0]);
                    if k == n {
                        reference.residual = self.largest;
                        self.stage = Stage::Done;
                        continue;
                    }
                }
                Stage::Done => unreachable!("the loop ends at Done"),
            }
            self.cursor += 1;
        }
        Ok(())
    }

    fn next(&mut self, stage: Stage) {
        self.stage = stage;
        self.cursor = 0;
    }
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
    InversionJob::new(params, friction, schedule, sample_time, horizon)?.run()
}

/// The zero-order hold (Φ, Ψ) of ẋ = A x + B τ over `h`, to third order in h: the
/// tracker's hold of the tangent (the exact one is [`crate::discrete::zero_order_hold`],
/// which the preview's bits do not use).
pub fn hold(a: &Matrix4<f64>, b: &Vector4<f64>, h: f64) -> (Matrix4<f64>, Vector4<f64>) {
    let ah = a * h;
    let ah2 = ah * ah;
    let phi = Matrix4::identity() + ah + ah2 / 2.0 + ah2 * ah / 6.0;
    let psi = (Matrix4::identity() + ah / 2.0 + ah2 / 6.0) * b * h;
    (phi, psi)
}

/// Q = diag(`q`) + `q_flat` c_fᵀ c_f on δx = [θ1, θ2, θ̇1, θ̇2], c_f = [c_f1, 1, 0, 0]:
/// a state weight with a weight on the flat output's deviation (the TV-LQR's, and the
/// plan's cost).
pub fn state_weight(q: [f64; 4], q_flat: f64, c_f1: f64) -> Matrix4<f64> {
    let c_f = RowVector4::new(c_f1, 1.0, 0.0, 0.0);
    Matrix4::from_diagonal(&Vector4::from(q)) + c_f.transpose() * c_f * q_flat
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
    /// the `lqr` baseline's, with a joint-1 torque disturbance (process noise 10⁻⁴).
    pub fn heavy() -> Self {
        Self {
            q: [1.0, 1.0, 1000.0, 1.0],
            q_flat: 1000.0,
            ..Self::light()
        }
    }

    /// [`Self::heavy`] with a weight of 10⁵ on δθ̇2, for a tracker along a plan through
    /// stick and slip (`super::plan`): it holds a stuck joint 2 stuck, where the
    /// Coulomb slope c/v makes the joint a stiff damper and any δθ̇2 the law asks for
    /// costs a joint-2 torque of (c/v) δθ̇2 that the friction cannot give beyond c.
    /// Told 0.0342 N·m and more, the tracker with it holds the joint through the
    /// suite's pushes, which [`Self::heavy`] does not (docs/FRICTION.md). Along a
    /// plan that slides, [`Self::heavy`] is the better.
    pub fn stuck() -> Self {
        let mut tuning = Self::heavy();
        tuning.q[3] = 1e5;
        tuning
    }

    /// The weights of the `lqr` baseline (Q = diag(1, 1, 0.01, 0.01), R = 1), for little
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

/// The preview tracker (module docs): the reference, the tangent holds and gains
/// along it, and the estimator's gain. It has no state of its own: the estimate
/// x̂ = [δx; d1] and the sample index are the caller's ([`Tracking`] keeps them
/// for a run of the tracker alone).
#[derive(Debug, Clone)]
pub struct PreviewLqr {
    c_f1: f64,
    torque_limit: Option<f64>,
    reference: Reference,
    /// Φ_k, Ψ_k: the zero-order hold of the tangent model at each reference point.
    holds: Vec<(Matrix4<f64>, Vector4<f64>)>,
    gains: Vec<RowVector4<f64>>,
    estimator_gain: SMatrix<f64, 5, 2>,
}

/// The estimate x̂ = [δθ1, δθ2, δθ̇1, δθ̇2, d1]: the deviation from the reference
/// and the joint-1 torque disturbance.
pub type Estimate = [f64; 5];

/// What a preview tracker is built for: the controller's model, the joint
/// friction it is told (`Friction::default()`: none), the schedule, its horizon
/// [0, `horizon`] s at `sample_time`, the command limit and the weights.
#[derive(Debug, Clone, Copy)]
pub struct TrackerSpec<'a> {
    /// The controller's model (`[controller.model]`), never the plant's.
    pub model: &'a PhysicalParams,
    /// The joint friction the tracker is told.
    pub friction: Friction,
    /// The flat output's schedule, at rest at both ends of the horizon.
    pub schedule: &'a Schedule,
    /// The sample time (s).
    pub sample_time: f64,
    /// The end of the reference (s); after it the tracker holds its last point.
    pub horizon: f64,
    /// The limit of the command τ1 (N·m); `None`: no limit.
    pub torque_limit: Option<f64>,
    /// The weights of the TV-LQR and of its estimator.
    pub tuning: &'a PreviewTuning,
}

impl PreviewLqr {
    /// The tracker of `spec`. After the horizon it holds the last reference point
    /// and gain.
    pub fn new(spec: &TrackerSpec) -> Result<Self, PreviewError> {
        TrackerJob::new(spec)?.run()
    }

    /// The tracker of `spec`'s weights along `plan` (`super::plan`): its reference
    /// and its step Jacobians instead of the stable inversion and the tangent
    /// holds; `spec`'s friction, schedule and horizon play no part.
    pub fn along(spec: &TrackerSpec, plan: Plan) -> Result<Self, PreviewError> {
        TrackerJob::along(spec, plan)?.run()
    }

    /// The reference the tracker follows.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// Sample `k`'s torque and signals from the estimate `x_hat` and the measured
    /// angles, and the corrected estimate x̄_k that [`Self::advance`] takes. The flat
    /// reference reported is the reference's f*(t_k).
    pub fn prepare(&self, k: u64, x_hat: &Estimate, m: Measurement) -> Result<(Sample, Estimate), StepError> {
        let i = self.reference.index(k);
        let x_ref = self.reference.states[i];
        let tau_ref = self.reference.torques[i];
        let c = Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let y = Vector2::new(m.theta1 - x_ref[0], m.theta2 - x_ref[1]);
        let x_hat = SVector::<f64, 5>::from(*x_hat);
        let predicted: Vector4<f64> = x_hat.fixed_rows::<4>(0).into_owned();
        let x_bar = x_hat + self.estimator_gain * (y - c * predicted);
        let dx: Vector4<f64> = x_bar.fixed_rows::<4>(0).into_owned();
        let d1 = x_bar[4];
        let demanded = tau_ref - (self.gains[i] * dx)[0] - d1;
        let tau1 = match self.torque_limit {
            Some(l) => demanded.clamp(-l, l),
            None => demanded,
        };
        if !tau1.is_finite() {
            return Err(StepError::NonFiniteTorque);
        }
        let flat_output = self.c_f1 * (m.theta1 - FRAC_PI_2) + m.theta2;
        let flat_reference = self.reference.flat[i];
        let sample = Sample {
            tau1,
            flat_output,
            flat_reference,
            tracking_error: flat_output - flat_reference,
            disturbance_estimate: d1,
        };
        Ok((sample, x_bar.into()))
    }

    /// The estimate of sample k + 1 from sample k's corrected estimate `x_bar` and
    /// the torque `tau1` that drove the plant over the sample.
    pub fn advance(&self, k: u64, x_bar: &Estimate, tau1: f64) -> Estimate {
        let i = self.reference.index(k);
        let tau_ref = self.reference.torques[i];
        let dx = Vector4::new(x_bar[0], x_bar[1], x_bar[2], x_bar[3]);
        let d1 = x_bar[4];
        let (phi, psi) = &self.holds[i];
        let next = phi * dx + psi * (tau1 - tau_ref + d1);
        [next[0], next[1], next[2], next[3], d1]
    }

    /// `x_hat`, an estimate at sample `k` of `other`'s reference, as a deviation
    /// from this tracker's reference (the joint-1 disturbance unchanged): how this
    /// tracker takes over from `other`.
    pub fn translate(&self, k: u64, x_hat: &Estimate, other: &PreviewLqr) -> Estimate {
        let theirs = other.reference.states[other.reference.index(k)];
        let ours = self.reference.states[self.reference.index(k)];
        let mut x = *x_hat;
        for i in 0..4 {
            x[i] += theirs[i] - ours[i];
        }
        x
    }
}

/// Where the tracker's construction is.
#[derive(Debug, Clone)]
enum TrackerStage {
    /// The stable inversion.
    Inversion(Box<InversionJob>),
    /// The tangent holds along the reference.
    Holds(Reference),
    /// The DARE at the final rest, from the last hold.
    Terminal(Reference),
    /// The backward Riccati pass, from the DARE solution at the final rest.
    Riccati(Reference, Matrix4<f64>),
    /// The estimator's gain, then done.
    Estimator(Reference),
    /// Finished.
    Done(Box<PreviewLqr>),
}

/// [`PreviewLqr::new`] as a job that can be done in pieces (module docs).
#[derive(Debug, Clone)]
pub struct TrackerJob {
    tangent: Pendubot,
    c_f1: f64,
    sample_time: f64,
    torque_limit: Option<f64>,
    tuning: PreviewTuning,
    q: Matrix4<f64>,
    holds: Vec<(Matrix4<f64>, Vector4<f64>)>,
    gains: Vec<RowVector4<f64>>,
    cursor: usize,
    stage: Option<TrackerStage>,
}

impl TrackerJob {
    /// The job of [`PreviewLqr::new`] for the same `spec`.
    pub fn new(spec: &TrackerSpec) -> Result<Self, PreviewError> {
        let inversion = InversionJob::new(
            spec.model,
            spec.friction,
            spec.schedule,
            spec.sample_time,
            spec.horizon,
        )?;
        Self::starting(spec, TrackerStage::Inversion(Box::new(inversion)), Vec::new())
    }

    /// The job of [`PreviewLqr::along`]: the TV-LQR and the estimator of `spec`'s
    /// weights on the plan's reference and step Jacobians (its holds).
    pub fn along(spec: &TrackerSpec, plan: Plan) -> Result<Self, PreviewError> {
        Self::starting(spec, TrackerStage::Terminal(plan.reference), plan.steps)
    }

    fn starting(
        spec: &TrackerSpec,
        stage: TrackerStage,
        holds: Vec<(Matrix4<f64>, Vector4<f64>)>,
    ) -> Result<Self, PreviewError> {
        let (model, tuning) = (spec.model, spec.tuning);
        let c_f1 = crate::Linearization::new(model)?.flat_theta1_coefficient();
        let q = state_weight(tuning.q, tuning.q_flat, c_f1);
        Ok(Self {
            tangent: Pendubot::new(model, spec.friction),
            c_f1,
            sample_time: spec.sample_time,
            torque_limit: spec.torque_limit,
            tuning: *tuning,
            q,
            holds,
            gains: Vec::new(),
            cursor: 0,
            stage: Some(stage),
        })
    }

    /// Runs the job to its end.
    pub fn run(mut self) -> Result<PreviewLqr, PreviewError> {
        let mut unlimited = u64::MAX;
        self.work(&mut unlimited)?;
        match self.stage {
            Some(TrackerStage::Done(tracker)) => Ok(*tracker),
            _ => unreachable!("an unlimited budget finishes the job"),
        }
    }

    /// The tracker, once the job is finished.
    pub fn finished(self) -> Option<PreviewLqr> {
        match self.stage {
            Some(TrackerStage::Done(tracker)) => Some(*tracker),
            _ => None,
        }
    }

    /// Does at most `budget` units of work (module docs), less what it used;
    /// whether the tracker is built. After an error the job is finished with it.
    pub fn work(&mut self, budget: &mut u64) -> Result<bool, PreviewError> {
        let mut call = Budget {
            left: *budget,
            used: false,
        };
        let result = self.work_within(&mut call);
        *budget = call.left;
        result
    }

    fn work_within(&mut self, budget: &mut Budget) -> Result<bool, PreviewError> {
        loop {
            let stage = self.stage.take().expect("a job has a stage");
            let (next, done) = self.advance(stage, budget)?;
            self.stage = Some(next);
            if done {
                return Ok(matches!(self.stage, Some(TrackerStage::Done(_))));
            }
        }
    }

    /// Works on `stage` within `budget`: the stage it leaves, and whether to stop
    /// (the budget is spent or the tracker built).
    fn advance(
        &mut self,
        stage: TrackerStage,
        budget: &mut Budget,
    ) -> Result<(TrackerStage, bool), PreviewError> {
        Ok(match stage {
            TrackerStage::Inversion(mut job) => {
                job.work_within(budget)?;
                if !job.is_done() {
                    return Ok((TrackerStage::Inversion(job), true));
                }
                let reference = job.run()?;
                self.holds = Vec::with_capacity(reference.states.len());
                self.cursor = 0;
                (TrackerStage::Holds(reference), false)
            }
            TrackerStage::Holds(reference) => {
                while self.cursor < reference.states.len() {
                    if !take(budget, cost::HOLD) {
                        return Ok((TrackerStage::Holds(reference), true));
                    }
                    let k = self.cursor;
                    let (a, b) = self.tangent.jacobian(&reference.states[k], reference.torques[k]);
                    self.holds.push(hold(&a, &b, self.sample_time));
                    self.cursor += 1;
                }
                (TrackerStage::Terminal(reference), false)
            }
            TrackerStage::Terminal(reference) => {
                if !take(budget, cost::DARE) {
                    return Ok((TrackerStage::Terminal(reference), true));
                }
                let n = self.holds.len();
                let to_d = |m: &Matrix4<f64>| DMatrix::from_fn(4, 4, |i, j| m[(i, j)]);
                let (phi_end, psi_end) = &self.holds[n - 1];
                let r = DMatrix::from_element(1, 1, self.tuning.r);
                let psi_end_d = DMatrix::from_fn(4, 1, |i, _| psi_end[i]);
                let p_end = dare(&to_d(phi_end), &psi_end_d, &to_d(&self.q), &r)?;
                self.gains = vec![RowVector4::zeros(); n];
                self.cursor = n;
                (
                    TrackerStage::Riccati(reference, Matrix4::from_fn(|i, j| p_end[(i, j)])),
                    false,
                )
            }
            TrackerStage::Riccati(reference, mut p) => {
                while self.cursor > 0 {
                    if !take(budget, cost::RICCATI) {
                        return Ok((TrackerStage::Riccati(reference, p), true));
                    }
                    let k = self.cursor - 1;
                    let (phi, psi) = &self.holds[k];
                    let s = self.tuning.r + (psi.transpose() * p * psi)[0];
                    let gain = psi.transpose() * p * phi / s;
                    p = self.q + phi.transpose() * p * (phi - psi * gain);
                    p = (p + p.transpose()) / 2.0;
                    self.gains[k] = gain;
                    self.cursor = k;
                }
                (TrackerStage::Estimator(reference), false)
            }
            TrackerStage::Estimator(reference) => {
                if !take(budget, cost::DARE) {
                    return Ok((TrackerStage::Estimator(reference), true));
                }
                // The estimator: steady-state Kalman gain at the first reference
                // point, on [δx; d1] with d1 a torque at joint 1 (a random walk).
                let (phi0, psi0) = &self.holds[0];
                let phi_a = DMatrix::from_fn(5, 5, |i, j| match (i < 4, j < 4) {
                    (true, true) => phi0[(i, j)],
                    (true, false) => psi0[i],
                    (false, false) => 1.0,
                    (false, true) => 0.0,
                });
                let c = DMatrix::from_row_slice(2, 5, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
                let t = &self.tuning;
                let qo = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
                    0.0,
                    0.0,
                    t.qo_rate,
                    t.qo_rate,
                    t.qo_torque,
                ]));
                let ro = DMatrix::<f64>::identity(2, 2) * t.ro_angle;
                let m = kalman_gain(&phi_a, &c, &qo, &ro)?;
                let tracker = PreviewLqr {
                    c_f1: self.c_f1,
                    torque_limit: self.torque_limit,
                    reference,
                    holds: std::mem::take(&mut self.holds),
                    gains: std::mem::take(&mut self.gains),
                    estimator_gain: SMatrix::<f64, 5, 2>::from_fn(|i, j| m[(i, j)]),
                };
                (TrackerStage::Done(Box::new(tracker)), true)
            }
            TrackerStage::Done(tracker) => (TrackerStage::Done(tracker), true),
        })
    }
}

/// A run of one [`PreviewLqr`] on its own: the estimate and the sample index
/// (the preview variant of the controller keeps these in its state instead).
#[derive(Debug, Clone)]
pub struct Tracking {
    /// The tracker.
    pub tracker: PreviewLqr,
    /// x̂ of the next sample.
    pub estimate: Estimate,
    /// The index of the next sample.
    pub sample: u64,
}

impl Tracking {
    /// `tracker` at sample 0, at rest on its reference.
    pub fn new(tracker: PreviewLqr) -> Self {
        Self {
            tracker,
            estimate: [0.0; 5],
            sample: 0,
        }
    }

    /// One sample: τ_k from the measured angles, then the estimate advanced.
    pub fn step(&mut self, m: Measurement) -> Result<Sample, StepError> {
        finite_measurement(&m)?;
        let (sample, x_bar) = self.tracker.prepare(self.sample, &self.estimate, m)?;
        self.estimate = self.tracker.advance(self.sample, &x_bar, sample.tau1);
        self.sample += 1;
        Ok(sample)
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    use crate::preview::paper;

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
        let c_f1 = crate::Linearization::new(&params)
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
        for horizon in [f64::NAN, 1e-3, 200.0, 1e9] {
            assert!(
                matches!(
                    stable_inversion(&params, none, &schedule, 1e-3, horizon),
                    Err(PreviewError::Horizon { .. })
                ),
                "{horizon} s"
            );
        }
    }

    /// Out of sequence and non-finite measurements are refused, and nothing moves.
    #[test]
    fn bad_input_is_refused() {
        let (params, schedule) = paper();
        let tuning = PreviewTuning::default();
        let spec = |horizon| TrackerSpec {
            model: &params,
            friction: Friction::default(),
            schedule: &schedule,
            sample_time: 1e-3,
            horizon,
            torque_limit: Some(5.5),
            tuning: &tuning,
        };
        let mut p = PreviewLqr::new(&spec(5.0));
        let Err(PreviewError::NotAtRest(_)) = p else {
            panic!("5 s is inside the first move");
        };
        p = PreviewLqr::new(&spec(3.0));
        let mut p = Tracking::new(p.unwrap());
        let upright = Measurement {
            theta1: FRAC_PI_2,
            theta2: 0.0,
        };
        let nan = Measurement {
            theta1: f64::NAN,
            theta2: 0.0,
        };
        assert!(p.step(nan).is_err());
        assert_eq!((p.sample, p.estimate), (0, [0.0; 5]));
        let s = p.step(upright).unwrap();
        assert!(s.tau1.abs() < 1e-9, "{}", s.tau1);
        assert_eq!(s.flat_reference, 0.0);
        assert_eq!(p.sample, 1);
    }

    /// The job done in pieces of a few units gives the tracker of the job done at
    /// once, to the bit: the same arithmetic in the same order.
    #[test]
    fn a_tracker_built_in_pieces_is_the_tracker_built_at_once() {
        let (params, schedule) = paper();
        let friction = Friction {
            viscous: [0.0, 0.012],
            ..Friction::default()
        };
        let tuning = PreviewTuning::default();
        let spec = TrackerSpec {
            model: &params,
            friction,
            schedule: &schedule,
            sample_time: 1e-3,
            horizon: 8.0,
            torque_limit: Some(5.5),
            tuning: &tuning,
        };
        let whole = PreviewLqr::new(&spec).unwrap();
        let mut job = TrackerJob::new(&spec).unwrap();
        let mut pieces = 0;
        loop {
            pieces += 1;
            let mut budget = 997;
            if job.work(&mut budget).unwrap() {
                break;
            }
            assert!(budget < cost::DARE, "a piece stopped with {budget} units left");
            assert!(pieces < 1_000_000, "no progress");
        }
        assert!(pieces > 100, "{pieces} pieces");
        let built = job.finished().unwrap();
        assert_eq!(built.reference, whole.reference);
        assert_eq!(built.holds, whole.holds);
        assert_eq!(built.gains, whole.gains);
        assert_eq!(built.estimator_gain, whole.estimator_gain);
    }
}
