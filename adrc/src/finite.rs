//! Branch-free finiteness checks for the per-sample path.
//!
//! `v * 0.0` is +0 or −0 for a finite `v` and NaN for an infinite or NaN one
//! (IEEE 754; the compiler may not fold it), so a sum of such products is zero
//! exactly when every `v` is finite. Four independent partial sums keep the
//! additions short and let them run two to a SIMD lane; unlike a sum of the
//! values themselves, no finite input can overflow.

/// Whether every entry of `values` is finite.
#[inline]
pub fn all_finite<const N: usize>(values: &[f64; N]) -> bool {
    let mut partial = [0.0f64; 4];
    let mut chunks = values.chunks_exact(4);
    for chunk in &mut chunks {
        for (p, v) in partial.iter_mut().zip(chunk) {
            *p += *v * 0.0;
        }
    }
    for (p, v) in partial.iter_mut().zip(chunks.remainder()) {
        *p += *v * 0.0;
    }
    (partial[0] + partial[1]) + (partial[2] + partial[3]) == 0.0
}

/// `NonFiniteMeasurement` for the first measured angle that is not finite: the
/// check of the preview family's controllers, which take any finite angle.
pub(crate) fn finite_measurement(m: &crate::Measurement) -> Result<(), crate::StepError> {
    for (name, value) in [("theta1", m.theta1), ("theta2", m.theta2)] {
        if !value.is_finite() {
            return Err(crate::StepError::NonFiniteMeasurement { name, value });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::all_finite;

    #[test]
    fn finds_any_non_finite_entry_at_any_place() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for i in 0..7 {
                let mut v = [1.0, -2.0, f64::MAX, f64::MIN_POSITIVE, -0.0, 3.5, -f64::MAX];
                assert!(all_finite(&v));
                v[i] = bad;
                assert!(!all_finite(&v), "{bad} at {i}");
            }
        }
    }

    #[test]
    fn huge_finite_values_do_not_overflow_the_check() {
        assert!(all_finite(&[f64::MAX; 16]));
        assert!(all_finite(&[f64::MAX, f64::MAX, -f64::MAX]));
        assert!(all_finite::<0>(&[]));
    }
}
