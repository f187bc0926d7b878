//! The LQR baseline: a stable design, and the nominal run tracks the paper's
//! schedule.

use baselines::{Lqr, LqrTuning};
use lockstep::ExperimentConfig;

#[test]
fn the_linear_design_is_stable() {
    let config = ExperimentConfig::default();
    let lqr = Lqr::new(
        &config.controller.model,
        config.schedule(),
        1e-3,
        None,
        &LqrTuning::default(),
    )
    .unwrap();
    let (regulator, estimator) = lqr.closed_loop();
    for m in [regulator, estimator] {
        let radius = m
            .complex_eigenvalues()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        assert!(radius < 1.0, "{radius}");
    }
}

#[test]
fn every_controller_runs_the_nominal_experiment() {
    for name in baselines::CONTROLLERS {
        let mut config = ExperimentConfig::default();
        config.experiment.duration = 8.0;
        config.controller.torque_limit = Some(5.5);
        config.plant.torque_limit = Some(5.5);
        baselines::configure(name, &mut config).unwrap();
        let mut link = baselines::link(name, &config).unwrap();
        let out = lockstep::run(&config, link.as_mut()).unwrap();
        assert!(
            out.metrics.max_abs_tracking_error < 0.15,
            "{name}: {:?}",
            out.metrics
        );
    }
    assert!(baselines::link("pid", &ExperimentConfig::default()).is_err());
}
