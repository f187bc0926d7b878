//! `PendubotPlant`: the bundled Pendubot of the `plant` crate as an FMI 2.0
//! Co-Simulation model. fmi2DoStep(t, h) integrates model (1) over h with the
//! inputs held, by [`plant::Plant::advance`] (RK4 with `substeps` sub-steps), so a
//! master stepping it at 1 ms reproduces `pendubot run` to the bit.

use fmu::{Model, ModelError, Unavailable, Values};
use modeldesc::{Capabilities, DefaultExperiment, ModelDescription, Start, Variable};
use plant::{Friction, Plant, PlantConfig};

use crate::{physical, units};

/// Relative tolerance on the step size and the communication point (the one of the
/// `fmu` plumbing).
pub use fmu::TIME_TOLERANCE;

/// Value references (Reals, Integers separately, each densely from 0).
pub mod vr {
    /// Input τ1.
    pub const TAU1: u32 = 0;
    /// Input τ2 (disturbance on joint 2).
    pub const TAU2_DISTURBANCE: u32 = 1;
    /// Output θ1.
    pub const THETA1: u32 = 2;
    /// Output θ2.
    pub const THETA2: u32 = 3;
    /// Output θ̇1.
    pub const OMEGA1: u32 = 4;
    /// Output θ̇2.
    pub const OMEGA2: u32 = 5;
    /// Output energy.
    pub const ENERGY: u32 = 6;
    /// Physical parameters m1, l1, lc1, I1, m2, l2, lc2, I2, g: 7..=15.
    pub const M1: u32 = 7;
    /// Viscous friction of joints 1, 2: 16, 17.
    pub const VISCOUS1: u32 = 16;
    /// Coulomb friction of joints 1, 2: 18, 19.
    pub const COULOMB1: u32 = 18;
    /// Coulomb smoothing rate.
    pub const COULOMB_VELOCITY: u32 = 20;
    /// Actuator torque limit.
    pub const TORQUE_LIMIT: u32 = 21;
    /// Initial θ1, θ2, θ̇1, θ̇2: 22..=25.
    pub const THETA1_INITIAL: u32 = 22;
    /// Integer: RK4 sub-steps per step.
    pub const SUBSTEPS: u32 = 0;
}

const INITIAL: [(&str, &str, &str); 4] = [
    ("theta1_initial", "rad", "Initial theta1 (upright: pi/2)"),
    ("theta2_initial", "rad", "Initial theta2 (upright: 0)"),
    ("omega1_initial", "rad/s", "Initial rate of theta1"),
    ("omega2_initial", "rad/s", "Initial rate of theta2"),
];

/// The semantics (HTML) for documentation/index.html.
pub const SEMANTICS: &str = r#"<h2>Semantics</h2>
<p>The Pendubot of the paper (model (1), the Coriolis matrix of ERRATA.md, optional viscous and
Coulomb friction). <code>fmi2DoStep(t, h)</code> integrates it over h with classical RK4 in
<code>substeps</code> sub-steps, the inputs <code>tau1</code> (through the actuator's <code>torque_limit</code>,
0: none) and <code>tau2_disturbance</code> held over the step: the integrator of the project's plant crate,
so that a master stepping at 1 ms reproduces <code>pendubot run</code> to the bit. Any h &gt; 0 is accepted;
currentCommunicationPoint must be the plant's time (startTime plus the steps so far, within 1e-9
relative), and a step may not end past the stopTime of <code>fmi2SetupExperiment</code>, if one is given
(1e-9 relative). The outputs are the state after the last step and its total energy; they do not depend
on the inputs directly.</p>
<p>With the controller FMU PendubotADRC, in the order of its lockstep semantics, at each t_k: read
<code>theta1</code>, <code>theta2</code> here and set them there; get <code>tau1</code> there and set it here
(with the disturbance); then step both.</p>
<p>A non-finite input, or a step that would make the state non-finite, is <code>fmi2Error</code> with a
message; the state does not advance. Parameters take effect at <code>fmi2ExitInitializationMode</code>.</p>
"#;

/// The variable table of `PendubotPlant`: the ONE place its interface is declared.
/// Start values are the plant crate's defaults.
pub fn description() -> ModelDescription {
    let config = PlantConfig::default();
    let p = config.params;
    let f = config.friction;
    let real = |name, vr, v: f64| Variable::parameter(name, vr, Start::Real(v));
    let mut variables = vec![
        Variable::real_input("tau1", vr::TAU1, 0.0)
            .unit("N.m")
            .describe("Torque on joint 1, held over the step"),
        Variable::real_input("tau2_disturbance", vr::TAU2_DISTURBANCE, 0.0)
            .unit("N.m")
            .describe("Disturbance torque on joint 2 (the pushes on link 2), held over the step"),
        Variable::real_output("theta1", vr::THETA1, &[])
            .unit("rad")
            .describe("Angle of link 1 from the horizontal"),
        Variable::real_output("theta2", vr::THETA2, &[])
            .unit("rad")
            .describe("Angle of link 2 relative to link 1"),
        Variable::real_output("omega1", vr::OMEGA1, &[])
            .unit("rad/s")
            .describe("Rate of theta1"),
        Variable::real_output("omega2", vr::OMEGA2, &[])
            .unit("rad/s")
            .describe("Rate of theta2"),
        Variable::real_output("energy", vr::ENERGY, &[])
            .unit("J")
            .describe("Total energy: kinetic plus potential"),
    ];
    variables.extend(physical::variables(vr::M1, &p, ""));
    variables.extend([
        real("viscous1", vr::VISCOUS1, f.viscous[0])
            .unit("N.m.s/rad")
            .describe("Viscous friction of joint 1"),
        real("viscous2", vr::VISCOUS1 + 1, f.viscous[1])
            .unit("N.m.s/rad")
            .describe("Viscous friction of joint 2"),
        real("coulomb1", vr::COULOMB1, f.coulomb[0])
            .unit("N.m")
            .describe("Coulomb friction of joint 1"),
        real("coulomb2", vr::COULOMB1 + 1, f.coulomb[1])
            .unit("N.m")
            .describe("Coulomb friction of joint 2"),
        real("coulomb_velocity", vr::COULOMB_VELOCITY, f.coulomb_velocity)
            .unit("rad/s")
            .describe("Rate over which the Coulomb term is smoothed (tanh)"),
        real(
            "torque_limit",
            vr::TORQUE_LIMIT,
            config.torque_limit.unwrap_or(0.0),
        )
        .unit("N.m")
        .describe("Actuator saturation |tau1| <= torque_limit; 0: none"),
    ]);
    for (i, ((name, unit, text), value)) in INITIAL.iter().zip(config.initial_state).enumerate() {
        variables.push(
            real(name, vr::THETA1_INITIAL + i as u32, value)
                .unit(unit)
                .describe(*text),
        );
    }
    variables.push(
        Variable::parameter("substeps", vr::SUBSTEPS, Start::Integer(config.substeps as i32)).describe(
            format!(
                "RK4 sub-steps per communication step, 1 to {}",
                plant::MAX_SUBSTEPS
            ),
        ),
    );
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
        log_categories: fmu::LOG_CATEGORIES.to_vec(),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 10.0,
            step_size: 0.001,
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

/// The plant's configuration from the parameter values; an error names the
/// variable.
pub fn config_from(values: &Values) -> Result<PlantConfig, ModelError> {
    let r = &values.real;
    let mut c = PlantConfig::default();
    let base = vr::M1 as usize;
    let p = &mut c.params;
    *p = physical::from_values(&r[base..base + 9]);
    let v = vr::VISCOUS1 as usize;
    let co = vr::COULOMB1 as usize;
    c.friction = Friction {
        viscous: [r[v], r[v + 1]],
        coulomb: [r[co], r[co + 1]],
        coulomb_velocity: r[vr::COULOMB_VELOCITY as usize],
    };
    let limit = r[vr::TORQUE_LIMIT as usize];
    if !(limit.is_finite() && limit >= 0.0) {
        return Err(ModelError(format!(
            "parameter `torque_limit` must be finite and not negative (0: none), got {limit}"
        )));
    }
    c.torque_limit = (limit > 0.0).then_some(limit);
    let i = vr::THETA1_INITIAL as usize;
    c.initial_state = [r[i], r[i + 1], r[i + 2], r[i + 3]];
    let substeps = values.integer[vr::SUBSTEPS as usize];
    let Some(substeps) = u32::try_from(substeps)
        .ok()
        .filter(|n| (1..=plant::MAX_SUBSTEPS).contains(n))
    else {
        return Err(ModelError(format!(
            "parameter `substeps` must be from 1 to {}, got {substeps}",
            plant::MAX_SUBSTEPS
        )));
    };
    c.substeps = substeps;
    c.validate("plant").map_err(|e| {
        let key = e.key.rsplit('.').next().unwrap_or(&e.key).to_owned();
        let name = match key.as_str() {
            "viscous[0]" => "viscous1".to_owned(),
            "viscous[1]" => "viscous2".to_owned(),
            "coulomb[0]" => "coulomb1".to_owned(),
            "coulomb[1]" => "coulomb2".to_owned(),
            k if k.starts_with("initial_state[") => {
                INITIAL[k[14..15].parse::<usize>().unwrap_or(0)].0.to_owned()
            }
            k => k.to_owned(),
        };
        ModelError(format!("parameter `{name}` {} (got {})", e.message, e.value))
    })?;
    Ok(c)
}

#[derive(Debug, Clone)]
struct Running {
    plant: Plant,
    time: f64,
}

/// The `PendubotPlant` model: nothing until initialised, then a
/// [`plant::Plant`] and its time.
#[derive(Debug, Default)]
pub struct PlantModel {
    running: Option<Running>,
}

/// The dynamic state saved in an FMU state: [θ1, θ2, θ̇1, θ̇2] and the time.
pub type PlantState = Option<([f64; 4], f64)>;

impl Model for PlantModel {
    type State = PlantState;
    const STATE_VERSION: u32 = 1;

    fn description() -> ModelDescription {
        description()
    }

    fn new() -> Self {
        Self::default()
    }

    fn initialize(&mut self, values: &Values, start_time: f64) -> Result<(), ModelError> {
        let config = config_from(values)?;
        let plant = Plant::new(config).map_err(|e| ModelError(e.to_string()))?;
        self.running = Some(Running {
            plant,
            time: start_time,
        });
        Ok(())
    }

    fn calculate_outputs(&mut self, values: &mut Values) -> Result<(), Unavailable> {
        let run = self.running.as_ref().ok_or_else(|| Unavailable {
            message: "the plant is not built".into(),
            outputs: vec![vr::THETA1, vr::THETA2, vr::OMEGA1, vr::OMEGA2, vr::ENERGY],
        })?;
        let x = run.plant.state();
        let r = &mut values.real;
        r[vr::THETA1 as usize..vr::THETA1 as usize + 4].copy_from_slice(x);
        r[vr::ENERGY as usize] = run.plant.energy();
        Ok(())
    }

    fn do_step(&mut self, values: &Values, t: f64, h: f64) -> Result<(), ModelError> {
        let run = self
            .running
            .as_mut()
            .ok_or_else(|| ModelError("the plant is not built".into()))?;
        let off = (t - run.time).abs();
        if off.is_nan() || off > TIME_TOLERANCE * run.time.abs().max(h.abs()).max(1e-9) {
            return Err(ModelError(format!(
                "currentCommunicationPoint {t} is not the plant's time {} s",
                run.time
            )));
        }
        if !h.is_finite() || h <= 0.0 {
            return Err(ModelError(format!(
                "communicationStepSize {h} must be positive and finite"
            )));
        }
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
        if !run.plant.state().iter().all(|v| v.is_finite()) {
            run.plant.set_state(before);
            return Err(ModelError(format!(
                "the step from t = {t} s over {h} s makes the state non-finite; the state does not advance"
            )));
        }
        run.time = t + h;
        Ok(())
    }

    fn time(&self) -> f64 {
        self.running.as_ref().map_or(0.0, |r| r.time)
    }

    fn save(&self) -> Self::State {
        self.running.as_ref().map(|r| (*r.plant.state(), r.time))
    }

    fn restore(&mut self, _values: &Values, state: &Self::State) -> Result<(), ModelError> {
        match (self.running.as_mut(), state) {
            (Some(run), Some((x, time))) => {
                if !(x.iter().all(|v| v.is_finite()) && time.is_finite()) {
                    return Err(ModelError("the FMU state is not finite".into()));
                }
                run.plant.set_state(*x);
                run.time = *time;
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
        assert_eq!(
            md.by_name("omega2_initial").unwrap().value_reference,
            vr::THETA1_INITIAL + 3
        );
        let c = config_from(&Values::start(&md)).unwrap();
        assert_eq!(c, PlantConfig::default());
        assert_eq!(c.initial_state, [FRAC_PI_2, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn bad_parameters_name_the_variable() {
        let md = description();
        let mut v = Values::start(&md);
        v.real[vr::VISCOUS1 as usize + 1] = -1.0;
        assert!(config_from(&v).unwrap_err().0.contains("`viscous2`"));
        let mut v = Values::start(&md);
        v.real[vr::THETA1_INITIAL as usize + 2] = f64::NAN;
        assert!(config_from(&v).unwrap_err().0.contains("`omega1_initial`"));
        let mut v = Values::start(&md);
        v.real[vr::M1 as usize + 4] = 0.0;
        assert!(config_from(&v).unwrap_err().0.contains("`m2`"));
    }
}
