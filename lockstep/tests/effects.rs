//! The plant effects of the robustness suite, through the lockstep loop: sensor
//! delay, torque noise, torque response, rotor inertia and β scaling, Gaussian
//! pulses on either joint. Each is off by default.

use lockstep::{run, run_observed, ExperimentConfig, InProcess};
use plant::disturbance::GaussianPulse;

fn short() -> ExperimentConfig {
    let mut c = ExperimentConfig::default();
    c.experiment.duration = 6.0;
    c
}

fn record(config: &ExperimentConfig) -> Vec<([f64; 4], [f64; 2], f64, f64)> {
    let mut rows = Vec::new();
    let mut link = InProcess(config.controller().unwrap());
    run_observed(config, &mut link, &mut |v| {
        rows.push((*v.state, v.measurement.to_array(), v.sample.tau1, v.applied_tau1));
        true
    })
    .unwrap();
    rows
}

#[test]
fn run_observed_sees_what_run_traces() {
    let c = short();
    let traced = run(&c, &mut InProcess(c.controller().unwrap())).unwrap();
    let seen = record(&c);
    assert_eq!(traced.trace.rows.len(), seen.len());
    for (row, (state, measured, tau, applied)) in traced.trace.rows.iter().zip(&seen) {
        assert_eq!(row.omega1.to_bits(), state[2].to_bits());
        assert_eq!(row.measured.to_array(), *measured);
        assert_eq!(row.sample.tau1.to_bits(), tau.to_bits());
        assert_eq!(
            tau.to_bits(),
            applied.to_bits(),
            "no limit, no noise: applied = commanded"
        );
    }
}

#[test]
fn the_observer_can_stop_a_run_early() {
    let c = short();
    let mut link = InProcess(c.controller().unwrap());
    let n = run_observed(&c, &mut link, &mut |v| v.k < 9).unwrap();
    assert_eq!(n, 10);
}

#[test]
fn sensor_delay_reads_the_angles_of_earlier_samples() {
    let mut c = short();
    c.sensor.delay_samples = 7;
    let rows = record(&c);
    for k in 0..rows.len() {
        let expected = if k < 7 {
            [std::f64::consts::FRAC_PI_2, 0.0]
        } else {
            [rows[k - 7].0[0], rows[k - 7].0[1]]
        };
        assert_eq!(rows[k].1, expected, "sample {k}");
    }
}

#[test]
fn torque_response_filters_the_command_and_the_limit_comes_after() {
    let mut c = short();
    c.plant.torque_response = 0.5;
    c.plant.torque_limit = Some(0.7);
    let rows = record(&c);
    let mut last = 0.0;
    for (_, _, tau, applied) in &rows {
        let filtered = last + 0.5 * (tau - last);
        assert_eq!(*applied, filtered.clamp(-0.7, 0.7));
        last = filtered;
    }
    assert!(rows.iter().any(|r| r.3.abs() == 0.7), "the limit is reached");
}

#[test]
fn torque_noise_is_seeded() {
    let mut c = short();
    c.plant.torque_noise_std = 0.2;
    c.plant.torque_noise_seed = 3;
    let a = record(&c);
    assert_eq!(a, record(&c));
    let spread: f64 = a.iter().map(|r| (r.3 - r.2).powi(2)).sum::<f64>() / a.len() as f64;
    assert!((spread.sqrt() - 0.2).abs() < 0.01, "{}", spread.sqrt());
    c.plant.torque_noise_seed = 4;
    assert_ne!(a, record(&c));
}

#[test]
fn model_mismatch_and_pulses_change_the_run_and_defaults_do_not() {
    let base = record(&short());
    let mut c = short();
    c.plant.beta_scale = [1.0; 5];
    c.plant.rotor_inertia = 0.0;
    assert_eq!(base, record(&c), "the defaults are the nominal plant, to the bit");
    for change in [
        |c: &mut ExperimentConfig| c.plant.beta_scale[2] = 1.1,
        |c: &mut ExperimentConfig| c.plant.rotor_inertia = 1e-3,
        |c: &mut ExperimentConfig| {
            c.experiment.gaussian_pulses = vec![GaussianPulse {
                joint: 1,
                center: 1.0,
                sigma: 0.05,
                amplitude: 0.3,
            }]
        },
        |c: &mut ExperimentConfig| {
            c.experiment.gaussian_pulses = vec![GaussianPulse {
                joint: 2,
                center: 1.0,
                sigma: 0.05,
                amplitude: 0.1,
            }]
        },
    ] {
        let mut c = short();
        change(&mut c);
        assert_ne!(base, record(&c));
    }
}

#[test]
fn bad_effects_are_named_errors() {
    let mut c = short();
    c.experiment.gaussian_pulses = vec![GaussianPulse {
        joint: 3,
        center: 1.0,
        sigma: 0.05,
        amplitude: 0.1,
    }];
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("experiment.gaussian_pulses[0].joint"), "{e}");
    let mut c = short();
    c.plant.torque_response = 0.0;
    assert!(c
        .validate()
        .unwrap_err()
        .to_string()
        .contains("plant.torque_response"));
    let mut c = short();
    c.plant.beta_scale[4] = -1.0;
    assert!(c
        .validate()
        .unwrap_err()
        .to_string()
        .contains("plant.beta_scale[4]"));
    let mut c = short();
    c.sensor.delay_samples = 200_000;
    assert!(c
        .validate()
        .unwrap_err()
        .to_string()
        .contains("sensor.delay_samples"));
}

#[test]
fn random_profiles_are_seeded_and_in_range() {
    use plant::disturbance::{random_profile, ProfileRanges};
    let ranges = ProfileRanges {
        per_joint: 2,
        window: [1.0, 49.0],
        min_distance: 1.0,
        sigma: [0.05, 0.1],
        amplitude: [[0.18, 0.46], [0.05, 0.12]],
    };
    let a = random_profile(7, &ranges);
    assert_eq!(a, random_profile(7, &ranges));
    assert_ne!(a, random_profile(8, &ranges));
    assert_eq!(a.len(), 4);
    for p in &a {
        let amp = ranges.amplitude[usize::from(p.joint == 2)];
        assert!((amp[0]..amp[1]).contains(&p.amplitude.abs()));
        assert!((0.05..0.1).contains(&p.sigma) && (1.0..49.0).contains(&p.center));
    }
    for j in [1, 2] {
        let c: Vec<f64> = a.iter().filter(|p| p.joint == j).map(|p| p.center).collect();
        assert!((c[0] - c[1]).abs() >= 1.0);
    }
}
