//! The preview variant's machinery: the preview tracker ([`super::tracker`]) that
//! finds the joint-2 viscous coefficient itself. It is told no friction. It runs a
//! short probe of the flat output during the schedule's first rest
//! ([`Probe`]), estimates b from it ([`ViscousEstimator`]), then tracks the
//! schedule with the tracker of the model with b̂. docs/FRICTION.md gives the
//! design and what it passes.
//!
//! While it probes, it reports the schedule's f*, not the probe's, so the probe
//! counts as tracking error. Its tuning goes from [`PreviewTuning::light`] at
//! b̂ = 0 to [`PreviewTuning::heavy`] at b̂ ≥ [`HEAVY_FROM`], with the weight
//! s = min(b̂/[`HEAVY_FROM`], 1)²; the probe itself runs with the heavy tuning.
//!
//! # A rig that does not wait
//!
//! The tracker for b̂ takes tens of milliseconds to build. It is built in pieces,
//! one per sample, between the decision (the sample at [`Probe::decision`]) and
//! the takeover (the sample at [`Probe::takeover`]), while the probe's tracker
//! holds the rest; at the takeover it is finished if it is not yet (which the
//! budget per sample is sized to make rare). The pieces change when the work is
//! done, never what it computes: the tracker, and so every torque, is a function
//! of the state ([`PreviewState`]) and the inputs alone. The tracker for b̂ = 0 is
//! built with the controller.
//!
//! The reference's horizon ends [`HORIZON_TAIL`] after the schedule's last move,
//! whatever the experiment's duration (which a controller behind the FMU or the
//! service does not know); after it the tracker holds the final rest and its
//! gain.

use serde::{Deserialize, Serialize};

use super::identify::{Probe, ViscousEstimator, WindowSums};
use super::tracker::{
    cost, last_sample, Estimate, PreviewError, PreviewLqr, PreviewTuning, TrackerJob, TrackerSpec,
};
use crate::finite::all_finite;
use crate::model::Friction;
use crate::{sample_instant, Measurement, PhysicalParams, Sample, Schedule, StepError};

/// The b̂ (N·m·s/rad) from which the tuning is [`PreviewTuning::heavy`]: the
/// largest joint-2 viscous coefficient of the suite.
pub const HEAVY_FROM: f64 = 0.024;
/// b̂ is clamped to [0, this] (N·m·s/rad).
pub const LARGEST_ESTIMATE: f64 = 0.03;
/// A b̂ below this is taken as 0 (N·m·s/rad): its zero 0.180/b̂ lies beyond
/// 180 rad/s, where the inversion's central differences at 1 ms resolve it badly
/// (they do not converge for b̂ = 0.0003), and the tracking it costs is below
/// 0.04 rad.
pub const NEGLIGIBLE: f64 = 0.001;
/// The reference's horizon ends this long after the schedule's last move (s): the
/// inversion's post-action decays with the zeros of τ1 → f (11.8 rad/s at the
/// paper's rests, e^−59 in 5 s).
pub const HORIZON_TAIL: f64 = 5.0;
/// The tracker's weights for b̂ = `b`: from [`PreviewTuning::light`] at 0 to
/// [`PreviewTuning::heavy`] at [`HEAVY_FROM`], with s = min(b/[`HEAVY_FROM`], 1)²
/// (module docs).
pub(super) fn viscous_weights(b: f64) -> PreviewTuning {
    let s = (b / HEAVY_FROM).min(1.0).powi(2);
    PreviewTuning::light().towards(&PreviewTuning::heavy(), s)
}

/// The b̂ (N·m·s/rad) a tracker is built for from the estimate `b`: clamped to
/// [0, [`LARGEST_ESTIMATE`]], and 0 below [`NEGLIGIBLE`].
pub(super) fn taken_viscous(b: f64) -> f64 {
    let b = b.clamp(0.0, LARGEST_ESTIMATE);
    if b < NEGLIGIBLE {
        0.0
    } else {
        b
    }
}

/// The work units (`super::tracker` docs) a tracker costs per reference point,
/// with room for twelve Newton iterations (the paper's schedule takes six): the
/// budget per sample is this times the points, spread over the samples between the
/// decision and the takeover.
pub const UNITS_PER_POINT: u64 = cost::per_point(12);

/// The preview variant's part of the controller state: with the sample index, all
/// that changes from sample to sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PreviewState {
    /// x̂ of the next sample, a deviation from the active tracker's reference, and
    /// the joint-1 torque disturbance.
    pub estimate: Estimate,
    /// The probe windows' integrals.
    pub windows: WindowSums,
    /// b̂ (N·m·s/rad), once the probe has decided.
    pub viscous: Option<f64>,
}

impl PreviewState {
    /// At rest on the reference, before the probe.
    pub const INITIAL: Self = Self {
        estimate: [0.0; 5],
        windows: [[0.0; 2]; 2],
        viscous: None,
    };

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        all_finite(&self.estimate)
            && self.windows.iter().all(all_finite)
            && self.viscous.is_none_or(f64::is_finite)
    }
}

/// The tracker built for a b̂ (by its bits), or why it could not be.
type Built = (u64, Result<Box<PreviewLqr>, PreviewError>);

/// The self-identifying preview tracker (module docs). Its state is the caller's
/// ([`PreviewState`] and the sample index); what it keeps is built from the
/// configuration and from b̂.
#[derive(Debug, Clone)]
pub struct ProbingPreview {
    model: PhysicalParams,
    schedule: Schedule,
    sample_time: f64,
    horizon: f64,
    torque_limit: Option<f64>,
    estimator: ViscousEstimator,
    decision: u64,
    takeover: u64,
    budget: u64,
    probing: PreviewLqr,
    frictionless: PreviewLqr,
    built: Option<Built>,
    job: Option<(u64, TrackerJob)>,
}

/// The first sample k with t_k + T_s/2 ≥ `t`.
fn sample_at(t: f64, sample_time: f64) -> u64 {
    let mut k = ((t / sample_time).floor().max(0.0)) as u64;
    while k > 0 && sample_instant(k - 1, sample_time) + 0.5 * sample_time >= t {
        k -= 1;
    }
    while sample_instant(k, sample_time) + 0.5 * sample_time < t {
        k += 1;
    }
    k
}

impl ProbingPreview {
    /// The tracker for the controller's model `model` and `schedule` at
    /// `sample_time`, with the command limit `torque_limit`. The schedule must rest
    /// at its initial value until the takeover ([`Probe::takeover`]).
    pub fn new(
        model: &PhysicalParams,
        schedule: Schedule,
        sample_time: f64,
        torque_limit: Option<f64>,
    ) -> Result<Self, PreviewError> {
        // The schedule's horizon first (the probe's is shorter): a hostile one is
        // refused before anything is allocated for it.
        let horizon = Self::check(&schedule, sample_time)?;
        let probe = Probe::default();
        let probing = PreviewLqr::new(&TrackerSpec {
            model,
            friction: Friction::default(),
            schedule: &probe.schedule(schedule.initial),
            sample_time,
            horizon: probe.decision + 0.5,
            torque_limit,
            tuning: &PreviewTuning::heavy(),
        })?;
        let frictionless =
            Self::tracker_job(model, &schedule, sample_time, horizon, torque_limit, 0.0)?.run()?;
        let decision = sample_at(probe.decision, sample_time);
        let takeover = sample_at(probe.takeover, sample_time).max(decision + 1);
        let points = frictionless.reference().states.len() as u64;
        let spread = (takeover - decision - 1).max(1);
        Ok(Self {
            model: *model,
            estimator: ViscousEstimator::new(model.betas(), model.g, sample_time, &probe),
            schedule,
            sample_time,
            horizon,
            torque_limit,
            decision,
            takeover,
            budget: (points * UNITS_PER_POINT).div_ceil(spread),
            probing,
            frictionless,
            built: None,
            job: None,
        })
    }

    /// Checks what [`Self::new`] can check without building anything: the schedule
    /// rests until the takeover, and its horizon has at most
    /// [`super::tracker::MAX_POINTS`] samples. The horizon (s).
    pub fn check(schedule: &Schedule, sample_time: f64) -> Result<f64, PreviewError> {
        let probe = Probe::default();
        let first_move = schedule.segments.first().map_or(f64::INFINITY, |s| s.start);
        if first_move < probe.takeover {
            return Err(PreviewError::NotAtRest(probe.takeover));
        }
        let last_move = schedule.segments.last().map_or(probe.takeover, |s| s.end);
        let horizon = last_move.max(probe.takeover) + HORIZON_TAIL;
        last_sample(horizon, sample_time)?;
        Ok(horizon)
    }

    /// The job of the schedule's tracker for the estimate `b`.
    fn tracker_job(
        model: &PhysicalParams,
        schedule: &Schedule,
        sample_time: f64,
        horizon: f64,
        torque_limit: Option<f64>,
        b: f64,
    ) -> Result<TrackerJob, PreviewError> {
        let friction = Friction {
            viscous: [0.0, b],
            ..Friction::default()
        };
        TrackerJob::new(&TrackerSpec {
            model,
            friction,
            schedule,
            sample_time,
            horizon,
            torque_limit,
            tuning: &viscous_weights(b),
        })
    }

    /// The sample after which b̂ is taken.
    pub fn decision_sample(&self) -> u64 {
        self.decision
    }

    /// The first sample the schedule's tracker drives.
    pub fn takeover_sample(&self) -> u64 {
        self.takeover
    }

    /// The reference's horizon (s).
    pub fn horizon(&self) -> f64 {
        self.horizon
    }

    /// The work units the building of a tracker may use in one sample.
    pub fn budget(&self) -> u64 {
        self.budget
    }

    /// Whether the tracker for b̂ = `b` is built (or known not to build).
    pub fn is_built(&self, b: f64) -> bool {
        b == 0.0 || self.built.as_ref().is_some_and(|(bits, _)| *bits == b.to_bits())
    }

    /// The tracker that drives sample `k` of `state`.
    fn active(&self, k: u64, state: &PreviewState) -> Result<&PreviewLqr, StepError> {
        if k < self.takeover {
            return Ok(&self.probing);
        }
        match (state.viscous, &self.built) {
            (Some(0.0), _) => Ok(&self.frictionless),
            (Some(b), Some((bits, built))) if *bits == b.to_bits() => {
                // A b̂ whose inversion does not converge falls back to b = 0.
                Ok(built.as_deref().unwrap_or(&self.frictionless))
            }
            _ => Err(StepError::InvalidState),
        }
    }

    /// Sample `k`'s signals for `state` and the measured angles, nothing advanced,
    /// and the corrected estimate that [`Self::commit`] advances.
    pub fn prepare(
        &self,
        k: u64,
        state: &PreviewState,
        m: Measurement,
    ) -> Result<(Sample, Estimate), StepError> {
        let (mut sample, x_bar) = self.active(k, state)?.prepare(k, &state.estimate, m)?;
        if k < self.takeover {
            // The schedule's f*, not the probe's: the probe is tracking error.
            let reference = self
                .schedule
                .evaluate(sample_instant(k, self.sample_time))
                .derivatives[0];
            sample.flat_reference = reference;
            sample.tracking_error = sample.flat_output - reference;
        }
        Ok((sample, x_bar))
    }

    /// Advances `state` from sample `k`, prepared as `x_bar` from the angles `m`,
    /// with the torque `tau1` that drove the plant; and does this sample's share of
    /// building the tracker for b̂. On error `state` does not change.
    pub fn commit(
        &mut self,
        k: u64,
        state: &mut PreviewState,
        x_bar: &Estimate,
        m: Measurement,
        tau1: f64,
    ) -> Result<(), StepError> {
        let mut next = self.active(k, state)?.advance(k, x_bar, tau1);
        if !all_finite(&next) {
            return Err(StepError::NonFiniteState);
        }
        let mut windows = state.windows;
        let mut viscous = state.viscous;
        if k <= self.decision {
            // The probe's reference rates, not estimated ones: they enter only
            // terms that are small near upright, and a rate estimate's noise would
            // bias the squares of the rates there.
            let probe = self.probing.reference();
            let x = probe.states[probe.index(k)];
            let t = sample_instant(k, self.sample_time);
            self.estimator
                .update(&mut windows, t, m.theta1, m.theta2, [x[2], x[3]]);
            if !windows.iter().all(all_finite) {
                return Err(StepError::NonFiniteState);
            }
            if k == self.decision {
                viscous = Some(taken_viscous(self.estimator.estimate(&windows).unwrap_or(0.0)));
            }
        }
        if let Some(b) = viscous {
            if k + 1 == self.takeover {
                self.finish(b);
                let probing = &self.probing;
                let tracker = self.active(self.takeover, &PreviewState { viscous, ..*state })?;
                next = tracker.translate(self.takeover, &next, probing);
            } else if k < self.takeover {
                self.progress(b, self.budget);
            }
        }
        *state = PreviewState {
            estimate: next,
            windows,
            viscous,
        };
        Ok(())
    }

    /// Up to `budget` units of work on the tracker for `b` (one sample's share, or
    /// all that is left).
    fn progress(&mut self, b: f64, budget: u64) {
        if self.is_built(b) {
            return;
        }
        let bits = b.to_bits();
        if self.job.as_ref().is_none_or(|(job_bits, _)| *job_bits != bits) {
            let job = Self::tracker_job(
                &self.model,
                &self.schedule,
                self.sample_time,
                self.horizon,
                self.torque_limit,
                b,
            );
            match job {
                Ok(job) => self.job = Some((bits, job)),
                Err(e) => {
                    self.built = Some((bits, Err(e)));
                    return;
                }
            }
        }
        let mut budget = budget;
        let (_, job) = self.job.as_mut().expect("a job for b");
        match job.work(&mut budget) {
            Ok(false) => {}
            Ok(true) => {
                let (_, job) = self.job.take().expect("a job for b");
                let tracker = job.finished().expect("a finished job has its tracker");
                self.built = Some((bits, Ok(Box::new(tracker))));
            }
            Err(e) => {
                self.job = None;
                self.built = Some((bits, Err(e)));
            }
        }
    }

    /// Builds the tracker for `b` now, if it is not built: an unlimited budget
    /// finishes the job, or ends it with its error.
    pub fn finish(&mut self, b: f64) {
        self.progress(b, u64::MAX);
        debug_assert!(self.is_built(b));
    }

    /// Whether `state` at sample `k` is one this tracker can take, building what it
    /// needs for it (the tracker for its b̂, past the takeover).
    pub fn accept(&mut self, k: u64, state: &PreviewState) -> Result<(), StepError> {
        let decided = k > self.decision;
        let valid = state.is_finite()
            && decided == state.viscous.is_some()
            && state
                .viscous
                .is_none_or(|b| (0.0..=LARGEST_ESTIMATE).contains(&b));
        if !valid {
            return Err(StepError::InvalidState);
        }
        if let (true, Some(b)) = (k >= self.takeover, state.viscous) {
            self.finish(b);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::preview::paper;

    /// The decision and the takeover fall on the samples of 2.8 s and 3.2 s, and
    /// the reference ends 5 s after the last move.
    #[test]
    fn the_probe_decides_at_2_8_s_and_hands_over_at_3_2_s() {
        let (params, schedule) = paper();
        let p = ProbingPreview::new(&params, schedule, 1e-3, Some(5.5)).unwrap();
        assert_eq!((p.decision_sample(), p.takeover_sample()), (2800, 3200));
        assert_eq!(p.horizon(), 25.0);
        assert!(p.is_built(0.0) && !p.is_built(0.01));
        assert_eq!(sample_at(2.8, 1e-3), 2800);
        assert_eq!(sample_at(0.0, 1e-3), 0);
        assert_eq!(sample_at(3.2, 0.5), 6);
    }

    /// A schedule whose horizon would take more than `MAX_POINTS` samples is
    /// refused before anything is built for it.
    #[test]
    fn a_hostile_horizon_is_refused_at_once() {
        let (params, mut schedule) = paper();
        schedule.segments[2].end = 1e9;
        let started = std::time::Instant::now();
        let e = ProbingPreview::new(&params, schedule, 1e-3, None).unwrap_err();
        assert!(matches!(e, PreviewError::Horizon { .. }), "{e}");
        assert!(started.elapsed().as_secs_f64() < 1.0);
    }

    /// A state whose b̂ does not fit its sample is refused, and so is a
    /// non-finite one; a state past the takeover has its tracker built on accept.
    #[test]
    fn states_are_checked() {
        let (params, schedule) = paper();
        let mut p = ProbingPreview::new(&params, schedule, 1e-3, Some(5.5)).unwrap();
        let decided = PreviewState {
            viscous: Some(0.01),
            ..PreviewState::INITIAL
        };
        assert_eq!(p.accept(100, &decided), Err(StepError::InvalidState));
        assert_eq!(
            p.accept(2801, &PreviewState::INITIAL),
            Err(StepError::InvalidState)
        );
        let nan = PreviewState {
            estimate: [f64::NAN, 0.0, 0.0, 0.0, 0.0],
            ..PreviewState::INITIAL
        };
        assert_eq!(p.accept(100, &nan), Err(StepError::InvalidState));
        let too_big = PreviewState {
            viscous: Some(1.0),
            ..PreviewState::INITIAL
        };
        assert_eq!(p.accept(2801, &too_big), Err(StepError::InvalidState));
        p.accept(2801, &decided).unwrap();
        assert!(!p.is_built(0.01));
        p.accept(5000, &decided).unwrap();
        assert!(p.is_built(0.01));
    }
}
