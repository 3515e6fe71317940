//! Dense kernels on the active n × n block of a fixed-capacity matrix: pivoted LU with its
//! reciprocal condition number, and Cholesky.
//!
//! The active size n changes with the configuration (7 speeds free-flying, 8 holding an object)
//! while the storage is N × N. The LU's loops over pivots and rows run to the run-time n, and its
//! row operations span the fixed width N, whose unused columns are zero: no run-time trimming in
//! the innermost loops, no work on unused rows. The Cholesky embeds the active block in an N × N
//! matrix padded with the identity, diag(A, I), and runs its loops to the compile-time N; the
//! padding changes neither the solution nor definiteness. No heap is touched.
//!
//! For the planar robot's capacity, N = 8, the LU's kernels (and the solve's equilibration)
//! run in the private module `fixed`: the same operations in the same order with every loop
//! bound a constant, so that the loop control is unrolled away, and a copy of each for the
//! robot's two sizes, 7 and 8, in which the masks on n fold too; any other capacity runs the
//! loops to n.

use nalgebra::{SMatrix, SVector};

/// The kernels of [`Lu`] for the planar robot's capacity, N = 8, every loop bound a constant
/// and the run-time size a mask: the same operations in the same order as the loops to n, so
/// the same bits (`the_fixed_kernels_give_the_bits_of_the_run_time_ones`), with the loop
/// control unrolled away.
pub(crate) mod fixed {
    use super::FactorError;

    pub(crate) type Rows8 = [[f64; 8]; 8];

    /// `a` as 8 × 8 rows when N is 8; `None` for any other capacity.
    #[inline(always)]
    pub(crate) fn rows8<const N: usize>(a: &mut [[f64; N]; N]) -> Option<&mut Rows8> {
        let (chunks, rest) = a.as_flattened_mut().as_chunks_mut::<8>();
        if !rest.is_empty() {
            return None;
        }
        <&mut Rows8>::try_from(chunks).ok()
    }

    #[inline(always)]
    pub(super) fn rows8_ref<const N: usize>(a: &[[f64; N]; N]) -> Option<&Rows8> {
        let (chunks, rest) = a.as_flattened().as_chunks::<8>();
        if !rest.is_empty() {
            return None;
        }
        <&Rows8>::try_from(chunks).ok()
    }

    #[inline(always)]
    pub(crate) fn array8<T>(a: &mut [T]) -> Option<&mut [T; 8]> {
        <&mut [T; 8]>::try_from(a).ok()
    }

    #[inline(always)]
    pub(crate) fn array8_ref<T>(a: &[T]) -> Option<&[T; 8]> {
        <&[T; 8]>::try_from(a).ok()
    }

    /// `f(n)`, inlined with n a constant for the ARL robot's two sizes (7 free-flying, 8
    /// holding an object): the kernels' masks on n then fold away.
    #[inline(always)]
    pub(crate) fn with_size<R>(n: usize, f: impl FnOnce(usize) -> R) -> R {
        match n {
            7 => f(7),
            8 => f(8),
            _ => f(n),
        }
    }

    /// [`super::Lu::factor`]'s elimination of the leading `n` × `n` block.
    ///
    /// The same operations on every entry that is read later: columns before K of rows K.. of
    /// U are zero (and are never read), and so are its columns from n on, so a swap moves U's
    /// columns K..n and L's columns ..K, and an update touches columns K + 1..n of the row.
    #[inline(always)]
    // The last step's row loops, `8..8`, are empty: nothing is below the last pivot.
    #[allow(clippy::reversed_empty_ranges)]
    pub(super) fn factor8(
        u: &mut Rows8,
        l: &mut Rows8,
        perm: &mut [usize; 8],
        inv_diag: &mut [f64; 8],
        n: usize,
    ) -> Result<(), FactorError> {
        macro_rules! eliminate {
            ($k:literal) => {{
                const K: usize = $k;
                if K >= n {
                    return Ok(());
                }
                let mut piv = K;
                let mut best = u[K][K].abs();
                for r in K + 1..8 {
                    if r >= n {
                        break;
                    }
                    let v = u[r][K].abs();
                    if v > best {
                        best = v;
                        piv = r;
                    }
                }
                if best == 0.0 || !best.is_finite() {
                    return Err(FactorError::Singular);
                }
                if piv != K {
                    // `& 7`: piv is a row K + 1..8 (the search's), and the mask spares the
                    // bounds checks, which the flight image may not carry.
                    let p = piv & 7;
                    for c in K..8 {
                        if c >= n {
                            break;
                        }
                        let t = u[K][c];
                        u[K][c] = u[p][c];
                        u[p][c] = t;
                    }
                    for c in 0..K {
                        let t = l[K][c];
                        l[K][c] = l[p][c];
                        l[p][c] = t;
                    }
                    perm.swap(K, p);
                }
                let (top, rest) = u.split_at_mut(K + 1);
                let pivot_row = &top[K];
                let inv = 1.0 / pivot_row[K];
                inv_diag[K] = inv;
                for (i, row) in rest.iter_mut().enumerate() {
                    let r = K + 1 + i;
                    if r >= n {
                        break;
                    }
                    let f = row[K] * inv;
                    if f != 0.0 {
                        l[r][K] = f;
                        for c in K + 1..8 {
                            if c >= n {
                                break;
                            }
                            row[c] -= f * pivot_row[c];
                        }
                        row[K] = 0.0;
                    }
                }
            }};
        }
        eliminate!(0);
        eliminate!(1);
        eliminate!(2);
        eliminate!(3);
        eliminate!(4);
        eliminate!(5);
        eliminate!(6);
        eliminate!(7);
        Ok(())
    }

    /// a · b, or +0 when a is ±0: `acc - skip_zero(a, b)` is `if a != 0 { acc - a b } else
    /// { acc }` for every acc and b (+0 subtracted leaves even −0 as it is), with no branch.
    #[inline(always)]
    pub(super) fn skip_zero(a: f64, b: f64) -> f64 {
        let keep = if a != 0.0 { u64::MAX } else { 0 };
        f64::from_bits((a * b).to_bits() & keep)
    }

    /// [`super::Lu::solve_as_with_rcond`]'s substitutions into `x` (zero on entry), row by row
    /// with constant bounds.
    #[inline(always)]
    // The first row's loop, `0..0`, is empty: nothing is before it.
    #[allow(clippy::reversed_empty_ranges)]
    pub(super) fn solve8(
        u: &Rows8,
        l: &Rows8,
        perm: &[usize; 8],
        inv_diag: &[f64; 8],
        n: usize,
        b: &[f64; 8],
        x: &mut [f64; 8],
    ) {
        macro_rules! forward {
            ($i:literal) => {{
                const I: usize = $i;
                if I < n {
                    // `& 7`: perm is a permutation of 0..8, and the mask spares a bounds check.
                    let mut acc = b[perm[I] & 7];
                    for j in 0..I {
                        acc -= skip_zero(l[I][j], x[j]);
                    }
                    x[I] = acc;
                }
            }};
        }
        macro_rules! back {
            ($i:literal) => {{
                const I: usize = $i;
                if I < n {
                    let mut acc = x[I];
                    for j in (I + 1..8).rev() {
                        if j < n {
                            acc -= skip_zero(u[I][j], x[j]);
                        }
                    }
                    x[I] = acc * inv_diag[I];
                }
            }};
        }
        forward!(0);
        forward!(1);
        forward!(2);
        forward!(3);
        forward!(4);
        forward!(5);
        forward!(6);
        forward!(7);
        back!(7);
        back!(6);
        back!(5);
        back!(4);
        back!(3);
        back!(2);
        back!(1);
        back!(0);
    }

    /// The row equilibration of `AugmentedJacobian::equilibrate_into`: the leading `rows` ×
    /// `cols` block of the column-major `j` into `out` (zero on entry) as rows scaled to a
    /// max-norm of 1, their reciprocal scales, whether a row is zero, and the scaled 1-norm.
    #[inline(always)]
    pub(crate) fn equilibrate8(
        j: &[f64; 64],
        rows: usize,
        cols: usize,
        out: &mut Rows8,
        scale: &mut [f64; 8],
    ) -> (bool, f64) {
        for (r, (row, s)) in out.iter_mut().zip(scale.iter_mut()).enumerate() {
            if r >= rows {
                break;
            }
            let mut m = 0.0f64;
            for (c, v) in row.iter_mut().enumerate() {
                if c >= cols {
                    break;
                }
                *v = j[c * 8 + r];
                let a = v.abs();
                m = if a > m { a } else { m };
            }
            *s = m;
        }
        let mut zero_row = false;
        let mut col_sums = [0.0; 8];
        for (r, (row, s)) in out.iter_mut().zip(scale.iter_mut()).enumerate() {
            if r >= rows {
                break;
            }
            zero_row |= *s == 0.0;
            *s = if *s > 0.0 { 1.0 / *s } else { 0.0 };
            for (v, sum) in row.iter_mut().zip(col_sums.iter_mut()).take(cols) {
                *v *= *s;
                *sum += v.abs();
            }
        }
        (zero_row, super::max_keeping_nan(col_sums.iter().take(cols)))
    }

    /// [`super::Lu::inverse_norm_bound`].
    #[inline(always)]
    pub(super) fn bound8(u: &Rows8, l: &Rows8, inv_diag: &[f64; 8], n: usize) -> f64 {
        let mut y = [1.0; 8];
        for i in 0..8 {
            if i >= n {
                break;
            }
            let yi = y[i] * inv_diag[i].abs();
            y[i] = yi;
            for j in 0..8 {
                if j > i && j < n {
                    y[j] += u[i][j].abs() * yi;
                }
            }
        }
        for i in (1..8).rev() {
            if i >= n {
                continue;
            }
            let zi = y[i];
            for j in 0..8 {
                if j >= i {
                    break;
                }
                y[j] += l[i][j].abs() * zi;
            }
        }
        let bound = super::max_keeping_nan(y.iter().take(n));
        if bound.is_finite() {
            bound
        } else {
            f64::INFINITY
        }
    }
}

/// An LU factorization P A = L U with partial (row) pivoting, of the leading n × n block.
///
/// L and U are kept apart, row-major, each zero outside its triangle and outside the active
/// block: the elimination then updates whole rows of the fixed width N, with no run-time
/// trimming of the loops, and entries already eliminated stay exactly zero.
#[derive(Clone, Debug)]
pub struct Lu<const N: usize> {
    /// U, upper triangle of the active block; zero elsewhere.
    u: [[f64; N]; N],
    /// L's multipliers, strictly lower triangle of the active block (the unit diagonal implied).
    l: [[f64; N]; N],
    /// 1 / u_ii, for the multipliers and the inverse.
    inv_diag: [f64; N],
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

impl core::fmt::Display for FactorError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            FactorError::Singular => "the matrix is singular to working precision",
            FactorError::NotPositiveDefinite => "the matrix is not positive definite",
            FactorError::TooLarge => "the matrix is larger than the factorization's capacity",
        })
    }
}

impl core::error::Error for FactorError {}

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

/// The largest of the nonnegative `values` (0 for none), NaN if one of them is NaN.
///
/// A maximum alone (`if v <= max { max } else { v }`) loses a NaN to any later value it is then
/// compared with; the values' sum keeps it (they are ≥ 0, so it is NaN exactly when one is).
#[inline(always)]
pub(crate) fn max_keeping_nan<'a>(values: impl Iterator<Item = &'a f64>) -> f64 {
    let (mut max, mut total) = (0.0f64, 0.0f64);
    for &v in values {
        max = if v <= max { max } else { v };
        total += v;
    }
    if total.is_nan() { total } else { max }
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
        let mut f = Self::empty();
        for (i, row) in f.u.iter_mut().enumerate().take(n) {
            for (j, v) in row.iter_mut().enumerate().take(n) {
                *v = a[(i, j)];
            }
        }
        f.factor(n)?;
        Ok(f)
    }

    /// Factorizes diag(A, I) given row-major with A the leading `n` × `n` block. The padding is
    /// not read: the factors of diag(A, I) are diag(L, I), diag(U, I).
    pub fn from_padded_rows(rows: [[f64; N]; N], n: usize) -> Result<Self, FactorError> {
        Self::from_rows(rows, n)
    }

    /// Factorizes the leading `n` × `n` block of the row-major `rows`; the rest is not read.
    pub fn from_rows(rows: [[f64; N]; N], n: usize) -> Result<Self, FactorError> {
        if n > N {
            return Err(FactorError::TooLarge);
        }
        let mut f = Self::empty();
        for (dst, src) in f.u.iter_mut().zip(&rows).take(n) {
            dst[..n].copy_from_slice(&src[..n]);
        }
        f.factor(n)?;
        Ok(f)
    }

    /// Zeroed storage for a factorization, to be filled through [`Self::rows_mut`] and factored
    /// in place by [`Self::factor`]: no N × N copies on the way.
    pub(crate) const fn empty() -> Self {
        Self {
            u: [[0.0; N]; N],
            l: [[0.0; N]; N],
            inv_diag: [1.0; N],
            perm: [0; N],
            n: 0,
        }
    }

    /// The row-major storage whose leading n × n block [`Self::factor`] factors; the rest of
    /// each of the first n rows must stay zero.
    pub(crate) fn rows_mut(&mut self) -> &mut [[f64; N]; N] {
        &mut self.u
    }

    /// Factorizes the leading `n` × `n` block of the storage in place: right-looking
    /// elimination, multipliers by the reciprocal pivot (as LAPACK's dgetf2), zero multipliers
    /// skipped (as the reference BLAS does).
    #[inline]
    pub(crate) fn factor(&mut self, n: usize) -> Result<(), FactorError> {
        if n > N {
            return Err(FactorError::TooLarge);
        }
        self.n = n;
        for (i, p) in self.perm.iter_mut().enumerate() {
            *p = i;
        }
        if let (Some(u), Some(l), Some(perm), Some(inv_diag)) = (
            fixed::rows8(&mut self.u),
            fixed::rows8(&mut self.l),
            fixed::array8(&mut self.perm),
            fixed::array8(&mut self.inv_diag),
        ) {
            return fixed::with_size(n, |n| fixed::factor8(u, l, perm, inv_diag, n));
        }
        for k in 0..n {
            let mut piv = k;
            let mut best = self.u[k][k].abs();
            for r in k + 1..n {
                let v = self.u[r][k].abs();
                if v > best {
                    best = v;
                    piv = r;
                }
            }
            if best == 0.0 || !best.is_finite() {
                return Err(FactorError::Singular);
            }
            if piv != k {
                self.u.swap(k, piv);
                self.l.swap(k, piv);
                self.perm.swap(k, piv);
            }
            let pivot_row = self.u[k];
            let inv = 1.0 / pivot_row[k];
            self.inv_diag[k] = inv;
            for r in k + 1..n {
                let row = &mut self.u[r];
                let f = row[k] * inv;
                if f != 0.0 {
                    self.l[r][k] = f;
                    // Columns before k are zero in the pivot row: the whole row is updated.
                    for (x, y) in row.iter_mut().zip(&pivot_row) {
                        *x -= f * y;
                    }
                    row[k] = 0.0;
                }
            }
        }
        Ok(())
    }

    /// Active size n.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Solves A x = b; entries n.. of x are zero.
    pub fn solve(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let n = self.n;
        let mut x = [0.0; N];
        for i in 0..n {
            x[i] = b[self.perm[i]] - dot(&self.l[i][..i], &x[..i]);
        }
        for i in (0..n).rev() {
            let row = &self.u[i];
            x[i] = (x[i] - dot(&row[i + 1..n], &x[i + 1..n])) / row[i];
        }
        SVector::from(x)
    }

    /// Solves Aᵀ x = b; entries n.. of x are zero.
    pub fn solve_transpose(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let n = self.n;
        // Aᵀ = Uᵀ Lᵀ P: solve Uᵀ w = b, Lᵀ z = w (row sweeps), then x = Pᵀ z.
        let mut w = [0.0; N];
        w[..n].copy_from_slice(&b.as_slice()[..n]);
        for i in 0..n {
            let row = &self.u[i];
            w[i] /= row[i];
            let wi = w[i];
            for (x, u) in w[i + 1..n].iter_mut().zip(&row[i + 1..n]) {
                *x -= u * wi;
            }
        }
        for i in (1..n).rev() {
            let wi = w[i];
            for (x, l) in w[..i].iter_mut().zip(&self.l[i][..i]) {
                *x -= l * wi;
            }
        }
        let mut x = SVector::<f64, N>::zeros();
        for i in 0..n {
            x[self.perm[i]] = w[i];
        }
        x
    }

    /// Solves A x = b by the operations of [`Self::solve_and_rcond`] in the same order, so to the
    /// same bits, without carrying A⁻¹ along: O(n²) instead of O(n³).
    pub fn solve_as_with_rcond(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let n = self.n;
        let mut x = [0.0; N];
        if n > N {
            return SVector::from(x);
        }
        if let (Some(u), Some(l), Some(perm), Some(inv_diag), Some(b8), Some(x8)) = (
            fixed::rows8_ref(&self.u),
            fixed::rows8_ref(&self.l),
            fixed::array8_ref(&self.perm),
            fixed::array8_ref(&self.inv_diag),
            fixed::array8_ref(b.as_slice()),
            fixed::array8(x.as_mut_slice()),
        ) {
            fixed::with_size(n, |n| fixed::solve8(u, l, perm, inv_diag, n, b8, x8));
            return SVector::from(x);
        }
        for i in 0..n {
            let p = self.perm[i];
            if p >= N {
                break;
            }
            let mut acc = b[p];
            for (&l, &xj) in self.l[i][..i].iter().zip(&x[..i]) {
                if l != 0.0 {
                    acc -= l * xj;
                }
            }
            x[i] = acc;
        }
        for i in (0..n).rev() {
            let u = &self.u[i];
            let mut acc = x[i];
            for (&uij, &xv) in u[i + 1..n].iter().zip(&x[i + 1..n]).rev() {
                if uij != 0.0 {
                    acc -= uij * xv;
                }
            }
            x[i] = acc * self.inv_diag[i];
        }
        SVector::from(x)
    }

    /// An upper bound on ‖A⁻¹‖₁ from the factors, in O(n²): ∞ if a factor is not finite.
    ///
    /// With M(T) the comparison matrix of a triangle T (|tᵢᵢ| on the diagonal, −|tᵢⱼ| off it),
    /// |T⁻¹| ≤ M(T)⁻¹ entry by entry (Higham, *Accuracy and Stability of Numerical Algorithms*,
    /// 2nd ed., §8.2), so ‖A⁻¹‖₁ = ‖U⁻¹ L⁻¹ P‖₁ ≤ ‖M(U)⁻¹ M(L)⁻¹‖₁, and as both inverses are
    /// nonnegative that norm is the largest entry of zᵀ = eᵀ M(U)⁻¹ M(L)⁻¹: two triangular
    /// solves of sums of nonnegative terms (relative rounding below 2n·u).
    pub fn inverse_norm_bound(&self) -> f64 {
        let n = self.n;
        if n > N {
            return f64::INFINITY;
        }
        if let (Some(u), Some(l), Some(inv_diag)) = (
            fixed::rows8_ref(&self.u),
            fixed::rows8_ref(&self.l),
            fixed::array8_ref(&self.inv_diag),
        ) {
            return fixed::with_size(n, |n| fixed::bound8(u, l, inv_diag, n));
        }
        // M(U)ᵀ y = e, by rows of U: yᵢ = accᵢ / |uᵢᵢ|, then accⱼ += |uᵢⱼ| yᵢ for j > i.
        let mut y = [1.0; N];
        for i in 0..n {
            let u = &self.u[i];
            let yi = y[i] * self.inv_diag[i].abs();
            y[i] = yi;
            for (a, &uij) in y[i + 1..n].iter_mut().zip(&u[i + 1..n]) {
                *a += uij.abs() * yi;
            }
        }
        // M(L)ᵀ z = y (unit diagonal), by rows of L from the last: accⱼ += |lᵢⱼ| zᵢ for j < i.
        for i in (1..n).rev() {
            let zi = y[i];
            for (a, &lij) in y[..i].iter_mut().zip(&self.l[i][..i]) {
                *a += lij.abs() * zi;
            }
        }
        let bound = max_keeping_nan(y.iter().take(n));
        if bound.is_finite() {
            bound
        } else {
            f64::INFINITY
        }
    }

    /// The reciprocal 1-norm condition number 1 / (‖A‖₁ ‖A⁻¹‖₁) of the factored matrix `a`;
    /// zero means singular. See [`Self::solve_and_rcond`].
    pub fn rcond(&self, a: &SMatrix<f64, N, N>) -> f64 {
        self.rcond_with_norm(norm1(a, self.n))
    }

    /// As [`Self::rcond`], given ‖A‖₁ of the factored matrix.
    pub fn rcond_with_norm(&self, anorm: f64) -> f64 {
        self.solve_and_rcond(&SVector::zeros(), anorm).1
    }

    /// Solves A x = b and gives the reciprocal 1-norm condition number 1 / (‖A‖₁ ‖A⁻¹‖₁),
    /// given ‖A‖₁ of the factored matrix. Zero means singular.
    ///
    /// ‖A⁻¹‖₁, the largest column sum of |A⁻¹|, is not estimated but computed from the factors:
    /// the substitutions that solve for x carry the n columns of A⁻¹ = U⁻¹ L⁻¹ P along, one
    /// fixed-width row operation per entry of L and U. That is O(n³) like the factorization,
    /// but one pass with no solve waiting on another, which for n ≤ 8 is quicker than the four
    /// to six sequential triangular solves of Hager's estimator (LAPACK's dgecon). It is exact
    /// up to rounding, which grows like κ₁ u and only matters for matrices refused anyway; being
    /// exact it is never above the estimate, which can miss the largest column of A⁻¹.
    pub fn solve_and_rcond(&self, b: &SVector<f64, N>, anorm: f64) -> (SVector<f64, N>, f64) {
        let n = self.n;
        // Never so (`factor` refuses n > N): the guard only lets the optimiser see it.
        if n > N {
            return (SVector::zeros(), 0.0);
        }
        // Forward: [y | Y] = L⁻¹ P [b | I]. Each row is built in a local array indexed only by
        // constants, which the compiler keeps in registers.
        let mut inv = [[0.0; N]; N];
        let mut x = [0.0; N];
        for i in 0..n {
            let p = self.perm[i];
            // A permutation of 0..N: the guard only lets the optimiser drop the bounds checks.
            if p >= N {
                break;
            }
            let mut row = [0.0; N];
            let mut acc = b[p];
            for ((&l, yj), &xj) in self.l[i][..i].iter().zip(&inv[..i]).zip(&x[..i]) {
                if l != 0.0 {
                    acc -= l * xj;
                    for (v, w) in row.iter_mut().zip(yj) {
                        *v -= l * w;
                    }
                }
            }
            x[i] = acc;
            inv[i] = row;
            inv[i][p] += 1.0;
        }
        // Back: [x | A⁻¹] = U⁻¹ [y | Y], with the column sums of |A⁻¹| on the way.
        let mut col_sums = [0.0; N];
        for i in (0..n).rev() {
            let u = &self.u[i];
            let mut row = inv[i];
            let mut acc = x[i];
            // Last-finished row last: only its term waits for it.
            for ((&uij, xj), &xv) in u[i + 1..n]
                .iter()
                .zip(&inv[i + 1..n])
                .zip(&x[i + 1..n])
                .rev()
            {
                if uij != 0.0 {
                    acc -= uij * xv;
                    for (v, w) in row.iter_mut().zip(xj) {
                        *v -= uij * w;
                    }
                }
            }
            let d = self.inv_diag[i];
            x[i] = acc * d;
            for (v, s) in row.iter_mut().zip(col_sums.iter_mut()) {
                *v *= d;
                *s += v.abs();
            }
            inv[i] = row;
        }
        let x = SVector::from(x);
        if n == 0 {
            return (x, 1.0);
        }
        let inv_norm = max_keeping_nan(col_sums.iter().take(n));
        if anorm == 0.0 || !anorm.is_finite() || !inv_norm.is_finite() || inv_norm == 0.0 {
            return (x, 0.0);
        }
        (x, 1.0 / (anorm * inv_norm))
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
    fn the_exact_reciprocal_condition_is_zero_for_a_bad_norm_or_a_non_finite_inverse() {
        let a = SMatrix::<f64, 2, 2>::from_row_slice(&[2.0, 1.0, 1.0, 3.0]);
        let lu = Lu::new(&a, 2).unwrap();
        // ‖A‖₁ = 4, ‖A⁻¹‖₁ = 4/5: 1/κ₁ = 5/16.
        assert!((lu.rcond_with_norm(4.0) - 5.0 / 16.0).abs() < 1e-15);
        for bad in [0.0, f64::NAN, f64::INFINITY] {
            assert_eq!(lu.rcond_with_norm(bad), 0.0, "‖A‖₁ = {bad}");
        }
        // The last pivot is subnormal: factored, but 1/u₁₁ overflows, and A⁻¹'s row from it is
        // (∞, ∞ × 0 = NaN), so that neither column sum is finite.
        let tiny = SMatrix::<f64, 2, 2>::from_row_slice(&[0.0, 1e-320, 1.0, 0.0]);
        let lu = Lu::new(&tiny, 2).unwrap();
        assert_eq!(lu.rcond_with_norm(1.0), 0.0);
    }

    #[test]
    fn the_maximum_keeps_a_nan_wherever_it_stands() {
        assert_eq!(max_keeping_nan([].iter()), 0.0);
        let values = [0.5, 3.0, 0.0, 2.0, 1e300, 7.0];
        assert_eq!(max_keeping_nan(values.iter()), 1e300);
        assert_eq!(max_keeping_nan(values[..4].iter()), 3.0);
        for i in 0..values.len() {
            let mut v = values;
            v[i] = f64::NAN;
            assert!(max_keeping_nan(v.iter()).is_nan(), "NaN at {i}");
            v[i] = f64::INFINITY;
            assert_eq!(max_keeping_nan(v.iter()), f64::INFINITY, "∞ at {i}");
        }
        // Finite values whose sum overflows: the maximum is still theirs.
        assert_eq!(max_keeping_nan([f64::MAX, f64::MAX].iter()), f64::MAX);
    }

    #[test]
    fn skip_zero_subtracts_as_the_branch_does() {
        let special = [
            0.0,
            -0.0,
            1.5,
            -2.25,
            5e-324,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for a in special {
            for b in special {
                for acc in special {
                    let branch = if a != 0.0 { acc - a * b } else { acc };
                    let masked = acc - fixed::skip_zero(a, b);
                    assert!(
                        masked.to_bits() == branch.to_bits() || masked.is_nan() && branch.is_nan(),
                        "a {a:e}, b {b:e}, acc {acc:e}: {masked:e} against {branch:e}"
                    );
                }
            }
        }
    }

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
        // Computed from the factors, not estimated: equal to rounding, with the same solution.
        assert!((est / exact - 1.0).abs() < 1e-12, "{est} vs {exact}");
        let (x2, rc) = lu.solve_and_rcond(&b, norm1_3(&m3));
        assert!((x2 - x_true).norm() < 1e-14);
        assert_eq!(rc, est);
    }

    fn norm1_3(m: &SMatrix<f64, 3, 3>) -> f64 {
        (0..3)
            .map(|c| (0..3).map(|r| m[(r, c)].abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    /// A seeded stream in [−1, 1) (SplitMix64).
    fn draws(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            2.0 * (((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64) - 1.0
        }
    }

    /// The O(n²) solve gives the O(n³) one's x to the bit, and the bound on ‖A⁻¹‖₁ is never
    /// below the exact norm from the inverse, on matrices from well to badly conditioned.
    #[test]
    fn bound_and_plain_solve_agree_with_the_exact_figures() {
        let mut d = draws(26);
        let (mut worst_ratio, mut best_ratio) = (1.0f64, f64::INFINITY);
        for case in 0..2000 {
            let n = 1 + case % 8;
            let mut a = SMatrix::<f64, 8, 8>::zeros();
            for r in 0..n {
                for c in 0..n {
                    // Sparse like J^S, some rows nearly dependent.
                    a[(r, c)] = if d() > 0.6 { 0.0 } else { d() };
                }
            }
            if n > 1 && case % 3 == 0 {
                let eps = 10f64.powi(-((case % 13) as i32));
                for c in 0..n {
                    a[(n - 1, c)] = a[(0, c)] + eps * d();
                }
            }
            let Ok(lu) = Lu::new(&a, n) else { continue };
            let mut b = SVector::<f64, 8>::zeros();
            for i in 0..n {
                b[i] = d();
            }
            let anorm = norm1(&a, n);
            let (x, rcond) = lu.solve_and_rcond(&b, anorm);
            let y = lu.solve_as_with_rcond(&b);
            for i in 0..8 {
                assert_eq!(x[i].to_bits(), y[i].to_bits(), "case {case} x[{i}]");
            }
            if rcond > 0.0 {
                let exact = 1.0 / (anorm * rcond);
                let bound = lu.inverse_norm_bound();
                assert!(
                    bound >= exact * (1.0 - 1e-12),
                    "case {case}: {bound} < {exact}"
                );
                worst_ratio = worst_ratio.max(bound / exact);
                best_ratio = best_ratio.min(bound / exact);
            }
        }
        // How loose the bound is on these matrices (printed for the docs).
        std::println!("‖A⁻¹‖₁ bound / exact: {best_ratio:.3} to {worst_ratio:.3e}");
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
