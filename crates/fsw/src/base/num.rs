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

/// The solution of the 3×3 system `a x = b` (`a` by rows), or `None` if `a` is singular.
///
/// LU with partial pivoting, the operations of nalgebra's `Matrix3::lu().solve` in the same
/// order (the pivot the first of the largest magnitudes; the multipliers times the pivot's
/// reciprocal; the row swaps applied to `b` before the unit-lower and upper substitutions), so
/// the result is the same to the bit, without that solve's panic paths.
pub fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> Option<[f64; 3]> {
    let mut swaps = [0usize; 3];
    for i in 0..3 {
        let mut piv = i;
        let mut max = libm::fabs(a[i][i]);
        for (r, row) in a.iter().enumerate().skip(i + 1) {
            let v = libm::fabs(row[i]);
            if v > max {
                max = v;
                piv = r;
            }
        }
        // `piv` is in i..3 by construction; `min` lets the optimiser see it.
        let piv = piv.min(2);
        swaps[i] = piv;
        let diag = a[piv][i];
        if diag == 0.0 {
            // No non-zero entry in this column: nothing to eliminate, no swap recorded.
            swaps[i] = i;
            continue;
        }
        a.swap(i, piv);
        let inv = 1.0 / diag;
        for row in a.iter_mut().skip(i + 1) {
            row[i] *= inv;
        }
        for k in i + 1..3 {
            let p = a[i][k];
            for row in a.iter_mut().skip(i + 1) {
                row[k] += -p * row[i];
            }
        }
    }
    for (i, &piv) in swaps.iter().enumerate() {
        b.swap(i, piv.min(2));
    }
    for i in 0..2 {
        let c = b[i];
        for r in i + 1..3 {
            b[r] += -c * a[r][i];
        }
    }
    for i in (0..3).rev() {
        let diag = a[i][i];
        if diag == 0.0 {
            return None;
        }
        let c = b[i] / diag;
        b[i] = c;
        for r in 0..i {
            b[r] += -c * a[r][i];
        }
    }
    Some(b)
}

#[cfg(test)]
mod tests;
