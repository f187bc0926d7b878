//! Shared helpers of the cross-crate tests.

use adrc::{sample_instant, Controller, Measurement};
use lockstep::{ExperimentConfig, TraceRow};
use plant::{disturbance, Plant};

/// The documented lockstep loop, written out from the public APIs alone: at each
/// t_k the plant's angles go to the controller, its τ_k is held over [t_k, t_k+1).
pub fn lockstep_by_hand(config: &ExperimentConfig) -> Vec<TraceRow> {
    let mut controller = Controller::new(&config.controller, config.schedule()).expect("valid config");
    let mut plant = Plant::new(config.plant).expect("valid plant");
    let ts = config.controller.sample_time;
    let mut rows = Vec::new();
    for k in 0..config.steps() {
        let t = sample_instant(k, ts);
        let [theta1, theta2] = plant.angles();
        let s = controller.step(Measurement { theta1, theta2 }).expect("finite");
        rows.push(TraceRow::new(t, Measurement { theta1, theta2 }, plant.state(), s));
        plant.advance(
            s.tau1,
            disturbance::torque_at(&config.experiment.disturbances, t),
            ts,
        );
    }
    rows
}
