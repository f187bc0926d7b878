//! Across hosts, through the real router (issue 12): the rig (`pendubot run
//! --controller zenoh`) and the service (`pendubot-adrc-service`) in two network
//! namespaces joined by a veth pair (10.77.0.1 and 10.77.0.2, inside them only),
//! meeting through `zenohd` (the zenoh of Cargo.lock, installed by
//! scripts/setup.sh), both sides in zenoh client mode: neither listens on the veth,
//! so everything goes through the router.
//!
//! - lockstep through the router gives the trace of `--controller inproc`, to the
//!   bit, and the instance's liveliness token is seen from the rig's namespace;
//! - a router killed in the middle of a session ends the rig with a clear error in
//!   bounded time (never a hang), and once it is restarted the service is reached
//!   again;
//! - with `impairment-proxy` between the rig and the router (0.2 ms each way),
//!   lockstep waits and the trace is still the same to the bit.
//!
//! Needs root and `ip` (iproute2); without them every test here fails and says so.
//! The programs: this package's (cargo builds them for its tests) and `pendubot`,
//! found beside them: `cargo build --release -p pendubot-cli -p service-programs`
//! first (`cargo test --workspace` builds it too). The tests take turns: each
//! starts a router, a service and a rig on a 2-core machine.

mod common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::lab::{
    locked_zenoh_version, metric, next_number, pendubot_with_clients, repo, require_root, turn, venv_python,
    zenohd, Proc,
};

/// The router's side of the veth pair.
const ROUTER_ADDR: &str = "10.77.0.1";
/// The rig's side.
const RIG_ADDR: &str = "10.77.0.2";
/// The router's endpoint, in the router's namespace.
const ROUTER_ENDPOINT: &str = "tcp/10.77.0.1:7447";
/// Prefix of every namespace these tests create (then the pid).
const NS_PREFIX: &str = "adrcnet";
/// The simulated time of the bit-identical runs (s).
const DURATION: &str = "5";

/// What every test here needs: root, `ip`, the router, `pendubot`, the venv's Python.
struct Tools {
    zenohd: PathBuf,
    pendubot: PathBuf,
    service: PathBuf,
    proxy: PathBuf,
    python: PathBuf,
}

impl Tools {
    fn find() -> Tools {
        require_root(
            "netns.rs",
            "it creates network namespaces and a veth pair with `ip netns` / `ip link`",
        );
        let ip = Command::new("ip").arg("-V").output();
        assert!(
            matches!(&ip, Ok(o) if o.status.success()),
            "service/programs/tests/netns.rs needs `ip` (Debian package iproute2): {ip:?}"
        );
        Tools {
            zenohd: zenohd(),
            pendubot: pendubot_with_clients("--connect"),
            service: env!("CARGO_BIN_EXE_pendubot-adrc-service").into(),
            proxy: env!("CARGO_BIN_EXE_impairment-proxy").into(),
            python: venv_python(),
        }
    }
}

/// Runs `ip` with `args`; panics with what it said if it fails.
fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().unwrap();
    assert!(
        out.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The pids in a namespace (`ip netns pids`).
fn pids_in(ns: &str) -> Vec<i32> {
    let out = Command::new("ip").args(["netns", "pids", ns]).output().unwrap();
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .filter_map(|p| p.parse().ok())
        .collect()
}

/// Kills what is left in a namespace of ours and deletes it.
fn remove_namespace(ns: &str) {
    for pid in pids_in(ns) {
        // SAFETY: kill has no memory preconditions; the pid is in our namespace.
        unsafe { libc::kill(pid, libc::SIGKILL) };
    }
    let _ = Command::new("ip").args(["netns", "del", ns]).output();
}

/// Namespaces left by an earlier run of these tests that was killed (its pid gone).
fn remove_stale_namespaces() {
    let out = Command::new("ip").args(["netns", "list"]).output().unwrap();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let name = line.split_whitespace().next().unwrap_or_default();
        let Some(rest) = name.strip_prefix(NS_PREFIX) else {
            continue;
        };
        let pid = rest.split('x').next().unwrap_or_default();
        if !pid.is_empty()
            && pid.bytes().all(|b| b.is_ascii_digit())
            && !Path::new(&format!("/proc/{pid}")).exists()
        {
            remove_namespace(name);
        }
    }
}

/// The two namespaces, the veth pair and a directory for the files; all removed
/// on drop (with whatever still runs in the namespaces).
struct Net {
    router_ns: String,
    rig_ns: String,
    veth: [String; 2],
    dir: PathBuf,
}

impl Net {
    fn new() -> Net {
        remove_stale_namespaces();
        let (pid, n) = (std::process::id(), next_number());
        let tag = format!("{pid}x{n}");
        let dir = std::env::temp_dir().join(format!("adrc-netns-{tag}"));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        // The guard first, so that a failure half-way removes what was made.
        let net = Net {
            router_ns: format!("{NS_PREFIX}{tag}r"),
            rig_ns: format!("{NS_PREFIX}{tag}c"),
            // Interface names: at most 15 bytes (pid ≤ 7 digits).
            veth: [format!("var{tag}"), format!("vac{tag}")],
            dir,
        };
        ip(&["netns", "add", &net.router_ns]);
        ip(&["netns", "add", &net.rig_ns]);
        ip(&[
            "link",
            "add",
            &net.veth[0],
            "type",
            "veth",
            "peer",
            "name",
            &net.veth[1],
        ]);
        for (ns, dev, addr) in [
            (&net.router_ns, &net.veth[0], ROUTER_ADDR),
            (&net.rig_ns, &net.veth[1], RIG_ADDR),
        ] {
            ip(&["link", "set", dev, "netns", ns]);
            ip(&["-n", ns, "addr", "add", &format!("{addr}/24"), "dev", dev]);
            ip(&["-n", ns, "link", "set", dev, "up"]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
        }
        net
    }

    /// Writes `text` into this test's directory.
    fn file(&self, name: &str, text: &str) -> PathBuf {
        let path = self.dir.join(name);
        fs::write(&path, text).unwrap();
        path
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        remove_namespace(&self.rig_ns);
        remove_namespace(&self.router_ns);
        // Still here only if it was never moved into a namespace.
        let _ = Command::new("ip").args(["link", "del", &self.veth[0]]).output();
        let _ = fs::remove_dir_all(&self.dir);
    }
}

/// A program started in a namespace (`ip netns exec`, which execs it: the child is
/// the program), its output in files; killed on drop.
/// Starts `program` with `args` in namespace `ns`, its output in `net`'s directory.
fn start(net: &Net, ns: &str, what: &str, program: &Path, args: &[&str]) -> Proc {
    let mut command = Command::new("ip");
    command.args(["netns", "exec", ns]).arg(program).args(args);
    Proc::spawn(command, &net.dir, what, what.to_owned())
}

/// The router, in the router's namespace, listening on its veth address only.
fn start_router(net: &Net, tools: &Tools) -> Proc {
    let mut router = start(
        net,
        &net.router_ns,
        "zenohd",
        &tools.zenohd,
        &[
            "--listen",
            ROUTER_ENDPOINT,
            "--no-multicast-scouting",
            "--cfg",
            "plugins_loading/enabled:false",
        ],
    );
    router.wait_for(
        &format!("Zenoh can be reached at: {ROUTER_ENDPOINT}"),
        Duration::from_secs(30),
    );
    router
}

/// The service in the router's namespace, a zenoh client of the router (its
/// `--config` file: client mode, no listener, no scouting), with `extra` flags.
fn start_service(net: &Net, tools: &Tools, instance: &str, extra: &[&str]) -> Proc {
    let config = net.file(
        "service.json5",
        &format!(
            "{{ mode: \"client\", connect: {{ endpoints: [\"{ROUTER_ENDPOINT}\"] }}, \
             scouting: {{ multicast: {{ enabled: false }} }} }}"
        ),
    );
    let mut args = vec![
        "--transport",
        "zenoh",
        "--instance",
        instance,
        "--config",
        config.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let mut service = start(net, &net.router_ns, "service", &tools.service, &args);
    service.wait_for("pendubot-adrc-service: serving", Duration::from_secs(30));
    service
}

/// The liveliness check (and the router's view of its sessions), run with the
/// venv's eclipse-zenoh as a client of the router: prints `alive KEY` for each
/// token and `session WHATAMI` for each session the router has.
const PROBE: &str = r#"
import json, sys
import zenoh

endpoint, key = sys.argv[1], sys.argv[2]
conf = zenoh.Config()
conf.insert_json5("mode", '"client"')
conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
conf.insert_json5("scouting/multicast/enabled", "false")
with zenoh.open(conf) as session:
    alive = sorted(str(r.ok.key_expr) for r in session.liveliness().get(key, timeout=5.0) if r.ok is not None)
    routers = [json.loads(r.ok.payload.to_string()) for r in session.get("@/*/router", timeout=5.0) if r.ok is not None]
for key in alive:
    print("alive", key)
for router in routers:
    for s in router.get("sessions", []):
        print("session", s.get("whatami"))
"#;

/// What the probe saw from `ns` through `endpoint`.
struct Seen {
    alive: Vec<String>,
    /// The whatami of every session of the router (the probe's own included).
    sessions: Vec<String>,
    /// All it printed.
    text: String,
}

fn probe(net: &Net, tools: &Tools, ns: &str, endpoint: &str, key: &str) -> Seen {
    let script = net.file("probe.py", PROBE);
    let mut p = start(
        net,
        ns,
        "probe",
        &tools.python,
        &[script.to_str().unwrap(), endpoint, key],
    );
    let status = p.finish(Duration::from_secs(60));
    assert!(
        status.success(),
        "the liveliness probe failed: {status}\n{}",
        p.said()
    );
    let text = p.stdout();
    let list = |what: &str| -> Vec<String> {
        text.lines()
            .filter_map(|l| l.strip_prefix(what))
            .map(|rest| rest.trim().to_owned())
            .collect()
    };
    Seen {
        alive: list("alive "),
        sessions: list("session "),
        text: text.clone(),
    }
}

/// Polls the probe until `want(seen)` or `timeout`; the last sight.
fn probe_until(net: &Net, tools: &Tools, key: &str, want: impl Fn(&Seen) -> bool, timeout: Duration) -> Seen {
    let start = Instant::now();
    loop {
        let seen = probe(net, tools, &net.rig_ns, ROUTER_ENDPOINT, key);
        if want(&seen) || start.elapsed() >= timeout {
            return seen;
        }
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// `pendubot run` in the rig's namespace, a zenoh client of `endpoint`.
fn start_rig(net: &Net, tools: &Tools, endpoint: &str, instance: &str, duration: &str, out: &Path) -> Proc {
    start(
        net,
        &net.rig_ns,
        "rig",
        &tools.pendubot,
        &[
            "run",
            "--controller",
            "zenoh",
            "--connect",
            endpoint,
            "--instance",
            instance,
            "--no-plots",
            "--duration",
            duration,
            "--json",
            "--out",
            out.to_str().unwrap(),
        ],
    )
}

/// The reference: `pendubot run --controller inproc` for `DURATION`.
fn inproc_trace(net: &Net, tools: &Tools) -> Vec<u8> {
    let out = net.dir.join("inproc");
    let run = Command::new(&tools.pendubot)
        .args([
            "run",
            "--controller",
            "inproc",
            "--no-plots",
            "--json",
            "--duration",
            DURATION,
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    fs::read(out.join("trace.csv")).unwrap()
}

/// Runs the rig for `DURATION` through `endpoint` and asserts that its trace is
/// the reference's, to the bit; its metrics JSON.
fn assert_bit_identical(net: &Net, tools: &Tools, endpoint: &str, instance: &str, name: &str) -> String {
    let out = net.dir.join(name);
    let mut rig = start_rig(net, tools, endpoint, instance, DURATION, &out);
    let status = rig.finish(Duration::from_secs(120));
    println!("{name}: {status}\n{}", rig.said());
    assert!(
        status.success(),
        "the rig failed through {endpoint}\n{}",
        rig.said()
    );
    let trace = fs::read(out.join("trace.csv")).unwrap();
    let reference = inproc_trace(net, tools);
    assert!(
        trace.len() > 1000 && trace == reference,
        "{name}: trace.csv through the router ({} bytes) differs from --controller inproc's ({} bytes)",
        trace.len(),
        reference.len()
    );
    rig.stdout()
}

#[test]
fn setup_installs_the_router_of_cargo_locks_zenoh() {
    let setup = fs::read_to_string(repo().join("scripts/setup.sh")).unwrap();
    let want = format!("install_cargo_tool zenohd {} zenohd", locked_zenoh_version());
    assert!(
        setup.lines().any(|l| l.trim() == want),
        "scripts/setup.sh must install the zenohd of Cargo.lock's zenoh: `{want}`"
    );
}

#[test]
fn lockstep_through_the_router_is_bit_identical_and_the_instance_is_alive() {
    let _turn = turn();
    let tools = Tools::find();
    let net = Net::new();
    let instance = "netns";
    let mut router = start_router(&net, &tools);
    let mut service = start_service(&net, &tools, instance, &[]);
    // (b) The token, from the rig's namespace: only through the router (the service
    // is a client and listens nowhere).
    let key = "pendubot/adrc/v1/*/alive";
    let seen = probe_until(
        &net,
        &tools,
        key,
        |s| !s.alive.is_empty(),
        Duration::from_secs(20),
    );
    println!(
        "seen from {} through {ROUTER_ENDPOINT}: {}",
        net.rig_ns, seen.text
    );
    assert_eq!(seen.alive, [format!("pendubot/adrc/v1/{instance}/alive")]);
    // The service and the probe: both clients of the router.
    assert!(
        seen.sessions.len() >= 2 && seen.sessions.iter().all(|w| w == "client"),
        "the router's sessions: {}",
        seen.text
    );
    // (a) Lockstep through the router, to the bit.
    let metrics = assert_bit_identical(&net, &tools, ROUTER_ENDPOINT, instance, "through-router");
    assert_eq!(metric(&metrics, "steps"), 5000.0, "{metrics}");
    // The token goes with the service.
    assert!(service.terminate().success(), "{}", service.said());
    let gone = probe_until(&net, &tools, key, |s| s.alive.is_empty(), Duration::from_secs(20));
    assert!(
        gone.alive.is_empty(),
        "still alive after the service ended: {}",
        gone.text
    );
    assert!(
        router.wait(Duration::ZERO).is_none(),
        "the router ended\n{}",
        router.said()
    );
}

#[test]
fn a_router_killed_mid_session_ends_the_rig_in_bounded_time() {
    let _turn = turn();
    let tools = Tools::find();
    let net = Net::new();
    let instance = "restart";
    let mut router = start_router(&net, &tools);
    // The cut session is freed 1 s after its rig fell silent (not 5), so that a
    // new rig may start one soon after.
    let mut service = start_service(&net, &tools, instance, &["--session-timeout", "1"]);
    // 60 s of simulated time: about 7 s of round trips through the router here,
    // long enough to be cut in the middle.
    let out = net.dir.join("cut");
    let mut rig = start_rig(&net, &tools, ROUTER_ENDPOINT, instance, "60", &out);
    service.wait_for("session started", Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(1));
    assert!(
        rig.wait(Duration::ZERO).is_none(),
        "the rig ended before the cut\n{}",
        rig.said()
    );
    router.kill();
    let killed = Instant::now();
    std::thread::sleep(Duration::from_secs(1));
    let _router = start_router(&net, &tools);
    let status = rig.wait(Duration::from_secs(30).saturating_sub(killed.elapsed()));
    let took = killed.elapsed();
    println!(
        "rig after the router was killed (restarted 1 s later): {status:?} {took:.1?} after the kill\n{}",
        rig.said()
    );
    let Some(status) = status else {
        rig.kill();
        panic!(
            "the rig hung: still running 30 s after the router was killed\n{}",
            rig.said()
        );
    };
    if !status.success() {
        // A clear error: the program's own message, naming what failed.
        let err = rig.stderr();
        assert!(
            err.lines().any(|l| l.starts_with("pendubot: ")) && !err.contains("panicked"),
            "{status}, not a clear error\n{}",
            rig.said()
        );
    }
    // The service, a client, reconnects to the new router: reached again.
    let seen = probe_until(
        &net,
        &tools,
        &format!("pendubot/adrc/v1/{instance}/alive"),
        |s| !s.alive.is_empty(),
        Duration::from_secs(30),
    );
    assert_eq!(
        seen.alive.len(),
        1,
        "the service did not come back: {}\n{}",
        seen.text,
        service.said()
    );
    // A new rig: a new session (tried again while the cut one is not yet freed,
    // or the service not yet back).
    let start = Instant::now();
    loop {
        let again = net.dir.join("again");
        let mut rig = start_rig(&net, &tools, ROUTER_ENDPOINT, instance, "1", &again);
        let status = rig.finish(Duration::from_secs(60));
        if status.success() {
            println!(
                "a new session through the restarted router {:.1?} after the kill",
                killed.elapsed()
            );
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no new session through the restarted router within 30 s\n{}\n{}",
            rig.said(),
            service.said()
        );
        println!("not yet: {}", rig.stderr().trim());
        std::thread::sleep(Duration::from_millis(500));
    }
}

#[test]
fn through_an_impairment_proxy_lockstep_waits_and_stays_bit_identical() {
    let _turn = turn();
    let tools = Tools::find();
    let net = Net::new();
    let instance = "slow";
    let _router = start_router(&net, &tools);
    let _service = start_service(&net, &tools, instance, &[]);
    // The proxy in the rig's namespace, on its loopback, forwarding to the router
    // across the veth: 0.2 ms added each way.
    let mut proxy = start(
        &net,
        &net.rig_ns,
        "proxy",
        &tools.proxy,
        &[
            "--listen",
            "127.0.0.1:0",
            "--upstream",
            &format!("{ROUTER_ADDR}:7447"),
            "--delay-ms",
            "0.2",
            "--jitter-ms",
            "0",
            "--seed",
            "1",
        ],
    );
    let line = proxy.wait_for("impairment-proxy: listening on", Duration::from_secs(30));
    let addr = line.split_whitespace().nth(3).unwrap().to_owned();
    let metrics = assert_bit_identical(&net, &tools, &format!("tcp/{addr}"), instance, "through-proxy");
    assert!(proxy.terminate().success(), "{}", proxy.said());
    let counts = proxy.stderr();
    println!("{counts}");
    // Lockstep waits: every step's request and reply each held 0.2 ms at least.
    let wall = metric(&metrics, "wall_time_s");
    assert!(
        wall >= 5000.0 * 0.4e-3,
        "{wall} s for 5000 steps through 0.4 ms of delay\n{metrics}"
    );
    assert!(
        counts.contains("impairment-proxy: 1 connections;"),
        "the rig did not go through the proxy: {counts}"
    );
}
