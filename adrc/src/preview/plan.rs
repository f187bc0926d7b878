//! The plan through stick and slip: a reference of the nonlinear model (1) *with*
//! a joint-2 Coulomb friction, found by feasibility-driven DDP (FDDP; Mastalli et
//! al., "Crocoddyl", ICRA 2020). docs/FRICTION.md ("Planning through stick and
//! slip") gives why: at every stop of joint 2 the Coulomb slope sweeps through the
//! coefficient b0 where τ1 loses the joint, and no linear law of a frictionless
//! reference survives it; a reference that already sticks and slips as the model
//! does leaves the tracker only small deviations.
//!
//! # Equations
//!
//! **Step.** F(x, τ1): `substeps` RK4 steps of (1) over T_s with τ1 and the
//! planner's joint-2 torque held ([`crate::model::rk4`]), the model's joint friction
//! included. Its Jacobians A_k = ∂F/∂x, B_k = ∂F/∂τ1 are the step's own
//! sensitivities ([`crate::model::rk4_jacobian`]: (1)'s Jacobian by hand, carried
//! through each RK4 stage), four evaluations a sub-step where central differences
//! of F took forty.
//!
//! **Cost.** Around a target (x*_k, τ*_k): for the schedule, the frictionless stable
//! inversion ([`super::stable_inversion`]), which holds f on f*; for a recovery, the
//! rest to return to:
//!
//! ```text
//! J = Σ_{k<N} [δx_kᵀ Q δx_k + r δτ_k² + w_τ (τ_k − sat τ_k)²] + w_N |δx_N|²,
//! Q = diag(q) + q_f c_fᵀ c_f,
//! ```
//!
//! δx = x − x*, δτ = τ1 − τ*: c_f δx is the flat output's tracking error e_f, and
//! sat the command limit.
//!
//! **FDDP.** The first trajectory (for the schedule, the inversion) is infeasible
//! with friction: its defects
//! f̄_{k+1} = F(x_k, τ_k) − x_{k+1} are not zero. The backward pass carries them,
//! V'_x = V_x + V_xx f̄_{k+1}; with Q_x = l_x + Aᵀ V'_x, Q_u = l_u + Bᵀ V'_x,
//! Q_xx = l_xx + Aᵀ V_xx A, Q_ux = Bᵀ V_xx A, Q_uu = l_uu + Bᵀ V_xx B + μ, the step
//! is κ_k = −Q_u / Q_uu and the gain K_k = −Q_ux / Q_uu; then
//! V_x = Q_x + K_kᵀ Q_u and V_xx = Q_xx + K_kᵀ Q_ux. The forward pass, for a step
//! length α, is τ̂_k = τ_k + α κ_k + K_k (x̂_k − x_k) and
//! x̂_{k+1} = F(x̂_k, τ̂_k) − (1 − α) f̄_{k+1}: each defect shrinks by (1 − α). A step
//! is taken if it lowers the merit J + w_gap Σ |f̄_k|₁ (μ ÷ 3), else the next α is
//! tried; when none is, μ × 10. At the end a closed-loop rollout
//! τ_k = τ̂_k + K_k (x_k − x̂_k) from the initial state makes the plan feasible:
//! every plan point is a step of the model from the one before.
//!
//! The plan's states, torques and Jacobians A_k, B_k are then what the preview
//! tracker's TV-LQR and estimator are built on ([`super::PreviewLqr::along`]).
//!
//! **Coarse steps** ([`PlanTuning::stride`] m > 1). FDDP plans on every m-th sample:
//! F is then `stride_substeps` RK4 steps over m T_s with τ1 held (a shorter last step
//! takes the samples left, with its share of the sub-steps), the target x*, f* is
//! taken at the steps' first samples and τ* is its mean over each step, and the
//! running cost of a step is weighted by the m samples it spans, so that J still
//! sums over the samples. The final rollout goes a sample at a time (F of one
//! sample, `substeps` sub-steps): within step k,
//! τ_j = ū_k + K_k (x_j − x̄_j), with x̄_j the samples of x̄_k under ū_k. So the plan
//! is a trajectory of the sampled model whatever the stride, and its A_k, B_k are
//! those of every sample. The work of an iteration falls by about m · `substeps` /
//! `stride_substeps` (5 at m = 10), and FDDP converges in fewer iterations on fewer
//! points (docs/FRICTION.md gives the measured figures).
//!
//! # Limits
//!
//! - The planner is told the friction; nothing here estimates it.
//! - A plan is computed at once ([`Planner::plan`]), or an iteration at a time
//!   ([`Planner::search_from`], [`PlanSearch`]), whose iterations are not yet cut
//!   into pieces of a sample's budget as the stable inversion's are: a 25 s plan
//!   takes about 9 s on the development machine (about 0.1 s an iteration, up to
//!   100 iterations) with a plan step a sample, and some 1–2 s with steps of 10
//!   samples, far beyond the budget of a sample.
//! - A push that makes joint 2 slide where the plan has it stuck is left to the
//!   tracker; recoveries that replan ([`Planner::plan_from`]) are an experiment
//!   (`adrc/examples/plan_recovery.rs`, docs/FRICTION.md).

use std::borrow::Cow;

use nalgebra::{Matrix4, RowVector4, Vector4};
use serde::{Deserialize, Serialize};

use super::tracker::{state_weight, Reference};
use crate::model::{rk4, rk4_jacobian, Pendubot, State};

/// The step lengths α the forward pass tries, in order.
const STEP_LENGTHS: [f64; 6] = [1.0, 0.5, 0.25, 0.1, 0.03, 0.01];
/// The regularisation μ of Q_uu at the start, and its floor and ceiling.
const MU_START: f64 = 1e-6;
const MU_MIN: f64 = 1e-10;
const MU_MAX: f64 = 1e10;

/// The weights and iterations of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanTuning {
    /// Diagonal of Q on δx = [θ1, θ2, θ̇1, θ̇2] (1/rad², 1/(rad/s)²).
    pub q: [f64; 4],
    /// Weight q_f on the flat output's error (c_f δx)² (1/rad²).
    pub q_flat: f64,
    /// Weight r on δτ1² (1/(N·m)²).
    pub r: f64,
    /// Weight w_N on the last state's |δx_N|².
    pub terminal: f64,
    /// Weight w_τ on (τ1 − sat τ1)², the torque beyond the command limit.
    pub torque_limit: f64,
    /// Weight w_gap of the defects in the merit.
    pub gap_weight: f64,
    /// FDDP iterations, at most.
    pub iterations: usize,
    /// FDDP stops when the plan is feasible and a step lowered the merit by less
    /// than this fraction of it.
    pub tolerance: f64,
    /// RK4 sub-steps of F per sample, and of the final rollout.
    pub substeps: u32,
    /// Samples a step of the plan spans (1: every sample). With m > 1 FDDP plans on
    /// every m-th sample with F over m T_s ([`Self::stride_substeps`] RK4 sub-steps),
    /// τ1 held over each step, and the final rollout steps every sample (module
    /// docs, "Coarse steps").
    pub stride: usize,
    /// RK4 sub-steps of F over a plan step of `stride` samples, when `stride` > 1
    /// (a shorter last step gets its share, at least one).
    pub stride_substeps: u32,
}

impl Default for PlanTuning {
    /// The weights of docs/FRICTION.md: the flat output's error first, the state
    /// and torque deviations light; up to 100 iterations of F with 2 sub-steps.
    fn default() -> Self {
        Self {
            q: [0.1, 0.1, 0.01, 0.01],
            q_flat: 1000.0,
            r: 0.01,
            terminal: 1000.0,
            torque_limit: 1e4,
            gap_weight: 1e3,
            iterations: 100,
            tolerance: 1e-6,
            substeps: 2,
            stride: 1,
            stride_substeps: 4,
        }
    }
}

/// Why there is no plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The first trajectory has fewer than two points, or the target not as many.
    #[error("the plan needs a first trajectory of at least two points and a target of as many, not {0}")]
    Guess(usize),
    /// The final rollout left the finite numbers.
    #[error("the plan's rollout is not finite at sample {0}")]
    NotFinite(usize),
}

/// A plan ([`Planner::plan`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The plan: states, torques and the schedule's f*; every state is the step of
    /// the one before (the reference's residual is 0).
    pub reference: Reference,
    /// (A_k, B_k) at each plan point (the last at the last state and torque).
    pub steps: Vec<(Matrix4<f64>, Vector4<f64>)>,
    /// The cost J of the plan.
    pub cost: f64,
    /// The largest defect |f̄_k|∞ when FDDP stopped, before the final rollout.
    pub max_defect: f64,
    /// The FDDP iterations whose step was taken.
    pub accepted: usize,
}

/// F(x, τ1) (module docs), with the torque `tau2` on joint 2.
fn step(model: &Pendubot, x: &State, tau1: f64, tau2: f64, h: f64, substeps: u32) -> State {
    let mut y = *x;
    rk4(model, &mut y, tau1, tau2, h, substeps);
    y
}

fn vector(x: &State) -> Vector4<f64> {
    Vector4::new(x[0], x[1], x[2], x[3])
}

/// The problem of one plan: the model, the target at the plan's points, the spans
/// of its steps and the weights.
struct Problem<'a> {
    planner: &'a Planner<'a>,
    /// The target at the plan's points: every `stride`-th sample, and the last; the
    /// torque of a step is the mean of the target's over the samples it spans.
    target: Cow<'a, Reference>,
    /// The samples each plan step spans: `stride`, but for a shorter last one.
    spans: Vec<usize>,
    q: Matrix4<f64>,
}

impl<'a> Problem<'a> {
    /// The problem towards `target` (a point a sample) on the points of the
    /// planner's stride.
    fn new(planner: &'a Planner<'a>, target: &'a Reference, q: Matrix4<f64>) -> Self {
        let n = target.states.len() - 1;
        let stride = planner.tuning.stride.max(1);
        let spans = spans(n, stride);
        Self {
            planner,
            // At stride 1 the plan's points are the samples: the target itself.
            target: if stride == 1 {
                Cow::Borrowed(target)
            } else {
                Cow::Owned(at_plan_points(target, &spans))
            },
            spans,
            q,
        }
    }

    fn tuning(&self) -> &PlanTuning {
        &self.planner.tuning
    }

    /// The samples a plan step spans (1: every sample).
    fn stride(&self) -> usize {
        self.tuning().stride.max(1)
    }

    /// The length (s) and RK4 sub-steps of plan step `k`.
    fn span(&self, k: usize) -> (f64, u32) {
        let (p, tuning) = (self.planner, self.tuning());
        if self.stride() == 1 {
            return (p.sample_time, tuning.substeps);
        }
        let samples = self.spans[k];
        let share = (u64::from(tuning.stride_substeps) * samples as u64).div_ceil(self.stride() as u64);
        let substeps = u32::try_from(share).unwrap_or(u32::MAX).max(1);
        (p.sample_time * samples as f64, substeps)
    }

    /// The weight of plan step `k`'s running cost: the samples it spans, so that J
    /// sums over the samples whatever the stride (1 at stride 1).
    fn weight(&self, k: usize) -> f64 {
        self.spans[k] as f64
    }

    /// F of plan step `k`, with the joint-2 torque of its first sample.
    fn step(&self, k: usize, x: &State, tau1: f64) -> State {
        let (h, substeps) = self.span(k);
        let tau2 = self.planner.joint2_at(k * self.stride());
        step(self.planner.model, x, tau1, tau2, h, substeps)
    }

    /// (A, B) of F of plan step `k` at (x, τ1): the RK4 step's own sensitivities
    /// ([`rk4_jacobian`]).
    fn jacobians(&self, k: usize, x: &State, tau1: f64) -> (Matrix4<f64>, Vector4<f64>) {
        let (h, substeps) = self.span(k);
        let tau2 = self.planner.joint2_at(k * self.stride());
        rk4_jacobian(self.planner.model, x, tau1, tau2, h, substeps)
    }

    /// τ1 beyond the command limit: τ1 − sat τ1.
    fn excess(&self, tau1: f64) -> f64 {
        self.planner
            .torque_limit
            .map_or(0.0, |l| tau1 - tau1.clamp(-l, l))
    }

    fn deviation(&self, k: usize, x: &State) -> Vector4<f64> {
        vector(x) - vector(&self.target.states[k])
    }

    /// J of the trajectory (`xs`, `us`) on the plan's points.
    fn cost(&self, xs: &[State], us: &[f64]) -> f64 {
        self.cost_against(&self.target, |k| self.weight(k), xs, us)
    }

    /// J of (`xs`, `us`) towards `target`, the running cost of point k weighted by
    /// `weight(k)`.
    fn cost_against(
        &self,
        target: &Reference,
        weight: impl Fn(usize) -> f64,
        xs: &[State],
        us: &[f64],
    ) -> f64 {
        let n = us.len();
        let tuning = self.tuning();
        let running: f64 = (0..n)
            .map(|k| {
                let dx = vector(&xs[k]) - vector(&target.states[k]);
                let du = us[k] - target.torques[k];
                weight(k)
                    * ((dx.transpose() * self.q * dx)[0]
                        + tuning.r * du * du
                        + tuning.torque_limit * self.excess(us[k]).powi(2))
            })
            .sum();
        let last = vector(&xs[n]) - vector(&target.states[n]);
        running + tuning.terminal * last.norm_squared()
    }

    /// The first trajectory of FDDP from `states` at the plan's points and the
    /// `torques` of its steps, cut to the limit: the defects grow where they are cut,
    /// which FDDP closes as it closes the friction's.
    fn trajectory(&self, xs: Vec<State>, torques: &[f64]) -> Trajectory {
        let plan_steps = self.spans.len();
        let us: Vec<f64> = torques[..plan_steps]
            .iter()
            .map(|&u| u - self.excess(u))
            .collect();
        let defects = std::iter::once(Vector4::zeros())
            .chain((0..plan_steps).map(|k| vector(&self.step(k, &xs[k], us[k])) - vector(&xs[k + 1])))
            .collect();
        Trajectory { xs, us, defects }
    }

    /// The merit of a trajectory: its cost and its defects.
    fn merit(&self, t: &Trajectory) -> f64 {
        let gaps: f64 = t.defects.iter().map(|d| d.abs().sum()).sum();
        self.cost(&t.xs, &t.us) + self.tuning().gap_weight * gaps
    }
}

/// The samples each plan step spans, for `n` samples at `stride`: `stride` each,
/// the last the rest.
fn spans(n: usize, stride: usize) -> Vec<usize> {
    let stride = stride.max(1);
    (0..n.div_ceil(stride))
        .map(|k| stride.min(n - k * stride))
        .collect()
}

/// `r` (a point a sample) at the plan's points: the states and f* at the start of
/// every step and at the end, the torques the mean over each step's samples (the
/// last point keeps the last torque, if `r` has one).
fn at_plan_points(r: &Reference, spans: &[usize]) -> Reference {
    let n = r.states.len() - 1;
    let starts: Vec<usize> = spans
        .iter()
        .scan(0, |start, &m| {
            let k = *start;
            *start += m;
            Some(k)
        })
        .chain(std::iter::once(n))
        .collect();
    let mut torques: Vec<f64> = starts
        .iter()
        .zip(spans)
        .map(|(&k, &m)| r.torques[k..k + m].iter().sum::<f64>() / m as f64)
        .collect();
    torques.extend(r.torques.get(n).copied());
    Reference {
        states: starts.iter().map(|&k| r.states[k]).collect(),
        torques,
        flat: starts.iter().map(|&k| r.flat[k]).collect(),
        residual: r.residual,
    }
}

/// A trajectory of FDDP: states x_0..x_N, torques τ_0..τ_{N−1} and defects
/// f̄_0..f̄_N (f̄_0 = 0: x_0 is the initial state).
#[derive(Debug, Clone)]
struct Trajectory {
    xs: Vec<State>,
    us: Vec<f64>,
    defects: Vec<Vector4<f64>>,
}

impl Trajectory {
    fn is_feasible(&self) -> bool {
        self.defects.iter().all(|d| d.amax() == 0.0)
    }

    fn max_defect(&self) -> f64 {
        self.defects.iter().map(|d| d.amax()).fold(0.0, f64::max)
    }
}

/// The backward pass's result: feed-forward steps κ_k and gains K_k.
struct Pass {
    feedforward: Vec<f64>,
    gains: Vec<RowVector4<f64>>,
}

/// The backward pass (module docs), or `None` if some Q_uu is not positive.
fn backward(p: &Problem, t: &Trajectory, steps: &[(Matrix4<f64>, Vector4<f64>)], mu: f64) -> Option<Pass> {
    let Trajectory { xs, us, defects } = t;
    let n = us.len();
    let w = p.tuning().terminal;
    let mut vx = p.deviation(n, &xs[n]) * (2.0 * w);
    let mut vxx = Matrix4::identity() * (2.0 * w);
    let mut pass = Pass {
        feedforward: vec![0.0; n],
        gains: vec![RowVector4::zeros(); n],
    };
    for k in (0..n).rev() {
        let (a, b) = &steps[k];
        let vx_next = vx + vxx * defects[k + 1];
        let w = p.weight(k);
        let lx = p.q * p.deviation(k, &xs[k]) * (2.0 * w);
        let excess = p.excess(us[k]);
        let lu =
            w * (2.0 * p.tuning().r * (us[k] - p.target.torques[k]) + 2.0 * p.tuning().torque_limit * excess);
        let luu = w
            * (2.0 * p.tuning().r
                + if excess != 0.0 {
                    2.0 * p.tuning().torque_limit
                } else {
                    0.0
                });
        let qx = lx + a.transpose() * vx_next;
        let qu = lu + (b.transpose() * vx_next)[0];
        let vxx_b = vxx * b;
        let qxx = p.q * (2.0 * w) + a.transpose() * vxx * a;
        let qux = vxx_b.transpose() * a;
        let quu = luu + (b.transpose() * vxx_b)[0] + mu;
        if quu.is_nan() || quu <= 0.0 {
            return None;
        }
        let (kff, gain) = (-qu / quu, -qux / quu);
        vx = qx + gain.transpose() * qu;
        vxx = qxx + gain.transpose() * qux;
        vxx = (vxx + vxx.transpose()) / 2.0;
        pass.feedforward[k] = kff;
        pass.gains[k] = gain;
    }
    Some(pass)
}

/// The forward pass for step length `alpha` from `t`, or `None` if it left the
/// finite numbers.
fn forward(p: &Problem, t: &Trajectory, pass: &Pass, alpha: f64) -> Option<Trajectory> {
    let Trajectory { xs, us, defects } = t;
    let n = us.len();
    let mut new_xs = Vec::with_capacity(n + 1);
    let mut new_us = Vec::with_capacity(n);
    let mut new_defects = Vec::with_capacity(n + 1);
    new_xs.push(xs[0]);
    new_defects.push(Vector4::zeros());
    for k in 0..n {
        let dx = vector(&new_xs[k]) - vector(&xs[k]);
        let u = us[k] + alpha * pass.feedforward[k] + (pass.gains[k] * dx)[0];
        let next = p.step(k, &new_xs[k], u);
        let defect = defects[k + 1] * (1.0 - alpha);
        let x = [
            next[0] - defect[0],
            next[1] - defect[1],
            next[2] - defect[2],
            next[3] - defect[3],
        ];
        if !(u.is_finite() && x.iter().all(|v| v.is_finite())) {
            return None;
        }
        new_us.push(u);
        new_xs.push(x);
        new_defects.push(defect);
    }
    Some(Trajectory {
        xs: new_xs,
        us: new_us,
        defects: new_defects,
    })
}

/// What plans are made with: the model with the friction it is told, the flat
/// output, the sample time, the command limit, a joint-2 torque and the weights.
#[derive(Debug, Clone, Copy)]
pub struct Planner<'a> {
    /// The model, with the joint friction the planner is told.
    pub model: &'a Pendubot,
    /// The flat output's θ1 coefficient c_f1 (6).
    pub c_f1: f64,
    /// The sample time (s).
    pub sample_time: f64,
    /// The command limit (N·m) beyond which τ1 is penalised (w_τ); `None`: none.
    pub torque_limit: Option<f64>,
    /// A torque on joint 2 (N·m) at the plan's start: an estimate of a push (0:
    /// none).
    pub joint2_torque: f64,
    /// The time constant T (s, positive) over which that torque decays over the
    /// plan, as exp(−t/T) from the plan's start; `f64::INFINITY` (the default): held
    /// over the whole plan.
    pub joint2_time_constant: f64,
    /// The weights and iterations.
    pub tuning: PlanTuning,
}

impl<'a> Planner<'a> {
    /// A planner for `model` at `sample_time` with the default weights, no
    /// joint-2 torque, and τ1 within ±`torque_limit`.
    pub fn new(model: &'a Pendubot, c_f1: f64, sample_time: f64, torque_limit: Option<f64>) -> Self {
        Self {
            model,
            c_f1,
            sample_time,
            torque_limit,
            joint2_torque: 0.0,
            joint2_time_constant: f64::INFINITY,
            tuning: PlanTuning::default(),
        }
    }

    /// The joint-2 torque the plan holds over sample `k` (N·m): `joint2_torque`
    /// decayed over k samples (exactly `joint2_torque` when it is held).
    fn joint2_at(&self, k: usize) -> f64 {
        let t = k as f64 * self.sample_time;
        self.joint2_torque * (-t / self.joint2_time_constant).exp()
    }

    /// The plan from `guess`, the frictionless stable inversion of the schedule
    /// (module docs): [`Self::plan_from`] with the guess as both target and first
    /// trajectory. A τ1 beyond the limit is penalised: the inversion's τ1 has a spike
    /// of some 180 N·m where θ2 crosses 0 in the big move (the passive row's θ̈1
    /// coefficient β3 (1 − cos θ2) vanishes there), which the tracker's command limit
    /// would cut.
    pub fn plan(&self, guess: &Reference) -> Result<Plan, PlanError> {
        self.plan_from(guess, guess)
    }

    /// The plan towards `target` (the x*_k, τ*_k and f*_k of the cost), FDDP
    /// starting from the trajectory `first` (its states, the first of which is the
    /// plan's initial state, and its torques, cut to the limit): the target and the
    /// first trajectory have the same number of points. A recovery plans towards the
    /// rest it left, from a rollout of the law that caught the Pendubot.
    pub fn plan_from(&self, target: &Reference, first: &Reference) -> Result<Plan, PlanError> {
        let mut search = self.search_from(target, first)?;
        while search.iterate() {}
        search.finish()
    }

    /// The FDDP search of [`Self::plan_from`], before its first iteration: the
    /// caller iterates it ([`PlanSearch::iterate`]) and makes the plan
    /// ([`PlanSearch::finish`]) when it chooses. Iterated until it is done and
    /// finished, it is [`Self::plan_from`] to the bit.
    pub fn search_from<'s>(
        &'s self,
        target: &'s Reference,
        first: &Reference,
    ) -> Result<PlanSearch<'s>, PlanError> {
        let (c_f1, tuning) = (self.c_f1, &self.tuning);
        let points = first.states.len();
        let consistent = target.states.len() == points
            && target.torques.len() >= points - 1
            && first.torques.len() >= points - 1
            && target.flat.len() == points;
        if points < 2 || !consistent {
            return Err(PlanError::Guess(points));
        }
        let q = state_weight(tuning.q, tuning.q_flat, c_f1);
        let problem = Problem::new(self, target, q);
        let first = at_plan_points(first, &problem.spans);
        let trajectory = problem.trajectory(first.states, &first.torques);
        let merit = problem.merit(&trajectory);
        Ok(PlanSearch {
            problem,
            target,
            trajectory,
            merit,
            mu: MU_START,
            accepted: 0,
            iterations: 0,
            last_pass: None,
            converged: false,
        })
    }
}

/// An FDDP search ([`Planner::search_from`]) that goes one iteration at a time, so
/// that its caller can stop between iterations: to keep the most promising of
/// several starts, or to spread a plan over samples.
pub struct PlanSearch<'a> {
    problem: Problem<'a>,
    /// The target a sample at a time, for the final rollout's cost.
    target: &'a Reference,
    trajectory: Trajectory,
    merit: f64,
    mu: f64,
    accepted: usize,
    iterations: usize,
    /// The last backward pass: its gains close the final rollout's loop.
    last_pass: Option<Pass>,
    converged: bool,
}

impl PlanSearch<'_> {
    /// One FDDP iteration (module docs): the Jacobians along the trajectory, the
    /// backward pass and the line search. Whether the search goes on: false once it
    /// has converged or used its iterations (then this does nothing).
    pub fn iterate(&mut self) -> bool {
        if self.is_done() {
            return false;
        }
        self.iterations += 1;
        let p = &self.problem;
        let t = &self.trajectory;
        let steps: Vec<_> = (0..p.spans.len())
            .map(|k| p.jacobians(k, &t.xs[k], t.us[k]))
            .collect();
        let Some(pass) = backward(p, t, &steps, self.mu) else {
            self.mu = (self.mu * 10.0).min(MU_MAX);
            return !self.is_done();
        };
        let before = self.merit;
        let mut taken = false;
        for alpha in STEP_LENGTHS {
            if let Some(next) = forward(p, &self.trajectory, &pass, alpha) {
                let new_merit = p.merit(&next);
                if new_merit < self.merit {
                    (self.trajectory, self.merit) = (next, new_merit);
                    taken = true;
                    break;
                }
            }
        }
        self.last_pass = Some(pass);
        if taken {
            self.accepted += 1;
            self.mu = (self.mu / 3.0).max(MU_MIN);
            // Feasible, and the last step gained next to nothing: converged.
            let tolerance = self.problem.tuning().tolerance;
            if self.trajectory.is_feasible() && before - self.merit <= tolerance * self.merit {
                self.converged = true;
            }
        } else {
            self.mu = (self.mu * 10.0).min(MU_MAX);
        }
        !self.is_done()
    }

    /// Whether the search has converged or used its iterations.
    pub fn is_done(&self) -> bool {
        self.converged || self.iterations >= self.problem.tuning().iterations
    }

    /// The merit J + w_gap Σ |f̄_k|₁ of the current trajectory on the plan's points.
    pub fn merit(&self) -> f64 {
        self.merit
    }

    /// The iterations made so far, taken or not.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// The plan: the final rollout around the current trajectory.
    pub fn finish(self) -> Result<Plan, PlanError> {
        rollout(
            &self.problem,
            self.target,
            &self.trajectory,
            self.last_pass.as_ref(),
            self.accepted,
        )
    }
}

/// The step of sample `k`: F of a plan of stride 1.
fn sample_step(planner: &Planner, k: usize, x: &State, tau1: f64) -> State {
    let (tau2, substeps) = (planner.joint2_at(k), planner.tuning.substeps);
    step(planner.model, x, tau1, tau2, planner.sample_time, substeps)
}

/// The plan: the closed-loop rollout around the optimised trajectory from x_0, a
/// sample at a time, which makes it feasible (every plan point a step of the model
/// from the one before). Within a plan step of several samples, the feedback of its
/// gain acts at every sample on the deviation from x̄_k's own samples under ū_k.
fn rollout(
    p: &Problem,
    target: &Reference,
    t: &Trajectory,
    pass: Option<&Pass>,
    accepted: usize,
) -> Result<Plan, PlanError> {
    let planner = p.planner;
    let n = target.states.len() - 1;
    let mut states = Vec::with_capacity(n + 1);
    let mut torques = Vec::with_capacity(n + 1);
    states.push(t.xs[0]);
    for (k, &span) in p.spans.iter().enumerate() {
        let start = states.len() - 1;
        let mut planned = t.xs[k];
        for j in start..start + span {
            let dx = vector(&states[j]) - vector(&planned);
            let feedback = pass.map_or(0.0, |pass| (pass.gains[k] * dx)[0]);
            let u = t.us[k] + feedback;
            if span > 1 {
                planned = sample_step(planner, j, &planned, t.us[k]);
            }
            let next = sample_step(planner, j, &states[j], u);
            if !(u.is_finite() && next.iter().all(|v| v.is_finite())) {
                return Err(PlanError::NotFinite(j));
            }
            torques.push(u);
            states.push(next);
        }
    }
    // The last point keeps the target's final torque (the rest's gravity torque).
    let last = t.us[p.spans.len() - 1];
    torques.push(target.torques.get(n).copied().unwrap_or(last));
    let (h, substeps) = (planner.sample_time, planner.tuning.substeps);
    let sample_jacobians = |k: usize| {
        let tau2 = planner.joint2_at(k);
        rk4_jacobian(planner.model, &states[k], torques[k], tau2, h, substeps)
    };
    let steps = (0..=n).map(sample_jacobians).collect();
    let cost = p.cost_against(target, |_| 1.0, &states, &torques[..n]);
    Ok(Plan {
        reference: Reference {
            states,
            torques,
            flat: target.flat.clone(),
            residual: 0.0,
        },
        steps,
        cost,
        max_defect: t.max_defect(),
        accepted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::model::Friction;
    use crate::preview::{paper, stable_inversion, PreviewLqr, PreviewTuning, TrackerSpec, Tracking};
    use crate::Measurement;

    /// The tests' planner on `told`: 1 ms samples and the suite's 5.5 N·m limit.
    fn planner_on(told: &Pendubot, c_f1: f64) -> Planner<'_> {
        Planner::new(told, c_f1, 1e-3, Some(5.5))
    }

    /// The paper's model told a joint-2 Coulomb friction `c` (smoothed at 0.01 rad/s,
    /// as in the suite), the frictionless inversion of the first 6 s of the
    /// schedule (the first move, 3 s to 5 s), and c_f1.
    fn problem(c: f64) -> (Pendubot, Reference, f64) {
        let (params, schedule) = paper();
        let smooth = Friction {
            coulomb_velocity: 0.01,
            ..Friction::default()
        };
        let guess = stable_inversion(&params, smooth, &schedule, 1e-3, 6.0).unwrap();
        let told = Pendubot::new(
            &params,
            Friction {
                coulomb: [0.0, c],
                ..smooth
            },
        );
        let c_f1 = crate::Linearization::new(&params)
            .unwrap()
            .flat_theta1_coefficient();
        (told, guess, c_f1)
    }

    /// Every point of `r` is the step of the one before under the joint-2 torque
    /// `tau2`, to the bit, and `r` holds f within 0.01 rad of f*.
    fn assert_holds_f_as_a_rollout(told: &Pendubot, r: &Reference, tau2: f64, c_f1: f64) {
        for k in 0..r.states.len() - 1 {
            let next = step(told, &r.states[k], r.torques[k], tau2, 1e-3, 2);
            assert_eq!(next, r.states[k + 1], "k = {k}");
        }
        let error = r.max_flat_error(c_f1);
        assert!(error < 0.01, "max |e_f| of the plan {error}");
    }

    /// `tracker` on the model it was told, positions only (4 RK4 sub-steps a
    /// sample), from `x0` for `samples` samples with the joint-2 torque `push(k)`:
    /// |e_f| of every sample, or None if link 2 falls.
    fn closed_loop(
        tracker: PreviewLqr,
        told: &Pendubot,
        x0: State,
        samples: usize,
        push: impl Fn(usize) -> f64,
    ) -> Option<Vec<f64>> {
        let mut tracking = Tracking::new(tracker);
        let mut x = x0;
        let mut errors = Vec::with_capacity(samples);
        for k in 0..samples {
            let s = tracking
                .step(Measurement {
                    theta1: x[0],
                    theta2: x[1],
                })
                .unwrap();
            errors.push(s.tracking_error.abs());
            rk4(told, &mut x, s.tau1, push(k), 1e-3, 4);
            if x[1].abs() >= std::f64::consts::FRAC_PI_2 {
                return None;
            }
        }
        Some(errors)
    }

    /// `plan` took fewer accepted iterations than `other`, to a cost within 5 % of
    /// its.
    fn assert_fewer_iterations_to_a_near_cost(plan: &Plan, other: &Plan) {
        let (n, m) = (plan.accepted, other.accepted);
        assert!(n < m, "{n} iterations against {m}");
        let (j, k) = (plan.cost, other.cost);
        assert!(j < 1.05 * k, "a cost of {j} against {k}");
    }

    /// max |τ1 − τ1'| of two plans over their common points.
    fn torques_apart(a: &Plan, b: &Plan) -> f64 {
        a.reference
            .torques
            .iter()
            .zip(&b.reference.torques)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    /// The largest of `errors`.
    fn largest(errors: &[f64]) -> f64 {
        errors.iter().copied().fold(0.0, f64::max)
    }

    /// With 0.038 N·m of Coulomb friction on joint 2 the frictionless inversion's
    /// torques, played open loop, leave the flat output's schedule by far more than
    /// 0.1 rad; the plan is a trajectory of the model (every point the step of the
    /// one before, to the bit) that holds f within 0.01 rad of it, with τ1 within
    /// the suite's 5.5 N·m but for the penalty's small excess.
    #[test]
    fn the_plan_is_a_trajectory_of_the_model_that_holds_the_flat_output() {
        let (told, guess, c_f1) = problem(0.038);
        let mut open_loop = guess.clone();
        for k in 0..guess.torques.len() - 1 {
            open_loop.states[k + 1] = step(&told, &open_loop.states[k], guess.torques[k], 0.0, 1e-3, 2);
        }
        assert!(open_loop.max_flat_error(c_f1) > 0.1);
        let plan = planner_on(&told, c_f1).plan(&guess).unwrap();
        let r = &plan.reference;
        assert_eq!(r.states.len(), guess.states.len());
        assert_eq!(r.states[0], guess.states[0]);
        assert_holds_f_as_a_rollout(&told, r, 0.0, c_f1);
        let tau = r.torques.iter().fold(0.0, |m: f64, t| m.max(t.abs()));
        assert!(tau < 5.6, "max |τ1| of the plan {tau}");
        assert_eq!(plan.steps.len(), r.states.len());
        assert!(plan.accepted > 0 && plan.cost.is_finite());
    }

    /// Without friction the guess is already a trajectory of the model but for the
    /// inversion's discretisation: FDDP closes its small defects at once.
    #[test]
    fn without_friction_the_plan_is_the_inversion() {
        let (told, guess, c_f1) = problem(0.0);
        let plan = planner_on(&told, c_f1).plan(&guess).unwrap();
        let drift = plan
            .reference
            .states
            .iter()
            .zip(&guess.states)
            .map(|(a, b)| (0..4).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        assert!(drift < 1e-3, "{drift}");
        assert!(plan.reference.max_flat_error(c_f1) < 1e-3);
    }

    /// The preview tracker along the plan ([`crate::preview::PreviewLqr::along`]),
    /// positions only, on the model it was told (4 RK4 sub-steps a sample): the first
    /// move with 0.038 N·m on joint 2 to within 0.01 rad of f*, where the tracker of
    /// the frictionless inversion is off by more than 0.05 rad, or lets link 2 fall.
    #[test]
    fn the_tracker_along_the_plan_holds_the_flat_output_through_stick_and_slip() {
        let (told, guess, c_f1) = problem(0.038);
        let (params, schedule) = paper();
        let spec = TrackerSpec {
            model: &params,
            friction: *told.friction(),
            schedule: &schedule,
            sample_time: 1e-3,
            horizon: 6.0,
            torque_limit: Some(5.5),
            tuning: &PreviewTuning::default(),
        };
        let run = |tracker: PreviewLqr| {
            closed_loop(tracker, &told, guess.states[0], 6000, |_| 0.0).map_or(f64::INFINITY, |e| largest(&e))
        };
        let plan = planner_on(&told, c_f1).plan(&guess).unwrap();
        let along = run(PreviewLqr::along(&spec, plan).unwrap());
        assert!(along < 0.01, "along the plan: max |e_f| {along}");
        let unplanned = TrackerSpec {
            friction: Friction {
                coulomb_velocity: 0.01,
                ..Friction::default()
            },
            ..spec
        };
        let blind = run(PreviewLqr::new(&unplanned).unwrap());
        assert!(
            blind > 0.05,
            "the frictionless inversion's tracker: max |e_f| {blind}"
        );
    }

    /// At the rest, with 0.038 N·m of Coulomb friction on joint 2, the suite's push
    /// on link 2 (0.05 N·m for 0.2 s at 1 s), which barely exceeds the friction.
    /// The tracker along the plan with [`PreviewTuning::stuck`] keeps f within
    /// 0.05 rad of f*, and within 0.02 rad in the last second of 12. With
    /// [`PreviewTuning::heavy`], whose law asks a stuck joint for rates it cannot
    /// give, f is still more than 0.05 rad off then (the suite's bound for the last
    /// 5 s).
    #[test]
    fn the_stuck_tuning_holds_joint_2_through_a_push_at_its_friction() {
        let (params, _) = paper();
        let rest = crate::Schedule::constant(0.0);
        let smooth = Friction {
            coulomb_velocity: 0.01,
            ..Friction::default()
        };
        let friction = Friction {
            coulomb: [0.0, 0.038],
            ..smooth
        };
        let told = Pendubot::new(&params, friction);
        let c_f1 = crate::Linearization::new(&params)
            .unwrap()
            .flat_theta1_coefficient();
        let guess = stable_inversion(&params, smooth, &rest, 1e-3, 6.0).unwrap();
        let plan = planner_on(&told, c_f1).plan(&guess).unwrap();
        let run = |tuning: &PreviewTuning| {
            let spec = TrackerSpec {
                model: &params,
                friction,
                schedule: &rest,
                sample_time: 1e-3,
                horizon: 6.0,
                torque_limit: Some(5.5),
                tuning,
            };
            let push = |k: usize| if (1000..1200).contains(&k) { 0.05 } else { 0.0 };
            let tracker = PreviewLqr::along(&spec, plan.clone()).unwrap();
            closed_loop(tracker, &told, guess.states[0], 12_000, push)
                .map_or((f64::INFINITY, f64::INFINITY), |e| {
                    (largest(&e), largest(&e[11_000..]))
                })
        };
        let (worst, late) = run(&PreviewTuning::stuck());
        assert!(
            worst < 0.05 && late < 0.02,
            "stuck: max |e_f| {worst}, in the last second {late}"
        );
        let (_, late) = run(&PreviewTuning::heavy());
        assert!(late > 0.05, "heavy: max |e_f| in the last second {late}");
    }

    /// A plan for one friction is a warm start for another (`plan_from` with the
    /// inversion as the target): feasible from its first iteration, it converges in
    /// fewer iterations than the cold start from the inversion, to a cost within
    /// 5 % of the cold start's (2 % above it for these two).
    #[test]
    fn a_plan_warm_starts_the_plan_of_another_friction() {
        let (near, guess, c_f1) = problem(0.034);
        let (told, ..) = problem(0.038);
        let first = planner_on(&near, c_f1).plan(&guess).unwrap();
        let planner = planner_on(&told, c_f1);
        let warm = planner.plan_from(&guess, &first.reference).unwrap();
        let cold = planner.plan(&guess).unwrap();
        assert_fewer_iterations_to_a_near_cost(&warm, &cold);
        assert!(warm.reference.max_flat_error(c_f1) < 0.01);
    }

    /// A search iterated to its end and finished is the plan of `plan_from`, to the
    /// bit, its merit falling at every iteration; a finished search iterates no
    /// more; stopped early, it still finishes to a trajectory of the model.
    #[test]
    fn a_search_in_steps_is_the_plan_at_once() {
        let (told, guess, c_f1) = problem(0.038);
        let planner = Planner {
            tuning: PlanTuning {
                stride: 10,
                iterations: 30,
                ..PlanTuning::default()
            },
            ..planner_on(&told, c_f1)
        };
        let at_once = planner.plan_from(&guess, &guess).unwrap();
        let mut search = planner.search_from(&guess, &guess).unwrap();
        let mut merits = vec![search.merit()];
        while search.iterate() {
            merits.push(search.merit());
        }
        merits.push(search.merit());
        assert_eq!(search.iterations(), 30);
        assert!(search.is_done() && !search.iterate() && search.iterations() == 30);
        assert!(merits.windows(2).all(|m| m[1] <= m[0]), "{merits:?}");
        assert!(merits[merits.len() - 1] < merits[0]);
        let in_steps = search.finish().unwrap();
        assert_eq!(in_steps.reference.states, at_once.reference.states);
        assert_eq!(in_steps.reference.torques, at_once.reference.torques);
        assert_eq!(in_steps.cost.to_bits(), at_once.cost.to_bits());
        assert_eq!(in_steps.accepted, at_once.accepted);

        let mut early = planner.search_from(&guess, &guess).unwrap();
        for _ in 0..20 {
            early.iterate();
        }
        assert!(early.merit() >= merits[merits.len() - 1]);
        let plan = early.finish().unwrap();
        let r = &plan.reference;
        for k in 0..r.states.len() - 1 {
            assert_eq!(
                step(&told, &r.states[k], r.torques[k], 0.0, 1e-3, 2),
                r.states[k + 1],
                "{k}"
            );
        }
    }

    /// A torque held on joint 2 (an estimated push; 0.002 N·m here) is part of the
    /// plan's model: every point is the step of the one before under it, and the plan
    /// still holds f within 0.01 rad, with a τ1 other than the plan without it.
    #[test]
    fn a_joint_2_torque_is_planned_for() {
        let (told, guess, c_f1) = problem(0.038);
        let planner = Planner {
            joint2_torque: 0.002,
            ..planner_on(&told, c_f1)
        };
        let pushed = planner.plan(&guess).unwrap();
        let r = &pushed.reference;
        assert_holds_f_as_a_rollout(&told, r, 0.002, c_f1);
        let still = planner_on(&told, c_f1).plan(&guess).unwrap();
        let apart = torques_apart(&pushed, &still);
        assert!(apart > 1e-3, "max |Δτ1| {apart}");
    }

    /// A plan of 10-sample steps (F over 10 ms in 4 RK4 sub-steps, τ1 held over a
    /// step) is still a trajectory of the model a sample at a time, to the bit, that
    /// holds f within 0.01 rad; FDDP takes fewer iterations on its 600 points than on
    /// the 6 000 samples, to a cost within 5 % of theirs (1 % above it here).
    #[test]
    fn a_plan_of_ten_sample_steps_is_a_trajectory_of_every_sample() {
        let (told, guess, c_f1) = problem(0.038);
        let fine = planner_on(&told, c_f1);
        let coarse = Planner {
            tuning: PlanTuning {
                stride: 10,
                ..fine.tuning
            },
            ..fine
        };
        let plan = coarse.plan(&guess).unwrap();
        let r = &plan.reference;
        assert_eq!(r.states.len(), guess.states.len());
        assert_eq!(plan.steps.len(), r.states.len());
        assert_holds_f_as_a_rollout(&told, r, 0.0, c_f1);
        let every_sample = fine.plan(&guess).unwrap();
        assert_fewer_iterations_to_a_near_cost(&plan, &every_sample);
    }

    /// The steps of a plan whose samples are not a multiple of its stride: all of
    /// `stride` but the last, which takes the rest; its target torque is the mean over
    /// each step's samples. A plan of 1 005 samples at stride 10 ends on the last
    /// sample, every point a step of the one before.
    #[test]
    fn the_last_plan_step_takes_the_samples_left() {
        assert_eq!(spans(25, 10), vec![10, 10, 5]);
        assert_eq!(spans(20, 10), vec![10, 10]);
        assert_eq!(spans(3, 1), vec![1, 1, 1]);
        let (told, mut guess, c_f1) = problem(0.038);
        guess.states.truncate(1006);
        guess.flat.truncate(1006);
        guess.torques.truncate(1006);
        let spans = spans(1005, 10);
        let points = at_plan_points(&guess, &spans);
        assert_eq!(points.states.len(), 102);
        assert_eq!(points.states[101], guess.states[1005]);
        let mean = guess.torques[1000..1005].iter().sum::<f64>() / 5.0;
        assert_eq!(points.torques[100], mean);
        assert_eq!(points.torques[101], guess.torques[1005]);
        let planner = Planner {
            tuning: PlanTuning {
                stride: 10,
                ..PlanTuning::default()
            },
            ..planner_on(&told, c_f1)
        };
        let plan = planner.plan(&guess).unwrap();
        assert_eq!(plan.reference.states.len(), 1006);
        assert_holds_f_as_a_rollout(&told, &plan.reference, 0.0, c_f1);
    }

    /// A joint-2 torque that decays over the plan (0.002 N·m, T = 0.5 s) is planned
    /// for sample by sample: every point is the step of the one before under
    /// 0.002 exp(−t_k/T), and the plan is neither the held torque's nor the plan
    /// without one.
    #[test]
    fn a_decaying_joint_2_torque_is_planned_for() {
        let (told, guess, c_f1) = problem(0.038);
        let held = Planner {
            joint2_torque: 0.002,
            ..planner_on(&told, c_f1)
        };
        let decaying = Planner {
            joint2_time_constant: 0.5,
            ..held
        };
        let plan = decaying.plan(&guess).unwrap();
        let r = &plan.reference;
        for k in 0..r.states.len() - 1 {
            let tau2 = 0.002 * (-(k as f64 * 1e-3) / 0.5).exp();
            let next = step(&told, &r.states[k], r.torques[k], tau2, 1e-3, 2);
            assert_eq!(next, r.states[k + 1], "k = {k}");
        }
        assert!(r.max_flat_error(c_f1) < 0.01);
        let without = planner_on(&told, c_f1).plan(&guess).unwrap();
        assert!(torques_apart(&plan, &held.plan(&guess).unwrap()) > 1e-4);
        assert!(torques_apart(&plan, &without) > 1e-4);
    }

    #[test]
    fn a_target_of_another_length_is_refused() {
        let (told, guess, c_f1) = problem(0.0);
        let mut short = guess.clone();
        short.states.pop();
        short.flat.pop();
        let e = Planner::new(&told, c_f1, 1e-3, None)
            .plan_from(&short, &guess)
            .unwrap_err();
        assert_eq!(e, PlanError::Guess(guess.states.len()));
    }

    #[test]
    fn a_guess_of_one_point_is_refused() {
        let (told, mut guess, c_f1) = problem(0.0);
        guess.states.truncate(1);
        assert_eq!(
            Planner::new(&told, c_f1, 1e-3, None).plan(&guess).unwrap_err(),
            PlanError::Guess(1)
        );
    }
}
