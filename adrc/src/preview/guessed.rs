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

use serde::{Deserialize, Serialize};

use crate::finite::finite_measurement;
use crate::model::{Friction, Pendubot, State};
use crate::preview::{
    stable_inversion, Estimate, PlanError, Planner, PreviewError, PreviewLqr, PreviewTuning, Probe,
    TrackerSpec,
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

/// The probe tracked on a guess of joint 2, sample by sample (module docs). It
/// runs on a [`ProbeState`] of its own ([`Self::step`]), or on one the caller keeps
/// ([`Self::prepare`] and [`Self::advance`]: the replanning controller's).
#[derive(Debug, Clone)]
pub struct GuessedProbe {
    /// The free guess's law, which the stuck guess hands over to.
    free: PreviewLqr,
    /// The guessed law (the free one's copy when the guess is free).
    guessed: PreviewLqr,
    /// The δθ̇2 beyond which the stuck guess hands over (rad/s; 0: never).
    slide: f64,
    /// The state of [`Self::step`] and its next sample.
    state: ProbeState,
    sample: u64,
}

/// What changes from sample to sample in a [`GuessedProbe`]: the tracked law's
/// estimate, and whether the stuck guess has handed over.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProbeState {
    /// x̂ of the next sample, a deviation from the tracked law's reference.
    pub estimate: Estimate,
    /// The sample at which the stuck guess handed over to the free guess's law,
    /// if it has.
    pub handed: Option<u64>,
}

impl ProbeState {
    /// At rest on the reference, on the guessed law.
    pub const INITIAL: Self = Self {
        estimate: [0.0; 5],
        handed: None,
    };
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
        let guessed = if c_guess > 0.0 {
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
            guessed,
            slide,
            state: ProbeState::INITIAL,
            sample: 0,
        })
    }

    /// The sample at which the stuck guess handed over to the free guess's law,
    /// if it has.
    pub fn handed(&self) -> Option<u64> {
        self.state.handed
    }

    /// The law that `state` tracks.
    fn law(&self, state: &ProbeState) -> &PreviewLqr {
        if state.handed.is_some() {
            &self.free
        } else {
            &self.guessed
        }
    }

    /// The law's reference state at sample `k` for `state`.
    fn reference_state(&self, k: u64, state: &ProbeState) -> State {
        let r = self.law(state).reference();
        r.states[r.index(k)]
    }

    /// The reference's rates [θ̇1, θ̇2] at the next sample, as the preview feeds its
    /// viscous estimator.
    pub fn reference_rates(&self) -> [f64; 2] {
        let x = self.reference_state(self.sample, &self.state);
        [x[2], x[3]]
    }

    /// The next sample from the measured angles, handing over first if due.
    pub fn step(&mut self, m: Measurement) -> Result<Sample, StepError> {
        finite_measurement(&m)?;
        let k = self.sample;
        let (sample, mut state, x_bar) = self.prepare(k, &self.state, m)?;
        self.advance(k, &mut state, &x_bar, sample.tau1);
        self.state = state;
        self.sample += 1;
        Ok(sample)
    }

    /// Sample `k`'s torque and signals for `state` from the measured angles, not
    /// advanced: the state after the handover (if it is due), and the corrected
    /// estimate x̄_k that [`Self::advance`] takes.
    pub fn prepare(
        &self,
        k: u64,
        state: &ProbeState,
        m: Measurement,
    ) -> Result<(Sample, ProbeState, Estimate), StepError> {
        let mut state = *state;
        if self.slide > 0.0 && state.handed.is_none() && state.estimate[3].abs() > self.slide {
            state = ProbeState {
                estimate: self.free.translate(k, &state.estimate, &self.guessed),
                handed: Some(k),
            };
        }
        let (sample, x_bar) = self.law(&state).prepare(k, &state.estimate, m)?;
        Ok((sample, state, x_bar))
    }

    /// `state` advanced from sample `k`'s corrected estimate `x_bar` with the
    /// torque `tau1` that drove the plant.
    pub fn advance(&self, k: u64, state: &mut ProbeState, x_bar: &Estimate, tau1: f64) {
        state.estimate = self.law(state).advance(k, x_bar, tau1);
    }

    /// The estimate of the next sample, absolute: [θ1, θ2, θ̇1, θ̇2, d1].
    pub fn absolute_estimate(&self) -> [f64; 5] {
        self.absolute_estimate_of(self.sample, &self.state)
    }

    /// `state`'s estimate of sample `k`, absolute: [θ1, θ2, θ̇1, θ̇2, d1].
    pub fn absolute_estimate_of(&self, k: u64, state: &ProbeState) -> [f64; 5] {
        let x = self.reference_state(k, state);
        let e = state.estimate;
        [x[0] + e[0], x[1] + e[1], x[2] + e[2], x[3] + e[3], e[4]]
    }
}
