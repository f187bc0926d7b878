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
//! The estimate (4) drives the viscous path too. Every plan is computed in the
//! sample that decides it (the schedule's plan at the end of the probe: tenths of
//! a second to a second; a replan 10–80 ms): in lockstep the results are exact,
//! and a rig in wall-clock time would wait there. The plans use [`Trigonometry::SumIdentities`]; the estimate and its
//! prediction keep the exact trigonometry.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{DMatrix, DVector, Matrix1x4, Matrix4, SMatrix, Vector4};

use super::guessed::{GuessError, GuessedProbe};
use super::identify::{CoulombEstimator, CoulombSums, Probe};
use super::plan::{Plan, PlanError, PlanSearch, PlanTuning, Planner};
use super::probing::{taken_viscous, viscous_weights, ProbingPreview};
use super::tracker::{
    hold, stable_inversion, state_weight, PreviewError, PreviewLqr, PreviewTuning, Reference, TrackerSpec,
};
use crate::model::{rk4, Friction, Pendubot, State, Trigonometry};
use crate::riccati::{dare, kalman_gain};
use crate::{Linearization, Measurement, PhysicalParams, Sample, Schedule, StepError};

/// max |x̂ − x*| (rad, rad/s) below which the receding horizon stops and the
/// schedule's tracker takes over again.
pub const SETTLED: f64 = 0.003;
/// The Coulomb smoothing rate the controller's model uses (rad/s): the suite's
/// c · tanh(ω / 0.01).
pub const COULOMB_VELOCITY: f64 = 0.01;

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

/// What a replan hands over at its handover sample.
#[derive(Debug, Clone)]
enum Handover {
    /// The tracker along the plan.
    Plan(Box<PreviewLqr>),
    /// The estimate had settled: the schedule's tracker takes over again.
    BackOnSchedule,
    /// The replan was refused or failed: the catch law takes over.
    Refused,
}

/// The phase of the run.
#[derive(Debug, Clone)]
enum Phase {
    /// The probe, until its end.
    Probing(Box<Probing>),
    /// The schedule's plan and its recoveries.
    Following(Box<Following>),
}

/// The probe and the estimate of c it feeds.
#[derive(Debug, Clone)]
struct Probing {
    probe: GuessedProbe,
    estimator: CoulombEstimator,
    sums: CoulombSums,
}

impl Probing {
    /// (b̂, ĉ): viscous and Coulomb friction told apart by the same windows, with
    /// an error of β2 as a third unknown from three windows, without it from two;
    /// else all of it taken as Coulomb friction (0 without a window).
    fn friction_estimate(&self) -> (f64, f64) {
        let e = &self.estimator;
        e.estimate_with_model_error(&self.sums)
            .or_else(|| e.estimate_with_viscous(&self.sums))
            .unwrap_or_else(|| (0.0, e.estimate(&self.sums).unwrap_or(0.0)))
    }
}

/// A recovery: the sample it began at, and whether it follows a plan (the
/// tracker's; `false`: the catch law holds).
type Recovery = (u64, bool);

/// Everything from the end of the probe on.
#[derive(Debug, Clone)]
struct Following {
    /// The model told the friction estimated, ĉ or b̂ (exact trigonometry): the
    /// estimate's. The plans use it with the sum identities.
    told: Pendubot,
    /// Whether a slip starts a recovery: ĉ reached [`ReplanningTuning::min_coulomb`].
    recovers: bool,
    /// The law tracking now, and the sample its reference starts at.
    tracker: PreviewLqr,
    origin: u64,
    /// The schedule's tracker (of its plan, or the viscous path's inversion); its
    /// reference ends at the final rest.
    schedule_tracker: PreviewLqr,
    /// The catch law's gain.
    catch_gain: Matrix1x4<f64>,
    /// The estimator's gain on [x; d1; d2].
    estimator_gain: SMatrix<f64, 6, 2>,
    /// The estimate of the next sample, [θ1, θ2, θ̇1, θ̇2, d1, d2] (absolute).
    estimate: [f64; 6],
    recovery: Option<Recovery>,
    /// A replan decided and not yet handed over: its handover sample and what it
    /// hands over.
    pending: Option<(u64, Handover)>,
    /// Replans decided, taken or refused.
    replans: u64,
}

/// The replanning controller (module docs), sample by sample.
#[derive(Debug, Clone)]
pub struct Replanning {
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
    phase: Phase,
    /// The index of the next sample.
    sample: u64,
    /// The sample the probe ended at (the schedule's tracker's first).
    probe_end: Option<u64>,
    /// The settings' times in samples.
    counts: SampleCounts,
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
}

/// What a sample of [`Following`] needs of its [`Replanning`].
#[derive(Debug, Clone, Copy)]
struct Context<'a> {
    tuning: &'a ReplanningTuning,
    params: &'a PhysicalParams,
    schedule: &'a Schedule,
    sample_time: f64,
    /// The reference's horizon (s).
    horizon: f64,
    torque_limit: f64,
    c_f1: f64,
    counts: SampleCounts,
}

/// The deviation of the first four of `x` from `from`.
fn deviation(x: &[f64], from: &State) -> Vector4<f64> {
    Vector4::new(x[0] - from[0], x[1] - from[1], x[2] - from[2], x[3] - from[3])
}

impl Replanning {
    /// The controller of `params` for `schedule` at `sample_time`, with the
    /// command limit `torque_limit`, at sample 0 at the upright rest. The probe's
    /// plan and the schedule's inversion are made here (a few hundred ms).
    pub fn new(
        params: &PhysicalParams,
        schedule: Schedule,
        sample_time: f64,
        torque_limit: f64,
        tuning: ReplanningTuning,
    ) -> Result<Self, ReplanningError> {
        let horizon = ProbingPreview::check(&schedule, sample_time)?;
        let smooth = Friction {
            coulomb_velocity: COULOMB_VELOCITY,
            ..Friction::default()
        };
        let inversion = stable_inversion(params, smooth, &schedule, sample_time, horizon)?;
        let probe = GuessedProbe::new(
            params,
            tuning.guess,
            tuning.slide,
            COULOMB_VELOCITY,
            sample_time,
            torque_limit,
        )?;
        let probing = Probing {
            probe,
            estimator: CoulombEstimator::new(params.betas(), params.g, sample_time, COULOMB_VELOCITY),
            sums: CoulombSums::default(),
        };
        let c_f1 = Linearization::new(params)?.flat_theta1_coefficient();
        let samples = |t: f64| (t / sample_time).round();
        let counts = SampleCounts {
            takeover: samples(Probe::default().takeover) as u64,
            probe_cut: samples(tuning.probe_cut) as u64,
            every: samples(tuning.every) as u64,
            latency: samples(tuning.latency).max(1.0) as u64,
            horizon: samples(tuning.horizon) as usize,
        };
        Ok(Self {
            tuning,
            params: *params,
            schedule,
            sample_time,
            torque_limit,
            c_f1,
            horizon,
            inversion,
            phase: Phase::Probing(Box::new(probing)),
            sample: 0,
            probe_end: None,
            counts,
        })
    }

    /// The index of the next sample.
    pub fn sample_index(&self) -> u64 {
        self.sample
    }

    /// The estimate of the joint-2 Coulomb friction (N·m), once the probe has
    /// ended.
    pub fn coulomb_estimate(&self) -> Option<f64> {
        match &self.phase {
            Phase::Probing(_) => None,
            Phase::Following(f) => Some(f.told.friction().coulomb[1]),
        }
    }

    /// The sample at which the probe ended, once it has.
    pub fn probe_end(&self) -> Option<u64> {
        self.probe_end
    }

    /// The estimate of the joint-2 viscous friction (N·m·s/rad), once the probe
    /// has ended (0 when the friction is taken as Coulomb friction).
    pub fn viscous_estimate(&self) -> Option<f64> {
        match &self.phase {
            Phase::Probing(_) => None,
            Phase::Following(f) => Some(f.told.friction().viscous[1]),
        }
    }

    /// Whether the friction was taken as Coulomb friction (the plan through stick
    /// and slip, and its recoveries) rather than viscous, once the probe has ended.
    pub fn takes_coulomb(&self) -> Option<bool> {
        match &self.phase {
            Phase::Probing(_) => None,
            Phase::Following(f) => Some(f.recovers),
        }
    }

    /// The replans decided so far, taken or refused.
    pub fn replans(&self) -> u64 {
        match &self.phase {
            Phase::Probing(_) => 0,
            Phase::Following(f) => f.replans,
        }
    }

    /// The schedule's f* at sample `k`.
    fn flat_reference(&self, k: u64) -> f64 {
        let flat = &self.inversion.flat;
        flat[(k as usize).min(flat.len() - 1)]
    }

    /// One sample: τ_k from the measured angles.
    pub fn step(&mut self, m: Measurement) -> Result<Sample, StepError> {
        for (name, value) in [("theta1", m.theta1), ("theta2", m.theta2)] {
            if !value.is_finite() {
                return Err(StepError::NonFiniteMeasurement { name, value });
            }
        }
        let k = self.sample;
        if let Phase::Probing(p) = &self.phase {
            let SampleCounts {
                takeover, probe_cut, ..
            } = self.counts;
            let ended = k >= takeover || p.probe.handed().is_some_and(|handed| k >= handed + probe_cut);
            if ended {
                let following = self.following(p).map_err(|_| StepError::NoPlan)?;
                self.phase = Phase::Following(Box::new(following));
                self.probe_end = Some(k);
            }
        }
        let context = Context {
            tuning: &self.tuning,
            params: &self.params,
            schedule: &self.schedule,
            sample_time: self.sample_time,
            horizon: self.horizon,
            torque_limit: self.torque_limit,
            c_f1: self.c_f1,
            counts: self.counts,
        };
        let tau1 = match &mut self.phase {
            Phase::Probing(p) => {
                p.estimator.update(&mut p.sums, m.theta1, m.theta2);
                p.probe.step(m)?.tau1
            }
            Phase::Following(f) => f.step(k, m, &context)?,
        };
        if !tau1.is_finite() {
            return Err(StepError::NonFiniteTorque);
        }
        self.sample += 1;
        let flat_output = self.c_f1 * (m.theta1 - FRAC_PI_2) + m.theta2;
        let flat_reference = self.flat_reference(k);
        let disturbance_estimate = match &self.phase {
            Phase::Following(f) => f.estimate[4],
            Phase::Probing(_) => 0.0,
        };
        Ok(Sample {
            tau1,
            flat_output,
            flat_reference,
            tracking_error: flat_output - flat_reference,
            disturbance_estimate,
        })
    }

    /// The end of the probe: (b̂, ĉ), and for a Coulomb friction the schedule's
    /// plan for ĉ and its tracker, else the preview tracker for b̂; the catch law
    /// and the estimator.
    fn following(&self, p: &Probing) -> Result<Following, ReplanningError> {
        let (ts, limit, c_f1) = (self.sample_time, self.torque_limit, self.c_f1);
        let c_alone = p.estimator.estimate(&p.sums).unwrap_or(0.0).max(0.0);
        let (b_joint, c_joint) = p.friction_estimate();
        let coulomb = c_joint >= self.tuning.min_coulomb;
        let smooth = Friction {
            coulomb_velocity: COULOMB_VELOCITY,
            ..Friction::default()
        };
        let frictionless = Pendubot::new(&self.params, smooth);
        let spec = |friction, tuning| TrackerSpec {
            model: &self.params,
            friction,
            schedule: &self.schedule,
            sample_time: ts,
            horizon: self.horizon,
            torque_limit: Some(limit),
            tuning,
        };
        let tuning = PreviewTuning::default();
        let (friction, tracker) = if coulomb {
            // ĉ alone, the plan through stick and slip for it, and its tracker.
            let friction = Friction {
                coulomb: [0.0, c_alone],
                ..smooth
            };
            let told = Pendubot::new(&self.params, friction);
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
            let mut tracker_tuning = tuning;
            tracker_tuning.q[3] = self.tuning.q_rate2;
            let tracker = PreviewLqr::along(&spec(friction, &tracker_tuning), plan)?;
            (friction, tracker)
        } else {
            // The preview's tracker for b̂ (`super::probing`): the stable inversion
            // with b̂, and its weights for b̂.
            let b = taken_viscous(b_joint);
            let friction = Friction {
                viscous: [0.0, b],
                ..smooth
            };
            let tracker = PreviewLqr::new(&spec(friction, &viscous_weights(b)))?;
            (friction, tracker)
        };
        let r = tracker.reference();
        let (rest, rest_tau) = (
            *r.states.last().expect("a reference"),
            *r.torques.last().expect("a reference"),
        );
        let RestGains {
            catch: catch_gain,
            estimator: estimator_gain,
        } = RestGains::new(&frictionless, &rest, rest_tau, self.tuning.q_push, c_f1, ts)?;
        let e = p.probe.absolute_estimate();
        Ok(Following {
            told: Pendubot::new(&self.params, friction),
            recovers: coulomb,
            schedule_tracker: tracker.clone(),
            tracker,
            origin: 0,
            catch_gain,
            estimator_gain,
            estimate: [e[0], e[1], e[2], e[3], e[4], 0.0],
            recovery: None,
            pending: None,
            replans: 0,
        })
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
        let catch_gain = {
            let to_d = |m: &Matrix4<f64>| DMatrix::from_fn(4, 4, |i, j| m[(i, j)]);
            let p = dare(
                &to_d(&phi),
                &DMatrix::from_fn(4, 1, |i, _| psi[i]),
                &to_d(&q),
                &DMatrix::from_element(1, 1, tuning.r),
            )
            .map_err(|_| ReplanningError::Riccati("catch law"))?;
            let p = Matrix4::from_fn(|i, j| p[(i, j)]);
            psi.transpose() * p * phi / (tuning.r + (psi.transpose() * p * psi)[0])
        };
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

impl Following {
    /// The final rest and its torque: the schedule's reference's last point.
    fn rest(&self) -> (&State, f64) {
        let r = self.schedule_tracker.reference();
        (
            r.states.last().expect("a reference"),
            *r.torques.last().expect("a reference"),
        )
    }

    /// The catch law at the absolute estimate `x` with the joint-1 disturbance `d1`.
    fn catch_law(&self, x: &[f64], d1: f64, limit: f64) -> f64 {
        let (rest, rest_tau) = self.rest();
        (rest_tau - (self.catch_gain * deviation(x, rest))[0] - d1).clamp(-limit, limit)
    }

    /// Sample `k`'s torque from the measurement `m`, the recovery decided and
    /// handed over, and the estimate advanced.
    fn step(&mut self, k: u64, m: Measurement, context: &Context) -> Result<f64, StepError> {
        let (ts, limit) = (context.sample_time, context.torque_limit);
        let innovation = [m.theta1 - self.estimate[0], m.theta2 - self.estimate[1]];
        for (i, e) in self.estimate.iter_mut().enumerate() {
            *e += self.estimator_gain[(i, 0)] * innovation[0] + self.estimator_gain[(i, 1)] * innovation[1];
        }
        let d1 = self.estimate[4];
        let mut tau = tracked_torque(&self.tracker, k - self.origin, &self.estimate, d1)?;
        let reference = self.tracker.reference();
        let rate2_off = self.estimate[3] - reference.states[reference.index(k - self.origin)][3];
        if self.recovery.is_none() && rate2_off.abs() > context.tuning.slip && self.recovers {
            self.recovery = Some((k, false));
        }
        let every = context.counts.every;
        if let Some((since, following_plan)) = self.recovery {
            // Until the first plan of the recovery, the catch law.
            let catching = !following_plan;
            if catching {
                tau = self.catch_law(&self.estimate, d1, limit);
            }
            let elapsed = k - since;
            let due = catching || (every > 0 && elapsed % every == 0);
            if due && self.pending.is_none() {
                let handover = self.replan(k, tau, catching, context);
                self.pending = Some(handover);
                self.replans += 1;
            }
        }
        // What is due at the next sample takes over there.
        match self.pending.take_if(|(h, _)| *h == k + 1) {
            Some((handover, Handover::Plan(follower))) => {
                let since = self.recovery.map_or(handover, |(since, _)| since);
                self.recovery = Some((since, true));
                self.tracker = *follower;
                self.origin = handover;
            }
            Some((_, Handover::BackOnSchedule)) => {
                self.recovery = None;
                self.tracker = self.schedule_tracker.clone();
                self.origin = 0;
            }
            Some((_, Handover::Refused)) => {
                self.recovery = self.recovery.map(|(since, _)| (since, false));
            }
            None => {}
        }
        let e = &self.estimate;
        let mut predicted = [e[0], e[1], e[2], e[3]];
        rk4(&self.told, &mut predicted, tau + e[4], e[5], ts, 2);
        self.estimate = [predicted[0], predicted[1], predicted[2], predicted[3], e[4], e[5]];
        Ok(tau)
    }

    /// The replan decided at sample `k`, whose current torque is `tau` (the catch
    /// law's when `catching`): its handover sample and what it hands over.
    fn replan(&self, k: u64, tau: f64, catching: bool, context: &Context) -> (u64, Handover) {
        let (ts, limit, tuning) = (context.sample_time, context.torque_limit, context.tuning);
        let e = &self.estimate;
        // The state at the handover, predicted under the current law.
        let handover = k + context.counts.latency;
        let mut start = [e[0], e[1], e[2], e[3]];
        rk4(&self.told, &mut start, tau + e[4], e[5], ts, 2);
        for j in k + 1..handover {
            let u = if catching {
                self.catch_law(&start, e[4], limit)
            } else {
                tracked_torque(&self.tracker, j - self.origin, &start, e[4]).unwrap_or(0.0)
            };
            rk4(&self.told, &mut start, u + e[4], e[5], ts, 2);
        }
        let planned_on = self.told.with_trigonometry(Trigonometry::SumIdentities);
        let planner = Planner {
            joint2_torque: e[5],
            tuning: tuning.recovery,
            ..Planner::new(&planned_on, context.c_f1, ts, Some(limit))
        };
        let n = context.counts.horizon;
        // The target: the schedule's plan from the handover on.
        let schedule_ref = self.schedule_tracker.reference();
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
            let u = self.catch_law(&z, 0.0, limit);
            rk4(&self.told, &mut z, u, 0.0, ts, 2);
            cold.states.push(z);
            cold.torques.push(u);
        }
        cold.torques.push(self.rest().1);
        // The remainder of the plan followed now, its end held.
        let warm = (!catching).then(|| {
            let last = self.tracker.reference();
            let j = (handover - self.origin) as usize;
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
            return (handover, Handover::Refused);
        };
        let settled = deviation(e, &schedule_ref.states[schedule_ref.index(k)]).amax() < SETTLED;
        if settled {
            return (handover, Handover::BackOnSchedule);
        }
        let spec = TrackerSpec {
            model: context.params,
            friction: *self.told.friction(),
            schedule: context.schedule,
            sample_time: ts,
            horizon: context.horizon,
            torque_limit: Some(limit),
            tuning: &PreviewTuning::default(),
        };
        match PreviewLqr::along(&spec, plan) {
            Ok(follower) => (handover, Handover::Plan(Box::new(follower))),
            Err(_) => (handover, Handover::Refused),
        }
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

    /// The controller on the model with joint-2 friction `friction`, exact angles,
    /// until its probe has ended.
    fn probed(friction: Friction) -> Replanning {
        let (params, schedule) = paper();
        let plant = Pendubot::new(&params, friction);
        let mut controller =
            Replanning::new(&params, schedule, 1e-3, 5.5, ReplanningTuning::default()).unwrap();
        let mut x = [FRAC_PI_2, 0.0, 0.0, 0.0];
        while controller.probe_end().is_none() {
            let sample = controller
                .step(Measurement {
                    theta1: x[0],
                    theta2: x[1],
                })
                .unwrap();
            rk4(&plant, &mut x, sample.tau1, 0.0, 1e-3, 4);
        }
        controller
    }

    #[test]
    fn the_probe_tells_viscous_from_coulomb_friction() {
        let smooth = Friction {
            coulomb_velocity: COULOMB_VELOCITY,
            ..Friction::default()
        };
        let coulomb = probed(Friction {
            coulomb: [0.0, 0.0076],
            ..smooth
        });
        assert!((coulomb.coulomb_estimate().unwrap() - 0.0076).abs() < 1e-5);
        assert_eq!(coulomb.viscous_estimate(), Some(0.0));
        let viscous = probed(Friction {
            viscous: [0.0, 0.012],
            ..smooth
        });
        assert_eq!(viscous.coulomb_estimate(), Some(0.0));
        assert!((viscous.viscous_estimate().unwrap() - 0.012).abs() < 1e-5);
        // Joint 2 never slides at 0.0304 N·m in the probe: one window, all of it ĉ,
        // at the takeover.
        let stuck = probed(Friction {
            coulomb: [0.0, 0.0304],
            ..smooth
        });
        assert_eq!(stuck.probe_end(), Some(3200));
        assert!((stuck.coulomb_estimate().unwrap() - 0.0304).abs() < 1e-5);
    }

    #[test]
    fn a_measurement_that_is_not_finite_is_refused_and_changes_nothing() {
        let (params, schedule) = paper();
        let mut controller =
            Replanning::new(&params, schedule, 1e-3, 5.5, ReplanningTuning::default()).unwrap();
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
