//! The replanning controller: the preview family for a joint-2 friction it is not
//! told, viscous or Coulomb (docs/FRICTION.md, "The replanning controller").
//! Positions only, 1 ms, the torque within the command limit.
//!
//! 1. **Probe** ([`GuessedProbe`]): from the upright rest it probes the flat
//!    output on the guess of a stuck joint of friction [`ReplanningTuning::guess`],
//!    handing over to the free guess's law once joint 2 slides
//!    ([`ReplanningTuning::slide`]). The probe ends [`ReplanningTuning::probe_cut`]
//!    after that handover, or at the takeover ([`Probe::takeover`]) if joint 2
//!    never slid. From the windows in which joint 2 slid, [`CoulombEstimator`]
//!    tells a viscous b̂ from a Coulomb ĉ by least squares where the windows can,
//!    with an error of the model's β2 as a third unknown
//!    ([`CoulombEstimator::estimate_with_model_error`]; without it from two
//!    windows, [`CoulombEstimator::estimate_with_viscous`]), and takes all of it
//!    as ĉ where they cannot (one window).
//! 2. **Viscous or Coulomb.** Below [`ReplanningTuning::min_coulomb`] of ĉ the
//!    friction is taken as viscous: the preview's tracker for b̂
//!    ([`super::probing`]: the stable inversion of the schedule with b̂, its
//!    weights from light to heavy with b̂), and nothing below. Otherwise:
//! 3. **The schedule's plan** for ĉ: FDDP through stick and slip
//!    ([`Planner::plan`]) from the frictionless stable inversion of the schedule,
//!    on plan steps of [`ReplanningTuning::schedule_stride`] samples (the plan of
//!    every sample if that rollout diverges), tracked by a time-varying LQR
//!    ([`PreviewLqr::along`]) with a heavy weight on δθ̇2
//!    ([`ReplanningTuning::q_rate2`]), which holds a stuck joint stuck.
//! 4. **The estimate** of [θ1, θ2, θ̇1, θ̇2, d1, d2] is the told model itself
//!    (RK4), corrected by the steady-state Kalman gain of the frictionless final
//!    rest: d1 is a torque on joint 1 (an ESO's extended state, cancelled in the
//!    law), d2 one on joint 2 (a push), each a random walk.
//! 5. **Recovery.** When the estimated θ̇2 leaves the tracked plan's by more than
//!    [`ReplanningTuning::slip`], the frictionless LQR of the final rest catches
//!    the Pendubot, and a replan is decided: FDDP back onto the schedule's plan
//!    over [`ReplanningTuning::horizon`], with d̂2 held over it, from the state
//!    predicted at the handover. Its starts are the last plan's remainder, the
//!    schedule's plan itself and a rollout of the catch law; each gets
//!    [`ReplanningTuning::screen_iterations`] iterations and the lowest merit goes
//!    on to the end. A plan FDDP left infeasible by more than
//!    [`ReplanningTuning::max_defect`] is refused, and the catch law holds until
//!    the next. A receding horizon replans every [`ReplanningTuning::every`] until
//!    the estimate is back within [`SETTLED`] of the schedule's plan, whose
//!    tracker then takes over again.
//! 6. **A fixed handover.** A replan decided at sample k takes over at
//!    k + [`ReplanningTuning::latency`], and so does the news of a refusal; no
//!    replan is decided while one is pending. A planner beside the loop has that
//!    long to deliver, and every torque is the same whether it took all of it or
//!    none: the result is a function of the inputs alone.
//!
//! 7. **No command at the Nyquist frequency** on the probe and the viscous
//!    path ([`ReplanningTuning::average_command`]): the torque commanded is
//!    c_k = (u_k + u_{k−1}) / 2 of the law's u (docs/FRICTION.md, (F-N1)), whose
//!    zero at z = −1 leaves an actuator's mode there undriven. The Coulomb path
//!    commands u_k itself: its plans and trackers act on the torque of the
//!    sample they command.
//!
//! 8. **The viscous path's tracker is built in pieces.** The tracker for b̂ (the
//!    stable inversion with b̂ and the TV-LQR along it, some 45 ms) is a
//!    [`TrackerJob`] done a share a sample over
//!    [`ReplanningTuning::viscous_build`] after the probe's end, at most until the
//!    probe's takeover. Until then a hold law drives: the LQR of the model with
//!    b̂ at the schedule's first rest, with the tracker's weights for b̂ (one
//!    DARE), about the reference of b̂ = 0 (built with the controller), and the
//!    estimate predicted by the model with b̂. The schedule rests there, so that is
//!    the tracker for b̂ but for its gains' convergence and the pre-action of the
//!    first move. At the sample after the build the tracker for b̂ takes over
//!    (the estimate is absolute, so nothing is translated). The shares change
//!    when the work is done, never what it computes, and a job behind at its
//!    takeover is finished there.
//!
//! The estimate (4) drives the viscous path too. Every plan of the Coulomb path is
//! computed in the sample that decides it (the schedule's plan at the end of the
//! probe: tenths of a second to a second; a replan 10–80 ms): in lockstep the
//! results are exact, and a rig in wall-clock time would wait there. The plans use
//! [`Trigonometry::SumIdentities`]; the estimate and its prediction keep the exact
//! trigonometry.
//!
//! # Law and state
//!
//! [`ReplanningLaw`] is what the configuration builds; [`ReplanningState`] is all
//! that changes, with the sample index the caller keeps (`adrc::Controller` keeps
//! it in `ControllerState`, `[controller] variant = "replanning"`). A sample is
//! prepared ([`ReplanningLaw::prepare`]: the probe's end, a slip, a replan and a
//! handover are decided there, nothing changes) and committed
//! ([`ReplanningLaw::commit`]) with the torque that drove the plant, which the
//! estimate is predicted under. A state's plans and trackers are shared by its
//! copies; serialized, it keeps the plans and drops what is derived from them and
//! from the friction estimate, which [`ReplanningLaw::accept`] builds again.
//! [`Replanning`] runs the law on a state of its own.

use std::f64::consts::FRAC_PI_2;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use nalgebra::{DMatrix, DVector, Matrix1x4, Matrix4, SMatrix, Vector4};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::guessed::{GuessError, GuessedProbe, ProbeState};
use super::identify::{CoulombEstimator, CoulombSums, Probe};
use super::plan::{Plan, PlanError, PlanSearch, PlanTuning, Planner};
use super::probing::{taken_viscous, viscous_weights, ProbingPreview, UNITS_PER_POINT};
use super::tracker::{
    cost, hold, stable_inversion, state_weight, Estimate, PreviewError, PreviewLqr, PreviewTuning, Reference,
    TrackerJob, TrackerSpec,
};
use crate::finite::{all_finite, finite_measurement};
use crate::model::{rk4, Friction, Pendubot, State, Trigonometry};
use crate::riccati::{self, dare, kalman_gain};
use crate::{Linearization, Measurement, PhysicalParams, Sample, Schedule, StepError};

/// max |x̂ − x*| (rad, rad/s) below which the receding horizon stops and the
/// schedule's tracker takes over again.
pub const SETTLED: f64 = 0.003;
/// The Coulomb smoothing rate the controller's model uses (rad/s): the suite's
/// c · tanh(ω / 0.01).
pub const COULOMB_VELOCITY: f64 = 0.01;

/// No friction, with the Coulomb smoothing rate [`COULOMB_VELOCITY`] of the
/// controller's model.
fn smooth_frictionless() -> Friction {
    Friction {
        coulomb_velocity: COULOMB_VELOCITY,
        ..Friction::default()
    }
}

/// The settings of [`Replanning`] (module docs). The default is the setting that
/// passes the 21 Coulomb rows of joint 2 (docs/FRICTION.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplanningTuning {
    /// The stuck joint's friction the probe guesses (N·m).
    pub guess: f64,
    /// The δθ̇2 (rad/s) at which the probe hands over to the free guess's law.
    pub slide: f64,
    /// The probe ends this long after that handover (s).
    pub probe_cut: f64,
    /// Samples a step of the schedule's plan spans.
    pub schedule_stride: usize,
    /// The FDDP tolerance of the schedule's plan.
    pub schedule_tolerance: f64,
    /// The weight on δθ̇2 of the schedule's tracker.
    pub q_rate2: f64,
    /// |θ̂̇2 − θ̇2*| (rad/s) beyond which a recovery begins.
    pub slip: f64,
    /// The horizon of a replan (s).
    pub horizon: f64,
    /// The receding horizon's period (s).
    pub every: f64,
    /// The replans' weights, iterations, steps and tolerance.
    pub recovery: PlanTuning,
    /// FDDP iterations every start of a replan gets before the best goes on.
    pub screen_iterations: usize,
    /// A replan whose FDDP ended with a defect above this is refused.
    pub max_defect: f64,
    /// The time from a replan's decision to its handover (s, at least a sample).
    pub latency: f64,
    /// The process noise of the push estimate d2 (a random walk).
    pub q_push: f64,
    /// Below this ĉ (N·m), told apart from a viscous b̂ where the probe's windows
    /// can, the friction is taken as viscous: the preview's tracker for b̂, and no
    /// recovery.
    /// 0.002 N·m: above what the probe reads of a frictionless joint 2 (10⁻⁸ with
    /// exact angles), and below the 0.0038 N·m that the preview's tracker already
    /// loses.
    pub min_coulomb: f64,
    /// On the probe and the viscous path, command the mean of the law's last two
    /// torques (module docs, 7) instead of the last: no command at the Nyquist
    /// frequency, for half a sample of lag.
    pub average_command: bool,
    /// The viscous path's tracker for b̂ ≠ 0 is built over this long after the
    /// probe's end (s; module docs, 8), while the hold law drives; 0, or too long
    /// to end before the probe's takeover: at once.
    pub viscous_build: f64,
}

impl Default for ReplanningTuning {
    fn default() -> Self {
        Self {
            guess: 0.019,
            slide: 0.025,
            probe_cut: 0.2,
            schedule_stride: 10,
            schedule_tolerance: 1e-6,
            q_rate2: 1e5,
            slip: 0.1,
            horizon: 2.5,
            every: 0.1,
            recovery: PlanTuning {
                iterations: 100,
                q_flat: 10.0,
                stride: 20,
                substeps: 1,
                stride_substeps: 2,
                tolerance: 1e-3,
                ..PlanTuning::default()
            },
            screen_iterations: 5,
            max_defect: 1e-2,
            latency: 0.02,
            q_push: 1e-3,
            min_coulomb: 0.002,
            average_command: true,
            viscous_build: 0.5,
        }
    }
}

/// Why a [`Replanning`] controller cannot be built, or cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum ReplanningError {
    /// The probe.
    #[error(transparent)]
    Guess(#[from] GuessError),
    /// The schedule's inversion or a tracker.
    #[error(transparent)]
    Preview(#[from] PreviewError),
    /// The schedule's plan for ĉ.
    #[error("the schedule's plan: {0}")]
    Plan(#[from] PlanError),
    /// The controller's model has no flat output.
    #[error(transparent)]
    Model(#[from] crate::ModelError),
    /// A Riccati equation of the catch law or the estimator has no solution.
    #[error("the {0} has no stabilising solution")]
    Riccati(&'static str),
}

/// Identifies the [`ReplanningLaw`] a [`Derived`] part was built by: a state's
/// derived parts are taken only by the law that built them (or a clone of it), and
/// built again by any other.
static NEXT_LAW: AtomicU64 = AtomicU64::new(1);

/// A part of a state that is derived from the rest of it (a tracker, the
/// schedule's plan), shared by the state's copies. It is not serialized and it
/// compares equal to any other: [`ReplanningLaw::accept`] derives it again where it
/// is missing or another law's.
#[derive(Debug)]
struct Derived<T>(Option<(u64, Arc<T>)>);

impl<T> Clone for Derived<T> {
    fn clone(&self) -> Self {
        Self(self.0.clone())
    }
}

impl<T> PartialEq for Derived<T> {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl<T> Serialize for Derived<T> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_unit()
    }
}

impl<'de, T> Deserialize<'de> for Derived<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        <()>::deserialize(deserializer).map(|()| Self(None))
    }
}

impl<T> Derived<T> {
    /// `x`, built by the law `law`.
    fn new(law: u64, x: T) -> Self {
        Self(Some((law, Arc::new(x))))
    }

    /// The part, if the law `law` built it.
    fn of(&self, law: u64) -> Option<&T> {
        self.0.as_ref().filter(|(by, _)| *by == law).map(|(_, x)| &**x)
    }

    /// The part (every state a law runs has passed [`ReplanningLaw::accept`]).
    fn get(&self) -> Result<&T, StepError> {
        self.0.as_ref().map(|(_, x)| &**x).ok_or(StepError::InvalidState)
    }
}

/// (De)serializes an `Arc<T>` as the `T` it shares.
mod shared {
    use std::sync::Arc;

    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<T: Serialize, S: Serializer>(x: &Arc<T>, serializer: S) -> Result<S::Ok, S::Error> {
        (**x).serialize(serializer)
    }

    pub fn deserialize<'de, T: Deserialize<'de>, D: Deserializer<'de>>(
        deserializer: D,
    ) -> Result<Arc<T>, D::Error> {
        T::deserialize(deserializer).map(Arc::new)
    }
}

/// The joint-2 friction the probe decided on (module docs, 1 and 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TakenFriction {
    /// Viscous, b̂ (N·m·s/rad): the preview's tracker for it, and no recovery.
    Viscous(f64),
    /// Coulomb, ĉ (N·m): the schedule's plan through stick and slip for it, and
    /// the recoveries.
    Coulomb(f64),
}

impl TakenFriction {
    /// The model's friction: b̂ or ĉ on joint 2, smoothed at [`COULOMB_VELOCITY`].
    pub fn friction(self) -> Friction {
        let smooth = smooth_frictionless();
        match self {
            Self::Viscous(b) => Friction {
                viscous: [0.0, b],
                ..smooth
            },
            Self::Coulomb(c) => Friction {
                coulomb: [0.0, c],
                ..smooth
            },
        }
    }

    /// Whether a slip starts a recovery.
    fn recovers(self) -> bool {
        matches!(self, Self::Coulomb(_))
    }
}

/// What the taken friction makes of the schedule: the model told it, the
/// schedule's tracker (of its plan, or the viscous path's inversion), whose
/// reference ends at the final rest, and the gains of that rest.
#[derive(Debug)]
struct ScheduleLaw {
    /// The model told the friction (exact trigonometry): the estimate's. The plans
    /// use it with the sum identities.
    told: Pendubot,
    /// Shared with the viscous build that made it (module docs, 8).
    tracker: Arc<PreviewLqr>,
    gains: RestGains,
}

/// A replan: its plan from its handover sample on, and the tracker along it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Replan {
    /// The sample the plan's first point is at (its handover).
    origin: u64,
    #[serde(with = "shared")]
    plan: Arc<Plan>,
    tracker: Derived<PreviewLqr>,
}

/// What a replan hands over at its handover sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum Handover {
    /// The tracker along the plan.
    Plan(Replan),
    /// The estimate had settled: the schedule's tracker takes over again.
    BackOnSchedule,
    /// The replan was refused or failed: the catch law takes over.
    Refused,
}

/// The probe's part of the state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbingState {
    probe: ProbeState,
    sums: CoulombSums,
    /// The law's torque u_{k−1} of the last sample (module docs, 7).
    previous_law_torque: f64,
}

/// The viscous path's tracker for b̂ in the making (module docs, 8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ViscousBuild {
    /// The first sample the tracker for b̂ drives.
    takeover: u64,
    /// The law that drives until then.
    hold: Derived<HoldLaw>,
    /// The job, shared by the state's copies: how far it has got changes when
    /// the work is done, never what it gives.
    job: Derived<Mutex<BuildJob>>,
}

/// The law that holds the schedule's first rest while the tracker for b̂ is built
/// (module docs, 8).
#[derive(Debug)]
struct HoldLaw {
    /// The model with b̂ (exact trigonometry): the estimate's prediction.
    told: Pendubot,
    /// K of τ1 = τ*_k − K (x̂ − x*_k) − d̂1, the LQR of `told` at the rest.
    gain: Matrix1x4<f64>,
}

/// Where a [`ViscousBuild`]'s job is.
#[derive(Debug)]
enum BuildJob {
    /// In pieces.
    Working(Box<TrackerJob>),
    /// Done: the tracker, shared with the schedule's law that takes it.
    Built(Arc<PreviewLqr>),
    /// The job failed: the schedule's law cannot be built.
    Failed,
}

/// A recovery: the sample it began at, and whether it follows a plan (the
/// tracker's; `false`: the catch law holds).
type Recovery = (u64, bool);

/// The state from the end of the probe on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FollowingState {
    /// The sample the probe ended at (the schedule's tracker's first).
    probe_end: u64,
    taken: TakenFriction,
    /// Derived from `taken`.
    schedule: Derived<ScheduleLaw>,
    /// The plan tracked now (`None`: the schedule's tracker).
    replan: Option<Replan>,
    /// The estimate of the next sample, [θ1, θ2, θ̇1, θ̇2, d1, d2] (absolute).
    estimate: [f64; 6],
    recovery: Option<Recovery>,
    /// A replan decided and not yet handed over: its handover sample and what it
    /// hands over.
    pending: Option<(u64, Handover)>,
    /// Replans decided, taken or refused.
    replans: u64,
    /// The law's torque u_{k−1} of the last sample (module docs, 7).
    previous_law_torque: f64,
    /// For a viscous b̂ ≠ 0, until its law takes over: its tracker in the making,
    /// while `schedule` is the law for b̂ = 0 (module docs, 8).
    build: Option<ViscousBuild>,
}

/// All that changes in the replanning controller from sample to sample, with the
/// sample index (which the caller keeps). A copy is cheap: the plans and trackers
/// in it are shared. Serialized, it keeps the plans and drops what is derived from
/// them and from the friction estimate, which [`ReplanningLaw::accept`] builds
/// again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ReplanningState {
    /// The probe, until its end.
    Probing(Box<ProbingState>),
    /// The schedule's plan and its recoveries.
    Following(Box<FollowingState>),
}

impl ReplanningState {
    /// At sample 0, at the upright rest, before the probe.
    pub fn initial() -> Self {
        Self::Probing(Box::new(ProbingState {
            probe: ProbeState::INITIAL,
            sums: CoulombSums::default(),
            previous_law_torque: 0.0,
        }))
    }

    /// The sample at which the probe ended, once it has.
    pub fn probe_end(&self) -> Option<u64> {
        self.following().map(|f| f.probe_end)
    }

    /// Whether the tracker for a viscous b̂ is still being built, the hold law
    /// driving (module docs, 8).
    pub fn builds_tracker(&self) -> bool {
        self.following().is_some_and(|f| f.build.is_some())
    }

    /// The friction the probe decided on, once it has ended.
    pub fn taken_friction(&self) -> Option<TakenFriction> {
        self.following().map(|f| f.taken)
    }

    /// The estimate of the joint-2 Coulomb friction (N·m), once the probe has
    /// ended (0 when the friction is taken as viscous).
    pub fn coulomb_estimate(&self) -> Option<f64> {
        self.taken_friction().map(|t| t.friction().coulomb[1])
    }

    /// The estimate of the joint-2 viscous friction (N·m·s/rad), once the probe
    /// has ended (0 when the friction is taken as Coulomb friction).
    pub fn viscous_estimate(&self) -> Option<f64> {
        self.taken_friction().map(|t| t.friction().viscous[1])
    }

    /// Whether the friction was taken as Coulomb friction (the plan through stick
    /// and slip, and its recoveries) rather than viscous, once the probe has ended.
    pub fn takes_coulomb(&self) -> Option<bool> {
        self.taken_friction().map(TakenFriction::recovers)
    }

    /// The replans decided so far, taken or refused.
    pub fn replans(&self) -> u64 {
        self.following().map_or(0, |f| f.replans)
    }

    /// The joint-1 torque disturbance estimated for the next sample (N·m; 0
    /// during the probe).
    pub fn disturbance_estimate(&self) -> f64 {
        self.following().map_or(0.0, |f| f.estimate[4])
    }

    /// What the state says of the run, as `(name, value)` lines for a summary:
    /// the friction path taken, ĉ, b̂ and the replans.
    pub fn report(&self) -> Vec<(String, String)> {
        let path = match self.takes_coulomb() {
            None => "not yet decided",
            Some(true) => "Coulomb (plan through stick and slip, replans)",
            Some(false) => "viscous (preview tracker for b̂)",
        };
        vec![
            ("joint-2 friction taken as".to_owned(), path.to_owned()),
            (
                "joint-2 Coulomb estimate".to_owned(),
                self.coulomb_estimate()
                    .map_or("none yet".to_owned(), |c| format!("{c:.5} N·m")),
            ),
            (
                "joint-2 viscous estimate".to_owned(),
                self.viscous_estimate()
                    .map_or("none yet".to_owned(), |b| format!("{b:.5} N·m·s/rad")),
            ),
            ("replans".to_owned(), self.replans().to_string()),
        ]
    }

    /// The handover sample of a replan decided and not yet handed over.
    pub fn pending_handover(&self) -> Option<u64> {
        self.following().and_then(|f| f.pending.as_ref().map(|(h, _)| *h))
    }

    /// Whether a replan's plan is tracked now (rather than the schedule's).
    pub fn follows_replan(&self) -> bool {
        self.following().is_some_and(|f| f.replan.is_some())
    }

    fn following(&self) -> Option<&FollowingState> {
        match self {
            Self::Probing(_) => None,
            Self::Following(f) => Some(f),
        }
    }

    /// The law's torque of the last sample, u_{k−1} (module docs, 7).
    fn previous_law_torque(&self) -> f64 {
        match self {
            Self::Probing(p) => p.previous_law_torque,
            Self::Following(f) => f.previous_law_torque,
        }
    }

    /// Keeps `u` as the law's torque of the last sample for the next.
    fn set_previous_law_torque(&mut self, u: f64) {
        match self {
            Self::Probing(p) => p.previous_law_torque = u,
            Self::Following(f) => f.previous_law_torque = u,
        }
    }
}

/// One sample's share of `build`'s job: at most `budget` work units. The job is
/// shared by the state's copies, so a copy that is dropped (a sample refused and
/// rolled back) may have done some of it: that changes when the work is done,
/// never what it gives.
fn build_share(build: &ViscousBuild, budget: u64) {
    let Ok(cell) = build.job.get() else { return };
    let mut job = cell.lock().unwrap_or_else(PoisonError::into_inner);
    if let BuildJob::Working(working) = &mut *job {
        let mut budget = budget;
        match working.work(&mut budget) {
            Ok(false) => {}
            Ok(true) => *job = finish(std::mem::replace(&mut *job, BuildJob::Failed)),
            // A job that failed is finished with its error.
            Err(_) => *job = BuildJob::Failed,
        }
    }
}

/// `job` run to its end: [`BuildJob::Built`] or [`BuildJob::Failed`]. A job in
/// [`BuildJob::Working`] has not failed (one that fails becomes
/// [`BuildJob::Failed`]).
fn finish(job: BuildJob) -> BuildJob {
    match job {
        BuildJob::Working(working) => match working.run() {
            Ok(tracker) => BuildJob::Built(Arc::new(tracker)),
            Err(_) => BuildJob::Failed,
        },
        done => done,
    }
}

/// The tracker of `build`, its job finished here if it is behind (module docs,
/// 8); `NoPlan` if it failed.
fn finished_build(build: &ViscousBuild) -> Result<Arc<PreviewLqr>, StepError> {
    let cell = build.job.get()?;
    let mut job = cell.lock().unwrap_or_else(PoisonError::into_inner);
    *job = finish(std::mem::replace(&mut *job, BuildJob::Failed));
    match &*job {
        BuildJob::Built(tracker) => Ok(Arc::clone(tracker)),
        _ => Err(StepError::NoPlan),
    }
}

/// The gain K = ψᵀPΦ / (r + ψᵀPψ) of the infinite-horizon LQR u = −K x of
/// x_{k+1} = Φ x_k + ψ u_k with the weights `q` and `r`, P the DARE's solution.
/// It is [`riccati::lqr_gain`] for one input, written for it: that one's
/// (r + ψᵀPψ)⁻¹ ψᵀPΦ rounds differently in the last bit, and the Coulomb path's
/// catch law, which takes this gain, turns that bit into other replans (max |e_f|
/// from 22 s 0.320 instead of 0.418 rad on `coulomb2` 0.0266, the same verdicts).
fn stationary_lqr_gain(
    phi: &Matrix4<f64>,
    psi: &Vector4<f64>,
    q: &Matrix4<f64>,
    r: f64,
) -> Result<Matrix1x4<f64>, riccati::RiccatiError> {
    let to_d = |m: &Matrix4<f64>| DMatrix::from_fn(4, 4, |i, j| m[(i, j)]);
    let p = dare(
        &to_d(phi),
        &DMatrix::from_fn(4, 1, |i, _| psi[i]),
        &to_d(q),
        &DMatrix::from_element(1, 1, r),
    )?;
    let p = Matrix4::from_fn(|i, j| p[(i, j)]);
    Ok(psi.transpose() * p * phi / (r + (psi.transpose() * p * psi)[0]))
}

/// The hold law's torque at sample `kk` of `tracker`'s reference (module docs, 8):
/// τ*_kk − K (x − x*_kk) − d1, within the limit.
fn held_torque(hold: &HoldLaw, tracker: &PreviewLqr, kk: u64, x: &[f64], d1: f64, limit: f64) -> f64 {
    let reference = tracker.reference();
    let i = reference.index(kk);
    let dx = deviation(x, &reference.states[i]);
    (reference.torques[i] - (hold.gain * dx)[0] - d1).clamp(-limit, limit)
}

/// The torque commanded from the law's u_k and u_{k−1}: their mean where
/// `average` (module docs, 7; docs/FRICTION.md (F-N1)), whose zero at z = −1 puts
/// nothing at the Nyquist frequency into the actuator; else u_k. Within the limit
/// whenever both are.
fn commanded_torque(u: f64, previous_u: f64, average: bool) -> f64 {
    if average {
        0.5 * (u + previous_u)
    } else {
        u
    }
}

/// A sample [`ReplanningLaw::prepare`] decided and did not advance: what
/// [`ReplanningLaw::commit`] advances with the torque applied.
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedStep {
    state: ReplanningState,
    /// The probe's corrected estimate x̄_k (unused after the probe).
    x_bar: Estimate,
}

/// The replanning controller (module docs): what is built from its configuration,
/// which no sample changes. It runs on a [`ReplanningState`] the caller keeps, a
/// sample in two halves ([`Self::prepare`], [`Self::commit`]), or as a
/// [`Replanning`].
#[derive(Debug, Clone)]
pub struct ReplanningLaw {
    /// Which law built a state's derived parts ([`Derived`]).
    id: u64,
    tuning: ReplanningTuning,
    params: PhysicalParams,
    schedule: Schedule,
    sample_time: f64,
    torque_limit: f64,
    c_f1: f64,
    /// The reference's horizon (s).
    horizon: f64,
    /// The frictionless stable inversion of the schedule: the schedule's plan's
    /// first trajectory, and its f*.
    inversion: Reference,
    probe: GuessedProbe,
    estimator: CoulombEstimator,
    /// The settings' times in samples.
    counts: SampleCounts,
    /// The schedule's law for b̂ = 0, built with the controller (module docs, 8).
    frictionless: Derived<ScheduleLaw>,
}

/// The times of [`ReplanningTuning`] and of the probe, in samples.
#[derive(Debug, Clone, Copy)]
struct SampleCounts {
    /// The probe's takeover ([`Probe::takeover`]).
    takeover: u64,
    /// [`ReplanningTuning::probe_cut`].
    probe_cut: u64,
    /// [`ReplanningTuning::every`].
    every: u64,
    /// [`ReplanningTuning::latency`], at least one.
    latency: u64,
    /// [`ReplanningTuning::horizon`].
    horizon: usize,
    /// [`ReplanningTuning::viscous_build`].
    viscous_build: u64,
    /// The work units (`super::tracker::cost`) a sample of the viscous build may
    /// do.
    build_budget: u64,
}

/// The deviation of the first four of `x` from `from`.
fn deviation(x: &[f64], from: &State) -> Vector4<f64> {
    Vector4::new(x[0] - from[0], x[1] - from[1], x[2] - from[2], x[3] - from[3])
}

impl ReplanningLaw {
    /// The controller of `params` for `schedule` at `sample_time`, with the
    /// command limit `torque_limit`. The probe's plan, the schedule's inversion and
    /// the schedule's law for b̂ = 0 are made here (a few hundred ms).
    pub fn new(
        params: &PhysicalParams,
        schedule: Schedule,
        sample_time: f64,
        torque_limit: f64,
        tuning: ReplanningTuning,
    ) -> Result<Self, ReplanningError> {
        let horizon = Self::check(&schedule, sample_time)?;
        let inversion = stable_inversion(params, smooth_frictionless(), &schedule, sample_time, horizon)?;
        let probe = GuessedProbe::new(
            params,
            tuning.guess,
            tuning.slide,
            COULOMB_VELOCITY,
            sample_time,
            torque_limit,
        )?;
        let c_f1 = Linearization::new(params)?.flat_theta1_coefficient();
        let samples = |t: f64| (t / sample_time).round();
        let counts = SampleCounts {
            takeover: samples(Probe::default().takeover) as u64,
            probe_cut: samples(tuning.probe_cut) as u64,
            every: samples(tuning.every) as u64,
            latency: samples(tuning.latency).max(1.0) as u64,
            horizon: samples(tuning.horizon) as usize,
            viscous_build: samples(tuning.viscous_build) as u64,
            // The preview's sizing (`super::probing`): room for twelve Newton
            // iterations a point, and the two DAREs.
            build_budget: (inversion.states.len() as u64 * UNITS_PER_POINT + 2 * cost::DARE)
                .div_ceil(samples(tuning.viscous_build).max(1.0) as u64),
        };
        let mut law = Self {
            id: NEXT_LAW.fetch_add(1, Ordering::Relaxed),
            tuning,
            params: *params,
            estimator: CoulombEstimator::new(params.betas(), params.g, sample_time, COULOMB_VELOCITY),
            schedule,
            sample_time,
            torque_limit,
            c_f1,
            horizon,
            inversion,
            probe,
            counts,
            frictionless: Derived(None),
        };
        law.frictionless = Derived::new(law.id, law.schedule_law(TakenFriction::Viscous(0.0))?);
        Ok(law)
    }

    /// Checks what [`Self::new`] can check without building anything (as
    /// [`ProbingPreview::check`]: the schedule rests until the probe's takeover, and
    /// its horizon is not too long). The reference's horizon (s).
    pub fn check(schedule: &Schedule, sample_time: f64) -> Result<f64, PreviewError> {
        ProbingPreview::check(schedule, sample_time)
    }

    /// The schedule's f* at sample `k`.
    fn flat_reference(&self, k: u64) -> f64 {
        let flat = &self.inversion.flat;
        flat[(k as usize).min(flat.len() - 1)]
    }

    /// Sample `k`'s torque and signals for `state` from the measured angles, and
    /// what [`Self::commit`] advances: the probe's end, a slip, a replan and a
    /// handover are decided here. Nothing is changed; on error there is nothing to
    /// commit.
    pub fn prepare(
        &self,
        k: u64,
        state: &ReplanningState,
        m: Measurement,
    ) -> Result<(Sample, PreparedStep), StepError> {
        finite_measurement(&m)?;
        let mut state = state.clone();
        if let ReplanningState::Probing(p) = &state {
            if self.probe_ends(k, p) {
                let following = self.following(k, p)?;
                state = ReplanningState::Following(Box::new(following));
            }
        }
        if let ReplanningState::Following(f) = &mut state {
            self.take_over_when_built(k, f)?;
        }
        let (law_torque, x_bar) = match &mut state {
            ReplanningState::Probing(p) => {
                self.estimator.update(&mut p.sums, m.theta1, m.theta2);
                let (sample, probe, x_bar) = self.probe.prepare(k, &p.probe, m)?;
                p.probe = probe;
                (sample.tau1, x_bar)
            }
            ReplanningState::Following(f) => (f.decide(k, m, self)?, [0.0; 5]),
        };
        if !law_torque.is_finite() {
            return Err(StepError::NonFiniteTorque);
        }
        let average = self.tuning.average_command && state.takes_coulomb() != Some(true);
        let tau1 = commanded_torque(law_torque, state.previous_law_torque(), average);
        state.set_previous_law_torque(law_torque);
        let flat_output = self.c_f1 * (m.theta1 - FRAC_PI_2) + m.theta2;
        let flat_reference = self.flat_reference(k);
        let sample = Sample {
            tau1,
            flat_output,
            flat_reference,
            tracking_error: flat_output - flat_reference,
            disturbance_estimate: state.disturbance_estimate(),
        };
        Ok((sample, PreparedStep { state, x_bar }))
    }

    /// The state of sample `k` + 1: `prepared` (sample `k`'s) advanced with the
    /// torque `tau1` that drove the plant over the sample. Refused if the state it
    /// gives is not finite.
    pub fn commit(&self, k: u64, prepared: PreparedStep, tau1: f64) -> Result<ReplanningState, StepError> {
        let PreparedStep { mut state, x_bar } = prepared;
        let finite = match &mut state {
            ReplanningState::Probing(p) => {
                self.probe.advance(k, &mut p.probe, &x_bar, tau1);
                all_finite(&p.probe.estimate)
            }
            ReplanningState::Following(f) => {
                f.predict(tau1, self)?;
                if let Some(build) = &f.build {
                    build_share(build, self.counts.build_budget);
                }
                all_finite(&f.estimate)
            }
        };
        if !finite {
            return Err(StepError::NonFiniteState);
        }
        Ok(state)
    }

    /// `state`, taken at sample `k` (by this controller, another or a
    /// deserialization), checked and with every part derived from it that is
    /// missing or another law's built again: the schedule's tracker (for a
    /// Coulomb friction its plan, about a second), and a tracker for each plan.
    /// `InvalidState` if a number is not finite, an estimate or a time is out of
    /// place, or a plan is malformed.
    pub fn accept(&self, k: u64, state: ReplanningState) -> Result<ReplanningState, StepError> {
        let invalid = StepError::InvalidState;
        match state {
            ReplanningState::Probing(p) => {
                let takeover = self.counts.takeover;
                let handed = p.probe.handed.is_none_or(|h| h <= k && h <= takeover);
                let fine = all_finite(&p.probe.estimate)
                    && p.sums.is_finite()
                    && handed
                    && k <= takeover
                    && self.within_limit(p.previous_law_torque);
                fine.then_some(ReplanningState::Probing(p)).ok_or(invalid)
            }
            ReplanningState::Following(mut f) => {
                let value = match f.taken {
                    TakenFriction::Viscous(b) | TakenFriction::Coulomb(b) => b,
                };
                let in_place = (0.0..=LARGEST_FRICTION).contains(&value)
                    && all_finite(&f.estimate)
                    && self.within_limit(f.previous_law_torque)
                    && f.probe_end <= k
                    && f.recovery.is_none_or(|(since, _)| since <= k)
                    && f.pending.as_ref().is_none_or(|(h, _)| *h > k)
                    && f.replan.as_ref().is_none_or(|r| r.origin <= k);
                if !in_place {
                    return Err(invalid);
                }
                if let Some(build) = f.build.as_mut() {
                    // Only a viscous b̂ ≠ 0 is built, and before the probe's takeover.
                    let b = match f.taken {
                        TakenFriction::Viscous(b) if b > 0.0 => b,
                        _ => return Err(invalid),
                    };
                    if build.takeover < k || build.takeover >= self.counts.takeover {
                        return Err(invalid);
                    }
                    // The job and the hold law are built together, by one law.
                    if build.job.of(self.id).is_none() {
                        *build = self.viscous_build(build.takeover, b)?;
                    }
                    f.schedule = self.frictionless.clone();
                } else if f.schedule.of(self.id).is_none() {
                    let law = self.schedule_law(f.taken).map_err(|_| StepError::NoPlan)?;
                    f.schedule = Derived::new(self.id, law);
                }
                let told = *f.schedule.get()?.told.friction();
                if let Some(replan) = f.replan.as_mut() {
                    self.rebuild(replan, told)?;
                }
                if let Some((handover, Handover::Plan(replan))) = f.pending.as_mut() {
                    if replan.origin != *handover {
                        return Err(invalid);
                    }
                    self.rebuild(replan, told)?;
                }
                Ok(ReplanningState::Following(f))
            }
        }
    }

    /// Whether `tau` is a torque the law can have commanded: finite and within
    /// the torque limit.
    fn within_limit(&self, tau: f64) -> bool {
        tau.abs() <= self.torque_limit
    }

    /// The tracker of `replan` built again from its plan, if it is missing or
    /// another law's; `InvalidState` for a plan it cannot track.
    fn rebuild(&self, replan: &mut Replan, friction: Friction) -> Result<(), StepError> {
        if replan.tracker.of(self.id).is_some() {
            return Ok(());
        }
        let plan = &*replan.plan;
        let points = plan.reference.states.len();
        // A replan spans the replans' horizon: a plan of another length is not one
        // of this controller's.
        let well_formed = points == self.counts.horizon + 1
            && plan.reference.torques.len() == points
            && plan.reference.flat.len() == points
            && plan.steps.len() == points
            && plan.reference.states.iter().all(all_finite)
            && plan
                .reference
                .torques
                .iter()
                .chain(&plan.reference.flat)
                .all(|v| v.is_finite())
            && plan
                .steps
                .iter()
                .all(|(a, b)| a.iter().chain(b.iter()).all(|v| v.is_finite()));
        if !well_formed {
            return Err(StepError::InvalidState);
        }
        let tuning = PreviewTuning::default();
        let tracker = PreviewLqr::along(&self.spec(friction, &tuning), plan.clone())
            .map_err(|_| StepError::InvalidState)?;
        replan.tracker = Derived::new(self.id, tracker);
        Ok(())
    }

    /// The tracker specification of this controller with `friction` and `tuning`.
    fn spec<'a>(&'a self, friction: Friction, tuning: &'a PreviewTuning) -> TrackerSpec<'a> {
        TrackerSpec {
            model: &self.params,
            friction,
            schedule: &self.schedule,
            sample_time: self.sample_time,
            horizon: self.horizon,
            torque_limit: Some(self.torque_limit),
            tuning,
        }
    }

    /// Whether the probe of `p` ends at sample `k`: at the takeover, or
    /// [`ReplanningTuning::probe_cut`] after its handover to the free law.
    fn probe_ends(&self, k: u64, p: &ProbingState) -> bool {
        let SampleCounts {
            takeover, probe_cut, ..
        } = self.counts;
        k >= takeover || p.probe.handed.is_some_and(|handed| k >= handed + probe_cut)
    }

    /// Whether the probe of `state`, at sample `k`, has ended or ends there.
    pub fn probe_ended(&self, k: u64, state: &ReplanningState) -> bool {
        match state {
            ReplanningState::Probing(p) => self.probe_ends(k, p),
            ReplanningState::Following(_) => true,
        }
    }

    /// The friction taken: what the probe's windows so far decide (module docs, 1
    /// and 2), or for a state past the probe what they decided. For experiments on
    /// the probe alone: it makes no plan.
    pub fn decision(&self, state: &ReplanningState) -> TakenFriction {
        match state {
            ReplanningState::Probing(p) => self.taken_friction(p),
            ReplanningState::Following(f) => f.taken,
        }
    }

    /// The friction that the windows of `p` decide.
    fn taken_friction(&self, p: &ProbingState) -> TakenFriction {
        let e = &self.estimator;
        let c_alone = e.estimate(&p.sums).unwrap_or(0.0).max(0.0);
        // Viscous and Coulomb friction told apart by the same windows, with an
        // error of β2 as a third unknown from three windows, without it from two;
        // else all of it taken as Coulomb friction (0 without a window).
        let (b_joint, c_joint) = e
            .estimate_with_model_error(&p.sums)
            .or_else(|| e.estimate_with_viscous(&p.sums))
            .unwrap_or_else(|| (0.0, e.estimate(&p.sums).unwrap_or(0.0)));
        if c_joint >= self.tuning.min_coulomb {
            // ĉ alone, for the plan through stick and slip.
            TakenFriction::Coulomb(c_alone)
        } else {
            TakenFriction::Viscous(taken_viscous(b_joint))
        }
    }

    /// The end of the probe at sample `k`: the friction taken, the schedule's law
    /// for it (for a viscous b̂ ≠ 0 the law for b̂ = 0 until b̂'s is built, module
    /// docs 8), and the estimate handed on from the probe's. `NoPlan` if the
    /// schedule's law cannot be built.
    fn following(&self, k: u64, p: &ProbingState) -> Result<FollowingState, StepError> {
        let taken = self.taken_friction(p);
        let (schedule, build) = match taken {
            TakenFriction::Viscous(0.0) => (self.frictionless.clone(), None),
            TakenFriction::Viscous(b) if k + self.counts.viscous_build < self.counts.takeover => {
                let build = self.viscous_build(k + self.counts.viscous_build, b)?;
                (self.frictionless.clone(), Some(build))
            }
            _ => {
                let law = self.schedule_law(taken).map_err(|_| StepError::NoPlan)?;
                (Derived::new(self.id, law), None)
            }
        };
        Ok(self.following_with(k, p, taken, schedule, build))
    }

    /// At sample `k`, the law for b̂ takes over from the law for b̂ = 0 once its
    /// build is due (module docs, 8), finished here if it is behind.
    fn take_over_when_built(&self, k: u64, f: &mut FollowingState) -> Result<(), StepError> {
        if let Some(build) = f.build.as_ref().filter(|b| k >= b.takeover) {
            let tracker = finished_build(build)?;
            let law = self
                .schedule_law_with(f.taken, tracker)
                .map_err(|_| StepError::NoPlan)?;
            f.schedule = Derived::new(self.id, law);
            f.build = None;
        }
        Ok(())
    }

    /// The build of the tracker for the viscous b̂ = `b`, taking over at sample
    /// `takeover` (module docs, 8): the job, and the hold law until then, the model
    /// with b̂ and its LQR at the first rest of the reference for b̂ = 0, with the
    /// weights of the tracker for b̂.
    fn viscous_build(&self, takeover: u64, b: f64) -> Result<ViscousBuild, StepError> {
        let friction = TakenFriction::Viscous(b).friction();
        let tuning = viscous_weights(b);
        let job = TrackerJob::new(&self.spec(friction, &tuning)).map_err(|_| StepError::NoPlan)?;
        let told = Pendubot::new(&self.params, friction);
        let reference = self.frictionless.get()?.tracker.reference();
        let (a, b_in) = told.jacobian(&reference.states[0], reference.torques[0]);
        let (phi, psi) = hold(&a, &b_in, self.sample_time);
        let q = state_weight(tuning.q, tuning.q_flat, self.c_f1);
        let gain = stationary_lqr_gain(&phi, &psi, &q, tuning.r).map_err(|_| StepError::NoPlan)?;
        Ok(ViscousBuild {
            takeover,
            hold: Derived::new(self.id, HoldLaw { told, gain }),
            job: Derived::new(self.id, Mutex::new(BuildJob::Working(Box::new(job)))),
        })
    }

    /// The state after the probe, from sample `k` on: the friction `taken`, the
    /// schedule's law and the build, and the estimate handed on from the probe's.
    fn following_with(
        &self,
        k: u64,
        p: &ProbingState,
        taken: TakenFriction,
        schedule: Derived<ScheduleLaw>,
        build: Option<ViscousBuild>,
    ) -> FollowingState {
        let x = self.probe.absolute_estimate_of(k, &p.probe);
        FollowingState {
            probe_end: k,
            taken,
            schedule,
            replan: None,
            estimate: [x[0], x[1], x[2], x[3], x[4], 0.0],
            recovery: None,
            pending: None,
            replans: 0,
            previous_law_torque: p.previous_law_torque,
            build,
        }
    }

    /// What `taken` makes of the schedule: for a Coulomb friction the schedule's
    /// plan for it and its tracker, else the preview tracker for b̂; the catch law
    /// and the estimator.
    fn schedule_law(&self, taken: TakenFriction) -> Result<ScheduleLaw, ReplanningError> {
        let (ts, limit, c_f1) = (self.sample_time, self.torque_limit, self.c_f1);
        let friction = taken.friction();
        let told = Pendubot::new(&self.params, friction);
        let tracker = match taken {
            TakenFriction::Coulomb(_) => {
                let planned_on = told.with_trigonometry(Trigonometry::SumIdentities);
                let mut planner = Planner::new(&planned_on, c_f1, ts, Some(limit));
                planner.tuning.stride = self.tuning.schedule_stride;
                planner.tuning.tolerance = self.tuning.schedule_tolerance;
                // A plan of coarse steps whose rollout diverges: the plan of every sample.
                let plan = match planner.plan(&self.inversion) {
                    Ok(plan) => plan,
                    Err(_) => {
                        planner.tuning.stride = 1;
                        planner.plan(&self.inversion)?
                    }
                };
                let mut tuning = PreviewTuning::default();
                tuning.q[3] = self.tuning.q_rate2;
                PreviewLqr::along(&self.spec(friction, &tuning), plan)?
            }
            // The preview's tracker for b̂ (`super::probing`): the stable inversion
            // with b̂, and its weights for b̂.
            TakenFriction::Viscous(b) => PreviewLqr::new(&self.spec(friction, &viscous_weights(b)))?,
        };
        self.schedule_law_with(taken, Arc::new(tracker))
    }

    /// The schedule's law for `taken` with its `tracker`: the told model, and the
    /// catch law and the estimator at the tracker's final rest.
    fn schedule_law_with(
        &self,
        taken: TakenFriction,
        tracker: Arc<PreviewLqr>,
    ) -> Result<ScheduleLaw, ReplanningError> {
        let (ts, c_f1) = (self.sample_time, self.c_f1);
        let told = Pendubot::new(&self.params, taken.friction());
        let r = tracker.reference();
        let (rest, rest_tau) = (
            *r.states.last().expect("a reference"),
            *r.torques.last().expect("a reference"),
        );
        let frictionless = Pendubot::new(&self.params, smooth_frictionless());
        let gains = RestGains::new(&frictionless, &rest, rest_tau, self.tuning.q_push, c_f1, ts)?;
        Ok(ScheduleLaw { told, tracker, gains })
    }
}

/// The largest friction estimate a state may carry (N·m, N·m·s/rad): far beyond
/// the suite's (0.076 N·m, 0.024 N·m·s/rad) and RealAIGym's hardware (0.12 N·m),
/// and a bound on the plan that [`ReplanningLaw::accept`] makes for a state.
const LARGEST_FRICTION: f64 = 1.0;

/// The replanning controller on a state of its own: [`ReplanningLaw`] sample by
/// sample.
#[derive(Debug, Clone)]
pub struct Replanning {
    law: Arc<ReplanningLaw>,
    state: ReplanningState,
    /// The index of the next sample.
    sample: u64,
}

impl Replanning {
    /// `law` at sample 0, at the upright rest.
    pub fn new(law: ReplanningLaw) -> Self {
        Self {
            law: Arc::new(law),
            state: ReplanningState::initial(),
            sample: 0,
        }
    }

    /// The index of the next sample.
    pub fn sample_index(&self) -> u64 {
        self.sample
    }

    /// The state.
    pub fn state(&self) -> &ReplanningState {
        &self.state
    }

    /// One sample: τ_k from the measured angles. On error nothing changes.
    pub fn step(&mut self, m: Measurement) -> Result<Sample, StepError> {
        let k = self.sample;
        let (sample, prepared) = self.law.prepare(k, &self.state, m)?;
        self.state = self.law.commit(k, prepared, sample.tau1)?;
        self.sample += 1;
        Ok(sample)
    }
}

/// The catch law's gain and the estimator's on [x; d1; d2] (module docs, 4 and 5),
/// both from the frictionless model's tangent at the final rest, with
/// [`PreviewTuning::default`]'s weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestGains {
    /// K of the catch law τ1 = τ_rest − K (x − x_rest) − d̂1 (the LQR of the rest).
    pub catch: Matrix1x4<f64>,
    /// The steady-state Kalman gain of the estimate [x; d1; d2] from θ1, θ2, with
    /// d1 and d2 random walks, d2's of process noise `q_push`.
    pub estimator: SMatrix<f64, 6, 2>,
}

impl RestGains {
    /// The gains at the rest `rest`, held by `rest_tau`, of `frictionless` sampled
    /// at `ts`, for the flat output's coefficient `c_f1`.
    pub fn new(
        frictionless: &Pendubot,
        rest: &State,
        rest_tau: f64,
        q_push: f64,
        c_f1: f64,
        ts: f64,
    ) -> Result<Self, ReplanningError> {
        let tuning = PreviewTuning::default();
        let rest = *rest;
        let (phi, psi) = {
            let (a, b) = frictionless.jacobian(&rest, rest_tau);
            hold(&a, &b, ts)
        };
        let q = state_weight(tuning.q, tuning.q_flat, c_f1);
        let catch_gain = stationary_lqr_gain(&phi, &psi, &q, tuning.r)
            .map_err(|_| ReplanningError::Riccati("catch law"))?;
        let psi2 = {
            let (mut pushed, mut still) = (rest, rest);
            rk4(frictionless, &mut pushed, rest_tau, 1.0, ts, 2);
            rk4(frictionless, &mut still, rest_tau, 0.0, ts, 2);
            deviation(&pushed, &still)
        };
        let estimator_gain = {
            let a = DMatrix::from_fn(6, 6, |i, j| match (i < 4, j) {
                (true, 0..=3) => phi[(i, j)],
                (true, 4) => psi[i],
                (true, _) => psi2[i],
                (false, _) => f64::from(u8::from(i == j)),
            });
            let c = DMatrix::from_fn(2, 6, |i, j| f64::from(u8::from(i == j)));
            let qo = DMatrix::from_diagonal(&DVector::from_vec(vec![
                0.0,
                0.0,
                tuning.qo_rate,
                tuning.qo_rate,
                tuning.qo_torque,
                q_push,
            ]));
            let l = kalman_gain(&a, &c, &qo, &(DMatrix::identity(2, 2) * tuning.ro_angle))
                .map_err(|_| ReplanningError::Riccati("estimator"))?;
            SMatrix::<f64, 6, 2>::from_fn(|i, j| l[(i, j)])
        };
        Ok(Self {
            catch: catch_gain,
            estimator: estimator_gain,
        })
    }
}

impl FollowingState {
    /// The law tracking now and the sample its reference starts at.
    fn tracker(&self) -> Result<(&PreviewLqr, u64), StepError> {
        match &self.replan {
            Some(replan) => Ok((replan.tracker.get()?, replan.origin)),
            None => Ok((&self.schedule.get()?.tracker, 0)),
        }
    }

    /// The final rest and its torque: the schedule's reference's last point.
    fn rest(schedule: &ScheduleLaw) -> (&State, f64) {
        let r = schedule.tracker.reference();
        (
            r.states.last().expect("a reference"),
            *r.torques.last().expect("a reference"),
        )
    }

    /// The catch law at the absolute estimate `x` with the joint-1 disturbance `d1`.
    fn catch_law(schedule: &ScheduleLaw, x: &[f64], d1: f64, limit: f64) -> f64 {
        let (rest, rest_tau) = Self::rest(schedule);
        (rest_tau - (schedule.gains.catch * deviation(x, rest))[0] - d1).clamp(-limit, limit)
    }

    /// Sample `k`'s torque from the measurement `m`: the estimate corrected, the
    /// recovery decided and handed over.
    fn decide(&mut self, k: u64, m: Measurement, law: &ReplanningLaw) -> Result<f64, StepError> {
        let limit = law.torque_limit;
        let schedule = self.schedule.get()?;
        let gain = &schedule.gains.estimator;
        let innovation = [m.theta1 - self.estimate[0], m.theta2 - self.estimate[1]];
        for (i, e) in self.estimate.iter_mut().enumerate() {
            *e += gain[(i, 0)] * innovation[0] + gain[(i, 1)] * innovation[1];
        }
        let d1 = self.estimate[4];
        let (tracker, origin) = self.tracker()?;
        let mut tau = match &self.build {
            Some(build) => held_torque(build.hold.get()?, tracker, k - origin, &self.estimate, d1, limit),
            None => tracked_torque(tracker, k - origin, &self.estimate, d1)?,
        };
        let reference = tracker.reference();
        let rate2_off = self.estimate[3] - reference.states[reference.index(k - origin)][3];
        if self.recovery.is_none() && rate2_off.abs() > law.tuning.slip && self.taken.recovers() {
            self.recovery = Some((k, false));
        }
        let every = law.counts.every;
        if let Some((since, following_plan)) = self.recovery {
            // Until the first plan of the recovery, the catch law.
            let catching = !following_plan;
            if catching {
                tau = Self::catch_law(schedule, &self.estimate, d1, limit);
            }
            let elapsed = k - since;
            let due = catching || (every > 0 && elapsed % every == 0);
            if due && self.pending.is_none() {
                let handover = self.replan(k, tau, catching, schedule, law)?;
                self.pending = Some(handover);
                self.replans += 1;
            }
        }
        // What is due at the next sample takes over there.
        match self.pending.take_if(|(h, _)| *h == k + 1) {
            Some((handover, Handover::Plan(replan))) => {
                let since = self.recovery.map_or(handover, |(since, _)| since);
                self.recovery = Some((since, true));
                self.replan = Some(replan);
            }
            Some((_, Handover::BackOnSchedule)) => {
                self.recovery = None;
                self.replan = None;
            }
            Some((_, Handover::Refused)) => {
                self.recovery = self.recovery.map(|(since, _)| (since, false));
            }
            None => {}
        }
        Ok(tau)
    }

    /// The estimate of the next sample: the corrected one predicted by the told
    /// model under the torque `tau1` that drove the plant.
    fn predict(&mut self, tau1: f64, law: &ReplanningLaw) -> Result<(), StepError> {
        let told = match &self.build {
            Some(build) => &build.hold.get()?.told,
            None => &self.schedule.get()?.told,
        };
        let e = &self.estimate;
        let mut predicted = [e[0], e[1], e[2], e[3]];
        rk4(told, &mut predicted, tau1 + e[4], e[5], law.sample_time, 2);
        self.estimate = [predicted[0], predicted[1], predicted[2], predicted[3], e[4], e[5]];
        Ok(())
    }

    /// The replan decided at sample `k`, whose current torque is `tau` (the catch
    /// law's when `catching`): its handover sample and what it hands over.
    fn replan(
        &self,
        k: u64,
        tau: f64,
        catching: bool,
        schedule: &ScheduleLaw,
        law: &ReplanningLaw,
    ) -> Result<(u64, Handover), StepError> {
        let (ts, limit, tuning) = (law.sample_time, law.torque_limit, &law.tuning);
        let told = &schedule.told;
        let (tracker, origin) = self.tracker()?;
        let e = &self.estimate;
        // The state at the handover, predicted under the current law.
        let handover = k + law.counts.latency;
        let mut start = [e[0], e[1], e[2], e[3]];
        rk4(told, &mut start, tau + e[4], e[5], ts, 2);
        for j in k + 1..handover {
            let u = if catching {
                Self::catch_law(schedule, &start, e[4], limit)
            } else {
                tracked_torque(tracker, j - origin, &start, e[4]).unwrap_or(0.0)
            };
            rk4(told, &mut start, u + e[4], e[5], ts, 2);
        }
        let planned_on = told.with_trigonometry(Trigonometry::SumIdentities);
        let planner = Planner {
            joint2_torque: e[5],
            tuning: tuning.recovery,
            ..Planner::new(&planned_on, law.c_f1, ts, Some(limit))
        };
        let n = law.counts.horizon;
        // The target: the schedule's plan from the handover on.
        let schedule_ref = schedule.tracker.reference();
        let at = |i: usize| schedule_ref.index(handover + i as u64);
        let target = Reference {
            states: (0..=n).map(|i| schedule_ref.states[at(i)]).collect(),
            torques: (0..=n).map(|i| schedule_ref.torques[at(i)]).collect(),
            flat: (0..=n).map(|i| schedule_ref.flat[at(i)]).collect(),
            residual: 0.0,
        };
        // A rollout of the catch law.
        let mut cold = Reference {
            states: vec![start],
            torques: Vec::with_capacity(n + 1),
            ..target.clone()
        };
        let mut z = start;
        for _ in 0..n {
            let u = Self::catch_law(schedule, &z, 0.0, limit);
            rk4(told, &mut z, u, 0.0, ts, 2);
            cold.states.push(z);
            cold.torques.push(u);
        }
        cold.torques.push(Self::rest(schedule).1);
        // The remainder of the plan followed now, its end held.
        let warm = (!catching).then(|| {
            let last = tracker.reference();
            let j = (handover - origin) as usize;
            let at = |i: usize| (j + i).min(last.states.len() - 1);
            let mut warm = Reference {
                states: vec![start],
                torques: Vec::with_capacity(n + 1),
                ..target.clone()
            };
            warm.states.extend((1..=n).map(|i| last.states[at(i)]));
            warm.torques.extend((0..=n).map(|i| last.torques[at(i)]));
            warm
        });
        // The target itself from the start, its gaps closed by FDDP.
        let mut onto = Reference {
            states: vec![start],
            ..target.clone()
        };
        onto.states.extend_from_slice(&target.states[1..]);
        let starts: Vec<&Reference> = warm.iter().chain([&onto, &cold]).collect();
        // A plan FDDP left infeasible by more than `max_defect` (or by a defect that
        // is not a number) is refused.
        let planned = screened(&planner, &target, &starts, tuning.screen_iterations)
            .ok()
            .filter(|p| p.max_defect <= tuning.max_defect);
        let Some(plan) = planned else {
            return Ok((handover, Handover::Refused));
        };
        let settled = deviation(e, &schedule_ref.states[schedule_ref.index(k)]).amax() < SETTLED;
        if settled {
            return Ok((handover, Handover::BackOnSchedule));
        }
        let weights = PreviewTuning::default();
        Ok(
            match PreviewLqr::along(&law.spec(*told.friction(), &weights), plan.clone()) {
                Ok(follower) => (
                    handover,
                    Handover::Plan(Replan {
                        origin: handover,
                        plan: Arc::new(plan),
                        tracker: Derived::new(law.id, follower),
                    }),
                ),
                Err(_) => (handover, Handover::Refused),
            },
        )
    }
}

/// Every start `screen` FDDP iterations, then the one of the lowest merit to the
/// end; the next if its rollout is not finite (module docs, 5).
pub fn screened(
    planner: &Planner,
    target: &Reference,
    starts: &[&Reference],
    screen: usize,
) -> Result<Plan, PlanError> {
    let mut searches: Vec<PlanSearch> = starts
        .iter()
        .filter_map(|first| planner.search_from(target, first).ok())
        .collect();
    for search in &mut searches {
        for _ in 0..screen {
            if !search.iterate() {
                break;
            }
        }
    }
    searches.sort_by(|a, b| a.merit().total_cmp(&b.merit()));
    let mut planned = None;
    for mut search in searches {
        while search.iterate() {}
        let plan = search.finish();
        let finite = plan.is_ok();
        planned = Some(plan);
        if finite {
            break;
        }
    }
    planned.unwrap_or_else(|| planner.plan_from(target, starts[0]))
}

/// The torque of `tracker` at its sample `kk` for the absolute estimate `x`
/// ([θ1, θ2, θ̇1, θ̇2, …]) and the joint-1 disturbance `d1`. The estimate is taken as
/// the tracker's corrected estimate: no innovation is left.
pub fn tracked_torque(tracker: &PreviewLqr, kk: u64, x: &[f64], d1: f64) -> Result<f64, StepError> {
    let reference = tracker.reference();
    let dx = deviation(x, &reference.states[reference.index(kk)]);
    let at = Measurement {
        theta1: x[0],
        theta2: x[1],
    };
    tracker
        .prepare(kk, &[dx[0], dx[1], dx[2], dx[3], d1], at)
        .map(|(sample, _)| sample.tau1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preview::paper;

    /// The controller of `tuning` for the paper's model and schedule, at rest.
    fn paper_controller(tuning: ReplanningTuning) -> Replanning {
        let (params, schedule) = paper();
        Replanning::new(ReplanningLaw::new(&params, schedule, 1e-3, 5.5, tuning).unwrap())
    }

    /// `controller`'s torque for the exact angles of `x`.
    fn command(controller: &mut Replanning, x: &State) -> f64 {
        let m = Measurement {
            theta1: x[0],
            theta2: x[1],
        };
        controller.step(m).unwrap().tau1
    }

    /// The controller on the model with joint-2 friction `friction`, exact angles,
    /// until its probe has ended.
    fn probed(friction: Friction) -> Replanning {
        let plant = Pendubot::new(&paper().0, friction);
        let mut controller = paper_controller(ReplanningTuning::default());
        let mut x = [FRAC_PI_2, 0.0, 0.0, 0.0];
        while controller.state().probe_end().is_none() {
            let tau = command(&mut controller, &x);
            rk4(&plant, &mut x, tau, 0.0, 1e-3, 4);
        }
        controller
    }

    #[test]
    fn the_probe_tells_viscous_from_coulomb_friction() {
        let smooth = smooth_frictionless();
        let coulomb = probed(Friction {
            coulomb: [0.0, 0.0076],
            ..smooth
        });
        assert!((coulomb.state().coulomb_estimate().unwrap() - 0.0076).abs() < 1e-5);
        assert_eq!(coulomb.state().viscous_estimate(), Some(0.0));
        let viscous = probed(Friction {
            viscous: [0.0, 0.012],
            ..smooth
        });
        assert_eq!(viscous.state().coulomb_estimate(), Some(0.0));
        assert!((viscous.state().viscous_estimate().unwrap() - 0.012).abs() < 1e-5);
        // Joint 2 never slides at 0.0304 N·m in the probe: one window, all of it ĉ,
        // at the takeover.
        let stuck = probed(Friction {
            coulomb: [0.0, 0.0304],
            ..smooth
        });
        assert_eq!(stuck.state().probe_end(), Some(3200));
        assert!((stuck.state().coulomb_estimate().unwrap() - 0.0304).abs() < 1e-5);
    }

    /// The largest |a_k − c_k| over samples 1500–3000 (after the probe, before the
    /// first move) of the frictionless Pendubot driven through an actuator that
    /// goes twice the way to the command each sample, a_k = 2 c_k − a_{k−1} (the
    /// suite's torque response r = 2, whose pole is at z = −1).
    fn alternation_at_r_2(tuning: ReplanningTuning) -> f64 {
        let plant = Pendubot::new(&paper().0, smooth_frictionless());
        let mut controller = paper_controller(tuning);
        let (mut x, mut applied, mut largest) = ([FRAC_PI_2, 0.0, 0.0, 0.0], 0.0, 0.0_f64);
        for k in 0..3000 {
            let command = command(&mut controller, &x);
            applied = 2.0 * command - applied;
            if k >= 1500 {
                largest = largest.max((applied - command).abs());
            }
            rk4(&plant, &mut x, applied.clamp(-5.5, 5.5), 0.0, 1e-3, 4);
        }
        assert_eq!(controller.state().takes_coulomb(), Some(false));
        largest
    }

    #[test]
    fn the_viscous_path_commands_nothing_at_the_nyquist_frequency() {
        // The probe's handover to the free law steps the law's torque by several
        // N·m: commanded as it is, the step leaves the actuator alternating about
        // the command with the step's amplitude, undamped.
        let stepped = alternation_at_r_2(ReplanningTuning {
            average_command: false,
            ..ReplanningTuning::default()
        });
        assert!(stepped > 1.0, "{stepped}");
        // The mean of the last two has a zero at z = -1: the actuator applies the
        // law's torque, and follows the command to within half a step of it.
        let averaged = alternation_at_r_2(ReplanningTuning::default());
        assert!(averaged < 0.05, "{averaged}");
    }

    /// The torques of the Pendubot with joint-2 viscous friction `b` under the
    /// controller of `tuning`, over its first `samples`, and the state after each.
    fn viscous_run(b: f64, tuning: ReplanningTuning, samples: u64) -> (Vec<f64>, Vec<ReplanningState>) {
        let friction = Friction {
            viscous: [0.0, b],
            ..smooth_frictionless()
        };
        let plant = Pendubot::new(&paper().0, friction);
        let mut controller = paper_controller(tuning);
        let mut x = [FRAC_PI_2, 0.0, 0.0, 0.0];
        let (mut taus, mut states) = (Vec::new(), Vec::new());
        for _ in 0..samples {
            let tau = command(&mut controller, &x);
            rk4(&plant, &mut x, tau, 0.0, 1e-3, 4);
            taus.push(tau);
            states.push(controller.state().clone());
        }
        (taus, states)
    }

    #[test]
    fn the_viscous_tracker_is_built_in_pieces_behind_a_hold_law() {
        let tuning = ReplanningTuning::default();
        let (taus, states) = viscous_run(0.012, tuning, 3000);
        let end = states[0..].iter().find_map(ReplanningState::probe_end).unwrap() as usize;
        // From the probe's end, the hold law drives for the build's 500 samples.
        let building: Vec<usize> = (0..states.len())
            .filter(|&k| states[k].builds_tracker())
            .collect();
        assert_eq!(
            building.first(),
            Some(&end),
            "the build begins at the probe's end"
        );
        assert_eq!(building.len(), 500);
        assert_eq!(building.last(), Some(&(end + 499)));
        // Built at once instead, the tracker for b̂ drives from the probe's end: the
        // hold law gives its torques to within 10⁻⁴ N·m (7.3·10⁻⁵ when measured).
        let (at_once, states) = viscous_run(
            0.012,
            ReplanningTuning {
                viscous_build: 0.0,
                ..tuning
            },
            3000,
        );
        assert!(states.iter().all(|s| !s.builds_tracker()));
        let apart = taus
            .iter()
            .zip(&at_once)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(apart > 0.0 && apart < 1e-4, "{apart}");
        // At b̂ = 0 nothing is built: the law for b̂ = 0 is the controller's own.
        let (_, states) = viscous_run(0.0, tuning, 3000);
        assert!(states.iter().all(|s| !s.builds_tracker()));
        assert_eq!(states.last().unwrap().viscous_estimate(), Some(0.0));
    }

    #[test]
    fn a_state_with_a_torque_beyond_the_limit_is_refused() {
        let (params, schedule) = paper();
        let law = ReplanningLaw::new(&params, schedule, 1e-3, 5.5, ReplanningTuning::default()).unwrap();
        let mut state = ReplanningState::initial();
        assert!(law.accept(0, state.clone()).is_ok());
        for beyond in [5.6, f64::NAN] {
            state.set_previous_law_torque(beyond);
            assert_eq!(
                law.accept(0, state.clone()),
                Err(StepError::InvalidState),
                "{beyond}"
            );
        }
        let probed = probed(smooth_frictionless());
        let (k, mut following) = (probed.sample_index(), probed.state().clone());
        assert!(law.accept(k, following.clone()).is_ok());
        following.set_previous_law_torque(-5.6);
        assert_eq!(law.accept(k, following), Err(StepError::InvalidState));
    }

    #[test]
    fn a_measurement_that_is_not_finite_is_refused_and_changes_nothing() {
        let mut controller = paper_controller(ReplanningTuning::default());
        let at_rest = Measurement {
            theta1: FRAC_PI_2,
            theta2: 0.0,
        };
        let first = controller.clone().step(at_rest).unwrap();
        let nan = Measurement {
            theta1: f64::NAN,
            theta2: 0.0,
        };
        assert!(matches!(
            controller.step(nan),
            Err(StepError::NonFiniteMeasurement { name: "theta1", .. })
        ));
        assert_eq!(controller.sample_index(), 0);
        assert_eq!(controller.step(at_rest).unwrap(), first);
    }
}
