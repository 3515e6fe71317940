//! The augmented Jacobian J^S and the joint-acceleration solution (paper §3).
//!
//! J^S = [J; J^L; J^H; J^C] stacks endpoint rows, momentum rows and closure rows;
//! a^S = [a^endpoint; ΣF^ext; ΣT^ext + Σ(r^ext − r*)×F^ext; 0] and
//! u̇ = (J^S)⁻¹ (a^S − J̇^S u), with J̇^S u the bias b^S of the rows.

use nalgebra::{SMatrix, SVector};

use crate::kinematics::Kinematics;
use crate::linalg::{Cholesky, FactorError, Lu, fixed, max_keeping_nan};
use crate::model::Model;
use crate::rows::{MomentumTerms, Objective, RowError, write_objective_with};

/// Smallest reciprocal condition number [`AugmentedJacobian::solve`] accepts by default.
pub const DEFAULT_MIN_RCOND: f64 = 1e-9;

/// How far the O(n²) bound on 1/κ₁ must clear a limit for a solve to decide on it rather than
/// on the exact figure: 10 %, against rounding some n·u relative. (2 until issue 26's third
/// round; the ARL robot's J^S in station keeping has the bound at 2.5e-3 to 5.7e-3, below
/// twice the arm law's 2e-3 at times.)
pub const BOUND_MARGIN: f64 = 1.1;

/// Why the joint accelerations could not be solved for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SolveError {
    /// J^S is not square: the objectives do not pin down every generalized speed.
    NotSquare {
        /// Rows.
        rows: usize,
        /// Generalized speeds.
        cols: usize,
    },
    /// J^S is singular or too ill-conditioned (an arm stretched out, an object at the edge of
    /// reach). `rcond` is 1/κ₁ of the row-equilibrated matrix, from its LU factors (0 when
    /// exactly singular).
    Singular {
        /// Reciprocal condition number 1/κ₁.
        rcond: f64,
    },
    /// The targets or the state hold a NaN or an infinity.
    NonFinite,
    /// Damped least squares needs a positive, finite damping.
    BadDamping,
}

impl core::fmt::Display for SolveError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            SolveError::NotSquare { rows, cols } => write!(
                f,
                "the augmented Jacobian has {rows} rows for {cols} generalized speeds: the \
                 objectives do not pin down every speed"
            ),
            SolveError::Singular { rcond } => write!(
                f,
                "the augmented Jacobian is singular or too ill-conditioned (1/κ₁ = {rcond:e})"
            ),
            SolveError::NonFinite => write!(f, "a target or the state is not finite"),
            SolveError::BadDamping => {
                write!(f, "damped least squares needs a positive, finite damping")
            }
        }
    }
}

impl core::error::Error for SolveError {}

/// The reciprocal condition a solve decided on ([`AugmentedJacobian::solve_with_conditioning`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Conditioning {
    /// 1/κ₁ of the row-equilibrated J^S if `exact`, else a proven lower bound on it (the exact
    /// figure is at least this; up to about 600 times it on the ARL robot's J^S).
    pub rcond: f64,
    /// `rcond` is the exact figure, computed because the bound did not clear the limit by
    /// [`BOUND_MARGIN`].
    pub exact: bool,
}

/// Row-equilibrated J^S: row-major in the leading rows × cols block (the rest zero), and the
/// row scales.
struct Equilibrated<const N: usize> {
    rows: [[f64; N]; N],
    scale: [f64; N],
}

/// J^S and its bias b^S = J̇^S u at one state, for a list of objectives.
#[derive(Clone, Debug)]
pub struct AugmentedJacobian<const N: usize> {
    /// J^S, `rows` × `cols` leading block.
    pub j: SMatrix<f64, N, N>,
    /// b^S = J̇^S u, first `rows` entries.
    pub bias: SVector<f64, N>,
    rows: usize,
    cols: usize,
}

impl<const N: usize> AugmentedJacobian<N> {
    /// Stacks the rows of `objectives`, in order, at the state of `kin`.
    pub fn assemble(
        model: &Model<N>,
        kin: &Kinematics<N>,
        objectives: &[Objective],
    ) -> Result<Self, RowError> {
        let mut js = Self::empty();
        js.assemble_in(model, kin, objectives)?;
        Ok(js)
    }

    /// No rows and no speeds: storage for [`Self::assemble_in`].
    pub fn empty() -> Self {
        Self {
            j: SMatrix::zeros(),
            bias: SVector::zeros(),
            rows: 0,
            cols: 0,
        }
    }

    /// As [`Self::assemble`], in `self`'s storage, whose rows it replaces; on an error `self`
    /// is left with no rows. The flight's step builds J^S this way in its own frame: a
    /// `Result<Self, _>` costs two N × N copies on the way out (one into the `Ok`, one out of
    /// it).
    pub fn assemble_in(
        &mut self,
        model: &Model<N>,
        kin: &Kinematics<N>,
        objectives: &[Objective],
    ) -> Result<(), RowError> {
        // Slices: nalgebra's `fill` goes element by element.
        self.j.as_mut_slice().fill(0.0);
        self.bias.as_mut_slice().fill(0.0);
        // No rows until every objective is written.
        (self.rows, self.cols) = (0, 0);
        let mut terms = MomentumTerms::new();
        let mut rows = 0;
        for &o in objectives {
            write_objective_with(model, kin, o, rows, &mut self.j, &mut self.bias, &mut terms)?;
            rows += o.rows();
        }
        (self.rows, self.cols) = (rows, model.dofs());
        Ok(())
    }

    /// J^S and b^S built elsewhere (the spatial rows of [`crate::spatial::rows`]): `rows` ×
    /// `cols` leading blocks of `j` and `bias`, the rest ignored. `None` if either exceeds `N`.
    pub fn from_parts(
        j: SMatrix<f64, N, N>,
        bias: SVector<f64, N>,
        rows: usize,
        cols: usize,
    ) -> Option<Self> {
        (rows <= N && cols <= N).then_some(Self {
            j,
            bias,
            rows,
            cols,
        })
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of generalized speeds.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The objectives' values J^S u̇ + b^S for given accelerations `udot`.
    pub fn evaluate(&self, udot: &SVector<f64, N>) -> SVector<f64, N> {
        let mut a = self.bias;
        for r in 0..self.rows {
            for c in 0..self.cols {
                a[r] += self.j[(r, c)] * udot[c];
            }
        }
        a
    }

    /// Rows scaled to unit max-norm (units differ row to row: m/s², N, N·m), written row-major
    /// into the leading rows × cols block of `rows`; returns the scales and the scaled matrix's
    /// 1-norm.
    #[inline]
    fn equilibrate_into(&self, rows: &mut [[f64; N]; N]) -> Result<([f64; N], f64), SolveError> {
        let (n_r, n_c) = (self.rows, self.cols);
        let j = &self.j;
        let mut scale = [0.0f64; N];
        let (zero_row, norm) = if let (Some(j8), Some(rows8), Some(scale8)) = (
            <&[f64; 64]>::try_from(j.as_slice()).ok(),
            fixed::rows8(rows),
            fixed::array8(scale.as_mut_slice()),
        ) {
            if n_r == n_c {
                fixed::with_size(n_r, |n| fixed::equilibrate8(j8, n, n, rows8, scale8))
            } else {
                fixed::equilibrate8(j8, n_r, n_c, rows8, scale8)
            }
        } else {
            equilibrate_loops(j, n_r, n_c, rows, &mut scale)
        };
        // The scaled 1-norm is NaN exactly when an entry is NaN or ∞.
        if norm.is_nan() {
            return Err(SolveError::NonFinite);
        }
        if zero_row {
            return Err(SolveError::Singular { rcond: 0.0 });
        }
        Ok((scale, norm))
    }

    /// The equilibrated J^S with its scales, for damped least squares.
    fn equilibrated(&self) -> Result<Equilibrated<N>, SolveError> {
        let mut rows = [[0.0; N]; N];
        let (scale, _) = self.equilibrate_into(&mut rows)?;
        Ok(Equilibrated { rows, scale })
    }

    /// LU-factors the equilibrated J^S into `lu`; returns the row scales and the scaled matrix's
    /// 1-norm.
    #[inline]
    fn factor_into(&self, lu: &mut Lu<N>) -> Result<([f64; N], f64), SolveError> {
        if self.rows != self.cols {
            return Err(SolveError::NotSquare {
                rows: self.rows,
                cols: self.cols,
            });
        }
        let (scale, norm) = self.equilibrate_into(lu.rows_mut())?;
        lu.factor(self.rows)
            .map_err(|_| SolveError::Singular { rcond: 0.0 })?;
        Ok((scale, norm))
    }

    /// u̇ = (J^S)⁻¹ (a^S − b^S) by pivoted LU, refusing matrices whose reciprocal condition
    /// number is below [`DEFAULT_MIN_RCOND`].
    pub fn solve(&self, targets: &SVector<f64, N>) -> Result<SVector<f64, N>, SolveError> {
        self.solve_with(targets, DEFAULT_MIN_RCOND)
    }

    /// As [`Self::solve`], with the caller's conditioning limit `min_rcond`.
    ///
    /// The same decision and the same u̇ to the bit as [`Self::solve_with_rcond`], cheaper: see
    /// [`Self::solve_with_conditioning`].
    pub fn solve_with(
        &self,
        targets: &SVector<f64, N>,
        min_rcond: f64,
    ) -> Result<SVector<f64, N>, SolveError> {
        self.solve_with_conditioning(targets, min_rcond)
            .map(|(x, _)| x)
    }

    /// As [`Self::solve_with`], also returning the reciprocal condition the decision was made
    /// on: the exact 1/κ₁ only when it was needed.
    ///
    /// When the bound 1/κ₁ ≥ 1 / (‖J̃‖₁ · [`Lu::inverse_norm_bound`]) clears `min_rcond` by
    /// [`BOUND_MARGIN`], the exact figure, which is never below the bound, clears it too (both
    /// come from the same factors; their rounding is some n·u relative, times the factors'
    /// growth for the exact one, far below the margin's 10 % for any limit down to 1e-12), and u̇ comes from
    /// [`Lu::solve_as_with_rcond`], O(n²), without the O(n³) inverse; the bound is returned
    /// ([`Conditioning::exact`] false). Otherwise the exact figure of [`Self::solve_with_rcond`]
    /// decides and is returned. u̇ and the decision are those of [`Self::solve_with_rcond`] to
    /// the bit.
    pub fn solve_with_conditioning(
        &self,
        targets: &SVector<f64, N>,
        min_rcond: f64,
    ) -> Result<(SVector<f64, N>, Conditioning), SolveError> {
        let mut r = self.residual_targets(targets)?;
        let mut lu = Lu::empty();
        let (scale, norm) = self.factor_into(&mut lu)?;
        for (ri, s) in r.iter_mut().zip(&scale).take(self.rows) {
            *ri *= s;
        }
        let lower = 1.0 / (norm * lu.inverse_norm_bound());
        let (x, conditioning) = if lower.is_finite() && lower >= BOUND_MARGIN * min_rcond {
            let bound = Conditioning {
                rcond: lower,
                exact: false,
            };
            (lu.solve_as_with_rcond(&r), bound)
        } else {
            let (x, rcond) = lu.solve_and_rcond(&r, norm);
            if rcond.is_nan() || rcond < min_rcond {
                return Err(SolveError::Singular { rcond });
            }
            (x, Conditioning { rcond, exact: true })
        };
        if x.iter().take(self.cols).any(|v| !v.is_finite()) {
            return Err(SolveError::Singular { rcond: 0.0 });
        }
        Ok((x, conditioning))
    }

    /// A lower bound on [`Self::rcond`] in O(n²) from the factors ([`Lu::inverse_norm_bound`]);
    /// 0 when J^S is singular or not square.
    pub fn rcond_bound(&self) -> f64 {
        let mut lu = Lu::empty();
        self.factor_into(&mut lu).map_or(0.0, |(_, norm)| {
            let b = 1.0 / (norm * lu.inverse_norm_bound());
            if b.is_finite() { b } else { 0.0 }
        })
    }

    /// As [`Self::solve_with`], also returning the reciprocal condition number of the one
    /// factorization it made: [`Lu::solve_and_rcond`] on the row-equilibrated J^S.
    pub fn solve_with_rcond(
        &self,
        targets: &SVector<f64, N>,
        min_rcond: f64,
    ) -> Result<(SVector<f64, N>, f64), SolveError> {
        let mut r = self.residual_targets(targets)?;
        let mut lu = Lu::empty();
        let (scale, norm) = self.factor_into(&mut lu)?;
        for (ri, s) in r.iter_mut().zip(&scale).take(self.rows) {
            *ri *= s;
        }
        let (x, rcond) = lu.solve_and_rcond(&r, norm);
        if rcond.is_nan() || rcond < min_rcond {
            return Err(SolveError::Singular { rcond });
        }
        if x.iter().take(self.cols).any(|v| !v.is_finite()) {
            return Err(SolveError::Singular { rcond: 0.0 });
        }
        Ok((x, rcond))
    }

    /// Reciprocal 1-norm condition number 1/κ₁ of the row-equilibrated J^S, from its LU factors
    /// as in [`Lu::solve_and_rcond`] (1 best, 0 singular).
    pub fn rcond(&self) -> f64 {
        let mut lu = Lu::empty();
        self.factor_into(&mut lu)
            .map_or(0.0, |(_, norm)| lu.rcond_with_norm(norm))
    }

    /// Damped least squares u̇ = J̃ᵀ (J̃ J̃ᵀ + μ² I)⁻¹ r̃ on the row-equilibrated system: the
    /// smallest-norm compromise near a singularity, always finite. `damping` is μ (dimensionless,
    /// relative to the equilibrated rows); 1e-3 to 1e-1 is typical.
    pub fn solve_damped(
        &self,
        targets: &SVector<f64, N>,
        damping: f64,
    ) -> Result<SVector<f64, N>, SolveError> {
        if !(damping.is_finite() && damping > 0.0) {
            return Err(SolveError::BadDamping);
        }
        let rhs = self.residual_targets(targets)?;
        let Equilibrated {
            rows: js, scale, ..
        } = self.equilibrated()?;
        // At most N each, as every constructor ensures; in this form the optimiser sees it too.
        let (n_r, n_c) = (self.rows.min(N), self.cols.min(N));
        let mut g = SMatrix::<f64, N, N>::zeros();
        for a in 0..n_r {
            for b in 0..=a {
                let s: f64 = js[a][..n_c]
                    .iter()
                    .zip(&js[b][..n_c])
                    .map(|(x, y)| x * y)
                    .sum();
                g[(a, b)] = s;
                g[(b, a)] = s;
            }
            g[(a, a)] += damping * damping;
        }
        let ch = Cholesky::new(&g, n_r).map_err(|e| match e {
            FactorError::TooLarge => SolveError::NotSquare {
                rows: n_r,
                cols: n_c,
            },
            _ => SolveError::Singular { rcond: 0.0 },
        })?;
        let mut r = rhs;
        for i in 0..n_r {
            r[i] *= scale[i];
        }
        let y = ch.solve(&r);
        let mut x = SVector::<f64, N>::zeros();
        for c in 0..n_c {
            let mut s = 0.0;
            for a in 0..n_r {
                s += js[a][c] * y[a];
            }
            x[c] = s;
        }
        Ok(x)
    }

    fn residual_targets(&self, targets: &SVector<f64, N>) -> Result<SVector<f64, N>, SolveError> {
        let mut r = SVector::<f64, N>::zeros();
        for i in 0..self.rows {
            let (Some(ri), Some(t), Some(b)) = (r.get_mut(i), targets.get(i), self.bias.get(i))
            else {
                break;
            };
            *ri = t - b;
            if !ri.is_finite() {
                return Err(SolveError::NonFinite);
            }
        }
        Ok(r)
    }
}

/// [`AugmentedJacobian::equilibrate_into`] for any capacity: the leading `n_r` × `n_c` block of
/// `j` into the row-major `rows` (zero on entry) as rows scaled to a max-norm of 1, their
/// reciprocal scales, whether a row is zero, and the scaled 1-norm (NaN if an entry is NaN or ∞).
fn equilibrate_loops<const N: usize>(
    j: &SMatrix<f64, N, N>,
    n_r: usize,
    n_c: usize,
    rows: &mut [[f64; N]; N],
    scale: &mut [f64; N],
) -> (bool, f64) {
    // Transpose into the row-major storage, with each row's max-norm.
    for (r, (row, s)) in rows.iter_mut().zip(scale.iter_mut()).take(n_r).enumerate() {
        let mut m = 0.0f64;
        for (c, v) in row.iter_mut().enumerate().take(n_c) {
            *v = j[(r, c)];
            let a = v.abs();
            m = if a > m { a } else { m };
        }
        *s = m;
    }
    // Scale the rows, whole width (the rest of each row is zero), summing the columns.
    // A zero row scales by 0 for now, so that only NaN and ∞ entries make NaN below.
    let mut zero_row = false;
    let mut col_sums = [0.0; N];
    for (row, s) in rows.iter_mut().zip(scale.iter_mut()).take(n_r) {
        zero_row |= *s == 0.0;
        *s = if *s > 0.0 { 1.0 / *s } else { 0.0 };
        for (v, sum) in row.iter_mut().zip(col_sums.iter_mut()) {
            *v *= *s;
            *sum += v.abs();
        }
    }
    (zero_row, max_keeping_nan(col_sums.iter().take(n_c)))
}
