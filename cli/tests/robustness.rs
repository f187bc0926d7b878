//! `pendubot robustness` from the outside: the whole suite, thinned by `--quick`,
//! and its refusals of bad input.

mod common;

use common::pendubot;

fn temp_dir(name: &str) -> common::TempPath {
    common::temp_dir("robustness", name)
}

#[test]
fn the_quick_suite_runs_every_family_for_every_controller() {
    let dir = temp_dir("quick");
    let out = pendubot(&["robustness", "--quick", "--json", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let scores: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is scores.json");
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("scores.json")).unwrap()).unwrap();
    assert_eq!(scores["controllers"], on_disk["controllers"]);
    let families = [
        "model",
        "noise",
        "torque_noise",
        "torque_response",
        "delay",
        "perturbation",
    ];
    for c in ["adrc", "adrc-zoh", "lqr", "preview", "replanning"] {
        let s = &scores["controllers"][c];
        let mut sum = 0.0;
        for f in families {
            let v = s["families"][f].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&v), "{c} {f} {v}");
            sum += v;
        }
        assert!((s["overall"].as_f64().unwrap() - sum / 6.0).abs() < 1e-12);
        assert_eq!(s["nominal"]["pass"], true, "{c}: the nominal run passes");
        for fig in families.iter().filter(|f| **f != "model").chain(&["model"]) {
            assert!(dir.join(format!("{fig}_{c}.png")).exists(), "{fig}_{c}.png");
        }
    }
    assert!(dir.join("scores.png").exists());

    let csv = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for key in [
        "family",
        "parameter",
        "value",
        "seed",
        "controller",
        "pass",
        "reason",
        "reproduce",
    ] {
        assert!(header.contains(&key), "{key}");
    }
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len() as u64, scores["suite"]["runs"].as_u64().unwrap());
    // The finding of issue 13: friction on the passive joint is fatal to every
    // controller here, while joint 1's is not, for the ADRC.
    let verdict = |controller: &str, parameter: &str, value: &str| {
        rows.iter()
            .find(|r| {
                r.split(',').nth(1) == Some(controller)
                    && r.split(',').nth(3) == Some(parameter)
                    && r.split(',').nth(4) == Some(value)
            })
            .map(|r| r.split(',').nth(7).unwrap().to_owned())
            .unwrap_or_else(|| panic!("{controller} {parameter} {value}"))
    };
    for c in ["adrc", "adrc-zoh", "lqr"] {
        assert_eq!(verdict(c, "viscous2", "0.024"), "false", "{c}");
        assert_eq!(verdict(c, "coulomb2", "0.076"), "false", "{c}");
    }
    // Issue 14: the preview tracker identifies a viscous joint 2 and tracks through
    // it; a Coulomb joint 2 still defeats it.
    for value in ["0.012", "0.024"] {
        assert_eq!(verdict("preview", "viscous2", value), "true", "{value}");
    }
    assert_eq!(verdict("preview", "coulomb2", "0.076"), "false");
    // The replanning controller tells the two frictions apart and passes both.
    for (parameter, value) in [
        ("viscous2", "0.012"),
        ("viscous2", "0.024"),
        ("coulomb2", "0.038"),
        ("coulomb2", "0.076"),
        ("coulomb1", "0.29"),
    ] {
        assert_eq!(
            verdict("replanning", parameter, value),
            "true",
            "{parameter} {value}"
        );
    }
    // An actuator that goes twice the way to the command each sample (r = 2) leaves
    // a mode at the Nyquist frequency undamped: the replanning controller commands
    // nothing there on its viscous path, and passes with the paper's ADRC.
    for c in ["adrc", "preview", "replanning"] {
        assert_eq!(verdict(c, "r", "2"), "true", "{c}");
    }
    assert_eq!(verdict("adrc", "viscous1", "0.09"), "true");
    assert_eq!(verdict("adrc", "m2", "1.25"), "true");
    assert_eq!(verdict("adrc", "m2", "0.75"), "true");

    // A row reproduced: its --config file and the same numbers.
    let row = rows
        .iter()
        .find(|r| r.contains(",adrc,model,beta1,1.25,"))
        .unwrap();
    let number = row.split(',').next().unwrap();
    let rep = pendubot(&[
        "robustness",
        "--quick",
        "--json",
        "--out",
        dir.to_str().unwrap(),
        "--reproduce",
        number,
    ]);
    assert!(rep.status.success(), "{}", String::from_utf8_lossy(&rep.stderr));
    let rep: serde_json::Value = serde_json::from_slice(&rep.stdout).unwrap();
    let fields: Vec<&str> = row.split(',').collect();
    let before: f64 = fields[10].parse().unwrap();
    assert_eq!(rep["outcome"]["max_abs_ef_before_22s"].as_f64().unwrap(), before);
    let config = rep["config"].as_str().unwrap();
    let run_dir = dir.join("rerun");
    let run = pendubot(&[
        "run",
        "--config",
        config,
        "--out",
        run_dir.to_str().unwrap(),
        "--no-plots",
        "--json",
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let metrics: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(
        metrics["max_abs_tracking_error_before_disturbance"]
            .as_f64()
            .unwrap(),
        before
    );
}

#[test]
fn bad_input_is_refused_before_anything_runs() {
    let dir = temp_dir("bad");
    let d = dir.to_str().unwrap();
    for (args, says) in [
        (
            vec!["robustness", "--controller", "pid", "--out", d],
            "unknown controller",
        ),
        (vec!["robustness", "--jobs", "0", "--out", d], "--jobs 0"),
        (
            vec!["robustness", "--quick", "--reproduce", "100000", "--out", d],
            "no such row",
        ),
    ] {
        let out = pendubot(&args);
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!dir.join("runs.csv").exists());
    }
    // --out under a regular file cannot be created.
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let under = file.join("out");
    let out = pendubot(&["robustness", "--quick", "--out", under.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--out"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
