//! The controller as a linear time-invariant system, for analysis.
//!
//! Without its torque limit and with the reference at rest (f* = f̈* = 0), the
//! controller is linear in the incremental angles u = [θ_δ1, θ_δ2]: the observers
//! (28) driven by e_f0 and e_f2 of (21), (26), and the control law (38). Its
//! continuous-time realisation
//!
//! ```text
//! ẋ_c = A_c x_c + B_c u,    τ_δ1 = C_c x_c + D_c u,    x_c = [ê_f0, ê_f1, ê_f2, ê_f3, ẑ_1, …, ẑ_m]
//! ```
//!
//! closed around any linear plant model (a tangent linearisation with friction, a
//! Pendubot whose joint 2 is locked) gives the eigenvalues of that closed loop.
//! The sampled controller is the explicit-Euler (or zero-order-hold) image of
//! this one at 1 ms, so these eigenvalues are the ones the experiment sees as long
//! as they are well below the sampling rate.

use nalgebra::DMatrix;

use crate::controller::Controller;

/// ẋ_c = A_c x_c + B_c u, τ_δ1 = C_c x_c + D_c u, u = [θ_δ1, θ_δ2].
#[derive(Debug, Clone, PartialEq)]
pub struct LinearRealisation {
    /// A_c, n_c × n_c.
    pub a: DMatrix<f64>,
    /// B_c, n_c × 2.
    pub b: DMatrix<f64>,
    /// C_c, 1 × n_c.
    pub c: DMatrix<f64>,
    /// D_c, 1 × 2.
    pub d: DMatrix<f64>,
}

impl Controller {
    /// The controller's continuous-time linear realisation (28), (38), from the
    /// angles to τ_δ1, with the reference at rest and no torque limit.
    pub fn linear_realisation(&self) -> LinearRealisation {
        let lin = self.linearization();
        let gamma = lin.gamma;
        let [k0, k1, k2, k3] = self.gains().kappa;
        // (6), (21): e_f0 = c_f1 θ_δ1 + θ_δ2; (12), (26): e_f2 = (gβ5/β2)(θ_δ1 + θ_δ2).
        let e_f0 = [lin.flat_theta1_coefficient(), 1.0];
        let e_f2 = [lin.flat_ddot_coefficient(); 2];
        let (la, lb) = self.luenberger().continuous();
        let (ea, eb) = self.eso().continuous();
        let (nl, ne) = (la.nrows(), ea.nrows());
        let n = nl + ne;

        // (38): τ_δ1 = −Γ [κ3 ê_f3 + κ2 e_f2 + κ1 ê_f1 + κ0 e_f0 + ẑ_1].
        let mut c = DMatrix::zeros(1, n);
        c[(0, 1)] = -gamma * k1;
        c[(0, nl + 1)] = -gamma * k3;
        c[(0, nl + 2)] = -gamma;
        let mut d = DMatrix::zeros(1, 2);
        for j in 0..2 {
            d[(0, j)] = -gamma * (k2 * e_f2[j] + k0 * e_f0[j]);
        }

        let mut a = DMatrix::zeros(n, n);
        let mut b = DMatrix::zeros(n, 2);
        // The Luenberger observer, driven by [e_f0, e_f2].
        a.view_mut((0, 0), (nl, nl)).copy_from(&la);
        for i in 0..nl {
            for j in 0..2 {
                b[(i, j)] = lb[(i, 0)] * e_f0[j] + lb[(i, 1)] * e_f2[j];
            }
        }
        // The ESO, driven by [e_f2, τ] with τ = C_c x_c + D_c u.
        a.view_mut((nl, nl), (ne, ne)).copy_from(&ea);
        for i in 0..ne {
            let r = nl + i;
            for col in 0..n {
                a[(r, col)] += eb[(i, 1)] * c[(0, col)];
            }
            for j in 0..2 {
                b[(r, j)] = eb[(i, 0)] * e_f2[j] + eb[(i, 1)] * d[(0, j)];
            }
        }
        LinearRealisation { a, b, c, d }
    }
}

impl LinearRealisation {
    /// The closed loop of this controller and the linear plant ẋ_p = A_p x_p +
    /// b_p τ_δ1, u = C_p x_p (C_p: 2 × n_p, the rows that give θ_δ1 and θ_δ2):
    /// the matrix of ẋ = [ẋ_p; ẋ_c].
    pub fn close(&self, a_p: &DMatrix<f64>, b_p: &DMatrix<f64>, c_p: &DMatrix<f64>) -> DMatrix<f64> {
        let (np, nc) = (a_p.nrows(), self.a.nrows());
        let mut m = DMatrix::zeros(np + nc, np + nc);
        m.view_mut((0, 0), (np, np))
            .copy_from(&(a_p + b_p * &self.d * c_p));
        m.view_mut((0, np), (np, nc)).copy_from(&(b_p * &self.c));
        m.view_mut((np, 0), (nc, np)).copy_from(&(&self.b * c_p));
        m.view_mut((np, np), (nc, nc)).copy_from(&self.a);
        m
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::DMatrix;

    use crate::stability::{eigenvalues, spectral_abscissa};
    use crate::{Controller, ControllerConfig, Schedule};

    fn paper() -> Controller {
        let config = ControllerConfig::default();
        Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap()
    }

    /// The closed loop with the controller's own tangent linearisation (4).
    fn nominal_loop(c: &Controller) -> DMatrix<f64> {
        let lin = c.linearization();
        let a = DMatrix::from_iterator(4, 4, lin.a.iter().copied());
        let b = DMatrix::from_iterator(4, 1, lin.b.iter().copied());
        // x_δ = [θ_δ1, θ̇_δ1, θ_δ2, θ̇_δ2].
        let out = DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        c.linear_realisation().close(&a, &b, &out)
    }

    #[test]
    fn the_realisation_is_the_sampled_controller_linearised() {
        // One Euler step of the realisation from rest with the angles u gives the
        // controller's τ and its observers' first step.
        let mut c = paper();
        let r = c.linear_realisation();
        let u = DMatrix::from_column_slice(2, 1, &[2e-3, -1e-3]);
        let sample = c
            .step(crate::Measurement {
                theta1: std::f64::consts::FRAC_PI_2 + 2e-3,
                theta2: -1e-3,
            })
            .unwrap();
        // The schedule rests at 0 until 3.5 s: the reference is zero at sample 0.
        let tau = (&r.d * &u)[0];
        assert!(
            (sample.tau1 - tau).abs() < 1e-12 * tau.abs().max(1.0),
            "{} vs {tau}",
            sample.tau1
        );
        let h = c.config().sample_time;
        let x1 = (&r.b * &u) * h;
        let state = c.state();
        let stepped: Vec<f64> = state.luenberger.iter().chain(&state.eso[..8]).copied().collect();
        for (i, (a, b)) in stepped.iter().zip(x1.iter()).enumerate() {
            assert!(
                (a - b).abs() <= 1e-12 * b.abs().max(1e-12),
                "state {i}: {a} vs {b}"
            );
        }
    }

    #[test]
    fn the_nominal_loop_is_stable_and_keeps_the_luenberger_poles() {
        let c = paper();
        let m = nominal_loop(&c);
        assert_eq!(m.nrows(), 4 + 2 + 8);
        // Without model error the Luenberger observer's error is decoupled: its
        // poles (30), −ω_o(ζ_o ± √(ζ_o² − 1)), are poles of the loop. (The loop
        // matrix is stiff, entries from 1e-3 to 1e5, and the Schur form is not
        // balanced: its eigenvalues agree to about 1e-4 relative.)
        let ev = eigenvalues(&m).unwrap();
        for pole in [-20.0 * (2.0 - 3f64.sqrt()), -20.0 * (2.0 + 3f64.sqrt())] {
            let near =
                |z: &nalgebra::Complex<f64>| (z.re - pole).abs() < 1e-3 * pole.abs() && z.im.abs() < 1e-6;
            assert!(ev.iter().any(near), "{pole} not in {ev:?}");
        }
        // The slowest mode is the ESO's slowest pole.
        let slowest = crate::CraPolynomial::new(8, 10.0, 4.0, 4.4).unwrap();
        let eso = DMatrix::from_fn(8, 8, |i, j| {
            let g = slowest.monic_gains();
            if i == 0 {
                -g[7 - j]
            } else if i == j + 1 {
                1.0
            } else {
                0.0
            }
        });
        let eso_slowest = eigenvalues(&eso)
            .unwrap()
            .iter()
            .map(|z| z.re)
            .fold(f64::NEG_INFINITY, f64::max);
        assert!((spectral_abscissa(&m).unwrap() / eso_slowest - 1.0).abs() < 1e-4);
        assert!(eso_slowest < 0.0);
    }
}
