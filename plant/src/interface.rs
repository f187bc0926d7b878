//! The plant's interface, declared once, with the types of `adrc::interface`:
//! the signals of the plant FMU and every parameter of [`PlantConfig`] (the
//! `[plant]` table of `--config`, the plant FMU's parameters).

use adrc::interface::{Kind, Parameter, Range, Signal, Value, MAX_ABS_ANGLE, TORQUE_LIMIT};
use adrc::ConfigError;

use crate::plant::{PlantConfig, MAX_SUBSTEPS};

/// The range of a viscous friction coefficient (N·m·s/rad).
pub const VISCOUS: Range = Range::closed(0.0, 100.0);
/// The range of a Coulomb friction torque (N·m).
pub const COULOMB: Range = Range::closed(0.0, 1000.0);
/// The range of the rate over which the Coulomb term is smoothed (rad/s).
pub const COULOMB_VELOCITY: Range = Range::closed(1e-6, 1000.0);
/// The range of an initial angle (rad): what a measurement may be.
pub const ANGLE: Range = Range::closed(-MAX_ABS_ANGLE, MAX_ABS_ANGLE);
/// The range of an initial rate (rad/s).
pub const RATE: Range = Range::closed(-1000.0, 1000.0);

/// The range of each factor of `[plant] beta_scale` (the robustness suite's
/// model mismatch).
pub const BETA_SCALE: Range = Range::positive(100.0);
/// The range of `[plant] rotor_inertia`, added to joint 1 (kg·m²).
pub const ROTOR_INERTIA: Range = Range::closed(0.0, 100.0);
/// The range of `[plant] torque_noise_std`, Gaussian noise on τ1 (N·m).
pub const TORQUE_NOISE_STD: Range = Range::closed(0.0, 1000.0);
/// The range of `[plant] torque_response` r (applied τ = last + r·(commanded − last)).
pub const TORQUE_RESPONSE: Range = Range::positive(10.0);

/// The plant's inputs: the torques held over a step.
pub const INPUTS: [Signal; 2] = [
    Signal {
        name: "tau1",
        unit: "N.m",
        description: "Torque on joint 1, held over the step",
    },
    Signal {
        name: "tau2_disturbance",
        unit: "N.m",
        description: "Disturbance torque on joint 2 (the pushes on link 2), held over the step",
    },
];

/// The plant's outputs: the state [θ1, θ2, θ̇1, θ̇2] and the energy.
pub const OUTPUTS: [Signal; 5] = [
    Signal {
        name: "theta1",
        unit: "rad",
        description: "Angle of link 1 from the horizontal",
    },
    Signal {
        name: "theta2",
        unit: "rad",
        description: "Angle of link 2 relative to link 1",
    },
    Signal {
        name: "omega1",
        unit: "rad/s",
        description: "Rate of theta1",
    },
    Signal {
        name: "omega2",
        unit: "rad/s",
        description: "Rate of theta2",
    },
    Signal {
        name: "energy",
        unit: "J",
        description: "Total energy: kinetic plus potential",
    },
];

fn real(v: Value) -> f64 {
    v.real().unwrap_or(f64::NAN)
}

/// A Real row of [`PlantConfig`] at `c.$place`.
macro_rules! row {
    ($key:literal, $name:literal, $unit:literal, $range:expr, $text:literal, |$c:ident| $place:expr) => {
        Parameter::<PlantConfig> {
            key: $key,
            aliases: &[],
            name: $name,
            kind: Kind::Real,
            unit: Some($unit),
            range: $range,
            description: $text,
            get: |$c: &PlantConfig| Value::Real($place),
            set: |$c: &mut PlantConfig, v| {
                $place = real(v);
                Ok(())
            },
        }
    };
}

const PHYSICAL: [Parameter<PlantConfig>; 9] =
    adrc::physical_parameter_rows!(PlantConfig, "plant.params", "", |c| c.params);

const OWN: [Parameter<PlantConfig>; 11] = [
    row!(
        "plant.friction.viscous[0]",
        "viscous1",
        "N.m.s/rad",
        VISCOUS,
        "Viscous friction of joint 1",
        |c| c.friction.viscous[0]
    ),
    row!(
        "plant.friction.viscous[1]",
        "viscous2",
        "N.m.s/rad",
        VISCOUS,
        "Viscous friction of joint 2",
        |c| c.friction.viscous[1]
    ),
    row!(
        "plant.friction.coulomb[0]",
        "coulomb1",
        "N.m",
        COULOMB,
        "Coulomb friction of joint 1",
        |c| c.friction.coulomb[0]
    ),
    row!(
        "plant.friction.coulomb[1]",
        "coulomb2",
        "N.m",
        COULOMB,
        "Coulomb friction of joint 2",
        |c| c.friction.coulomb[1]
    ),
    row!(
        "plant.friction.coulomb_velocity",
        "coulomb_velocity",
        "rad/s",
        COULOMB_VELOCITY,
        "Rate over which the Coulomb term is smoothed (tanh)",
        |c| c.friction.coulomb_velocity
    ),
    Parameter {
        key: "plant.torque_limit",
        aliases: &[],
        name: "torque_limit",
        kind: Kind::Real,
        unit: Some("N.m"),
        range: TORQUE_LIMIT,
        description: "Actuator saturation |tau1| <= torque_limit; 0: none",
        get: |c| Value::Real(c.torque_limit.unwrap_or(0.0)),
        set: |c, v| {
            let limit = real(v);
            TORQUE_LIMIT.check("plant.torque_limit", v)?;
            c.torque_limit = (limit > 0.0).then_some(limit);
            Ok(())
        },
    },
    row!(
        "plant.initial_state[0]",
        "theta1_initial",
        "rad",
        ANGLE,
        "Initial theta1 (upright: pi/2)",
        |c| c.initial_state[0]
    ),
    row!(
        "plant.initial_state[1]",
        "theta2_initial",
        "rad",
        ANGLE,
        "Initial theta2 (upright: 0)",
        |c| c.initial_state[1]
    ),
    row!(
        "plant.initial_state[2]",
        "omega1_initial",
        "rad/s",
        RATE,
        "Initial rate of theta1",
        |c| c.initial_state[2]
    ),
    row!(
        "plant.initial_state[3]",
        "omega2_initial",
        "rad/s",
        RATE,
        "Initial rate of theta2",
        |c| c.initial_state[3]
    ),
    Parameter {
        key: "plant.substeps",
        aliases: &[],
        name: "substeps",
        kind: Kind::Integer,
        unit: None,
        range: Range::Integers {
            min: 1,
            max: MAX_SUBSTEPS as i32,
        },
        description: "RK4 sub-steps per communication step, 1 to 1000",
        get: |c| Value::Integer(c.substeps as i32),
        set: |c, v| {
            let n = v.integer().unwrap_or(i32::MIN);
            c.substeps = u32::try_from(n).map_err(|_| {
                ConfigError::new(
                    "plant.substeps",
                    "must be from 1 to 1000 (plant::MAX_SUBSTEPS)",
                    n as f64,
                )
            })?;
            Ok(())
        },
    },
];

/// The number of parameters in [`PARAMETERS`].
pub const PARAMETER_COUNT: usize = PHYSICAL.len() + OWN.len();

/// Every parameter of the plant, in the order of the plant FMU's value
/// references (Reals, then Integers).
pub static PARAMETERS: [Parameter<PlantConfig>; PARAMETER_COUNT] = {
    let mut out = [PHYSICAL[0]; PARAMETER_COUNT];
    let mut i = 0;
    while i < PARAMETER_COUNT {
        out[i] = if i < PHYSICAL.len() {
            PHYSICAL[i]
        } else {
            OWN[i - PHYSICAL.len()]
        };
        i += 1;
    }
    out
};

/// Checks every parameter of `config` against its declared range; the error
/// names the first one outside (its `plant.` key).
pub fn check(config: &PlantConfig) -> Result<(), ConfigError> {
    adrc::interface::check(&PARAMETERS, config)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_and_lie_in_their_ranges() {
        let c = PlantConfig::default();
        let back = adrc::interface::from_values(&PARAMETERS, |p| (p.get)(&c)).unwrap();
        assert_eq!(back, c);
        for p in &PARAMETERS {
            assert!(p.range.contains((p.get)(&c)), "{}", p.name);
        }
    }

    /// Every declared range is what the checks do: a value just outside it is
    /// refused, by the row's `set` or by `PlantConfig::validate`, naming the row.
    #[test]
    fn the_declared_ranges_are_the_checks() {
        for p in &PARAMETERS {
            for bad in p.range.violations() {
                let mut c = PlantConfig::default();
                let key = match (p.set)(&mut c, bad) {
                    Err(e) => e.key,
                    Ok(()) => match c.validate("plant") {
                        Err(e) => e.key,
                        Ok(()) => panic!("{} = {bad:?} accepted", p.name),
                    },
                };
                assert!(p.answers_to(&key), "{} = {bad:?} refused as {key}", p.name);
            }
        }
    }

    #[test]
    fn the_checks_name_a_row() {
        let mut c = PlantConfig::default();
        c.friction.viscous[1] = -1.0;
        let e = c.validate("plant").unwrap_err();
        assert_eq!(
            adrc::interface::parameter_for_key(&PARAMETERS, &e.key)
                .unwrap()
                .name,
            "viscous2"
        );
        let mut c = PlantConfig::default();
        c.initial_state[2] = f64::NAN;
        let e = c.validate("plant").unwrap_err();
        assert_eq!(
            adrc::interface::parameter_for_key(&PARAMETERS, &e.key)
                .unwrap()
                .name,
            "omega1_initial"
        );
    }
}
