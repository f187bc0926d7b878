//! Shared by the controller tests: the closed loop on the tangent linearisation.

use std::f64::consts::FRAC_PI_2;

use adrc::{Controller, Measurement};
use nalgebra::Vector4;

/// Runs `controller` for `samples` samples against the linearisation (4) of its own
/// model (the plant the design is exact for), integrated by RK4 at 0.1 ms with the
/// torque held over each sample. Returns the tracking error of every sample.
pub fn linear_closed_loop(controller: &mut Controller, samples: usize) -> Vec<f64> {
    let (a, b) = (controller.linearization().a, controller.linearization().b);
    let f = |x: &Vector4<f64>, u: f64| a * x + b * u;
    let mut x = Vector4::zeros();
    let sub = 10;
    let dt = controller.config().sample_time / sub as f64;
    let mut errors = Vec::with_capacity(samples);
    for _ in 0..samples {
        let s = controller
            .step(Measurement {
                theta1: FRAC_PI_2 + x[0],
                theta2: x[2],
            })
            .unwrap();
        errors.push(s.tracking_error);
        for _ in 0..sub {
            let k1 = f(&x, s.tau1);
            let k2 = f(&(x + k1 * (dt / 2.0)), s.tau1);
            let k3 = f(&(x + k2 * (dt / 2.0)), s.tau1);
            let k4 = f(&(x + k3 * dt), s.tau1);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        }
    }
    errors
}
