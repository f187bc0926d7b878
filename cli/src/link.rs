//! `--controller`: how the bundled plant reaches the controller.

use clap::{Args, ValueEnum};
use plant::{ControllerLink, ExperimentConfig, InProcess};

/// The ways the plant can reach the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ControllerKind {
    /// The controller core in this process (the reference).
    Inproc,
    /// A running `pendubot-adrc-service --transport zenoh` (network).
    Zenoh,
    /// A running `pendubot-adrc-service --transport iceoryx2` (same host, zero-copy).
    Iceoryx2,
}

/// The command-line options that choose and reach the controller.
#[derive(Debug, Clone, Args)]
pub struct LinkArgs {
    /// How the plant reaches the controller.
    #[arg(long, value_enum, default_value_t = ControllerKind::Inproc)]
    pub controller: ControllerKind,
    #[command(flatten)]
    pub service: crate::service_link::ServiceArgs,
}

/// A controller link as the program uses it: it also reports on itself after a run
/// (round-trip statistics and the like).
pub trait Link: ControllerLink {
    /// Lines of `(name, value)` for the summary; none by default.
    fn report(&self) -> Vec<(String, String)> {
        Vec::new()
    }
}

impl Link for InProcess {}

/// Opens the link to the controller chosen on the command line.
pub fn open(args: &LinkArgs, config: &ExperimentConfig) -> Result<Box<dyn Link>, String> {
    match args.controller {
        ControllerKind::Inproc => {
            let controller = config.controller().map_err(|e| e.to_string())?;
            Ok(Box::new(InProcess(controller)))
        }
        ControllerKind::Zenoh => Ok(Box::new(crate::service_link::ServiceLink::zenoh(
            &args.service,
            config,
        )?)),
        ControllerKind::Iceoryx2 => Ok(Box::new(crate::service_link::ServiceLink::iceoryx2(
            &args.service,
            config,
        )?)),
    }
}
