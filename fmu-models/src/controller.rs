//! `PendubotADRC`: the flatness-based cascade-ESO ADRC of the `adrc` crate as an
//! FMI 2.0 Co-Simulation model.
//!
//! Lockstep semantics (also in the FMU's documentation, [`SEMANTICS`]): at a
//! communication point t_k the master sets `theta1`, `theta2`; fmi2GetReal(`tau1`)
//! returns τ_k from the current estimates and those inputs
//! ([`adrc::Controller::evaluate`]); fmi2DoStep(t_k, h) advances the observers
//! with τ_k ([`adrc::Controller::step`]). A step h that is an integer multiple n
//! of the sample period (within 1e-9 relative) runs n controller samples with the
//! inputs held; any other h is fmi2Error. The controller's time is its sample
//! index: t_k = startTime + [`adrc::sample_instant`](k, T_s).

use std::f64::consts::FRAC_PI_2;

use adrc::{
    sample_instant, Controller, ControllerConfig, ControllerError, ControllerState, Discretisation,
    Measurement, Schedule, Segment, StepError,
};
use fmu::{Model, ModelError, Unavailable, Values};
use modeldesc::{Capabilities, DefaultExperiment, ModelDescription, Start, Variable};

use crate::{physical, units};

/// The most rest-to-rest segments the schedule parameters hold.
pub const MAX_SEGMENTS: usize = 8;

/// Relative tolerance on the step size and the communication point (the one of the
/// `fmu` plumbing).
pub use fmu::TIME_TOLERANCE;

/// Value references. Reals, Integers and Booleans are numbered separately, each
/// densely from 0; [`description`] is the one table that gives them names.
pub mod vr {
    /// Input θ1.
    pub const THETA1: u32 = 0;
    /// Input θ2.
    pub const THETA2: u32 = 1;
    /// Input f* (with `external_reference`).
    pub const FLAT_REFERENCE_IN: u32 = 2;
    /// Input f̈* (with `external_reference`).
    pub const FLAT_REFERENCE_DDOT_IN: u32 = 3;
    /// Output τ1.
    pub const TAU1: u32 = 4;
    /// Output f_δ.
    pub const FLAT_OUTPUT: u32 = 5;
    /// Output f*.
    pub const FLAT_REFERENCE: u32 = 6;
    /// Output e_f0.
    pub const TRACKING_ERROR: u32 = 7;
    /// Output ẑ1.
    pub const DISTURBANCE_ESTIMATE: u32 = 8;
    /// Physical parameters m1, l1, lc1, I1, m2, l2, lc2, I2, g: 9..=17.
    pub const M1: u32 = 9;
    /// Sample period.
    pub const SAMPLE_TIME: u32 = 18;
    /// ζ_o.
    pub const ZETA_O: u32 = 19;
    /// ω_o.
    pub const OMEGA_O: u32 = 20;
    /// T of the ESO.
    pub const ESO_T: u32 = 21;
    /// a0 of the ESO.
    pub const ESO_A0: u32 = 22;
    /// α1 of the ESO.
    pub const ESO_ALPHA1: u32 = 23;
    /// ζ_c.
    pub const ZETA_C: u32 = 24;
    /// ω_c.
    pub const OMEGA_C: u32 = 25;
    /// Torque limit.
    pub const TORQUE_LIMIT: u32 = 26;
    /// f* before the first segment.
    pub const SCHEDULE_INITIAL: u32 = 27;
    /// Segment i (1-based) has start, end, target at SEGMENT1_START + 3(i−1) + 0, 1, 2.
    pub const SEGMENT1_START: u32 = 28;
    /// Integer: number of extended states.
    pub const ESO_EXTENDED_STATES: u32 = 0;
    /// Integer: number of segments in use.
    pub const SCHEDULE_SEGMENTS: u32 = 1;
    /// Integer: the observers' discretisation (see [`super::DISCRETISATIONS`]).
    pub const DISCRETISATION: u32 = 2;
    /// Boolean: take f*, f̈* from the inputs.
    pub const EXTERNAL_REFERENCE: u32 = 0;
}

const SEGMENT_NAMES: [[&str; 3]; MAX_SEGMENTS] = {
    macro_rules! seg {
        ($($i:literal),*) => {
            [$([concat!("segment", $i, "_start"), concat!("segment", $i, "_end"), concat!("segment", $i, "_target")]),*]
        };
    }
    seg!(1, 2, 3, 4, 5, 6, 7, 8)
};

/// The values of the Integer parameter `discretisation`, by index.
pub const DISCRETISATIONS: [(Discretisation, &str); 2] = [
    (
        Discretisation::ForwardEuler,
        "forward Euler, ERRATA.md's reading (the default)",
    ),
    (
        Discretisation::ZeroOrderHold,
        "exact zero-order hold of the linear observers (not the paper's)",
    ),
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
integer multiple n of <code>sample_time</code> (within 1e-9 relative) runs n controller samples with the
inputs held; any other h is <code>fmi2Error</code> with a logged reason. So FMPy's default output interval
(the default experiment's step size) works as it is.</li>
</ol>
<p>currentCommunicationPoint must equal the controller's t<sub>k</sub> within 1e-9 relative (at least
1e-9 &middot; sample_time); otherwise <code>fmi2Error</code>. With a stopTime given to
<code>fmi2SetupExperiment</code>, a step that would end past it (by more than 1e-9 relative) is
<code>fmi2Error</code>, as FMI 2.0 requires. A non-finite input is refused: <code>fmi2GetReal</code> of an
output depending on it and <code>fmi2DoStep</code> return <code>fmi2Error</code> with a message, and the state does not
advance. Parameters take effect at <code>fmi2ExitInitializationMode</code>, where the controller is built; an
invalid value is <code>fmi2Error</code> with a message naming the variable.</p>
<p><code>torque_limit</code> = 0 means no limit. The schedule is f* = <code>schedule_initial</code> until the first of
the <code>schedule_segments</code> rest-to-rest moves <code>segmentI_start</code>..<code>segmentI_end</code> to
<code>segmentI_target</code> (times from startTime); the default is the paper's schedule for the default
physical parameters.</p>
"#;

/// The variable table of `PendubotADRC`: the ONE place its interface is declared.
/// Start values come from the core's defaults (the paper's values).
pub fn description() -> ModelDescription {
    let config = ControllerConfig::default();
    let schedule = Schedule::paper(&config.model.betas());
    let p = config.model;
    let measured = ["theta1", "theta2"];
    let all_inputs = ["theta1", "theta2", "flat_reference_in", "flat_reference_ddot_in"];
    let real = |name, vr, v: f64| Variable::parameter(name, vr, Start::Real(v));

    let mut variables = vec![
        Variable::real_input("theta1", vr::THETA1, FRAC_PI_2)
            .unit("rad")
            .describe("Measured angle of link 1 from the horizontal (upright: pi/2)"),
        Variable::real_input("theta2", vr::THETA2, 0.0)
            .unit("rad")
            .describe("Measured angle of link 2 relative to link 1 (upright: 0)"),
        Variable::real_input("flat_reference_in", vr::FLAT_REFERENCE_IN, 0.0)
            .unit("rad")
            .describe("Reference f* of the flat output, used when external_reference is true"),
        Variable::real_input("flat_reference_ddot_in", vr::FLAT_REFERENCE_DDOT_IN, 0.0)
            .unit("rad/s2")
            .describe("Second derivative of f*, used when external_reference is true"),
        Variable::real_output("tau1", vr::TAU1, &all_inputs)
            .unit("N.m")
            .describe("Torque on joint 1 for this sample, after the torque limit (38)"),
        Variable::real_output("flat_output", vr::FLAT_OUTPUT, &measured)
            .unit("rad")
            .describe("Flat output f_delta (6) from the measured angles"),
        Variable::real_output("flat_reference", vr::FLAT_REFERENCE, &["flat_reference_in"])
            .unit("rad")
            .describe("Reference f* in force for this sample"),
        Variable::real_output("tracking_error", vr::TRACKING_ERROR, &all_inputs[..3])
            .unit("rad")
            .describe("Tracking error e_f0 = f_delta - f* (21)"),
        Variable::real_output("disturbance_estimate", vr::DISTURBANCE_ESTIMATE, &[])
            .unit("rad/s4")
            .describe("ESO estimate z1 of the total disturbance (23), as used for tau1"),
    ];
    variables.extend(physical::variables(vr::M1, &p, " (controller's model)"));
    variables.extend([
        real("sample_time", vr::SAMPLE_TIME, config.sample_time)
            .unit("s")
            .describe("Sample period T_s of the controller"),
        real("zeta_o", vr::ZETA_O, config.luenberger.zeta_o)
            .describe("Luenberger observer damping zeta_o (30)"),
        real("omega_o", vr::OMEGA_O, config.luenberger.omega_o)
            .unit("rad/s")
            .describe("Luenberger observer natural frequency omega_o (30)"),
        real("eso_T", vr::ESO_T, config.eso.t)
            .unit("s")
            .describe("ESO generalised time constant T = a1/a0 (35)"),
        real("eso_a0", vr::ESO_A0, config.eso.a0).describe("ESO coefficient a0 (35)"),
        real("eso_alpha1", vr::ESO_ALPHA1, config.eso.alpha1)
            .describe("ESO first characteristic ratio alpha1 > 2 (33)"),
        real("zeta_c", vr::ZETA_C, config.control.zeta_c).describe("Control-law damping zeta_c (40)"),
        real("omega_c", vr::OMEGA_C, config.control.omega_c)
            .unit("rad/s")
            .describe("Control-law natural frequency omega_c (40)"),
        real(
            "torque_limit",
            vr::TORQUE_LIMIT,
            config.torque_limit.unwrap_or(0.0),
        )
        .unit("N.m")
        .describe("Symmetric torque limit |tau1| <= torque_limit; 0: no limit"),
        real("schedule_initial", vr::SCHEDULE_INITIAL, schedule.initial)
            .unit("rad")
            .describe("f* before the first segment"),
    ]);
    for (i, names) in SEGMENT_NAMES.iter().enumerate() {
        let s = schedule.segments.get(i).copied().unwrap_or(Segment {
            start: 0.0,
            end: 0.0,
            target: 0.0,
        });
        let base = vr::SEGMENT1_START + 3 * i as u32;
        let n = i + 1;
        variables.push(
            real(names[0], base, s.start)
                .unit("s")
                .describe(format!("Start of rest-to-rest segment {n}")),
        );
        variables.push(
            real(names[1], base + 1, s.end)
                .unit("s")
                .describe(format!("End of rest-to-rest segment {n}")),
        );
        variables.push(
            real(names[2], base + 2, s.target)
                .unit("rad")
                .describe(format!("f* at the end of segment {n}")),
        );
    }
    variables.extend([
        Variable::parameter(
            "eso_extended_states",
            vr::ESO_EXTENDED_STATES,
            Start::Integer(config.eso.extended_states as i32),
        )
        .describe("Number of extended states of the ESO (the paper's 6: an 8th-order ESO)"),
        Variable::parameter(
            "schedule_segments",
            vr::SCHEDULE_SEGMENTS,
            Start::Integer(schedule.segments.len() as i32),
        )
        .describe(format!("Number of schedule segments in use (0..={MAX_SEGMENTS})")),
        Variable::parameter(
            "discretisation",
            vr::DISCRETISATION,
            Start::Integer(
                DISCRETISATIONS
                    .iter()
                    .position(|(d, _)| *d == config.discretisation)
                    .expect("listed") as i32,
            ),
        )
        .describe(format!(
            "Discretisation of the observers: {}",
            DISCRETISATIONS
                .iter()
                .enumerate()
                .map(|(i, (_, text))| format!("{i} = {text}"))
                .collect::<Vec<_>>()
                .join("; ")
        )),
        Variable::parameter(
            "external_reference",
            vr::EXTERNAL_REFERENCE,
            Start::Boolean(false),
        )
        .describe("Take f* and its second derivative from the inputs instead of the schedule"),
    ]);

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
        log_categories: fmu::LOG_CATEGORIES.to_vec(),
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
        documentation: format!("{SEMANTICS}{}", fmu::state::error_state_documentation()),
    }
}

/// The FMU variable a core configuration key belongs to (e.g.
/// `controller.eso.T` → `eso_T`, `trajectory.segments[1].end` → `segment2_end`).
pub fn variable_for_key(key: &str) -> String {
    let key = key.strip_prefix("controller.").unwrap_or(key);
    if let Some(rest) = key.strip_prefix("trajectory.segments[") {
        if let Some((i, field)) = rest.split_once("].") {
            if let Ok(i) = i.parse::<usize>() {
                return format!("segment{}_{field}", i + 1);
            }
        }
    }
    match key {
        "trajectory.initial" => "schedule_initial".into(),
        "eso.order" | "eso.extended_states" => "eso_extended_states".into(),
        _ => {
            if let Some(rest) = key.strip_prefix("eso.") {
                format!("eso_{rest}")
            } else {
                key.rsplit('.').next().unwrap_or(key).to_owned()
            }
        }
    }
}

/// The controller's configuration and schedule from the parameter values.
pub fn config_from(values: &Values) -> Result<(ControllerConfig, Schedule, bool), ModelError> {
    let r = &values.real;
    let mut config = ControllerConfig::default();
    let base = vr::M1 as usize;
    let m = &mut config.model;
    *m = physical::from_values(&r[base..base + 9]);
    config.sample_time = r[vr::SAMPLE_TIME as usize];
    config.luenberger.zeta_o = r[vr::ZETA_O as usize];
    config.luenberger.omega_o = r[vr::OMEGA_O as usize];
    config.eso.t = r[vr::ESO_T as usize];
    config.eso.a0 = r[vr::ESO_A0 as usize];
    config.eso.alpha1 = r[vr::ESO_ALPHA1 as usize];
    config.control.zeta_c = r[vr::ZETA_C as usize];
    config.control.omega_c = r[vr::OMEGA_C as usize];
    let limit = r[vr::TORQUE_LIMIT as usize];
    if !(limit.is_finite() && limit >= 0.0) {
        return Err(ModelError(format!(
            "parameter `torque_limit` must be finite and not negative (0: no limit), got {limit}"
        )));
    }
    config.torque_limit = (limit > 0.0).then_some(limit);
    let extended = values.integer[vr::ESO_EXTENDED_STATES as usize];
    if extended < 1 {
        return Err(ModelError(format!(
            "parameter `eso_extended_states` must be at least 1, got {extended}"
        )));
    }
    config.eso.extended_states = extended as usize;
    let d = values.integer[vr::DISCRETISATION as usize];
    config.discretisation = usize::try_from(d)
        .ok()
        .and_then(|i| DISCRETISATIONS.get(i))
        .map(|(d, _)| *d)
        .ok_or_else(|| {
            ModelError(format!(
                "parameter `discretisation` must be between 0 and {}, got {d}",
                DISCRETISATIONS.len() - 1
            ))
        })?;
    let count = values.integer[vr::SCHEDULE_SEGMENTS as usize];
    if !(0..=MAX_SEGMENTS as i32).contains(&count) {
        return Err(ModelError(format!(
            "parameter `schedule_segments` must be between 0 and {MAX_SEGMENTS}, got {count}"
        )));
    }
    let segments = (0..count as usize)
        .map(|i| {
            let b = vr::SEGMENT1_START as usize + 3 * i;
            Segment {
                start: r[b],
                end: r[b + 1],
                target: r[b + 2],
            }
        })
        .collect();
    let schedule = Schedule {
        initial: r[vr::SCHEDULE_INITIAL as usize],
        segments,
    };
    Ok((config, schedule, values.boolean[vr::EXTERNAL_REFERENCE as usize]))
}

/// The parameter values, by variable name, that make the FMU's controller the one
/// of `config` and `schedule` (the inverse of [`config_from`]; used by
/// `pendubot run --controller fmu` so that `--config` reaches the FMU).
pub fn parameters(
    config: &ControllerConfig,
    schedule: &Schedule,
) -> Result<Vec<(&'static str, Start)>, ModelError> {
    if schedule.segments.len() > MAX_SEGMENTS {
        return Err(ModelError(format!(
            "the FMU holds at most {MAX_SEGMENTS} schedule segments, the schedule has {}",
            schedule.segments.len()
        )));
    }
    let md = description();
    let mut values = Values::start(&md);
    let r = &mut values.real;
    let p = config.model;
    let base = vr::M1 as usize;
    r[base..base + 9].copy_from_slice(&physical::values(&p));
    r[vr::SAMPLE_TIME as usize] = config.sample_time;
    r[vr::ZETA_O as usize] = config.luenberger.zeta_o;
    r[vr::OMEGA_O as usize] = config.luenberger.omega_o;
    r[vr::ESO_T as usize] = config.eso.t;
    r[vr::ESO_A0 as usize] = config.eso.a0;
    r[vr::ESO_ALPHA1 as usize] = config.eso.alpha1;
    r[vr::ZETA_C as usize] = config.control.zeta_c;
    r[vr::OMEGA_C as usize] = config.control.omega_c;
    r[vr::TORQUE_LIMIT as usize] = config.torque_limit.unwrap_or(0.0);
    r[vr::SCHEDULE_INITIAL as usize] = schedule.initial;
    for (i, s) in schedule.segments.iter().enumerate() {
        let b = vr::SEGMENT1_START as usize + 3 * i;
        r[b..b + 3].copy_from_slice(&[s.start, s.end, s.target]);
    }
    values.integer[vr::ESO_EXTENDED_STATES as usize] = config.eso.extended_states as i32;
    values.integer[vr::SCHEDULE_SEGMENTS as usize] = schedule.segments.len() as i32;
    values.integer[vr::DISCRETISATION as usize] = DISCRETISATIONS
        .iter()
        .position(|(d, _)| *d == config.discretisation)
        .expect("every discretisation is listed") as i32;
    values.boolean[vr::EXTERNAL_REFERENCE as usize] = false;
    Ok(md
        .variables
        .iter()
        .filter(|v| v.causality == modeldesc::Causality::Parameter)
        .map(|v| {
            let i = v.value_reference as usize;
            let value = match v.start {
                Start::Real(_) | Start::RealCalculated => Start::Real(values.real[i]),
                Start::Integer(_) => Start::Integer(values.integer[i]),
                Start::Boolean(_) => Start::Boolean(values.boolean[i]),
            };
            (v.name, value)
        })
        .collect())
}

fn build_error(e: ControllerError) -> ModelError {
    match e {
        ControllerError::Config(c) => ModelError(format!(
            "parameter `{}` {} (got {})",
            variable_for_key(&c.key),
            c.message,
            c.value
        )),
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
        other => other.to_string(),
    })
}

/// The built controller and what it needs from the FMI side.
#[derive(Debug, Clone)]
struct Running {
    controller: Controller,
    external_reference: bool,
    start_time: f64,
}

/// The `PendubotADRC` model: nothing until initialised, then an
/// [`adrc::Controller`].
#[derive(Debug, Default)]
pub struct AdrcModel {
    running: Option<Running>,
}

impl AdrcModel {
    fn running(&self) -> Result<&Running, ModelError> {
        self.running
            .as_ref()
            .ok_or_else(|| ModelError("the controller is not built".into()))
    }
}

#[inline]
fn inputs(values: &Values) -> (Measurement, f64, f64) {
    let r = &values.real;
    (
        Measurement {
            theta1: r[vr::THETA1 as usize],
            theta2: r[vr::THETA2 as usize],
        },
        r[vr::FLAT_REFERENCE_IN as usize],
        r[vr::FLAT_REFERENCE_DDOT_IN as usize],
    )
}

impl Model for AdrcModel {
    type State = Option<ControllerState>;
    const STATE_VERSION: u32 = 1;

    fn description() -> ModelDescription {
        description()
    }

    fn new() -> Self {
        Self::default()
    }

    fn initialize(&mut self, values: &Values, start_time: f64) -> Result<(), ModelError> {
        let (config, schedule, external_reference) = config_from(values)?;
        let controller = Controller::new(&config, schedule).map_err(build_error)?;
        self.running = Some(Running {
            controller,
            external_reference,
            start_time,
        });
        Ok(())
    }

    #[inline]
    fn calculate_outputs(&mut self, values: &mut Values) -> Result<(), Unavailable> {
        const DEPENDENT: [u32; 4] = [vr::TAU1, vr::FLAT_OUTPUT, vr::FLAT_REFERENCE, vr::TRACKING_ERROR];
        let run = self.running().map_err(|e| Unavailable {
            message: e.0,
            outputs: [&DEPENDENT[..], &[vr::DISTURBANCE_ESTIMATE]].concat(),
        })?;
        let (m, f_ref, f_ref_ddot) = inputs(values);
        let result = if run.external_reference {
            run.controller.evaluate_with_reference(m, f_ref, f_ref_ddot)
        } else {
            run.controller.evaluate(m)
        };
        let r = &mut values.real;
        let sample = match result {
            Ok(sample) => sample,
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
        r[vr::TAU1 as usize] = sample.tau1;
        r[vr::FLAT_OUTPUT as usize] = sample.flat_output;
        r[vr::FLAT_REFERENCE as usize] = sample.flat_reference;
        r[vr::TRACKING_ERROR as usize] = sample.tracking_error;
        r[vr::DISTURBANCE_ESTIMATE as usize] = sample.disturbance_estimate;
        Ok(())
    }

    #[inline]
    fn do_step(&mut self, values: &Values, t: f64, h: f64) -> Result<(), ModelError> {
        let run = self
            .running
            .as_mut()
            .ok_or_else(|| ModelError("the controller is not built".into()))?;
        let ts = run.controller.config().sample_time;
        let k = run.controller.sample_index();
        let expected = run.start_time + sample_instant(k, ts);
        if (t - expected).abs().is_nan() || (t - expected).abs() > TIME_TOLERANCE * expected.abs().max(ts) {
            return Err(ModelError(format!(
                "currentCommunicationPoint {t} is not the controller's time t_k = {expected} s (sample k = {k})"
            )));
        }
        let n = (h / ts).round();
        if !(h.is_finite() && n >= 1.0 && (h - n * ts).abs() <= TIME_TOLERANCE * h) {
            return Err(ModelError(format!(
                "communicationStepSize {h} is not a positive integer multiple of the sample period {ts} s"
            )));
        }
        let (m, f_ref, f_ref_ddot) = inputs(values);
        let saved = *run.controller.state();
        for _ in 0..n as u64 {
            let result = if run.external_reference {
                run.controller.step_with_reference(m, f_ref, f_ref_ddot)
            } else {
                run.controller.step(m)
            };
            if let Err(e) = result {
                run.controller.set_state(saved).expect("a state it had");
                return Err(step_error(e));
            }
        }
        Ok(())
    }

    fn time(&self) -> f64 {
        self.running
            .as_ref()
            .map_or(0.0, |r| r.start_time + r.controller.time())
    }

    fn save(&self) -> Self::State {
        self.running.as_ref().map(|r| *r.controller.state())
    }

    fn restore(&mut self, _values: &Values, state: &Self::State) -> Result<(), ModelError> {
        match (self.running.as_mut(), state) {
            (Some(run), Some(s)) => run
                .controller
                .set_state(*s)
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

    #[test]
    fn the_table_is_consistent() {
        let md = description();
        md.check().unwrap();
        assert_eq!(
            md.by_name("segment8_target").unwrap().value_reference,
            vr::SEGMENT1_START + 23
        );
        assert_eq!(md.by_name("theta1").unwrap().value_reference, vr::THETA1);
        assert_eq!(md.by_name("tau1").unwrap().value_reference, vr::TAU1);
        assert_eq!(
            md.by_name("torque_limit").unwrap().value_reference,
            vr::TORQUE_LIMIT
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
                Start::Real(x) => values.real[i] = x,
                Start::Integer(x) => values.integer[i] = x,
                Start::Boolean(x) => values.boolean[i] = x,
                Start::RealCalculated => unreachable!(),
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
}
