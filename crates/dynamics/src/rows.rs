//! Objectives as row sets `a = J u̇ + b(q, u)` built from partial velocities (paper §2).
//!
//! One code path gives J and the bias b = J̇u for endpoints, momenta and constraints alike: J from
//! the partial velocities, b as the value of the objective with u̇ = 0.

use nalgebra::{SMatrix, SVector, Vector2};

use crate::kinematics::{Kinematics, SubtreeMoments};
use crate::model::{BodyId, Model, PointId};
use crate::planar::{cross, perp};

/// One control objective or constraint: a set of rows of the augmented Jacobian J^S.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Objective {
    /// Linear acceleration of a point, x and y (m/s²): the endpoint rows J (§2.1).
    PointAcceleration(PointId),
    /// Angular acceleration of a body (rad/s²) (§2.1, last remark).
    BodyAngularAcceleration(BodyId),
    /// Rate of the linear momentum L̇ = J^L u̇ + J̇^L u, x and y (N) (§2.2).
    LinearMomentumRate,
    /// Rate of the central angular momentum Ḣ = J^H u̇ + J̇^H u (N·m) (§2.2).
    AngularMomentumRate,
    /// Pin closure between two points: a₁ − a₂ = J^C u̇ + J̇^C u = 0, x and y (m/s²) (§2.3).
    PinClosure(PointId, PointId),
    /// Rigid closure: the pin rows plus the bodies' relative angular acceleration (§2.3).
    RigidClosure(PointId, PointId),
}

impl Objective {
    /// Number of rows this objective adds.
    pub const fn rows(&self) -> usize {
        match self {
            Objective::PointAcceleration(_)
            | Objective::LinearMomentumRate
            | Objective::PinClosure(..) => 2,
            Objective::BodyAngularAcceleration(_) | Objective::AngularMomentumRate => 1,
            Objective::RigidClosure(..) => 3,
        }
    }
}

/// Why rows could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RowError {
    /// An objective names a point the model does not have.
    NoSuchPoint(PointId),
    /// An objective names a body the model does not have.
    NoSuchBody(BodyId),
    /// The rows would exceed the capacity `N`.
    TooManyRows {
        /// Rows asked for.
        requested: usize,
        /// Capacity.
        capacity: usize,
    },
}

impl core::fmt::Display for RowError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            RowError::NoSuchPoint(p) => {
                write!(f, "an objective names point {}, which the model lacks", p.0)
            }
            RowError::NoSuchBody(b) => {
                write!(f, "an objective names body {b}, which the model lacks")
            }
            RowError::TooManyRows {
                requested,
                capacity,
            } => write!(
                f,
                "the objectives need {requested} rows, but the rows hold {capacity}"
            ),
        }
    }
}

impl core::error::Error for RowError {}

/// Adds (`NEGATIVE`: subtracts) the point's partial velocities into rows `row`, `row + 1` of `j`
/// and its bias acceleration into `b`; `row + 1 < N`. A subtraction, not a product with −1: the
/// same bits (x − v is x + (−v)), without a multiply per entry.
fn add_point_rows<const N: usize, const NEGATIVE: bool>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    p: PointId,
    row: usize,
    j: &mut SMatrix<f64, N, N>,
    b: &mut SVector<f64, N>,
) -> Result<BodyId, RowError> {
    let pt = model.point(p).ok_or(RowError::NoSuchPoint(p))?;
    let r = kin.world_point(pt.body, &pt.local);
    // Column-major: rows `row`, `row + 1` of column s are adjacent.
    let cols = j.as_mut_slice();
    kin.for_each_partial(model, pt.body, &r, |s, v, _| {
        if let Some([x, y]) = cols.get_mut(s * N + row..s * N + row + 2) {
            add::<NEGATIVE>(x, v.x);
            add::<NEGATIVE>(y, v.y);
        }
    });
    let a = kin.bias_acceleration_at(pt.body, &r);
    if let Some([x, y]) = b.as_mut_slice().get_mut(row..row + 2) {
        add::<NEGATIVE>(x, a.x);
        add::<NEGATIVE>(y, a.y);
    }
    Ok(pt.body)
}

/// `x += v`, or `x -= v` when `NEGATIVE`.
#[inline(always)]
fn add<const NEGATIVE: bool>(x: &mut f64, v: f64) {
    if NEGATIVE {
        *x -= v;
    } else {
        *x += v;
    }
}

/// Adds `sign` × body `i`'s partial angular velocities into row `row` (bias: zero in the plane).
fn add_angular_row<const N: usize>(
    model: &Model<N>,
    i: BodyId,
    sign: f64,
    row: usize,
    j: &mut SMatrix<f64, N, N>,
) {
    let mut k = i;
    // Each step goes to a smaller index (parents come first), so the walk ends.
    while k > 0 {
        let Some(b) = model.bodies().get(k) else {
            return;
        };
        if let Some(v) = j.get_mut((row, model.joint_dof(k))) {
            *v += sign;
        }
        if b.parent >= k {
            return;
        }
        k = b.parent;
    }
    if model.base_dofs() == 3
        && let Some(v) = j.get_mut((row, 2))
    {
        *v += sign;
    }
}

/// Writes the rows of `obj` at `row` into `j` (rows × n) and `b`; the rows must be zero before.
pub fn write_objective<const N: usize>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    obj: Objective,
    row: usize,
    j: &mut SMatrix<f64, N, N>,
    b: &mut SVector<f64, N>,
) -> Result<(), RowError> {
    write_objective_with(model, kin, obj, row, j, b, &mut MomentumTerms::new())
}

/// As [`write_objective`], with the momentum rows' subtree pass made at most once in `terms`
/// however many momentum objectives share it.
pub(crate) fn write_objective_with<const N: usize>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    obj: Objective,
    row: usize,
    j: &mut SMatrix<f64, N, N>,
    b: &mut SVector<f64, N>,
    terms: &mut MomentumTerms<N>,
) -> Result<(), RowError> {
    if row + obj.rows() > N {
        return Err(RowError::TooManyRows {
            requested: row + obj.rows(),
            capacity: N,
        });
    }
    match obj {
        Objective::PointAcceleration(p) => {
            add_point_rows::<N, false>(model, kin, p, row, j, b)?;
        }
        Objective::BodyAngularAcceleration(i) => {
            if i >= model.n_bodies() {
                return Err(RowError::NoSuchBody(i));
            }
            add_angular_row(model, i, 1.0, row, j);
        }
        Objective::LinearMomentumRate | Objective::AngularMomentumRate => {
            let linear = matches!(obj, Objective::LinearMomentumRate);
            write_momentum_rows(model, kin, linear, row, j, b, terms);
        }
        Objective::PinClosure(p1, p2) | Objective::RigidClosure(p1, p2) => {
            let b1 = add_point_rows::<N, false>(model, kin, p1, row, j, b)?;
            let b2 = add_point_rows::<N, true>(model, kin, p2, row, j, b)?;
            if matches!(obj, Objective::RigidClosure(..)) {
                add_angular_row(model, b1, 1.0, row + 2, j);
                add_angular_row(model, b2, -1.0, row + 2, j);
            }
        }
    }
    Ok(())
}

/// The subtree moments and momentum biases the momentum rows are built from, filled by the first
/// momentum objective that needs them.
pub(crate) struct MomentumTerms<const N: usize> {
    sub: SubtreeMoments<N>,
    /// b^L = Σ mⁱ aⁱ*_bias (N).
    bias_l: Vector2<f64>,
    /// b^H = Σ (rⁱ* − r^cm) × mⁱ aⁱ*_bias (N·m).
    bias_h: f64,
    ready: bool,
}

impl<const N: usize> MomentumTerms<N> {
    pub(crate) const fn new() -> Self {
        Self {
            sub: SubtreeMoments {
                mass: [0.0; N],
                first: [Vector2::new(0.0, 0.0); N],
                second: [0.0; N],
            },
            bias_l: Vector2::new(0.0, 0.0),
            bias_h: 0.0,
            ready: false,
        }
    }

    fn fill(&mut self, model: &Model<N>, kin: &Kinematics<N>) {
        if self.ready {
            return;
        }
        kin.subtree_moments_into(model, &mut self.sub);
        let c = kin.system_com;
        let (mut bl, mut bh) = (Vector2::zeros(), 0.0);
        for ((body, a), com) in model.bodies().iter().zip(&kin.a_com_bias).zip(&kin.com) {
            let ma = a * body.inertial.mass;
            bl += ma;
            bh += cross(&(com - c), &ma);
        }
        self.bias_l = bl;
        self.bias_h = bh;
        self.ready = true;
    }
}

/// The momentum rows from subtree moments, O(ν) (paper §2.2).
///
/// A rotational speed r whose "joint" sits at p_r (base θ: the base reference point) moves its
/// subtree only, so with subtree mass M, first moment S and second moment Q:
/// J^L_r = ẑ × (S − M p_r) and J^H_r = Σ [Iⁱ + mⁱ (rⁱ* − r^cm)·(rⁱ* − p_r)]
/// = Q − (r^cm + p_r)·S + M r^cm·p_r. Base x, y: J^L = M_total x̂, ŷ and J^H = 0 (a translation
/// carries no angular momentum about the centre of mass). Biases: b^L = Σ mⁱ aⁱ*_bias and,
/// because Σ mⁱ (rⁱ* − r^cm) = 0, b^H = Σ (rⁱ* − r^cm) × mⁱ aⁱ*_bias.
fn write_momentum_rows<const N: usize>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    linear: bool,
    row: usize,
    j: &mut SMatrix<f64, N, N>,
    b: &mut SVector<f64, N>,
    terms: &mut MomentumTerms<N>,
) {
    terms.fill(model, kin);
    let sub = &terms.sub;
    let c = kin.system_com;
    let free = model.base_dofs() == 3;
    let cols = j.as_mut_slice();
    let per_body = kin
        .origin
        .iter()
        .zip(&sub.first)
        .zip(&sub.mass)
        .zip(&sub.second)
        .take(model.n_bodies());
    for (i, (((p, first), &mass), second)) in per_body.enumerate() {
        let dof = match (i, free) {
            (0, true) => 2,
            (0, false) => continue,
            _ => model.joint_dof(i),
        };
        if linear {
            let v = perp(&(first - p * mass));
            if let Some([x, y]) = cols.get_mut(dof * N + row..dof * N + row + 2) {
                *x += v.x;
                *y += v.y;
            }
        } else if let Some(x) = cols.get_mut(dof * N + row) {
            *x += second - (c + p).dot(first) + mass * c.dot(p);
        }
    }
    if linear {
        if free {
            let m0 = sub.mass.first().copied().unwrap_or(0.0);
            if let Some(x) = j.get_mut((row, 0)) {
                *x += m0;
            }
            if let Some(y) = j.get_mut((row + 1, 1)) {
                *y += m0;
            }
        }
        if let Some([x, y]) = b.as_mut_slice().get_mut(row..row + 2) {
            *x += terms.bias_l.x;
            *y += terms.bias_l.y;
        }
    } else if let Some(x) = b.get_mut(row) {
        *x += terms.bias_h;
    }
}

/// A force at a point and a pure torque, applied to one body from outside the system (a
/// thruster, gravity tilt, contact, or a cut constraint force).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExternalLoad {
    /// The body it acts on.
    pub body: BodyId,
    /// Point of application in world coordinates (m).
    pub point: Vector2<f64>,
    /// Force in world coordinates (N).
    pub force: Vector2<f64>,
    /// Pure torque about +z (N·m).
    pub torque: f64,
}

impl ExternalLoad {
    /// A force `force` (N, world) at a named point, at the state `kin`.
    pub fn at_point<const N: usize>(
        model: &Model<N>,
        kin: &Kinematics<N>,
        p: PointId,
        force: Vector2<f64>,
    ) -> Option<Self> {
        let pt = model.point(p)?;
        Some(Self {
            body: pt.body,
            point: kin.world_point(pt.body, &pt.local),
            force,
            torque: 0.0,
        })
    }
}

/// The momentum targets of paper §3: L̇ = Σ F^ext (N) and the central
/// Ḣ = Σ T^ext + Σ (r^ext − r^cm) × F^ext (N·m).
pub fn momentum_rates<const N: usize>(
    kin: &Kinematics<N>,
    loads: &[ExternalLoad],
) -> (Vector2<f64>, f64) {
    momentum_rates_about(&kin.system_com, loads)
}

/// As [`momentum_rates`], about a centre of mass `com` (m, world) known otherwise (a plant's
/// truth, say): L̇ = Σ F and Ḣ = Σ T + Σ (r − r_cm) × F.
pub fn momentum_rates_about(com: &Vector2<f64>, loads: &[ExternalLoad]) -> (Vector2<f64>, f64) {
    let mut l_dot = Vector2::zeros();
    let mut h_dot = 0.0;
    for e in loads {
        l_dot += e.force;
        h_dot += e.torque + cross(&(e.point - com), &e.force);
    }
    (l_dot, h_dot)
}

/// Generalized active forces of external loads, Q_r = Σ (v_r · F + ω_r T) (Kane's F_r).
pub fn generalized_loads<const N: usize>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    loads: &[ExternalLoad],
) -> SVector<f64, N> {
    let mut q = SVector::<f64, N>::zeros();
    for e in loads {
        if e.body >= model.n_bodies() {
            continue;
        }
        kin.for_each_partial(model, e.body, &e.point, |s, v, w| {
            if let Some(x) = q.get_mut(s) {
                *x += v.dot(&e.force) + w * e.torque;
            }
        });
    }
    q
}
