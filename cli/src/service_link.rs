//! `--controller zenoh|iceoryx2` (feature `service`): the options that reach a
//! running `pendubot-adrc-service`; the link itself is the service's client
//! library's (`service::link::ServiceLink`), the transports' flags its
//! (`service::args`).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::anyhow;
use clap::Args;
use lockstep::ExperimentConfig;
use service::args::{Iceoryx2Args, ZenohArgs, SERVICE_TIMEOUT};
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
    // --connect, --zenoh-lowlatency
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// zenoh JSON5 configuration file for the client session.
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Pace the plant at the sample rate of wall time and count deadline misses.
    #[arg(long)]
    pub realtime: bool,
    /// A request without a reply fails after this long (s, 1 ms to 1 day).
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true, value_parser = |s: &str| SERVICE_TIMEOUT.parse(s))]
    pub service_timeout: f64,
    // --iceoryx2-prefix
    #[command(flatten)]
    pub iceoryx2: Iceoryx2Args,
    /// Spin instead of blocking while waiting for replies (both transports; one
    /// core busy).
    #[arg(long)]
    pub busy_poll: bool,
}

fn timeout(args: &ServiceArgs) -> anyhow::Result<Duration> {
    SERVICE_TIMEOUT
        .duration(args.service_timeout)
        .map_err(|e| anyhow!("--service-timeout {e}"))
}

/// Connects over zenoh and starts a session with the experiment's controller.
pub fn zenoh(args: &ServiceArgs, config: &ExperimentConfig) -> anyhow::Result<ServiceLink> {
    let options = ZenohOptions {
        config_file: args.zenoh_config.clone(),
        busy_poll: args.busy_poll,
        ..args.zenoh.options()
    };
    let t = ZenohTransport::connect(&options, &args.instance, timeout(args)?)?;
    start(Box::new(t), "zenoh", args, config)
}

/// Connects over iceoryx2 and starts a session with the experiment's controller.
pub fn iceoryx2(args: &ServiceArgs, config: &ExperimentConfig) -> anyhow::Result<ServiceLink> {
    let options = Iceoryx2Options {
        busy_poll: args.busy_poll,
        ..args.iceoryx2.options()
    };
    let t = Iceoryx2Transport::connect(&options, &args.instance, timeout(args)?)?;
    start(Box::new(t), "iceoryx2", args, config)
}

fn start(
    transport: Box<dyn Transport + Send>,
    name: &'static str,
    args: &ServiceArgs,
    config: &ExperimentConfig,
) -> anyhow::Result<ServiceLink> {
    let pacing = Pacing {
        realtime: args.realtime,
        busy_poll: args.busy_poll,
    };
    Ok(ServiceLink::start(
        transport,
        name,
        &args.instance,
        config,
        pacing,
    )?)
}
