//! `--controller zenoh|iceoryx2`: the options that reach a running
//! `pendubot-adrc-service`; the link itself is the service's client library's
//! (`service::link::ServiceLink`).

use std::time::Duration;

use clap::Args;
use lockstep::ExperimentConfig;
use service::client::{Iceoryx2Transport, ZenohTransport};
use service::iox::Iceoryx2Options;
use service::link::{Pacing, ServiceLink};
use service::zenoh_config::ZenohOptions;
use service::Transport;

/// Options of `--controller zenoh|iceoryx2`.
#[derive(Debug, Clone, Args)]
pub struct ServiceArgs {
    /// Controller instance to drive (`pendubot-adrc-service --instance NAME`).
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// zenoh endpoint of the service, repeatable (default tcp/127.0.0.1:7447).
    #[arg(long)]
    pub connect: Vec<String>,
    /// zenoh JSON5 configuration file for the client session.
    #[arg(long)]
    pub zenoh_config: Option<std::path::PathBuf>,
    /// Offer zenoh's low-latency transport (used if the service offers it too).
    #[arg(long)]
    pub zenoh_lowlatency: bool,
    /// Pace the plant at the sample rate of wall time and count deadline misses.
    #[arg(long)]
    pub realtime: bool,
    /// A request without a reply fails after this long (s).
    #[arg(long, default_value_t = 2.0)]
    pub service_timeout: f64,
    /// iceoryx2 prefix (the service's --iceoryx2-prefix).
    #[arg(long)]
    pub iceoryx2_prefix: Option<String>,
    /// Spin instead of blocking while waiting for replies (both transports; one
    /// core busy).
    #[arg(long)]
    pub busy_poll: bool,
}

fn timeout(args: &ServiceArgs) -> Result<Duration, String> {
    Duration::try_from_secs_f64(args.service_timeout)
        .ok()
        .filter(|d| !d.is_zero())
        .ok_or_else(|| format!("--service-timeout must be positive, got {}", args.service_timeout))
}

/// Connects over zenoh and starts a session with the experiment's controller.
pub fn zenoh(args: &ServiceArgs, config: &ExperimentConfig) -> Result<ServiceLink, String> {
    let options = ZenohOptions {
        config_file: args.zenoh_config.clone(),
        connect: args.connect.clone(),
        lowlatency: args.zenoh_lowlatency,
        busy_poll: args.busy_poll,
        ..ZenohOptions::default()
    };
    let t = ZenohTransport::connect(&options, &args.instance, timeout(args)?).map_err(|e| e.to_string())?;
    start(Box::new(t), "zenoh", args, config)
}

/// Connects over iceoryx2 and starts a session with the experiment's controller.
pub fn iceoryx2(args: &ServiceArgs, config: &ExperimentConfig) -> Result<ServiceLink, String> {
    let options = Iceoryx2Options {
        prefix: args.iceoryx2_prefix.clone(),
        busy_poll: args.busy_poll,
    };
    let t =
        Iceoryx2Transport::connect(&options, &args.instance, timeout(args)?).map_err(|e| e.to_string())?;
    start(Box::new(t), "iceoryx2", args, config)
}

fn start(
    transport: Box<dyn Transport + Send>,
    name: &'static str,
    args: &ServiceArgs,
    config: &ExperimentConfig,
) -> Result<ServiceLink, String> {
    let pacing = Pacing {
        realtime: args.realtime,
        busy_poll: args.busy_poll,
    };
    ServiceLink::start(transport, name, &args.instance, config, pacing).map_err(|e| e.to_string())
}
