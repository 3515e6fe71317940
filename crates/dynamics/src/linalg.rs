//! Dense kernels on the active n × n block of a fixed-capacity matrix: pivoted LU with a
//! condition estimate, and Cholesky.
//!
//! The active size n changes with the configuration (7 speeds free-flying, 8 holding an object)
//! while the storage is N × N. The factorizations embed the active block in an N × N matrix padded
//! with the identity, diag(A, I), and run every loop to the compile-time N: the loops unroll and
//! vectorize, which for the ARL robot (n = 7, N = 8) is several times faster than loops to a
//! run-time n. The padding changes neither the solution nor singularity; no heap is touched.

use nalgebra::{SMatrix, SVector};

/// An LU factorization P A = L U with partial (row) pivoting, of the leading n × n block.
///
/// Stored row-major so that the elimination's inner loops run over contiguous slices.
#[derive(Clone, Debug)]
pub struct Lu<const N: usize> {
    lu: [[f64; N]; N],
    perm: [usize; N],
    n: usize,
}

/// Why a factorization failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FactorError {
    /// A pivot was zero or not finite: the matrix is singular to working precision.
    Singular,
    /// The matrix is not positive definite (Cholesky).
    NotPositiveDefinite,
    /// A dimension larger than the capacity.
    TooLarge,
}

/// 1-norm of the leading n × n block.
fn norm1<const N: usize>(a: &SMatrix<f64, N, N>, n: usize) -> f64 {
    let mut best = 0.0f64;
    for c in 0..n {
        let s: f64 = a.column(c).iter().take(n).map(|v| v.abs()).sum();
        if s > best || s.is_nan() {
            best = s;
        }
    }
    best
}

/// diag(leading n × n block of `a`, I) as row-major rows.
fn padded_rows<const N: usize>(a: &SMatrix<f64, N, N>, n: usize) -> [[f64; N]; N] {
    let mut r = [[0.0; N]; N];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = if i < n && j < n {
                a[(i, j)]
            } else if i == j {
                1.0
            } else {
                0.0
            };
        }
    }
    r
}

/// Σ a_k b_k.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl<const N: usize> Lu<N> {
    /// Factorizes the leading `n` × `n` block of `a`.
    pub fn new(a: &SMatrix<f64, N, N>, n: usize) -> Result<Self, FactorError> {
        if n > N {
            return Err(FactorError::TooLarge);
        }
        Self::from_padded_rows(padded_rows(a, n), n)
    }

    /// Factorizes diag(A, I) given row-major with A the leading `n` × `n` block.
    pub fn from_padded_rows(mut lu: [[f64; N]; N], n: usize) -> Result<Self, FactorError> {
        if n > N {
            return Err(FactorError::TooLarge);
        }
        let mut perm = [0usize; N];
        for (i, p) in perm.iter_mut().enumerate() {
            *p = i;
        }
        for k in 0..N {
            let mut piv = k;
            let mut best = lu[k][k].abs();
            for (r, row) in lu.iter().enumerate().skip(k + 1) {
                if row[k].abs() > best {
                    best = row[k].abs();
                    piv = r;
                }
            }
            if best == 0.0 || !best.is_finite() {
                return Err(FactorError::Singular);
            }
            if piv != k {
                lu.swap(k, piv);
                perm.swap(k, piv);
            }
            let (upper, lower) = lu.split_at_mut(k + 1);
            let pivot_row = &upper[k];
            let d = pivot_row[k];
            for row in lower.iter_mut() {
                let f = row[k] / d;
                row[k] = f;
                for (x, y) in row[k + 1..].iter_mut().zip(&pivot_row[k + 1..]) {
                    *x -= f * y;
                }
            }
        }
        Ok(Self { lu, perm, n })
    }

    /// Active size n.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Solves A x = b.
    pub fn solve(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let mut x = [0.0; N];
        for i in 0..N {
            let p = self.perm[i];
            let bp = if p < self.n { b[p] } else { 0.0 };
            x[i] = bp - dot(&self.lu[i][..i], &x[..i]);
        }
        for i in (0..N).rev() {
            let row = &self.lu[i];
            x[i] = (x[i] - dot(&row[i + 1..], &x[i + 1..])) / row[i];
        }
        SVector::from(x)
    }

    /// Solves Aᵀ x = b.
    pub fn solve_transpose(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let n = self.n;
        // Aᵀ = Uᵀ Lᵀ P: solve Uᵀ w = b, Lᵀ z = w (column sweeps), then x = Pᵀ z.
        let mut w = [0.0; N];
        w[..n].copy_from_slice(&b.as_slice()[..n]);
        for i in 0..N {
            let row = &self.lu[i];
            w[i] /= row[i];
            let wi = w[i];
            for (x, u) in w[i + 1..].iter_mut().zip(&row[i + 1..]) {
                *x -= u * wi;
            }
        }
        for i in (0..N).rev() {
            let row = &self.lu[i];
            let wi = w[i];
            for (x, l) in w[..i].iter_mut().zip(&row[..i]) {
                *x -= l * wi;
            }
        }
        let mut x = SVector::<f64, N>::zeros();
        for i in 0..N {
            if self.perm[i] < n {
                x[self.perm[i]] = w[i];
            }
        }
        x
    }

    /// Estimate of the reciprocal 1-norm condition number 1 / (‖A‖₁ ‖A⁻¹‖₁) of the factored
    /// matrix `a` (Hager's method as refined by Higham, as in LAPACK's dgecon: a few solves,
    /// O(n²)). Zero means singular. It never overestimates ‖A⁻¹‖₁, so the true reciprocal
    /// condition is at most the value returned.
    pub fn rcond(&self, a: &SMatrix<f64, N, N>) -> f64 {
        self.rcond_with_norm(norm1(a, self.n))
    }

    /// As [`Self::rcond`], given ‖A‖₁ of the factored matrix.
    pub fn rcond_with_norm(&self, anorm: f64) -> f64 {
        let n = self.n;
        if n == 0 {
            return 1.0;
        }
        if anorm == 0.0 || !anorm.is_finite() {
            return 0.0;
        }
        let mut x = SVector::<f64, N>::zeros();
        for i in 0..n {
            x[i] = 1.0 / n as f64;
        }
        let mut est = 0.0;
        // Hager's iteration settles in two or three steps; LAPACK caps it at five.
        for _ in 0..5 {
            let y = self.solve(&x);
            let y1: f64 = (0..n).map(|i| y[i].abs()).sum();
            if !y1.is_finite() {
                return 0.0;
            }
            let mut xi = SVector::<f64, N>::zeros();
            for i in 0..n {
                xi[i] = if y[i] >= 0.0 { 1.0 } else { -1.0 };
            }
            let z = self.solve_transpose(&xi);
            let mut jmax = 0;
            for i in 1..n {
                if z[i].abs() > z[jmax].abs() {
                    jmax = i;
                }
            }
            let ztx: f64 = (0..n).map(|i| z[i] * x[i]).sum();
            if y1 <= est || z[jmax].abs() <= ztx {
                est = est.max(y1);
                break;
            }
            est = y1;
            x = SVector::zeros();
            x[jmax] = 1.0;
        }
        // Higham's alternative vector guards against the estimator's known blind spots.
        let mut alt = SVector::<f64, N>::zeros();
        for i in 0..n {
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            alt[i] = sign * (1.0 + i as f64 / (n as f64 - 1.0).max(1.0));
        }
        let y = self.solve(&alt);
        let alt_est = 2.0 * (0..n).map(|i| y[i].abs()).sum::<f64>() / (3.0 * n as f64);
        let inv_norm = est.max(alt_est);
        if !inv_norm.is_finite() || inv_norm == 0.0 {
            return 0.0;
        }
        1.0 / (anorm * inv_norm)
    }
}

/// Cholesky factor A = L Lᵀ of the leading n × n block of a symmetric positive definite matrix.
#[derive(Clone, Debug)]
pub struct Cholesky<const N: usize> {
    /// Row-major lower triangle.
    l: [[f64; N]; N],
    n: usize,
}

impl<const N: usize> Cholesky<N> {
    /// Factorizes the leading `n` × `n` block of `a` (only its lower triangle is read).
    pub fn new(a: &SMatrix<f64, N, N>, n: usize) -> Result<Self, FactorError> {
        if n > N {
            return Err(FactorError::TooLarge);
        }
        let mut l = padded_rows(a, n);
        for j in 0..N {
            let (done, rest) = l.split_at_mut(j);
            let row_j = &mut rest[0];
            for (k, row_k) in done.iter().enumerate() {
                row_j[k] = (row_j[k] - dot(&row_j[..k], &row_k[..k])) / row_k[k];
            }
            let d = row_j[j] - dot(&row_j[..j], &row_j[..j]);
            if !(d > 0.0 && d.is_finite()) {
                return Err(FactorError::NotPositiveDefinite);
            }
            row_j[j] = libm::sqrt(d);
        }
        Ok(Self { l, n })
    }

    /// Solves A x = b.
    pub fn solve(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let mut x = [0.0; N];
        for i in 0..N {
            let row = &self.l[i];
            let bi = if i < self.n { b[i] } else { 0.0 };
            x[i] = (bi - dot(&row[..i], &x[..i])) / row[i];
        }
        for i in (0..N).rev() {
            let row = &self.l[i];
            x[i] /= row[i];
            let xi = x[i];
            for (v, l) in x[..i].iter_mut().zip(&row[..i]) {
                *v -= l * xi;
            }
        }
        SVector::from(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lu_solves_and_estimates_condition() {
        // Leading 3 × 3 block of a 4 × 4 buffer; the rest is junk that must be ignored.
        let a = SMatrix::<f64, 4, 4>::from_row_slice(&[
            0.0, 2.0, 1.0, 9.0, //
            1.0, 1.0, 0.0, 9.0, //
            3.0, 0.0, 4.0, 9.0, //
            9.0, 9.0, 9.0, 9.0,
        ]);
        let lu = Lu::new(&a, 3).unwrap();
        let x_true = SVector::<f64, 4>::new(1.0, -2.0, 0.5, 0.0);
        let mut b = SVector::<f64, 4>::zeros();
        for r in 0..3 {
            for c in 0..3 {
                b[r] += a[(r, c)] * x_true[c];
            }
        }
        let x = lu.solve(&b);
        assert!((x - x_true).norm() < 1e-14);
        // Transpose solve.
        let mut bt = SVector::<f64, 4>::zeros();
        for r in 0..3 {
            for c in 0..3 {
                bt[r] += a[(c, r)] * x_true[c];
            }
        }
        assert!((lu.solve_transpose(&bt) - x_true).norm() < 1e-14);
        // Exact 1-norm condition from the explicit inverse.
        let m3 = a.fixed_view::<3, 3>(0, 0).into_owned();
        let inv = m3.try_inverse().unwrap();
        let exact = 1.0 / (norm1_3(&m3) * norm1_3(&inv));
        let est = lu.rcond(&a);
        assert!(
            est >= exact * 0.999 && est <= exact * 3.0 + 1e-15,
            "{est} vs {exact}"
        );
    }

    fn norm1_3(m: &SMatrix<f64, 3, 3>) -> f64 {
        (0..3)
            .map(|c| (0..3).map(|r| m[(r, c)].abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    #[test]
    fn lu_reports_singular() {
        let a = SMatrix::<f64, 2, 2>::from_row_slice(&[1.0, 2.0, 2.0, 4.0]);
        match Lu::new(&a, 2) {
            Err(FactorError::Singular) => {}
            Ok(lu) => assert!(lu.rcond(&a) < 1e-15),
            Err(e) => panic!("{e:?}"),
        }
    }

    #[test]
    fn cholesky_solves_spd() {
        let a =
            SMatrix::<f64, 3, 3>::from_row_slice(&[4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0]);
        let ch = Cholesky::new(&a, 3).unwrap();
        let x = SVector::<f64, 3>::new(0.3, -1.0, 2.0);
        assert!((ch.solve(&(a * x)) - x).norm() < 1e-14);
        let not_pd = SMatrix::<f64, 2, 2>::from_row_slice(&[1.0, 2.0, 2.0, 1.0]);
        assert_eq!(
            Cholesky::new(&not_pd, 2).unwrap_err(),
            FactorError::NotPositiveDefinite
        );
    }
}
