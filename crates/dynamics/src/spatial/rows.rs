//! Objectives as rows `a = J u̇ + b(q, u)` in three dimensions (paper §2, §5), stacked into the
//! square augmented Jacobian of §3; and the closed-chain split of §4: the cut wrench chosen so
//! that passive joints carry nothing and the commanded squeeze is met.

use nalgebra::{SMatrix, SVector, Vector3};

use super::dynamics::{ExternalWrench, SpatialInverseDynamics, spatial_inverse_dynamics};
use super::kinematics::{SpatialKinematics, cross};
use super::model::{BodyId, FrameId, SpatialModel};
use crate::jacobian::AugmentedJacobian;

/// One objective or constraint: a set of rows of the augmented Jacobian J^S.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpatialObjective {
    /// Linear acceleration of a frame's origin, x y z (m/s²) (§2.1).
    PointAcceleration(FrameId),
    /// Angular acceleration of a frame's body, x y z (rad/s²).
    AngularAcceleration(FrameId),
    /// Both: angular then linear (6 rows); on a base frame, the base objectives.
    FrameAcceleration(FrameId),
    /// Rate of the linear momentum L̇ = ΣF^ext, x y z (N) (§2.2).
    LinearMomentumRate,
    /// Rate of the central angular momentum Ḣ = Σ(M^ext + (r − r^cm) × F^ext) (N·m) (§2.2).
    AngularMomentumRate,
    /// A rigid grasp closed: relative angular then linear acceleration of two frames' origins,
    /// α₁ − α₂ and a₁ − a₂ (6 rows, target 0) (§2.3).
    RigidClosure(FrameId, FrameId),
    /// A spherical grasp closed: a₁ − a₂ (3 rows, target 0).
    SphericalClosure(FrameId, FrameId),
    /// One generalized acceleration u̇ₖ (1 row): posture of a redundant arm's elbow.
    SpeedRate(usize),
}

impl SpatialObjective {
    /// Number of rows this objective adds.
    pub const fn rows(&self) -> usize {
        match self {
            Self::PointAcceleration(_)
            | Self::AngularAcceleration(_)
            | Self::LinearMomentumRate
            | Self::AngularMomentumRate
            | Self::SphericalClosure(..) => 3,
            Self::FrameAcceleration(_) | Self::RigidClosure(..) => 6,
            Self::SpeedRate(_) => 1,
        }
    }
}

/// Why rows could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpatialRowError {
    /// An objective names a frame the model does not have.
    NoSuchFrame(FrameId),
    /// An objective names a speed the model does not have.
    NoSuchSpeed(usize),
    /// The rows would exceed the capacity `N`.
    TooManyRows {
        /// Rows asked for.
        requested: usize,
        /// Capacity.
        capacity: usize,
    },
}

impl core::fmt::Display for SpatialRowError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::NoSuchFrame(p) => write!(f, "the model has no frame {}", p.0),
            Self::NoSuchSpeed(k) => write!(f, "the model has no generalized speed {k}"),
            Self::TooManyRows {
                requested,
                capacity,
            } => write!(
                f,
                "{requested} rows asked for, but the augmented Jacobian holds {capacity}"
            ),
        }
    }
}

impl core::error::Error for SpatialRowError {}

/// A frame's body and its origin in the world.
fn frame_point<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
    f: FrameId,
) -> Result<(BodyId, Vector3<f64>), SpatialRowError> {
    let fr = model.frame(f).ok_or(SpatialRowError::NoSuchFrame(f))?;
    Ok((
        fr.body,
        kin.world_point(fr.body, &fr.local.translation.vector),
    ))
}

/// Writes `sign` × the rows of a point (linear: `lin`) and of its body's rotation (angular:
/// `ang`) at row offsets; `None` skips that part.
#[allow(clippy::too_many_arguments)]
fn add_frame_rows<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
    body: BodyId,
    r: &Vector3<f64>,
    ang: Option<usize>,
    lin: Option<usize>,
    sign: f64,
    j: &mut SMatrix<f64, N, N>,
    b: &mut SVector<f64, N>,
) {
    kin.for_each_partial(model, body, r, |s, v, w| {
        for a in 0..3 {
            if let Some(o) = ang {
                j[(o + a, s)] += sign * w[a];
            }
            if let Some(o) = lin {
                j[(o + a, s)] += sign * v[a];
            }
        }
    });
    let (al, ac) = (
        kin.alpha_bias.get(body).copied().unwrap_or_default(),
        kin.bias_acceleration_at(body, r),
    );
    for a in 0..3 {
        if let Some(o) = ang {
            b[o + a] += sign * al[a];
        }
        if let Some(o) = lin {
            b[o + a] += sign * ac[a];
        }
    }
}

/// Writes the rows of `o` at row `at` of `j` and `b` (which must be zero there).
pub fn write_spatial_objective<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
    o: SpatialObjective,
    at: usize,
    j: &mut SMatrix<f64, N, N>,
    b: &mut SVector<f64, N>,
) -> Result<(), SpatialRowError> {
    if at + o.rows() > N {
        return Err(SpatialRowError::TooManyRows {
            requested: at + o.rows(),
            capacity: N,
        });
    }
    match o {
        SpatialObjective::PointAcceleration(f) => {
            let (body, r) = frame_point(model, kin, f)?;
            add_frame_rows(model, kin, body, &r, None, Some(at), 1.0, j, b);
        }
        SpatialObjective::AngularAcceleration(f) => {
            let (body, r) = frame_point(model, kin, f)?;
            add_frame_rows(model, kin, body, &r, Some(at), None, 1.0, j, b);
        }
        SpatialObjective::FrameAcceleration(f) => {
            let (body, r) = frame_point(model, kin, f)?;
            add_frame_rows(model, kin, body, &r, Some(at), Some(at + 3), 1.0, j, b);
        }
        SpatialObjective::RigidClosure(f1, f2) | SpatialObjective::SphericalClosure(f1, f2) => {
            let (b1, r1) = frame_point(model, kin, f1)?;
            let (b2, r2) = frame_point(model, kin, f2)?;
            let (ang, lin) = if matches!(o, SpatialObjective::RigidClosure(..)) {
                (Some(at), Some(at + 3))
            } else {
                (None, Some(at))
            };
            add_frame_rows(model, kin, b1, &r1, ang, lin, 1.0, j, b);
            add_frame_rows(model, kin, b2, &r2, ang, lin, -1.0, j, b);
        }
        SpatialObjective::LinearMomentumRate | SpatialObjective::AngularMomentumRate => {
            let angular = matches!(o, SpatialObjective::AngularMomentumRate);
            momentum_rows(model, kin, angular, at, j, b);
        }
        SpatialObjective::SpeedRate(k) => {
            if k >= model.dofs() {
                return Err(SpatialRowError::NoSuchSpeed(k));
            }
            j[(at, k)] = 1.0;
        }
    }
    Ok(())
}

/// L̇ = Σ mⁱ aⁱ*, or Ḣ = Σ Iⁱ αⁱ + ωⁱ × Iⁱ ωⁱ + (rⁱ* − r^cm) × mⁱ aⁱ* (about the moving centre
/// of mass, whose own term Σ (vⁱ* − v^cm) × mⁱ vⁱ* vanishes), as J u̇ + b.
fn momentum_rows<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
    angular: bool,
    at: usize,
    j: &mut SMatrix<f64, N, N>,
    b: &mut SVector<f64, N>,
) {
    let c = kin.system_com;
    for (i, body) in model.bodies().iter().enumerate().take(kin.n_bodies()) {
        let m = body.inertial.mass;
        let (Some(ci), Some(ii), Some(w), Some(ab), Some(alb)) = (
            kin.com.get(i),
            kin.inertia.get(i),
            kin.omega.get(i),
            kin.a_com_bias.get(i),
            kin.alpha_bias.get(i),
        ) else {
            continue;
        };
        let rho = ci - c;
        kin.for_each_partial(model, i, ci, |s, v, om| {
            let row = if angular {
                ii * om + cross(&rho, &v) * m
            } else {
                v * m
            };
            for a in 0..3 {
                j[(at + a, s)] += row[a];
            }
        });
        let bias = if angular {
            ii * alb + cross(w, &(ii * w)) + cross(&rho, &(ab * m))
        } else {
            ab * m
        };
        for a in 0..3 {
            b[at + a] += bias[a];
        }
    }
}

/// Targets of the momentum rows from the external wrenches: (ΣF, Σ M + (r − r^cm) × F).
pub fn spatial_momentum_rates(
    com: &Vector3<f64>,
    wrenches: &[ExternalWrench],
) -> (Vector3<f64>, Vector3<f64>) {
    let mut f = Vector3::zeros();
    let mut m = Vector3::zeros();
    for w in wrenches {
        f += w.force;
        m += w.torque + cross(&(w.point - com), &w.force);
    }
    (f, m)
}

/// J^S and b^S for `objectives`, in order: the planar crate's [`AugmentedJacobian`], with its
/// solve, condition number and damped least squares.
pub fn spatial_augmented_jacobian<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
    objectives: &[SpatialObjective],
) -> Result<AugmentedJacobian<N>, SpatialRowError> {
    let mut j = SMatrix::<f64, N, N>::zeros();
    let mut b = SVector::<f64, N>::zeros();
    let mut rows = 0;
    for &o in objectives {
        write_spatial_objective(model, kin, o, rows, &mut j, &mut b)?;
        rows += o.rows();
    }
    AugmentedJacobian::from_parts(j, b, rows, model.dofs()).ok_or(SpatialRowError::TooManyRows {
        requested: rows,
        capacity: N,
    })
}

/// Where a closed chain is cut (paper §4): at the second grasp, between a frame on the object
/// and the tip frame holding it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SpatialCut {
    /// The object's frame at the cut (second grasp); the cut wrench acts on it.
    pub object_frame: FrameId,
    /// The tip frame holding it; the opposite wrench acts on it.
    pub tip: FrameId,
    /// The first grasp's frame (on the object): the squeeze acts along the line to it.
    pub first_grasp: FrameId,
    /// Rigid (6-component wrench) or spherical (3-component force) grasp at the cut.
    pub rigid: bool,
}

/// Most passive joints (unactuated speeds, e.g. a spherical first grasp) the split handles.
pub const MAX_PASSIVE: usize = 6;

/// Joint torques and cut wrench of a closed chain with a commanded squeeze.
#[derive(Clone, Debug)]
pub struct SpatialClosedChain<const N: usize> {
    /// Generalized forces with the cut wrench applied; passive entries ≈ 0. (Its joint forces
    /// and moments are those of the free tree, without the cut.)
    pub dynamics: SpatialInverseDynamics<N>,
    /// Cut force on the object at the cut frame's origin (N, world); −force acts on the tip.
    pub cut_force: Vector3<f64>,
    /// Cut moment on the object (N·m, world); zero for a spherical grasp.
    pub cut_moment: Vector3<f64>,
    /// Unit vector from the cut towards the first grasp.
    pub grasp_line: Vector3<f64>,
    /// Squeeze: the cut force along the grasp line (N, positive compressing the object).
    pub internal_force: f64,
    /// Largest |τ| left on a passive speed (N·m or N); zero to rounding.
    pub passive_residual: f64,
}

/// Why the closed-chain split failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpatialChainError {
    /// The cut names a frame the model does not have, or a passive speed out of range.
    BadCut,
    /// More passive speeds than [`MAX_PASSIVE`].
    TooManyPassive,
    /// The grasps coincide, or the squeeze direction is not free (it would load a passive
    /// joint): no internal force along the grasp line exists.
    Degenerate,
}

impl core::fmt::Display for SpatialChainError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::BadCut => "the cut names a frame or passive speed the model does not have",
            Self::TooManyPassive => "more passive speeds than the split handles",
            Self::Degenerate => {
                "the grasps coincide, or a squeeze along the grasp line would load a passive joint"
            }
        })
    }
}

impl core::error::Error for SpatialChainError {}

/// The closed-chain split (§4 in 3D). The cut wrench λ (6 components rigid, 3 spherical) on
/// the object, −λ on the tip, adds G λ to the torques, linear in λ; the passive speeds P must
/// carry nothing: τ_P(λ) = τ₀,P + G_P λ = 0. Then λ = −G_P⁺ τ₀,P + s n̂: the least-norm
/// particular wrench plus the commanded squeeze `squeeze` = s (N) along the grasp line n̂,
/// which must lie in the null space of G_P (it does when the first grasp is a spherical or a
/// rigid one: a force along the line joining the grasps has no moment about either).
pub fn spatial_closed_chain<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
    udot: &SVector<f64, N>,
    wrenches: &[ExternalWrench],
    cut: &SpatialCut,
    passive: &[usize],
    squeeze: f64,
) -> Result<SpatialClosedChain<N>, SpatialChainError> {
    if passive.len() > MAX_PASSIVE {
        return Err(SpatialChainError::TooManyPassive);
    }
    if passive.iter().any(|&k| k >= model.dofs()) {
        return Err(SpatialChainError::BadCut);
    }
    let pt = |f| frame_point(model, kin, f).map_err(|_| SpatialChainError::BadCut);
    let (b_obj, r_obj) = pt(cut.object_frame)?;
    let (b_tip, r_tip) = pt(cut.tip)?;
    let (_, r_first) = pt(cut.first_grasp)?;
    let line = r_first - r_obj;
    let len = line.norm();
    if !(len.is_finite() && len > 1e-9) {
        return Err(SpatialChainError::Degenerate);
    }
    let n = line / len;
    // G columns: ∂τ/∂λ_c, λ = (force; moment), from the partial velocities at both ends.
    let mut g = SMatrix::<f64, N, 6>::zeros();
    let mut add = |body: BodyId, r: &Vector3<f64>, sign: f64| {
        kin.for_each_partial(model, body, r, |s, v, w| {
            for a in 0..3 {
                g[(s, a)] += sign * v[a];
                g[(s, a + 3)] += sign * w[a];
            }
        });
    };
    add(b_obj, &r_obj, 1.0);
    add(b_tip, &r_tip, -1.0);
    let width = if cut.rigid { 6 } else { 3 };
    let free = spatial_inverse_dynamics(model, kin, udot, wrenches);
    // G_P and τ₀,P on the passive rows, padded to 6 × 6.
    let mut gp = SMatrix::<f64, 6, 6>::zeros();
    let mut t0 = SVector::<f64, 6>::zeros();
    for (row, &k) in passive.iter().enumerate() {
        for c in 0..width {
            gp[(row, c)] = g[(k, c)];
        }
        t0[row] = free.tau[k];
    }
    let mut lambda = SVector::<f64, 6>::zeros();
    if !passive.is_empty() {
        let scale = gp.amax();
        let svd = nalgebra::SVD::new(gp, true, true);
        let p = svd
            .solve(&t0, 1e-12 * scale.max(f64::MIN_POSITIVE))
            .map_err(|_| SpatialChainError::Degenerate)?;
        lambda = p;
        // The squeeze must be free: G_P n̂ = 0.
        let mut sq = SVector::<f64, 6>::zeros();
        for a in 0..3 {
            sq[a] = n[a];
        }
        if (gp * sq).amax() > 1e-9 * scale.max(1.0) {
            return Err(SpatialChainError::Degenerate);
        }
    }
    // Remove any squeeze the particular part holds, then command s.
    let along = lambda.fixed_rows::<3>(0).dot(&n);
    let force = lambda.fixed_rows::<3>(0).into_owned() + n * (squeeze - along);
    let moment = if cut.rigid {
        lambda.fixed_rows::<3>(3).into_owned()
    } else {
        Vector3::zeros()
    };
    let mut dynamics = free;
    let mut full = SVector::<f64, 6>::zeros();
    for a in 0..3 {
        full[a] = force[a];
        full[a + 3] = moment[a];
    }
    let dt = g * full;
    for k in 0..model.dofs() {
        dynamics.tau[k] -= dt[k];
    }
    let passive_residual = passive
        .iter()
        .map(|&k| dynamics.tau[k].abs())
        .fold(0.0, f64::max);
    Ok(SpatialClosedChain {
        dynamics,
        cut_force: force,
        cut_moment: moment,
        grasp_line: n,
        internal_force: force.dot(&n),
        passive_residual,
    })
}
