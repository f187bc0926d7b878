//! `--controller zenoh|iceoryx2` (feature `service`): the options that reach a
//! running `pendubot-adrc-service`; the link itself is the service's client
//! library's (`service::link::ServiceLink`), the transports' flags its
//! (`service::args`).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{anyhow, bail};
use clap::{Args, ValueEnum};
use lockstep::{ExperimentConfig, OnMiss, RigOptions, RigRun};
use service::args::{Iceoryx2Args, SecondsRange, ZenohArgs, SERVICE_TIMEOUT};
use service::client::{Iceoryx2Transport, ZenohTransport};
use service::iox::Iceoryx2Options;
use service::link::{Pacing, ServiceLink};
use service::realtime::RealtimeArgs;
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
    /// Run as a rig does: the plant advances in wall-clock real time, one sample
    /// every period whether or not the reply has come; a reply after its
    /// `--deadline` is not applied, the `--on-miss` fallback is (and the service
    /// is told, protocol v2). trace.csv's `applied` column says which.
    #[arg(long)]
    pub rig: bool,
    /// With --rig: how long after the start of its sample a reply may come and
    /// still be applied (s, more than 0 and at most one sample period; default 80 %
    /// of the sample period).
    #[arg(long, allow_hyphen_values = true, value_parser = |s: &str| DEADLINE.parse(s))]
    pub deadline: Option<f64>,
    /// With --rig: what the rig applies over a sample whose reply is late
    /// [default: hold].
    #[arg(long, value_enum)]
    pub on_miss: Option<OnMissArg>,
    /// With --rig: after this many late replies in a row, apply zero torque and
    /// stop with an error (trace.csv and metrics.json are still written)
    /// [default: 20].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_consecutive_misses: Option<u64>,
    // --cpu, --rt-priority, --mlockall
    #[command(flatten)]
    pub realtime_knobs: RealtimeArgs,
}

/// `--deadline`: more than 0, at most 1 s (and at most the sample period, checked
/// against the configuration).
const DEADLINE: SecondsRange = SecondsRange {
    min: 1e-7,
    max: 1.0,
    words: "0.1 µs to 1 s",
};

/// `--on-miss`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OnMissArg {
    /// Hold the torque applied over the sample before (zero at the first sample).
    Hold,
    /// Apply zero.
    Zero,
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

/// Applies `--cpu`, `--rt-priority`, `--mlockall` (before any transport thread
/// is started, so that they inherit them); a line for stderr saying what was.
pub fn apply_realtime_knobs(args: &ServiceArgs) -> anyhow::Result<()> {
    let applied = args.realtime_knobs.apply()?;
    if !applied.is_empty() {
        eprintln!("pendubot: real-time: {applied}");
    }
    Ok(())
}

/// The rig's options from the flags, checked against the sample period.
pub fn rig_options(args: &ServiceArgs, config: &ExperimentConfig) -> anyhow::Result<RigOptions> {
    if !args.rig {
        for (given, flag) in [
            (args.deadline.is_some(), "--deadline"),
            (args.on_miss.is_some(), "--on-miss"),
            (args.max_consecutive_misses.is_some(), "--max-consecutive-misses"),
        ] {
            if given {
                bail!("{flag} is a flag of --rig");
            }
        }
    }
    let ts = config.controller.sample_time;
    let mut options = RigOptions::for_sample_time(ts);
    if let Some(d) = args.deadline {
        if d > ts {
            bail!("--deadline {d} s is longer than the sample period {ts} s: a reply must come within its sample");
        }
        options.deadline = DEADLINE.duration(d).map_err(|e| anyhow!("--deadline {e}"))?;
    }
    options.on_miss = match args.on_miss.unwrap_or(OnMissArg::Hold) {
        OnMissArg::Hold => OnMiss::Hold,
        OnMissArg::Zero => OnMiss::Zero,
    };
    options.max_consecutive_misses = args
        .max_consecutive_misses
        .unwrap_or(options.max_consecutive_misses);
    options.busy_poll = args.busy_poll;
    Ok(options)
}

/// `--rig`: runs the experiment as a rig against the service over `link`; the
/// run (partial if it stopped) and the link's report.
pub fn run_rig(
    options: RigOptions,
    config: &ExperimentConfig,
    mut link: ServiceLink,
) -> anyhow::Result<(RigRun, Vec<(String, String)>)> {
    let run = lockstep::run_rig(config, &mut link, options)?;
    let report = lockstep::RigLink::report(&link);
    Ok((run, report))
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
