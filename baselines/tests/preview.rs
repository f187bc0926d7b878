//! The self-identifying preview tracker: its probe finds the joint-2 viscous
//! coefficient it is not told, and it refuses a schedule that leaves no time to
//! probe.

use baselines::{PreviewError, ProbingPreview};
use lockstep::ExperimentConfig;

/// The suite's configuration (docs/ROBUSTNESS.md) with joint-2 viscous friction `b`.
fn config(b: f64) -> ExperimentConfig {
    let mut c = ExperimentConfig::default();
    c.plant.torque_limit = Some(5.5);
    c.controller.torque_limit = Some(5.5);
    c.plant.friction.coulomb_velocity = 0.01;
    c.plant.friction.viscous[1] = b;
    c
}

fn tracker(c: &ExperimentConfig) -> Result<ProbingPreview, PreviewError> {
    let cc = &c.controller;
    ProbingPreview::new(
        &cc.model,
        c.schedule(),
        cc.sample_time,
        c.experiment.duration,
        cc.torque_limit,
    )
}

/// The probe's estimate, with the position noise of the noise family's level
/// `sigma` (rad) and its seed.
fn estimate(b: f64, sigma: f64, seed: u64) -> (f64, f64) {
    let mut c = config(b);
    c.sensor.noise_std = sigma;
    c.sensor.seed = seed;
    let mut p = tracker(&c).unwrap();
    let mut largest: f64 = 0.0;
    lockstep::run_observed(&c, &mut p, &mut |v| {
        largest = largest.max(v.sample.tracking_error.abs());
        v.t < 2.9
    })
    .unwrap();
    (p.estimate().expect("decided at 2.8 s"), largest)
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
    schedule.segments[0].start = 2.0;
    c.trajectory = Some(schedule);
    assert_eq!(tracker(&c).unwrap_err(), PreviewError::NotAtRest(2.8));
}
