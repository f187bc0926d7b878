//! Characteristic ratio assignment (32)–(37).

use adrc::CraPolynomial;
use approx::assert_relative_eq;
use nalgebra::DMatrix;
use proptest::prelude::*;

/// Roots of a_0 + a_1 s + … + a_n sⁿ from the companion matrix.
fn roots(coefficients: &[f64]) -> Vec<nalgebra::Complex<f64>> {
    let n = coefficients.len() - 1;
    let an = coefficients[n];
    let mut c = DMatrix::zeros(n, n);
    for i in 1..n {
        c[(i, i - 1)] = 1.0;
    }
    for i in 0..n {
        c[(i, n - 1)] = -coefficients[i] / an;
    }
    c.complex_eigenvalues().iter().copied().collect()
}

#[test]
fn paper_eso_polynomial() {
    let p = CraPolynomial::new(8, 10.0, 4.0, 4.4).unwrap();
    assert_eq!(p.order(), 8);
    assert_relative_eq!(p.time_constant(), 10.0, max_relative = 1e-14);
    for (measured, wanted) in p.measured_ratios().iter().zip(&p.ratios) {
        assert_relative_eq!(*measured, *wanted, max_relative = 1e-12);
    }
    // ERRATA.md: real roots from about −0.14 to about −460 rad/s.
    let r = roots(&p.coefficients);
    assert!(r.iter().all(|z| z.re < 0.0));
    let re: Vec<f64> = r.iter().map(|z| z.re).collect();
    let slowest = re.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let fastest = re.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!((-0.16..-0.12).contains(&slowest), "slowest root {slowest}");
    assert!((-480.0..-440.0).contains(&fastest), "fastest root {fastest}");
    // (37): the monic gains.
    let l = p.monic_gains();
    assert_eq!(l.len(), 8);
    assert_relative_eq!(l[7], p.coefficients[7] / p.coefficients[8]);
}

#[test]
fn ratio_formula_34() {
    let p = CraPolynomial::new(5, 1.0, 1.0, 2.5).unwrap();
    assert_eq!(p.ratios[0], 2.5);
    for k in 2..5 {
        let s = |x: f64| (x * std::f64::consts::PI / 5.0).sin();
        let expected = (s(k as f64) + s(1.0)) / (2.0 * s(k as f64)) * 2.5;
        assert_relative_eq!(p.ratios[k - 1], expected, max_relative = 1e-15);
    }
}

#[test]
fn bad_inputs_are_refused() {
    for (n, t, a0, alpha1, key) in [
        (1, 1.0, 1.0, 3.0, "order"),
        (4, 0.0, 1.0, 3.0, "T"),
        (4, -1.0, 1.0, 3.0, "T"),
        (4, f64::NAN, 1.0, 3.0, "T"),
        (4, 1.0, 0.0, 3.0, "a0"),
        (4, 1.0, 1.0, 2.0, "alpha1"),
        (4, 1.0, 1.0, 1.5, "alpha1"),
        (4, 1.0, 1.0, f64::INFINITY, "alpha1"),
    ] {
        let err = CraPolynomial::new(n, t, a0, alpha1).unwrap_err();
        assert_eq!(err.key, key, "{err}");
    }
    // Coefficients that overflow f64 are refused, not returned.
    assert!(CraPolynomial::new(14, 1e40, 1.0, 3.0).is_err());
}

proptest! {
    #[test]
    fn ratios_and_hurwitz_for_any_order(n in 2usize..=10, t in 0.01f64..20.0, a0 in 0.1f64..10.0, alpha1 in 2.05f64..5.0) {
        let p = CraPolynomial::new(n, t, a0, alpha1).unwrap();
        prop_assert_eq!(p.coefficients.len(), n + 1);
        prop_assert!((p.time_constant() - t).abs() <= 1e-12 * t);
        for (m, w) in p.measured_ratios().iter().zip(&p.ratios) {
            prop_assert!((m - w).abs() <= 1e-9 * w, "ratio {} vs {}", m, w);
        }
        // p(ρσ) with ρ = (a_0/a_n)^(1/n) has balanced coefficients; its roots are those
        // of p divided by ρ (same signs), and well conditioned for the eigenvalue solver.
        let rho = (p.coefficients[0] / p.coefficients[n]).powf(1.0 / n as f64);
        let scaled: Vec<f64> = p.coefficients.iter().enumerate().map(|(i, a)| a * rho.powi(i as i32)).collect();
        for z in roots(&scaled) {
            prop_assert!(z.re < 0.0, "root {} of order {} not in the open left half-plane", z * rho, n);
        }
    }
}
