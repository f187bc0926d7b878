//! The preview variant of the controller: its probe finds the joint-2 viscous
//! coefficient it is not told, it refuses a schedule that leaves no time to probe,
//! and the tracker it builds for its estimate is ready at the takeover.

use adrc::{ControllerError, Variant};
use lockstep::{ExperimentConfig, InProcess};

/// The suite's configuration (docs/ROBUSTNESS.md) with joint-2 viscous friction
/// `b`, the controller the preview variant.
fn config(b: f64) -> ExperimentConfig {
    let mut c = ExperimentConfig::default();
    c.plant.torque_limit = Some(5.5);
    c.controller.torque_limit = Some(5.5);
    c.controller.variant = Variant::Preview;
    c.plant.friction.coulomb_velocity = 0.01;
    c.plant.friction.viscous[1] = b;
    c
}

/// The probe's estimate, with the position noise of the noise family's level
/// `sigma` (rad) and its seed, and the largest tracking error until 3.3 s.
fn estimate(b: f64, sigma: f64, seed: u64) -> (f64, f64) {
    let mut c = config(b);
    c.sensor.noise_std = sigma;
    c.sensor.seed = seed;
    let mut link = InProcess(c.controller().unwrap());
    let mut largest: f64 = 0.0;
    lockstep::run_observed(&c, &mut link, &mut |v| {
        largest = largest.max(v.sample.tracking_error.abs());
        v.t < 3.3
    })
    .unwrap();
    let state = link.0.state();
    assert!(state.sample > link.0.preview().unwrap().takeover_sample());
    (state.preview.viscous.expect("decided at 2.8 s"), largest)
}

#[test]
fn the_probe_finds_the_viscous_coefficient() {
    for b in [0.0, 0.006, 0.012, 0.024] {
        let (found, probe_error) = estimate(b, 0.0, 1);
        assert!((found - b).abs() < 0.002, "b = {b}: found {found}");
        // The probe's excursion is tracking error against the schedule, and
        // stays below the suite's 0.15 rad.
        assert!((0.02..0.15).contains(&probe_error), "b = {b}: {probe_error}");
    }
}

/// At the noise family's σ = 2.75 mrad (the largest level the paper's ADRC passes)
/// the estimate is off by less than 0.005 N·m·s/rad for each of ten seeds (without
/// noise, by less than 0.002).
#[test]
fn position_noise_does_not_mislead_the_probe() {
    for seed in 1..=10 {
        for b in [0.0, 0.012] {
            let (found, _) = estimate(b, 2.75e-3, seed);
            assert!((found - b).abs() < 0.005, "b = {b}, seed {seed}: found {found}");
        }
    }
}

#[test]
fn a_schedule_that_leaves_no_time_to_probe_is_refused() {
    let mut c = config(0.0);
    let mut schedule = c.schedule();
    schedule.segments[0].start = 3.0;
    c.trajectory = Some(schedule);
    let Err(ControllerError::Config(e)) = c.controller() else {
        panic!("a first move at 3 s was accepted");
    };
    assert_eq!(e.key, "trajectory.segments[0].start");
    assert_eq!(e.value, 3.0);
    assert!(e.message.contains("3.2 s"), "{e}");
}

/// Records, beside the controller it drives, the sample at which the tracker for
/// b̂ is first built.
struct Watch {
    link: InProcess,
    ready_at: Option<u64>,
}

impl lockstep::ControllerLink for Watch {
    fn exchange(
        &mut self,
        k: u64,
        t: f64,
        m: adrc::Measurement,
    ) -> Result<adrc::Sample, lockstep::LinkError> {
        let sample = self.link.exchange(k, t, m)?;
        let state = self.link.0.state();
        if let (None, Some(b)) = (self.ready_at, state.preview.viscous) {
            if self.link.0.preview().unwrap().is_built(b) {
                self.ready_at = Some(state.sample);
            }
        }
        Ok(sample)
    }
}

/// The tracker for b̂ is built in pieces between the decision and the takeover,
/// and is finished well before the takeover needs it: no sample builds it whole.
#[test]
fn the_tracker_for_the_estimate_is_ready_before_the_takeover() {
    let c = config(0.012);
    let mut watch = Watch {
        link: InProcess(c.controller().unwrap()),
        ready_at: None,
    };
    let (decision, takeover) = {
        let p = watch.link.0.preview().unwrap();
        (p.decision_sample(), p.takeover_sample())
    };
    assert_eq!((decision, takeover), (2800, 3200));
    lockstep::run_observed(&c, &mut watch, &mut |v| v.t < 3.3).unwrap();
    let ready_at = watch.ready_at.expect("built before 3.3 s");
    assert!(
        ready_at > decision + 50 && ready_at + 50 < takeover,
        "built at sample {ready_at}"
    );
}
