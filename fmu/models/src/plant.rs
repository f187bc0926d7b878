//! `PendubotPlant`: the bundled Pendubot of the `plant` crate as an FMI 2.0
//! Co-Simulation model. fmi2DoStep(t, h) integrates model (1) over h with the
//! inputs held, by [`plant::Plant::advance`] (RK4 with `substeps` sub-steps), so a
//! master stepping it at 1 ms reproduces `pendubot run` to the bit. It has no
//! fixed sample period: the `fmu-export` plumbing, which owns time, checks the
//! communication point and the step (with [`fmu_export::TIME_TOLERANCE`]) and
//! keeps the time, t + h after each step.

use fmu_export::{Model, ModelError, Unavailable, Values};
use modeldesc::{Capabilities, DefaultExperiment, ModelDescription};
use plant::interface::{INPUTS, OUTPUTS, PARAMETERS};
use plant::{Plant, PlantConfig};

use crate::table::{self, VariableTable};
use crate::units;

/// Relative tolerance of the time checks of fmi2DoStep (the one of the
/// `fmu-export` plumbing, which owns time and does every check).
pub use fmu_export::TIME_TOLERANCE;

/// Value references, as the variable table ([`description`]) hands them out from
/// `plant::interface` (Reals and Integers separately, each densely from 0: the
/// inputs, the outputs, then the parameters). The tests check them.
pub mod vr {
    /// Input τ1.
    pub const TAU1: u32 = 0;
    /// Input τ2 (disturbance on joint 2).
    pub const TAU2_DISTURBANCE: u32 = 1;
    /// Output θ1; θ2, θ̇1, θ̇2 follow.
    pub const THETA1: u32 = 2;
    /// Output energy.
    pub const ENERGY: u32 = 6;
}

/// The semantics (HTML) for documentation/index.html.
pub const SEMANTICS: &str = r#"<h2>Semantics</h2>
<p>The Pendubot of the paper (model (1), the Coriolis matrix of ERRATA.md, optional viscous and
Coulomb friction). <code>fmi2DoStep(t, h)</code> integrates it over h with classical RK4 in
<code>substeps</code> sub-steps, the inputs <code>tau1</code> (through the actuator's <code>torque_limit</code>,
0: none) and <code>tau2_disturbance</code> held over the step: the integrator of the project's plant crate,
so that a master stepping at 1 ms reproduces <code>pendubot run</code> to the bit. Any finite h &gt; 0 is
accepted, in one step; currentCommunicationPoint must be the plant's time (startTime, then t + h of the
last step), and a step may not end past the stopTime of <code>fmi2SetupExperiment</code>, if one is given.
Time tolerance: a time point is accepted when it is within 1e-9 &middot; max(|t|, h) of the plant's time
(or of stopTime), never more than h/4. The outputs are the state after the last step and its total
energy; they do not depend on the inputs directly.</p>
<p>With the controller FMU PendubotADRC, in the order of its lockstep semantics, at each t_k: read
<code>theta1</code>, <code>theta2</code> here and set them there; get <code>tau1</code> there and set it here
(with the disturbance); then step both.</p>
<p>A non-finite input, or a step that would make the state non-finite, is <code>fmi2Error</code> with a
message; the state does not advance. Parameters take effect at <code>fmi2ExitInitializationMode</code>.</p>
"#;

/// The variable table of `PendubotPlant`, derived from `plant::interface`. Start
/// values are the plant crate's defaults.
pub fn description() -> ModelDescription {
    let config = PlantConfig::default();
    let mut table = VariableTable::new();
    for signal in &INPUTS {
        table.input(signal, 0.0);
    }
    for signal in &OUTPUTS {
        table.output(signal, &[]);
    }
    table.parameters(&PARAMETERS, &config);
    let variables = table.into_variables();
    ModelDescription {
        model_name: "PendubotPlant",
        model_identifier: "PendubotPlant",
        description: "The Pendubot of Ramirez-Neria et al. (IEEE Access 2021): model (1), RK4",
        units: vec![
            units::RAD,
            units::RAD_PER_S,
            units::N_M,
            units::N_M_S_PER_RAD,
            units::J,
            units::KG,
            units::M,
            units::KG_M2,
            units::M_PER_S2,
        ],
        log_categories: fmu_export::LOG_CATEGORIES.to_vec(),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            // The paper's experiment, as the controller FMU's.
            stop_time: 50.0,
            step_size: 0.001,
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

/// The plant's configuration from the parameter values; an error names the
/// variable.
pub fn config_from(values: &Values) -> Result<PlantConfig, ModelError> {
    let c = table::config_from(&PARAMETERS, &description(), values)?;
    c.validate("plant").map_err(|e| table::named(&PARAMETERS, &e))?;
    Ok(c)
}

#[derive(Debug, Clone)]
struct Running {
    plant: Plant,
}

/// The `PendubotPlant` model: nothing until initialised, then a
/// [`plant::Plant`] (its time is the plumbing's).
#[derive(Debug, Default)]
pub struct PlantModel {
    running: Option<Running>,
}

/// The dynamic state saved in an FMU state: [θ1, θ2, θ̇1, θ̇2] (the time is saved
/// by the plumbing).
pub type PlantState = Option<[f64; 4]>;

impl Model for PlantModel {
    type State = PlantState;
    /// 2: the time moved to the plumbing's part of the FMU state (version 1 was
    /// the state and the time).
    const STATE_VERSION: u32 = 2;

    fn description() -> ModelDescription {
        description()
    }

    fn new() -> Self {
        Self::default()
    }

    fn initialize(&mut self, values: &Values) -> Result<(), ModelError> {
        let config = config_from(values)?;
        let plant = Plant::new(config).map_err(|e| ModelError(e.to_string()))?;
        // No output may be non-finite: the energy of the initial state is the one
        // that can overflow with parameters and rates in range.
        let energy = plant.energy();
        if !energy.is_finite() {
            return Err(ModelError(format!(
                "the initial state and parameters give a non-finite output `energy` ({energy})"
            )));
        }
        self.running = Some(Running { plant });
        Ok(())
    }

    /// None: any step h > 0 is integrated in one [`Model::do_step`].
    fn sample_period(&self) -> Option<f64> {
        None
    }

    fn calculate_outputs(&mut self, values: &mut Values) -> Result<(), Unavailable> {
        let run = self.running.as_ref().ok_or_else(|| Unavailable {
            message: "the plant is not built".into(),
            outputs: (vr::THETA1..=vr::ENERGY).collect(),
        })?;
        let x = run.plant.state();
        let r = &mut values.real;
        r[vr::THETA1 as usize..vr::THETA1 as usize + 4].copy_from_slice(x);
        r[vr::ENERGY as usize] = run.plant.energy();
        Ok(())
    }

    /// Integrates over `h` (positive and finite: the plumbing has checked it, and
    /// the time) with the inputs held. On error nothing changes.
    fn do_step(&mut self, values: &Values, h: f64) -> Result<(), ModelError> {
        let run = self
            .running
            .as_mut()
            .ok_or_else(|| ModelError("the plant is not built".into()))?;
        let tau1 = values.real[vr::TAU1 as usize];
        let tau2 = values.real[vr::TAU2_DISTURBANCE as usize];
        for (name, v) in [("tau1", tau1), ("tau2_disturbance", tau2)] {
            if !v.is_finite() {
                return Err(ModelError(format!(
                    "input `{name}` is not finite ({v}): the state does not advance"
                )));
            }
        }
        let before = *run.plant.state();
        run.plant.advance(tau1, tau2, h);
        if !(run.plant.state().iter().all(|v| v.is_finite()) && run.plant.energy().is_finite()) {
            run.plant.set_state(before);
            return Err(ModelError(format!(
                "the step over {h} s makes the state or the output `energy` non-finite; the state \
                 does not advance"
            )));
        }
        Ok(())
    }

    fn save(&self) -> Self::State {
        self.running.as_ref().map(|r| *r.plant.state())
    }

    fn restore(&mut self, _values: &Values, state: &Self::State) -> Result<(), ModelError> {
        match (self.running.as_mut(), state) {
            (Some(run), Some(x)) => {
                if !x.iter().all(|v| v.is_finite()) {
                    return Err(ModelError("the FMU state is not finite".into()));
                }
                run.plant.set_state(*x);
                Ok(())
            }
            (None, None) => Ok(()),
            _ => Err(ModelError(
                "the FMU state does not match whether the plant is built".into(),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn the_table_is_consistent_and_its_start_values_are_the_default_plant() {
        let md = description();
        md.check().unwrap();
        // The value references users have: unchanged by deriving them.
        for (name, vr) in [
            ("tau1", vr::TAU1),
            ("tau2_disturbance", vr::TAU2_DISTURBANCE),
            ("theta1", vr::THETA1),
            ("omega2", 5),
            ("energy", vr::ENERGY),
            ("m1", 7),
            ("viscous1", 16),
            ("coulomb2", 19),
            ("torque_limit", 21),
            ("theta1_initial", 22),
            ("omega2_initial", 25),
            ("substeps", 0),
        ] {
            assert_eq!(md.by_name(name).unwrap().value_reference, vr, "{name}");
        }
        let c = config_from(&Values::start(&md)).unwrap();
        assert_eq!(c, PlantConfig::default());
        assert_eq!(c.initial_state, [FRAC_PI_2, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn bad_parameters_name_the_variable() {
        let md = description();
        let vr_of = |name| md.by_name(name).unwrap().value_reference as usize;
        for (name, bad, want) in [
            ("viscous2", -1.0, "`viscous2`"),
            ("omega1_initial", f64::NAN, "`omega1_initial`"),
            ("m2", 0.0, "`m2`"),
            ("torque_limit", -1.0, "`torque_limit`"),
        ] {
            let mut v = Values::start(&md);
            v.real[vr_of(name)] = bad;
            assert!(config_from(&v).unwrap_err().0.contains(want), "{name}");
        }
        let mut v = Values::start(&md);
        v.integer[vr_of("substeps")] = -1;
        assert!(config_from(&v).unwrap_err().0.contains("`substeps`"));
    }

    #[test]
    fn the_model_takes_any_step_whole_and_keeps_no_time() {
        let md = description();
        let mut values = Values::start(&md);
        let mut model = PlantModel::new();
        model.initialize(&values).unwrap();
        assert_eq!(model.sample_period(), None);
        let mut reference = Plant::new(PlantConfig::default()).unwrap();
        values.real[vr::TAU1 as usize] = 0.2;
        for h in [1e-3, 0.5e-3, 0.0123] {
            model.do_step(&values, h).unwrap();
            reference.advance(0.2, 0.0, h);
            assert_eq!(model.save(), Some(*reference.state()), "{h}");
        }
        // A step that fails changes nothing.
        let before = model.save();
        values.real[vr::TAU2_DISTURBANCE as usize] = f64::NAN;
        let err = model.do_step(&values, 1e-3).unwrap_err();
        assert!(err.0.contains("`tau2_disturbance` is not finite"), "{}", err.0);
        assert_eq!(model.save(), before);
        // The state round trip (the time is the plumbing's).
        let mut other = PlantModel::new();
        other.initialize(&values).unwrap();
        other.restore(&values, &before).unwrap();
        assert_eq!(other.save(), before);
        assert!(other.restore(&values, &None).is_err());
    }
}
