//! Dense kernels on the active n × n block of a fixed-capacity matrix: pivoted LU with a
//! condition estimate, and Cholesky.
//!
//! nalgebra's decompositions take ownership of a matrix of the full static size; the active size
//! here changes with the configuration (7 speeds free-flying, 8 holding an object), so these work
//! in place on the leading block and never touch the heap.

use nalgebra::{SMatrix, SVector};

/// An LU factorization P A = L U with partial (row) pivoting, of the leading n × n block.
#[derive(Clone, Debug)]
pub struct Lu<const N: usize> {
    lu: SMatrix<f64, N, N>,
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
        let mut s = 0.0;
        for r in 0..n {
            s += a[(r, c)].abs();
        }
        if s > best || s.is_nan() {
            best = s;
        }
    }
    best
}

impl<const N: usize> Lu<N> {
    /// Factorizes the leading `n` × `n` block of `a`.
    pub fn new(a: &SMatrix<f64, N, N>, n: usize) -> Result<Self, FactorError> {
        if n > N {
            return Err(FactorError::TooLarge);
        }
        let mut lu = *a;
        let mut perm = [0usize; N];
        for (i, p) in perm.iter_mut().enumerate() {
            *p = i;
        }
        for k in 0..n {
            let mut piv = k;
            let mut best = lu[(k, k)].abs();
            for r in k + 1..n {
                let v = lu[(r, k)].abs();
                if v > best {
                    best = v;
                    piv = r;
                }
            }
            if best == 0.0 || !best.is_finite() {
                return Err(FactorError::Singular);
            }
            if piv != k {
                lu.swap_rows(k, piv);
                perm.swap(k, piv);
            }
            let d = lu[(k, k)];
            for r in k + 1..n {
                let f = lu[(r, k)] / d;
                lu[(r, k)] = f;
                if f != 0.0 {
                    for c in k + 1..n {
                        lu[(r, c)] -= f * lu[(k, c)];
                    }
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
        let n = self.n;
        let mut x = SVector::<f64, N>::zeros();
        for i in 0..n {
            let mut s = b[self.perm[i]];
            for k in 0..i {
                s -= self.lu[(i, k)] * x[k];
            }
            x[i] = s;
        }
        for i in (0..n).rev() {
            let mut s = x[i];
            for k in i + 1..n {
                s -= self.lu[(i, k)] * x[k];
            }
            x[i] = s / self.lu[(i, i)];
        }
        x
    }

    /// Solves Aᵀ x = b.
    pub fn solve_transpose(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let n = self.n;
        // Aᵀ = Uᵀ Lᵀ P: solve Uᵀ w = b, Lᵀ z = w, then x = Pᵀ z.
        let mut w = SVector::<f64, N>::zeros();
        for i in 0..n {
            let mut s = b[i];
            for k in 0..i {
                s -= self.lu[(k, i)] * w[k];
            }
            w[i] = s / self.lu[(i, i)];
        }
        for i in (0..n).rev() {
            let mut s = w[i];
            for k in i + 1..n {
                s -= self.lu[(k, i)] * w[k];
            }
            w[i] = s;
        }
        let mut x = SVector::<f64, N>::zeros();
        for i in 0..n {
            x[self.perm[i]] = w[i];
        }
        x
    }

    /// Estimate of the reciprocal 1-norm condition number 1 / (‖A‖₁ ‖A⁻¹‖₁) of the factored
    /// matrix `a` (Hager's method as refined by Higham: a few solves, O(n²)). Zero means singular.
    pub fn rcond(&self, a: &SMatrix<f64, N, N>) -> f64 {
        let n = self.n;
        if n == 0 {
            return 1.0;
        }
        let anorm = norm1(a, n);
        if anorm == 0.0 || !anorm.is_finite() {
            return 0.0;
        }
        let mut x = SVector::<f64, N>::zeros();
        for i in 0..n {
            x[i] = 1.0 / n as f64;
        }
        let mut est = 0.0;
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
    l: SMatrix<f64, N, N>,
    n: usize,
}

impl<const N: usize> Cholesky<N> {
    /// Factorizes the leading `n` × `n` block of `a` (only its lower triangle is read).
    pub fn new(a: &SMatrix<f64, N, N>, n: usize) -> Result<Self, FactorError> {
        if n > N {
            return Err(FactorError::TooLarge);
        }
        let mut l = SMatrix::<f64, N, N>::zeros();
        for j in 0..n {
            let mut d = a[(j, j)];
            for k in 0..j {
                d -= l[(j, k)] * l[(j, k)];
            }
            if !(d > 0.0 && d.is_finite()) {
                return Err(FactorError::NotPositiveDefinite);
            }
            let d = libm::sqrt(d);
            l[(j, j)] = d;
            for i in j + 1..n {
                let mut s = a[(i, j)];
                for k in 0..j {
                    s -= l[(i, k)] * l[(j, k)];
                }
                l[(i, j)] = s / d;
            }
        }
        Ok(Self { l, n })
    }

    /// Solves A x = b.
    pub fn solve(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let n = self.n;
        let mut x = SVector::<f64, N>::zeros();
        for i in 0..n {
            let mut s = b[i];
            for k in 0..i {
                s -= self.l[(i, k)] * x[k];
            }
            x[i] = s / self.l[(i, i)];
        }
        for i in (0..n).rev() {
            let mut s = x[i];
            for k in i + 1..n {
                s -= self.l[(k, i)] * x[k];
            }
            x[i] = s / self.l[(i, i)];
        }
        x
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
