//! The figures of `pendubot robustness`, in RealAIGym's manner: per controller, the
//! model family as a grid (the metric against each parameter's value, pass and fail
//! shaded, the nominal value marked), the noise, torque-noise, torque-response and
//! delay families, a scatter of the perturbation runs; and the family scores of all
//! controllers side by side.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::Value;

use crate::robustness::{RunRecord, FAMILIES, MODEL_ROWS};

const PASS_FILL: RGBColor = RGBColor(200, 235, 200);
const FAIL_FILL: RGBColor = RGBColor(245, 200, 200);
const PASS: RGBColor = RGBColor(44, 160, 44);
const FAIL: RGBColor = RGBColor(214, 39, 40);
const PALETTE: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// The y range of the metric (max |e_f| over the run, rad), log scale; values
/// outside are drawn at its ends.
const Y_MIN: f64 = 1e-2;
const Y_MAX: f64 = 10.0;

/// One panel's data: (value, metric, pass) for each run, (value, verdict) for each
/// level, the nominal value.
struct PanelData {
    title: String,
    x_label: &'static str,
    points: Vec<(f64, f64, bool)>,
    levels: Vec<(f64, bool)>,
    nominal: Option<f64>,
}

fn metric(r: &RunRecord) -> f64 {
    let m = r.outcome.max_ef[0].max(r.outcome.max_ef[1]);
    if m.is_finite() {
        m.clamp(Y_MIN, Y_MAX)
    } else {
        Y_MAX
    }
}

fn panel_data(
    records: &[&RunRecord],
    family: &str,
    parameter: &str,
    title: String,
    x_label: &'static str,
) -> PanelData {
    let runs: Vec<&&RunRecord> = records
        .iter()
        .filter(|r| r.case.family == family && r.case.parameter == parameter && r.case.scored)
        .collect();
    let points = runs
        .iter()
        .map(|r| (r.case.value, metric(r), r.outcome.pass))
        .collect();
    let mut levels: Vec<(f64, bool)> = Vec::new();
    let max_level = runs.iter().map(|r| r.case.level).max().unwrap_or(0);
    for level in 0..=max_level {
        let at: Vec<_> = runs.iter().filter(|r| r.case.level == level).collect();
        if let Some(first) = at.first() {
            let pass = at.iter().filter(|r| r.outcome.pass).count();
            levels.push((first.case.value, 2 * pass > at.len()));
        }
    }
    let nominal = runs.first().map(|r| r.case.nominal);
    PanelData {
        title,
        x_label,
        points,
        levels,
        nominal,
    }
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, d: &PanelData) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let xs: Vec<f64> = d.levels.iter().map(|l| l.0).collect();
    let (mut x0, mut x1) = (
        xs.iter().cloned().fold(f64::INFINITY, f64::min),
        xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
    );
    if !(x0.is_finite() && x1.is_finite()) {
        return Ok(());
    }
    let pad = if x1 > x0 { 0.03 * (x1 - x0) } else { 0.5 };
    x0 -= pad;
    x1 += pad;
    let mut chart = ChartBuilder::on(area)
        .caption(&d.title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(52)
        .build_cartesian_2d(x0..x1, (Y_MIN..Y_MAX).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(d.x_label)
        .y_desc("max |e_f| [rad]")
        .x_labels(6)
        .x_label_formatter(&|v| format!("{v:.3}"))
        .draw()
        .map_err(err)?;
    // Each level's band, shaded by its verdict: from half-way to its neighbours.
    for (i, (x, pass)) in d.levels.iter().enumerate() {
        let left = if i == 0 { x0 } else { 0.5 * (x + d.levels[i - 1].0) };
        let right = if i + 1 == d.levels.len() {
            x1
        } else {
            0.5 * (x + d.levels[i + 1].0)
        };
        let fill = if *pass { PASS_FILL } else { FAIL_FILL };
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(left, Y_MIN), (right, Y_MAX)],
                fill.filled(),
            )))
            .map_err(err)?;
    }
    if let Some(n) = d.nominal {
        chart
            .draw_series(LineSeries::new([(n, Y_MIN), (n, Y_MAX)], BLACK.stroke_width(2)))
            .map_err(err)?
            .label("nominal")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(2)));
    }
    chart
        .draw_series(
            d.points
                .iter()
                .map(|(x, y, pass)| Circle::new((*x, *y), 3, if *pass { PASS } else { FAIL }.filled())),
        )
        .map_err(err)?;
    Ok(())
}

fn model_label(parameter: &str) -> (&'static str, String) {
    match parameter {
        "beta1" | "beta2" | "beta3" | "beta4" | "beta5" => ("factor", format!("β{} ×", &parameter[4..])),
        "m2" => ("factor", "m2 × (all β's)".to_owned()),
        "viscous1" => ("N·m·s/rad", "viscous friction, joint 1".to_owned()),
        "viscous2" => ("N·m·s/rad", "viscous friction, joint 2".to_owned()),
        "coulomb1" => ("N·m", "Coulomb friction, joint 1".to_owned()),
        "coulomb2" => ("N·m", "Coulomb friction, joint 2".to_owned()),
        "rotor_inertia" => ("kg·m²", "rotor inertia, joint 1".to_owned()),
        _ => ("", parameter.to_owned()),
    }
}

fn save(path: &Path) -> String {
    path.display().to_string()
}

/// Draws every figure into `dir`.
pub fn draw_all(dir: &Path, names: &[&str], records: &[RunRecord], scores: &Value) -> Result<(), String> {
    for name in names {
        let mine: Vec<&RunRecord> = records.iter().filter(|r| r.controller == *name).collect();
        // The model family: a 4 × 3 grid.
        let path = dir.join(format!("model_{name}.png"));
        let root = BitMapBackend::new(&path, (1500, 1400)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let root = root
            .titled(
                &format!("{name}: model family (green: pass, red: fail; black: nominal)"),
                ("sans-serif", 22),
            )
            .map_err(|e| e.to_string())?;
        let cells = root.split_evenly((4, 3));
        for ((parameter, ..), cell) in MODEL_ROWS.iter().zip(&cells) {
            let (unit, title) = model_label(parameter);
            draw_panel(cell, &panel_data(&mine, "model", parameter, title, unit))?;
        }
        root.present().map_err(|e| format!("{}: {e}", save(&path)))?;

        for (family, parameter, title, unit) in [
            (
                "noise",
                "sigma_theta",
                "measurement noise σ on θ1, θ2 (10 seeds a level)",
                "rad",
            ),
            (
                "torque_noise",
                "sigma_tau1",
                "torque noise σ on τ1 (10 seeds a level)",
                "N·m",
            ),
            ("torque_response", "r", "torque response r", "r"),
            ("delay", "delay_s", "measurement delay", "s"),
        ] {
            let path = dir.join(format!("{family}_{name}.png"));
            let root = BitMapBackend::new(&path, (800, 500)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            draw_panel(
                &root,
                &panel_data(&mine, family, parameter, format!("{name}: {title}"), unit),
            )?;
            root.present().map_err(|e| format!("{}: {e}", save(&path)))?;
        }

        // Perturbations: one point a profile.
        let path = dir.join(format!("perturbation_{name}.png"));
        let root = BitMapBackend::new(&path, (800, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut d = panel_data(
            &mine,
            "perturbation",
            "profile",
            format!("{name}: random Gaussian pulse profiles"),
            "profile",
        );
        d.nominal = None;
        d.levels.clear();
        draw_panel_scatter(&root, &d)?;
        root.present().map_err(|e| format!("{}: {e}", save(&path)))?;
    }
    draw_scores(&dir.join("scores.png"), names, scores)
}

fn draw_panel_scatter<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, d: &PanelData) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let x1 = d.points.iter().map(|p| p.0).fold(1.0, f64::max) + 1.0;
    let mut chart = ChartBuilder::on(area)
        .caption(&d.title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(52)
        .build_cartesian_2d(0.0..x1, (Y_MIN..Y_MAX).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("profile (seed)")
        .y_desc("max |e_f| [rad]")
        .draw()
        .map_err(err)?;
    for (pass, label) in [(true, "pass"), (false, "fail")] {
        let color = if pass { PASS } else { FAIL };
        chart
            .draw_series(
                d.points
                    .iter()
                    .filter(|p| p.2 == pass)
                    .map(|(x, y, _)| Circle::new((*x, *y), 4, color.filled())),
            )
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 8, y), 4, color.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}

fn draw_scores(path: &Path, names: &[&str], scores: &Value) -> Result<(), String> {
    let root = BitMapBackend::new(path, (1100, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let err = |e: DrawingAreaErrorKind<_>| e.to_string();
    let groups: Vec<&str> = FAMILIES.iter().copied().chain(["overall"]).collect();
    let n = names.len().max(1) as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Robustness scores (RealAIGym's families; fraction of runs passing)",
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0..groups.len() as f64, 0.0..1.05)
        .map_err(err)?;
    let labels = groups.clone();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(groups.len() * 2 + 1)
        .x_label_formatter(&move |x| {
            let i = x.floor() as usize;
            if (x - x.floor() - 0.5).abs() < 1e-6 && i < labels.len() {
                labels[i].to_owned()
            } else {
                String::new()
            }
        })
        .y_desc("score")
        .draw()
        .map_err(err)?;
    for (ci, name) in names.iter().enumerate() {
        let color = PALETTE[ci % PALETTE.len()];
        let c = &scores["controllers"][*name];
        let bars: Vec<Rectangle<(f64, f64)>> = groups
            .iter()
            .enumerate()
            .map(|(gi, g)| {
                let v = if *g == "overall" {
                    c["overall"].as_f64()
                } else {
                    c["families"][*g].as_f64()
                }
                .unwrap_or(0.0);
                let w = 0.8 / n;
                let left = gi as f64 + 0.1 + w * ci as f64;
                Rectangle::new([(left, 0.0), (left + w * 0.95, v)], color.filled())
            })
            .collect();
        chart
            .draw_series(bars)
            .map_err(err)?
            .label(*name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], color.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(|e| format!("{}: {e}", path.display()))
}
