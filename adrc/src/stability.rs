//! Whether a discretised observer is stable: the spectral radius of its state
//! transition matrix, computed with a bounded number of iterations (a real Schur
//! decomposition), so that no parameter, however absurd, can make building the
//! controller run without end.

use nalgebra::linalg::Schur;
use nalgebra::DMatrix;

/// The most QR iterations the Schur decomposition may take (it needs a few per
/// eigenvalue for the observers' at most 16 states).
pub const MAX_ITERATIONS: usize = 10_000;

/// The spectral radius max |λ| of `m`, or `None` if an entry is not finite or the
/// decomposition did not converge within [`MAX_ITERATIONS`].
pub fn spectral_radius(m: &DMatrix<f64>) -> Option<f64> {
    let radius = eigenvalues(m)?.iter().map(|l| l.norm()).fold(0.0, f64::max);
    radius.is_finite().then_some(radius)
}

/// The spectral abscissa max Re λ of `m` (ẋ = m x is asymptotically stable when
/// it is negative), or `None` as for [`spectral_radius`].
pub fn spectral_abscissa(m: &DMatrix<f64>) -> Option<f64> {
    let abscissa = eigenvalues(m)?
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max);
    abscissa.is_finite().then_some(abscissa)
}

/// The eigenvalues of `m`, or `None` if an entry is not finite or the real Schur
/// decomposition did not converge within [`MAX_ITERATIONS`].
pub fn eigenvalues(m: &DMatrix<f64>) -> Option<Vec<nalgebra::Complex<f64>>> {
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    let schur = Schur::try_new(m.clone(), f64::EPSILON, MAX_ITERATIONS)?;
    Some(schur.complex_eigenvalues().iter().copied().collect())
}

/// The transition matrix I + h·A of one explicit-Euler step of ẋ = A x.
pub fn euler_transition(a: &DMatrix<f64>, h: f64) -> DMatrix<f64> {
    DMatrix::identity(a.nrows(), a.ncols()) + a * h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radius_of_known_matrices() {
        let rotation = DMatrix::from_row_slice(2, 2, &[0.0, -2.0, 2.0, 0.0]);
        assert!((spectral_radius(&rotation).unwrap() - 2.0).abs() < 1e-12);
        let diagonal = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.0, -0.25]);
        assert!((spectral_radius(&diagonal).unwrap() - 0.5).abs() < 1e-15);
        let infinite = DMatrix::from_row_slice(1, 1, &[f64::INFINITY]);
        assert_eq!(spectral_radius(&infinite), None);
        assert_eq!(spectral_abscissa(&infinite), None);
        let damped = DMatrix::from_row_slice(2, 2, &[-1.0, -3.0, 3.0, -1.0]);
        assert!((spectral_abscissa(&damped).unwrap() + 1.0).abs() < 1e-12);
        assert!((spectral_abscissa(&diagonal).unwrap() - 0.5).abs() < 1e-15);
    }
}
