//! The experiment's trace (`trace.csv`) and its summary (`metrics.json`).

use std::io::{self, BufRead, Write};

use serde::{Deserialize, Serialize};

/// The columns of `trace.csv`, in order (a contract with users' scripts).
pub const TRACE_COLUMNS: [&str; 10] = [
    "t",
    "theta1",
    "theta2",
    "omega1",
    "omega2",
    "tau1",
    "flat_output",
    "flat_reference",
    "tracking_error",
    "disturbance_estimate",
];

/// One sample of the trace.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TraceRow {
    /// t_k (s).
    pub t: f64,
    /// θ1 as measured, i.e. as the controller received it (rad).
    pub theta1: f64,
    /// θ2 as measured (rad).
    pub theta2: f64,
    /// True θ̇1 (rad/s).
    pub omega1: f64,
    /// True θ̇2 (rad/s).
    pub omega2: f64,
    /// The controller's torque τ1 (N·m).
    pub tau1: f64,
    /// f_δ (rad).
    pub flat_output: f64,
    /// f* (rad).
    pub flat_reference: f64,
    /// e_f0 = f_δ − f* (rad).
    pub tracking_error: f64,
    /// ẑ_1 (rad/s⁴).
    pub disturbance_estimate: f64,
}

impl TraceRow {
    /// The values in [`TRACE_COLUMNS`] order.
    pub fn values(&self) -> [f64; 10] {
        [
            self.t,
            self.theta1,
            self.theta2,
            self.omega1,
            self.omega2,
            self.tau1,
            self.flat_output,
            self.flat_reference,
            self.tracking_error,
            self.disturbance_estimate,
        ]
    }

    fn from_values(v: [f64; 10]) -> Self {
        Self {
            t: v[0],
            theta1: v[1],
            theta2: v[2],
            omega1: v[3],
            omega2: v[4],
            tau1: v[5],
            flat_output: v[6],
            flat_reference: v[7],
            tracking_error: v[8],
            disturbance_estimate: v[9],
        }
    }
}

/// All samples of a run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// One row per sample, in time order.
    pub rows: Vec<TraceRow>,
}

impl Trace {
    /// Writes the CSV: a header of [`TRACE_COLUMNS`], then one line per row with
    /// the shortest decimal that reads back to the same `f64` (ryu).
    pub fn write_csv(&self, out: &mut impl Write) -> io::Result<()> {
        writeln!(out, "{}", TRACE_COLUMNS.join(","))?;
        let mut buffer = ryu::Buffer::new();
        for row in &self.rows {
            for (i, v) in row.values().iter().enumerate() {
                if i > 0 {
                    out.write_all(b",")?;
                }
                out.write_all(buffer.format(*v).as_bytes())?;
            }
            out.write_all(b"\n")?;
        }
        Ok(())
    }

    /// Reads a CSV written by [`Self::write_csv`].
    pub fn read_csv(input: impl BufRead) -> io::Result<Self> {
        let bad = |line: usize, what: String| {
            io::Error::new(io::ErrorKind::InvalidData, format!("line {line}: {what}"))
        };
        let mut lines = input.lines();
        let header = lines.next().ok_or_else(|| bad(1, "empty file".into()))??;
        if header.trim_end() != TRACE_COLUMNS.join(",") {
            return Err(bad(1, format!("unexpected header {header:?}")));
        }
        let mut rows = Vec::new();
        for (i, line) in lines.enumerate() {
            let line = line?;
            if line.is_empty() {
                continue;
            }
            let mut values = [0.0; 10];
            let mut fields = line.split(',');
            for v in &mut values {
                let field = fields.next().ok_or_else(|| bad(i + 2, "too few fields".into()))?;
                *v = field
                    .trim()
                    .parse()
                    .map_err(|e| bad(i + 2, format!("{field:?}: {e}")))?;
            }
            if fields.next().is_some() {
                return Err(bad(i + 2, "too many fields".into()));
            }
            rows.push(TraceRow::from_values(values));
        }
        Ok(Self { rows })
    }
}

/// The summary of a run (`metrics.json`; the keys are a contract with users'
/// scripts).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// max |e_f0| over the run (rad).
    pub max_abs_tracking_error: f64,
    /// max |e_f0| for t before the first disturbance (22 s in the paper) (rad).
    pub max_abs_tracking_error_before_disturbance: f64,
    /// RMS of e_f0 (rad).
    pub rms_tracking_error: f64,
    /// max |τ1| (N·m).
    pub max_abs_torque: f64,
    /// [min, max] of θ1 (rad).
    pub theta1_range: [f64; 2],
    /// [min, max] of θ2 (rad).
    pub theta2_range: [f64; 2],
    /// Number of samples.
    pub steps: u64,
    /// Wall-clock time of the loop (s).
    pub wall_time_s: f64,
}

impl Metrics {
    /// The summary of `trace`; `onset` is the time of the first disturbance.
    pub fn from_trace(trace: &Trace, onset: f64, wall_time_s: f64) -> Self {
        let mut m = Self {
            max_abs_tracking_error: 0.0,
            max_abs_tracking_error_before_disturbance: 0.0,
            rms_tracking_error: 0.0,
            max_abs_torque: 0.0,
            theta1_range: [f64::INFINITY, f64::NEG_INFINITY],
            theta2_range: [f64::INFINITY, f64::NEG_INFINITY],
            steps: trace.rows.len() as u64,
            wall_time_s,
        };
        let mut sum_sq = 0.0;
        for r in &trace.rows {
            let e = r.tracking_error.abs();
            m.max_abs_tracking_error = m.max_abs_tracking_error.max(e);
            if r.t < onset {
                m.max_abs_tracking_error_before_disturbance =
                    m.max_abs_tracking_error_before_disturbance.max(e);
            }
            sum_sq += r.tracking_error * r.tracking_error;
            m.max_abs_torque = m.max_abs_torque.max(r.tau1.abs());
            m.theta1_range = [m.theta1_range[0].min(r.theta1), m.theta1_range[1].max(r.theta1)];
            m.theta2_range = [m.theta2_range[0].min(r.theta2), m.theta2_range[1].max(r.theta2)];
        }
        if !trace.rows.is_empty() {
            m.rms_tracking_error = (sum_sq / trace.rows.len() as f64).sqrt();
        }
        m
    }
}
