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
