//! The paper's experiment (Section V, ERRATA.md): the bundled plant drives a
//! controller in lockstep, one sample at a time.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use adrc::{
    sample_instant, ConfigError, Controller, ControllerConfig, ControllerError, Measurement, Sample, Schedule,
};

use plant::disturbance::{self, paper_pulses, GaussianPulse, Pulse};
use plant::sensor::{SensorConfig, Sensors};
use plant::{Plant, PlantConfig};

use crate::trace::{Metrics, RealtimeStats, Trace, TraceRow};

/// The paper's disturbance onset (s); `max_abs_tracking_error_before_disturbance`
/// uses it when the experiment has no pulses.
pub const PAPER_DISTURBANCE_ONSET: f64 = 22.0;

/// Length and disturbances of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Simulated time (s).
    pub duration: f64,
    /// Torque pulses on joint 2.
    pub disturbances: Vec<Pulse>,
    /// Gaussian torque pulses on joint 1 or 2 (`[[experiment.gaussian_pulses]]`:
    /// joint, center, sigma, amplitude), on top of `disturbances`; none by default.
    /// A joint-1 pulse adds to the applied torque after the actuator limit.
    pub gaussian_pulses: Vec<GaussianPulse>,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            duration: 50.0,
            disturbances: paper_pulses(),
            gaussian_pulses: Vec::new(),
        }
    }
}

/// Everything an experiment is made of: the `--config` TOML file has these tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ExperimentConfig {
    /// `[plant]`: the bundled Pendubot.
    pub plant: PlantConfig,
    /// `[sensor]`: encoders and noise.
    pub sensor: SensorConfig,
    /// `[controller]`: the ADRC.
    pub controller: ControllerConfig,
    /// `[trajectory]`: the reference schedule; absent, the paper's schedule for the
    /// controller's model.
    pub trajectory: Option<Schedule>,
    /// `[experiment]`: duration and disturbances.
    pub experiment: RunConfig,
    /// `[robustness]`: which controller of `pendubot robustness` a run is of, and
    /// the case it is; absent (the default) for every other run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robustness: Option<RobustnessCase>,
}

/// The `[robustness]` table: a run of `pendubot robustness` written as a
/// `--config` file. `pendubot run --config` runs `controller` (`adrc`,
/// `adrc-zoh`: the ADRC of `[controller]`; `lqr`: the flatness-LQR baseline);
/// the other keys say which case of the suite it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustnessCase {
    /// The controller's name in the suite.
    pub controller: String,
    /// The family (model, noise, torque_noise, torque_response, delay, perturbation).
    #[serde(default)]
    pub family: String,
    /// The parameter varied.
    #[serde(default)]
    pub parameter: String,
    /// Its value.
    #[serde(default)]
    pub value: f64,
    /// The seed of the run's randomness.
    #[serde(default)]
    pub seed: u64,
}

impl ExperimentConfig {
    /// The reference schedule in force.
    pub fn schedule(&self) -> Schedule {
        self.trajectory
            .clone()
            .unwrap_or_else(|| Schedule::paper(&self.controller.model.betas()))
    }

    /// Number of samples: duration / sample time, rounded.
    pub fn steps(&self) -> u64 {
        (self.experiment.duration / self.controller.sample_time).round() as u64
    }

    /// Onset of the first disturbance (or the paper's 22 s when there is none).
    pub fn disturbance_onset(&self) -> f64 {
        self.experiment
            .disturbances
            .iter()
            .map(|p| p.start)
            .fold(None, |m: Option<f64>, s| Some(m.map_or(s, |m| m.min(s))))
            .unwrap_or(PAPER_DISTURBANCE_ONSET)
    }

    /// Checks everything (the controller's part by `adrc::Controller::check`, which
    /// builds no tracker of the preview variant); the error names the first bad key.
    pub fn validate(&self) -> Result<(), ControllerError> {
        self.plant.validate("plant")?;
        self.sensor.validate("sensor")?;
        let d = self.experiment.duration;
        if !(d.is_finite() && d > 0.0) {
            return Err(ConfigError::new("experiment.duration", "must be positive and finite", d).into());
        }
        disturbance::validate(&self.experiment.disturbances, "experiment.disturbances")?;
        disturbance::validate_gaussian(&self.experiment.gaussian_pulses, "experiment.gaussian_pulses")?;
        Controller::check(&self.controller, &self.schedule())?;
        Ok(())
    }

    /// The disturbance torques on [joint 1, joint 2] over the sample at `t`: the
    /// pulses of `[[experiment.disturbances]]` on joint 2 and the Gaussian pulses
    /// on both.
    pub(crate) fn pushes_at(&self, t: f64) -> [f64; 2] {
        let mut push = [0.0, disturbance::torque_at(&self.experiment.disturbances, t)];
        let gaussian = &self.experiment.gaussian_pulses;
        if !gaussian.is_empty() {
            let g = disturbance::gaussian_torque_at(gaussian, t);
            push = [g[0], push[1] + g[1]];
        }
        push
    }

    /// The in-process controller of this configuration.
    pub fn controller(&self) -> Result<Controller, ControllerError> {
        Controller::new(&self.controller, self.schedule())
    }
}

/// An error of the controller link: the plant cannot go on.
pub type LinkError = Box<dyn std::error::Error + Send + Sync>;

/// How the plant reaches a controller, in lockstep: the plant sends the
/// measurement of sample k and waits for the answer of sample k.
pub trait ControllerLink {
    /// Exchanges sample `k` at time `t` (= k · sample time).
    fn exchange(&mut self, k: u64, t: f64, measurement: Measurement) -> Result<Sample, LinkError>;

    /// What the link reports on itself after a run, as `(name, value)` lines for
    /// the summary (round-trip statistics, the FMU loaded, ...); none by default.
    fn report(&self) -> Vec<(String, String)> {
        Vec::new()
    }

    /// What a paced link (`--realtime`) measured of its deadlines and round
    /// trips, for metrics.json; none by default.
    fn realtime_stats(&self) -> Option<RealtimeStats> {
        None
    }
}

/// The error of a link asked for sample `k` while `who` is at sample `at`, or
/// nothing when `k` is the sample it is at: every link serves the samples in
/// order.
pub fn check_sequence(k: u64, at: u64, who: &str) -> Result<(), LinkError> {
    if k == at {
        Ok(())
    } else {
        Err(format!("sample {k} out of sequence: {who} is at {at}").into())
    }
}

/// The controller in this process.
#[derive(Debug, Clone)]
pub struct InProcess(pub Controller);

impl ControllerLink for InProcess {
    fn exchange(&mut self, k: u64, _t: f64, measurement: Measurement) -> Result<Sample, LinkError> {
        check_sequence(k, self.0.sample_index(), "the controller")?;
        Ok(self.0.step(measurement)?)
    }

    /// The replanning variant's friction path, estimates and replans; nothing
    /// for the others.
    fn report(&self) -> Vec<(String, String)> {
        self.0
            .state()
            .replanning
            .as_ref()
            .map_or_else(Vec::new, |r| r.report())
    }
}

/// One preview tracker on its own, told the friction it tracks with
/// (`adrc::preview::Tracking`; `pendubot friction-analysis` runs it).
impl ControllerLink for adrc::preview::Tracking {
    fn exchange(&mut self, k: u64, _t: f64, measurement: Measurement) -> Result<Sample, LinkError> {
        check_sequence(k, self.sample, "the preview tracker")?;
        Ok(self.step(measurement)?)
    }
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ControllerError),
    /// The controller link failed at sample `k`.
    #[error("controller link failed at sample {k} (t = {t} s): {source}")]
    Link {
        /// The sample.
        k: u64,
        /// Its time.
        t: f64,
        /// The link's error.
        source: LinkError,
    },
    /// The plant's state became non-finite.
    #[error("the plant's state is not finite at sample {k}")]
    NonFinitePlant {
        /// The sample.
        k: u64,
    },
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// One row per sample.
    pub trace: Trace,
    /// The summary.
    pub metrics: Metrics,
}

/// What the loop shows an observer of [`run_observed`] at each sample, after the
/// plant has advanced.
#[derive(Debug, Clone, Copy)]
pub struct StepView<'a> {
    /// The sample index k.
    pub k: u64,
    /// t_k (s).
    pub t: f64,
    /// The plant's true state at t_k, before the step.
    pub state: &'a plant::State,
    /// The plant's true state at t_{k+1}, after the step.
    pub next_state: &'a plant::State,
    /// What the controller received.
    pub measurement: Measurement,
    /// What the controller answered (its commanded τ1 and signals).
    pub sample: Sample,
    /// The torque the actuator applied over the step (after noise, response and
    /// limit; without the joint-1 disturbance).
    pub applied_tau1: f64,
}

/// The checked configuration's plant, at its initial state, and its sensors: what
/// every loop over the experiment starts from.
pub(crate) fn start(config: &ExperimentConfig) -> Result<(Plant, Sensors), ControllerError> {
    config.validate()?;
    let plant = Plant::new(config.plant)?;
    let sensors = Sensors::new(config.sensor, plant.angles());
    Ok((plant, sensors))
}

/// Runs the experiment with `link` as the controller, showing every sample to
/// `observe` (which returns `false` to stop the run early) and keeping no trace.
/// Returns the number of samples run. [`run`] is this loop with a trace.
pub fn run_observed(
    config: &ExperimentConfig,
    link: &mut dyn ControllerLink,
    observe: &mut dyn FnMut(&StepView<'_>) -> bool,
) -> Result<u64, RunError> {
    let (mut plant, mut sensors) = start(config)?;
    let ts = config.controller.sample_time;
    let steps = config.steps();

    for k in 0..steps {
        let t = sample_instant(k, ts);
        let state = *plant.state();
        let measurement = sensors.measure(plant.angles());
        let sample = link
            .exchange(k, t, measurement)
            .map_err(|source| RunError::Link { k, t, source })?;
        let applied_tau1 = plant.advance_disturbed(sample.tau1, config.pushes_at(t), ts);
        if !plant.state().iter().all(|v| v.is_finite()) {
            return Err(RunError::NonFinitePlant { k });
        }
        let view = StepView {
            k,
            t,
            state: &state,
            next_state: plant.state(),
            measurement,
            sample,
            applied_tau1,
        };
        if !observe(&view) {
            return Ok(k + 1);
        }
    }
    Ok(steps)
}

/// Runs the experiment with `link` as the controller.
pub fn run(config: &ExperimentConfig, link: &mut dyn ControllerLink) -> Result<RunOutput, RunError> {
    let mut rows = Vec::with_capacity(config.steps().min(1 << 24) as usize);
    let started = Instant::now();
    run_observed(config, link, &mut |v| {
        rows.push(TraceRow::new(v.t, v.measurement, v.state, v.sample));
        true
    })?;
    let wall_time_s = started.elapsed().as_secs_f64();
    let trace = Trace { rows };
    let metrics = Metrics::from_trace(&trace, config.disturbance_onset(), wall_time_s);
    Ok(RunOutput { trace, metrics })
}
