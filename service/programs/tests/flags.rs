//! The programs' command lines are a contract with their users' scripts: the flags
//! (some declared in the service library's `args`, some here), in order, and their
//! defaults, and the ranges of their values (an absurd number is a clear error,
//! never a panic).

mod common;

use std::process::Command;

/// The long flags of `program --help`, in order, each with its default if it has one.
fn flags(program: &str, args: &[&str]) -> Vec<(String, Option<String>)> {
    let out = Command::new(program).args(args).arg("--help").output().unwrap();
    assert!(out.status.success(), "{program} --help");
    let text = String::from_utf8(out.stdout).unwrap();
    let mut found: Vec<(String, Option<String>)> = Vec::new();
    for line in text.lines().map(str::trim) {
        let line = line
            .strip_prefix("-h, ")
            .or(line.strip_prefix("-V, "))
            .unwrap_or(line);
        if let Some(rest) = line.strip_prefix("--") {
            let name = rest.split([' ', '=']).next().unwrap();
            found.push((format!("--{name}"), None));
        }
        if let Some(default) = line.split("[default: ").nth(1) {
            let value = default.trim_end_matches(']').to_owned();
            found.last_mut().expect("a default after its flag").1 = Some(value);
        }
    }
    found
}

fn expected(list: &[(&str, Option<&str>)]) -> Vec<(String, Option<String>)> {
    list.iter()
        .map(|(f, d)| (f.to_string(), d.map(str::to_owned)))
        .collect()
}

#[test]
fn the_server_keeps_its_flags() {
    assert_eq!(
        flags(env!("CARGO_BIN_EXE_pendubot-adrc-service"), &[]),
        expected(&[
            ("--transport", None),
            ("--instance", None),
            ("--protocols", Some("v1,v2")),
            ("--listen", None),
            ("--connect", None),
            ("--zenoh-lowlatency", None),
            ("--config", None),
            ("--multicast-scouting", None),
            ("--session-timeout", Some("5")),
            ("--iceoryx2-prefix", None),
            ("--busy-poll", None),
            ("--cpu", None),
            ("--rt-priority", None),
            ("--mlockall", None),
            ("--help", None),
            ("--version", None),
        ])
    );
}

#[test]
fn the_bench_keeps_its_flags() {
    let bench = env!("CARGO_BIN_EXE_service-bench");
    assert_eq!(
        flags(bench, &[]),
        expected(&[
            ("--duration", Some("60")),
            ("--back-to-back", Some("60000")),
            ("--busy-poll", None),
            ("--zenoh-lowlatency", None),
            ("--pin", None),
            ("--only", None),
            ("--cpu", None),
            ("--rt-priority", None),
            ("--mlockall", None),
            ("--help", None),
        ])
    );
    assert_eq!(
        flags(bench, &["echo-server"]),
        expected(&[
            ("--listen", None),
            ("--prefix", None),
            ("--busy-poll", None),
            ("--transport", None),
            ("--zenoh-lowlatency", None),
            ("--help", None),
        ])
    );
}

/// Absurd values of a numeric flag: each is refused by the parser (clap's usage
/// error, exit 2) with a message naming the flag and its range, never a panic.
const ABSURD: [&str; 10] = [
    "NaN", "inf", "-inf", "1e30", "1e308", "-1", "0", "-0", "1e-300", "five",
];

fn refused(program: &str, args: &[&str], flag: &str, value: &str) {
    let out = Command::new(program)
        .args(args)
        .args([flag, value])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{program} {flag} {value}: {:?}\n{stderr}",
        out.status
    );
    assert!(!stderr.contains("panicked"), "{flag} {value}: {stderr}");
    assert!(
        stderr.contains(&format!("invalid value '{value}' for '{flag}")),
        "{flag} {value}: {stderr}"
    );
}

#[test]
fn the_server_refuses_absurd_session_timeouts() {
    let server = env!("CARGO_BIN_EXE_pendubot-adrc-service");
    for value in ABSURD.into_iter().chain(["86400.5", "1e-4"]) {
        refused(
            server,
            &["--transport", "zenoh", "--instance", "a"],
            "--session-timeout",
            value,
        );
    }
    let out = Command::new(server)
        .args([
            "--transport",
            "zenoh",
            "--instance",
            "a",
            "--session-timeout",
            "1e30",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("must be a number of seconds from 0.001 to 86400 (1 ms to 1 day), got 1e30"),
        "{stderr}"
    );
}

#[test]
fn the_server_takes_session_timeouts_at_the_ends_of_their_range() {
    for value in ["0.001", "86400"] {
        let target = common::Target::zenoh();
        let server = common::Server::start(&target, &["a"], &["--session-timeout", value]);
        let (status, _) = server.terminate();
        assert!(status.success(), "--session-timeout {value}: {status}");
    }
}

#[test]
fn the_server_refuses_an_instance_named_twice() {
    let server = env!("CARGO_BIN_EXE_pendubot-adrc-service");
    common::on_iceoryx2(|target| {
        for instances in [&["a", "a"][..], &["a", "b", "c", "b"][..]] {
            let mut cmd = Command::new(server);
            cmd.args(target.server_args());
            for i in instances {
                cmd.args(["--instance", i]);
            }
            let out = cmd.output().unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{instances:?}: {stderr}");
            let twice = instances.last().unwrap();
            assert!(
                stderr.contains(&format!(
                    "--instance: instance \"{twice}\" is given more than once"
                )),
                "{instances:?}: {stderr}"
            );
            assert!(
                out.stdout.is_empty(),
                "it served: {}",
                String::from_utf8_lossy(&out.stdout)
            );
        }
    });
}

#[test]
fn the_bench_refuses_absurd_numbers() {
    let bench = env!("CARGO_BIN_EXE_service-bench");
    for value in ABSURD.into_iter().chain(["3600.5"]) {
        refused(bench, &[], "--duration", value);
    }
    for value in ABSURD
        .into_iter()
        .chain(["10000001", "18446744073709551615", "1e3"])
    {
        refused(bench, &[], "--back-to-back", value);
    }
    refused(bench, &[], "--only", "carrier-pigeon");
}

#[test]
fn the_bench_takes_the_smallest_run() {
    let out = Command::new(env!("CARGO_BIN_EXE_service-bench"))
        .args(["--only", "zenoh", "--duration", "0.001", "--back-to-back", "1"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!stdout.contains("inf") && !stdout.contains("NaN"), "{stdout}");
}
