//! `pendubot robustness`: RealAIGym's robustness benchmark
//! (dfki-ric-underactuated-lab/double_pendulum, `analysis/benchmark.py`,
//! `benchmark_scores.py`) on the paper's tracking task: six families of
//! perturbations of the plant only, each run judged by fixed pass bounds, each family
//! scored 0..1, the overall score their mean. docs/ROBUSTNESS.md describes it.

use std::f64::consts::FRAC_PI_2;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use rayon::prelude::*;
use serde_json::{json, Value};

use lockstep::{ExperimentConfig, RobustnessCase, RunError};
use plant::disturbance::{random_profile, ProfileRanges};

use crate::robustness_plots;

/// The actuator limit of every run, and each controller's own command limit
/// (N·m): RealAIGym's 6 N·m scaled to our gravity torques.
pub const TORQUE_LIMIT: f64 = 5.5;
/// The Coulomb smoothing rate of every run (rad/s): RealAIGym's atan(100·ω).
pub const COULOMB_VELOCITY: f64 = 0.01;

/// Pass bounds: fixed, the same for every controller.
pub mod bounds {
    /// max |e_f| before 22 s (rad).
    pub const EF_BEFORE: f64 = 0.15;
    /// max |e_f| from 22 s on (rad).
    pub const EF_AFTER: f64 = 0.45;
    /// max |e_f| over the last 5 s (rad).
    pub const EF_LAST: f64 = 0.05;
    /// The time of the first push (s).
    pub const SPLIT: f64 = 22.0;
    /// Length of the final window (s).
    pub const LAST_WINDOW: f64 = 5.0;
    /// |θ1 − π/2| and |θ2| below this throughout (rad): no fall.
    pub const FALL: f64 = std::f64::consts::FRAC_PI_2;
    /// |θ1 − π/2|, |θ2| at the end below this (rad).
    pub const FINAL_ANGLE: f64 = 0.35;
    /// |θ̇1|, |θ̇2| at the end below this (rad/s).
    pub const FINAL_RATE: f64 = 1.0;
}

/// Whether the Pendubot at `state` has fallen (the pass rule: |θ1 − π/2| or |θ2|
/// reached [`bounds::FALL`]).
pub fn fell(state: &plant::State) -> bool {
    (state[0] - FRAC_PI_2).abs() >= bounds::FALL || state[1].abs() >= bounds::FALL
}

/// The six families, in the order of the scores.
pub const FAMILIES: [&str; 6] = [
    "model",
    "noise",
    "torque_noise",
    "torque_response",
    "delay",
    "perturbation",
];

/// One run of the suite, before it is run.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// The family.
    pub family: &'static str,
    /// The parameter varied.
    pub parameter: &'static str,
    /// Its value (SI units; a factor for β's and m2; seconds for the delay; the
    /// profile number for the perturbations).
    pub value: f64,
    /// The level: index of the value in its grid (the unit of the majority vote).
    pub level: usize,
    /// The seed of the run's randomness (0 when it has none).
    pub seed: u64,
    /// Whether the run counts in the family's score.
    pub scored: bool,
    /// The parameter's nominal value (marked in the figures).
    pub nominal: f64,
}

pub fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![a];
    }
    (0..n).map(|i| a + (b - a) * i as f64 / (n - 1) as f64).collect()
}

/// The model family's rows: (parameter, low, high, nominal).
pub const MODEL_ROWS: [(&str, f64, f64, f64); 11] = [
    ("beta1", 0.75, 1.25, 1.0),
    ("beta2", 0.75, 1.25, 1.0),
    ("beta3", 0.75, 1.25, 1.0),
    ("beta4", 0.75, 1.25, 1.0),
    ("beta5", 0.75, 1.25, 1.0),
    ("m2", 0.75, 1.25, 1.0),
    ("viscous1", 0.0, 0.09, 0.0),
    ("viscous2", 0.0, 0.024, 0.0),
    ("coulomb1", 0.0, 0.29, 0.0),
    ("coulomb2", 0.0, 0.076, 0.0),
    ("rotor_inertia", 0.0, 3.7e-3, 0.0),
];

/// The grid sizes: (values per parameter, seeds per noise level, perturbation profiles).
pub fn grid_sizes(quick: bool) -> (usize, u64, u64) {
    if quick {
        (3, 3, 3)
    } else {
        (21, 10, 50)
    }
}

/// Every case of the suite, in a fixed order (the row numbers of `runs.csv`).
pub fn cases(quick: bool) -> Vec<Case> {
    let (n, seeds, profiles) = grid_sizes(quick);
    let mut out = Vec::new();
    let mut push = |family, parameter, value, level, seed, scored, nominal| {
        out.push(Case {
            family,
            parameter,
            value,
            level,
            seed,
            scored,
            nominal,
        })
    };
    for (parameter, lo, hi, nominal) in MODEL_ROWS {
        for (level, v) in linspace(lo, hi, n).into_iter().enumerate() {
            push("model", parameter, v, level, 0, true, nominal);
        }
    }
    for (level, v) in linspace(0.0, 5e-3, n).into_iter().enumerate() {
        for seed in 1..=seeds {
            push("noise", "sigma_theta", v, level, seed, true, 0.0);
        }
    }
    push("noise", "encoder_counts", 10_000.0, 0, 0, false, 0.0);
    for (level, v) in linspace(0.0, 1.4, n).into_iter().enumerate() {
        for seed in 1..=seeds {
            push("torque_noise", "sigma_tau1", v, level, seed, true, 0.0);
        }
    }
    for (level, v) in linspace(0.1, 2.0, n).into_iter().enumerate() {
        push("torque_response", "r", v, level, 0, true, 1.0);
    }
    for (level, v) in linspace(0.0, 0.04, n).into_iter().enumerate() {
        push("delay", "delay_s", v, level, 0, true, 0.0);
    }
    for seed in 1..=profiles {
        push(
            "perturbation",
            "profile",
            seed as f64,
            seed as usize - 1,
            seed,
            true,
            0.0,
        );
    }
    out
}

/// The random perturbation profiles' ranges (issue 13's table).
pub const PROFILE_RANGES: ProfileRanges = ProfileRanges {
    per_joint: 2,
    window: [1.0, 49.0],
    min_distance: 1.0,
    sigma: [0.05, 0.1],
    amplitude: [[0.18, 0.46], [0.05, 0.12]],
};

/// The configuration every run starts from: the paper's experiment (50 s, 1 ms,
/// the two pushes on link 2), the actuator and the controller limited to ±5.5 N·m,
/// the Coulomb smoothing at 0.01 rad/s, `substeps` RK4 sub-steps.
pub fn base_config(controller: &str, substeps: u32) -> anyhow::Result<ExperimentConfig> {
    let mut c = ExperimentConfig::default();
    c.plant.torque_limit = Some(TORQUE_LIMIT);
    c.controller.torque_limit = Some(TORQUE_LIMIT);
    c.plant.friction.coulomb_velocity = COULOMB_VELOCITY;
    c.plant.substeps = substeps;
    baselines::configure(controller, &mut c).map_err(anyhow::Error::msg)?;
    Ok(c)
}

/// The configuration of `case` for `controller`: the plant perturbed, the
/// controller's model nominal.
pub fn case_config(controller: &str, case: &Case, substeps: u32) -> anyhow::Result<ExperimentConfig> {
    let mut c = base_config(controller, substeps)?;
    let v = case.value;
    let p = &mut c.plant;
    match (case.family, case.parameter) {
        ("model", "m2") => p.params.m2 *= v,
        ("model", "viscous1") => p.friction.viscous[0] = v,
        ("model", "viscous2") => p.friction.viscous[1] = v,
        ("model", "coulomb1") => p.friction.coulomb[0] = v,
        ("model", "coulomb2") => p.friction.coulomb[1] = v,
        ("model", "rotor_inertia") => p.rotor_inertia = v,
        ("model", beta) if beta.starts_with("beta") => {
            let i: usize = beta[4..].parse().context("beta index")?;
            p.beta_scale[i - 1] = v;
        }
        ("noise", "sigma_theta") => {
            c.sensor.noise_std = v;
            c.sensor.seed = case.seed;
        }
        ("noise", "encoder_counts") => c.sensor.counts_per_revolution = v as u32,
        ("torque_noise", "sigma_tau1") => {
            p.torque_noise_std = v;
            p.torque_noise_seed = case.seed;
        }
        ("torque_response", "r") => p.torque_response = v,
        ("delay", "delay_s") => c.sensor.delay_samples = (v / c.controller.sample_time).round() as u32,
        ("perturbation", "profile") => {
            c.experiment.gaussian_pulses = random_profile(case.seed, &PROFILE_RANGES)
        }
        (f, q) => bail!("no such case: {f}/{q}"),
    }
    c.robustness = Some(RobustnessCase {
        controller: controller.to_owned(),
        family: case.family.to_owned(),
        parameter: case.parameter.to_owned(),
        value: case.value,
        seed: case.seed,
    });
    Ok(c)
}

/// What one run measured.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outcome {
    /// Whether every pass condition held.
    pub pass: bool,
    /// Why not (empty when it passed).
    pub reason: String,
    /// Samples run (fewer than 50 000 when it fell or diverged).
    pub samples: u64,
    /// max |e_f| for t < 22 s, for t ≥ 22 s, and over the last 5 s (rad).
    pub max_ef: [f64; 3],
    /// RMS e_f (rad).
    pub rms_ef: f64,
    /// max |τ1| commanded (N·m).
    pub max_tau: f64,
    /// Σ |Δθ1 · τ1| (J).
    pub energy: f64,
    /// ∫ τ1² dt (N²·m²·s).
    pub tau_sq: f64,
    /// std(Δτ1) (N·m).
    pub smoothness: f64,
    /// ∫ (θ̇1² + θ̇2²) dt (rad²/s).
    pub omega_sq: f64,
    /// The state at the end [θ1 − π/2, θ2, θ̇1, θ̇2].
    pub final_state: [f64; 4],
    /// Wall time of the run (s).
    pub wall_s: f64,
    /// What the controller reported on itself after the run
    /// (`ControllerLink::report`: the replanning controller's ĉ and replans).
    pub report: Vec<(String, String)>,
}

/// Runs `config` with `controller` and judges it. e_f is computed from the true
/// angles with the controller's nominal flat output (6).
pub fn evaluate(controller: &str, config: &ExperimentConfig) -> Outcome {
    evaluate_link(config, || {
        baselines::link(controller, config).map_err(|e| e.to_string())
    })
}

/// Runs `config` with the controller that `make` builds and judges it by the
/// suite's rules, as [`evaluate`] does; a build error is the run's reason.
pub fn evaluate_link<F>(config: &ExperimentConfig, make: F) -> Outcome
where
    F: FnOnce() -> Result<Box<dyn lockstep::ControllerLink + Send>, String>,
{
    let started = Instant::now();
    let mut o = Outcome {
        max_ef: [0.0; 3],
        ..Outcome::default()
    };
    let lin = match adrc::Linearization::new(&config.controller.model) {
        Ok(l) => l,
        Err(e) => {
            o.reason = format!("controller model: {e}");
            return o;
        }
    };
    let c1 = lin.flat_theta1_coefficient();
    let ts = config.controller.sample_time;
    let last_from = config.experiment.duration - bounds::LAST_WINDOW;
    let mut link = match make() {
        Ok(l) => l,
        Err(e) => {
            o.reason = e;
            return o;
        }
    };
    let mut sum_ef2 = 0.0;
    let mut last_tau: Option<f64> = None;
    let (mut dtau_sum, mut dtau_sq, mut dtau_n) = (0.0, 0.0, 0u64);
    let mut fall: Option<String> = None;
    let mut n = 0u64;
    let mut final_state = [f64::NAN; 4];
    let result = lockstep::run_observed(config, link.as_mut(), &mut |v| {
        n += 1;
        let s = v.state;
        let ef = c1 * (s[0] - FRAC_PI_2) + s[1] - v.sample.flat_reference;
        let a = ef.abs();
        let slot = usize::from(v.t >= bounds::SPLIT);
        o.max_ef[slot] = o.max_ef[slot].max(a);
        if v.t >= last_from {
            o.max_ef[2] = o.max_ef[2].max(a);
        }
        sum_ef2 += ef * ef;
        let tau = v.sample.tau1;
        o.max_tau = o.max_tau.max(tau.abs());
        o.energy += ((v.next_state[0] - s[0]) * tau).abs();
        o.tau_sq += tau * tau * ts;
        o.omega_sq += (s[2] * s[2] + s[3] * s[3]) * ts;
        if let Some(prev) = last_tau {
            let d = tau - prev;
            dtau_sum += d;
            dtau_sq += d * d;
            dtau_n += 1;
        }
        last_tau = Some(tau);
        let ns = v.next_state;
        final_state = [ns[0] - FRAC_PI_2, ns[1], ns[2], ns[3]];
        if fell(ns) {
            fall = Some(format!(
                "fell at t = {:.3} s (theta1 - pi/2 = {:.3}, theta2 = {:.3} rad)",
                v.t + ts,
                ns[0] - FRAC_PI_2,
                ns[1]
            ));
            return false;
        }
        true
    });
    o.samples = n;
    o.final_state = final_state;
    o.report = link.report();
    o.rms_ef = if n > 0 {
        (sum_ef2 / n as f64).sqrt()
    } else {
        f64::NAN
    };
    o.smoothness = if dtau_n > 1 {
        let mean = dtau_sum / dtau_n as f64;
        (dtau_sq / dtau_n as f64 - mean * mean).max(0.0).sqrt()
    } else {
        0.0
    };
    o.wall_s = started.elapsed().as_secs_f64();
    o.reason = match (result, fall) {
        (Err(RunError::NonFinitePlant { k }), _) => format!("plant state not finite at sample {k}"),
        (Err(RunError::Link { k, source, .. }), _) => format!("controller failed at sample {k}: {source}"),
        (Err(e), _) => format!("{e}"),
        (Ok(_), Some(f)) => f,
        (Ok(_), None) => judge(&o),
    };
    o.pass = o.reason.is_empty();
    o
}

/// The first pass condition a finished run breaks, or "" when it passes.
fn judge(o: &Outcome) -> String {
    let finite = o.max_ef.iter().chain(&o.final_state).all(|v| v.is_finite())
        && [o.rms_ef, o.max_tau, o.energy, o.tau_sq, o.smoothness, o.omega_sq]
            .iter()
            .all(|v| v.is_finite());
    let f = o.final_state;
    if !finite {
        "a value is not finite".into()
    } else if o.max_ef[0] > bounds::EF_BEFORE {
        format!(
            "max |e_f| before 22 s = {:.4} > {} rad",
            o.max_ef[0],
            bounds::EF_BEFORE
        )
    } else if o.max_ef[1] > bounds::EF_AFTER {
        format!(
            "max |e_f| from 22 s = {:.4} > {} rad",
            o.max_ef[1],
            bounds::EF_AFTER
        )
    } else if o.max_ef[2] > bounds::EF_LAST {
        format!(
            "max |e_f| over the last 5 s = {:.4} > {} rad",
            o.max_ef[2],
            bounds::EF_LAST
        )
    } else if f[0].abs() >= bounds::FINAL_ANGLE || f[1].abs() >= bounds::FINAL_ANGLE {
        format!(
            "final angles ({:.3}, {:.3}) rad not within {}",
            f[0],
            f[1],
            bounds::FINAL_ANGLE
        )
    } else if f[2].abs() >= bounds::FINAL_RATE || f[3].abs() >= bounds::FINAL_RATE {
        format!(
            "final rates ({:.3}, {:.3}) rad/s not within {}",
            f[2],
            f[3],
            bounds::FINAL_RATE
        )
    } else {
        String::new()
    }
}

/// A finished run: its controller, case, row number and outcome.
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// The row number (stable: the controller's index × cases + the case's).
    pub row: usize,
    /// The controller.
    pub controller: &'static str,
    /// The case.
    pub case: Case,
    /// What it measured.
    pub outcome: Outcome,
}

/// A family's score: the fraction of its scored runs passing; for the two noise
/// families, the fraction of levels whose runs pass on a majority.
pub fn family_score(records: &[&RunRecord], family: &str) -> f64 {
    let runs: Vec<_> = records
        .iter()
        .filter(|r| r.case.family == family && r.case.scored)
        .collect();
    if runs.is_empty() {
        return f64::NAN;
    }
    if family == "noise" || family == "torque_noise" {
        let levels = runs.iter().map(|r| r.case.level).max().unwrap_or(0) + 1;
        let mut passing = 0;
        let mut counted = 0;
        for level in 0..levels {
            let at: Vec<_> = runs.iter().filter(|r| r.case.level == level).collect();
            if at.is_empty() {
                continue;
            }
            counted += 1;
            let pass = at.iter().filter(|r| r.outcome.pass).count();
            if 2 * pass > at.len() {
                passing += 1;
            }
        }
        passing as f64 / counted as f64
    } else {
        runs.iter().filter(|r| r.outcome.pass).count() as f64 / runs.len() as f64
    }
}

/// The command-line options of `pendubot robustness`.
#[derive(Debug, clap::Args)]
pub struct RobustnessArgs {
    /// A controller to benchmark (repeatable): adrc, adrc-zoh, lqr, preview, replanning;
    /// default all.
    #[arg(long = "controller", value_name = "NAME")]
    pub controllers: Vec<String>,
    /// Directory for runs.csv, scores.json and the figures.
    #[arg(long, default_value = "out/robustness")]
    pub out: PathBuf,
    /// Thin every grid (3 values a parameter, 3 seeds a level, 3 profiles).
    #[arg(long)]
    pub quick: bool,
    /// Parallel runs (default: the number of cores).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Print scores.json on stdout instead of the table; no progress bar.
    #[arg(long)]
    pub json: bool,
    /// Reproduce one row of runs.csv: write its --config file and run it.
    #[arg(long, value_name = "ROW")]
    pub reproduce: Option<usize>,
    /// RK4 sub-steps per 1 ms sample of the plant (default 4).
    #[arg(long, value_name = "N", default_value_t = plant::DEFAULT_SUBSTEPS)]
    pub substeps: u32,
    /// Also run the model family with 4× the sub-steps and compare the verdicts
    /// (scores.json "substep_check").
    #[arg(long)]
    pub check_substeps: bool,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
}

fn controllers(args: &RobustnessArgs) -> anyhow::Result<Vec<&'static str>> {
    if args.controllers.is_empty() {
        return Ok(baselines::CONTROLLERS.to_vec());
    }
    let mut out = Vec::new();
    for name in &args.controllers {
        let Some(known) = baselines::CONTROLLERS.iter().find(|c| **c == name.as_str()) else {
            bail!(
                "--controller {name:?}: unknown controller; the controllers are {}",
                baselines::CONTROLLERS.join(", ")
            );
        };
        if !out.contains(known) {
            out.push(*known);
        }
    }
    Ok(out)
}

fn check_out(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("--out {}: cannot create the directory", dir.display()))?;
    let probe = dir.join(".pendubot-write-test");
    std::fs::write(&probe, b"").with_context(|| format!("--out {}: not writable", dir.display()))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

fn controller_index(name: &str) -> usize {
    baselines::CONTROLLERS
        .iter()
        .position(|c| *c == name)
        .expect("a known controller")
}

/// `pendubot robustness`.
pub fn main(args: &RobustnessArgs) -> anyhow::Result<()> {
    // Everything is checked before anything runs.
    let names = controllers(args)?;
    if args.jobs == Some(0) {
        bail!("--jobs 0: at least one job");
    }
    if !(1..=plant::MAX_SUBSTEPS).contains(&args.substeps) {
        bail!(
            "--substeps {}: must be from 1 to {}",
            args.substeps,
            plant::MAX_SUBSTEPS
        );
    }
    let grid = cases(args.quick);
    for family in FAMILIES {
        if !grid.iter().any(|c| c.family == family && c.scored) {
            bail!("the grid of family {family} is empty");
        }
    }
    check_out(&args.out)?;
    if let Some(row) = args.reproduce {
        return reproduce(args, &grid, row);
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.unwrap_or(0))
        .build()
        .context("thread pool")?;
    let jobs = pool.current_num_threads();

    // Validate every configuration first (a bad one is an error before any run).
    let mut work = Vec::new();
    for name in &names {
        for (i, case) in grid.iter().enumerate() {
            let config = case_config(name, case, args.substeps)?;
            config
                .validate()
                .with_context(|| format!("case {}/{} = {}", case.family, case.parameter, case.value))?;
            work.push((
                controller_index(name) * grid.len() + i,
                *name,
                case.clone(),
                config,
            ));
        }
    }
    let started = Instant::now();
    let nominal: Vec<(&str, Outcome)> = names
        .iter()
        .map(|n| -> anyhow::Result<_> {
            let mut c = base_config(n, args.substeps)?;
            c.robustness = None;
            Ok((*n, evaluate(n, &c)))
        })
        .collect::<anyhow::Result<_>>()?;

    let bar = progress(work.len() as u64, args.json, "runs");
    let records: Vec<RunRecord> = pool.install(|| {
        work.par_iter()
            .map(|(row, name, case, config)| {
                let outcome = evaluate(name, config);
                bar.inc(1);
                RunRecord {
                    row: *row,
                    controller: name,
                    case: case.clone(),
                    outcome,
                }
            })
            .collect()
    });
    bar.finish_and_clear();
    let suite_wall = started.elapsed().as_secs_f64();

    let substep_check = if args.check_substeps {
        Some(check_substeps(args, &pool, &records)?)
    } else {
        None
    };

    write_runs_csv(&args.out.join("runs.csv"), &records, &nominal, args.quick)?;
    let scores = scores_json(args, &names, &records, &nominal, suite_wall, jobs, substep_check);
    std::fs::write(
        args.out.join("scores.json"),
        serde_json::to_string_pretty(&scores)? + "\n",
    )
    .context("scores.json")?;
    if !args.no_plots {
        robustness_plots::draw_all(&args.out, &names, &records, &scores).map_err(anyhow::Error::msg)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&scores)?);
    } else {
        print_table(args, &names, &scores, records.len(), suite_wall, jobs);
    }
    Ok(())
}

fn progress(n: u64, quiet: bool, what: &str) -> indicatif::ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(n);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} {msg} (eta {eta})")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_owned());
    bar
}

/// The model family again with 4× the sub-steps: how many verdicts change.
fn check_substeps(
    args: &RobustnessArgs,
    pool: &rayon::ThreadPool,
    records: &[RunRecord],
) -> anyhow::Result<Value> {
    let fine = args.substeps * 4;
    if fine > plant::MAX_SUBSTEPS {
        bail!(
            "--check-substeps: 4 × {} sub-steps is beyond {}",
            args.substeps,
            plant::MAX_SUBSTEPS
        );
    }
    let model: Vec<&RunRecord> = records.iter().filter(|r| r.case.family == "model").collect();
    let bar = progress(model.len() as u64, args.json, "model family, 4x sub-steps");
    let fine_runs: Vec<(usize, bool, bool)> = pool.install(|| {
        model
            .par_iter()
            .map(|r| {
                let config = case_config(r.controller, &r.case, fine).expect("checked case");
                let o = evaluate(r.controller, &config);
                bar.inc(1);
                (r.row, r.outcome.pass, o.pass)
            })
            .collect()
    });
    bar.finish_and_clear();
    let differing: Vec<usize> = fine_runs
        .iter()
        .filter(|(_, a, b)| a != b)
        .map(|(r, _, _)| *r)
        .collect();
    Ok(json!({
        "substeps": args.substeps,
        "fine_substeps": fine,
        "runs": fine_runs.len(),
        "same_verdicts": fine_runs.len() - differing.len(),
        "differing_rows": differing,
    }))
}

/// runs.csv's columns.
pub const RUNS_COLUMNS: [&str; 26] = [
    "row",
    "controller",
    "family",
    "parameter",
    "value",
    "seed",
    "scored",
    "pass",
    "reason",
    "samples",
    "max_abs_ef_before_22s",
    "max_abs_ef_from_22s",
    "max_abs_ef_last_5s",
    "rms_ef",
    "rms_ef_relative",
    "max_abs_tau1",
    "energy_sum_abs_dtheta_tau",
    "integral_tau_sq",
    "smoothness_std_dtau",
    "integral_omega_sq",
    "final_theta1_error",
    "final_theta2",
    "final_omega1",
    "final_omega2",
    "wall_time_s",
    "reproduce",
];

fn write_runs_csv(
    path: &Path,
    records: &[RunRecord],
    nominal: &[(&str, Outcome)],
    quick: bool,
) -> anyhow::Result<()> {
    let mut s = RUNS_COLUMNS.join(",");
    s.push('\n');
    let mut sorted: Vec<&RunRecord> = records.iter().collect();
    sorted.sort_by_key(|r| r.row);
    for r in sorted {
        let o = &r.outcome;
        let nominal_rms = nominal
            .iter()
            .find(|(n, _)| *n == r.controller)
            .map_or(f64::NAN, |(_, o)| o.rms_ef);
        let c = &r.case;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},\"{}\",{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.4},pendubot robustness --reproduce {}{}",
            r.row,
            r.controller,
            c.family,
            c.parameter,
            c.value,
            c.seed,
            c.scored,
            o.pass,
            o.reason.replace('"', "'"),
            o.samples,
            o.max_ef[0],
            o.max_ef[1],
            o.max_ef[2],
            o.rms_ef,
            o.rms_ef / nominal_rms,
            o.max_tau,
            o.energy,
            o.tau_sq,
            o.smoothness,
            o.omega_sq,
            o.final_state[0],
            o.final_state[1],
            o.final_state[2],
            o.final_state[3],
            o.wall_s,
            r.row,
            if quick { " --quick" } else { "" },
        );
    }
    std::fs::write(path, s).with_context(|| path.display().to_string())
}

/// One run's verdict and its tracking and torque figures, as scores.json gives
/// them (`nominal`).
pub fn outcome_json(o: &Outcome) -> Value {
    json!({
        "pass": o.pass,
        "reason": o.reason,
        "max_abs_ef_before_22s": o.max_ef[0],
        "max_abs_ef_from_22s": o.max_ef[1],
        "max_abs_ef_last_5s": o.max_ef[2],
        "rms_ef": o.rms_ef,
        "max_abs_tau1": o.max_tau,
        "controller_report": o.report.iter().map(|(k, v)| (k.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
    })
}

fn scores_json(
    args: &RobustnessArgs,
    names: &[&'static str],
    records: &[RunRecord],
    nominal: &[(&str, Outcome)],
    wall: f64,
    jobs: usize,
    substep_check: Option<Value>,
) -> Value {
    let mut per = serde_json::Map::new();
    for name in names {
        let mine: Vec<&RunRecord> = records.iter().filter(|r| r.controller == *name).collect();
        let mut families = serde_json::Map::new();
        let mut sum = 0.0;
        for f in FAMILIES {
            let s = family_score(&mine, f);
            sum += s;
            families.insert(f.to_owned(), json!(s));
        }
        let passed = mine.iter().filter(|r| r.outcome.pass).count();
        let nominal = nominal
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, o)| outcome_json(o));
        per.insert(
            (*name).to_owned(),
            json!({
                "families": families,
                "overall": sum / FAMILIES.len() as f64,
                "runs": mine.len(),
                "runs_passed": passed,
                "nominal": nominal,
            }),
        );
    }
    let mut v = json!({
        "suite": {
            "quick": args.quick,
            "runs": records.len(),
            "wall_time_s": wall,
            "jobs": jobs,
            "substeps": args.substeps,
            "torque_limit": TORQUE_LIMIT,
            "coulomb_velocity": COULOMB_VELOCITY,
        },
        "controllers": per,
    });
    if let Some(check) = substep_check {
        v["substep_check"] = check;
    }
    v
}

fn print_table(args: &RobustnessArgs, names: &[&str], scores: &Value, runs: usize, wall: f64, jobs: usize) {
    println!(
        "Robustness benchmark -> {} (runs.csv, scores.json, figures){}",
        args.out.display(),
        if args.quick { " [--quick]" } else { "" }
    );
    print!("  {:<12}", "controller");
    for f in FAMILIES {
        print!(" {f:>15}");
    }
    println!(" {:>8}", "overall");
    for name in names {
        let c = &scores["controllers"][*name];
        print!("  {name:<12}");
        for f in FAMILIES {
            print!(" {:>15.3}", c["families"][f].as_f64().unwrap_or(f64::NAN));
        }
        println!(" {:>8.3}", c["overall"].as_f64().unwrap_or(f64::NAN));
    }
    println!("  {runs} runs in {wall:.1} s on {jobs} threads");
    if let Some(check) = scores.get("substep_check") {
        println!(
            "  model family at {} sub-steps: {} of {} verdicts as at {}",
            check["fine_substeps"], check["same_verdicts"], check["runs"], check["substeps"]
        );
    }
}

/// `--reproduce ROW`: writes the row's `--config` file and runs it as `pendubot
/// run --config` would, printing the verdict.
fn reproduce(args: &RobustnessArgs, grid: &[Case], row: usize) -> anyhow::Result<()> {
    let total = grid.len() * baselines::CONTROLLERS.len();
    if row >= total {
        bail!(
            "--reproduce {row}: no such row (rows 0..{} {})",
            total - 1,
            if args.quick {
                "with --quick"
            } else {
                "without --quick"
            }
        );
    }
    let controller = baselines::CONTROLLERS[row / grid.len()];
    let case = &grid[row % grid.len()];
    let config = case_config(controller, case, args.substeps)?;
    let dir = args.out.join("reproduce");
    std::fs::create_dir_all(&dir)?;
    let toml_path = dir.join(format!("row-{row}.toml"));
    let text = toml::to_string_pretty(&config).context("the case's configuration")?;
    std::fs::write(
        &toml_path,
        format!(
            "# pendubot robustness, row {row}: {controller}, {} {} = {} (seed {}).\n\
             # Run it with: pendubot run --config {}\n\n{text}",
            case.family,
            case.parameter,
            case.value,
            case.seed,
            toml_path.display()
        ),
    )?;
    let o = evaluate(controller, &config);
    let out = json!({
        "row": row,
        "controller": controller,
        "family": case.family,
        "parameter": case.parameter,
        "value": case.value,
        "seed": case.seed,
        "config": toml_path.display().to_string(),
        "command": format!("pendubot run --config {}", toml_path.display()),
        "outcome": outcome_json(&o),
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "row {row}: {controller}, {} {} = {} (seed {}): {}",
            case.family,
            case.parameter,
            case.value,
            case.seed,
            if o.pass {
                "pass".to_owned()
            } else {
                format!("FAIL ({})", o.reason)
            }
        );
        println!(
            "  max |e_f| before 22 s {:.6}, from 22 s {:.6}, last 5 s {:.6} rad; max |tau1| {:.4} N·m",
            o.max_ef[0], o.max_ef[1], o.max_ef[2], o.max_tau
        );
        for (name, value) in &o.report {
            println!("  {name}: {value}");
        }
        println!("  config: {}", toml_path.display());
        println!(
            "  the same run with its trace: pendubot run --config {}",
            toml_path.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_full_grid_has_the_issues_sizes() {
        let g = cases(false);
        let count = |f: &str| g.iter().filter(|c| c.family == f).count();
        assert_eq!(count("model"), 11 * 21);
        assert_eq!(count("noise"), 21 * 10 + 1);
        assert_eq!(count("torque_noise"), 21 * 10);
        assert_eq!(count("torque_response"), 21);
        assert_eq!(count("delay"), 21);
        assert_eq!(count("perturbation"), 50);
        let delays: Vec<f64> = g
            .iter()
            .filter(|c| c.family == "delay")
            .map(|c| c.value)
            .collect();
        assert!((delays[1] - 0.002).abs() < 1e-15 && (delays[20] - 0.04).abs() < 1e-15);
    }

    #[test]
    fn every_case_is_a_valid_configuration_that_round_trips_through_toml() {
        for case in cases(true) {
            let c = case_config("lqr", &case, 4).unwrap();
            c.validate().unwrap();
            let text = toml::to_string_pretty(&c).unwrap();
            let back: ExperimentConfig = toml::from_str(&text).unwrap();
            assert_eq!(back, c, "{case:?}");
        }
    }

    #[test]
    fn majority_vote_per_level() {
        let rec = |level, pass| RunRecord {
            row: 0,
            controller: "adrc",
            case: Case {
                family: "noise",
                parameter: "sigma_theta",
                value: 0.0,
                level,
                seed: 1,
                scored: true,
                nominal: 0.0,
            },
            outcome: Outcome {
                pass,
                ..Outcome::default()
            },
        };
        let rs = [
            rec(0, true),
            rec(0, true),
            rec(0, false),
            rec(1, true),
            rec(1, false),
            rec(1, false),
        ];
        let refs: Vec<&RunRecord> = rs.iter().collect();
        assert_eq!(family_score(&refs, "noise"), 0.5);
    }
}
