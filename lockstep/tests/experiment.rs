//! The paper's experiment with the in-process controller.

use lockstep::{run, ExperimentConfig, InProcess, Trace};
use plant::PlantConfig;

fn paper_run(config: &ExperimentConfig) -> lockstep::RunOutput {
    let controller = config.controller().unwrap();
    run(config, &mut InProcess(controller)).unwrap()
}

/// Issue 2's stability check: the whole 50 s, the error before the disturbance
/// below 0.1 rad, θ2 within ±60°, nothing non-finite.
#[test]
fn the_experiment_is_stable_for_50_s() {
    let config = ExperimentConfig::default();
    let out = paper_run(&config);
    let m = &out.metrics;
    assert_eq!(m.steps, 50_000);
    assert_eq!(out.trace.rows.len(), 50_000);
    assert!(m.max_abs_tracking_error_before_disturbance < 0.1, "{m:?}");
    let limit = 60f64.to_radians();
    assert!(m.theta2_range[0] > -limit && m.theta2_range[1] < limit, "{m:?}");
    assert!(out
        .trace
        .rows
        .iter()
        .all(|r| r.values().iter().all(|v| v.is_finite())));
    // It tracks: the final error has died out, and the disturbance was rejected.
    let last = out.trace.rows.last().unwrap();
    assert!(last.sample.tracking_error.abs() < 1e-4, "{last:?}");
    // The pulses moved it (so they were applied), but it came back.
    assert!(m.max_abs_tracking_error > m.max_abs_tracking_error_before_disturbance);
    // θ1 moves by about ±π/5 around π/2, as in Fig. 6.
    let half = std::f64::consts::FRAC_PI_2;
    assert!(
        m.theta1_range[0] < half - 0.5 && m.theta1_range[1] > half + 0.5,
        "{m:?}"
    );
}

/// The integration error against a run with ten times as many sub-steps stays
/// below 1e-9 rad over the whole experiment.
#[test]
fn integration_error_against_a_ten_times_finer_run() {
    let coarse = ExperimentConfig::default();
    let fine = ExperimentConfig {
        plant: PlantConfig {
            substeps: coarse.plant.substeps * 10,
            ..coarse.plant
        },
        ..coarse.clone()
    };
    let (a, b) = (paper_run(&coarse), paper_run(&fine));
    let worst = a
        .trace
        .rows
        .iter()
        .zip(&b.trace.rows)
        .map(|(x, y)| {
            (x.measured.theta1 - y.measured.theta1)
                .abs()
                .max((x.measured.theta2 - y.measured.theta2).abs())
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "max angle difference {worst:e} rad");
}

#[test]
fn the_trace_reads_back_to_the_same_bits() {
    let config = ExperimentConfig {
        experiment: lockstep::RunConfig {
            duration: 3.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let out = paper_run(&config);
    let mut csv = Vec::new();
    out.trace.write_csv(&mut csv).unwrap();
    let back = Trace::read_csv(csv.as_slice()).unwrap();
    assert_eq!(back.rows.len(), out.trace.rows.len());
    for (x, y) in back.rows.iter().zip(&out.trace.rows) {
        for (u, v) in x.values().iter().zip(y.values()) {
            assert_eq!(u.to_bits(), v.to_bits());
        }
    }
}

#[test]
fn runs_are_deterministic() {
    let config = ExperimentConfig {
        experiment: lockstep::RunConfig {
            duration: 5.0,
            ..Default::default()
        },
        ..Default::default()
    };
    assert_eq!(paper_run(&config).trace, paper_run(&config).trace);
}

#[test]
fn an_invalid_configuration_is_refused_before_running() {
    let mut config = ExperimentConfig::default();
    config.experiment.duration = -1.0;
    let err = run(
        &config,
        &mut InProcess(ExperimentConfig::default().controller().unwrap()),
    )
    .unwrap_err();
    assert!(err.to_string().contains("experiment.duration"), "{err}");
}
