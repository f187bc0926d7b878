//! Exact zero-order-hold discretisation of a linear observer ẋ = A x + B u: with u
//! held over a sample of length h, x_{k+1} = Φ x_k + Ψ u_k, Φ = e^{Ah},
//! Ψ = ∫₀ʰ e^{As} ds B. Used by [`crate::Discretisation::ZeroOrderHold`].

use nalgebra::DMatrix;

use crate::observer::MAX_ESO_ORDER;

/// The largest 1-norm of [[A, B], [0, 0]]·h whose exponential is computed (its
/// tenth power stays finite).
pub const MAX_NORM: f64 = 1e20;

/// Φ = e^{Ah} and Ψ = ∫₀ʰ e^{As} ds B of ẋ = A x + B u (A: n×n, B: n×m) with u held
/// over a sample of `h` seconds, from the exponential of the block matrix
/// [[A, B], [0, 0]]·h (Van Loan).
///
/// `None` when the exponential cannot be computed: an entry is not finite, the
/// 1-norm exceeds [`MAX_NORM`], or nalgebra's Padé approximant meets a singular
/// matrix (nalgebra's `exp` has no fallible form and panics then; the panic is
/// caught here, so that no parameter can make building a controller panic).
pub fn zero_order_hold(a: &DMatrix<f64>, b: &DMatrix<f64>, h: f64) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let (n, m) = (a.nrows(), b.ncols());
    assert!(a.ncols() == n && b.nrows() == n);
    let mut block = DMatrix::zeros(n + m, n + m);
    block.view_mut((0, 0), (n, n)).copy_from(&(a * h));
    block.view_mut((0, n), (n, m)).copy_from(&(b * h));
    // nalgebra's exp estimates norms of powers of M up to M¹⁰ before it
    // scales: a norm whose powers overflow makes it loop without end (found by
    // the FMI fuzzer, at ‖M‖ ≈ 1e204). The paper's ESO at 1 ms has ‖M‖ ≈ 1e6,
    // α1 = 5 ≈ 3e7; 1e20 keeps M¹⁰ finite.
    let norm = block
        .column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    if !(norm.is_finite() && norm <= MAX_NORM) {
        return None;
    }
    let e = std::panic::catch_unwind(|| block.exp()).ok()?;
    Some((
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    ))
}

/// A discretised linear system with at most [`MAX_ESO_ORDER`] states and two inputs,
/// stored in fixed arrays so that a sample never allocates.
#[derive(Debug, Clone, PartialEq)]
pub struct ZohStep {
    n: usize,
    phi: [[f64; MAX_ESO_ORDER]; MAX_ESO_ORDER],
    psi: [[f64; 2]; MAX_ESO_ORDER],
}

impl ZohStep {
    /// Φ and Ψ for ẋ = A x + B u (A: n×n, B: n×2) and a sample of `h` seconds, by
    /// [`zero_order_hold`]; `None` when it cannot be computed.
    pub fn new(a: &DMatrix<f64>, b: &DMatrix<f64>, h: f64) -> Option<Self> {
        let n = a.nrows();
        assert!(n <= MAX_ESO_ORDER && b.ncols() == 2);
        let (phi_d, psi_d) = zero_order_hold(a, b, h)?;
        let mut phi = [[0.0; MAX_ESO_ORDER]; MAX_ESO_ORDER];
        let mut psi = [[0.0; 2]; MAX_ESO_ORDER];
        for i in 0..n {
            for j in 0..n {
                phi[i][j] = phi_d[(i, j)];
            }
            psi[i] = [psi_d[(i, 0)], psi_d[(i, 1)]];
        }
        Some(Self { n, phi, psi })
    }

    /// Φ = e^{Ah}, the state transition matrix.
    pub fn transition(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.n, self.n, |i, j| self.phi[i][j])
    }

    /// Whether every entry of Φ and Ψ is finite.
    pub fn is_finite(&self) -> bool {
        self.phi
            .iter()
            .flatten()
            .chain(self.psi.iter().flatten())
            .all(|v| v.is_finite())
    }

    /// x ← Φ x + Ψ u for the first n entries of `x`.
    #[inline]
    pub fn advance(&self, x: &mut [f64], u: [f64; 2]) {
        let n = self.n;
        let mut next = [0.0; MAX_ESO_ORDER];
        for (i, out) in next.iter_mut().enumerate().take(n) {
            let row = &self.phi[i];
            let mut acc = self.psi[i][0] * u[0] + self.psi[i][1] * u[1];
            for j in 0..n {
                acc += row[j] * x[j];
            }
            *out = acc;
        }
        x[..n].copy_from_slice(&next[..n]);
    }
}
