//! The preview's probe of the flat output (`adrc::preview::Probe`) tracked on a
//! guess of joint 2 (docs/FRICTION.md, "Which side to guess"), shared by the
//! examples that run it: `probe_regimes` and `plan_recovery`.
//!
//! - guessing a free joint (`c_guess` = 0): the preview variant's own probe tracker,
//!   the frictionless inversion of the probe with `PreviewTuning::heavy`;
//! - guessing a stuck joint (`c_guess` > 0): the plan through stick and slip of the
//!   probe for the Coulomb friction `c_guess`, tracked along it with
//!   `PreviewTuning::stuck`;
//! - with `slide` > 0, guessing stuck first and handing over to the free guess's law
//!   once the estimated δθ̇2 (the deviation of θ̇2 from the stuck plan's) exceeds
//!   `slide` rad/s: the first sample past it is the free law's.

// Each example uses part of this module.
#![allow(dead_code)]

use adrc::model::Friction;
use adrc::preview::{stable_inversion, Planner, PreviewLqr, PreviewTuning, Probe, TrackerSpec, Tracking};
use adrc::{Measurement, PhysicalParams, Sample};

/// The probe tracked on a guess of joint 2, sample by sample (module docs).
#[derive(Clone)]
pub struct GuessedProbe {
    /// The free guess's law, which the stuck guess hands over to.
    free: PreviewLqr,
    /// The law tracking now, its estimate and its next sample.
    pub tracking: Tracking,
    /// The δθ̇2 beyond which the stuck guess hands over (rad/s; 0: never).
    slide: f64,
    /// The sample at which the stuck guess handed over, if it did.
    pub handed: Option<u64>,
}

impl GuessedProbe {
    /// The probe of `params` from the upright rest, over its decision plus 0.5 s
    /// (past the takeover), guessing `c_guess` (module docs), with Coulomb smoothing rate
    /// `coulomb_velocity`, sample time `ts` and torque limit `limit`.
    pub fn new(
        params: &PhysicalParams,
        c_guess: f64,
        slide: f64,
        coulomb_velocity: f64,
        ts: f64,
        limit: f64,
    ) -> Self {
        let probe = Probe::default();
        let schedule = probe.schedule(0.0);
        let horizon = probe.decision + 0.5;
        let smooth = Friction {
            coulomb_velocity,
            ..Friction::default()
        };
        let inversion =
            stable_inversion(params, smooth, &schedule, ts, horizon).expect("the probe's inversion");
        let free = PreviewLqr::new(&TrackerSpec {
            model: params,
            friction: Friction::default(),
            schedule: &schedule,
            sample_time: ts,
            horizon,
            torque_limit: Some(limit),
            tuning: &PreviewTuning::heavy(),
        })
        .expect("the probe's tracker");
        let tracker = if c_guess > 0.0 {
            let guessed = Friction {
                coulomb: [0.0, c_guess],
                ..smooth
            };
            let c_f1 = adrc::Linearization::new(params)
                .expect("the linearisation")
                .flat_theta1_coefficient();
            let told = adrc::model::Pendubot::new(params, guessed);
            let plan = Planner::new(&told, c_f1, ts, Some(limit))
                .plan(&inversion)
                .expect("a plan of the probe");
            let spec = TrackerSpec {
                model: params,
                friction: guessed,
                schedule: &schedule,
                sample_time: ts,
                horizon,
                torque_limit: Some(limit),
                tuning: &PreviewTuning::stuck(),
            };
            PreviewLqr::along(&spec, plan).expect("the tracker along the plan")
        } else {
            free.clone()
        };
        Self {
            free,
            tracking: Tracking::new(tracker),
            slide,
            handed: None,
        }
    }

    /// The tracked law's reference state at the next sample.
    fn reference_state(&self) -> adrc::model::State {
        let r = self.tracking.tracker.reference();
        r.states[r.index(self.tracking.sample)]
    }

    /// The reference's rates [θ̇1, θ̇2] at the next sample, as the preview feeds its
    /// viscous estimator.
    pub fn reference_rates(&self) -> [f64; 2] {
        let x = self.reference_state();
        [x[2], x[3]]
    }

    /// The next sample from the measured angles, handing over first if due.
    pub fn step(&mut self, m: Measurement) -> Sample {
        let k = self.tracking.sample;
        if self.slide > 0.0 && self.handed.is_none() && self.tracking.estimate[3].abs() > self.slide {
            let estimate = self
                .free
                .translate(k, &self.tracking.estimate, &self.tracking.tracker);
            self.tracking = Tracking {
                tracker: self.free.clone(),
                estimate,
                sample: k,
            };
            self.handed = Some(k);
        }
        self.tracking.step(m).expect("a sample")
    }

    /// The estimate of the next sample, absolute: [θ1, θ2, θ̇1, θ̇2, d1].
    pub fn absolute_estimate(&self) -> [f64; 5] {
        let x = self.reference_state();
        let e = self.tracking.estimate;
        [x[0] + e[0], x[1] + e[1], x[2] + e[2], x[3] + e[3], e[4]]
    }
}
