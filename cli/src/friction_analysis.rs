//! `pendubot friction-analysis`: why friction on joint 2 loses the Pendubot.
//!
//! The controller of the configuration (its observers (28) and law (38), as
//! [`adrc::LinearRealisation`]) closed around the tangent linearisation of the
//! plant with joint-2 friction ([`plant::Pendubot::jacobian`]) at the rest
//! configurations the schedule passes through (link 2 upright, θ_δ1 = s,
//! θ_δ2 = −s), and around the plant with joint 2 locked (a static friction that
//! holds it). docs/FRICTION.md reads the results.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use adrc::stability::{eigenvalues, spectral_abscissa};
use adrc::LinearRealisation;
use anyhow::Context;
use nalgebra::{Complex, DMatrix, RowVector4};
use plant::{Friction, Pendubot};
use plotters::prelude::*;
use serde_json::{json, Value};

use adrc::preview::{Planner, PreviewLqr, PreviewTuning, TrackerSpec, Tracking};
use lockstep::ExperimentConfig;
use rayon::prelude::*;

use crate::friction_controllability::{tangent_at, Setting};
use crate::robustness::{self, MODEL_ROWS};

/// `pendubot friction-analysis`.
#[derive(Debug, clap::Args)]
pub struct FrictionArgs {
    /// TOML file as for `pendubot run --config`: its controller and its plant's
    /// parameters and Coulomb smoothing are analysed (default: the configuration of
    /// every run of `pendubot robustness`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Directory for friction_eigenvalues.png.
    #[arg(long, default_value = "out/friction")]
    pub out: PathBuf,
    /// Print the results as JSON on stdout instead of the tables.
    #[arg(long)]
    pub json: bool,
    /// Skip the figure.
    #[arg(long)]
    pub no_plots: bool,
    /// Also plan through stick and slip on the suite's joint-2 Coulomb rows (FDDP
    /// told the plant's friction, `adrc::preview::plan`) and track each plan
    /// (JSON "planned"; some seconds a row).
    #[arg(long)]
    pub plan: bool,
}

/// The horizon of a plan (s): the schedule's last move ends before 22 s; after the
/// horizon the tracker holds the plan's last point.
const PLAN_HORIZON: f64 = 25.0;

/// The rest configurations of the tables and the figure (θ_δ1, rad): upright,
/// halfway, the schedule's rests at ±π/5, and 0.8 rad, which the big move
/// overshoots to.
const TILTS: [f64; 4] = [0.0, 0.3, PI / 5.0, 0.8];

/// Where the bisection for the critical coefficient searches (N·m·s/rad).
const VISCOUS_SEARCH_MAX: f64 = 1.0;

/// The analysis of one configuration.
struct Analysis {
    controller: LinearRealisation,
    /// The plant's parameters, Coulomb smoothing and sample time (shared with the
    /// controllability analysis).
    setting: Setting,
    /// c_f1 of (6).
    flat_theta1: f64,
    /// gβ5/β2 of (12).
    flat_ddot: f64,
    /// 1/Γ: the ESO's input gain.
    eso_input_gain: f64,
}

impl Analysis {
    fn plant(&self, viscous2: f64) -> Pendubot {
        self.setting.plant(viscous2)
    }

    /// The tangent linearisation at the rest configuration `s` with joint-2
    /// viscous friction `viscous2`, as (A, b) for x = [θ1, θ2, θ̇1, θ̇2].
    fn tangent(&self, viscous2: f64, s: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        self.setting.tangent(viscous2, s)
    }

    /// max Re λ of the closed loop at `s`.
    fn abscissa(&self, viscous2: f64, s: f64) -> f64 {
        let plant = self.plant(viscous2);
        let (x, tau) = plant.upright_rest(s);
        abscissa_at(&self.controller, &plant, &x, tau)
    }

    /// max Re λ with joint 2 locked at `s`.
    fn abscissa_locked(&self, s: f64) -> f64 {
        let plant = self.plant(0.0);
        let (x, tau) = plant.upright_rest(s);
        let (a, b) = plant.locked_jacobian(&x, tau);
        let a = DMatrix::from_iterator(2, 2, a.iter().copied());
        let b = DMatrix::from_iterator(2, 1, b.iter().copied());
        // θ_δ2 does not move: its row is zero.
        let c = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
        spectral_abscissa(&self.controller.close(&a, &b, &c)).unwrap_or(f64::NAN)
    }

    /// The joint-2 viscous coefficient at which the closed loop at `s` loses
    /// stability (bisection to 1e-9; 0 if it is unstable without friction, none if
    /// stable up to [`VISCOUS_SEARCH_MAX`]).
    fn critical_viscous(&self, s: f64) -> Option<f64> {
        let stable = |v: f64| self.abscissa(v, s) < 0.0;
        if !stable(0.0) {
            return Some(0.0);
        }
        if stable(VISCOUS_SEARCH_MAX) {
            return None;
        }
        let (mut lo, mut hi) = (0.0, VISCOUS_SEARCH_MAX);
        while hi - lo > 1e-9 {
            let mid = 0.5 * (lo + hi);
            if stable(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(0.5 * (lo + hi))
    }

    /// The zeros of τ1 → f (f = c_f1 θ_δ1 + θ_δ2 of (6)) at upright with
    /// joint-2 viscous friction `viscous2`, and the plant's poles there. The zeros
    /// are the roots of c (sI − A)⁻¹ b · det(sI − A) = det(sI − A + b c) −
    /// det(sI − A); without friction there are none (f is flat, f⁽⁴⁾ = τ1/Γ + …).
    fn flat_output_zeros(&self, viscous2: f64) -> (Vec<Complex<f64>>, Vec<Complex<f64>>) {
        let (a, b) = self.tangent(viscous2, 0.0);
        let c = DMatrix::from_row_slice(1, 4, &[self.flat_theta1, 1.0, 0.0, 0.0]);
        let closed = characteristic_polynomial(&(&a - &b * &c));
        let open = characteristic_polynomial(&a);
        let scale = closed.iter().chain(&open).fold(0.0f64, |m, v| m.max(v.abs()));
        let mut numerator: Vec<f64> = closed.iter().zip(&open).map(|(p, q)| p - q).collect();
        while numerator.last().is_some_and(|v| v.abs() <= 1e-12 * scale) {
            numerator.pop();
        }
        let zeros = roots(&numerator);
        (zeros, eigenvalues(&a).unwrap_or_default())
    }

    /// The gains from τ1 to d²e_f2/dt², e_f2 = (gβ5/β2)(θ_δ1 + θ_δ2) the ESO's
    /// output (27), with joint 2 free and locked, at upright.
    fn eso_chain_gains(&self) -> (f64, f64) {
        let plant = self.plant(0.0);
        let m = plant.mass_matrix(0.0);
        let m_inv = m.try_inverse().expect("M(q) of a Pendubot is invertible");
        (
            self.flat_ddot * (m_inv[(0, 0)] + m_inv[(1, 0)]),
            self.flat_ddot / m[(0, 0)],
        )
    }

    /// The gains of τ1 in f⁽³⁾ and f⁽⁴⁾ at upright with joint-2 friction
    /// `viscous2`: the first is zero without friction (relative degree 4).
    fn flat_output_input_gains(&self, viscous2: f64) -> (f64, f64) {
        let plant = self.plant(viscous2);
        let (x, tau) = plant.upright_rest(0.0);
        let (a, b) = plant.jacobian(&x, tau);
        let row = RowVector4::new(self.flat_theta1, 1.0, 0.0, 0.0);
        ((row * a * a * b)[0], (row * a * a * a * b)[0])
    }
}

/// max Re λ of `controller` closed around `plant` linearised at `x`, `tau1`.
fn abscissa_at(controller: &LinearRealisation, plant: &Pendubot, x: &plant::State, tau1: f64) -> f64 {
    let (a, b) = tangent_at(plant, x, tau1);
    // The controller reads both angles.
    let c = DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
    spectral_abscissa(&controller.close(&a, &b, &c)).unwrap_or(f64::NAN)
}

/// The frozen closed loop along a run: max Re λ of the controller closed around
/// the tangent linearisation of the plant at each state the run passes through.
struct AlongRun {
    /// (t, θ_δ1, max Re λ) every [`ALONG_RUN_EVERY`] samples.
    points: Vec<(f64, f64, f64)>,
    /// When the run fell (the suite's rule), if it did.
    fell_at: Option<f64>,
}

/// The samples between two points of [`AlongRun`] (50 ms at 1 ms).
const ALONG_RUN_EVERY: u64 = 50;

/// The joint-2 viscous values of the runs followed: none, and the suite's first
/// value that falls (docs/ROBUSTNESS.md).
const ALONG_RUN_VISCOUS: [f64; 2] = [0.0, 0.0048];

/// Runs `config` with joint-2 viscous friction `viscous2` (in process, the
/// configuration's controller) until its end or until it falls, and evaluates the
/// frozen loop along it: "frozen" eigenvalues of a time-varying loop prove nothing
/// alone, but they show where along the schedule its margin goes.
fn along_run(
    config: &lockstep::ExperimentConfig,
    realisation: &LinearRealisation,
    viscous2: f64,
) -> anyhow::Result<AlongRun> {
    let mut config = config.clone();
    config.plant.friction.viscous[1] = viscous2;
    let plant = Pendubot::new(&config.plant.params, config.plant.friction);
    let mut points = Vec::new();
    let mut fell_at = None;
    let mut link = lockstep::InProcess(config.controller()?);
    // A run that diverges ends with an error; what it showed until then is kept.
    let _ = lockstep::run_observed(&config, &mut link, &mut |view| {
        if robustness::fell(view.next_state) {
            fell_at = Some(view.t);
            return false;
        }
        if view.k % ALONG_RUN_EVERY == 0 {
            let abscissa = abscissa_at(realisation, &plant, view.state, view.applied_tau1);
            points.push((view.t, view.state[0] - std::f64::consts::FRAC_PI_2, abscissa));
        }
        true
    });
    Ok(AlongRun { points, fell_at })
}

/// c_0..c_n of det(sI − A), c_n = 1 (Faddeev–LeVerrier).
fn characteristic_polynomial(a: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut c = vec![0.0; n + 1];
    c[n] = 1.0;
    let mut m = DMatrix::<f64>::zeros(n, n);
    for k in 1..=n {
        m = a * &m + DMatrix::identity(n, n) * c[n + 1 - k];
        c[n - k] = -(a * &m).trace() / k as f64;
    }
    c
}

/// The roots of c_0 + c_1 s + … + c_d s^d (the eigenvalues of its companion matrix).
fn roots(c: &[f64]) -> Vec<Complex<f64>> {
    let degree = c.len().saturating_sub(1);
    if degree == 0 {
        return Vec::new();
    }
    let lead = c[degree];
    let companion = DMatrix::from_fn(degree, degree, |i, j| {
        if i == 0 {
            -c[degree - 1 - j] / lead
        } else if i == j + 1 {
            1.0
        } else {
            0.0
        }
    });
    eigenvalues(&companion).unwrap_or_default()
}

/// max |e| over t < `until` of e = 2s/(s + z) f*: what is left of the reference
/// f* of `schedule` by an ideal controller of f, exact but for the all-pass factor
/// (z − s)/(z + s) of a right-half-plane zero z, which no causal controller can
/// invert without knowing the reference ahead of time. ė = −z e + 2 ḟ*, integrated
/// exactly over steps of `h` with ḟ* held.
fn all_pass_residual(schedule: &adrc::Schedule, z: f64, until: f64, h: f64) -> f64 {
    let decay = (-z * h).exp();
    let gain = 2.0 * (1.0 - decay) / z;
    let steps = (until / h).round() as u64;
    let (mut e, mut max) = (0.0f64, 0.0f64);
    for k in 0..steps {
        let rate = schedule.evaluate(adrc::sample_instant(k, h)).derivatives[1];
        e = decay * e + gain * rate;
        max = max.max(e.abs());
    }
    max
}

/// The suite's grid of a model row (docs/ROBUSTNESS.md).
fn suite_grid(parameter: &str) -> Vec<f64> {
    let (_, lo, hi, _) = MODEL_ROWS
        .iter()
        .find(|(p, ..)| *p == parameter)
        .copied()
        .expect("a model row of the suite");
    let n = robustness::grid_sizes(false).0;
    robustness::linspace(lo, hi, n)
}

/// The preview tracker (`adrc::preview::tracker`) on one joint-2 friction of the
/// plant, told `told` (the suite's configuration otherwise), judged by the suite's
/// rules.
fn preview_run(config: &ExperimentConfig, plant_friction: Friction, told: Friction) -> robustness::Outcome {
    let mut c = config.clone();
    c.plant.friction = plant_friction;
    robustness::evaluate_link(&c, || {
        let cc = &c.controller;
        PreviewLqr::new(&TrackerSpec {
            model: &cc.model,
            friction: told,
            schedule: &c.schedule(),
            sample_time: cc.sample_time,
            horizon: c.experiment.duration,
            torque_limit: cc.torque_limit,
            tuning: &PreviewTuning::default(),
        })
        .map(|p| Box::new(Tracking::new(p)) as Box<dyn lockstep::ControllerLink + Send>)
        .map_err(|e| e.to_string())
    })
}

/// What a plan of [`planned_run`] was, besides its run.
#[derive(Debug, Clone, Default)]
struct PlanSummary {
    cost: f64,
    max_defect: f64,
    accepted: usize,
    max_abs_ef: f64,
    max_abs_tau: f64,
}

/// The plan through stick and slip (`adrc::preview::plan`) of the controller's
/// model told the plant's joint friction `plant_friction`, tracked by the preview
/// tracker's TV-LQR and estimator along it (weighted by `PreviewTuning::stuck` where
/// joint 2 has Coulomb friction), judged by the suite's rules; and the
/// plan's own figures (`None` when there is no plan).
fn planned_run(
    config: &ExperimentConfig,
    plant_friction: Friction,
) -> (robustness::Outcome, Option<PlanSummary>) {
    let mut c = config.clone();
    c.plant.friction = plant_friction;
    let mut summary = None;
    let outcome = robustness::evaluate_link(&c, || {
        let cc = &c.controller;
        let schedule = c.schedule();
        let frictionless = Friction {
            coulomb_velocity: plant_friction.coulomb_velocity,
            ..Friction::default()
        };
        let guess =
            adrc::preview::stable_inversion(&cc.model, frictionless, &schedule, cc.sample_time, PLAN_HORIZON)
                .map_err(|e| e.to_string())?;
        let c_f1 = adrc::Linearization::new(&cc.model)
            .map_err(|e| e.to_string())?
            .flat_theta1_coefficient();
        let told = Pendubot::new(&cc.model, plant_friction);
        let plan = Planner::new(&told, c_f1, cc.sample_time, cc.torque_limit)
            .plan(&guess)
            .map_err(|e| e.to_string())?;
        let r = &plan.reference;
        summary = Some(PlanSummary {
            cost: plan.cost,
            max_defect: plan.max_defect,
            accepted: plan.accepted,
            max_abs_ef: r.max_flat_error(c_f1),
            max_abs_tau: r.torques.iter().map(|t| t.abs()).fold(0.0, f64::max),
        });
        let spec = TrackerSpec {
            model: &cc.model,
            friction: plant_friction,
            schedule: &schedule,
            sample_time: cc.sample_time,
            horizon: PLAN_HORIZON,
            torque_limit: cc.torque_limit,
            tuning: &if plant_friction.coulomb[1] > 0.0 {
                PreviewTuning::stuck()
            } else {
                PreviewTuning::default()
            },
        };
        PreviewLqr::along(&spec, plan)
            .map(|p| Box::new(Tracking::new(p)) as Box<dyn lockstep::ControllerLink + Send>)
            .map_err(|e| e.to_string())
    });
    (outcome, summary)
}

/// [`planned_run`] on the suite's joint-2 Coulomb rows `grid`.
fn planned_rows(config: &ExperimentConfig, grid: &[f64]) -> Vec<Value> {
    let runs: Vec<_> = grid
        .par_iter()
        .map(|&v| {
            let mut f = config.plant.friction;
            f.coulomb[1] = v;
            planned_run(config, f)
        })
        .collect();
    grid.iter()
        .zip(&runs)
        .map(|(v, (outcome, plan))| {
            json!({
                "coulomb2": v,
                "plan": plan.as_ref().map(|p| json!({
                    "cost": p.cost,
                    "max_defect": p.max_defect,
                    "accepted_iterations": p.accepted,
                    "max_abs_ef": p.max_abs_ef,
                    "max_abs_tau": p.max_abs_tau,
                })),
                "tracked": robustness::outcome_json(outcome),
            })
        })
        .collect()
}

/// The preview tracker on the suite's joint-2 rows (`parameter` viscous2 or
/// coulomb2, values `grid`), told no friction and told the plant's.
fn preview_rows(config: &ExperimentConfig, parameter: &str, grid: &[f64]) -> Vec<Value> {
    let friction_of = |v: f64| {
        let mut f = config.plant.friction;
        match parameter {
            "viscous2" => f.viscous[1] = v,
            _ => f.coulomb[1] = v,
        }
        f
    };
    let nothing = Friction {
        coulomb_velocity: config.plant.friction.coulomb_velocity,
        ..Friction::default()
    };
    let runs: Vec<(robustness::Outcome, robustness::Outcome)> = grid
        .par_iter()
        .map(|&v| {
            let f = friction_of(v);
            (preview_run(config, f, nothing), preview_run(config, f, f))
        })
        .collect();
    grid.iter()
        .zip(&runs)
        .map(|(v, (blind, told))| {
            json!({
                parameter: v,
                "told_nothing": robustness::outcome_json(blind),
                "told_the_friction": robustness::outcome_json(told),
            })
        })
        .collect()
}

fn complex_json(z: &[Complex<f64>]) -> Value {
    json!(z
        .iter()
        .map(|z| json!({"re": z.re, "im": z.im}))
        .collect::<Vec<_>>())
}

/// Runs the analysis, prints it, draws the figure.
pub fn main(args: &FrictionArgs) -> anyhow::Result<()> {
    let config = match &args.config {
        Some(path) => crate::config::load(path).map_err(anyhow::Error::msg)?,
        None => robustness::base_config("adrc", plant::DEFAULT_SUBSTEPS)?,
    };
    config.validate()?;
    let controller = config.controller()?;
    let lin = controller.linearization();
    let analysis = Analysis {
        controller: controller.linear_realisation(),
        setting: Setting {
            params: config.plant.params,
            coulomb_velocity: config.plant.friction.coulomb_velocity,
            sample_time: config.controller.sample_time,
        },
        flat_theta1: lin.flat_theta1_coefficient(),
        flat_ddot: lin.flat_ddot_coefficient(),
        eso_input_gain: 1.0 / lin.gamma,
    };

    let viscous = suite_grid("viscous2");
    let coulomb = suite_grid("coulomb2");
    let rests: Vec<Value> = TILTS
        .iter()
        .map(|&s| {
            json!({
                "theta_delta1": s,
                "max_re": viscous.iter().map(|&v| analysis.abscissa(v, s)).collect::<Vec<_>>(),
                "critical_viscous": analysis.critical_viscous(s),
            })
        })
        .collect();
    let coulomb_rows: Vec<Value> = coulomb
        .iter()
        .map(|&c| {
            let slope = c / analysis.setting.coulomb_velocity;
            json!({"coulomb": c, "slope": slope, "max_re": analysis.abscissa(slope, 0.0)})
        })
        .collect();
    let (free_gain, locked_gain) = analysis.eso_chain_gains();
    let critical_upright = analysis.critical_viscous(0.0);
    let mut zero_cases = vec![0.0, viscous[2]];
    zero_cases.extend(critical_upright);
    zero_cases.push(*viscous.last().expect("a grid"));
    zero_cases.push(coulomb[1] / analysis.setting.coulomb_velocity);
    let zeros: Vec<Value> = zero_cases
        .iter()
        .map(|&v| {
            let (z, p) = analysis.flat_output_zeros(v);
            let (g3, g4) = analysis.flat_output_input_gains(v);
            json!({
                "viscous": v,
                "zeros": complex_json(&z),
                "poles": complex_json(&p),
                "tau_gain_f3": g3,
                "tau_gain_f4": g4,
            })
        })
        .collect();
    // The tracking the zero leaves of the schedule before the pushes at 22 s, for
    // the suite's viscous values (the zero at upright).
    let schedule = config.schedule();
    let onset = config.disturbance_onset();
    let floor: Vec<Value> = viscous
        .iter()
        .skip(1)
        .map(|&v| {
            let (z, _) = analysis.flat_output_zeros(v);
            let z = z.first().map_or(f64::NAN, |z| z.re);
            json!({
                "viscous": v,
                "zero": z,
                "max_abs_error": all_pass_residual(&schedule, z, onset, 1e-4),
            })
        })
        .collect();
    let mut runs = Vec::new();
    for b in ALONG_RUN_VISCOUS {
        runs.push((b, along_run(&config, &analysis.controller, b)?));
    }
    let along: Vec<Value> = runs
        .iter()
        .map(|(b, run)| {
            json!({
                "viscous": b,
                "fell_at": run.fell_at,
                "t": run.points.iter().map(|p| p.0).collect::<Vec<_>>(),
                "theta_delta1": run.points.iter().map(|p| p.1).collect::<Vec<_>>(),
                "max_re": run.points.iter().map(|p| p.2).collect::<Vec<_>>(),
            })
        })
        .collect();
    let controllability = crate::friction_controllability::analyse(&analysis.setting, &TILTS, &coulomb)?;
    let preview = json!({
        "viscous2": preview_rows(&config, "viscous2", &viscous),
        "coulomb2": preview_rows(&config, "coulomb2", &coulomb),
    });
    let mut result = json!({
        "viscous_grid": viscous,
        "rest_configurations": rests,
        "coulomb_velocity": analysis.setting.coulomb_velocity,
        "coulomb": coulomb_rows,
        "locked": {
            "max_re": analysis.abscissa_locked(0.0),
            "eso_input_gain": analysis.eso_input_gain,
            "eso_chain_gain_free": free_gain,
            "eso_chain_gain_locked": locked_gain,
        },
        "flat_output_zeros": zeros,
        "disturbance_onset": onset,
        "tracking_floor": floor,
        "along_run": along,
        "controllability": controllability,
        "preview": preview,
    });
    if args.plan {
        result["planned"] = json!(planned_rows(&config, &coulomb));
    }

    if !args.no_plots {
        std::fs::create_dir_all(&args.out)
            .with_context(|| format!("cannot create {}", args.out.display()))?;
        let path = args.out.join("friction_eigenvalues.png");
        draw(&path, &analysis, &runs).with_context(|| format!("cannot write {}", path.display()))?;
        if !args.json {
            println!("figure: {}", path.display());
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&result)?);
    } else {
        print_tables(&result);
    }
    Ok(())
}

fn print_tables(r: &Value) {
    let grid: Vec<f64> = serde_json::from_value(r["viscous_grid"].clone()).unwrap_or_default();
    // Every fourth value of the suite's grid.
    let shown: Vec<usize> = (0..grid.len()).step_by(4).collect();
    println!("max Re λ (1/s) of the closed loop at rest, joint-2 viscous friction (N·m·s/rad):");
    print!("{:>12}", "θ_δ1 (rad)");
    for &i in &shown {
        print!("{:>9.4}", grid[i]);
    }
    println!("{:>12}", "critical");
    for rest in r["rest_configurations"].as_array().into_iter().flatten() {
        print!("{:>12.3}", rest["theta_delta1"].as_f64().unwrap_or(f64::NAN));
        for &i in &shown {
            print!("{:>9.3}", rest["max_re"][i].as_f64().unwrap_or(f64::NAN));
        }
        match rest["critical_viscous"].as_f64() {
            Some(c) => println!("{c:>12.5}"),
            None => println!("{:>12}", "none"),
        }
    }
    println!(
        "\nCoulomb friction at rest, as its slope c/v at zero rate (v = {} rad/s):",
        r["coulomb_velocity"]
    );
    let rows = r["coulomb"].as_array().cloned().unwrap_or_default();
    // The first non-zero value of the suite's grid, then every fifth, the last.
    for row in rows
        .iter()
        .enumerate()
        .filter(|(i, _)| *i == 1 || (*i > 0 && i % 5 == 0))
        .map(|(_, r)| r)
    {
        println!(
            "  c = {:.4} N·m: slope {:.2} N·m·s/rad, max Re λ {:.3} 1/s",
            row["coulomb"].as_f64().unwrap_or(f64::NAN),
            row["slope"].as_f64().unwrap_or(f64::NAN),
            row["max_re"].as_f64().unwrap_or(f64::NAN)
        );
    }
    let locked = &r["locked"];
    println!(
        "  joint 2 locked: max Re λ {:.3} 1/s; τ1 → d²e_f2/dt²: {:.1} free (the ESO's 1/Γ = {:.1}), {:.1} locked",
        locked["max_re"].as_f64().unwrap_or(f64::NAN),
        locked["eso_chain_gain_free"].as_f64().unwrap_or(f64::NAN),
        locked["eso_input_gain"].as_f64().unwrap_or(f64::NAN),
        locked["eso_chain_gain_locked"].as_f64().unwrap_or(f64::NAN),
    );
    println!("\nzeros of τ1 → f at upright, and the plant's unstable poles (rad/s):");
    for row in r["flat_output_zeros"].as_array().into_iter().flatten() {
        let list = |key: &str, unstable_only: bool| -> String {
            row[key]
                .as_array()
                .into_iter()
                .flatten()
                .filter(|z| !unstable_only || z["re"].as_f64().unwrap_or(0.0) > 0.0)
                .map(|z| format!("{:.3}", z["re"].as_f64().unwrap_or(f64::NAN)))
                .collect::<Vec<_>>()
                .join(", ")
        };
        println!(
            "  viscous {:.5}: zeros [{}], unstable poles [{}]; τ1 in f⁽³⁾ {:.2}, in f⁽⁴⁾ {:.1}",
            row["viscous"].as_f64().unwrap_or(f64::NAN),
            list("zeros", false),
            list("poles", true),
            row["tau_gain_f3"].as_f64().unwrap_or(f64::NAN),
            row["tau_gain_f4"].as_f64().unwrap_or(f64::NAN),
        );
    }
    println!("\nthe frozen loop along the run (max Re λ > 0: where its margin is gone), by move:");
    for run in r["along_run"].as_array().into_iter().flatten() {
        let t: Vec<f64> = serde_json::from_value(run["t"].clone()).unwrap_or_default();
        let re: Vec<f64> = serde_json::from_value(run["max_re"].clone()).unwrap_or_default();
        let windows = [(3.5, 7.0), (7.0, 10.5), (10.5, 14.0), (14.0, 18.0), (18.0, 22.0)];
        let cells: Vec<String> = windows
            .iter()
            .map(|&(a, b)| {
                let m = t
                    .iter()
                    .zip(&re)
                    .filter(|(t, _)| (a..b).contains(*t))
                    .map(|(_, r)| *r)
                    .fold(f64::NEG_INFINITY, f64::max);
                if m.is_finite() {
                    format!("[{a}, {b}) s: {m:.2}")
                } else {
                    format!("[{a}, {b}) s: —")
                }
            })
            .collect();
        let fell = run["fell_at"]
            .as_f64()
            .map_or("does not fall".to_owned(), |t| format!("falls at {t:.3} s"));
        println!(
            "  viscous {:.4}: {}; {fell}",
            run["viscous"].as_f64().unwrap_or(f64::NAN),
            cells.join(", ")
        );
    }
    print_floor(r);
    crate::friction_controllability::print(&r["controllability"]);
    print_preview(r);
    print_planned(r);
}

/// The preview tracker's table: verdict and max |e_f| before 22 s, told no friction
/// and told the plant's.
fn print_preview(r: &Value) {
    println!("\nthe preview tracker (stable inversion + TV-LQR), the suite's pass rule; max |e_f| before 22 s, from 22 s (rad):");
    for parameter in ["viscous2", "coulomb2"] {
        let rows = r["preview"][parameter].as_array().cloned().unwrap_or_default();
        let passed = |key: &str| rows.iter().filter(|row| row[key]["pass"] == json!(true)).count();
        println!(
            "  {parameter}: told nothing {} of {} pass, told the friction {} of {}",
            passed("told_nothing"),
            rows.len(),
            passed("told_the_friction"),
            rows.len()
        );
        for row in rows.iter().step_by(2) {
            let cell = |key: &str| {
                let o = &row[key];
                let verdict = if o["pass"] == json!(true) {
                    "pass".to_owned()
                } else {
                    o["reason"].as_str().unwrap_or("").chars().take(48).collect()
                };
                format!(
                    "{:.4} / {:.4} {verdict}",
                    o["max_abs_ef_before_22s"].as_f64().unwrap_or(f64::NAN),
                    o["max_abs_ef_from_22s"].as_f64().unwrap_or(f64::NAN)
                )
            };
            println!(
                "    {:.4}: told nothing {}; told it {}",
                row[parameter].as_f64().unwrap_or(f64::NAN),
                cell("told_nothing"),
                cell("told_the_friction")
            );
        }
    }
}

fn print_planned(r: &Value) {
    let Some(rows) = r["planned"].as_array() else {
        return;
    };
    let passed = rows
        .iter()
        .filter(|row| row["tracked"]["pass"] == json!(true))
        .count();
    println!(
        "\nplanned through stick and slip (FDDP told the friction) + TV-LQR, coulomb2: {passed} of {} pass; max |e_f| of the plan, then tracked before 22 s / from 22 s / last 5 s (rad):",
        rows.len()
    );
    for row in rows {
        let o = &row["tracked"];
        let number = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
        let verdict = if o["pass"] == json!(true) {
            "pass".to_owned()
        } else {
            o["reason"].as_str().unwrap_or("").chars().take(56).collect()
        };
        println!(
            "  {:.4}: plan {:.4}; {:.4} / {:.4} / {:.4} {verdict}",
            number(&row["coulomb2"]),
            number(&row["plan"]["max_abs_ef"]),
            number(&o["max_abs_ef_before_22s"]),
            number(&o["max_abs_ef_from_22s"]),
            number(&o["max_abs_ef_last_5s"]),
        );
    }
}

fn print_floor(r: &Value) {
    println!(
        "\nmax |e_f| before {} s left by an ideal controller but for the zero's all-pass factor:",
        r["disturbance_onset"]
    );
    for row in r["tracking_floor"]
        .as_array()
        .into_iter()
        .flatten()
        .skip(1)
        .step_by(2)
    {
        println!(
            "  viscous {:.4}: zero {:.2} rad/s, max |e| {:.4} rad",
            row["viscous"].as_f64().unwrap_or(f64::NAN),
            row["zero"].as_f64().unwrap_or(f64::NAN),
            row["max_abs_error"].as_f64().unwrap_or(f64::NAN)
        );
    }
}

/// A legend's mark: a short line in `style`.
fn legend_mark(style: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style)
}

/// The legend of `chart`'s labelled series at `position`.
fn draw_legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(|e| anyhow::anyhow!("{e}"))
}

const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
];

/// (a) max Re λ against the joint-2 viscous coefficient at the rest
/// configurations of [`TILTS`]; (b) the critical coefficient against the rest
/// configuration.
fn draw(path: &Path, analysis: &Analysis, runs: &[(f64, AlongRun)]) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, (1400, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(560);
    let (left, right) = top.split_horizontally(760);

    let (y_min, y_max) = (-0.5, 4.0);
    let suite_max = *suite_grid("viscous2").last().expect("a grid");
    let mut chart = ChartBuilder::on(&left)
        .caption(
            "max Re λ of the linearised closed loop (clipped at 4)",
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(60)
        .y_label_area_size(56)
        .build_cartesian_2d((1e-4f64..1.0f64).log_scale(), y_min..y_max)?;
    chart
        .configure_mesh()
        .x_desc("b, viscous friction of the passive pivot (N·m·s/rad)")
        .y_desc("max Re λ (1/s)")
        .draw()?;
    chart.draw_series(LineSeries::new([(1e-4, 0.0), (1.0, 0.0)], BLACK.stroke_width(1)))?;
    let grey = BLACK.mix(0.45);
    chart
        .draw_series(LineSeries::new(
            [(suite_max, y_min), (suite_max, y_max)],
            grey.stroke_width(2),
        ))?
        .label(format!("largest value of the suite ({suite_max})"))
        .legend(legend_mark(grey.stroke_width(2)));
    for (i, s) in TILTS.iter().enumerate() {
        let points: Vec<(f64, f64)> = (0..=200)
            .map(|j| 1e-4 * 10f64.powf(4.0 * j as f64 / 200.0))
            .map(|v| (v, analysis.abscissa(v, *s).clamp(y_min, y_max)))
            .collect();
        let colour = COLOURS[i];
        chart
            .draw_series(LineSeries::new(points, colour.stroke_width(2)))?
            .label(format!("at rest, θ_δ1 = {s:.3} rad"))
            .legend(legend_mark(colour.stroke_width(2)));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;

    let points: Vec<(f64, f64)> = (0..=90)
        .map(|j| 0.01 * j as f64)
        .filter_map(|s| analysis.critical_viscous(s).map(|c| (s, c)))
        .collect();
    let mut chart = ChartBuilder::on(&right)
        .caption("the viscous friction b that destabilises it", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(60)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..0.9, 0.0..0.02)?;
    chart
        .configure_mesh()
        .x_desc("rest configuration θ_δ1 = −θ_δ2 (rad)")
        .y_desc("critical b (N·m·s/rad)")
        .draw()?;
    chart.draw_series(LineSeries::new(points, COLOURS[0].stroke_width(2)))?;
    let rest = PI / 5.0;
    chart
        .draw_series(LineSeries::new([(rest, 0.0), (rest, 0.02)], grey.stroke_width(2)))?
        .label("the schedule's rests, ±π/5")
        .legend(legend_mark(grey.stroke_width(2)));
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;

    // (c) the frozen loop along the runs.
    let mut chart = ChartBuilder::on(&bottom)
        .caption(
            "along the paper's run: max Re λ of the frozen loop (clipped at 4), and θ_δ1",
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..22.0, -1.0..y_max)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc("max Re λ (1/s), θ_δ1 (rad)")
        .draw()?;
    chart.draw_series(LineSeries::new([(0.0, 0.0), (22.0, 0.0)], BLACK.stroke_width(1)))?;
    for (i, (b, run)) in runs.iter().enumerate() {
        let colour = COLOURS[2 * i];
        let end = run
            .fell_at
            .map_or(String::new(), |t| format!(", falls at {t:.2} s"));
        chart
            .draw_series(LineSeries::new(
                run.points
                    .iter()
                    .filter(|p| p.0 <= 22.0)
                    .map(|p| (p.0, p.2.clamp(y_min, y_max))),
                colour.stroke_width(2),
            ))?
            .label(format!("max Re λ, b = {b} N·m·s/rad{end}"))
            .legend(legend_mark(colour.stroke_width(2)));
        let light = colour.mix(0.45);
        chart
            .draw_series(LineSeries::new(
                run.points.iter().filter(|p| p.0 <= 22.0).map(|p| (p.0, p.1)),
                light.stroke_width(1),
            ))?
            .label(format!("θ_δ1, b = {b} N·m·s/rad"))
            .legend(legend_mark(light.stroke_width(1)));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    root.present()?;
    Ok(())
}
