//! The preview's probe of the flat output ([`Probe`]) tracked on a guess of joint
//! 2 (docs/FRICTION.md, "Which side to guess"): the first phase of the
//! replanning controller ([`super::replanning`]), and of the examples
//! `probe_regimes` and `plan_recovery`.
//!
//! - guessing a free joint (`c_guess` = 0): the preview variant's own probe tracker,
//!   the frictionless inversion of the probe with `PreviewTuning::heavy`;
//! - guessing a stuck joint (`c_guess` > 0): the plan through stick and slip of the
//!   probe for the Coulomb friction `c_guess`, tracked along it with
//!   `PreviewTuning::stuck`;
//! - with `slide` > 0, guessing stuck first and handing over to the free guess's law
//!   once the estimated δθ̇2 (the deviation of θ̇2 from the stuck plan's) exceeds
//!   `slide` rad/s: the first sample past it is the free law's.

use crate::model::{Friction, Pendubot, State};
use crate::preview::{
    stable_inversion, PlanError, Planner, PreviewError, PreviewLqr, PreviewTuning, Probe, TrackerSpec,
    Tracking,
};
use crate::{Linearization, Measurement, PhysicalParams, Sample, StepError};

/// Why a [`GuessedProbe`] cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum GuessError {
    /// The probe's inversion or one of its trackers.
    #[error(transparent)]
    Preview(#[from] PreviewError),
    /// The plan of the probe through stick and slip, for a stuck guess.
    #[error("the plan of the probe: {0}")]
    Plan(#[from] PlanError),
    /// The controller's model has no flat output.
    #[error(transparent)]
    Model(#[from] crate::ModelError),
}

/// The probe tracked on a guess of joint 2, sample by sample (module docs).
#[derive(Debug, Clone)]
pub struct GuessedProbe {
    /// The free guess's law, which the stuck guess hands over to.
    free: PreviewLqr,
    /// The law tracking now, its estimate and its next sample.
    tracking: Tracking,
    /// The δθ̇2 beyond which the stuck guess hands over (rad/s; 0: never).
    slide: f64,
    /// The sample at which the stuck guess handed over, if it did.
    handed: Option<u64>,
}

impl GuessedProbe {
    /// The probe of `params` from the upright rest, over its decision plus 0.5 s
    /// (past the takeover), guessing `c_guess` (module docs), with Coulomb smoothing rate
    /// `coulomb_velocity`, sample time `ts` and torque limit `limit`.
    pub fn new(
        params: &PhysicalParams,
        c_guess: f64,
        slide: f64,
        coulomb_velocity: f64,
        ts: f64,
        limit: f64,
    ) -> Result<Self, GuessError> {
        let probe = Probe::default();
        let schedule = probe.schedule(0.0);
        let horizon = probe.decision + 0.5;
        let smooth = Friction {
            coulomb_velocity,
            ..Friction::default()
        };
        let inversion = stable_inversion(params, smooth, &schedule, ts, horizon)?;
        let free = PreviewLqr::new(&TrackerSpec {
            model: params,
            friction: Friction::default(),
            schedule: &schedule,
            sample_time: ts,
            horizon,
            torque_limit: Some(limit),
            tuning: &PreviewTuning::heavy(),
        })?;
        let tracker = if c_guess > 0.0 {
            let guessed = Friction {
                coulomb: [0.0, c_guess],
                ..smooth
            };
            let c_f1 = Linearization::new(params)?.flat_theta1_coefficient();
            let told = Pendubot::new(params, guessed);
            let plan = Planner::new(&told, c_f1, ts, Some(limit)).plan(&inversion)?;
            let spec = TrackerSpec {
                model: params,
                friction: guessed,
                schedule: &schedule,
                sample_time: ts,
                horizon,
                torque_limit: Some(limit),
                tuning: &PreviewTuning::stuck(),
            };
            PreviewLqr::along(&spec, plan)?
        } else {
            free.clone()
        };
        Ok(Self {
            free,
            tracking: Tracking::new(tracker),
            slide,
            handed: None,
        })
    }

    /// The sample at which the stuck guess handed over to the free guess's law,
    /// if it has.
    pub fn handed(&self) -> Option<u64> {
        self.handed
    }

    /// The tracked law's reference state at the next sample.
    fn reference_state(&self) -> State {
        let r = self.tracking.tracker.reference();
        r.states[r.index(self.tracking.sample)]
    }

    /// The reference's rates [θ̇1, θ̇2] at the next sample, as the preview feeds its
    /// viscous estimator.
    pub fn reference_rates(&self) -> [f64; 2] {
        let x = self.reference_state();
        [x[2], x[3]]
    }

    /// The next sample from the measured angles, handing over first if due.
    pub fn step(&mut self, m: Measurement) -> Result<Sample, StepError> {
        let k = self.tracking.sample;
        if self.slide > 0.0 && self.handed.is_none() && self.tracking.estimate[3].abs() > self.slide {
            let estimate = self
                .free
                .translate(k, &self.tracking.estimate, &self.tracking.tracker);
            self.tracking = Tracking {
                tracker: self.free.clone(),
                estimate,
                sample: k,
            };
            self.handed = Some(k);
        }
        self.tracking.step(m)
    }

    /// The estimate of the next sample, absolute: [θ1, θ2, θ̇1, θ̇2, d1].
    pub fn absolute_estimate(&self) -> [f64; 5] {
        let x = self.reference_state();
        let e = self.tracking.estimate;
        [x[0] + e[0], x[1] + e[1], x[2] + e[2], x[3] + e[3], e[4]]
    }
}
