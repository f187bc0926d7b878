//! The plant and the controller driven through their public APIs only.

use integration_tests::lockstep_by_hand;
use lockstep::{run, ExperimentConfig, InProcess};

/// A loop written from the documented semantics gives `lockstep::run`'s trace to the
/// bit, and the closed loop meets issue 2's stability checks.
#[test]
fn hand_written_lockstep_equals_the_experiment_runner() {
    let config = ExperimentConfig::default();
    let by_hand = lockstep_by_hand(&config);
    let runner = run(&config, &mut InProcess(config.controller().unwrap())).unwrap();
    assert_eq!(by_hand.len(), runner.trace.rows.len());
    for (a, b) in by_hand.iter().zip(&runner.trace.rows) {
        for (x, y) in a.values().iter().zip(b.values()) {
            assert_eq!(x.to_bits(), y.to_bits(), "at t = {}", a.t);
        }
    }
    let before: f64 = by_hand
        .iter()
        .filter(|r| r.t < 22.0)
        .map(|r| r.sample.tracking_error.abs())
        .fold(0.0, f64::max);
    assert!(before < 0.1, "max |e| before the disturbance {before}");
    let theta2_max = by_hand
        .iter()
        .map(|r| r.measured.theta2.abs())
        .fold(0.0, f64::max);
    assert!(theta2_max < 60f64.to_radians());
}

/// The controller with a sensor model in the loop (encoder of the rig and noise)
/// still tracks: the experiment's options are wired, and the design is robust to them.
#[test]
fn the_rig_sensors_do_not_break_tracking() {
    let mut config = ExperimentConfig::default();
    config.sensor.counts_per_revolution = 2500;
    config.sensor.noise_std = 1e-4;
    config.experiment.duration = 21.0;
    let out = run(&config, &mut InProcess(config.controller().unwrap())).unwrap();
    assert!(out.metrics.max_abs_tracking_error < 0.15, "{:?}", out.metrics);
    let exact = run(
        &ExperimentConfig {
            sensor: Default::default(),
            ..config.clone()
        },
        &mut InProcess(config.controller().unwrap()),
    )
    .unwrap();
    assert_ne!(
        out.trace, exact.trace,
        "the sensor model changes what the controller sees"
    );
}
