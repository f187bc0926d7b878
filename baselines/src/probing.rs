//! `preview`: the preview tracker ([`crate::preview`]) that finds the joint-2
//! viscous coefficient itself. It is told no friction. It runs a short probe of the
//! flat output during the schedule's first rest ([`crate::identify::Probe`]),
//! estimates b from it ([`crate::identify::ViscousEstimator`]), then inverts the
//! model with b̂ and tracks the schedule. docs/FRICTION.md gives the design and what
//! it passes.
//!
//! While it probes, it reports the schedule's f*, not the probe's, so the probe
//! counts as tracking error. Its tuning goes from [`PreviewTuning::light`] at
//! b̂ = 0 to [`PreviewTuning::heavy`] at b̂ ≥ [`HEAVY_FROM`], with the weight
//! s = min(b̂/[`HEAVY_FROM`], 1)²; the probe itself runs with the heavy tuning.
//!
//! The decision costs one sample the time of an inversion and a backward Riccati
//! pass (about 0.1 s for the paper's 50 s run). That is fine in process and in
//! co-simulation, but not on a rig that does not wait.

use adrc::{Measurement, PhysicalParams, Sample, Schedule};
use lockstep::{ControllerLink, LinkError};
use plant::Friction;

use crate::identify::{Probe, ViscousEstimator};
use crate::preview::{PreviewError, PreviewLqr, PreviewTuning};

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

/// What the tracker is doing.
#[derive(Debug, Clone)]
enum Phase {
    Probing(Box<PreviewLqr>),
    Tracking(Box<PreviewLqr>),
}

/// The self-identifying preview tracker (module docs).
#[derive(Debug, Clone)]
pub struct ProbingPreview {
    model: PhysicalParams,
    schedule: Schedule,
    sample_time: f64,
    horizon: f64,
    torque_limit: Option<f64>,
    probe: Probe,
    estimator: ViscousEstimator,
    phase: Phase,
    estimate: Option<f64>,
}

impl ProbingPreview {
    /// The tracker for the controller's model `model` and `schedule` over
    /// [0, `horizon`] s at `sample_time`, with the command limit `torque_limit`. The
    /// schedule must rest at its initial value until after the probe's decision.
    pub fn new(
        model: &PhysicalParams,
        schedule: Schedule,
        sample_time: f64,
        horizon: f64,
        torque_limit: Option<f64>,
    ) -> Result<Self, PreviewError> {
        let probe = Probe::default();
        let first_move = schedule.segments.first().map_or(f64::INFINITY, |s| s.start);
        if first_move <= probe.decision || horizon <= probe.decision {
            return Err(PreviewError::NotAtRest(probe.decision));
        }
        let probing = PreviewLqr::new(
            model,
            Friction::default(),
            &probe.schedule(schedule.initial),
            sample_time,
            probe.decision + 0.5,
            torque_limit,
            &PreviewTuning::heavy(),
        )?;
        Ok(Self {
            model: *model,
            estimator: ViscousEstimator::new(model.betas(), model.g, sample_time, &probe),
            schedule,
            sample_time,
            horizon,
            torque_limit,
            probe,
            phase: Phase::Probing(Box::new(probing)),
            estimate: None,
        })
    }

    /// b̂, once the probe has decided (N·m·s/rad).
    pub fn estimate(&self) -> Option<f64> {
        self.estimate
    }

    /// The tracker of the schedule for the estimate `b`.
    fn tracker(&self, b: f64) -> Result<PreviewLqr, PreviewError> {
        let s = (b / HEAVY_FROM).min(1.0).powi(2);
        let friction = Friction {
            viscous: [0.0, b],
            ..Friction::default()
        };
        PreviewLqr::new(
            &self.model,
            friction,
            &self.schedule,
            self.sample_time,
            self.horizon,
            self.torque_limit,
            &PreviewTuning::light().towards(&PreviewTuning::heavy(), s),
        )
    }

    /// Ends the probe: b̂ from the windows, and the schedule's tracker for it,
    /// which takes over from the probe's.
    fn decide(&mut self) -> Result<(), PreviewError> {
        let b = self
            .estimator
            .estimate()
            .unwrap_or(0.0)
            .clamp(0.0, LARGEST_ESTIMATE);
        let b = if b < NEGLIGIBLE { 0.0 } else { b };
        let mut tracker = self.tracker(b)?;
        if let Phase::Probing(probing) = &self.phase {
            tracker.take_over(probing);
        }
        self.estimate = Some(b);
        self.phase = Phase::Tracking(Box::new(tracker));
        Ok(())
    }
}

impl ControllerLink for ProbingPreview {
    fn exchange(&mut self, k: u64, t: f64, measurement: Measurement) -> Result<Sample, LinkError> {
        let probing = match &mut self.phase {
            Phase::Tracking(tracker) => return tracker.exchange(k, t, measurement),
            Phase::Probing(p) => p,
        };
        // The probe's reference rates, not estimated ones: they enter only terms
        // that are small near upright, and a rate estimate's noise would bias the
        // squares of the rates there.
        let probe = probing.reference();
        let x = probe.states[probe.index(k)];
        let mut sample = probing.exchange(k, t, measurement)?;
        self.estimator
            .update(t, measurement.theta1, measurement.theta2, [x[2], x[3]]);
        // The schedule's f*, not the probe's: the probe is tracking error.
        let reference = self.schedule.evaluate(t).derivatives[0];
        sample.flat_reference = reference;
        sample.tracking_error = sample.flat_output - reference;
        if t + 0.5 * self.sample_time >= self.probe.decision {
            self.decide()?;
        }
        Ok(sample)
    }
}
