//! Classical fourth-order Runge–Kutta with fixed sub-steps inside each sample,
//! the input held over the sample (zero-order hold).

use crate::model::{Pendubot, State};

/// Advances `x` by `h` seconds in `substeps` RK4 steps with the torques held.
#[inline]
pub fn rk4(model: &Pendubot, x: &mut State, tau1: f64, tau2: f64, h: f64, substeps: u32) {
    let dt = h / f64::from(substeps);
    for _ in 0..substeps {
        let k1 = model.derivative(x, tau1, tau2);
        let k2 = model.derivative(&axpy(x, 0.5 * dt, &k1), tau1, tau2);
        let k3 = model.derivative(&axpy(x, 0.5 * dt, &k2), tau1, tau2);
        let k4 = model.derivative(&axpy(x, dt, &k3), tau1, tau2);
        for i in 0..4 {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

#[inline]
fn axpy(x: &State, a: f64, d: &State) -> State {
    [x[0] + a * d[0], x[1] + a * d[1], x[2] + a * d[2], x[3] + a * d[3]]
}
