//! `pendubot-adrc-service`: serves ADRC controller instances in lockstep over
//! zenoh or iceoryx2 (protocols v1 and v2, docs/PROTOCOL.md) until SIGINT or
//! SIGTERM.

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
use service::realtime::RealtimeArgs;
use service::wire::{names, Protocol};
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
    /// Protocols to serve, comma-separated: `v1`, `v2` or `v1,v2`. With v2 alone,
    /// no reset can replace a live session without its id or `takeover`
    /// (docs/PROTOCOL.md §8.7).
    #[arg(long, default_value = "v1,v2", value_parser = |s: &str| Protocol::parse_list(s))]
    protocols: std::vec::Vec<Protocol>,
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
    // --cpu, --rt-priority, --mlockall
    #[command(flatten)]
    realtime: RealtimeArgs,
}

fn run(args: Args) -> anyhow::Result<()> {
    // Everything given is checked before anything is opened.
    let timeout = SESSION_TIMEOUT
        .duration(args.session_timeout)
        .map_err(|e| anyhow!("--session-timeout {e}"))?;
    names::validate_instances(&args.instances).map_err(|e| anyhow!("--instance: {e}"))?;
    // Only an iceoryx2 server spins.
    args.realtime
        .check_busy_poll(args.busy_poll && args.transport == TransportKind::Iceoryx2)?;
    // The real-time knobs before any thread is started (the signal handler's, the
    // transports'): the threads inherit the affinity and the scheduling policy.
    let applied = args.realtime.apply()?;
    if !applied.is_empty() {
        eprintln!("pendubot-adrc-service: real-time: {applied}");
    }
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .map_err(|e| anyhow!("cannot install the signal handler: {e}"))?;
    let tags: Vec<&str> = args.protocols.iter().map(|p| p.tag()).collect();
    let list = format!("{} ({})", args.instances.join(", "), tags.join(", "));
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
            warn_if_exposed(&listen, &options);
            let server = ZenohServer::start_with(&options, &args.instances, timeout, &args.protocols)?;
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
            let server = Iceoryx2Server::start_with(&options, &args.instances, timeout, &args.protocols)?;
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

/// Warns when the server listens on an endpoint other hosts can reach without
/// TLS: anyone who reaches it can then step and reset the instances.
fn warn_if_exposed(listen: &[String], options: &ZenohOptions) {
    for endpoint in listen {
        if endpoint_is_exposed(endpoint) {
            eprintln!(
                "pendubot-adrc-service: warning: listening on {endpoint}, a non-loopback endpoint without \
                 TLS{}: any host that reaches it can reset and step the instances; use a tls/ endpoint with \
                 client certificates and access control (docs/DEPLOYMENT.md)",
                options
                    .config_file
                    .as_ref()
                    .map_or(String::new(), |f| format!(" (and {} may add more)", f.display()))
            );
        }
    }
}

/// Whether `endpoint` (`proto/address:port`) is reachable from other hosts and
/// not TLS: a `tcp/` or `udp/` endpoint whose address is not a loopback one.
fn endpoint_is_exposed(endpoint: &str) -> bool {
    let Some((proto, address)) = endpoint.split_once('/') else {
        return false;
    };
    if !matches!(proto, "tcp" | "udp" | "quic" | "ws") {
        return false;
    }
    let host = address
        .rsplit_once(':')
        .map_or(address, |(h, _)| h)
        .trim_start_matches('[')
        .trim_end_matches(']');
    let host = host.split('#').next().unwrap_or(host);
    match host.parse::<std::net::IpAddr>() {
        Ok(ip) => !ip.is_loopback(),
        Err(_) => host != "localhost",
    }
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

#[cfg(test)]
mod tests {
    use super::endpoint_is_exposed;

    #[test]
    fn only_non_loopback_plain_endpoints_are_exposed() {
        for exposed in [
            "tcp/0.0.0.0:7447",
            "tcp/10.77.0.1:7447",
            "tcp/[::]:7447",
            "udp/192.168.1.2:7447",
            "tcp/rig.lab:7447",
        ] {
            assert!(endpoint_is_exposed(exposed), "{exposed}");
        }
        for safe in [
            "tcp/127.0.0.1:7447",
            "tcp/[::1]:7447",
            "tcp/localhost:7447",
            "tls/0.0.0.0:7447",
            "unixsock-stream//tmp/a.sock",
        ] {
            assert!(!endpoint_is_exposed(safe), "{safe}");
        }
    }
}
