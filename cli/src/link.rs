//! `--controller`: how the bundled plant reaches the controller.

use std::path::PathBuf;

use anyhow::bail;
use clap::{Args, ValueEnum};
use lockstep::{ControllerLink, ExperimentConfig, InProcess};

/// The ways the plant can reach the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ControllerKind {
    /// The controller core in this process (the reference).
    Inproc,
    /// The controller FMU (PendubotADRC.fmu) through its C ABI, in lockstep.
    Fmu,
    /// A running `pendubot-adrc-service --transport zenoh` (network).
    #[cfg_attr(
        not(feature = "service"),
        value(
            help = "A running `pendubot-adrc-service --transport zenoh`: not in this build (feature `service`)"
        )
    )]
    Zenoh,
    /// A running `pendubot-adrc-service --transport iceoryx2` (same host, zero-copy).
    #[cfg_attr(
        not(feature = "service"),
        value(
            help = "A running `pendubot-adrc-service --transport iceoryx2`: not in this build (feature `service`)"
        )
    )]
    Iceoryx2,
}

/// The command-line options that choose and reach the controller.
#[derive(Debug, Clone, Args)]
pub struct LinkArgs {
    /// How the plant reaches the controller.
    #[arg(long, value_enum, default_value_t = ControllerKind::Inproc)]
    pub controller: ControllerKind,
    /// With `--controller fmu`: the .fmu (or unpacked FMU directory) to load;
    /// default the packaged target/fmu/PendubotADRC.fmu.
    #[arg(long, value_name = "PATH")]
    pub fmu: Option<PathBuf>,
    /// With `--controller zenoh|iceoryx2`: how to reach the service.
    #[cfg(feature = "service")]
    #[command(flatten)]
    pub service: Box<crate::service_link::ServiceArgs>,
}

/// What `--controller zenoh|iceoryx2` says in a `pendubot` built without the
/// feature `service`.
#[cfg(not(feature = "service"))]
pub const WITHOUT_SERVICE: &str = "this pendubot was built without the service clients (feature `service`)";

/// Opens the link to the controller chosen on the command line.
pub fn open(args: &LinkArgs, config: &ExperimentConfig) -> anyhow::Result<Box<dyn ControllerLink>> {
    match args.controller {
        ControllerKind::Inproc => {
            if let Some(path) = &args.fmu {
                bail!(
                    "--fmu {} is only used with --controller fmu (the controller is inproc)",
                    path.display()
                );
            }
            Ok(Box::new(InProcess(config.controller()?)))
        }
        ControllerKind::Fmu => {
            let path = args.fmu.clone().unwrap_or_else(default_fmu);
            let link = fmu_import::ControllerFmu::open(&path, config).map_err(anyhow::Error::from_boxed)?;
            Ok(Box::new(link))
        }
        #[cfg(feature = "service")]
        ControllerKind::Zenoh | ControllerKind::Iceoryx2 => Ok(Box::new(open_service(args, config)?)),
        #[cfg(not(feature = "service"))]
        kind @ (ControllerKind::Zenoh | ControllerKind::Iceoryx2) => {
            let name = kind.to_possible_value().expect("no variant is skipped");
            bail!("--controller {}: {WITHOUT_SERVICE}", name.get_name())
        }
    }
}

/// The service link of `--controller zenoh|iceoryx2`, with the real-time knobs
/// applied first.
#[cfg(feature = "service")]
pub fn open_service(
    args: &LinkArgs,
    config: &ExperimentConfig,
) -> anyhow::Result<service::link::ServiceLink> {
    crate::service_link::apply_realtime_knobs(&args.service)?;
    match args.controller {
        ControllerKind::Zenoh => crate::service_link::zenoh(&args.service, config),
        ControllerKind::Iceoryx2 => crate::service_link::iceoryx2(&args.service, config),
        ControllerKind::Inproc | ControllerKind::Fmu => {
            bail!("--rig, --cpu, --rt-priority and --mlockall need --controller zenoh or iceoryx2")
        }
    }
}

/// The packaged controller FMU: `$CARGO_TARGET_DIR/fmu/PendubotADRC.fmu` if that
/// variable is set, else `fmu/PendubotADRC.fmu` in the target directory this
/// program was built into, else `target/fmu/PendubotADRC.fmu`.
pub fn default_fmu() -> PathBuf {
    const FILE: &str = "fmu/PendubotADRC.fmu";
    if let Some(dir) = std::env::var_os("CARGO_TARGET_DIR") {
        return PathBuf::from(dir).join(FILE);
    }
    let beside_exe = std::env::current_exe()
        .ok()
        .and_then(|exe| Some(exe.parent()?.parent()?.join(FILE)));
    match beside_exe {
        Some(p) if p.exists() => p,
        _ => PathBuf::from("target").join(FILE),
    }
}

#[cfg(all(test, not(feature = "service")))]
mod tests {
    use super::*;

    #[test]
    fn the_service_controllers_are_a_clear_error_without_the_feature() {
        for (kind, flag) in [
            (ControllerKind::Zenoh, "zenoh"),
            (ControllerKind::Iceoryx2, "iceoryx2"),
        ] {
            let args = LinkArgs {
                controller: kind,
                fmu: None,
            };
            let e = open(&args, &ExperimentConfig::default()).err().expect("an error");
            assert_eq!(e.to_string(), format!("--controller {flag}: {WITHOUT_SERVICE}"));
        }
    }
}
