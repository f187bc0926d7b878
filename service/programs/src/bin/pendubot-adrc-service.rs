//! `pendubot-adrc-service`: serves ADRC controller instances in lockstep over
//! zenoh or iceoryx2 (protocol v1, docs/PROTOCOL.md) until SIGINT or SIGTERM.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::anyhow;
use clap::{Parser, ValueEnum};
use service::args::{Iceoryx2Args, ZenohArgs, SESSION_TIMEOUT};
use service::iceoryx2_server::Iceoryx2Server;
use service::iox::Iceoryx2Options;
use service::wire::names;
use service::zenoh_config::{ZenohOptions, DEFAULT_ENDPOINT};
use service::zenoh_server::ZenohServer;

/// The transports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum TransportKind {
    /// zenoh: network (TCP, Unix sockets).
    Zenoh,
    /// iceoryx2: zero-copy shared memory on this host.
    Iceoryx2,
}

/// Serves the ADRC of the Pendubot in lockstep: plants send the measurement of
/// sample k, the service answers the torque of sample k.
#[derive(Debug, Parser)]
#[command(name = "pendubot-adrc-service", version)]
struct Args {
    /// Transport to serve on.
    #[arg(long, value_enum)]
    transport: TransportKind,
    /// Instance name (repeat for several instances, each with its own session;
    /// each name once).
    #[arg(long = "instance", required = true)]
    instances: Vec<String>,
    /// zenoh endpoint to listen on, repeatable (default tcp/127.0.0.1:7447 unless
    /// --config is given).
    #[arg(long)]
    listen: Vec<String>,
    // --connect, --zenoh-lowlatency
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// zenoh JSON5 configuration file, applied before --listen/--connect.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Turn zenoh multicast scouting on (off by default).
    #[arg(long)]
    multicast_scouting: bool,
    /// Free a session whose client has been silent this long (s, 1 ms to 1 day).
    #[arg(long, default_value_t = 5.0, allow_hyphen_values = true, value_parser = |s: &str| SESSION_TIMEOUT.parse(s))]
    session_timeout: f64,
    // --iceoryx2-prefix
    #[command(flatten)]
    iceoryx2: Iceoryx2Args,
    /// iceoryx2: spin instead of blocking (lowest latency, one core per instance).
    /// zenoh servers always block: zenoh's own threads receive the queries.
    #[arg(long)]
    busy_poll: bool,
}

fn run(args: Args) -> anyhow::Result<()> {
    // Everything given is checked before anything is opened.
    let timeout = SESSION_TIMEOUT
        .duration(args.session_timeout)
        .map_err(|e| anyhow!("--session-timeout {e}"))?;
    names::validate_instances(&args.instances).map_err(|e| anyhow!("--instance: {e}"))?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .map_err(|e| anyhow!("cannot install the signal handler: {e}"))?;
    let list = args.instances.join(", ");
    match args.transport {
        TransportKind::Zenoh => {
            let mut listen = args.listen.clone();
            if listen.is_empty() && args.config.is_none() {
                listen.push(DEFAULT_ENDPOINT.to_owned());
            }
            // zenoh's own threads receive the queries: a zenoh server never spins.
            let options = ZenohOptions {
                config_file: args.config.clone(),
                listen: listen.clone(),
                multicast_scouting: args.multicast_scouting,
                ..args.zenoh.options()
            };
            let server = ZenohServer::start(&options, &args.instances, timeout)?;
            println!(
                "pendubot-adrc-service: serving {list} over zenoh on {listen:?} (zid {})",
                server.zid()
            );
            while !stop.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(50));
                server.housekeeping();
            }
            server.shutdown()?;
        }
        TransportKind::Iceoryx2 => {
            let options = Iceoryx2Options {
                busy_poll: args.busy_poll,
                ..args.iceoryx2.options()
            };
            let server = Iceoryx2Server::start(&options, &args.instances, timeout)?;
            println!("pendubot-adrc-service: serving {list} over iceoryx2");
            while !stop.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(50));
                if !server.is_serving() {
                    break;
                }
            }
            server.shutdown()?;
        }
    }
    println!("pendubot-adrc-service: closed");
    Ok(())
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let args = Args::parse();
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Every error names its cause in its own message.
            eprintln!("pendubot-adrc-service: {e}");
            ExitCode::FAILURE
        }
    }
}
