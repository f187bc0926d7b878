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
