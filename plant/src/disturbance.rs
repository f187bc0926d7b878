//! Disturbance torques on joint 2: the pushes on link 2 of Section V, modelled
//! as rectangular pulses (ERRATA.md).

use serde::{Deserialize, Serialize};

use adrc::ConfigError;

/// A rectangular torque pulse on joint 2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pulse {
    /// Start time (s).
    pub start: f64,
    /// Length (s).
    pub duration: f64,
    /// Torque (N·m).
    pub torque: f64,
}

/// The pulses of ERRATA.md: +0.05 N·m for 0.2 s from 22 s, −0.05 N·m for 0.2 s from
/// 30 s.
pub fn paper_pulses() -> Vec<Pulse> {
    vec![
        Pulse {
            start: 22.0,
            duration: 0.2,
            torque: 0.05,
        },
        Pulse {
            start: 30.0,
            duration: 0.2,
            torque: -0.05,
        },
    ]
}

/// The disturbance torque on joint 2 at time `t`: the sum of the pulses active at
/// `t` (a pulse covers [start, start + duration)).
pub fn torque_at(pulses: &[Pulse], t: f64) -> f64 {
    pulses
        .iter()
        .filter(|p| t >= p.start && t < p.start + p.duration)
        .map(|p| p.torque)
        .sum()
}

/// Checks every pulse; `path` prefixes the key.
pub fn validate(pulses: &[Pulse], path: &str) -> Result<(), ConfigError> {
    for (i, p) in pulses.iter().enumerate() {
        for (name, v) in [("start", p.start), ("duration", p.duration), ("torque", p.torque)] {
            if !v.is_finite() {
                return Err(ConfigError::new(
                    format!("{path}[{i}].{name}"),
                    "must be finite",
                    v,
                ));
            }
        }
        if p.duration <= 0.0 {
            return Err(ConfigError::new(
                format!("{path}[{i}].duration"),
                "must be positive",
                p.duration,
            ));
        }
    }
    Ok(())
}
