//! Reference trajectories f*(t) of the flat output: rests joined by rest-to-rest
//! segments (ERRATA.md, "The experiment").

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::params::Betas;
use crate::ConfigError;

/// Coefficients of the rest-to-rest polynomial p(s) = s⁵(126 − 420s + 540s² − 315s³
/// + 70s⁴), powers s⁰..s⁹, and of its first four derivatives in s.
const REST_TO_REST: [[f64; 10]; 5] = derivative_table();

const fn derivative_table() -> [[f64; 10]; 5] {
    let mut table = [[0.0; 10]; 5];
    table[0] = [0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0];
    let mut d = 1;
    while d < 5 {
        let mut i = 0;
        while i < 9 {
            table[d][i] = table[d - 1][i + 1] * (i + 1) as f64;
            i += 1;
        }
        d += 1;
    }
    table
}

/// One move of the flat output from the value it rests at to `target`, over
/// [`start`, `end`] seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Time the move starts (s).
    pub start: f64,
    /// Time the move ends (s).
    pub end: f64,
    /// Flat output f_δ at the end of the move (rad).
    pub target: f64,
}

/// f*(t) and its first four derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReferencePoint {
    /// f*, ḟ*, f̈*, f*⁽³⁾, f*⁽⁴⁾.
    pub derivatives: [f64; 5],
}

impl ReferencePoint {
    /// f*(t).
    pub fn value(&self) -> f64 {
        self.derivatives[0]
    }
    /// f̈*(t), the reference's part of e_f2 (26).
    pub fn second_derivative(&self) -> f64 {
        self.derivatives[2]
    }
}

/// A rest-to-rest schedule: the flat output rests at `initial` until the first
/// segment, and at each segment's target after it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schedule {
    /// Value of f* before the first segment (rad).
    #[serde(default)]
    pub initial: f64,
    /// The moves, in time order, not overlapping.
    #[serde(default)]
    pub segments: Vec<Segment>,
}

impl Schedule {
    /// The schedule of Section V read as in ERRATA.md: rest at 0, move to F over
    /// [3.5, 5.5] s, to −F over [10.5, 12.5] s, back to 0 over [18, 20] s, with
    /// F = ((β2+β3)/β2)(π/5) − π/5 (θ_δ1 = π/5 with link 2 upright).
    pub fn paper(betas: &Betas) -> Self {
        let f = paper_amplitude(betas);
        Self {
            initial: 0.0,
            segments: vec![
                Segment {
                    start: 3.5,
                    end: 5.5,
                    target: f,
                },
                Segment {
                    start: 10.5,
                    end: 12.5,
                    target: -f,
                },
                Segment {
                    start: 18.0,
                    end: 20.0,
                    target: 0.0,
                },
            ],
        }
    }

    /// A schedule that rests at `value` for ever.
    pub fn constant(value: f64) -> Self {
        Self {
            initial: value,
            segments: Vec::new(),
        }
    }

    /// Checks that times and values are finite, each segment has positive length
    /// and segments are in order without overlap. `path` prefixes the key.
    pub fn validate(&self, path: &str) -> Result<(), ConfigError> {
        self.validate_sampled(path, 0.0)
    }

    /// As [`Self::validate`], and every segment lasts at least `sample_time`
    /// (a shorter move has no sample inside it: its reference would jump).
    /// Times and targets must lie in the declared ranges
    /// ([`crate::interface::SCHEDULE_TIME`], [`crate::interface::FLAT_REFERENCE`]).
    pub fn validate_sampled(&self, path: &str, sample_time: f64) -> Result<(), ConfigError> {
        use crate::interface::{Value, FLAT_REFERENCE, SCHEDULE_TIME};
        FLAT_REFERENCE.check(&format!("{path}.initial"), Value::Real(self.initial))?;
        let mut previous_end = f64::NEG_INFINITY;
        for (i, s) in self.segments.iter().enumerate() {
            let key = |k: &str| format!("{path}.segments[{i}].{k}");
            for (name, v, range) in [
                ("start", s.start, SCHEDULE_TIME),
                ("end", s.end, SCHEDULE_TIME),
                ("target", s.target, FLAT_REFERENCE),
            ] {
                range.check(&key(name), Value::Real(v))?;
            }
            if s.end <= s.start {
                return Err(ConfigError::new(key("end"), "must be later than start", s.end));
            }
            if s.end - s.start < sample_time {
                return Err(ConfigError::new(
                    key("end"),
                    &format!("must be at least one sample ({sample_time} s) after start"),
                    s.end,
                ));
            }
            if s.start < previous_end {
                return Err(ConfigError::new(
                    key("start"),
                    "must not be before the end of the previous segment",
                    s.start,
                ));
            }
            previous_end = s.end;
        }
        Ok(())
    }

    /// f*(t) and its derivatives up to the 4th.
    #[inline]
    pub fn evaluate(&self, t: f64) -> ReferencePoint {
        let mut rest = self.initial;
        for s in &self.segments {
            if t < s.start {
                break;
            }
            if t < s.end {
                return segment_point(s, rest, t);
            }
            rest = s.target;
        }
        ReferencePoint {
            derivatives: [rest, 0.0, 0.0, 0.0, 0.0],
        }
    }
}

/// F of Section V: ((β2+β3)/β2)(π/5) − π/5 = (β3/β2)(π/5).
pub fn paper_amplitude(betas: &Betas) -> f64 {
    (betas.b2 + betas.b3) / betas.b2 * (PI / 5.0) - PI / 5.0
}

fn segment_point(s: &Segment, from: f64, t: f64) -> ReferencePoint {
    let duration = s.end - s.start;
    let x = (t - s.start) / duration;
    let rise = s.target - from;
    let mut derivatives = [0.0; 5];
    let mut scale = rise;
    for (d, coefficients) in REST_TO_REST.iter().enumerate() {
        let p = coefficients.iter().rev().fold(0.0, |acc, c| acc * x + c);
        derivatives[d] = scale * p;
        scale /= duration;
    }
    derivatives[0] += from;
    ReferencePoint { derivatives }
}
