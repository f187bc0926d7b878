//! `PendubotPushes`: the pushes on link 2 of the paper's experiment (the
//! rectangular torque pulses of `plant::disturbance`) as an FMI 2.0
//! Co-Simulation model, so that a system description (SSP), which has no
//! time-varying signal source, can feed them to the plant FMU's
//! `tau2_disturbance`.
//!
//! Its output at sample k is `scale · `[`plant::disturbance::torque_at`]`(pulses,
//! t_k)`, t_k = [`adrc::sample_instant`]`(k, sample_time)`: after
//! initialisation the pushes at t_0 = 0, after each fmi2DoStep those at the end of
//! the step. The model is sampled like the controller (period `sample_time`, 1 ms
//! by default; the `fmu-export` plumbing owns time and accepts only steps of n
//! periods), and like the controller's schedule its times are measured from
//! startTime: the plumbing's time is startTime + t_k, so with startTime = 0 (the
//! default experiment, and the SSP's) the output is the pushes at the FMU's time
//! to the bit, and exactly what `pendubot run` applies over [t_k, t_k+1).
//!
//! The two pulses are parameters, one row per field of [`plant::disturbance::Pulse`]
//! (keys `experiment.disturbances[i].…`, as in `--config`), starting at
//! [`plant::disturbance::paper_pulses`]. The Real input `scale` (start 1, and 1 ·
//! x is x to the bit) scales them.

use adrc::interface::{Kind, Parameter, Range, Signal, Value, SAMPLE_TIME};
use adrc::ControllerConfig;
use fmu_export::{Model, ModelError, Unavailable, Values};
use modeldesc::{Capabilities, DefaultExperiment, ModelDescription, VarType, Variable};
use plant::disturbance::{self, paper_pulses, Pulse};

use crate::table::{self, VariableTable};
use crate::units;

/// Value references, as the variable table ([`description`]) hands them out (the
/// input, the output, then the parameters). The tests check them.
pub mod vr {
    /// Input `scale`.
    pub const SCALE: u32 = 0;
    /// Output τ2 (the pushes on joint 2).
    pub const TAU2_DISTURBANCE: u32 = 1;
}

/// The input: a factor on the pushes (a pure number: the variable has no unit).
pub const SCALE: Signal = Signal {
    name: "scale",
    unit: "",
    description: "Factor on the pushes (1: the pulses as given; 0: none), applied at once",
};

/// The output: named and measured as the plant's input it drives
/// (`plant::interface::INPUTS[1]`).
pub const TAU2_DISTURBANCE: Signal = Signal {
    name: plant::interface::INPUTS[1].name,
    unit: plant::interface::INPUTS[1].unit,
    description: "The pushes on joint 2 at the FMU's time (from startTime), times scale",
};

/// The configuration behind the parameters: the two pulses and the sample period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushesConfig {
    /// The pulses, as `[experiment] disturbances` of `--config`.
    pub pulses: [Pulse; 2],
    /// The sample period (s).
    pub sample_time: f64,
}

impl Default for PushesConfig {
    /// The paper's pulses ([`paper_pulses`]) at the controller's default period.
    fn default() -> Self {
        let p = paper_pulses();
        Self {
            pulses: [p[0], p[1]],
            sample_time: ControllerConfig::default().sample_time,
        }
    }
}

/// The range of a pulse's start (s, from startTime).
pub const START: Range = Range::closed(-1e6, 1e6);
/// The range of a pulse's length (s).
pub const DURATION: Range = Range::positive(1e6);
/// The range of a pulse's torque (N·m).
pub const TORQUE: Range = Range::closed(-1000.0, 1000.0);

/// A Real row for field `$field` of pulse `$i`.
macro_rules! pulse_row {
    ($i:literal, $field:ident, $name:literal, $unit:literal, $range:expr, $text:literal) => {
        Parameter::<PushesConfig> {
            key: concat!("experiment.disturbances[", $i, "].", stringify!($field)),
            aliases: &[],
            name: $name,
            kind: Kind::Real,
            unit: Some($unit),
            range: $range,
            description: $text,
            get: |c: &PushesConfig| Value::Real(c.pulses[$i].$field),
            set: |c: &mut PushesConfig, v| {
                c.pulses[$i].$field = v.real().unwrap_or(f64::NAN);
                Ok(())
            },
        }
    };
}

/// The parameters: the fields of both pulses, then the sample period.
pub const PARAMETERS: [Parameter<PushesConfig>; 7] = [
    pulse_row!(
        0,
        start,
        "pulse1_start",
        "s",
        START,
        "Start of pulse 1 (from startTime)"
    ),
    pulse_row!(0, duration, "pulse1_duration", "s", DURATION, "Length of pulse 1"),
    pulse_row!(
        0,
        torque,
        "pulse1_torque",
        "N.m",
        TORQUE,
        "Torque of pulse 1 on joint 2"
    ),
    pulse_row!(
        1,
        start,
        "pulse2_start",
        "s",
        START,
        "Start of pulse 2 (from startTime)"
    ),
    pulse_row!(1, duration, "pulse2_duration", "s", DURATION, "Length of pulse 2"),
    pulse_row!(
        1,
        torque,
        "pulse2_torque",
        "N.m",
        TORQUE,
        "Torque of pulse 2 on joint 2"
    ),
    Parameter {
        key: "pushes.sample_time",
        aliases: &[],
        name: "sample_time",
        kind: Kind::Real,
        unit: Some("s"),
        range: SAMPLE_TIME,
        description: "Sample period: the output is the pushes at k * sample_time",
        get: |c| Value::Real(c.sample_time),
        set: |c, v| {
            c.sample_time = v.real().unwrap_or(f64::NAN);
            Ok(())
        },
    },
];

/// The semantics (HTML) for documentation/index.html.
pub const SEMANTICS: &str = r#"<h2>Semantics</h2>
<p>The pushes on link 2 of the paper's experiment, as a signal source for a system of FMUs (an SSP
has none of its own): rectangular torque pulses on joint 2, by default +0.05 N&middot;m for 0.2 s
from 22 s and &minus;0.05 N&middot;m for 0.2 s from 30 s. A pulse covers [start, start + duration);
the output <code>tau2_disturbance</code> is <code>scale</code> times the sum of the pulses active
at t<sub>k</sub> = k &middot; sample_time, where k is the number of samples done: after
initialisation the pushes at t<sub>0</sub> = 0, after each step those at its end. The times are
measured from startTime (as the controller's schedule), so with startTime = 0 the output is the
pushes at the FMU's time, computed as in the Rust core (<code>plant::disturbance::torque_at</code> at
<code>adrc::sample_instant</code>): what <code>pendubot run</code> applies over
[t<sub>k</sub>, t<sub>k+1</sub>).</p>
<p>Connect <code>tau2_disturbance</code> to the plant FMU PendubotPlant's input of the same name.</p>
<p>The model is sampled with period <code>sample_time</code>: communicationStepSize must be a positive
integer multiple n of it (n samples are run), and currentCommunicationPoint the FMU's time, with the
time tolerance of the controller FMU (1e-9 &middot; max(|t|, sample_time), never more than
sample_time/4). A non-finite <code>scale</code> makes the output unavailable (reading it is
<code>fmi2Error</code> with a message). Parameters take effect at
<code>fmi2ExitInitializationMode</code>.</p>
"#;

/// The variable table of `PendubotPushes`; start values are [`PushesConfig::default`].
pub fn description() -> ModelDescription {
    let config = PushesConfig::default();
    let mut table = VariableTable::new();
    // A pure number: no unit (the table's `input` gives every signal its unit).
    table.push(VarType::Real, |vr| {
        Variable::real_input(SCALE.name, vr, 1.0).describe(SCALE.description)
    });
    table.output(&TAU2_DISTURBANCE, &[SCALE.name]);
    table.parameters(&PARAMETERS, &config);
    ModelDescription {
        model_name: "PendubotPushes",
        model_identifier: "PendubotPushes",
        description:
            "The pushes on link 2 of Ramirez-Neria et al. (IEEE Access 2021): torque pulses on joint 2",
        units: vec![units::N_M, units::S],
        log_categories: fmu_export::LOG_CATEGORIES.to_vec(),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            // The paper's experiment, as the other two FMUs'.
            stop_time: 50.0,
            step_size: config.sample_time,
        },
        capabilities: Capabilities {
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            can_handle_variable_communication_step_size: true,
        },
        variables: table.into_variables(),
        documentation: format!("{SEMANTICS}{}", fmu_export::state::error_state_documentation()),
    }
}

/// The configuration from the parameter values, checked (the ranges, then
/// [`disturbance::validate`]); an error names the variable.
pub fn config_from(values: &Values) -> Result<PushesConfig, ModelError> {
    let c: PushesConfig = table::config_from(&PARAMETERS, &description(), values)?;
    adrc::interface::check(&PARAMETERS, &c).map_err(|e| table::named(&PARAMETERS, &e))?;
    disturbance::validate(&c.pulses, "experiment.disturbances").map_err(|e| table::named(&PARAMETERS, &e))?;
    Ok(c)
}

#[derive(Debug, Clone)]
struct Running {
    config: PushesConfig,
    /// Samples done since initialisation: k.
    samples: u64,
}

/// The `PendubotPushes` model: nothing until initialised, then its pulses and
/// the samples done.
#[derive(Debug, Default)]
pub struct PushesModel {
    running: Option<Running>,
}

/// The dynamic state saved in an FMU state: the samples done.
pub type PushesState = Option<u64>;

impl PushesModel {
    /// The pushes at sample k (before `scale`), if built.
    pub fn torque(&self) -> Option<f64> {
        self.running.as_ref().map(|r| {
            disturbance::torque_at(
                &r.config.pulses,
                adrc::sample_instant(r.samples, r.config.sample_time),
            )
        })
    }
}

impl Model for PushesModel {
    type State = PushesState;
    const STATE_VERSION: u32 = 1;

    fn description() -> ModelDescription {
        description()
    }

    fn new() -> Self {
        Self::default()
    }

    fn initialize(&mut self, values: &Values) -> Result<(), ModelError> {
        let config = config_from(values)?;
        self.running = Some(Running { config, samples: 0 });
        Ok(())
    }

    /// `sample_time`: the plumbing steps the model one sample at a time.
    fn sample_period(&self) -> Option<f64> {
        self.running.as_ref().map(|r| r.config.sample_time)
    }

    fn calculate_outputs(&mut self, values: &mut Values) -> Result<(), Unavailable> {
        let unavailable = |message: String| Unavailable {
            message,
            outputs: vec![vr::TAU2_DISTURBANCE],
        };
        let torque = self
            .torque()
            .ok_or_else(|| unavailable("the pushes are not built".into()))?;
        let scale = values.real[vr::SCALE as usize];
        if !scale.is_finite() {
            return Err(unavailable(format!(
                "input `scale` is not finite ({scale}): output `tau2_disturbance` is not given"
            )));
        }
        values.real[vr::TAU2_DISTURBANCE as usize] = scale * torque;
        Ok(())
    }

    /// One sample: t_k → t_k+1 (the plumbing has checked the time).
    fn do_step(&mut self, _values: &Values, _h: f64) -> Result<(), ModelError> {
        let run = self
            .running
            .as_mut()
            .ok_or_else(|| ModelError("the pushes are not built".into()))?;
        run.samples += 1;
        Ok(())
    }

    fn save(&self) -> Self::State {
        self.running.as_ref().map(|r| r.samples)
    }

    fn restore(&mut self, _values: &Values, state: &Self::State) -> Result<(), ModelError> {
        match (self.running.as_mut(), state) {
            (Some(run), Some(k)) => {
                run.samples = *k;
                Ok(())
            }
            (None, None) => Ok(()),
            _ => Err(ModelError(
                "the FMU state does not match whether the pushes are built".into(),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fmu_export::Model;

    #[test]
    fn the_table_is_consistent_and_its_start_values_are_the_paper_pulses() {
        let md = description();
        md.check().unwrap();
        for (name, vr) in [
            ("scale", vr::SCALE),
            ("tau2_disturbance", vr::TAU2_DISTURBANCE),
            ("pulse1_start", 2),
            ("pulse2_torque", 7),
            ("sample_time", 8),
        ] {
            assert_eq!(md.by_name(name).unwrap().value_reference, vr, "{name}");
        }
        let c = config_from(&Values::start(&md)).unwrap();
        assert_eq!(c.pulses.to_vec(), paper_pulses());
        assert_eq!(c.sample_time, 1e-3);
        // The output is named as the plant's input it drives.
        assert!(crate::plant::description()
            .by_name(TAU2_DISTURBANCE.name)
            .is_some());
    }

    #[test]
    fn bad_parameters_name_the_variable() {
        let md = description();
        let vr_of = |name| md.by_name(name).unwrap().value_reference as usize;
        for (name, bad) in [
            ("pulse1_duration", 0.0),
            ("pulse2_duration", -1.0),
            ("pulse1_start", f64::NAN),
            ("pulse2_torque", f64::INFINITY),
            ("sample_time", 0.0),
        ] {
            let mut v = Values::start(&md);
            v.real[vr_of(name)] = bad;
            let err = config_from(&v).unwrap_err().0;
            assert!(err.contains(&format!("`{name}`")), "{name}: {err}");
        }
    }

    #[test]
    fn the_output_is_torque_at_each_sample_instant() {
        let md = description();
        let mut values = Values::start(&md);
        let mut model = PushesModel::new();
        model.initialize(&values).unwrap();
        assert_eq!(model.sample_period(), Some(1e-3));
        let pulses = paper_pulses();
        for k in 0..=31_000u64 {
            model.calculate_outputs(&mut values).unwrap();
            let want = disturbance::torque_at(&pulses, adrc::sample_instant(k, 1e-3));
            assert_eq!(
                values.real[vr::TAU2_DISTURBANCE as usize].to_bits(),
                want.to_bits(),
                "k = {k}"
            );
            model.do_step(&values, 1e-3).unwrap();
        }
        let saved = model.save();
        values.real[vr::SCALE as usize] = f64::NAN;
        assert!(model.calculate_outputs(&mut values).is_err());
        let mut other = PushesModel::new();
        other.initialize(&values).unwrap();
        other.restore(&values, &saved).unwrap();
        assert_eq!(other.save(), Some(31_001));
        assert!(other.restore(&values, &None).is_err());
    }
}
