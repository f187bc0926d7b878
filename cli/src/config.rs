//! The experiment's configuration: the `--config` TOML file and the flags that
//! override it.

use std::path::Path;

use lockstep::ExperimentConfig;

/// Reads a TOML file of [`ExperimentConfig`]'s tables. Unknown keys and values of
/// the wrong type are errors that name the key and its line.
pub fn load(path: &Path) -> Result<ExperimentConfig, String> {
    let text =
        std::fs::read_to_string(path).map_err(|e| format!("cannot read config {}: {e}", path.display()))?;
    parse(&text).map_err(|e| format!("config {}: {e}", path.display()))
}

/// The most samples a run may have: its trace is kept in memory (80 bytes a
/// sample) and written out (about 200 bytes a sample), so 10^7 samples is about
/// 0.8 GB and 2 GB; at the default 1 ms, 10^4 s.
pub const MAX_SAMPLES: u64 = 10_000_000;

/// The range of `--duration` (s): from the shortest sample time (1 µs) to the
/// latest schedule time (10^7 s); [`check_length`] then bounds the samples.
pub const DURATION_RANGE: (f64, f64) = (1e-6, 1e7);

/// Reads `--duration`: a number of seconds in [`DURATION_RANGE`].
pub fn parse_duration(text: &str) -> Result<f64, String> {
    let (min, max) = DURATION_RANGE;
    match text.trim().parse::<f64>() {
        Ok(d) if (min..=max).contains(&d) => Ok(d),
        _ => Err(format!(
            "must be a number of seconds from {min} to {max}, got {text:?}"
        )),
    }
}

/// Checks that the run has 1 to [`MAX_SAMPLES`] samples (`experiment.duration`,
/// from the file or `--duration`, over `controller.sample_time`); the error names
/// both.
pub fn check_length(config: &ExperimentConfig) -> Result<(), String> {
    let d = config.experiment.duration;
    let ts = config.controller.sample_time;
    let samples = d / ts;
    if (0.5..=MAX_SAMPLES as f64).contains(&samples.round()) {
        Ok(())
    } else {
        Err(format!(
            "experiment.duration (--duration): {d:?} s is {samples:.3e} samples of {ts:?} s; a run has 1 to \
             {MAX_SAMPLES} samples ({} s at this sample time)",
            MAX_SAMPLES as f64 * ts
        ))
    }
}

/// Parses the TOML text of a configuration.
pub fn parse(text: &str) -> Result<ExperimentConfig, String> {
    toml::from_str(text).map_err(|e| e.to_string())
}

/// The configuration with every default written out, as TOML (`pendubot config`).
pub fn defaults_toml() -> String {
    let mut config = ExperimentConfig::default();
    config.trajectory = Some(config.schedule());
    let body = toml::to_string_pretty(&config).expect("the default configuration serialises");
    format!(
        "# Every parameter of `pendubot run` with its default (SI units, angles in rad).\n\
         # Omitted keys keep their defaults. [trajectory] omitted: the paper's schedule for\n\
         # [controller.model]. Optional keys not shown: plant.torque_limit and\n\
         # controller.torque_limit (N·m, no limit when absent).\n\n{body}"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_outside_their_range_are_refused() {
        for good in ["50", "0.001", "1e-6", "1e7"] {
            assert!(parse_duration(good).is_ok(), "{good}");
        }
        for bad in ["NaN", "inf", "-inf", "1e30", "-1", "0", "1e-300", "", "fifty"] {
            let e = parse_duration(bad).unwrap_err();
            assert!(e.contains("must be a number of seconds from"), "{bad}: {e}");
        }
    }

    #[test]
    fn a_run_has_one_to_max_samples() {
        let mut config = ExperimentConfig::default();
        for (d, ok) in [
            (50.0, true),
            (1e-3, true),
            (4e-4, false),
            (1e4, true),
            (1e4 + 1.0, false),
            (1e30, false),
        ] {
            config.experiment.duration = d;
            let r = check_length(&config);
            assert_eq!(r.is_ok(), ok, "{d}: {r:?}");
            if let Err(e) = r {
                assert!(e.contains("experiment.duration (--duration)"), "{e}");
            }
        }
    }
}
