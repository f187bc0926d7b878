//! `pendubot friction-analysis` from the outside: its eigenvalue analysis of the
//! paper's controller with friction on joint 2, and that analysis against the
//! nonlinear plant of `pendubot run`.

mod common;

use common::pendubot;

use std::sync::OnceLock;

use serde_json::Value;

fn temp_dir(name: &str) -> common::TempPath {
    let dir = common::temp_dir("friction", name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The analysis of the suite's configuration, run once for the tests of this file.
fn analysis() -> &'static Value {
    static ANALYSIS: OnceLock<Value> = OnceLock::new();
    ANALYSIS.get_or_init(|| {
        let out = pendubot(&["friction-analysis", "--json", "--no-plots"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).expect("stdout is the JSON")
    })
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn the_paper_loop_loses_stability_with_joint_2_friction() {
    let r = analysis();
    let rests = r["rest_configurations"].as_array().unwrap();
    // Without friction the closed loop at upright is stable; its slowest mode is
    // the ESO's slowest pole (−0.1411 1/s for T = 10, a0 = 4, α1 = 4.4).
    assert!(
        (f(&rests[0]["max_re"][0]) + 0.1411).abs() < 1e-3,
        "{}",
        rests[0]["max_re"][0]
    );
    // At upright it is lost between 0.0150 and 0.0156 N·m·s/rad, and the tilted
    // rest configurations lose it earlier.
    let critical: Vec<f64> = rests.iter().map(|x| f(&x["critical_viscous"])).collect();
    assert!((0.0150..0.0156).contains(&critical[0]), "{critical:?}");
    assert!(critical.windows(2).all(|w| w[1] < w[0]), "{critical:?}");
    // The suite's largest value is beyond it everywhere.
    let grid = r["viscous_grid"].as_array().unwrap();
    assert_eq!(f(grid.last().unwrap()), 0.024);
    for rest in rests {
        assert!(
            f(rest["max_re"].as_array().unwrap().last().unwrap()) > 0.5,
            "{rest}"
        );
    }
}

#[test]
fn a_locked_joint_2_reverses_the_sign_of_the_eso_chain() {
    let r = analysis();
    let locked = &r["locked"];
    let (free, stuck, b0) = (
        f(&locked["eso_chain_gain_free"]),
        f(&locked["eso_chain_gain_locked"]),
        f(&locked["eso_input_gain"]),
    );
    assert!((free - b0).abs() < 1e-9 * b0.abs(), "free {free}, 1/Γ {b0}");
    assert!(free < 0.0 && stuck > 0.0, "free {free}, locked {stuck}");
    assert!(f(&locked["max_re"]) > 10.0, "{locked}");
    // The Coulomb rows: every non-zero value of the suite is unstable at rest.
    for row in r["coulomb"].as_array().unwrap().iter().skip(1) {
        assert!(f(&row["max_re"]) > 10.0, "{row}");
    }
}

/// f ≡ 0 forces θ_δ2 = −c_f1 θ_δ1, and the linearised joint-2 equation
/// (β2+β3)θ̈_δ1 + β2θ̈_δ2 + b θ̇_δ2 − gβ5(θ_δ1 + θ_δ2) = 0 then leaves
/// θ̇_δ1 = gβ5β3/((β2+β3) b) · θ_δ1: the zero dynamics of f, unstable, with the
/// zero z = gβ5β3/((β2+β3) b) (docs/FRICTION.md).
#[test]
fn friction_gives_the_flat_output_a_zero_in_the_right_half_plane() {
    let r = analysis();
    // The paper's rig (Section V, ERRATA.md).
    let (m2, l1, lc2, i2, g) = (0.141, 0.33, 0.275, 0.0036, 9.81);
    let (b2, b3, b5) = (m2 * lc2 * lc2 + i2, m2 * l1 * lc2, m2 * lc2);
    let constant = g * b5 * b3 / (b2 + b3);
    for row in r["flat_output_zeros"].as_array().unwrap() {
        let v = f(&row["viscous"]);
        let zeros = row["zeros"].as_array().unwrap();
        if v == 0.0 {
            // f is flat: τ1 first appears in f⁽⁴⁾, and there is no zero.
            assert!(zeros.is_empty(), "{row}");
            assert!(f(&row["tau_gain_f3"]).abs() < 1e-9, "{row}");
            continue;
        }
        assert!(f(&row["tau_gain_f3"]) > 0.0, "{row}");
        assert_eq!(zeros.len(), 1, "{row}");
        let z = f(&zeros[0]["re"]);
        assert!(f(&zeros[0]["im"]).abs() < 1e-9, "{row}");
        assert!(
            (z * v / constant - 1.0).abs() < 1e-6,
            "{row}: z·b = {} against {constant}",
            z * v
        );
    }
}

/// The eigenvalues are those of the nonlinear plant: at rest on the reference,
/// released 0.01 rad off, the run settles below the critical coefficient and
/// leaves the Pendubot above it.
#[test]
fn the_critical_coefficient_is_the_nonlinear_plants() {
    let r = analysis();
    let critical = f(&r["rest_configurations"][0]["critical_viscous"]);
    let run = |viscous2: f64, name: &str| {
        let dir = temp_dir(name);
        let config = dir.join("config.toml");
        std::fs::write(
            &config,
            format!(
                "[plant]\ninitial_state = [1.5807963267948966, 0.0, 0.0, 0.0]\n\
                 [plant.friction]\nviscous = [0.0, {viscous2}]\n\
                 [trajectory]\ninitial = 0.0\n\
                 [experiment]\nduration = 40.0\ndisturbances = []\n"
            ),
        )
        .unwrap();
        let out = pendubot(&[
            "run",
            "--config",
            config.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--json",
            "--no-plots",
        ]);
        (out, dir)
    };
    let (below, dir) = run(0.8 * critical, "below");
    assert!(
        below.status.success(),
        "{}",
        String::from_utf8_lossy(&below.stderr)
    );
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    let last: Vec<f64> = trace
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    // tracking_error is column 9 of trace.csv.
    assert!(last[8].abs() < 1e-3, "e_f at 40 s: {}", last[8]);

    let (above, _) = run(1.3 * critical, "above");
    let grew = !above.status.success() || {
        let m: Value = serde_json::from_slice(&above.stdout).unwrap();
        f(&m["max_abs_tracking_error"]) > 1.0
    };
    assert!(grew, "{}", String::from_utf8_lossy(&above.stdout));
}

/// The error an ideal controller of f leaves of the schedule, but for the zero's
/// all-pass factor: 2s/(s + z) f*, about 2 max|ḟ*|/z for a zero far above the
/// schedule's frequencies; it grows with the friction and passes the suite's
/// 0.15 rad before 22 s within its viscous grid.
#[test]
fn the_zero_leaves_a_tracking_error_that_grows_with_friction() {
    let r = analysis();
    let floor = r["tracking_floor"].as_array().unwrap();
    let errors: Vec<f64> = floor.iter().map(|x| f(&x["max_abs_error"])).collect();
    assert!(errors.windows(2).all(|w| w[1] > w[0]), "{errors:?}");
    // The big move: 2F over 2 s with the rest-to-rest polynomial, whose largest
    // slope is 315/128; F = (β3/β2)(π/5).
    let (m2, l1, lc2, i2) = (0.141, 0.33, 0.275, 0.0036);
    let amplitude = 2.0 * (m2 * l1 * lc2) / (m2 * lc2 * lc2 + i2) * std::f64::consts::PI / 5.0;
    let rate = amplitude * 315.0 / 128.0 / 2.0;
    let first = &floor[0];
    let estimate = 2.0 * rate / f(&first["zero"]);
    assert!(
        (f(&first["max_abs_error"]) / estimate - 1.0).abs() < 0.02,
        "{first} vs {estimate}"
    );
    assert!(*errors.last().unwrap() > 0.3, "{errors:?}");
}

/// Along the paper's run the frozen loop keeps its margin at the rests and loses
/// it at the ends of the moves; with b = 0.0048 the big move's loss is the fall.
#[test]
fn the_frozen_loop_loses_its_margin_in_the_moves() {
    let r = analysis();
    let runs = r["along_run"].as_array().unwrap();
    let series = |run: &Value| -> Vec<(f64, f64)> {
        let t = run["t"].as_array().unwrap();
        let re = run["max_re"].as_array().unwrap();
        t.iter().zip(re).map(|(t, re)| (f(t), f(re))).collect()
    };
    let window = |points: &[(f64, f64)], a: f64, b: f64| {
        points
            .iter()
            .filter(|(t, _)| (a..b).contains(t))
            .map(|(_, re)| *re)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let nominal = &runs[0];
    assert_eq!(f(&nominal["viscous"]), 0.0);
    assert!(nominal["fell_at"].is_null(), "{}", nominal["fell_at"]);
    let points = series(nominal);
    // At rest on the first target (7–10 s) the slowest mode is the ESO's.
    assert!(window(&points, 7.0, 10.4) < 0.0);
    // At the end of the big move the frozen loop has lost its margin even without
    // friction.
    assert!(window(&points, 10.5, 13.0) > 0.5);

    let damped = &runs[1];
    assert_eq!(f(&damped["viscous"]), 0.0048);
    let fell = f(&damped["fell_at"]);
    assert!((11.0..13.0).contains(&fell), "falls at {fell}");
    let points = series(damped);
    assert!(window(&points, 7.0, 10.4) < 0.0);
    assert!(window(&points, 10.5, fell) > 2.0 * window(&series(nominal), 10.5, 13.0));
}

/// The preview tracker, told the plant's joint-2 viscous coefficient, passes every
/// viscous row under the suite's rule; told nothing, it loses them from 0.0048 on,
/// as the paper's controller does. Told a Coulomb friction, its inversion does not
/// converge, and it says so.
#[test]
fn preview_with_the_friction_known_passes_every_viscous_row() {
    let r = analysis();
    let rows = r["preview"]["viscous2"].as_array().unwrap();
    assert_eq!(rows.len(), 21);
    for row in rows {
        let told = &row["told_the_friction"];
        assert_eq!(told["pass"], true, "{row}");
        assert!(f(&told["max_abs_ef_before_22s"]) < 0.01, "{row}");
        assert!(f(&told["max_abs_tau1"]) <= 5.5, "{row}");
    }
    let nominal = &rows[0]["told_nothing"];
    assert_eq!(nominal["pass"], true);
    assert!(f(&nominal["max_abs_ef_before_22s"]) < 0.005, "{nominal}");
    let blind: Vec<bool> = rows
        .iter()
        .map(|row| row["told_nothing"]["pass"] == true)
        .collect();
    assert!(blind[..2].iter().all(|p| *p), "{blind:?}");
    assert!(blind[4..].iter().all(|p| !*p), "{blind:?}");

    let coulomb = r["preview"]["coulomb2"].as_array().unwrap();
    assert_eq!(coulomb[0]["told_the_friction"]["pass"], true);
    for row in &coulomb[1..] {
        let reason = row["told_the_friction"]["reason"].as_str().unwrap();
        assert!(reason.contains("stable inversion did not converge"), "{row}");
    }
}

/// At b0 = β3 cos θ2 · s0, s0 = √(gβ5/(β2 + β3 cos θ2)), the tangent has the
/// unstable mode s0, and τ1 does not reach it (the PBH test); without friction it
/// does. docs/FRICTION.md, "τ1 loses joint 2".
#[test]
fn at_b0_no_feedback_of_tau1_reaches_the_falling_link_2() {
    let r = &analysis()["controllability"];
    let (m2, l1, lc2, i2, g) = (0.141, 0.33, 0.275, 0.0036, 9.81);
    let (b2, b3, b5) = (m2 * lc2 * lc2 + i2, m2 * l1 * lc2, m2 * lc2);
    let rests = r["rest_configurations"].as_array().unwrap();
    assert_eq!(rests.len(), 4);
    let mut previous = f64::INFINITY;
    for row in rests {
        let c2 = f(&row["theta_delta1"]).cos();
        let s0 = (g * b5 / (b2 + b3 * c2)).sqrt();
        assert!((f(&row["unstable_mode"]) - s0).abs() < 1e-12, "{row}");
        assert!((f(&row["viscous"]) - b3 * c2 * s0).abs() < 1e-12, "{row}");
        assert!(f(&row["eigenvalue_distance"]) < 1e-6, "{row}");
        assert!(f(&row["pbh_residual"]) < 1e-9, "{row}");
        assert!(f(&row["pbh_residual_without_friction"]) > 1e-4, "{row}");
        // The tilted rests lose τ1 at smaller coefficients.
        assert!(f(&row["viscous"]) < previous, "{row}");
        previous = f(&row["viscous"]);
    }
    // Every non-zero Coulomb value of the suite has a slope at rest above b0, and
    // passes through it at a rate of a few v (v = 0.01 rad/s).
    let rates = r["coulomb_rate"].as_array().unwrap();
    assert_eq!(rates.len(), 20);
    for w in rates.windows(2) {
        assert!(f(&w[1]["rate"]) > f(&w[0]["rate"]));
    }
    assert!((0.01..0.02).contains(&f(&rates[0]["rate"])), "{}", rates[0]);
    assert!((0.03..0.04).contains(&f(&rates[19]["rate"])), "{}", rates[19]);
}

/// A gain for the free joint (b = 0) and gains for the stuck one (the Coulomb
/// slopes at rest) have θ̇1 entries of opposite signs; each is stable on one side of
/// b0 only, up to where its joint-2 port H(jω) crosses the negative real axis at
/// −1/b, and −1/b0 lies between. The free gain's stick–slip cycle on the nonlinear
/// plant has the describing function's amplitude and grows with c; the stuck gains
/// fall. (The stable ranges are those of the sampled loop at 1 ms, the port the
/// continuous loop's: they agree to 0.2 %.)
#[test]
fn no_fixed_gain_is_stable_on_both_sides_of_b0() {
    let r = &analysis()["controllability"];
    let b0 = -1.0 / f(&r["port_at_b0"]);
    assert!((b0 - 0.04798).abs() < 1e-5, "{b0}");
    let families = r["gain_families"].as_array().unwrap();
    assert_eq!(families.len(), 3);
    for row in families {
        let k = row["gain"].as_array().unwrap();
        assert!(f(&row["mode_distance_at_b0"]) < 1e-6, "{row}");
        let crossings = row["port_crossings"].as_array().unwrap();
        assert_eq!(crossings.len(), 1, "{row}");
        let boundary = -1.0 / f(&crossings[0]["port"]);
        let free = f(&row["design_viscous"]) == 0.0;
        if free {
            assert!(f(&k[2]) < 0.0, "{row}");
            assert!(row["stable_from"].is_null(), "{row}");
            let to = f(&row["stable_to"]);
            assert!(to < b0, "{row}");
            assert!((boundary / to - 1.0).abs() < 2e-3, "{row}");
            let cycles = row["limit_cycles"].as_array().unwrap();
            let h = f(&crossings[0]["port"]).abs();
            for cycle in cycles {
                let c = f(&cycle["coulomb"]);
                let predicted = 4.0 * c * h / std::f64::consts::PI;
                let rate = f(&cycle["max_abs_rate2"]);
                assert!(
                    (rate / predicted - 1.0).abs() < 0.25,
                    "{cycle}: predicted {predicted}"
                );
            }
            let ratio = f(&cycles[1]["max_abs_flat_error"]) / f(&cycles[0]["max_abs_flat_error"]);
            let c_ratio = f(&cycles[1]["coulomb"]) / f(&cycles[0]["coulomb"]);
            assert!((ratio / c_ratio - 1.0).abs() < 0.1, "{ratio} against {c_ratio}");
            // Already the smallest Coulomb value leaves more than the suite's
            // 0.05 rad of the last 5 s.
            assert!(f(&cycles[0]["max_abs_flat_error"]) > 0.05, "{}", cycles[0]);
        } else {
            assert!(f(&k[2]) > 0.0, "{row}");
            assert!(row["stable_to"].is_null(), "{row}");
            let from = f(&row["stable_from"]);
            assert!(from > b0, "{row}");
            assert!((boundary / from - 1.0).abs() < 2e-3, "{row}");
            for cycle in row["limit_cycles"].as_array().unwrap() {
                assert!(cycle["max_abs_rate2"].is_null(), "{cycle}");
            }
        }
    }
}

/// Each fixed gain diverges on the other side of b0, and the two failures are not
/// alike: the free gain on the stiffest stuck joint (the slope of 0.076 N·m at
/// rest) diverges faster than either stuck gain on the free joint, where link 2
/// falls at the pace of gravity. A law that must start without knowing the side
/// loses less time on a wrong guess of "stuck".
#[test]
fn a_free_gain_loses_a_stuck_joint_faster_than_a_stuck_gain_loses_a_free_one() {
    let r = &analysis()["controllability"];
    let families = r["gain_families"].as_array().unwrap();
    let rate = |row: &Value, side: usize| f(&row["growth_rates"][side]["rate"]);
    let stiffest = f(&families[2]["design_viscous"]);
    assert_eq!(f(&families[0]["growth_rates"][1]["viscous"]), stiffest);
    let free = &families[0];
    assert_eq!(f(&free["design_viscous"]), 0.0);
    assert!(rate(free, 0) < 0.0 && rate(free, 1) > 0.0, "{free}");
    for stuck in &families[1..] {
        assert!(rate(stuck, 1) < 0.0 && rate(stuck, 0) > 0.0, "{stuck}");
        assert!(rate(free, 1) > rate(stuck, 0), "{free}\n{stuck}");
    }
}
