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
mod tests;
