//! `service-bench`: round trips of protocols v1 and v2 against
//! `pendubot-adrc-service` (two instances of one server), and of a bare ping-pong
//! of v1's payload sizes (32 bytes out, 56 back) over the same transports, same
//! wait/notify scheme and same settings, in one run: paced at 1 kHz for
//! `--duration` seconds and back-to-back, the three paths in
//! alternating blocks of 1000 round trips so that both see the same load (with
//! `--busy-poll` the iceoryx2 server of the idle path is paused with SIGSTOP, so
//! that only one server spins at a time). `--pin` puts the servers on CPU 1 and the
//! client on CPU 0, for the same thread placement on both paths. `--cpu N`,
//! `--rt-priority P` and `--mlockall` (service::realtime) are applied to the bench
//! before it starts anything, and given to the servers it starts. Release build only:
//! `cargo run --release -p service-programs --bin service-bench`.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use iceoryx2::port::client::Client;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use service::args::SecondsRange;
use service::client::{Iceoryx2Transport, ZenohTransport};
use service::iox::{reply_event, service_name, wait_events, Iceoryx2Options, IoxListener, IoxNotifier};
use service::realtime::RealtimeArgs;
use service::stats::{RoundTripSummary, RoundTrips};
use service::zenoh_config::ZenohOptions;
use service::{ResetParameters, ServiceClient, Transport};
use zenoh::query::{ConsolidationMode, Querier, Query, QueryTarget};
use zenoh::Wait;

/// The bare ping-pong's request: as many bytes as a step request.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("pendubot_adrc_bench::Ping")]
#[repr(C)]
struct Ping([u8; 32]);

/// The bare ping-pong's reply: as many bytes as a step reply.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("pendubot_adrc_bench::Pong")]
#[repr(C)]
struct Pong([u8; 56]);

const ECHO: &str = "bench/echo";

#[derive(Debug, Parser)]
#[command(name = "service-bench")]
struct Args {
    #[command(subcommand)]
    command: Option<Cmd>,
    /// Paced run length (s) (1 kHz; 1 ms to 1 hour).
    #[arg(long, default_value_t = 60.0, allow_hyphen_values = true, value_parser = |s: &str| DURATION.parse(s))]
    duration: f64,
    /// Back-to-back round trips (1 to 10^7).
    #[arg(long, default_value_t = 60_000, allow_hyphen_values = true, value_parser = clap::value_parser!(u64).range(1..=MAX_BACK_TO_BACK))]
    back_to_back: u64,
    /// Spin instead of blocking: iceoryx2 on both sides, zenoh in the client
    /// (and the pacing between slots).
    #[arg(long)]
    busy_poll: bool,
    /// zenoh's low-latency transport on both sides.
    #[arg(long)]
    zenoh_lowlatency: bool,
    /// Pin the servers to CPU 1 and the client to CPU 0, so that protocol and
    /// bare get the same placement (unpinned, the scheduler may put a pair of
    /// threads that wake each other on one CPU or on two, a different latency).
    #[arg(long, conflicts_with = "cpu")]
    pin: bool,
    /// Only this transport; default both.
    #[arg(long, value_parser = ["zenoh", "iceoryx2"])]
    only: Option<String>,
    /// The bare iceoryx2 echo server starts this many more threads, each with its
    /// own node and an event listener it blocks on with the server's 50 ms tick,
    /// as the protocol server's other threads do (v1 reset, v2 step, v2 reset: 3),
    /// so that the two servers wake the scheduler alike (0 to 16). A diagnostic,
    /// hidden from --help (BENCHMARKS.md, "iceoryx2 blocking back-to-back").
    #[arg(long, hide = true, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=16))]
    bare_idle_threads: u32,
    /// Pause the iceoryx2 server of the path not being measured (SIGSTOP) with
    /// blocking waits too, as `--busy-poll` always does: then only one server
    /// thread is there for the scheduler to place beside the client. A diagnostic,
    /// hidden from --help, as the one above.
    #[arg(long, hide = true)]
    pause_idle: bool,
    // --cpu, --rt-priority, --mlockall: the bench's, and given to its servers.
    #[command(flatten)]
    realtime: RealtimeArgs,
}

/// `--duration`: 1 ms to 1 hour of paced round trips (at most 3.6 million, each
/// recorded).
const DURATION: SecondsRange = SecondsRange {
    min: 1e-3,
    max: 3_600.0,
    words: "1 ms to 1 hour",
};

/// The most `--back-to-back` round trips (each recorded).
const MAX_BACK_TO_BACK: u64 = 10_000_000;

#[derive(Debug, Subcommand)]
enum Cmd {
    /// (internal) the bare echo servers, until stdin closes.
    EchoServer {
        #[arg(long)]
        listen: String,
        #[arg(long)]
        prefix: String,
        #[arg(long)]
        busy_poll: bool,
        /// `zenoh` or `iceoryx2`.
        #[arg(long)]
        transport: String,
        #[arg(long)]
        zenoh_lowlatency: bool,
        /// iceoryx2: idle threads ticking beside the echo (`--bare-idle-threads`).
        #[arg(long, hide = true, default_value_t = 0)]
        idle_threads: u32,
    },
}

/// Something that does one round trip of sample `k`.
trait RoundTrip {
    fn round_trip(&mut self, k: u64);
}

struct Protocol(ServiceClient);

impl RoundTrip for Protocol {
    fn round_trip(&mut self, k: u64) {
        let t = adrc::sample_instant(k, 1e-3);
        let theta1 = std::f64::consts::FRAC_PI_2 + 1e-4 * (t * 3.0).sin();
        self.0.step(k, t, theta1, 1e-4 * (t * 5.0).cos()).expect("step");
    }
}

/// Protocol v2: each step carries the torque applied over the one before (here
/// the last reply's, as a rig that applies every reply).
struct ProtocolV2 {
    client: ServiceClient,
    applied: f64,
}

impl RoundTrip for ProtocolV2 {
    fn round_trip(&mut self, k: u64) {
        let t = adrc::sample_instant(k, 1e-3);
        let theta1 = std::f64::consts::FRAC_PI_2 + 1e-4 * (t * 3.0).sin();
        let reply = self
            .client
            .step_v2(k, t, theta1, 1e-4 * (t * 5.0).cos(), self.applied)
            .expect("v2 step");
        self.applied = reply.tau1;
    }
}

impl Drop for ProtocolV2 {
    /// Releases the session, so that the next mode's client starts one at once.
    fn drop(&mut self) {
        let _ = self.client.release_v2();
    }
}

struct BareZenoh {
    _session: zenoh::Session,
    querier: Querier<'static>,
    busy_poll: bool,
}

impl RoundTrip for BareZenoh {
    fn round_trip(&mut self, k: u64) {
        let mut ping = [0u8; 32];
        ping[..8].copy_from_slice(&k.to_le_bytes());
        let replies = self.querier.get().payload(ping.to_vec()).wait().expect("get");
        let reply = if self.busy_poll {
            loop {
                if let Some(r) = replies.try_recv().expect("no echo reply") {
                    break r;
                }
                service::pacing::spin_once();
            }
        } else {
            replies.recv().expect("no echo reply")
        };
        let bytes = reply.result().expect("echo ok").payload().to_bytes();
        assert_eq!(bytes.len(), 56);
    }
}

struct BareIox {
    client: Client<ipc::Service, Ping, (), Pong, ()>,
    notifier: IoxNotifier,
    listener: IoxListener,
    busy_poll: bool,
    _node: Node<ipc::Service>,
}

impl RoundTrip for BareIox {
    fn round_trip(&mut self, k: u64) {
        let mut ping = [0u8; 32];
        ping[..8].copy_from_slice(&k.to_le_bytes());
        let pending = self.client.send_copy(Ping(ping)).expect("send");
        self.notifier.notify().expect("notify");
        loop {
            if let Some(r) = pending.receive().expect("receive") {
                assert_eq!(r.payload().0[..8], ping[..8]);
                return;
            }
            if self.busy_poll {
                service::pacing::spin_once();
            } else {
                wait_events(&self.listener, Duration::from_secs(2)).expect("wait");
            }
        }
    }
}

/// The bare echo server of `transport`, until stdin closes.
fn echo_server(
    listen: &str,
    prefix: &str,
    busy_poll: bool,
    iceoryx2: bool,
    lowlatency: bool,
    idle_threads: u32,
) {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop2 = stop.clone();
    std::thread::spawn(move || {
        let mut sink = String::new();
        let _ = std::io::stdin().read_line(&mut sink);
        stop2.store(true, std::sync::atomic::Ordering::SeqCst);
    });
    if iceoryx2 {
        let idle: Vec<_> = (0..idle_threads)
            .map(|i| {
                let (prefix, stop) = (prefix.to_owned(), stop.clone());
                std::thread::spawn(move || idle_iceoryx2(&prefix, i, &stop))
            })
            .collect();
        echo_iceoryx2(prefix, busy_poll, &stop);
        for t in idle {
            let _ = t.join();
        }
    } else {
        echo_zenoh(listen, lowlatency, &stop);
    }
}

fn echo_zenoh(listen: &str, lowlatency: bool, stop: &std::sync::atomic::AtomicBool) {
    let options = ZenohOptions {
        listen: vec![listen.to_owned()],
        lowlatency,
        ..ZenohOptions::default()
    };
    let session = zenoh::open(options.config("peer").unwrap()).wait().unwrap();
    let _queryable = session
        .declare_queryable(ECHO)
        .callback(|q: Query| {
            let _ = q.reply(q.key_expr().clone(), vec![7u8; 56]).express(true).wait();
        })
        .wait()
        .unwrap();
    println!("echo serving");
    while !stop.load(std::sync::atomic::Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Like one of the protocol server's threads that are not measured (its reset
/// threads, the step thread of the other protocol): its own node and an event
/// listener nobody notifies, waited on with the 50 ms tick until `stop`.
fn idle_iceoryx2(prefix: &str, index: u32, stop: &std::sync::atomic::AtomicBool) {
    let iox = Iceoryx2Options {
        prefix: Some(prefix.to_owned()),
        busy_poll: false,
    };
    let node = iox.node("bench-echo-idle").unwrap();
    let listener = node
        .service_builder(&service_name(&format!("{ECHO}/idle{index}")).unwrap())
        .event()
        .open_or_create()
        .unwrap()
        .listener_builder()
        .create()
        .unwrap();
    while !stop.load(std::sync::atomic::Ordering::SeqCst) {
        wait_events(&listener, Duration::from_millis(50)).unwrap();
    }
}

/// Like the protocol's step thread: blocks on the request event, or spins without
/// ever draining it.
fn echo_iceoryx2(prefix: &str, busy_poll: bool, stop: &std::sync::atomic::AtomicBool) {
    let iox = Iceoryx2Options {
        prefix: Some(prefix.to_owned()),
        busy_poll,
    };
    let node = iox.node("bench-echo").unwrap();
    let server: Server<ipc::Service, Ping, (), Pong, ()> = node
        .service_builder(&service_name(ECHO).unwrap())
        .request_response::<Ping, Pong>()
        .open_or_create()
        .unwrap()
        .server_builder()
        .create()
        .unwrap();
    let event = |n: &str| {
        node.service_builder(&service_name(n).unwrap())
            .event()
            .open_or_create()
            .unwrap()
    };
    let listener = event(ECHO).listener_builder().create().unwrap();
    let notifier = event(&reply_event(ECHO)).notifier_builder().create().unwrap();
    println!("echo serving");
    while !stop.load(std::sync::atomic::Ordering::SeqCst) {
        if !busy_poll {
            wait_events(&listener, Duration::from_millis(50)).unwrap();
        }
        let mut answered = false;
        while let Some(req) = server.receive().unwrap() {
            let mut pong = [0u8; 56];
            pong[..8].copy_from_slice(&req.payload().0[..8]);
            req.send_copy(Pong(pong)).unwrap();
            answered = true;
        }
        if answered {
            notifier.notify().unwrap();
        }
    }
}

/// Round trips over `links`, `n` each, in alternating blocks of `chunk` so that
/// every link sees the same load on the machine; paced at 1 kHz (spinning between
/// slots with `spin`) or back-to-back.
fn measure(
    links: &mut [Box<dyn RoundTrip>],
    paced: bool,
    spin: bool,
    n: u64,
    chunk: u64,
    activate: &mut dyn FnMut(usize),
) -> Vec<(RoundTripSummary, u64)> {
    let mut rts: Vec<RoundTrips> = links
        .iter()
        .map(|_| RoundTrips::with_capacity(n as usize))
        .collect();
    let mut misses = vec![0u64; links.len()];
    let mut next = vec![0u64; links.len()];
    for (i, link) in links.iter_mut().enumerate() {
        activate(i);
        for _ in 0..200 {
            link.round_trip(next[i]); // warm-up, part of the same session's sequence
            next[i] += 1;
        }
    }
    let start = Instant::now();
    let total = n * links.len() as u64;
    // Fewer round trips than a block: one block each, so that every link gets its n.
    let chunk = chunk.clamp(1, n.max(1));
    for slot in 0..total {
        let i = ((slot / chunk) % links.len() as u64) as usize;
        if slot % chunk == 0 {
            activate(i);
        }
        if paced {
            let due = start + Duration::from_secs_f64(slot as f64 * 1e-3);
            service::pacing::wait_until(due, spin);
        }
        let t0 = Instant::now();
        links[i].round_trip(next[i]);
        let d = t0.elapsed();
        next[i] += 1;
        if d > Duration::from_millis(1) {
            misses[i] += 1;
        }
        rts[i].record(d);
    }
    rts.iter().zip(misses).map(|(r, m)| (r.summary(), m)).collect()
}

/// Pins the calling thread (and the threads and processes it starts later) to `cpu`.
fn pin_to(cpu: usize) {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET and
    // sched_setaffinity only touch it and the calling thread (pid 0).
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        let rc = libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
        assert_eq!(
            rc,
            0,
            "sched_setaffinity({cpu}): {}",
            std::io::Error::last_os_error()
        );
    }
}

/// Sends `sig` to `child`.
fn signal(child: &Child, sig: libc::c_int) {
    let pid = libc::pid_t::try_from(child.id()).expect("a pid");
    // SAFETY: kill(2) with a pid of our own child and a valid signal number.
    let rc = unsafe { libc::kill(pid, sig) };
    assert_eq!(rc, 0, "kill({pid}, {sig}): {}", std::io::Error::last_os_error());
}

fn sibling(name: &str) -> std::path::PathBuf {
    std::env::current_exe().unwrap().with_file_name(name)
}

fn wait_line(child: &mut Child) {
    use std::io::BufRead;
    let out = child.stdout.take().unwrap();
    let mut line = String::new();
    std::io::BufReader::new(out).read_line(&mut line).unwrap();
    assert!(line.contains("serving"), "{line}");
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn main() {
    let args = Args::parse();
    // Before any thread or server is started: they inherit the affinity and the
    // scheduling policy (and the servers are given the flags, for the lock of memory).
    let who = match args.command {
        Some(Cmd::EchoServer { .. }) => "service-bench echo-server",
        None => "service-bench",
    };
    match args
        .realtime
        .check_busy_poll(args.busy_poll)
        .and_then(|()| args.realtime.apply())
    {
        Ok(applied) if !applied.is_empty() => eprintln!("{who}: real-time: {applied}"),
        Ok(_) => {}
        Err(e) => {
            eprintln!("{who}: {e}");
            std::process::exit(1);
        }
    }
    if let Some(Cmd::EchoServer {
        listen,
        prefix,
        busy_poll,
        transport,
        zenoh_lowlatency,
        idle_threads,
    }) = &args.command
    {
        echo_server(
            listen,
            prefix,
            *busy_poll,
            transport == "iceoryx2",
            *zenoh_lowlatency,
            *idle_threads,
        );
        return;
    }
    let prefix = format!("adrcbench{}_", std::process::id());
    let timeout = Duration::from_secs(2);
    let zopt = |ep: &str| ZenohOptions {
        connect: vec![ep.to_owned()],
        lowlatency: args.zenoh_lowlatency,
        busy_poll: args.busy_poll,
        ..ZenohOptions::default()
    };
    let iopt = Iceoryx2Options {
        prefix: Some(prefix.clone()),
        busy_poll: args.busy_poll,
    };
    let paced_n = (args.duration * 1000.0).round() as u64;
    let modes = [
        ("paced 1 kHz", Some(Duration::from_millis(1)), paced_n),
        ("back-to-back", None, args.back_to_back),
    ];
    println!(
        "| transport | payload path | mode | round trips | p50 [µs] | p99 [µs] | p99.9 [µs] | max [µs] | mean [µs] | > 1 ms |"
    );
    println!("|---|---|---|---:|---:|---:|---:|---:|---:|---:|");
    let mut results = std::collections::BTreeMap::new();
    if args.pin {
        // Servers spawned from now on inherit CPU 1; the client thread moves to
        // CPU 0 once they run (see `pin_to` in the loop below).
        pin_to(1);
    }
    let transports: Vec<&str> = ["iceoryx2", "zenoh"]
        .into_iter()
        .filter(|t| args.only.as_deref().is_none_or(|o| o == *t))
        .collect();
    // The v2 path is served by the same service as v1 (its second instance).
    let paths = ["protocol v1", "bare ping-pong", "protocol v2"];
    let server_of = |path: usize| if path == 2 { 0 } else { path };
    for &transport in &transports {
        let endpoints: Vec<String> = paths
            .iter()
            .map(|_| format!("tcp/127.0.0.1:{}", free_port()))
            .collect();
        // Busy-polling servers must not spin at the same time: the one whose path
        // is not measured is paused. (zenoh servers do not spin.)
        let pause_idle = (args.busy_poll || args.pause_idle) && transport == "iceoryx2";
        let mut servers: Vec<(Child, bool)> = (0..2)
            .map(|p| {
                let endpoint = &endpoints[p];
                let mut cmd = if p == 0 {
                    let mut c = Command::new(sibling("pendubot-adrc-service"));
                    c.args(["--instance", "bench", "--instance", "bench2"])
                        .args(args.realtime.to_args());
                    if transport == "zenoh" {
                        c.args(["--transport", "zenoh", "--listen", endpoint]);
                        c.args(args.zenoh_lowlatency.then_some("--zenoh-lowlatency"));
                    } else {
                        c.args(["--transport", "iceoryx2", "--iceoryx2-prefix", &prefix]);
                        c.args(args.busy_poll.then_some("--busy-poll"));
                    }
                    c.stderr(Stdio::null());
                    c
                } else {
                    let mut c = Command::new(std::env::current_exe().unwrap());
                    c.args(args.realtime.to_args());
                    c.args(["echo-server", "--listen", endpoint, "--prefix", &prefix]);
                    c.args(["--transport", transport]);
                    if args.bare_idle_threads > 0 {
                        c.args(["--idle-threads", &args.bare_idle_threads.to_string()]);
                    }
                    c.args(args.zenoh_lowlatency.then_some("--zenoh-lowlatency"));
                    c.args(args.busy_poll.then_some("--busy-poll"))
                        .stdin(Stdio::piped());
                    c
                };
                let mut child = cmd
                    .stdout(Stdio::piped())
                    .spawn()
                    .expect("server next to service-bench");
                wait_line(&mut child);
                if pause_idle {
                    signal(&child, libc::SIGSTOP);
                }
                (child, p == 0)
            })
            .collect();
        if args.pin {
            pin_to(0);
        }
        for (mode, paced, n) in modes {
            let mut links: Vec<Box<dyn RoundTrip>> = (0..paths.len())
                .map(|p| -> Box<dyn RoundTrip> {
                    match (transport, p) {
                        ("zenoh", 0) => protocol(Box::new(
                            ZenohTransport::connect(&zopt(&endpoints[0]), "bench", timeout).unwrap(),
                        )),
                        ("zenoh", 2) => protocol_v2(Box::new(
                            ZenohTransport::connect(&zopt(&endpoints[0]), "bench2", timeout).unwrap(),
                        )),
                        ("zenoh", _) => Box::new(bare_zenoh(&zopt(&endpoints[1]), timeout)),
                        (_, 2) => {
                            if pause_idle {
                                signal(&servers[0].0, libc::SIGCONT);
                            }
                            let link = protocol_v2(Box::new(
                                Iceoryx2Transport::connect(&iopt, "bench2", timeout).unwrap(),
                            ));
                            if pause_idle {
                                signal(&servers[0].0, libc::SIGSTOP);
                            }
                            link
                        }
                        (_, 0) => {
                            if pause_idle {
                                signal(&servers[0].0, libc::SIGCONT);
                            }
                            let link = protocol(Box::new(
                                Iceoryx2Transport::connect(&iopt, "bench", timeout).unwrap(),
                            ));
                            if pause_idle {
                                signal(&servers[0].0, libc::SIGSTOP);
                            }
                            link
                        }
                        _ => Box::new(bare_iox(&iopt)),
                    }
                })
                .collect();
            let mut active: Option<usize> = None;
            let mut activate = |path: usize| {
                let i = server_of(path);
                if pause_idle && active != Some(i) {
                    if let Some(a) = active {
                        signal(&servers[a].0, libc::SIGSTOP);
                    }
                    signal(&servers[i].0, libc::SIGCONT);
                    active = Some(i);
                }
            };
            let out = measure(
                &mut links,
                paced.is_some(),
                args.busy_poll,
                n,
                1000,
                &mut activate,
            );
            if let Some(a) = active {
                signal(&servers[a].0, libc::SIGSTOP);
            }
            for (p, (s, misses)) in out.into_iter().enumerate() {
                let path = paths[p];
                println!(
                    "| {transport} | {path} | {mode} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {misses} |",
                    s.count, s.p50_us, s.p99_us, s.p999_us, s.max_us, s.mean_us
                );
                results.insert((transport, mode, path), s);
            }
        }
        if args.pin {
            pin_to(1);
        }
        for (server, is_service) in servers.iter_mut() {
            if pause_idle {
                signal(server, libc::SIGCONT);
            }
            if *is_service {
                signal(server, libc::SIGTERM);
            } else {
                drop(server.stdin.take());
            }
            let _ = server.wait();
        }
    }
    println!();
    println!("| transport | mode | ratio | p50 | p99 | mean |");
    println!("|---|---|---|---:|---:|---:|");
    for &transport in &transports {
        for (mode, _, _) in modes {
            for (a, b) in [
                ("protocol v1", "bare ping-pong"),
                ("protocol v2", "bare ping-pong"),
                ("protocol v2", "protocol v1"),
            ] {
                let (p, q) = (results[&(transport, mode, a)], results[&(transport, mode, b)]);
                println!(
                    "| {transport} | {mode} | {a} / {b} | {:.2} | {:.2} | {:.2} |",
                    p.p50_us / q.p50_us,
                    p.p99_us / q.p99_us,
                    p.mean_us / q.mean_us
                );
            }
        }
    }
    // SAFETY: every process of this prefix has ended.
    let _ = unsafe { service::iox::remove_domain_segment(&iopt) };
}

fn protocol(t: Box<dyn Transport + Send>) -> Box<dyn RoundTrip> {
    let mut c = ServiceClient::new(t);
    c.reset(&ResetParameters::default()).unwrap();
    Box::new(Protocol(c))
}

fn protocol_v2(t: Box<dyn Transport + Send>) -> Box<dyn RoundTrip> {
    let mut client = ServiceClient::new(t);
    client.reset_v2(&ResetParameters::default()).unwrap();
    Box::new(ProtocolV2 { client, applied: 0.0 })
}

fn bare_zenoh(options: &ZenohOptions, timeout: Duration) -> BareZenoh {
    let session = zenoh::open(options.config("client").unwrap()).wait().unwrap();
    let querier = session
        .declare_querier(ECHO)
        .target(QueryTarget::BestMatching)
        .consolidation(ConsolidationMode::None)
        .express(true)
        .timeout(timeout)
        .wait()
        .unwrap();
    BareZenoh {
        _session: session,
        querier,
        busy_poll: options.busy_poll,
    }
}

fn bare_iox(options: &Iceoryx2Options) -> BareIox {
    let node = options.node("bench-client").unwrap();
    let client = node
        .service_builder(&service_name(ECHO).unwrap())
        .request_response::<Ping, Pong>()
        .open()
        .unwrap()
        .client_builder()
        .create()
        .unwrap();
    let event = |n: &str| {
        node.service_builder(&service_name(n).unwrap())
            .event()
            .open()
            .unwrap()
    };
    BareIox {
        notifier: event(ECHO).notifier_builder().create().unwrap(),
        listener: event(&reply_event(ECHO)).listener_builder().create().unwrap(),
        client,
        busy_poll: options.busy_poll,
        _node: node,
    }
}
