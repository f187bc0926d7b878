//! The real-time knobs of `pendubot-adrc-service` (`--cpu`, `--rt-priority`,
//! `--mlockall`, service::realtime): given together, every thread of the server
//! runs on the CPU and under SCHED_FIFO at the priority given, its memory is
//! locked, it says so, and it serves the in-process torques; what the machine
//! refuses ends the server before it serves, with an error that names the flag and
//! what it would take.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use common::{on_iceoryx2, Link, Target};
use service::{ResetParameters, ServiceClient};

const SERVER: &str = env!("CARGO_BIN_EXE_pendubot-adrc-service");
const TIMEOUT: Duration = Duration::from_secs(5);

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() == 0 }
}

/// A resource limit's soft value, `None` for unlimited.
fn soft_limit(resource: libc::__rlimit_resource_t) -> Option<u64> {
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes one rlimit into `limit`, on this frame.
    assert_eq!(unsafe { libc::getrlimit(resource, &mut limit) }, 0);
    (limit.rlim_cur != libc::RLIM_INFINITY).then_some(limit.rlim_cur)
}

/// A field of a `/proc/.../status` file.
fn status_field(path: &str, field: &str) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with(&format!("{field}:")))
        .unwrap_or_else(|| panic!("{field} in {path}"));
    line[field.len() + 1..].trim().to_owned()
}

/// Each thread of `pid`: its name, its allowed CPUs, its scheduling policy and its
/// real-time priority (fields 41 and 40 of /proc/<pid>/task/<tid>/stat).
fn threads(pid: u32) -> Vec<(String, String, u32, u32)> {
    let mut found = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap().flatten() {
        let dir = task.path().display().to_string();
        let Ok(stat) = std::fs::read_to_string(format!("{dir}/stat")) else {
            continue; // a thread that ended meanwhile
        };
        let name = stat[stat.find('(').unwrap() + 1..stat.rfind(')').unwrap()].to_owned();
        // After the name, field 3 (state) is the first.
        let fields: Vec<&str> = stat[stat.rfind(')').unwrap() + 1..].split_whitespace().collect();
        let rt_priority = fields[40 - 3].parse().unwrap();
        let policy = fields[41 - 3].parse().unwrap();
        let cpus = status_field(&format!("{dir}/status"), "Cpus_allowed_list");
        found.push((name, cpus, policy, rt_priority));
    }
    found
}

/// With all three knobs, the server serves the in-process torques from threads that
/// all run on CPU 0 under SCHED_FIFO 10, with its memory locked.
fn all_three_knobs(target: Target) {
    let mut child = Command::new(SERVER)
        .args(target.server_args())
        .args([
            "--instance",
            "rig",
            "--rt-priority",
            "10",
            "--cpu",
            "0",
            "--mlockall",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let lines = |out: Box<dyn std::io::Read + Send>| {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                eprintln!("server: {line}");
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        rx
    };
    let stdout = lines(Box::new(child.stdout.take().unwrap()));
    let stderr = lines(Box::new(child.stderr.take().unwrap()));
    let first = stdout
        .recv_timeout(Duration::from_secs(30))
        .expect("the server did not start");
    assert!(first.contains("serving"), "{first}");
    let applied = stderr.recv_timeout(Duration::from_secs(5)).unwrap();
    assert_eq!(
        applied,
        "pendubot-adrc-service: real-time: CPU 0, SCHED_FIFO priority 10, memory locked (mlockall)"
    );

    let mut config = lockstep::ExperimentConfig::default();
    config.experiment.duration = 2.0;
    let inproc = lockstep::run(&config, &mut lockstep::InProcess(config.controller().unwrap())).unwrap();
    let mut client = ServiceClient::new(target.transport("rig", TIMEOUT).unwrap());
    client.reset(&ResetParameters::default()).unwrap();
    let remote = lockstep::run(&config, &mut Link(client)).unwrap();
    assert_eq!(inproc.trace.rows.len(), remote.trace.rows.len());
    for (a, b) in inproc.trace.rows.iter().zip(&remote.trace.rows) {
        assert_eq!(
            a.values().map(f64::to_bits),
            b.values().map(f64::to_bits),
            "t = {}",
            a.t
        );
    }

    // Every thread, the transport's included, inherited the affinity and the policy.
    let pid = child.id();
    let all = threads(pid);
    assert!(all.len() > 1, "{all:?}");
    for (name, cpus, policy, rt_priority) in &all {
        assert_eq!(cpus, "0", "thread {name}");
        assert_eq!(*policy, libc::SCHED_FIFO as u32, "thread {name}");
        assert_eq!(*rt_priority, 10, "thread {name}");
    }
    let locked = status_field(&format!("/proc/{pid}/status"), "VmLck");
    let kib: u64 = locked.trim_end_matches("kB").trim().parse().unwrap();
    assert!(kib > 0, "VmLck {locked}");

    common::signal(pid, "TERM");
    let status = common::wait_timeout(&mut child, Duration::from_secs(20)).expect("it did not stop");
    assert!(status.success(), "{status:?}");
}

#[test]
fn all_three_knobs_reach_every_thread_and_it_serves() {
    if !is_root() {
        // SCHED_FIFO and mlockall need privileges this test cannot give itself; the
        // refusal is tested below.
        eprintln!("skipped: not root");
        return;
    }
    all_three_knobs(Target::zenoh());
    on_iceoryx2(all_three_knobs);
}

/// The server's output for `args`, run as nobody without capabilities when this
/// test is root (setpriv, util-linux), else as this test's own unprivileged user.
fn unprivileged(args: &[&str]) -> Output {
    let target = Target::zenoh();
    let mut cmd = if is_root() {
        assert!(
            Command::new("setpriv").arg("--version").output().is_ok(),
            "setpriv (util-linux) is needed to run the server unprivileged"
        );
        let mut c = Command::new("setpriv");
        c.args([
            "--reuid=65534",
            "--regid=65534",
            "--clear-groups",
            "--inh-caps=-all",
            SERVER,
        ]);
        c
    } else {
        Command::new(SERVER)
    };
    cmd.args(target.server_args())
        .args(["--instance", "rig"])
        .args(args)
        .output()
        .unwrap()
}

/// Asserts that `out` is a refusal before serving (exit status 1, nothing on stdout,
/// no panic) and gives its stderr.
fn refused_with(out: &Output, what: &str) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{what}: {stderr}");
    assert!(
        out.stdout.is_empty(),
        "{what}: it served: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    stderr
}

#[test]
fn an_unprivileged_rt_priority_is_refused_with_the_privilege_it_needs() {
    if soft_limit(libc::RLIMIT_RTPRIO).is_none_or(|l| l >= 10) {
        eprintln!("skipped: RLIMIT_RTPRIO allows SCHED_FIFO 10 without privileges");
        return;
    }
    let out = unprivileged(&["--rt-priority", "10"]);
    let stderr = refused_with(&out, "--rt-priority 10");
    assert!(
        stderr.contains(
            "pendubot-adrc-service: --rt-priority 10: the kernel answered EPERM (Operation not \
             permitted) to SCHED_FIFO at priority 10: needs root or CAP_SYS_NICE (or an \
             RLIMIT_RTPRIO of at least 10; this process's is "
        ),
        "{stderr}"
    );
}

#[test]
fn an_unprivileged_mlockall_is_refused_with_the_limit() {
    let Some(limit) = soft_limit(libc::RLIMIT_MEMLOCK).filter(|&l| l <= 8 << 20) else {
        eprintln!("skipped: RLIMIT_MEMLOCK above the 8 MiB default");
        return;
    };
    let out = unprivileged(&["--mlockall"]);
    let stderr = refused_with(&out, "--mlockall");
    assert!(
        stderr.contains("pendubot-adrc-service: --mlockall: the kernel answered ENOMEM"),
        "{stderr}"
    );
    assert!(stderr.contains("needs root or CAP_IPC_LOCK"), "{stderr}");
    assert!(
        stderr.contains(&format!("this process's is {} KiB", limit / 1024)),
        "{stderr}"
    );
}

#[test]
fn a_cpu_beyond_the_machine_is_refused_naming_cpu() {
    let target = Target::zenoh();
    let out = Command::new(SERVER)
        .args(target.server_args())
        .args(["--instance", "rig", "--cpu", "4096"])
        .output()
        .unwrap();
    let stderr = refused_with(&out, "--cpu 4096");
    assert!(
        stderr.contains("pendubot-adrc-service: --cpu 4096: no such CPU"),
        "{stderr}"
    );
    assert!(stderr.contains("this process may run on CPUs "), "{stderr}");
    // A CPU a set holds but the machine has not: the kernel's EINVAL.
    let out = Command::new(SERVER)
        .args(target.server_args())
        .args(["--instance", "rig", "--cpu", "1023"])
        .output()
        .unwrap();
    let stderr = refused_with(&out, "--cpu 1023");
    assert!(
        stderr.contains("--cpu 1023: the kernel answered EINVAL (Invalid argument): CPU 1023 does not exist"),
        "{stderr}"
    );
}

#[test]
fn busy_polling_under_fifo_on_one_cpu_is_refused() {
    on_iceoryx2(|target| {
        let out = Command::new(SERVER)
            .args(target.server_args())
            .args([
                "--instance",
                "rig",
                "--busy-poll",
                "--rt-priority",
                "10",
                "--cpu",
                "0",
            ])
            .output()
            .unwrap();
        let stderr = refused_with(&out, "--busy-poll --rt-priority 10 --cpu 0");
        assert!(
            stderr.contains("pendubot-adrc-service: --busy-poll with --rt-priority 10 and --cpu 0: a thread that spins under SCHED_FIFO"),
            "{stderr}"
        );
    });
    let out = Command::new(env!("CARGO_BIN_EXE_service-bench"))
        .args(["--busy-poll", "--rt-priority", "10", "--cpu", "0"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("service-bench: --busy-poll with --rt-priority 10 and --cpu 0:"),
        "{stderr}"
    );
}

#[test]
fn the_bench_takes_the_knobs_too() {
    let bench = env!("CARGO_BIN_EXE_service-bench");
    let out = Command::new(bench)
        .args([
            "--only",
            "zenoh",
            "--duration",
            "0.001",
            "--back-to-back",
            "1",
            "--cpu",
            "4096",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("service-bench: --cpu 4096: no such CPU"),
        "{stderr}"
    );
    // --pin places the threads itself: not with --cpu.
    let out = Command::new(bench)
        .args(["--pin", "--cpu", "0"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("'--pin' cannot be used with '--cpu <N>'"),
        "{stderr}"
    );
}
