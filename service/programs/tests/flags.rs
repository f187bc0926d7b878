//! The programs' command lines are a contract with their users' scripts: the flags
//! (some declared in the service library's `args`, some here), in order, and their
//! defaults.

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
            ("--listen", None),
            ("--connect", None),
            ("--zenoh-lowlatency", None),
            ("--config", None),
            ("--multicast-scouting", None),
            ("--session-timeout", Some("5")),
            ("--iceoryx2-prefix", None),
            ("--busy-poll", None),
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
