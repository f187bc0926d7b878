//! The experiment's trace (`trace.csv`) and its summary (`metrics.json`).

use std::io::{self, BufRead, Write};

use adrc::interface::{MEASUREMENTS, MEASUREMENT_COUNT, OUTPUTS, OUTPUT_COUNT};
use adrc::{Measurement, Sample};
use serde::{Deserialize, Serialize};

/// The number of columns of `trace.csv`.
pub const TRACE_COLUMN_COUNT: usize = 4 + MEASUREMENT_COUNT + OUTPUT_COUNT;

/// The columns of `trace.csv`, in order (a contract with users' scripts): `t`,
/// the measured angles (`adrc::interface::MEASUREMENTS`), the true rates
/// `omega1`, `omega2`, the controller's outputs (`adrc::interface::OUTPUTS`),
/// then `applied`: 1 where the controller's τ1 was applied, 0 where a rig applied
/// its fallback because the reply was late (`pendubot run --rig`); then `tau1`
/// is the fallback and the other outputs are NaN (no reply).
pub const TRACE_COLUMNS: [&str; TRACE_COLUMN_COUNT] = {
    let mut columns = [""; TRACE_COLUMN_COUNT];
    columns[0] = "t";
    let mut i = 0;
    while i < MEASUREMENT_COUNT {
        columns[1 + i] = MEASUREMENTS[i].name;
        i += 1;
    }
    columns[1 + MEASUREMENT_COUNT] = "omega1";
    columns[2 + MEASUREMENT_COUNT] = "omega2";
    let mut j = 0;
    while j < OUTPUT_COUNT {
        columns[3 + MEASUREMENT_COUNT + j] = OUTPUTS[j].name;
        j += 1;
    }
    columns[TRACE_COLUMN_COUNT - 1] = "applied";
    columns
};

/// One sample of the trace.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TraceRow {
    /// t_k (s).
    pub t: f64,
    /// θ1, θ2 as measured, i.e. as the controller received them (rad).
    pub measured: Measurement,
    /// True θ̇1 (rad/s).
    pub omega1: f64,
    /// True θ̇2 (rad/s).
    pub omega2: f64,
    /// What the controller answered: τ1, f_δ, f*, e_f0, ẑ_1 (with `applied`
    /// false: the fallback τ1 and NaN).
    pub sample: Sample,
    /// Whether the controller's τ1 was applied (always, but in a rig's late
    /// samples).
    pub applied: bool,
}

impl TraceRow {
    /// The row of sample `t`: what was measured, the plant's true state
    /// [θ1, θ2, θ̇1, θ̇2], and the controller's answer.
    pub fn new(t: f64, measured: Measurement, state: &[f64; 4], sample: Sample) -> Self {
        Self {
            t,
            measured,
            omega1: state[2],
            omega2: state[3],
            sample,
            applied: true,
        }
    }

    /// The values in [`TRACE_COLUMNS`] order.
    pub fn values(&self) -> [f64; TRACE_COLUMN_COUNT] {
        let mut v = [0.0; TRACE_COLUMN_COUNT];
        v[0] = self.t;
        v[1..1 + MEASUREMENT_COUNT].copy_from_slice(&self.measured.to_array());
        v[1 + MEASUREMENT_COUNT] = self.omega1;
        v[2 + MEASUREMENT_COUNT] = self.omega2;
        v[3 + MEASUREMENT_COUNT..TRACE_COLUMN_COUNT - 1].copy_from_slice(&self.sample.to_array());
        v[TRACE_COLUMN_COUNT - 1] = if self.applied { 1.0 } else { 0.0 };
        v
    }

    fn from_values(v: [f64; TRACE_COLUMN_COUNT]) -> Self {
        let mut measured = [0.0; MEASUREMENT_COUNT];
        measured.copy_from_slice(&v[1..1 + MEASUREMENT_COUNT]);
        let mut sample = [0.0; OUTPUT_COUNT];
        sample.copy_from_slice(&v[3 + MEASUREMENT_COUNT..TRACE_COLUMN_COUNT - 1]);
        Self {
            t: v[0],
            measured: Measurement::from_array(measured),
            omega1: v[1 + MEASUREMENT_COUNT],
            omega2: v[2 + MEASUREMENT_COUNT],
            sample: Sample::from_array(sample),
            applied: v[TRACE_COLUMN_COUNT - 1] != 0.0,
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
            let values = row.values();
            for (i, v) in values[..TRACE_COLUMN_COUNT - 1].iter().enumerate() {
                if i > 0 {
                    out.write_all(b",")?;
                }
                out.write_all(buffer.format(*v).as_bytes())?;
            }
            out.write_all(if row.applied { b",1\n" } else { b",0\n" })?;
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
            let mut values = [0.0; TRACE_COLUMN_COUNT];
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
    /// With `--realtime` and `--rig`: deadlines and round trips.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub realtime: Option<RealtimeStats>,
}

/// What a paced run (`--realtime`) or a rig (`--rig`) measured of its deadlines
/// and round trips (metrics.json keys, a contract with users' scripts).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RealtimeStats {
    /// Samples whose reply came after its deadline (`--realtime`: after its
    /// period; `--rig`: after `--deadline`, and was not applied).
    pub deadline_misses: u64,
    /// The longest run of consecutive misses.
    pub max_consecutive_misses: u64,
    /// Samples in which the rig applied its fallback (0 with `--realtime`, which
    /// waits).
    pub fallback_steps: u64,
    /// Round trip, median (µs); a rig's missed sample counts as its deadline (a
    /// lower bound).
    pub rtt_p50_us: f64,
    /// Round trip, 99th percentile (µs).
    pub rtt_p99_us: f64,
    /// Round trip, largest (µs).
    pub rtt_max_us: f64,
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
            realtime: None,
        };
        let mut sum_sq = 0.0;
        let mut answered = 0usize;
        for r in &trace.rows {
            m.max_abs_torque = m.max_abs_torque.max(r.sample.tau1.abs());
            let Measurement { theta1, theta2 } = r.measured;
            m.theta1_range = [m.theta1_range[0].min(theta1), m.theta1_range[1].max(theta1)];
            m.theta2_range = [m.theta2_range[0].min(theta2), m.theta2_range[1].max(theta2)];
            // A rig's late sample has no controller output: no tracking error.
            if !r.applied {
                continue;
            }
            answered += 1;
            let e = r.sample.tracking_error.abs();
            m.max_abs_tracking_error = m.max_abs_tracking_error.max(e);
            if r.t < onset {
                m.max_abs_tracking_error_before_disturbance =
                    m.max_abs_tracking_error_before_disturbance.max(e);
            }
            sum_sq += r.sample.tracking_error * r.sample.tracking_error;
        }
        if answered > 0 {
            m.rms_tracking_error = (sum_sq / answered as f64).sqrt();
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_columns_are_the_contract() {
        assert_eq!(
            TRACE_COLUMNS,
            [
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
                "applied",
            ]
        );
    }

    #[test]
    fn csv_round_trips_to_the_bit() {
        let row = TraceRow::new(
            0.001,
            Measurement::from_array([1.5, -1e-300]),
            &[0.0, 0.0, 0.25, f64::MIN_POSITIVE],
            Sample::from_array([1.0, 0.1, 0.2, -0.3, 1e300]),
        );
        let late = TraceRow {
            applied: false,
            sample: Sample::from_array([0.5, f64::NAN, f64::NAN, f64::NAN, f64::NAN]),
            ..row
        };
        let trace = Trace {
            rows: vec![row, late, row],
        };
        let mut csv = Vec::new();
        trace.write_csv(&mut csv).unwrap();
        let text = String::from_utf8(csv.clone()).unwrap();
        assert!(text.lines().nth(1).unwrap().ends_with(",1") && text.lines().nth(2).unwrap().ends_with(",0"));
        let read = Trace::read_csv(csv.as_slice()).unwrap();
        let bits = |t: &Trace| {
            t.rows
                .iter()
                .map(|r| r.values().map(f64::to_bits))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&read), bits(&trace));
    }
}
