//! What `pendubot run` writes: trace.csv, metrics.json, the plots, and the summary
//! table.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::Path;

use lockstep::{Metrics, RunOutput};

use crate::plots;

/// Writes trace.csv, metrics.json and (if `with_plots`) the PNG plots into `dir`.
pub fn write_all(dir: &Path, result: &RunOutput, with_plots: bool) -> Result<(), String> {
    fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let trace_path = dir.join("trace.csv");
    let mut w =
        BufWriter::new(File::create(&trace_path).map_err(|e| format!("{}: {e}", trace_path.display()))?);
    result
        .trace
        .write_csv(&mut w)
        .and_then(|_| w.flush())
        .map_err(|e| format!("{}: {e}", trace_path.display()))?;
    let metrics_path = dir.join("metrics.json");
    fs::write(&metrics_path, metrics_json(&result.metrics) + "\n")
        .map_err(|e| format!("{}: {e}", metrics_path.display()))?;
    if with_plots {
        plots::draw_all(dir, &result.trace).map_err(|e| format!("plots: {e}"))?;
    }
    Ok(())
}

/// metrics.json's text.
pub fn metrics_json(m: &Metrics) -> String {
    serde_json::to_string_pretty(m).expect("metrics serialise")
}

/// The summary table on stdout.
pub fn print_summary(dir: &Path, result: &RunOutput, with_plots: bool, link_report: &[(String, String)]) {
    let m = &result.metrics;
    let deg = |r: [f64; 2]| {
        format!(
            "[{:+.4}, {:+.4}] rad ([{:+.1}°, {:+.1}°])",
            r[0],
            r[1],
            r[0].to_degrees(),
            r[1].to_degrees()
        )
    };
    let rows: Vec<(String, String)> = [
        ("steps", m.steps.to_string()),
        (
            "max |tracking error|",
            format!("{:.6} rad", m.max_abs_tracking_error),
        ),
        (
            "  before the disturbance",
            format!("{:.6} rad", m.max_abs_tracking_error_before_disturbance),
        ),
        ("rms tracking error", format!("{:.6} rad", m.rms_tracking_error)),
        ("max |tau1|", format!("{:.4} N·m", m.max_abs_torque)),
        ("theta1 range", deg(m.theta1_range)),
        ("theta2 range", deg(m.theta2_range)),
        ("wall time", format!("{:.1} ms", m.wall_time_s * 1e3)),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v))
    .chain(link_report.iter().cloned())
    .chain(m.realtime.map(|r| {
        (
            "deadline misses".to_owned(),
            format!(
                "{} of {} ({} in a row at most; {} samples of fallback torque)",
                r.deadline_misses, m.steps, r.max_consecutive_misses, r.fallback_steps
            ),
        )
    }))
    .collect();
    let width = rows.iter().map(|(k, _)| k.chars().count()).max().unwrap_or(0);
    let mut files = vec!["trace.csv", "metrics.json"];
    if with_plots {
        files.extend(plots::file_names());
    }
    println!(
        "Pendubot ADRC experiment -> {} ({})",
        dir.display(),
        files.join(", ")
    );
    for (k, v) in rows {
        println!("  {k:<width$}  {v}");
    }
}
