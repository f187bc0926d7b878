//! Time, owned by the plumbing (as in Reference-FMUs' fmi2Functions.c): the
//! models do not keep or check it.
//!
//! An instance's [`Clock`] holds the startTime of fmi2SetupExperiment and the
//! time reached. For a model with a fixed sample period T_s
//! ([`crate::Model::sample_period`]) it counts the samples k done since the model
//! was built, and its time is
//!
//! t_k = startTime + `k as f64 * T_s`,
//!
//! the formula of `adrc::sample_instant(k, T_s)` (`k as f64 * sample_time`), so
//! that a controller FMU and the in-process controller agree on every t_k to the
//! bit (this crate does not depend on `adrc`: it uses the same formula, see
//! [`sample_instant`]). For a variable-step model the time after
//! fmi2DoStep(t, h) is t + h.
//!
//! [`Clock::check`] is the one place where fmi2DoStep's arguments are checked
//! against that time, with one tolerance ([`tolerance`], [`TIME_TOLERANCE`]):
//! currentCommunicationPoint, communicationStepSize (a positive integer multiple
//! n of T_s, at most [`MAX_SAMPLES_PER_STEP`] samples; or positive and finite)
//! and the end of the step against fmi2SetupExperiment's stopTime.

use serde::{Deserialize, Serialize};

use crate::model::ModelError;

/// Relative tolerance of every time check of fmi2DoStep (for every model).
///
/// A time point — the currentCommunicationPoint, the end t + h of a step, matched
/// to the sample grid as n = round((t + h − t_k)/T_s) — is accepted when it is
/// within [`tolerance`]`(t, T_s)` = `TIME_TOLERANCE · max(|t|, T_s)` of the grid
/// point t_k (t_{k+n} for the end), but never more than T_s/4 (see
/// [`tolerance`]). For a variable-step model the scale is the step h instead of
/// T_s, and the time point is compared with the model's time; a step may end
/// past stopTime by the same tolerance.
///
/// Why 1e-9 relative: masters sum their steps in f64, so their communication
/// points drift from the exact grid by a few ulp per step. FMUComplianceChecker
/// (`tcur += h`, the last step clipped to `tend − tcur`) is 2.6e-11 s (5e-13
/// relative) off the grid of a 1 ms controller at t = 50 s, and its last step is
/// 0.0010000000258258979 s — 2.6e-8 relative off one period, but its end is
/// exactly 50 s: checking the end of the step (not h against n · T_s) accepts it.
/// FMPy compares with `math.isclose` (1e-9 relative). Yet a step of half a
/// period, or a communication point half a period off, is far outside the
/// tolerance (at 50 s it is 5e-8 s; at most T_s/4 at any time).
pub const TIME_TOLERANCE: f64 = 1e-9;

/// The most samples one fmi2DoStep of a fixed-period model may run: 10^7, i.e.
/// 10^4 s (2 h 47 min) of a 1 ms controller in one call. Real masters step a
/// sampled controller at its period or at an output interval of a few periods
/// (FMPy's default output interval is the default experiment's step size; FMPy,
/// fmuCheck and co-simulation masters use hundreds to thousands of steps per
/// experiment), so no real master comes near it; a larger step — e.g.
/// fmi2DoStep(0, 1e9), 10^12 samples, hours of computation — is refused at once
/// with a clear error instead.
pub const MAX_SAMPLES_PER_STEP: u64 = 10_000_000;

/// t_k = start + `k as f64 * period`: `adrc::sample_instant(k, period)` (the
/// project's one formula from a sample index to a time) from `start`.
#[inline]
pub fn sample_instant(start: f64, k: u64, period: f64) -> f64 {
    start + k as f64 * period
}

/// The tolerance of a time point of magnitude `t` for a grid of period (or a
/// step of) `scale`: [`TIME_TOLERANCE`] `· max(|t|, scale)`, at most `scale / 4`,
/// so that rounding to the nearest grid point is never ambiguous, even at large
/// |t|. `scale` is positive and finite (the callers check it).
#[inline]
pub fn tolerance(t: f64, scale: f64) -> f64 {
    // Plain comparisons rather than f64::max/min (whose NaN rules cost a dozen
    // instructions each, per call): every caller has a finite scale, and a NaN
    // `t` gives a NaN distance in `close`, refused either way.
    let magnitude = if t.abs() > scale { t.abs() } else { scale };
    let relative = TIME_TOLERANCE * magnitude;
    let cap = 0.25 * scale;
    if relative < cap {
        relative
    } else {
        cap
    }
}

/// Whether the time points `a` and `b` are the same within [`tolerance`] (false
/// if either is NaN).
#[inline]
fn close(a: f64, b: f64, scale: f64) -> bool {
    let magnitude = if a.abs() > b.abs() { a.abs() } else { b.abs() };
    (a - b).abs() <= tolerance(magnitude, scale)
}

/// What one accepted fmi2DoStep does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// `n` samples of a fixed-period model, each of `period` s.
    Samples {
        /// How many (1 ..= [`MAX_SAMPLES_PER_STEP`]).
        n: u64,
        /// The model's sample period T_s.
        period: f64,
    },
    /// One step of `h` s of a variable-step model, from `t`.
    Variable {
        /// currentCommunicationPoint.
        t: f64,
        /// communicationStepSize.
        h: f64,
    },
}

/// An instance's time (saved in FMU states).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    /// fmi2SetupExperiment's startTime.
    pub start: f64,
    /// Samples done since the model was built (a fixed-period model).
    pub samples: u64,
    /// The time reached (fmi2LastSuccessfulTime): startTime until the first
    /// step; then t_k = [`sample_instant`]`(start, samples, T_s)` for a
    /// fixed-period model, t + h of the last step for a variable-step one.
    pub time: f64,
}

impl Clock {
    /// At `start`, no step done.
    pub fn new(start: f64) -> Self {
        Self {
            start,
            samples: 0,
            time: start,
        }
    }

    /// Checks fmi2DoStep(`t`, `h`) for a model of sample period `period` (`None`:
    /// variable steps) and the stopTime `stop`, if any; what the step does, or
    /// why it is refused (naming the argument at fault).
    #[inline]
    pub fn check(&self, t: f64, h: f64, period: Option<f64>, stop: Option<f64>) -> Result<Step, ModelError> {
        match period {
            Some(ts) if self.is_next_sample(t, h, ts, stop) => Ok(Step::Samples { n: 1, period: ts }),
            _ => self.refusal(t, h, period, stop).map_err(ModelError),
        }
    }

    /// Whether fmi2DoStep(`t`, `h`) is the common step: one period `ts` from the
    /// time reached. The conditions [`Self::refusal`] checks for it, in one
    /// expression without its messages: what it accepts as one sample, this
    /// accepts; anything else goes the long way.
    #[inline]
    fn is_next_sample(&self, t: f64, h: f64, ts: f64, stop: Option<f64>) -> bool {
        let end = t + h;
        ts.is_finite()
            && ts > 0.0
            && h.is_finite()
            && h > 0.0
            && close(t, self.time, ts)
            && close(end, sample_instant(self.start, self.samples + 1, ts), ts)
            && stop.is_none_or(|stop| end <= stop || close(end, stop, ts))
    }

    #[inline(never)]
    fn refusal(&self, t: f64, h: f64, period: Option<f64>, stop: Option<f64>) -> Result<Step, String> {
        let (step, scale) = match period {
            Some(ts) => (self.check_samples(t, h, ts)?, ts),
            None => {
                if !(h.is_finite() && h > 0.0) {
                    return Err(format!("communicationStepSize {h} must be positive and finite"));
                }
                if !close(t, self.time, h) {
                    return Err(format!(
                        "currentCommunicationPoint {t} is not the FMU's time {} s",
                        self.time
                    ));
                }
                (Step::Variable { t, h }, h)
            }
        };
        if let Some(stop) = stop {
            let end = t + h;
            if !(end <= stop || close(end, stop, scale)) {
                return Err(format!(
                    "the step from {t} over {h} s ends at {end} s, past the stopTime {stop} s of \
                     fmi2SetupExperiment"
                ));
            }
        }
        Ok(step)
    }

    fn check_samples(&self, t: f64, h: f64, ts: f64) -> Result<Step, String> {
        if !(ts.is_finite() && ts > 0.0) {
            return Err(format!(
                "the model's sample period {ts} s is not positive and finite"
            ));
        }
        let (k, t_k) = (self.samples, self.time);
        if !close(t, t_k, ts) {
            return Err(format!(
                "currentCommunicationPoint {t} is not the FMU's time t_k = {t_k} s (sample k = {k} of \
                 period {ts} s)"
            ));
        }
        let not_a_multiple = || {
            format!(
                "communicationStepSize {h} is not a positive integer multiple of the sample period {ts} s"
            )
        };
        if !(h.is_finite() && h > 0.0) {
            return Err(not_a_multiple());
        }
        let end = t + h;
        // The common step of one period first (no division): the same answer as
        // the general rule below, since the tolerance is below T_s/2.
        let next = sample_instant(self.start, k + 1, ts);
        if close(end, next, ts) {
            return Ok(Step::Samples { n: 1, period: ts });
        }
        let n = ((end - t_k) / ts).round();
        if n > MAX_SAMPLES_PER_STEP as f64 {
            return Err(format!(
                "communicationStepSize {h} s is {n:e} sample periods of {ts} s: one fmi2DoStep runs at most \
                 {MAX_SAMPLES_PER_STEP} samples"
            ));
        }
        // Not NaN: t and t_k are finite (checked above), h too, and an infinite
        // end is refused as too many samples.
        if n < 1.0 {
            return Err(not_a_multiple());
        }
        let n = n as u64;
        let grid_end = sample_instant(self.start, k + n, ts);
        if !close(end, grid_end, ts) {
            return Err(format!(
                "{} (the step from {t} s ends at {end} s, {:e} s off the sample t_{} = {grid_end} s)",
                not_a_multiple(),
                end - grid_end,
                k + n
            ));
        }
        Ok(Step::Samples { n, period: ts })
    }

    /// The time after `step` succeeded.
    pub fn advance(&mut self, step: Step) {
        match step {
            Step::Samples { n, period } => {
                self.samples += n;
                self.time = sample_instant(self.start, self.samples, period);
            }
            Step::Variable { t, h } => self.time = t + h,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TS: f64 = 1e-3;

    /// The fast path of `check` accepts exactly the steps the general rule
    /// accepts as one sample: over times at and around the tolerance's edge, both
    /// sides of a stopTime, NaN and infinite arguments.
    #[test]
    fn the_common_step_path_decides_as_the_general_rule() {
        let edge = |t: f64| tolerance(t, TS);
        for (start, samples) in [(0.0, 0u64), (0.0, 49_999), (-2.5, 7), (1e6, 3)] {
            let clock = Clock {
                start,
                samples,
                time: sample_instant(start, samples, TS),
            };
            let t0 = clock.time;
            let next = sample_instant(start, samples + 1, TS);
            let offsets = [0.0, 0.5, 0.999, 1.001, 2.0, -0.999, -1.001];
            for dt in offsets.map(|o| o * edge(t0)) {
                for dh in offsets.map(|o| o * edge(next)) {
                    let (t, h) = (t0 + dt, next + dh - (t0 + dt));
                    for stop in [None, Some(next), Some(next - 2.0 * edge(next)), Some(next + 1.0)] {
                        let general = clock.refusal(t, h, Some(TS), stop).ok();
                        let fast = clock.is_next_sample(t, h, TS, stop);
                        assert_eq!(
                            fast,
                            general == Some(Step::Samples { n: 1, period: TS }),
                            "t = {t}, h = {h}, stop = {stop:?}"
                        );
                    }
                }
            }
            for (t, h) in [
                (f64::NAN, TS),
                (t0, f64::NAN),
                (f64::INFINITY, TS),
                (t0, f64::INFINITY),
                (t0, -TS),
            ] {
                assert!(!clock.is_next_sample(t, h, TS, None));
                assert!(clock.check(t, h, Some(TS), None).is_err());
            }
        }
    }

    /// A fixed-period clock after `k` samples from `start`.
    fn at(start: f64, k: u64) -> Clock {
        let mut c = Clock::new(start);
        if k > 0 {
            c.advance(Step::Samples { n: k, period: TS });
        }
        c
    }

    #[test]
    fn fmu_check_time_arithmetic_is_accepted_to_the_end() {
        // FMUComplianceChecker's fmi2_cs_sim.c: tnext = tcur + h; near tend the
        // step is clipped to tend − tcur; tcur = tnext.
        let (tend, mut h, mut tcur) = (50.0, 1e-3, 0.0f64);
        let mut clock = Clock::new(0.0);
        let mut steps = 0u64;
        while tcur < tend {
            let mut tnext = tcur + h;
            if tnext > tend - 1e-3 * h {
                h = tend - tcur;
                tnext = tend;
            }
            let step = clock
                .check(tcur, h, Some(TS), None)
                .unwrap_or_else(|e| panic!("step {steps}: {}", e.0));
            assert_eq!(step, Step::Samples { n: 1, period: TS });
            clock.advance(step);
            tcur = tnext;
            steps += 1;
        }
        assert_eq!(steps, 50_000);
        assert_eq!(h, 0.0010000000258258979, "the clipped last step of the brief");
        assert_eq!(clock.time, 50.0);
        // With stopTime = tend, the last step ends on it.
        let before_last = at(0.0, 49_999);
        assert!(before_last
            .check(49.998999999974174, h, Some(TS), Some(50.0))
            .is_ok());
    }

    #[test]
    fn half_a_period_is_refused_at_any_time() {
        for (start, k) in [
            (0.0, 0),
            (0.0, 50_000),
            (2.0, 7),
            (-3.0, 1),
            (0.0, 10u64.pow(9)),
            (1e9, 3),
        ] {
            let c = at(start, k);
            let t = c.time;
            assert!(c.check(t, TS, Some(TS), None).is_ok(), "{start} {k}");
            let err = c.check(t, 0.5 * TS, Some(TS), None).unwrap_err().0;
            assert!(err.contains("not a positive integer multiple"), "{err}");
            let err = c.check(t, 1.5 * TS, Some(TS), None).unwrap_err().0;
            assert!(err.contains("not a positive integer multiple"), "{err}");
            let err = c.check(t + 0.5 * TS, TS, Some(TS), None).unwrap_err().0;
            assert!(err.contains("currentCommunicationPoint"), "{err}");
            let err = c.check(t - 0.5 * TS, TS, Some(TS), None).unwrap_err().0;
            assert!(err.contains("currentCommunicationPoint"), "{err}");
        }
    }

    #[test]
    fn the_step_size_must_be_a_positive_multiple() {
        let c = at(0.0, 0);
        for h in [
            0.0,
            -1e-3,
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
            1e-3 * (1.0 + 1e-6),
            0.4e-3,
        ] {
            let err = c.check(0.0, h, Some(TS), None).unwrap_err().0;
            assert!(err.contains("communicationStepSize"), "{h}: {err}");
            assert!(err.contains("not a positive integer multiple"), "{h}: {err}");
        }
        assert_eq!(
            c.check(0.0, 5e-3 * (1.0 + 1e-12), Some(TS), None),
            Ok(Step::Samples { n: 5, period: TS })
        );
        for t in [f64::NAN, f64::INFINITY, 1e-3] {
            let err = c.check(t, TS, Some(TS), None).unwrap_err().0;
            assert!(err.contains("currentCommunicationPoint"), "{t}: {err}");
        }
    }

    #[test]
    fn a_huge_step_is_refused_and_the_largest_accepted() {
        let c = at(0.0, 0);
        let err = c.check(0.0, 1e9, Some(TS), None).unwrap_err().0;
        assert!(err.contains("at most 10000000 samples"), "{err}");
        let max = MAX_SAMPLES_PER_STEP as f64 * TS;
        assert_eq!(
            c.check(0.0, max, Some(TS), None),
            Ok(Step::Samples {
                n: MAX_SAMPLES_PER_STEP,
                period: TS
            })
        );
        assert!(c.check(0.0, max + TS, Some(TS), None).is_err());
    }

    #[test]
    fn the_stop_time_allows_rounding_only() {
        let c = at(0.0, 2);
        assert!(c.check(2e-3, 1e-3 * (1.0 + 1e-12), Some(TS), Some(0.003)).is_ok());
        let err = c.check(2e-3, 2e-3, Some(TS), Some(0.003)).unwrap_err().0;
        assert!(err.contains("past the stopTime 0.003"), "{err}");
        let v = Clock::new(0.0);
        assert!(v.check(0.0, 0.002, None, Some(0.002)).is_ok());
        assert!(v.check(0.0, 0.0021, None, Some(0.002)).is_err());
    }

    #[test]
    fn a_variable_step_model_takes_any_positive_step_from_its_time() {
        let mut c = Clock::new(1.0);
        for h in [1e-3, 0.5e-3, 0.123, 1e-12, 10.0] {
            let step = c.check(c.time, h, None, None).unwrap();
            assert_eq!(step, Step::Variable { t: c.time, h });
            c.advance(step);
        }
        assert_eq!(c.samples, 0);
        let t = c.time;
        assert!(c.check(t + 1e-16, 1e-3, None, None).is_ok());
        let err = c.check(t + 1e-3, 1e-3, None, None).unwrap_err().0;
        assert!(err.contains("currentCommunicationPoint"), "{err}");
        for h in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let err = c.check(t, h, None, None).unwrap_err().0;
            assert!(err.contains("communicationStepSize"), "{err}");
        }
    }

    #[test]
    fn the_time_is_the_sample_instant_formula() {
        for (start, k) in [(0.0, 10u64), (2.0, 12_345), (0.0, 49_999)] {
            let c = at(start, k);
            assert_eq!(c.time.to_bits(), (start + k as f64 * TS).to_bits());
        }
        // Steps of n samples reach the same bits as n steps of one.
        let (mut one, mut many) = (Clock::new(0.5), Clock::new(0.5));
        for _ in 0..12 {
            one.advance(one.check(one.time, TS, Some(TS), None).unwrap());
        }
        for _ in 0..3 {
            many.advance(many.check(many.time, 4e-3, Some(TS), None).unwrap());
        }
        assert_eq!(one, many);
    }
}
