//! The simulated Pendubot: the model, its state, the actuator's torque limit and
//! the integrator settings.

use std::f64::consts::FRAC_PI_2;

use serde::{Deserialize, Serialize};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use adrc::interface::Value;
use adrc::{Betas, ConfigError, PhysicalParams};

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
    /// Factors on β1..β5 of `params` (model mismatch one β at a time); all 1 by
    /// default. Not in the plant's interface table (no plant-FMU parameter).
    pub beta_scale: [f64; 5],
    /// Inertia of a rotor on joint 1 (kg·m²), added to M11 (i.e. to β1); 0 by
    /// default. Not in the interface table.
    pub rotor_inertia: f64,
    /// Standard deviation of Gaussian noise added to the commanded τ1 each sample,
    /// before the response filter and the actuator limit (N·m); 0 is off. Not in
    /// the interface table.
    pub torque_noise_std: f64,
    /// Seed of the torque-noise generator (ChaCha8).
    pub torque_noise_seed: u64,
    /// Torque response r: the torque passed to the actuator limit is
    /// last + r·(commanded − last) each sample (RealAIGym's responsiveness); 1 is
    /// off (the commanded torque exactly). Not in the interface table.
    pub torque_response: f64,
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
            beta_scale: [1.0; 5],
            rotor_inertia: 0.0,
            torque_noise_std: 0.0,
            torque_noise_seed: 1,
            torque_response: 1.0,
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
        // The table holds the physical parameters, friction, sub-steps and the
        // initial state; what it cannot say is checked here.
        if let Some(limit) = self.torque_limit {
            if limit.is_nan() || limit <= 0.0 {
                return Err(ConfigError::new(
                    format!("{path}.torque_limit"),
                    "must be positive",
                    limit,
                ));
            }
        }
        use crate::interface::{BETA_SCALE, ROTOR_INERTIA, TORQUE_NOISE_STD, TORQUE_RESPONSE};
        for (i, v) in self.beta_scale.iter().enumerate() {
            BETA_SCALE.check(&format!("{path}.beta_scale[{i}]"), Value::Real(*v))?;
        }
        ROTOR_INERTIA.check(&format!("{path}.rotor_inertia"), Value::Real(self.rotor_inertia))?;
        TORQUE_NOISE_STD.check(
            &format!("{path}.torque_noise_std"),
            Value::Real(self.torque_noise_std),
        )?;
        TORQUE_RESPONSE.check(
            &format!("{path}.torque_response"),
            Value::Real(self.torque_response),
        )?;
        Ok(())
    }
}

impl PlantConfig {
    /// The plant's β1..β5: those of `params`, each scaled by `beta_scale`, with
    /// `rotor_inertia` added to β1 (M11 = β1 + β2 + 2β3 cos θ2 is the only entry a
    /// rotor on joint 1 changes). With the defaults, exactly `params.betas()`.
    pub fn betas(&self) -> Betas {
        let b = self.params.betas();
        if self.beta_scale == [1.0; 5] && self.rotor_inertia == 0.0 {
            return b;
        }
        let s = self.beta_scale;
        Betas {
            b1: b.b1 * s[0] + self.rotor_inertia,
            b2: b.b2 * s[1],
            b3: b.b3 * s[2],
            b4: b.b4 * s[3],
            b5: b.b5 * s[4],
        }
    }
}

/// A Pendubot being simulated.
#[derive(Debug, Clone)]
pub struct Plant {
    model: Pendubot,
    config: PlantConfig,
    state: State,
    /// The torque-noise generator, when the noise is on.
    torque_noise: Option<(ChaCha8Rng, Normal<f64>)>,
    /// The last torque out of the response filter (before the limit).
    last_torque: f64,
}

impl Plant {
    /// A plant at its initial state. The configuration is checked first.
    pub fn new(config: PlantConfig) -> Result<Self, ConfigError> {
        config.validate("plant")?;
        Ok(Self {
            model: Pendubot::from_betas(config.betas(), config.params.g, config.friction),
            state: config.initial_state,
            torque_noise: (config.torque_noise_std > 0.0).then(|| {
                (
                    ChaCha8Rng::seed_from_u64(config.torque_noise_seed),
                    Normal::new(0.0, config.torque_noise_std).expect("validated std"),
                )
            }),
            last_torque: 0.0,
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
        self.advance_disturbed(tau1, [0.0, tau2], h);
    }

    /// As [`Self::advance`], with disturbance torques on both joints: the
    /// commanded `tau1` gets the torque noise (if on), then the response filter (if
    /// r ≠ 1), then the actuator limit; `disturbance[0]` is added to joint 1 after
    /// the limit (a push, not the motor), `disturbance[1]` acts on joint 2. Returns
    /// the torque the actuator applied.
    pub fn advance_disturbed(&mut self, tau1: f64, disturbance: [f64; 2], h: f64) -> f64 {
        let mut command = tau1;
        if let Some((rng, normal)) = &mut self.torque_noise {
            command += normal.sample(rng);
        }
        if self.config.torque_response != 1.0 {
            command = self.last_torque + self.config.torque_response * (command - self.last_torque);
        }
        self.last_torque = command;
        let applied = self.actuator_torque(command);
        let mut joint1 = applied;
        if disturbance[0] != 0.0 {
            joint1 += disturbance[0];
        }
        let tau2 = disturbance[1];
        rk4(
            &self.model,
            &mut self.state,
            joint1,
            tau2,
            h,
            self.config.substeps,
        );
        applied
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
