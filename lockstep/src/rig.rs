//! Rig mode (`pendubot run --rig`): the bundled plant as a real rig runs, in
//! wall-clock real time, one sample every period whether or not the reply has
//! come. A reply that comes after its deadline is not applied; the rig applies
//! its fallback instead (hold the last applied torque, or zero), tells the
//! controller which torque it applied (protocol v2's `applied_tau1`), and after
//! too many misses in a row applies zero and stops with an error, keeping the
//! trace up to there.

use std::time::{Duration, Instant};

use adrc::{sample_instant, Measurement, Sample};

use crate::experiment::{ExperimentConfig, LinkError, RunError};
use crate::trace::{Metrics, RealtimeStats, Trace, TraceRow};

/// A controller that a rig reaches without waiting for it.
pub trait RigLink {
    /// Sends the measurement of sample `k` at `t`, with the torque the rig
    /// applied over sample k − 1 (0 at k = 0), and returns at once.
    fn send(
        &mut self,
        k: u64,
        t: f64,
        measurement: Measurement,
        applied_previous: f64,
    ) -> Result<(), LinkError>;

    /// The answer to sample `k` if it comes by `deadline`; `None` if not (it is
    /// then never applied). An answer that refuses the sample is an error.
    fn receive_by(&mut self, k: u64, deadline: Instant) -> Result<Option<Sample>, LinkError>;

    /// What the link reports on itself after a run (`(name, value)` lines).
    fn report(&self) -> Vec<(String, String)> {
        Vec::new()
    }
}

/// What the rig applies over a sample whose reply is late (`--on-miss`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnMiss {
    /// The torque applied over the sample before (zero at the first sample).
    #[default]
    Hold,
    /// Zero.
    Zero,
}

/// How the rig keeps time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigOptions {
    /// How long after the start of its sample a reply may come and still be
    /// applied (`--deadline`, default 80 % of the sample period).
    pub deadline: Duration,
    /// The fallback (`--on-miss`).
    pub on_miss: OnMiss,
    /// After this many misses in a row the rig applies zero and stops
    /// (`--max-consecutive-misses`, default 20).
    pub max_consecutive_misses: u64,
    /// Spin instead of sleeping until each sample (one core busy).
    pub busy_poll: bool,
}

impl RigOptions {
    /// The defaults for a sample period of `sample_time` seconds.
    pub fn for_sample_time(sample_time: f64) -> Self {
        Self {
            deadline: Duration::from_secs_f64(0.8 * sample_time),
            on_miss: OnMiss::Hold,
            max_consecutive_misses: 20,
            busy_poll: false,
        }
    }
}

/// Why a rig run ended before its end.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// As a lockstep run ends: an invalid configuration, the link failing, the
    /// plant's state not finite.
    #[error(transparent)]
    Run(#[from] RunError),
    /// Too many replies in a row came after their deadline: the rig applied zero
    /// torque and stopped.
    #[error(
        "{misses} replies in a row came after their {deadline:?} deadline (samples {first} to {k}): the rig \
         applied zero torque and stopped at t = {t} s"
    )]
    TooManyMisses {
        /// The misses in a row.
        misses: u64,
        /// The first of them.
        first: u64,
        /// The last sample.
        k: u64,
        /// Its time.
        t: f64,
        /// The deadline.
        deadline: Duration,
    },
}

/// What a rig run gives: the trace and metrics up to where it ended, and why it
/// ended early, if it did.
#[derive(Debug)]
pub struct RigRun {
    /// One row per sample run.
    pub trace: Trace,
    /// The summary, with [`RealtimeStats`].
    pub metrics: Metrics,
    /// Why the run stopped before its end.
    pub stopped: Option<RigError>,
}

/// The counters of a rig run.
#[derive(Debug, Default)]
struct Counters {
    misses: u64,
    consecutive: u64,
    max_consecutive: u64,
    /// Each sample's round trip (a miss counts as its deadline).
    round_trips: Vec<Duration>,
}

impl Counters {
    fn stats(&self) -> RealtimeStats {
        let mut rtt = self.round_trips.clone();
        rtt.sort_unstable();
        let at = |q: f64| {
            rtt.get(((rtt.len() as f64 - 1.0) * q).round() as usize)
                .map_or(0.0, |d| d.as_secs_f64() * 1e6)
        };
        RealtimeStats {
            deadline_misses: self.misses,
            max_consecutive_misses: self.max_consecutive,
            fallback_steps: self.misses,
            rtt_p50_us: at(0.5),
            rtt_p99_us: at(0.99),
            rtt_max_us: at(1.0),
        }
    }
}

/// Runs the experiment as a rig: see the module documentation. Without a miss
/// the trace is the lockstep run's ([`crate::run`]) to the bit.
pub fn run_rig(
    config: &ExperimentConfig,
    link: &mut dyn RigLink,
    options: RigOptions,
) -> Result<RigRun, RigError> {
    let (mut plant, mut sensors) = crate::experiment::start(config).map_err(RunError::from)?;
    let ts = config.controller.sample_time;
    let steps = config.steps();
    let mut rows = Vec::with_capacity(steps.min(1 << 24) as usize);
    let mut counters = Counters::default();
    let mut applied_previous = 0.0;
    let mut stopped = None;
    let started = Instant::now();
    for k in 0..steps {
        let t = sample_instant(k, ts);
        let slot = started + Duration::from_secs_f64(t);
        wait_until(slot, options.busy_poll);
        let state = *plant.state();
        let measurement = sensors.measure(plant.angles());
        let deadline = slot + options.deadline;
        let answer = link
            .send(k, t, measurement, applied_previous)
            .and_then(|()| link.receive_by(k, deadline))
            // The rule, whatever the transport's wait does at the edge: a reply
            // taken after its deadline is not applied.
            .map(|a| a.filter(|_| Instant::now() <= deadline));
        let answer = match answer {
            Ok(a) => a,
            Err(source) => {
                stopped = Some(RunError::Link { k, t, source }.into());
                break;
            }
        };
        let (sample, applied) = match answer {
            Some(sample) => {
                counters.round_trips.push(slot.elapsed());
                counters.consecutive = 0;
                (sample, true)
            }
            None => {
                counters.round_trips.push(options.deadline);
                counters.misses += 1;
                counters.consecutive += 1;
                counters.max_consecutive = counters.max_consecutive.max(counters.consecutive);
                let fallback = match options.on_miss {
                    OnMiss::Hold => applied_previous,
                    OnMiss::Zero => 0.0,
                };
                (
                    Sample::from_array([fallback, f64::NAN, f64::NAN, f64::NAN, f64::NAN]),
                    false,
                )
            }
        };
        let give_up = counters.consecutive >= options.max_consecutive_misses;
        let tau1 = if give_up { 0.0 } else { sample.tau1 };
        let sample = Sample { tau1, ..sample };
        plant.advance_disturbed(tau1, config.pushes_at(t), ts);
        applied_previous = tau1;
        rows.push(TraceRow {
            applied,
            ..TraceRow::new(t, measurement, &state, sample)
        });
        if !plant.state().iter().all(|v| v.is_finite()) {
            stopped = Some(RunError::NonFinitePlant { k }.into());
            break;
        }
        if give_up {
            stopped = Some(RigError::TooManyMisses {
                misses: counters.consecutive,
                first: k + 1 - counters.consecutive,
                k,
                t,
                deadline: options.deadline,
            });
            break;
        }
    }
    let wall_time_s = started.elapsed().as_secs_f64();
    let trace = Trace { rows };
    let mut metrics = Metrics::from_trace(&trace, config.disturbance_onset(), wall_time_s);
    metrics.realtime = Some(counters.stats());
    Ok(RigRun {
        trace,
        metrics,
        stopped,
    })
}

/// Returns at `due`: sleeps until shortly before it, then spins (or spins all
/// the way).
fn wait_until(due: Instant, spin: bool) {
    const SPIN_BELOW: Duration = Duration::from_micros(200);
    loop {
        let now = Instant::now();
        if now >= due {
            return;
        }
        let left = due - now;
        if !spin && left > SPIN_BELOW {
            std::thread::sleep(left - SPIN_BELOW / 2);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::{run, InProcess};
    use adrc::Controller;

    /// The controller in process behind a rig link that answers late where told
    /// to: what the service does with protocol v2 (the sample answered last is
    /// committed with the torque applied).
    struct Delayed {
        controller: Controller,
        pending: Option<adrc::PendingSample>,
        late: fn(u64) -> bool,
        answer: Option<Sample>,
    }

    impl RigLink for Delayed {
        fn send(&mut self, k: u64, _t: f64, m: Measurement, applied: f64) -> Result<(), LinkError> {
            if let Some(p) = self.pending.take() {
                self.controller.commit_with_torque(&p, applied)?;
            }
            assert_eq!(self.controller.sample_index(), k);
            let p = self.controller.prepare(m)?;
            self.answer = (!(self.late)(k)).then_some(p.sample);
            self.pending = Some(p);
            Ok(())
        }

        fn receive_by(&mut self, _k: u64, _deadline: Instant) -> Result<Option<Sample>, LinkError> {
            Ok(self.answer.take())
        }
    }

    fn config(duration: f64) -> ExperimentConfig {
        let mut c = ExperimentConfig::default();
        c.experiment.duration = duration;
        c
    }

    fn delayed(config: &ExperimentConfig, late: fn(u64) -> bool) -> Delayed {
        Delayed {
            controller: config.controller().unwrap(),
            pending: None,
            late,
            answer: None,
        }
    }

    /// The rig's defaults with a deadline no answer of this in-process link can
    /// miss however loaded the machine (its late answers are the ones it withholds).
    fn options() -> RigOptions {
        RigOptions {
            deadline: Duration::from_secs(60),
            ..RigOptions::for_sample_time(1e-3)
        }
    }

    fn bits(trace: &Trace) -> Vec<[u64; crate::trace::TRACE_COLUMN_COUNT]> {
        trace.rows.iter().map(|r| r.values().map(f64::to_bits)).collect()
    }

    #[test]
    fn without_a_miss_the_rig_is_the_lockstep_run_to_the_bit() {
        let c = config(0.3);
        let lockstep = run(&c, &mut InProcess(c.controller().unwrap())).unwrap();
        let rig = run_rig(&c, &mut delayed(&c, |_| false), options()).unwrap();
        assert!(rig.stopped.is_none());
        assert_eq!(bits(&rig.trace), bits(&lockstep.trace));
        let stats = rig.metrics.realtime.unwrap();
        assert_eq!((stats.deadline_misses, stats.fallback_steps), (0, 0));
    }

    #[test]
    fn a_late_reply_is_not_applied_and_the_fallback_is() {
        let c = config(0.2);
        for on_miss in [OnMiss::Hold, OnMiss::Zero] {
            let options = RigOptions { on_miss, ..options() };
            let rig = run_rig(
                &c,
                &mut delayed(&c, |k| k == 0 || k % 10 == 5 || k == 100 || k == 101),
                options,
            )
            .unwrap();
            assert!(rig.stopped.is_none());
            let rows = &rig.trace.rows;
            for (k, r) in rows.iter().enumerate() {
                let late = k == 0 || k % 10 == 5 || k == 100 || k == 101;
                assert_eq!(r.applied, !late, "sample {k}");
                if late {
                    let want = match on_miss {
                        // Before the first sample the rig has applied zero.
                        OnMiss::Hold if k == 0 => 0.0,
                        OnMiss::Hold => rows[k - 1].sample.tau1,
                        OnMiss::Zero => 0.0,
                    };
                    assert_eq!(r.sample.tau1.to_bits(), want.to_bits(), "sample {k}");
                    assert!(r.sample.tracking_error.is_nan());
                }
            }
            let stats = rig.metrics.realtime.unwrap();
            assert_eq!(
                (
                    stats.deadline_misses,
                    stats.fallback_steps,
                    stats.max_consecutive_misses
                ),
                (23, 23, 2)
            );
            assert!(rig.metrics.rms_tracking_error.is_finite());
        }
    }

    #[test]
    fn too_many_misses_in_a_row_stop_the_rig_with_zero_torque() {
        let c = config(1.0);
        let options = RigOptions {
            max_consecutive_misses: 5,
            ..options()
        };
        let rig = run_rig(&c, &mut delayed(&c, |k| k >= 50), options).unwrap();
        let stopped = rig.stopped.expect("stopped");
        assert!(
            matches!(
                stopped,
                RigError::TooManyMisses {
                    misses: 5,
                    first: 50,
                    k: 54,
                    ..
                }
            ),
            "{stopped}"
        );
        assert!(
            stopped.to_string().contains("applied zero torque and stopped"),
            "{stopped}"
        );
        assert_eq!(rig.trace.rows.len(), 55);
        assert_eq!(rig.trace.rows[54].sample.tau1, 0.0);
        assert_eq!(rig.metrics.steps, 55);
    }
}
