//! Tangent linearisation (2)–(4) of the Pendubot about the upright equilibrium
//! θ1 = π/2, θ2 = 0, and its flat output (5)–(20).
//!
//! Everything here is computed numerically from the physical parameters: the mass
//! matrix and the gravity stiffness at the equilibrium give A and b of (4), the
//! Kalman controllability matrix gives the flat output, and Γ follows from the
//! normalisation of (6). The closed forms printed in the paper are used only by the
//! tests, which check the numbers against them.

use nalgebra::{Matrix2, Matrix4, RowVector4, Vector4};

use crate::params::{Betas, PhysicalParams};
use crate::ModelError;

/// Index of θ_δ2 in the state x_δ = [θ_δ1, θ̇_δ1, θ_δ2, θ̇_δ2]ᵀ of (4).
const THETA2_INDEX: usize = 2;

/// Below this reciprocal condition number the pair (A, b) counts as uncontrollable.
const MIN_RECIPROCAL_CONDITION: f64 = 1e-12;

/// The most iterations the SVD of C_K may take; a 4×4 matrix needs a few dozen.
const MAX_SVD_ITERATIONS: usize = 10_000;

/// The tangent linearisation ẋ_δ = A x_δ + b τ_δ1 (4) and its flat output.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    /// System matrix A of (4), for x_δ = [θ_δ1, θ̇_δ1, θ_δ2, θ̇_δ2]ᵀ.
    pub a: Matrix4<f64>,
    /// Input vector b of (4).
    pub b: Vector4<f64>,
    /// Kalman controllability matrix C_K = [b, Ab, A²b, A³b].
    pub controllability: Matrix4<f64>,
    /// Row vector c_f of (8), scaled so that c_f x_δ is the flat output f_δ of (6).
    pub c_f: RowVector4<f64>,
    /// Γ of (7): f_δ⁽⁴⁾ = (1/Γ) τ_δ1 + … (14). Negative for the paper's rig
    /// (ERRATA.md: β3² < β1β2).
    pub gamma: f64,
    /// β1..β5 the linearisation was computed from.
    pub betas: Betas,
    /// Gravitational acceleration the linearisation was computed with.
    pub g: f64,
}

impl Linearization {
    /// Linearises (1) about θ1 = π/2, θ2 = 0, τ1 = 0.
    ///
    /// Fails with [`ModelError::NotControllable`] when C_K is singular (to working
    /// precision), in which case (4) has no flat output.
    pub fn new(params: &PhysicalParams) -> Result<Self, ModelError> {
        let betas = params.betas();
        let Betas { b1, b2, b3, b4, b5 } = betas;
        let g = params.g;

        // M(q̄) of (1) at θ2 = 0, and the stiffness K = −∂G/∂q at θ1 = π/2
        // (cos(π/2 + δ) ≈ −δ), which give (2)–(3): M(q̄) θ̈_δ − K θ_δ = [τ_δ1, 0]ᵀ.
        let mass = Matrix2::new(b1 + b2 + 2.0 * b3, b2 + b3, b2 + b3, b2);
        let stiffness = Matrix2::new((b4 + b5) * g, b5 * g, b5 * g, b5 * g);
        let mass_inv = mass.try_inverse().ok_or(ModelError::SingularMassMatrix)?;
        let accel = mass_inv * stiffness;
        let input = mass_inv.column(0);

        #[rustfmt::skip]
        let a = Matrix4::new(
            0.0,          1.0, 0.0,          0.0,
            accel[(0, 0)], 0.0, accel[(0, 1)], 0.0,
            0.0,          0.0, 0.0,          1.0,
            accel[(1, 0)], 0.0, accel[(1, 1)], 0.0,
        );
        let b = Vector4::new(0.0, input[0], 0.0, input[1]);

        let ab = a * b;
        let a2b = a * ab;
        let a3b = a * a2b;
        let controllability = Matrix4::from_columns(&[b, ab, a2b, a3b]);

        // A relative test: C_K's entries span many orders of magnitude, so use the
        // ratio of the extreme singular values rather than the determinant.
        // The SVD iterates: bound it, and refuse what it cannot converge on (an
        // entry that overflowed, from parameters far outside their ranges).
        if !controllability.iter().all(|v| v.is_finite()) {
            return Err(ModelError::NotFinite);
        }
        let sv = controllability
            .try_svd(false, false, f64::EPSILON, MAX_SVD_ITERATIONS)
            .ok_or(ModelError::NotFinite)?
            .singular_values;
        let (smax, smin) = (sv.max(), sv.min());
        if !(smax > 0.0 && smin / smax > MIN_RECIPROCAL_CONDITION) {
            return Err(ModelError::NotControllable {
                reciprocal_condition: if smax > 0.0 { smin / smax } else { 0.0 },
            });
        }
        let ck_inv = controllability.try_inverse().ok_or(ModelError::NotControllable {
            reciprocal_condition: 0.0,
        })?;

        // (5): the flat output is unique up to a factor. e₄ᵀ C_K⁻¹ x_δ has
        // f⁽⁴⁾ = τ + …; the paper rescales it to (6), whose θ_δ2 coefficient is 1.
        let flat = ck_inv.row(3).into_owned();
        let c_f = flat / flat[THETA2_INDEX];
        // (14): f_δ⁽⁴⁾ = c_f A³ b τ_δ1 + c_f A⁴ x_δ, and c_f A³ b = 1/Γ.
        let gamma = 1.0 / (c_f * a3b)[0];

        Ok(Self {
            a,
            b,
            controllability,
            c_f,
            gamma,
            betas,
            g,
        })
    }

    /// The observability matrix O_K = [c_f; c_f A; c_f A²; c_f A³] of (9): its rows
    /// map x_δ to f_δ, ḟ_δ, f̈_δ, f_δ⁽³⁾.
    pub fn flat_observability(&self) -> Matrix4<f64> {
        let r0 = self.c_f;
        let r1 = r0 * self.a;
        let r2 = r1 * self.a;
        let r3 = r2 * self.a;
        Matrix4::from_rows(&[r0, r1, r2, r3])
    }

    /// Coefficient of θ_δ1 in the flat output (6): (β2 + β3)/β2.
    pub fn flat_theta1_coefficient(&self) -> f64 {
        self.c_f[0]
    }

    /// Coefficient of θ_δ1 + θ_δ2 in f̈_δ (12): gβ5/β2.
    pub fn flat_ddot_coefficient(&self) -> f64 {
        (self.c_f * self.a * self.a)[0]
    }
}
