//! Faults: a client killed mid-session (the server frees the session and serves
//! the next client), and the server killed mid-session (the client reports within
//! its timeout and a restarted server serves again), over both transports.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use adrc::{sample_instant, Controller, ControllerConfig, Measurement, Schedule};
use common::{on_iceoryx2, Server, Target};
use service::wire::StepRequest;
use service::{ClientError, ResetParameters, Status};

const TIMEOUT: Duration = Duration::from_millis(1500);

fn run_steps(client: &mut service::ServiceClient, steps: u64) {
    let c = ControllerConfig::default();
    let mut reference = Controller::new(&c, Schedule::paper(&c.model.betas())).unwrap();
    for k in 0..steps {
        let (a, b) = (1.57 + 1e-3 * (k as f64).sin(), 1e-3 * (k as f64).cos());
        let r = client.step(k, sample_instant(k, 1e-3), a, b).unwrap();
        let want = reference.step(Measurement { theta1: a, theta2: b }).unwrap();
        assert_eq!(
            r.signals().map(f64::to_bits),
            want.to_array().map(f64::to_bits),
            "k = {k}"
        );
    }
}

/// Run by the parent test as a separate process: a client that steps forever.
#[test]
#[ignore = "a child process of client_killed_mid_session_*"]
fn child_client() {
    let target = match std::env::var("ADRC_CHILD_TARGET") {
        Ok(v) if v.starts_with("zenoh:") => Target::Zenoh(v["zenoh:".len()..].to_owned()),
        Ok(v) if v.starts_with("iceoryx2:") => Target::Iceoryx2(v["iceoryx2:".len()..].to_owned()),
        _ => return,
    };
    let mut client = target.client("rig", TIMEOUT);
    client.reset(&ResetParameters::default()).unwrap();
    for k in 0.. {
        client.step(k, sample_instant(k, 1e-3), 1.57, 0.0).unwrap();
        if k == 200 {
            println!("CHILD STEPPING");
        }
        std::thread::sleep(Duration::from_micros(500));
    }
}

fn client_killed_mid_session(target: Target) {
    let server = Server::start(&target, &["rig"], &["--session-timeout", "0.5"]);
    let spec = match &target {
        Target::Zenoh(e) => format!("zenoh:{e}"),
        Target::Iceoryx2(p) => format!("iceoryx2:{p}"),
    };
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "child_client",
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env("ADRC_CHILD_TARGET", spec)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let out = BufReader::new(child.stdout.take().unwrap());
    let mut stepping = false;
    for line in out.lines().map_while(Result::ok) {
        if line.contains("CHILD STEPPING") {
            stepping = true;
            break;
        }
    }
    assert!(stepping, "the child client never stepped");
    child.kill().unwrap();
    child.wait().unwrap();
    // Give the server more than its session timeout (and its dead-node cleanup).
    std::thread::sleep(Duration::from_millis(1500));
    let mut next = target.client("rig", TIMEOUT);
    let probe = StepRequest {
        seq: 0,
        t: 0.0,
        theta1: 1.57,
        theta2: 0.0,
    };
    // A live session at seq > 200 would say out_of_sequence: the session was freed.
    assert_eq!(
        next.step_unchecked(&probe).unwrap().status(),
        Some(Status::NoSession)
    );
    next.reset(&ResetParameters::default()).unwrap();
    run_steps(&mut next, 1000);
    drop(next);
    let (status, _) = server.terminate();
    assert!(status.success());
}

#[test]
fn client_killed_mid_session_zenoh() {
    client_killed_mid_session(Target::zenoh());
}

#[test]
fn client_killed_mid_session_iceoryx2() {
    on_iceoryx2(client_killed_mid_session);
}

fn server_killed_mid_session(target: Target) {
    let server = Server::start(&target, &["rig"], &[]);
    let mut client = target.client("rig", TIMEOUT);
    client.reset(&ResetParameters::default()).unwrap();
    run_steps(&mut client, 500);
    server.kill();
    let started = Instant::now();
    let err = client
        .step(500, sample_instant(500, 1e-3), 1.57, 0.0)
        .unwrap_err();
    let took = started.elapsed();
    assert!(took <= TIMEOUT + Duration::from_millis(500), "took {took:?}");
    assert!(
        matches!(err, ClientError::Timeout { .. } | ClientError::NoServer(_)),
        "unexpected error: {err}"
    );
    assert!(err.to_string().contains("no reply"), "{err}");
    // A restarted server serves again (it removes what the killed one left).
    let restarted = Server::start(&target, &["rig"], &[]);
    let mut fresh = target.client("rig", TIMEOUT);
    fresh.reset(&ResetParameters::default()).unwrap();
    run_steps(&mut fresh, 1000);
    drop((client, fresh));
    let (status, _) = restarted.terminate();
    assert!(status.success());
}

#[test]
fn server_killed_mid_session_zenoh() {
    server_killed_mid_session(Target::zenoh());
}

#[test]
fn server_killed_mid_session_iceoryx2() {
    on_iceoryx2(server_killed_mid_session);
}

#[test]
fn absent_server_is_a_clear_error() {
    let zenoh = Target::zenoh().transport("nobody", Duration::from_millis(500));
    let e = zenoh.err().expect("no zenoh server");
    assert!(
        e.contains("pendubot-adrc-service") || e.contains("not served"),
        "{e}"
    );
    on_iceoryx2(|target| {
        let e = target
            .transport("nobody", Duration::from_millis(500))
            .err()
            .expect("no iceoryx2 server");
        assert!(
            e.contains("is `pendubot-adrc-service --transport iceoryx2 --instance nobody` running"),
            "{e}"
        );
    });
}

/// The server stopped and continued mid-session (Ctrl-Z and `fg`, or a debugger):
/// the signal interrupts its blocking waits, which must count as spurious
/// wake-ups, not as errors; the session goes on where it was.
fn server_stopped_and_continued(target: Target, extra: &[&str]) {
    let server = Server::start(&target, &["rig"], extra);
    let mut client = target.client("rig", TIMEOUT);
    client.reset(&ResetParameters::default()).unwrap();
    run_steps(&mut client, 300);
    for _ in 0..3 {
        common::signal(server.child.id(), "STOP");
        std::thread::sleep(Duration::from_millis(120));
        common::signal(server.child.id(), "CONT");
        std::thread::sleep(Duration::from_millis(120));
    }
    // The same session: the next sample is 300, and the torques continue.
    let c = ControllerConfig::default();
    let mut reference = Controller::new(&c, Schedule::paper(&c.model.betas())).unwrap();
    for k in 0..600u64 {
        let (a, b) = (1.57 + 1e-3 * (k as f64).sin(), 1e-3 * (k as f64).cos());
        let want = reference.step(Measurement { theta1: a, theta2: b }).unwrap();
        if k >= 300 {
            let got = client.step(k, sample_instant(k, 1e-3), a, b).unwrap();
            assert_eq!(
                got.signals().map(f64::to_bits),
                want.to_array().map(f64::to_bits),
                "step {k}"
            );
        }
    }
    drop(client);
    let (status, _) = server.terminate();
    assert!(
        status.success(),
        "the server did not survive SIGSTOP/SIGCONT: {status}"
    );
}

#[test]
fn server_stopped_and_continued_zenoh() {
    server_stopped_and_continued(Target::zenoh(), &[]);
}

#[test]
fn server_stopped_and_continued_iceoryx2() {
    for extra in [&[][..], &["--busy-poll"][..]] {
        on_iceoryx2(|target| server_stopped_and_continued(target, extra));
    }
}
