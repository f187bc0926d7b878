//! The simulated Pendubot: the model, its state, the actuator's torque limit and
//! the integrator settings.

use std::f64::consts::FRAC_PI_2;

use serde::{Deserialize, Serialize};

use adrc::{ConfigError, PhysicalParams};

use crate::integrator::rk4;
use crate::model::{Friction, Pendubot, State};

/// Settings of the bundled plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// The true physical parameters (by default equal to the controller's model).
    pub params: PhysicalParams,
    /// Joint friction (off by default).
    pub friction: Friction,
    /// RK4 sub-steps per sample.
    pub substeps: u32,
    /// Actuator saturation (N·m): |τ1| ≤ limit; `None` is no limit.
    pub torque_limit: Option<f64>,
    /// Initial [θ1, θ2, θ̇1, θ̇2]; by default at rest upright, [π/2, 0, 0, 0].
    pub initial_state: State,
}

/// Default RK4 sub-steps per 1 ms sample. With 4 the angles differ from a run with
/// ten times as many sub-steps by about 1e-12 rad over the experiment (the test
/// requires < 1e-9), and the energy of a free swing drifts by about 6e-12 in 10 s;
/// BENCHMARKS.md gives the cost of each choice.
pub const DEFAULT_SUBSTEPS: u32 = 4;

/// Most RK4 sub-steps per sample a configuration may ask for. Past about ten the
/// integration error is at rounding level already; the bound keeps a typo (say
/// 4 000 000) from turning every 1 ms step into seconds of work, and 1000 sub-steps
/// still run faster than real time (about 0.25 ms per sample).
pub const MAX_SUBSTEPS: u32 = 1000;

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            params: PhysicalParams::default(),
            friction: Friction::default(),
            substeps: DEFAULT_SUBSTEPS,
            torque_limit: None,
            initial_state: [FRAC_PI_2, 0.0, 0.0, 0.0],
        }
    }
}

impl PlantConfig {
    /// Checks every value; `path` prefixes the key.
    pub fn validate(&self, path: &str) -> Result<(), ConfigError> {
        // Every parameter in its declared range (plant::interface), first.
        crate::interface::check(self).map_err(|e| match e.key.strip_prefix("plant.") {
            Some(rest) if path != "plant" => ConfigError {
                key: format!("{path}.{rest}"),
                ..e
            },
            _ => e,
        })?;
        self.params.validate(&format!("{path}.params"))?;
        let f = &self.friction;
        for (name, v) in [
            ("viscous[0]", f.viscous[0]),
            ("viscous[1]", f.viscous[1]),
            ("coulomb[0]", f.coulomb[0]),
            ("coulomb[1]", f.coulomb[1]),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::new(
                    format!("{path}.friction.{name}"),
                    "must be finite and not negative",
                    v,
                ));
            }
        }
        if !(f.coulomb_velocity.is_finite() && f.coulomb_velocity > 0.0) {
            return Err(ConfigError::new(
                format!("{path}.friction.coulomb_velocity"),
                "must be positive and finite",
                f.coulomb_velocity,
            ));
        }
        if !(1..=MAX_SUBSTEPS).contains(&self.substeps) {
            return Err(ConfigError::new(
                format!("{path}.substeps"),
                "must be from 1 to 1000 (plant::MAX_SUBSTEPS)",
                f64::from(self.substeps),
            ));
        }
        if let Some(limit) = self.torque_limit {
            if limit.is_nan() || limit <= 0.0 {
                return Err(ConfigError::new(
                    format!("{path}.torque_limit"),
                    "must be positive",
                    limit,
                ));
            }
        }
        for (i, v) in self.initial_state.iter().enumerate() {
            if !v.is_finite() {
                return Err(ConfigError::new(
                    format!("{path}.initial_state[{i}]"),
                    "must be finite",
                    *v,
                ));
            }
        }
        Ok(())
    }
}

/// A Pendubot being simulated.
#[derive(Debug, Clone)]
pub struct Plant {
    model: Pendubot,
    config: PlantConfig,
    state: State,
}

impl Plant {
    /// A plant at its initial state. The configuration is checked first.
    pub fn new(config: PlantConfig) -> Result<Self, ConfigError> {
        config.validate("plant")?;
        Ok(Self {
            model: Pendubot::new(&config.params, config.friction),
            state: config.initial_state,
            config,
        })
    }

    /// The model.
    pub fn model(&self) -> &Pendubot {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// The current state [θ1, θ2, θ̇1, θ̇2].
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Replaces the state.
    pub fn set_state(&mut self, state: State) {
        self.state = state;
    }

    /// The true angles [θ1, θ2].
    pub fn angles(&self) -> [f64; 2] {
        [self.state[0], self.state[1]]
    }

    /// The total energy of the current state (J).
    pub fn energy(&self) -> f64 {
        self.model.energy(&self.state)
    }

    /// The torque the actuator delivers for a command `tau1` (its saturation).
    pub fn actuator_torque(&self, tau1: f64) -> f64 {
        match self.config.torque_limit {
            Some(limit) => tau1.clamp(-limit, limit),
            None => tau1,
        }
    }

    /// Advances `h` seconds with the commanded `tau1` (through the actuator) and the
    /// disturbance `tau2` on joint 2, both held over the interval.
    pub fn advance(&mut self, tau1: f64, tau2: f64, h: f64) {
        let applied = self.actuator_torque(tau1);
        rk4(
            &self.model,
            &mut self.state,
            applied,
            tau2,
            h,
            self.config.substeps,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substeps_from_1_to_max() {
        for (n, ok) in [
            (0, false),
            (1, true),
            (MAX_SUBSTEPS, true),
            (MAX_SUBSTEPS + 1, false),
        ] {
            let config = PlantConfig {
                substeps: n,
                ..PlantConfig::default()
            };
            let result = config.validate("plant");
            assert_eq!(result.is_ok(), ok, "{n}: {result:?}");
            if let Err(e) = result {
                assert_eq!(e.key, "plant.substeps");
            }
        }
    }
}
