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

/// The 3×3 solve gives nalgebra's LU solve to the bit: random systems (a fixed seed), ones
/// with a zero or tied pivot column, singular ones (`None` for both).
#[test]
fn solve3_equals_nalgebra_lu_bit_for_bit() {
    use dynamics::{SMatrix, SVector};
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
    };
    let mut cases = std::vec::Vec::new();
    for _ in 0..20_000 {
        let a: [[f64; 3]; 3] = core::array::from_fn(|_| core::array::from_fn(|_| next()));
        let b: [f64; 3] = core::array::from_fn(|_| next());
        cases.push((a, b));
    }
    let b = [1.0, -2.0, 0.5];
    cases.push(([[0.0, 1.0, 2.0], [0.0, 3.0, 1.0], [0.0, -1.0, 4.0]], b));
    cases.push(([[1.0, 2.0, 3.0], [-1.0, 1.0, 0.0], [1.0, 0.0, 2.0]], b));
    cases.push(([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [1.0, 0.0, 2.0]], b));
    cases.push(([[0.0; 3]; 3], b));
    cases.push(([[2.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 3.0, 1.0]], b));
    let mut none = 0;
    for (a, b) in cases {
        let m = SMatrix::<f64, 3, 3>::from_fn(|r, c| a[r][c]);
        let v = SVector::<f64, 3>::from_column_slice(&b);
        let want = m.lu().solve(&v).map(|x| [x[0], x[1], x[2]]);
        let got = super::solve3(a, b);
        none += usize::from(want.is_none());
        match (got, want) {
            (Some(g), Some(w)) => {
                for k in 0..3 {
                    assert_eq!(
                        g[k].to_bits(),
                        w[k].to_bits(),
                        "{a:?} {b:?}: {g:?} vs {w:?}"
                    );
                }
            }
            (g, w) => assert_eq!(g.is_none(), w.is_none(), "{a:?} {b:?}: {g:?} vs {w:?}"),
        }
    }
    assert!(none >= 2, "the singular cases were tried");
}
