//! `PendubotADRC`: the flatness-based cascade-ESO ADRC of the `adrc` crate as an
//! FMI 2.0 Co-Simulation model.
//!
//! Lockstep semantics (also in the FMU's documentation, [`SEMANTICS`]): at a
//! communication point t_k the master sets `theta1`, `theta2`; fmi2GetReal(`tau1`)
//! returns τ_k from the current estimates and those inputs
//! ([`adrc::Controller::evaluate`]); fmi2DoStep(t_k, h) advances the observers
//! with τ_k ([`adrc::Controller::step`]). The model declares its sample period
//! (`sample_time`) and makes one sample per [`Model::do_step`]; the `fmu-export`
//! plumbing owns time: it counts the samples k, t_k = startTime +
//! [`adrc::sample_instant`](k, T_s) (the same formula, in
//! [`fmu_export::time::sample_instant`]), checks fmi2DoStep's arguments (with
//! [`fmu_export::TIME_TOLERANCE`]) and runs the n samples of a step of n
//! periods with the inputs held.

use std::f64::consts::FRAC_PI_2;

use adrc::interface::{Setup, Signal, Value, MEASUREMENTS, OUTPUTS, OUTPUT_COUNT, PARAMETERS};
use adrc::{
    Controller, ControllerConfig, ControllerError, ControllerState, Measurement, PendingSample, Schedule,
    StepError,
};
use fmu_export::{Model, ModelError, Unavailable, Values};
use modeldesc::{Capabilities, DefaultExperiment, ModelDescription, Start, VarType, Variable};

use crate::table::{self, VariableTable};
use crate::units;

pub use adrc::interface::{DISCRETISATIONS, MAX_SEGMENTS, VARIANTS};

/// Relative tolerance of the time checks of fmi2DoStep (the one of the
/// `fmu-export` plumbing, which owns time and does every check).
pub use fmu_export::TIME_TOLERANCE;

/// Value references, as the variable table ([`description`]) hands them out:
/// Reals, Integers and Booleans are numbered separately, each densely from 0, in
/// the order of `adrc::interface` (the measurements, this FMU's own reference
/// inputs, the outputs, then the parameters). The tests check them against the
/// table.
pub mod vr {
    /// Input θ1.
    pub const THETA1: u32 = 0;
    /// Input θ2.
    pub const THETA2: u32 = 1;
    /// Input f* (with `external_reference`).
    pub const FLAT_REFERENCE_IN: u32 = 2;
    /// Input f̈* (with `external_reference`).
    pub const FLAT_REFERENCE_DDOT_IN: u32 = 3;
    /// The first output (τ1); the five outputs of `adrc::interface::OUTPUTS`
    /// follow in order.
    pub const TAU1: u32 = 4;
    /// Output f_δ.
    pub const FLAT_OUTPUT: u32 = 5;
    /// Output f*.
    pub const FLAT_REFERENCE: u32 = 6;
    /// Output e_f0.
    pub const TRACKING_ERROR: u32 = 7;
    /// Output ẑ1.
    pub const DISTURBANCE_ESTIMATE: u32 = 8;
    /// Boolean: take f*, f̈* from the inputs.
    pub const EXTERNAL_REFERENCE: u32 = 0;
}

/// The FMU's own inputs besides the measurements: an external reference.
const REFERENCE_INPUTS: [Signal; 2] = [
    Signal {
        name: "flat_reference_in",
        unit: "rad",
        description: "Reference f* of the flat output, used when external_reference is true",
    },
    Signal {
        name: "flat_reference_ddot_in",
        unit: "rad/s2",
        description: "Second derivative of f*, used when external_reference is true",
    },
];

/// The inputs each output of `adrc::interface::OUTPUTS` depends on (direct
/// feedthrough), in the same order.
const OUTPUT_DEPENDENCIES: [&[&str]; OUTPUT_COUNT] = [
    &["theta1", "theta2", "flat_reference_in", "flat_reference_ddot_in"],
    &["theta1", "theta2"],
    &["flat_reference_in"],
    &["theta1", "theta2", "flat_reference_in"],
    &[],
];

/// The documentation of the lockstep semantics (HTML), for
/// documentation/index.html.
pub const SEMANTICS: &str = r#"<h2>Lockstep semantics</h2>
<p>The controller is sampled with period <code>sample_time</code> (1 ms). Its time is its sample
index k: t<sub>k</sub> = startTime + k &middot; sample_time, computed as in the Rust core
(<code>adrc::sample_instant</code>), so that every way of reaching the controller gives the same bits.</p>
<ol>
<li>At a communication point t<sub>k</sub> the master sets the inputs <code>theta1</code>, <code>theta2</code>
(and, with <code>external_reference</code> true, <code>flat_reference_in</code>, <code>flat_reference_ddot_in</code>).</li>
<li><code>fmi2GetReal(tau1)</code> then returns &tau;<sub>k</sub>, computed from the current estimates and those
inputs (direct feedthrough); the other outputs belong to the same sample.</li>
<li><code>fmi2DoStep(t<sub>k</sub>, h)</code> advances both observers with &tau;<sub>k</sub>. A step h that is an
integer multiple n of <code>sample_time</code> runs n controller samples with the inputs held (at most
10<sup>7</sup> in one step); any other h is <code>fmi2Error</code> with a logged reason. So FMPy's default
output interval (the default experiment's step size) works as it is.</li>
</ol>
<p>Time tolerance: a time point is accepted when it is within 1e-9 &middot; max(|t|, sample_time) of the
sample grid (never more than sample_time/4). currentCommunicationPoint must be the controller's
t<sub>k</sub> so; the end t + h of a step must be a later sample t<sub>k+n</sub> so (the step size itself
is not compared with n &middot; sample_time: a master summing its steps in floating point, like
FMUComplianceChecker, whose last step to 50 s is 0.0010000000258 s, is accepted); otherwise
<code>fmi2Error</code>. With a stopTime given to <code>fmi2SetupExperiment</code>, a step that would end past
it (by more than that tolerance) is <code>fmi2Error</code>, as FMI 2.0 requires. A non-finite input is
refused: <code>fmi2GetReal</code> of an output depending on it and <code>fmi2DoStep</code> return
<code>fmi2Error</code> with a message, and the state does not advance (a step of n samples is undone as a
whole). Parameters take effect at <code>fmi2ExitInitializationMode</code>, where the controller is built; an
invalid value is <code>fmi2Error</code> with a message naming the variable.</p>
<p><code>torque_limit</code> = 0 means no limit. The schedule is f* = <code>schedule_initial</code> until the first of
the <code>schedule_segments</code> rest-to-rest moves <code>segmentI_start</code>..<code>segmentI_end</code> to
<code>segmentI_target</code> (times from startTime); the default is the paper's schedule for the default
physical parameters.</p>
"#;

/// The variable table of `PendubotADRC`, derived from `adrc::interface` (its
/// signals and parameters) and this FMU's own reference inputs. Start values
/// come from the core's defaults (the paper's values).
pub fn description() -> ModelDescription {
    let setup = Setup::default();
    let config = &setup.config;
    let mut table = VariableTable::new();
    let upright = Measurement {
        theta1: FRAC_PI_2,
        theta2: 0.0,
    };
    for (signal, start) in MEASUREMENTS.iter().zip(upright.to_array()) {
        table.input(signal, start);
    }
    for signal in &REFERENCE_INPUTS {
        table.input(signal, 0.0);
    }
    for (signal, depends_on) in OUTPUTS.iter().zip(OUTPUT_DEPENDENCIES) {
        table.output(signal, depends_on);
    }
    table.parameters(&PARAMETERS, &setup);
    table.push(VarType::Boolean, |vr| {
        Variable::parameter("external_reference", vr, Start::Boolean(false))
            .describe("Take f* and its second derivative from the inputs instead of the schedule")
    });
    let variables = table.into_variables();

    ModelDescription {
        model_name: "PendubotADRC",
        model_identifier: "PendubotADRC",
        description:
            "Flatness-based cascade-ESO ADRC for the Pendubot (Ramirez-Neria et al., IEEE Access 2021)",
        units: vec![
            units::RAD,
            units::RAD_PER_S,
            units::RAD_PER_S2,
            units::RAD_PER_S4,
            units::N_M,
            units::S,
            units::KG,
            units::M,
            units::KG_M2,
            units::M_PER_S2,
        ],
        log_categories: fmu_export::LOG_CATEGORIES.to_vec(),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 50.0,
            step_size: config.sample_time,
        },
        capabilities: Capabilities {
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            can_handle_variable_communication_step_size: true,
        },
        variables,
        documentation: format!("{SEMANTICS}{}", fmu_export::state::error_state_documentation()),
    }
}

/// The FMU variable a core configuration key belongs to (e.g.
/// `controller.eso.T` → `eso_T`, `trajectory.segments[1].end` → `segment2_end`).
pub fn variable_for_key(key: &str) -> &str {
    table::variable_for_key(&PARAMETERS, key)
}

/// The controller's configuration and schedule from the parameter values, and
/// whether the reference comes from the inputs.
pub fn config_from(values: &Values) -> Result<(ControllerConfig, Schedule, bool), ModelError> {
    let md = description();
    let setup = table::config_from(&PARAMETERS, &md, values)?;
    let external = values.boolean[vr::EXTERNAL_REFERENCE as usize];
    Ok((setup.config, setup.schedule, external))
}

/// The parameter values, by variable name, that make the FMU's controller the one
/// of `config` and `schedule` (the inverse of [`config_from`]).
pub fn parameters(
    config: &ControllerConfig,
    schedule: &Schedule,
) -> Result<Vec<(&'static str, Value)>, ModelError> {
    let setup = Setup {
        config: config.clone(),
        schedule: schedule.clone(),
    };
    let mut values: Vec<_> = adrc::interface::parameter_values(&setup)
        .map_err(|e| table::named(&PARAMETERS, &e))?
        .into_iter()
        .map(|(p, v)| (p.name, v))
        .collect();
    values.push(("external_reference", Value::Boolean(false)));
    Ok(values)
}

fn build_error(e: ControllerError) -> ModelError {
    match e {
        ControllerError::Config(c) => table::named(&PARAMETERS, &c),
        ControllerError::Model(m) => ModelError(format!("parameters m1..g: {m}")),
    }
}

fn step_error(e: StepError) -> ModelError {
    ModelError(match e {
        StepError::NonFiniteMeasurement { name, value } => {
            format!(
                "input `{name}` is not finite ({value}): no torque is computed, the state does not advance"
            )
        }
        StepError::NonFiniteReference { name, value } => format!(
            "input `{name}_in` is not finite ({value}): no torque is computed, the state does not advance"
        ),
        StepError::ImplausibleMeasurement { name, value } => format!(
            "input `{name}` = {value} rad is beyond ±{} rad (four turns), no angle of a Pendubot: no \
             torque is computed, the state does not advance",
            adrc::interface::MAX_ABS_ANGLE
        ),
        StepError::NonFiniteOutput { name } => format!(
            "output `{name}` of this sample would not be finite: no output is given, the state does not advance"
        ),
        other => other.to_string(),
    })
}

/// The built controller and what it needs from the FMI side (not the time: the
/// plumbing keeps it).
#[derive(Debug, Clone)]
struct Running {
    controller: Controller,
    external_reference: bool,
    /// The sample the outputs were computed from, with the inputs it was computed
    /// for: fmi2DoStep at the same sample with the same inputs commits it instead
    /// of computing τ_k a second time (bit-identical: the same arithmetic, once).
    pending: Option<(Inputs, PendingSample)>,
}

/// The Real inputs a sample depends on, by their bits.
type Inputs = [u64; 4];

fn input_bits(values: &Values) -> Inputs {
    real_inputs(values).map(f64::to_bits)
}

/// θ1, θ2, f*, f̈* as set: the four Real inputs, whose value references are
/// 0..4 (checked at compile time), read with one bounds check.
#[inline]
fn real_inputs(values: &Values) -> &[f64; 4] {
    const FIRST: usize = vr::THETA1 as usize;
    const _: () = assert!(
        vr::THETA2 == vr::THETA1 + 1
            && vr::FLAT_REFERENCE_IN == vr::THETA1 + 2
            && vr::FLAT_REFERENCE_DDOT_IN == vr::THETA1 + 3
    );
    values.real[FIRST..FIRST + 4]
        .try_into()
        .expect("the table declares the four Real inputs")
}

impl Running {
    /// Sample k's signals for the inputs in `values`, nothing advanced.
    #[inline]
    fn prepare(&self, values: &Values) -> Result<PendingSample, StepError> {
        let (m, f_ref, f_ref_ddot) = inputs(values);
        if self.external_reference {
            self.controller.prepare_with_reference(m, f_ref, f_ref_ddot)
        } else {
            self.controller.prepare(m)
        }
    }
}

/// The `PendubotADRC` model: nothing until initialised, then an
/// [`adrc::Controller`].
#[derive(Debug, Default)]
pub struct AdrcModel {
    running: Option<Running>,
}

#[inline]
fn inputs(values: &Values) -> (Measurement, f64, f64) {
    let [theta1, theta2, f_ref, f_ref_ddot] = *real_inputs(values);
    (Measurement { theta1, theta2 }, f_ref, f_ref_ddot)
}

impl Model for AdrcModel {
    type State = Option<ControllerState>;
    /// 4: the replanning variant's part keeps the law's last torque (3: it
    /// carries the replanning variant's part; 2: the preview variant's).
    const STATE_VERSION: u32 = 4;

    fn description() -> ModelDescription {
        description()
    }

    fn new() -> Self {
        Self::default()
    }

    fn initialize(&mut self, values: &Values) -> Result<(), ModelError> {
        let (config, schedule, external_reference) = config_from(values)?;
        if external_reference && !config.variant.takes_external_reference() {
            let index = adrc::interface::variant_index(config.variant);
            return Err(ModelError(format!(
                "variant = {index} ({}) follows its own schedule, whose future it inverts: it cannot take \
                 f* from the inputs; set external_reference = false",
                config.variant.name()
            )));
        }
        let controller = Controller::new(&config, schedule).map_err(build_error)?;
        self.running = Some(Running {
            controller,
            external_reference,
            pending: None,
        });
        Ok(())
    }

    /// `sample_time`: the plumbing steps the controller one sample at a time.
    #[inline]
    fn sample_period(&self) -> Option<f64> {
        self.running.as_ref().map(|r| r.controller.config().sample_time)
    }

    #[inline]
    fn calculate_outputs(&mut self, values: &mut Values) -> Result<(), Unavailable> {
        const DEPENDENT: [u32; 4] = [vr::TAU1, vr::FLAT_OUTPUT, vr::FLAT_REFERENCE, vr::TRACKING_ERROR];
        let Some(run) = self.running.as_mut() else {
            return Err(Unavailable {
                message: "the controller is not built".into(),
                outputs: [&DEPENDENT[..], &[vr::DISTURBANCE_ESTIMATE]].concat(),
            });
        };
        run.pending = None;
        let result = run.prepare(values);
        let key = input_bits(values);
        let r = &mut values.real;
        let sample = match result {
            Ok(pending) => {
                let sample = pending.sample;
                run.pending = Some((key, pending));
                sample
            }
            Err(e) => {
                // ẑ1 is the state's, whatever the inputs; the others are not given.
                r[vr::DISTURBANCE_ESTIMATE as usize] = run.controller.state().eso[2];
                for v in DEPENDENT {
                    r[v as usize] = f64::NAN;
                }
                return Err(Unavailable {
                    message: step_error(e).0,
                    outputs: DEPENDENT.to_vec(),
                });
            }
        };
        let first = vr::TAU1 as usize;
        r[first..first + OUTPUT_COUNT].copy_from_slice(&sample.to_array());
        Ok(())
    }

    /// One controller sample with τ_k, the inputs as set (the plumbing has
    /// checked that `_h` is the sample period and the time is t_k). On error
    /// nothing changes.
    #[inline]
    fn do_step(&mut self, values: &Values, _h: f64) -> Result<(), ModelError> {
        let run = self
            .running
            .as_mut()
            .ok_or_else(|| ModelError("the controller is not built".into()))?;
        let pending = match run.pending.take() {
            // The outputs of this sample were read: advance with what they were
            // computed from, if the inputs are still those.
            Some((key, pending)) if key == input_bits(values) => pending,
            _ => run.prepare(values).map_err(step_error)?,
        };
        run.controller.commit(&pending).map(|_| ()).map_err(step_error)
    }

    fn save(&self) -> Self::State {
        self.running.as_ref().map(|r| r.controller.state().clone())
    }

    fn restore(&mut self, _values: &Values, state: &Self::State) -> Result<(), ModelError> {
        match (self.running.as_mut(), state) {
            (Some(run), Some(s)) => run
                .controller
                .set_state(s.clone())
                .inspect(|_| run.pending = None)
                .map_err(|e| ModelError(format!("the FMU state is not one of this controller: {e}"))),
            (None, None) => Ok(()),
            _ => Err(ModelError(
                "the FMU state does not match whether the controller is built".into(),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use adrc::Discretisation;

    #[test]
    fn the_table_is_consistent() {
        let md = description();
        md.check().unwrap();
        // The value references users have: unchanged by deriving them.
        for (name, vr) in [
            ("theta1", vr::THETA1),
            ("flat_reference_ddot_in", vr::FLAT_REFERENCE_DDOT_IN),
            ("tau1", vr::TAU1),
            ("disturbance_estimate", vr::DISTURBANCE_ESTIMATE),
            ("m1", 9),
            ("g", 17),
            ("sample_time", 18),
            ("torque_limit", 26),
            ("schedule_initial", 27),
            ("segment1_start", 28),
            ("segment8_target", 51),
            ("eso_extended_states", 0),
            ("discretisation", 2),
            ("variant", 3),
            ("external_reference", vr::EXTERNAL_REFERENCE),
        ] {
            assert_eq!(md.by_name(name).unwrap().value_reference, vr, "{name}");
        }
        for (i, signal) in OUTPUTS.iter().enumerate() {
            assert_eq!(
                md.by_name(signal.name).unwrap().value_reference,
                vr::TAU1 + i as u32
            );
        }
    }

    #[test]
    fn the_integer_choices_are_documented_from_their_lists() {
        fn listed<T>(table: &[(T, &str)]) -> String {
            table
                .iter()
                .enumerate()
                .map(|(i, (_, text))| format!("{i} = {text}"))
                .collect::<Vec<_>>()
                .join("; ")
        }
        let md = description();
        assert_eq!(
            md.by_name("discretisation").unwrap().description,
            format!("Discretisation of the observers: {}", listed(&DISCRETISATIONS))
        );
        assert_eq!(
            md.by_name("variant").unwrap().description,
            format!("Controller variant: {}", listed(&VARIANTS))
        );
    }

    #[test]
    fn start_values_give_the_default_controller() {
        let md = description();
        let values = Values::start(&md);
        let (config, schedule, external) = config_from(&values).unwrap();
        assert_eq!(config, ControllerConfig::default());
        assert_eq!(schedule, Schedule::paper(&config.model.betas()));
        assert!(!external);
    }

    #[test]
    fn parameters_are_the_inverse_of_config_from() {
        let mut config = ControllerConfig::default();
        config.eso.alpha1 = 5.0;
        config.torque_limit = Some(0.7);
        config.model.m2 = 0.2;
        config.discretisation = Discretisation::ZeroOrderHold;
        let schedule = Schedule::constant(0.1);
        let md = description();
        let mut values = Values::start(&md);
        for (name, value) in parameters(&config, &schedule).unwrap() {
            let v = md.by_name(name).unwrap();
            let i = v.value_reference as usize;
            match value {
                Value::Real(x) => values.real[i] = x,
                Value::Integer(x) => values.integer[i] = x,
                Value::Boolean(x) => values.boolean[i] = x,
            }
        }
        assert_eq!(config_from(&values).unwrap(), (config, schedule, false));
    }

    #[test]
    fn core_keys_map_to_variables() {
        for (key, name) in [
            ("controller.model.m1", "m1"),
            ("controller.model.I2", "I2"),
            ("controller.eso.T", "eso_T"),
            ("controller.eso.alpha1", "eso_alpha1"),
            ("controller.eso.extended_states", "eso_extended_states"),
            ("controller.eso.order", "eso_extended_states"),
            ("controller.luenberger.omega_o", "omega_o"),
            ("controller.control.zeta_c", "zeta_c"),
            ("controller.sample_time", "sample_time"),
            ("controller.torque_limit", "torque_limit"),
            ("trajectory.initial", "schedule_initial"),
            ("trajectory.segments[1].end", "segment2_end"),
        ] {
            assert_eq!(variable_for_key(key), name);
            assert!(description().by_name(name).is_some(), "{name}");
        }
    }

    #[test]
    fn the_model_declares_its_sample_period_and_steps_one_sample() {
        let md = description();
        let mut values = Values::start(&md);
        let mut model = AdrcModel::new();
        assert_eq!(model.sample_period(), None, "not built");
        let ts = md.by_name("sample_time").unwrap().value_reference as usize;
        values.real[ts] = 2e-3;
        model.initialize(&values).unwrap();
        assert_eq!(model.sample_period(), Some(2e-3));
        values.real[vr::THETA1 as usize] = 1.6;
        let config = ControllerConfig {
            sample_time: 2e-3,
            ..ControllerConfig::default()
        };
        let mut reference = Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap();
        let m = Measurement {
            theta1: 1.6,
            theta2: 0.0,
        };
        for k in 1..=3 {
            model.do_step(&values, 2e-3).unwrap();
            reference.step(m).unwrap();
            assert_eq!(model.save(), Some(reference.state().clone()), "sample {k}");
            assert_eq!(reference.state().sample, k);
        }
        // A sample that fails changes nothing.
        let before = model.save();
        values.real[vr::THETA2 as usize] = f64::INFINITY;
        let err = model.do_step(&values, 2e-3).unwrap_err();
        assert!(err.0.contains("`theta2` is not finite"), "{}", err.0);
        assert_eq!(model.save(), before);
    }
}
