//! Sensors and disturbances.

use plant::disturbance::{paper_pulses, torque_at};
use plant::sensor::{SensorConfig, Sensors};

#[test]
fn default_sensors_are_exact() {
    let mut s = Sensors::new(SensorConfig::default(), [1.0, 0.0]);
    let m = s.measure([1.234, -0.5]);
    assert_eq!((m.theta1, m.theta2), (1.234, -0.5));
}

#[test]
fn encoder_quantises_from_its_zero() {
    let zero = [std::f64::consts::FRAC_PI_2, 0.0];
    let mut s = Sensors::new(
        SensorConfig {
            counts_per_revolution: 2500,
            ..SensorConfig::default()
        },
        zero,
    );
    let q = std::f64::consts::TAU / 2500.0;
    let m = s.measure([zero[0] + 3.4 * q, -7.6 * q]);
    assert!((m.theta1 - (zero[0] + 3.0 * q)).abs() < 1e-15);
    assert!((m.theta2 - (-8.0 * q)).abs() < 1e-15);
    let m = s.measure(zero);
    assert_eq!((m.theta1, m.theta2), (zero[0], 0.0));
}

#[test]
fn noise_is_seeded_and_has_the_given_spread() {
    let config = SensorConfig {
        noise_std: 1e-3,
        seed: 42,
        ..SensorConfig::default()
    };
    let draw = |config: SensorConfig| {
        let mut s = Sensors::new(config, [0.0, 0.0]);
        (0..20_000)
            .map(|_| s.measure([0.0, 0.0]).theta1)
            .collect::<Vec<_>>()
    };
    let a = draw(config);
    assert_eq!(a, draw(config), "same seed, same noise");
    assert_ne!(a, draw(SensorConfig { seed: 43, ..config }));
    let mean = a.iter().sum::<f64>() / a.len() as f64;
    let std = (a.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
    assert!(mean.abs() < 5e-5, "mean {mean}");
    assert!((std - 1e-3).abs() < 5e-5, "std {std}");
}

#[test]
fn paper_pulses_on_link_2() {
    let p = paper_pulses();
    assert_eq!(torque_at(&p, 21.999), 0.0);
    assert_eq!(torque_at(&p, 22.0), 0.05);
    assert_eq!(torque_at(&p, 22.199), 0.05);
    assert_eq!(torque_at(&p, 22.2), 0.0);
    assert_eq!(torque_at(&p, 30.1), -0.05);
    assert_eq!(torque_at(&p, 30.2), 0.0);
}
