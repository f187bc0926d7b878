//! `pendubot` from the outside.

mod common;

use common::pendubot;

use std::path::{Path, PathBuf};

fn temp_dir(name: &str) -> common::TempPath {
    common::temp_dir("cli", name)
}

fn write_config(dir: &Path, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("config.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn run_writes_trace_metrics_and_plots_and_prints_json() {
    let dir = temp_dir("run");
    let out = pendubot(&["run", "--duration", "1", "--out", dir.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is the metrics JSON");
    let keys = [
        "max_abs_tracking_error",
        "max_abs_tracking_error_before_disturbance",
        "rms_tracking_error",
        "max_abs_torque",
        "theta1_range",
        "theta2_range",
        "steps",
        "wall_time_s",
    ];
    let obj = json.as_object().unwrap();
    assert_eq!(obj.len(), keys.len());
    for k in keys {
        assert!(obj.contains_key(k), "missing {k}");
    }
    assert_eq!(json["steps"], 1000);
    assert_eq!(json["theta1_range"].as_array().unwrap().len(), 2);
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(on_disk["steps"], json["steps"]);
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,theta1,theta2,omega1,omega2,tau1,flat_output,flat_reference,tracking_error,disturbance_estimate,applied"
    );
    assert_eq!(lines.count(), 1000);
    for png in ["flat_output.png", "angles.png", "torque.png"] {
        let bytes = std::fs::read(dir.join(png)).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{png} is a PNG");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_summary_table_is_the_default_output() {
    let dir = temp_dir("table");
    let out = pendubot(&[
        "run",
        "--duration",
        "0.5",
        "--no-plots",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("max |tracking error|") && text.contains("steps") && text.contains("500"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unknown_keys_and_bad_values_are_named_and_nothing_is_written() {
    let dir = temp_dir("bad");
    let cases = [
        ("[controller.eso]\nalpha_one = 4.4\n", "alpha_one"),
        ("[controller.eso]\nalpha1 = 1.5\n", "controller.eso.alpha1"),
        ("[plant]\nsubsteps = 0\n", "plant.substeps"),
        ("[experiment]\nduration = -3.0\n", "experiment.duration"),
        ("[controller]\ntorque_limit = \"big\"\n", "torque_limit"),
        ("[nonsense]\nx = 1\n", "nonsense"),
    ];
    for (text, key) in cases {
        let config = write_config(&dir, text);
        let out_dir = dir.join("out");
        let out = pendubot(&[
            "run",
            "--config",
            config.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        assert!(!out.status.success(), "{text} was accepted");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains(key),
            "error for {text:?} does not name {key}: {stderr}"
        );
        assert!(!out_dir.exists(), "output written despite the error");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_printed_defaults_are_a_valid_config_that_gives_the_default_run() {
    let dir = temp_dir("defaults");
    let out = pendubot(&["config"]);
    assert!(out.status.success());
    let config = write_config(&dir, &String::from_utf8(out.stdout).unwrap());
    let run = |extra: &[&str], name: &str| {
        let o = dir.join(name);
        let mut args = vec![
            "run",
            "--duration",
            "6",
            "--no-plots",
            "--out",
            o.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let out = pendubot(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        std::fs::read(o.join("trace.csv")).unwrap()
    };
    assert_eq!(run(&[], "a"), run(&["--config", config.to_str().unwrap()], "b"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn no_disturbance_removes_the_pulses() {
    let dir = temp_dir("nodist");
    let metrics = |extra: &[&str]| {
        let mut args = vec![
            "run",
            "--duration",
            "32",
            "--no-plots",
            "--json",
            "--out",
            dir.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let out = pendubot(&args);
        assert!(out.status.success());
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let with = metrics(&[]);
    let without = metrics(&["--no-disturbance"]);
    let e = |v: &serde_json::Value| v["max_abs_tracking_error"].as_f64().unwrap();
    assert!(e(&with) > 2.0 * e(&without), "{with} vs {without}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fmu_without_controller_fmu_is_an_error_not_ignored() {
    let dir = temp_dir("fmu-alone");
    let out = pendubot(&[
        "run",
        "--fmu",
        "some.fmu",
        "--duration",
        "0.01",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--controller fmu"), "{stderr}");
    assert!(!dir.exists(), "output written despite the error");
}

/// A configuration far outside any Pendubot fails at once, naming the key, with
/// every controller link: nothing is connected, loaded, run or written first.
#[test]
fn a_gravity_of_1e308_fails_fast_naming_the_key_with_every_controller() {
    let dir = temp_dir("g1e308");
    let config = write_config(&dir, "[controller.model]\ng = 1e308\n");
    let out_dir = dir.join("out");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let cases: Vec<Vec<&str>> = vec![
        vec!["--controller", "inproc"],
        vec!["--controller", "fmu", "--fmu", "/nonexistent/PendubotADRC.fmu"],
        vec!["--controller", "zenoh", "--connect", &endpoint],
        vec![
            "--controller",
            "iceoryx2",
            "--iceoryx2-prefix",
            "adrc_cli_g1e308_",
        ],
    ];
    for extra in cases {
        let mut args = vec![
            "run",
            "--config",
            config.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ];
        args.extend_from_slice(&extra);
        let started = std::time::Instant::now();
        let out = pendubot(&args);
        let took = started.elapsed();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{extra:?}: {stderr}");
        assert!(
            stderr.contains("controller.model.g") && stderr.contains("must be in [0.1, 100]"),
            "{extra:?}: {stderr}"
        );
        assert!(
            !stderr.contains("fmu") && !stderr.contains("zenoh") && !stderr.contains("iceoryx2"),
            "{extra:?}: the link was opened before the check: {stderr}"
        );
        assert!(
            took < std::time::Duration::from_secs(5),
            "{extra:?} took {took:?}"
        );
        assert!(!out_dir.exists(), "output written despite the error");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Absurd numbers on the command line are clear errors of the parser (exit 2),
/// never a panic; a duration in the file is bounded the same way.
#[test]
fn absurd_numbers_are_refused() {
    let dir = temp_dir("absurd");
    let out_dir = dir.join("out");
    let absurd = [
        "NaN", "inf", "-inf", "1e30", "1e308", "-1", "0", "-0", "1e-300", "five",
    ];
    let mut flags = vec![("--duration", vec![])];
    if cfg!(feature = "service") {
        flags.push(("--service-timeout", vec!["--controller", "zenoh"]));
    }
    for (flag, extra) in flags {
        for value in absurd {
            let mut args = vec!["run", "--out", out_dir.to_str().unwrap()];
            args.extend_from_slice(&extra);
            args.extend_from_slice(&[flag, value]);
            let out = pendubot(&args);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{flag} {value}: {stderr}");
            assert!(
                stderr.contains(&format!("invalid value '{value}' for '{flag}"))
                    && stderr.contains("must be a number of seconds"),
                "{flag} {value}: {stderr}"
            );
            assert!(!stderr.contains("panicked"), "{stderr}");
        }
    }
    // In the file, experiment.duration is bounded by the number of samples.
    for text in [
        "[experiment]\nduration = 1e30\n",
        "[experiment]\nduration = 1e-300\n",
        "[experiment]\nduration = 20000.0\n",
    ] {
        let config = write_config(&dir, text);
        let out = pendubot(&[
            "run",
            "--config",
            config.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{text}: {stderr}");
        assert!(stderr.contains("experiment.duration"), "{text}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    assert!(!out_dir.exists(), "output written despite the errors");
    let _ = std::fs::remove_dir_all(&dir);
}
