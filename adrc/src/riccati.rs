//! The discrete algebraic Riccati equation (DARE), written once for the LQR gain
//! and for the dual (the observer's) gain:
//!
//! P = Q + AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA,
//!
//! solved by the structured doubling algorithm (SDA; Chu, Fan, Lin, Wang 2004):
//! with A₀ = A, G₀ = B R⁻¹ Bᵀ, H₀ = Q and W_k = (I + G_k H_k)⁻¹,
//!
//! A_{k+1} = A_k W_k A_k,  G_{k+1} = G_k + A_k W_k G_k A_kᵀ,  H_{k+1} = H_k + A_kᵀ H_k W_k A_k,
//!
//! H_k → P quadratically when (A, B) is stabilisable and (A, Q^½) detectable.

use nalgebra::DMatrix;

/// The DARE has no stabilising solution the doubling algorithm could reach.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RiccatiError {
    /// The matrices' shapes do not fit together.
    #[error("dare: matrix shapes do not fit (A {a:?}, B {b:?}, Q {q:?}, R {r:?})")]
    Shape {
        /// A's shape.
        a: (usize, usize),
        /// B's shape.
        b: (usize, usize),
        /// Q's shape.
        q: (usize, usize),
        /// R's shape.
        r: (usize, usize),
    },
    /// R or I + G H is singular.
    #[error("dare: a matrix to invert is singular")]
    Singular,
    /// No convergence in the allowed iterations, or a non-finite iterate.
    #[error("dare: the doubling iteration did not converge")]
    NoConvergence,
}

/// Most doubling steps; each doubles the horizon, so 60 covers 2⁶⁰ steps.
const MAX_ITERATIONS: usize = 60;

/// The stabilising solution P of the DARE for (A, B, Q, R).
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, RiccatiError> {
    let n = a.nrows();
    let m = b.ncols();
    if a.ncols() != n || b.nrows() != n || q.shape() != (n, n) || r.shape() != (m, m) {
        return Err(RiccatiError::Shape {
            a: a.shape(),
            b: b.shape(),
            q: q.shape(),
            r: r.shape(),
        });
    }
    let r_inv = r.clone().try_inverse().ok_or(RiccatiError::Singular)?;
    let identity = DMatrix::<f64>::identity(n, n);
    let mut ak = a.clone();
    let mut gk = b * r_inv * b.transpose();
    let mut hk = q.clone();
    for _ in 0..MAX_ITERATIONS {
        let w = (&identity + &gk * &hk)
            .try_inverse()
            .ok_or(RiccatiError::Singular)?;
        let aw = &ak * &w;
        let a_next = &aw * &ak;
        let g_next = &gk + &aw * &gk * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &w * &ak;
        let change = (&h_next - &hk).norm();
        let scale = h_next.norm().max(1.0);
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if !hk.iter().all(|v| v.is_finite()) {
            return Err(RiccatiError::NoConvergence);
        }
        if change <= 1e-13 * scale {
            // Symmetrise away rounding.
            return Ok((&hk + hk.transpose()) * 0.5);
        }
    }
    Err(RiccatiError::NoConvergence)
}

/// The residual Q + AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA − P (zero at a solution).
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> DMatrix<f64> {
    let btpb = r + b.transpose() * p * b;
    let inv = btpb
        .try_inverse()
        .unwrap_or_else(|| DMatrix::from_element(r.nrows(), r.ncols(), f64::NAN));
    q + a.transpose() * p * a - a.transpose() * p * b * inv * b.transpose() * p * a - p
}

/// The LQR gain K = (R + BᵀPB)⁻¹ BᵀPA of u = −K x for the DARE solution P.
pub fn lqr_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Result<DMatrix<f64>, RiccatiError> {
    let btpb = r + b.transpose() * p * b;
    let inv = btpb.try_inverse().ok_or(RiccatiError::Singular)?;
    Ok(inv * b.transpose() * p * a)
}

/// The steady-state Kalman gain M = P Cᵀ (C P Cᵀ + R)⁻¹ of the current-estimate
/// form x̄ = x̂ + M (y − C x̂), for x⁺ = A x + w, y = C x + v with covariances Q and
/// R; P solves the dual DARE of (Aᵀ, Cᵀ, Q, R).
pub fn kalman_gain(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, RiccatiError> {
    let p = dare(&a.transpose(), &c.transpose(), q, r)?;
    let innovation = (c * &p * c.transpose() + r)
        .try_inverse()
        .ok_or(RiccatiError::Singular)?;
    Ok(&p * c.transpose() * innovation)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_dare_has_the_closed_form_solution() {
        // x+ = 2x + u, q = r = 1: P² − 4P − 1 = 0, P = 2 + √5.
        let one = |v: f64| DMatrix::from_element(1, 1, v);
        let p = dare(&one(2.0), &one(1.0), &one(1.0), &one(1.0)).unwrap();
        assert!((p[(0, 0)] - (2.0 + 5f64.sqrt())).abs() < 1e-12, "{p}");
        // K = P a / (1 + P) and a − K is inside the unit circle.
        let k = lqr_gain(&one(2.0), &one(1.0), &one(1.0), &p).unwrap();
        assert!((2.0 - k[(0, 0)]).abs() < 1.0);
    }

    #[test]
    fn double_integrator_solution_satisfies_the_equation() {
        let h = 0.1;
        let a = DMatrix::from_row_slice(2, 2, &[1.0, h, 0.0, 1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[h * h / 2.0, h]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 0.1]));
        let r = DMatrix::from_element(1, 1, 0.01);
        let p = dare(&a, &b, &q, &r).unwrap();
        assert!(dare_residual(&a, &b, &q, &r, &p).norm() < 1e-9 * p.norm());
        let k = lqr_gain(&a, &b, &r, &p).unwrap();
        let closed = &a - &b * &k;
        let eig = closed.complex_eigenvalues();
        assert!(eig.iter().all(|l| l.norm() < 1.0), "{eig}");
    }

    #[test]
    fn shapes_are_checked() {
        let a = DMatrix::<f64>::identity(2, 2);
        let b = DMatrix::<f64>::zeros(3, 1);
        let e = dare(&a, &b, &a, &DMatrix::identity(1, 1)).unwrap_err();
        assert!(matches!(e, RiccatiError::Shape { .. }));
    }
}
