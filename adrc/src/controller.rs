//! The sampled controller: flat output and tracking errors from the measured
//! angles, the control law (38), and the cascade observers (28), discretised as in
//! ERRATA.md.

use std::f64::consts::FRAC_PI_2;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::control::{ControlGains, ControlTuning};
use crate::discrete::ZohStep;
use crate::finite::all_finite;
use crate::interface::{MAX_ABS_ANGLE, OUTPUTS};
use crate::linearization::Linearization;
use crate::observer::{Eso, EsoTuning, Luenberger, LuenbergerTuning, MAX_ESO_ORDER};
use crate::params::PhysicalParams;
use crate::preview::replanning::{PreparedStep, ReplanningLaw, ReplanningState};
use crate::preview::{
    Estimate, PreviewError, PreviewState, ProbingPreview, ReplanningError, ReplanningTuning,
};
use crate::stability::{euler_transition, spectral_radius};
use crate::trajectory::{ReferencePoint, Schedule};
use crate::{ConfigError, ControllerError, StepError};

/// t_k = k · T_s: the one formula by which every part of the project turns a sample
/// index into a time, so that all paths to the controller see the same bits.
#[inline]
pub fn sample_instant(k: u64, sample_time: f64) -> f64 {
    k as f64 * sample_time
}

/// How the continuous observers (28) are turned into a sampled algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Discretisation {
    /// ERRATA.md's reading (the default): at t_k read θ1, θ2; compute τ_k from the
    /// current estimates; advance both observers by one explicit-Euler step of one
    /// sample period with the inputs of t_k and τ_k.
    #[default]
    ForwardEuler,
    /// Not the paper's: the exact discretisation of the linear observers (28) with
    /// their inputs (e_f0, e_f2, τ_k) held over the sample, x_{k+1} = e^{Ah} x_k + Ψ u_k.
    /// Offered for comparison; the torque law and its timing are the same.
    ZeroOrderHold,
}

/// Which controller the configuration builds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// The paper's cascade-ESO ADRC (the default), unchanged.
    #[default]
    Paper,
    /// Not the paper's: the stable inversion of the nonlinear model along the
    /// schedule, tracked by a time-varying LQR with an ESO-like estimator, after a
    /// probe that finds the joint-2 viscous friction ([`crate::preview`];
    /// docs/FRICTION.md). Positions only, the same sample time and torque limit.
    Preview,
    /// Not the paper's: the preview family for a joint-2 friction it is not told,
    /// viscous or Coulomb. A probe in the first rest tells the two apart and
    /// estimates the friction; then the preview's tracker for a viscous b̂, or for a
    /// Coulomb ĉ the plan of the schedule through stick and slip and a replan after
    /// every slip ([`crate::preview::replanning`]; docs/FRICTION.md). Positions
    /// only, the same sample time; it needs a torque limit, which it plans within.
    Replanning,
}

impl Variant {
    /// Whether the variant can take f* and f̈* from its caller
    /// ([`Controller::prepare_with_reference`]): the paper's can; the others invert
    /// their own schedule's future.
    pub fn takes_external_reference(self) -> bool {
        self == Self::Paper
    }

    /// The variant's name, as a `[controller] variant` value.
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Preview => "preview",
            Self::Replanning => "replanning",
        }
    }
}

/// Everything the controller is built from, except the reference schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// The controller's model of the Pendubot, used for Γ, the flat output and e_f2.
    pub model: PhysicalParams,
    /// Sample period (s) (the paper's 1 ms).
    pub sample_time: f64,
    /// Luenberger observer tuning (30).
    pub luenberger: LuenbergerTuning,
    /// ESO tuning (32)–(37).
    pub eso: EsoTuning,
    /// Control-law tuning (40).
    pub control: ControlTuning,
    /// Symmetric torque limit (N·m): |τ1| ≤ limit. `None`: no limit. The ESO is fed
    /// the limited torque (ERRATA.md).
    pub torque_limit: Option<f64>,
    /// Discretisation of the observers.
    pub discretisation: Discretisation,
    /// Which controller: the paper's (the default), the preview variant or the
    /// replanning variant.
    pub variant: Variant,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            model: PhysicalParams::default(),
            sample_time: 1e-3,
            luenberger: LuenbergerTuning::default(),
            eso: EsoTuning::default(),
            control: ControlTuning::default(),
            torque_limit: None,
            discretisation: Discretisation::ForwardEuler,
            variant: Variant::Paper,
        }
    }
}

pub use crate::interface::{Measurement, Sample};

/// The controller's dynamic state: all that changes from sample to sample. A copy
/// is cheap: for the replanning variant the plans in it are shared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerState {
    /// Index k of the next sample; t_k = k · sample_time.
    pub sample: u64,
    /// Luenberger state [ê_f0, ê_f1].
    pub luenberger: [f64; 2],
    /// ESO state [ê_f2, ê_f3, ẑ_1, …, ẑ_m, 0, …].
    pub eso: [f64; MAX_ESO_ORDER],
    /// The preview variant's estimate, probe integrals and b̂
    /// ([`PreviewState::INITIAL`] for the paper's controller).
    pub preview: PreviewState,
    /// The replanning variant's state (`None` for the others).
    pub replanning: Option<ReplanningState>,
}

impl ControllerState {
    /// Observers at rest, at sample 0: the experiment starts at rest on the
    /// reference, so all estimates start at zero.
    pub const INITIAL: Self = Self {
        sample: 0,
        luenberger: [0.0; 2],
        eso: [0.0; MAX_ESO_ORDER],
        preview: PreviewState::INITIAL,
        replanning: None,
    };
}

/// Sample k's signals, computed by [`Controller::prepare`] and not yet applied:
/// what [`Controller::commit`] advances the observers with.
#[derive(Debug, Clone, PartialEq)]
pub struct PendingSample {
    /// The signals of the sample (τ_k and the rest).
    pub sample: Sample,
    /// e_f2 of (26), the ESO's input.
    e_f2: f64,
    /// The sample index k it was computed at.
    index: u64,
    /// The preview variant: its corrected estimate x̄_k and the measured angles.
    corrected: Estimate,
    measurement: Measurement,
    /// The replanning variant: the sample decided.
    replanning: Option<PreparedStep>,
}

/// The flatness-based cascade-ESO ADRC of the paper.
#[derive(Debug, Clone)]
pub struct Controller {
    config: ControllerConfig,
    schedule: Schedule,
    linearization: Linearization,
    luenberger: Luenberger,
    eso: Eso,
    gains: ControlGains,
    /// (β2+β3)/β2 of (6), from c_f.
    flat_theta1: f64,
    /// gβ5/β2 of (12), from c_f A².
    flat_ddot: f64,
    /// The discretised observers (Luenberger, ESO) for [`Discretisation::ZeroOrderHold`].
    zoh: Option<Box<(ZohStep, ZohStep)>>,
    /// The preview variant's trackers, for [`Variant::Preview`].
    preview: Option<Box<ProbingPreview>>,
    /// The replanning variant's law, for [`Variant::Replanning`].
    replanning: Option<Arc<ReplanningLaw>>,
    state: ControllerState,
}

impl Controller {
    /// Builds the controller; every value of `config` and `schedule` is checked and
    /// an error names the first bad one.
    pub fn new(config: &ControllerConfig, schedule: Schedule) -> Result<Self, ControllerError> {
        Self::build(config, schedule, true)
    }

    /// Checks `config` and `schedule` as [`Self::new`] does, without building what
    /// only running needs: for the preview variant, its trackers (the inversion of
    /// the whole schedule, tens of milliseconds), and for the replanning variant
    /// its probe and inversion (a few hundred); their horizon and the schedule's
    /// first rest are checked. [`Self::new`] can still refuse a schedule that the
    /// preview or the replanning variant cannot invert.
    pub fn check(config: &ControllerConfig, schedule: &Schedule) -> Result<(), ControllerError> {
        Self::build(config, schedule.clone(), false).map(|_| ())
    }

    /// [`Self::new`], or with `trackers` false [`Self::check`]'s controller, which
    /// is only checked.
    fn build(config: &ControllerConfig, schedule: Schedule, trackers: bool) -> Result<Self, ControllerError> {
        // Every parameter in its declared range (adrc::interface), first.
        crate::interface::check(
            &crate::interface::PARAMETERS,
            &crate::interface::Setup {
                config: config.clone(),
                schedule: schedule.clone(),
            },
        )?;
        let ts = config.sample_time;
        // The table cannot tell Some(0) (refused) from None (no limit, written 0).
        if let Some(limit) = config.torque_limit {
            if limit.is_nan() || limit <= 0.0 {
                return Err(ConfigError::new("controller.torque_limit", "must be positive", limit).into());
            }
        }
        schedule.validate_sampled("trajectory", ts)?;
        let linearization = Linearization::new(&config.model)?;
        let luenberger = Luenberger::new(&config.luenberger, "controller.luenberger")?;
        let eso = Eso::new(&config.eso, 1.0 / linearization.gamma, "controller.eso")?;
        let gains = ControlGains::new(&config.control, "controller.control")?;
        let (la, lb) = luenberger.continuous();
        let (ea, eb) = eso.continuous();
        let (zoh, transitions) = match config.discretisation {
            Discretisation::ForwardEuler => (None, [euler_transition(&la, ts), euler_transition(&ea, ts)]),
            Discretisation::ZeroOrderHold => {
                let (Some(luenberger_step), Some(eso_step)) =
                    (ZohStep::new(&la, &lb, ts), ZohStep::new(&ea, &eb, ts))
                else {
                    return Err(ConfigError::new(
                        "controller.discretisation",
                        "zero_order_hold: the exact discretisation of these observers cannot be computed \
                         (their matrix exponential failed); choose other gains or forward Euler",
                        1.0,
                    )
                    .into());
                };
                let steps = (luenberger_step, eso_step);
                let transitions = [steps.0.transition(), steps.1.transition()];
                let finite = steps.0.is_finite() && steps.1.is_finite();
                (finite.then(|| Box::new(steps)), transitions)
            }
        };
        // The observers must be stable as the sampled algorithms they are: the
        // spectral radius of each one's transition matrix below 1.
        for (transition, key, what) in [
            (
                &transitions[0],
                "controller.luenberger.omega_o",
                "Luenberger observer",
            ),
            (&transitions[1], "controller.eso.T", "ESO"),
        ] {
            let radius = spectral_radius(transition).unwrap_or(f64::INFINITY);
            if radius.is_nan() || radius >= 1.0 {
                let value = if key.ends_with("omega_o") {
                    config.luenberger.omega_o
                } else {
                    config.eso.t
                };
                return Err(ConfigError::new(
                    key,
                    &format!(
                        "gives a {what} that is unstable when sampled at {ts} s (spectral radius {radius:.6} >= 1): \
                         choose slower observer gains or a shorter sample_time"
                    ),
                    value,
                )
                .into());
            }
        }
        let replanning = match config.variant {
            Variant::Replanning => {
                let limit = config.torque_limit.ok_or_else(|| {
                    ConfigError::new(
                        "controller.torque_limit",
                        "the replanning variant plans within the torque limit: set one (the suite's is 5.5 N·m)",
                        0.0,
                    )
                })?;
                if trackers {
                    let law = ReplanningLaw::new(
                        &config.model,
                        schedule.clone(),
                        ts,
                        limit,
                        ReplanningTuning::default(),
                    )
                    .map_err(|e| replanning_error(e, &schedule))?;
                    Some(Arc::new(law))
                } else {
                    ReplanningLaw::check(&schedule, ts).map_err(|e| preview_error(e, &schedule))?;
                    None
                }
            }
            Variant::Paper | Variant::Preview => None,
        };
        let preview = match (config.variant, trackers) {
            (Variant::Paper | Variant::Replanning, _) => None,
            (Variant::Preview, true) => Some(Box::new(
                ProbingPreview::new(&config.model, schedule.clone(), ts, config.torque_limit)
                    .map_err(|e| preview_error(e, &schedule))?,
            )),
            (Variant::Preview, false) => {
                ProbingPreview::check(&schedule, ts).map_err(|e| preview_error(e, &schedule))?;
                None
            }
        };
        let state = initial_state(replanning.is_some());
        Ok(Self {
            zoh,
            preview,
            replanning,
            flat_theta1: linearization.flat_theta1_coefficient(),
            flat_ddot: linearization.flat_ddot_coefficient(),
            config: config.clone(),
            schedule,
            linearization,
            luenberger,
            eso,
            gains,
            state,
        })
    }

    /// The configuration the controller was built from.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The reference schedule.
    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    /// The tangent linearisation of the controller's model.
    pub fn linearization(&self) -> &Linearization {
        &self.linearization
    }

    /// The Luenberger observer's gains.
    pub fn luenberger(&self) -> &Luenberger {
        &self.luenberger
    }

    /// The ESO's gains.
    pub fn eso(&self) -> &Eso {
        &self.eso
    }

    /// The control gains κ.
    pub fn gains(&self) -> &ControlGains {
        &self.gains
    }

    /// The dynamic state.
    pub fn state(&self) -> &ControllerState {
        &self.state
    }

    /// Replaces the dynamic state (e.g. one taken earlier with [`Self::state`]).
    /// Fails, changing nothing, if a value is not finite or the ESO entries beyond
    /// its order are not zero (a state of a differently configured controller).
    /// For the preview variant the state's b̂ must be the probe's, and past the
    /// takeover its tracker is built here if it is not (once per b̂). For the
    /// replanning variant its state must be there, and what it derives from its
    /// friction estimate and its plans is built here if it is not
    /// ([`ReplanningLaw::accept`]: for a Coulomb friction the schedule's plan, about
    /// a second); a state taken from this controller has it all.
    pub fn set_state(&mut self, mut state: ControllerState) -> Result<(), StepError> {
        let finite = state.luenberger.iter().chain(&state.eso).all(|v| v.is_finite());
        let tail_clear = state.eso[self.eso.order()..].iter().all(|v| *v == 0.0);
        if !(finite && tail_clear) {
            return Err(StepError::InvalidState);
        }
        match (&self.replanning, state.replanning.take()) {
            (Some(law), Some(r)) => state.replanning = Some(law.accept(state.sample, r)?),
            (None, None) => {}
            _ => return Err(StepError::InvalidState),
        }
        match self.preview.as_mut() {
            Some(preview) => preview.accept(state.sample, &state.preview)?,
            None if state.preview != PreviewState::INITIAL => return Err(StepError::InvalidState),
            None => {}
        }
        self.state = state;
        Ok(())
    }

    /// The preview variant's machinery, for [`Variant::Preview`].
    pub fn preview(&self) -> Option<&ProbingPreview> {
        self.preview.as_deref()
    }

    /// The replanning variant's law, for [`Variant::Replanning`].
    pub fn replanning(&self) -> Option<&ReplanningLaw> {
        self.replanning.as_deref()
    }

    /// Back to sample 0 with the observers at rest.
    pub fn reset(&mut self) {
        self.state = initial_state(self.replanning.is_some());
    }

    /// Index k of the next sample.
    pub fn sample_index(&self) -> u64 {
        self.state.sample
    }

    /// t_k = k · sample_time of the next sample (s).
    #[inline]
    pub fn time(&self) -> f64 {
        self.sample_time_of(self.state.sample)
    }

    /// t_k = k · sample_time: the one place where a sample index becomes a time, so
    /// that every way of reaching the controller uses the same bits.
    #[inline]
    pub fn sample_time_of(&self, k: u64) -> f64 {
        sample_instant(k, self.config.sample_time)
    }

    /// The scheduled reference at the next sample.
    #[inline]
    pub fn scheduled_reference(&self) -> ReferencePoint {
        self.schedule.evaluate(self.time())
    }

    /// τ_k and the signals of this sample from the current estimates, without
    /// advancing anything (the FMU's output before fmi2DoStep).
    pub fn evaluate(&self, m: Measurement) -> Result<Sample, StepError> {
        Ok(self.prepare(m)?.sample)
    }

    /// As [`Self::evaluate`], with f*(t_k) and f̈*(t_k) given by the caller.
    pub fn evaluate_with_reference(
        &self,
        m: Measurement,
        f_ref: f64,
        f_ref_ddot: f64,
    ) -> Result<Sample, StepError> {
        Ok(self.prepare_with_reference(m, f_ref, f_ref_ddot)?.sample)
    }

    /// One sample with the scheduled reference: τ_k from the current estimates,
    /// then both observers advanced with τ_k. On error nothing changes.
    pub fn step(&mut self, m: Measurement) -> Result<Sample, StepError> {
        let pending = self.prepare(m)?;
        self.commit(&pending)
    }

    /// As [`Self::step`], with f*(t_k) and f̈*(t_k) given by the caller (an external
    /// reference).
    pub fn step_with_reference(
        &mut self,
        m: Measurement,
        f_ref: f64,
        f_ref_ddot: f64,
    ) -> Result<Sample, StepError> {
        let pending = self.prepare_with_reference(m, f_ref, f_ref_ddot)?;
        self.commit(&pending)
    }

    /// The first half of [`Self::step`]: sample k's signals from the current
    /// estimates, nothing advanced. [`Self::commit`] then advances the observers
    /// exactly as `step` would have, so a caller that needs τ_k before it decides
    /// to advance (the FMU's fmi2GetReal, then fmi2DoStep) computes it once.
    #[inline]
    pub fn prepare(&self, m: Measurement) -> Result<PendingSample, StepError> {
        if let Some(preview) = &self.preview {
            return self.prepare_preview(preview, m);
        }
        if let Some(law) = &self.replanning {
            return self.prepare_replanning(law, m);
        }
        let r = self.scheduled_reference();
        self.prepare_with_reference(m, r.value(), r.second_derivative())
    }

    /// [`Self::prepare`] for the preview variant: the same checks of the inputs
    /// and the outputs as the paper's controller.
    fn prepare_preview(&self, preview: &ProbingPreview, m: Measurement) -> Result<PendingSample, StepError> {
        plausible(m)?;
        let (sample, corrected) = preview.prepare(self.state.sample, &self.state.preview, m)?;
        check_outputs(&sample)?;
        Ok(PendingSample {
            sample,
            e_f2: 0.0,
            index: self.state.sample,
            corrected,
            measurement: m,
            replanning: None,
        })
    }

    /// [`Self::prepare`] for the replanning variant: the same checks of the
    /// inputs and the outputs as the paper's controller.
    fn prepare_replanning(&self, law: &ReplanningLaw, m: Measurement) -> Result<PendingSample, StepError> {
        plausible(m)?;
        let state = self.state.replanning.as_ref().ok_or(StepError::InvalidState)?;
        let (sample, prepared) = law.prepare(self.state.sample, state, m)?;
        check_outputs(&sample)?;
        Ok(PendingSample {
            sample,
            e_f2: 0.0,
            index: self.state.sample,
            corrected: [0.0; 5],
            measurement: m,
            replanning: Some(prepared),
        })
    }

    /// As [`Self::prepare`], with f*(t_k) and f̈*(t_k) given by the caller.
    #[inline]
    pub fn prepare_with_reference(
        &self,
        m: Measurement,
        f_ref: f64,
        f_ref_ddot: f64,
    ) -> Result<PendingSample, StepError> {
        if !self.config.variant.takes_external_reference() {
            return Err(StepError::ExternalReference);
        }
        let (sample, e_f2) = self.compute(m, f_ref, f_ref_ddot)?;
        Ok(PendingSample {
            sample,
            e_f2,
            index: self.state.sample,
            corrected: [0.0; 5],
            measurement: m,
            replanning: None,
        })
    }

    /// The second half of [`Self::step`]: both observers advanced with the
    /// prepared sample's τ_k. Refused, changing nothing, if the controller is no
    /// longer at the sample it was prepared at.
    #[inline]
    pub fn commit(&mut self, pending: &PendingSample) -> Result<Sample, StepError> {
        // τ_k was checked finite when it was computed.
        self.advance(pending, pending.sample.tau1)
    }

    /// As [`Self::commit`], but the ESO is advanced with `applied_tau1`, the
    /// torque that really drove the plant over the sample (a rig's fallback when
    /// τ_k came too late), instead of the prepared τ_k. With `applied_tau1` = τ_k
    /// it is `commit`, to the bit. Refused, changing nothing, if it is not finite.
    #[inline]
    pub fn commit_with_torque(
        &mut self,
        pending: &PendingSample,
        applied_tau1: f64,
    ) -> Result<Sample, StepError> {
        if !applied_tau1.is_finite() {
            return Err(StepError::NonFiniteAppliedTorque { value: applied_tau1 });
        }
        self.advance(pending, applied_tau1)
    }

    /// Both observers advanced from the prepared sample with the finite torque
    /// `tau1`, if the controller is still at that sample and the new state is
    /// finite; otherwise nothing changes.
    #[inline]
    fn advance(&mut self, pending: &PendingSample, tau1: f64) -> Result<Sample, StepError> {
        if pending.index != self.state.sample {
            return Err(StepError::StaleSample {
                prepared: pending.index,
                current: self.state.sample,
            });
        }
        if let Some(preview) = self.preview.as_mut() {
            preview.commit(
                self.state.sample,
                &mut self.state.preview,
                &pending.corrected,
                pending.measurement,
                tau1,
            )?;
            self.state.sample += 1;
            return Ok(pending.sample);
        }
        if let Some(law) = &self.replanning {
            let prepared = pending.replanning.clone().ok_or(StepError::InvalidState)?;
            self.state.replanning = Some(law.commit(self.state.sample, prepared, tau1)?);
            self.state.sample += 1;
            return Ok(pending.sample);
        }
        let (sample, e_f2) = (pending.sample, pending.e_f2);
        let h = self.config.sample_time;
        // The new state is computed beside the old one and taken only if it is
        // finite, so that no sample, however hostile its inputs, poisons the
        // ones after it.
        let (luenberger, eso) = match &self.zoh {
            None => (
                self.luenberger
                    .advanced(&self.state.luenberger, sample.tracking_error, e_f2, h),
                self.eso.advanced(&self.state.eso, e_f2, tau1, h),
            ),
            Some(zoh) => {
                let (mut luenberger, mut eso) = (self.state.luenberger, self.state.eso);
                zoh.0.advance(&mut luenberger, [sample.tracking_error, e_f2]);
                zoh.1.advance(&mut eso, [e_f2, tau1]);
                (luenberger, eso)
            }
        };
        if !(all_finite(&luenberger) && all_finite(&eso)) {
            return Err(StepError::NonFiniteState);
        }
        self.state.luenberger = luenberger;
        self.state.eso = eso;
        self.state.sample += 1;
        Ok(sample)
    }

    /// The sample's signals and e_f2.
    fn compute(&self, m: Measurement, f_ref: f64, f_ref_ddot: f64) -> Result<(Sample, f64), StepError> {
        // One branch for the common case; the slow path says what is wrong.
        let plausible = m.theta1.abs() <= MAX_ABS_ANGLE && m.theta2.abs() <= MAX_ABS_ANGLE;
        if !(plausible && all_finite(&[f_ref, f_ref_ddot])) {
            return Err(input_error(m, f_ref, f_ref_ddot));
        }
        // Incremental angles about the upright equilibrium (Section II-B).
        let d1 = m.theta1 - FRAC_PI_2;
        let d2 = m.theta2;
        // (6)/(10): f_δ; (21): e_f0; (26)/(12): e_f2 from positions only.
        let flat_output = self.flat_theta1 * d1 + d2;
        let e_f0 = flat_output - f_ref;
        let e_f2 = self.flat_ddot * (d1 + d2) - f_ref_ddot;

        let [_, e1_hat] = self.state.luenberger;
        let (e3_hat, z1_hat) = (self.state.eso[1], self.state.eso[2]);
        let demanded = self
            .gains
            .torque(self.linearization.gamma, e_f0, e1_hat, e_f2, e3_hat, z1_hat);
        let tau1 = match self.config.torque_limit {
            Some(limit) => demanded.clamp(-limit, limit),
            None => demanded,
        };
        if !tau1.is_finite() {
            return Err(StepError::NonFiniteTorque);
        }
        let sample = Sample {
            tau1,
            flat_output,
            flat_reference: f_ref,
            tracking_error: e_f0,
            disturbance_estimate: z1_hat,
        };
        check_outputs(&sample)?;
        if !e_f2.is_finite() {
            return Err(StepError::NonFiniteState);
        }
        Ok((sample, e_f2))
    }
}

/// The state at sample 0 with the observers at rest, with the replanning
/// variant's part if `replanning`.
fn initial_state(replanning: bool) -> ControllerState {
    ControllerState {
        replanning: replanning.then(ReplanningState::initial),
        ..ControllerState::INITIAL
    }
}

/// The preview family's check of the measured angles, as the paper's controller's
/// (finite, and within [`MAX_ABS_ANGLE`]).
fn plausible(m: Measurement) -> Result<(), StepError> {
    if m.theta1.abs() <= MAX_ABS_ANGLE && m.theta2.abs() <= MAX_ABS_ANGLE {
        Ok(())
    } else {
        Err(input_error(m, 0.0, 0.0))
    }
}

/// No non-finite number leaves as a valid output.
fn check_outputs(sample: &Sample) -> Result<(), StepError> {
    let signals = sample.to_array();
    if !all_finite(&signals) {
        let name = OUTPUTS
            .iter()
            .zip(signals)
            .find_map(|(signal, v)| (!v.is_finite()).then_some(signal.name))
            .expect("a signal is not finite");
        return Err(StepError::NonFiniteOutput { name });
    }
    Ok(())
}

/// Why the preview variant cannot be built for this configuration, as the key of
/// what to change.
fn preview_error(e: PreviewError, schedule: &Schedule) -> ConfigError {
    match e {
        PreviewError::NotAtRest(t) => ConfigError::new(
            "trajectory.segments[0].start",
            &format!(
                "the preview variant probes the first rest: the first move must start at {t} s or later"
            ),
            schedule.segments.first().map_or(f64::NAN, |s| s.start),
        ),
        other => ConfigError::new(
            "controller.variant",
            &format!("preview: {other}"),
            crate::interface::variant_index(Variant::Preview) as f64,
        ),
    }
}

/// Why the replanning variant cannot be built for this configuration, as the key
/// of what to change.
fn replanning_error(e: ReplanningError, schedule: &Schedule) -> ConfigError {
    match e {
        ReplanningError::Preview(e) => preview_error(e, schedule),
        other => ConfigError::new(
            "controller.variant",
            &format!("replanning: {other}"),
            crate::interface::variant_index(Variant::Replanning) as f64,
        ),
    }
}

/// What is wrong with the inputs of a sample that [`Controller::compute`] refused
/// (the first of: a non-finite or implausible angle, a non-finite reference).
#[cold]
fn input_error(m: Measurement, f_ref: f64, f_ref_ddot: f64) -> StepError {
    for (name, value) in [("theta1", m.theta1), ("theta2", m.theta2)] {
        if !value.is_finite() {
            return StepError::NonFiniteMeasurement { name, value };
        }
        if value.abs() > MAX_ABS_ANGLE {
            return StepError::ImplausibleMeasurement { name, value };
        }
    }
    let (name, value) = [("flat_reference", f_ref), ("flat_reference_ddot", f_ref_ddot)]
        .into_iter()
        .find(|(_, v)| !v.is_finite())
        .expect("an input is wrong");
    StepError::NonFiniteReference { name, value }
}
