//! `lqr`: flatness feed-forward of the reference plus LQR state feedback around the
//! upright position, with a steady-state Kalman filter (a Luenberger observer whose
//! gain is the dual Riccati solution) as the velocity estimator. Positions only.
//!
//! # Equations
//!
//! The tangent linearisation (4) about θ1 = π/2, θ2 = 0 is ẋ_δ = A x_δ + b τ_δ1 with
//! x_δ = [θ_δ1, θ̇_δ1, θ_δ2, θ̇_δ2]ᵀ, and the flat output f_δ = c_f x_δ (5)–(6)
//! (`adrc::Linearization`). By the differential parametrisation (15)–(19), the
//! reference f*(t) and its derivatives give the reference state and input
//!
//! x*_δ = O_K⁻¹ [f*, ḟ*, f̈*, f*⁽³⁾]ᵀ  (O_K = [c_f; c_f A; c_f A²; c_f A³], (9)),
//! τ*_δ1 = Γ (f*⁽⁴⁾ − c_f A⁴ x*_δ)   ((14): f_δ⁽⁴⁾ = c_f A⁴ x_δ + τ_δ1/Γ).
//!
//! The sampled plant is the exact zero-order-hold discretisation of (4) at T_s:
//! x_{k+1} = Φ x_k + Ψ τ_k, Φ = e^{A T_s}, Ψ = ∫₀^{T_s} e^{As} ds b.
//!
//! - Feedback: τ_k = sat(τ*_k − K (x̄_k − x*_k)), K the discrete LQR gain of (Φ, Ψ)
//!   for Σ x_kᵀ Q x_k + R τ_k² ([`adrc::riccati`]); sat is the controller's own
//!   limit, ±5.5 N·m in the suite.
//! - Velocity estimator (current-estimate Kalman form): with y_k = [θ_δ1, θ_δ2]ᵀ the
//!   measured angles, C = (rows (1, 0, 0, 0) and (0, 0, 1, 0)),
//!   x̄_k = x̂_k + M (y_k − C x̂_k), x̂_{k+1} = Φ x̄_k + Ψ τ_k,
//!   M = P Cᵀ (C P Cᵀ + R_o)⁻¹ with P the DARE solution of (Φᵀ, Cᵀ, Q_o, R_o). The
//!   observer is fed τ_k as the controller commanded it (after its limit), never the
//!   torque the plant applied.
//!
//! # Tuning, and how it was chosen
//!
//! Q = diag(q_θ, q_ω, q_θ, q_ω) and R on x_δ in rad, rad/s and τ in N·m; Q_o =
//! diag(0, q_a, 0, q_a) (acceleration-like process noise on the two rates), R_o =
//! σ_y² I. The issue asks for a nominal max |e_f| before 22 s at most the ADRC's
//! (0.07663 rad). The rule, fixed before the suite was run: sweep q_θ = 1, 10, …,
//! 10⁴ with q_ω = q_θ/100 and R = 1 (`cargo run --release -p baselines --example
//! lqr_sweep`) and take the least aggressive weight that meets the bound. Every
//! q_θ of the sweep met it; q_θ = 1 gives 0.06138 rad with a peak of 3.10 N·m (the
//! ADRC's 2.98 N·m), while q_θ ≥ 10³ reaches 0.046 rad but saturates at 5.5 N·m.
//! So Q = diag(1, 0.01, 1, 0.01), R = 1. The estimator's q_a = 10⁻², σ_y² = 10⁻⁶
//! put its slowest pole well above the regulator's (the example prints both).
//! The same tuning is used for every run of the suite.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{DMatrix, Matrix4, RowVector4, Vector2, Vector4};

use adrc::{Linearization, Measurement, PhysicalParams, Sample, Schedule};
use lockstep::{ControllerLink, LinkError};

use adrc::riccati::{dare, kalman_gain, lqr_gain, RiccatiError};

/// Weights of the LQR and of its velocity estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrTuning {
    /// Weight on each angle error (θ_δ1, θ_δ2) (1/rad²).
    pub q_angle: f64,
    /// Weight on each rate error (1/(rad/s)²).
    pub q_rate: f64,
    /// Weight on τ1 (1/(N·m)²).
    pub r: f64,
    /// The estimator's process noise on each rate (per sample).
    pub qo_rate: f64,
    /// The estimator's measurement noise variance of each angle (rad²).
    pub ro_angle: f64,
}

impl Default for LqrTuning {
    fn default() -> Self {
        Self {
            q_angle: 1.0,
            q_rate: 0.01,
            r: 1.0,
            qo_rate: 1e-2,
            ro_angle: 1e-6,
        }
    }
}

/// Why the LQR could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LqrError {
    /// The model has no flat linearisation.
    #[error(transparent)]
    Model(#[from] adrc::ModelError),
    /// A Riccati equation has no solution.
    #[error(transparent)]
    Riccati(#[from] RiccatiError),
    /// O_K is singular.
    #[error("the flat output's observability matrix O_K is singular")]
    Singular,
}

/// The flatness feed-forward + LQR controller (module docs give the equations).
#[derive(Debug, Clone)]
pub struct Lqr {
    schedule: Schedule,
    sample_time: f64,
    torque_limit: Option<f64>,
    gamma: f64,
    c_f: RowVector4<f64>,
    c_f_a4: RowVector4<f64>,
    ok_inv: Matrix4<f64>,
    phi: Matrix4<f64>,
    psi: Vector4<f64>,
    k: RowVector4<f64>,
    m: nalgebra::Matrix4x2<f64>,
    x_hat: Vector4<f64>,
    sample: u64,
}

fn to4(d: &DMatrix<f64>) -> Matrix4<f64> {
    Matrix4::from_fn(|i, j| d[(i, j)])
}

impl Lqr {
    /// The LQR for the controller's model `model`, the reference `schedule`, sample
    /// time `sample_time` (s) and command limit `torque_limit` (N·m).
    pub fn new(
        model: &PhysicalParams,
        schedule: Schedule,
        sample_time: f64,
        torque_limit: Option<f64>,
        tuning: &LqrTuning,
    ) -> Result<Self, LqrError> {
        let lin = Linearization::new(model)?;
        let ok_inv = lin.flat_observability().try_inverse().ok_or(LqrError::Singular)?;
        let a4 = lin.a * lin.a * lin.a * lin.a;
        // ZOH discretisation by the exponential of [[A, b], [0, 0]]·T_s (Van Loan).
        let mut block = DMatrix::<f64>::zeros(5, 5);
        for i in 0..4 {
            for j in 0..4 {
                block[(i, j)] = lin.a[(i, j)] * sample_time;
            }
            block[(i, 4)] = lin.b[i] * sample_time;
        }
        let e = block.exp();
        let phi_d = e.view((0, 0), (4, 4)).into_owned();
        let psi_d = e.view((0, 4), (4, 1)).into_owned();
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
            tuning.q_angle,
            tuning.q_rate,
            tuning.q_angle,
            tuning.q_rate,
        ]));
        let r = DMatrix::from_element(1, 1, tuning.r);
        let p = dare(&phi_d, &psi_d, &q, &r)?;
        let k_d = lqr_gain(&phi_d, &psi_d, &r, &p)?;
        // The estimator's gain, from the dual DARE.
        let c = DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let qo = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
            0.0,
            tuning.qo_rate,
            0.0,
            tuning.qo_rate,
        ]));
        let ro = DMatrix::<f64>::identity(2, 2) * tuning.ro_angle;
        let m_d = kalman_gain(&phi_d, &c, &qo, &ro)?;
        Ok(Self {
            schedule,
            sample_time,
            torque_limit,
            gamma: lin.gamma,
            c_f: lin.c_f,
            c_f_a4: lin.c_f * a4,
            ok_inv,
            phi: to4(&phi_d),
            psi: Vector4::from_fn(|i, _| psi_d[(i, 0)]),
            k: RowVector4::from_fn(|_, j| k_d[(0, j)]),
            m: nalgebra::Matrix4x2::from_fn(|i, j| m_d[(i, j)]),
            x_hat: Vector4::zeros(),
            sample: 0,
        })
    }

    /// The LQR gain K of τ = τ* − K (x − x*).
    pub fn gain(&self) -> RowVector4<f64> {
        self.k
    }

    /// The estimator gain M.
    pub fn estimator_gain(&self) -> nalgebra::Matrix4x2<f64> {
        self.m
    }

    /// The closed-loop matrices Φ − Ψ K and (I − M C) Φ of the linear design.
    pub fn closed_loop(&self) -> (Matrix4<f64>, Matrix4<f64>) {
        let c = nalgebra::Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        (
            self.phi - self.psi * self.k,
            (Matrix4::identity() - self.m * c) * self.phi,
        )
    }

    /// Index of the next sample.
    pub fn sample_index(&self) -> u64 {
        self.sample
    }

    /// One sample: τ_k from the measured angles, then the estimator advanced.
    pub fn step(&mut self, m: Measurement) -> Result<Sample, LinkError> {
        if !(m.theta1.is_finite() && m.theta2.is_finite()) {
            return Err(format!("lqr: measurement not finite ({}, {})", m.theta1, m.theta2).into());
        }
        let t = adrc::sample_instant(self.sample, self.sample_time);
        let d = self.schedule.evaluate(t).derivatives;
        let x_ref = self.ok_inv * Vector4::new(d[0], d[1], d[2], d[3]);
        let tau_ref = self.gamma * (d[4] - (self.c_f_a4 * x_ref)[0]);
        let y = Vector2::new(m.theta1 - FRAC_PI_2, m.theta2);
        let innovation = y - Vector2::new(self.x_hat[0], self.x_hat[2]);
        let x_bar = self.x_hat + self.m * innovation;
        let demanded = tau_ref - (self.k * (x_bar - x_ref))[0];
        let tau1 = match self.torque_limit {
            Some(l) => demanded.clamp(-l, l),
            None => demanded,
        };
        if !tau1.is_finite() {
            return Err("lqr: the torque is not finite".into());
        }
        self.x_hat = self.phi * x_bar + self.psi * tau1;
        self.sample += 1;
        let flat_output = (self.c_f * Vector4::new(y[0], 0.0, y[1], 0.0))[0];
        Ok(Sample {
            tau1,
            flat_output,
            flat_reference: d[0],
            tracking_error: flat_output - d[0],
            disturbance_estimate: 0.0,
        })
    }
}

impl ControllerLink for Lqr {
    fn exchange(&mut self, k: u64, _t: f64, measurement: Measurement) -> Result<Sample, LinkError> {
        lockstep::check_sequence(k, self.sample, "the lqr controller")?;
        self.step(measurement)
    }
}
