//! Small numeric helpers of the flight code, without the panic paths of their `core` forms.

/// `x` held to `[lo, hi]`: `lo` below it, `hi` above it, `x` itself otherwise (NaN stays NaN).
///
/// The same comparisons in the same order as `f64::clamp`, which also asserts `lo <= hi` and
/// so leaves a panic in the image; here an empty range (`lo > hi`) gives `hi`.
pub fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    let mut y = x;
    if y < lo {
        y = lo;
    }
    if y > hi {
        y = hi;
    }
    y
}

#[cfg(test)]
mod tests {
    use super::clamp;

    #[test]
    fn clamp_equals_core_clamp_bit_for_bit() {
        let values = [
            -2.0,
            -1.0,
            -0.0,
            0.0,
            0.5,
            1.0,
            3.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for &x in &values {
            for &(lo, hi) in &[(-1.0, 1.0), (0.0, 0.0), (-0.0, 0.0), (0.0, 2.0)] {
                let (a, b) = (clamp(x, lo, hi), x.clamp(lo, hi));
                assert!(
                    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                    "{x} {lo} {hi}"
                );
            }
        }
    }

    #[test]
    fn clamp_of_an_empty_range_does_not_panic() {
        assert_eq!(clamp(5.0, 2.0, 1.0), 1.0);
        assert_eq!(clamp(0.0, 2.0, 1.0), 1.0);
    }
}
