//! `--controller`: how the bundled plant reaches the controller.

use std::path::PathBuf;

use adrc::{Measurement, Sample};
use clap::{Args, ValueEnum};
use plant::{ControllerLink, ExperimentConfig, InProcess, LinkError};

/// The ways the plant can reach the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ControllerKind {
    /// The controller core in this process (the reference).
    Inproc,
    /// The controller FMU (PendubotADRC.fmu) through its C ABI, in lockstep.
    Fmu,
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
    /// With `--controller fmu`: the .fmu (or unpacked FMU directory) to load;
    /// default the packaged target/fmu/PendubotADRC.fmu.
    #[arg(long, value_name = "PATH")]
    pub fmu: Option<PathBuf>,
    /// With `--controller zenoh|iceoryx2`: how to reach the service.
    #[command(flatten)]
    pub service: Box<crate::service_link::ServiceArgs>,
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
            if let Some(path) = &args.fmu {
                return Err(format!(
                    "--fmu {} is only used with --controller fmu (the controller is inproc)",
                    path.display()
                ));
            }
            let controller = config.controller().map_err(|e| e.to_string())?;
            Ok(Box::new(InProcess(controller)))
        }
        ControllerKind::Fmu => {
            let path = args.fmu.clone().unwrap_or_else(default_fmu);
            Ok(Box::new(FmuLink::open(path, config)?))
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

/// The controller FMU as the plant's link, its parameters set from the
/// configuration's `[controller]` and `[trajectory]`.
struct FmuLink {
    inner: fmi_host::ControllerFmu,
    path: PathBuf,
}

impl FmuLink {
    fn open(path: PathBuf, config: &ExperimentConfig) -> Result<Self, String> {
        if !path.exists() {
            return Err(format!(
                "{}: no such FMU (build it with `cargo run -p fmu-package --release`, or give --fmu PATH)",
                path.display()
            ));
        }
        let fmu = fmi_host::Fmu::load(&path).map_err(|e| e.to_string())?;
        let parameters =
            fmu_models::controller::parameters(&config.controller, &config.schedule()).map_err(|e| e.0)?;
        let inner = fmi_host::ControllerFmu::new(&fmu, &parameters, config.controller.sample_time)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Self { inner, path })
    }
}

impl ControllerLink for FmuLink {
    fn exchange(&mut self, k: u64, t: f64, m: Measurement) -> Result<Sample, LinkError> {
        self.inner.exchange(k, t, m)
    }
}

impl Link for FmuLink {
    fn report(&self) -> Vec<(String, String)> {
        vec![("FMU".into(), self.path.display().to_string())]
    }
}
