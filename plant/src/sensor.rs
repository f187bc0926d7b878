//! Angle sensors: optional seeded Gaussian noise, then optional encoder
//! quantisation. Both off by default, so the controller sees the true angles.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use adrc::{ConfigError, Measurement};

/// Sensor settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Encoder resolution in counts per revolution (the rig's 2500); 0 turns the
    /// quantisation off. An angle reads as the nearest multiple of 2π/counts from the
    /// angle the encoder was zeroed at (the initial state).
    pub counts_per_revolution: u32,
    /// Standard deviation of the Gaussian noise on each angle (rad); 0 is off.
    pub noise_std: f64,
    /// Seed of the noise generator (ChaCha8): the same seed gives the same noise.
    pub seed: u64,
    /// Delay of both angle readings in samples: the reading at sample k is of the
    /// angles at sample k − delay_samples (the initial angles before that); 0 is
    /// off. Noise and quantisation act on the delayed angles.
    pub delay_samples: u32,
}

/// The longest sensor delay a configuration may ask for (samples).
pub const MAX_DELAY_SAMPLES: u32 = 100_000;

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            counts_per_revolution: 0,
            noise_std: 0.0,
            seed: 1,
            delay_samples: 0,
        }
    }
}

impl SensorConfig {
    /// Checks the values; `path` prefixes the key.
    pub fn validate(&self, path: &str) -> Result<(), ConfigError> {
        if !(self.noise_std.is_finite() && self.noise_std >= 0.0) {
            return Err(ConfigError::new(
                format!("{path}.noise_std"),
                "must be finite and not negative",
                self.noise_std,
            ));
        }
        if self.delay_samples > MAX_DELAY_SAMPLES {
            return Err(ConfigError::new(
                format!("{path}.delay_samples"),
                "must be at most 100000 (plant::sensor::MAX_DELAY_SAMPLES)",
                f64::from(self.delay_samples),
            ));
        }
        Ok(())
    }
}

/// The two angle sensors.
#[derive(Debug, Clone)]
pub struct Sensors {
    config: SensorConfig,
    zero: [f64; 2],
    rng: ChaCha8Rng,
    noise: Option<Normal<f64>>,
    /// The last `delay_samples` true angles, oldest first.
    delayed: std::collections::VecDeque<[f64; 2]>,
}

impl Sensors {
    /// Sensors zeroed at `zero` = the initial [θ1, θ2].
    pub fn new(config: SensorConfig, zero: [f64; 2]) -> Self {
        let noise =
            (config.noise_std > 0.0).then(|| Normal::new(0.0, config.noise_std).expect("validated std"));
        Self {
            config,
            zero,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            noise,
            delayed: std::iter::repeat_n(zero, config.delay_samples as usize).collect(),
        }
    }

    /// Reads the true angles `[θ1, θ2]`.
    pub fn measure(&mut self, angles: [f64; 2]) -> Measurement {
        let mut m = angles;
        if self.config.delay_samples > 0 {
            self.delayed.push_back(angles);
            m = self.delayed.pop_front().expect("delay_samples + 1 entries");
        }
        if let Some(noise) = &self.noise {
            for v in &mut m {
                *v += noise.sample(&mut self.rng);
            }
        }
        if self.config.counts_per_revolution > 0 {
            let quantum = std::f64::consts::TAU / f64::from(self.config.counts_per_revolution);
            for (v, z) in m.iter_mut().zip(self.zero) {
                *v = z + ((*v - z) / quantum).round() * quantum;
            }
        }
        Measurement {
            theta1: m[0],
            theta2: m[1],
        }
    }
}
