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

/// A Gaussian torque pulse on joint 1 or 2: amplitude·exp(−(t − center)²/(2σ²)),
/// evaluated at each sample instant and held over the sample (as RealAIGym's
/// perturbation arrays).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianPulse {
    /// The joint it acts on: 1 or 2.
    pub joint: u8,
    /// Time of its peak (s).
    pub center: f64,
    /// Width σ (s).
    pub sigma: f64,
    /// Peak torque (N·m), signed.
    pub amplitude: f64,
}

/// The torques [joint 1, joint 2] of the Gaussian pulses at time `t`; a pulse is
/// cut off beyond 6σ from its centre (below 1.6e-8 of its peak).
pub fn gaussian_torque_at(pulses: &[GaussianPulse], t: f64) -> [f64; 2] {
    let mut tau = [0.0; 2];
    for p in pulses {
        let x = (t - p.center) / p.sigma;
        if x.abs() <= 6.0 {
            tau[usize::from(p.joint == 2)] += p.amplitude * (-0.5 * x * x).exp();
        }
    }
    tau
}

/// Checks every Gaussian pulse; `path` prefixes the key.
pub fn validate_gaussian(pulses: &[GaussianPulse], path: &str) -> Result<(), ConfigError> {
    for (i, p) in pulses.iter().enumerate() {
        if !(p.joint == 1 || p.joint == 2) {
            return Err(ConfigError::new(
                format!("{path}[{i}].joint"),
                "must be 1 or 2",
                f64::from(p.joint),
            ));
        }
        for (name, v) in [
            ("center", p.center),
            ("sigma", p.sigma),
            ("amplitude", p.amplitude),
        ] {
            if !v.is_finite() {
                return Err(ConfigError::new(
                    format!("{path}[{i}].{name}"),
                    "must be finite",
                    v,
                ));
            }
        }
        if p.sigma <= 0.0 {
            return Err(ConfigError::new(
                format!("{path}[{i}].sigma"),
                "must be positive",
                p.sigma,
            ));
        }
    }
    Ok(())
}

/// The ranges of a random perturbation profile ([`random_profile`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileRanges {
    /// Pulses per joint.
    pub per_joint: usize,
    /// Window of the centres (s).
    pub window: [f64; 2],
    /// Least distance between two centres on the same joint (s).
    pub min_distance: f64,
    /// Range of σ (s).
    pub sigma: [f64; 2],
    /// Range of |amplitude| on joint 1 and on joint 2 (N·m).
    pub amplitude: [[f64; 2]; 2],
}

/// A seeded random profile of Gaussian pulses (RealAIGym's
/// `get_random_gauss_perturbation_array`): for each joint, `per_joint` centres
/// uniform in the window at least `min_distance` apart (redrawn until they are),
/// σ and |amplitude| uniform in their ranges, the sign ±1 with equal chance. The
/// same seed gives the same profile.
pub fn random_profile(seed: u64, ranges: &ProfileRanges) -> Vec<GaussianPulse> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut pulses = Vec::new();
    for joint in [1u8, 2] {
        let mut centres: Vec<f64> = Vec::new();
        let mut tries = 0;
        while centres.len() < ranges.per_joint {
            let c = rng.random_range(ranges.window[0]..ranges.window[1]);
            tries += 1;
            if tries > 10_000 || centres.iter().all(|d| (c - d).abs() >= ranges.min_distance) {
                centres.push(c);
            }
        }
        let amp = ranges.amplitude[usize::from(joint == 2)];
        for center in centres {
            let sigma = rng.random_range(ranges.sigma[0]..ranges.sigma[1]);
            let magnitude = rng.random_range(amp[0]..amp[1]);
            let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            pulses.push(GaussianPulse {
                joint,
                center,
                sigma,
                amplitude: sign * magnitude,
            });
        }
    }
    pulses
}
