//! Inverse dynamics by the O(n) Newton–Euler recursion (paper §4, §5 general case), and the
//! independent baseline: the composite-rigid-body mass matrix, Kane's bias forces and forward
//! dynamics by Cholesky.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::kinematics::{SpatialKinematics, cross};
use super::model::{BodyId, JointKind, SpatialModel};
use crate::linalg::{Cholesky, FactorError};

/// A force and a moment applied to a body from outside (a thruster, a contact, a grasped
/// object's reaction).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExternalWrench {
    /// The body acted on.
    pub body: BodyId,
    /// World point of application (m).
    pub point: Vector3<f64>,
    /// Force (N, world).
    pub force: Vector3<f64>,
    /// Pure moment (N·m, world).
    pub torque: Vector3<f64>,
}

/// Result of the recursion.
#[derive(Clone, Debug)]
pub struct SpatialInverseDynamics<const N: usize> {
    /// Generalized force per speed: joint torques (N·m) or forces (N); for a free base first the
    /// base wrench the thrusters must give, force (N) then moment about the base origin (N·m).
    pub tau: SVector<f64, N>,
    /// Force on each body from its parent at its joint, children included (N, world); for the
    /// base, what it still needs from outside.
    pub joint_force: [Vector3<f64>; N],
    /// Moment on each body from its parent about its frame origin (N·m, world).
    pub joint_moment: [Vector3<f64>; N],
}

impl<const N: usize> SpatialInverseDynamics<N> {
    /// The wrench the base needs from outside, force (N) and moment about the base origin (N·m):
    /// the thrusters' for a free base (zero when u̇ met the momentum rows), the mount's for a
    /// fixed one.
    pub fn base_wrench(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.joint_force[0], self.joint_moment[0])
    }
}

/// Joint torques and base wrench for accelerations `udot` under external `wrenches`: the O(n)
/// Newton–Euler recursion of §4 in three dimensions.
///
/// Outward, with d = rⁱ − rᵖ and λⁱ the world axis:
/// αⁱ = αᵖ + λⁱ q̈ⁱ + ωᵖ × λⁱ q̇ⁱ (revolute), aⁱ = aᵖ + αᵖ × d + ωᵖ × (vⁱ − vᵖ)
/// [+ λⁱ q̈ⁱ + ωᵖ × λⁱ q̇ⁱ prismatic], aⁱ* = aⁱ + αⁱ × ρ + ωⁱ × (ωⁱ × ρ).
/// Inward from the tips, Fⁱ = mⁱ aⁱ* − F^ext + Σ_c F^c,
/// Nⁱ = Iⁱ αⁱ + ωⁱ × Iⁱ ωⁱ + ρ × mⁱ aⁱ* − M^ext + Σ_c (N^c + (r^c − rⁱ) × F^c), and the joint
/// force is λⁱ·Nⁱ (revolute) or λⁱ·Fⁱ (prismatic). One pass each way: O(n).
pub fn spatial_inverse_dynamics<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
    udot: &SVector<f64, N>,
    wrenches: &[ExternalWrench],
) -> SpatialInverseDynamics<N> {
    let z = Vector3::zeros();
    let mut f = [z; N];
    let mut m = [z; N];
    let mut alpha = [z; N];
    let mut acc = [z; N];
    if model.base_dofs() == 6 {
        acc[0] = Vector3::new(udot[0], udot[1], udot[2]);
        alpha[0] = Vector3::new(udot[3], udot[4], udot[5]);
    }
    let nb = kin.n_bodies().min(model.n_bodies());
    for (i, b) in model.bodies().iter().enumerate().take(nb) {
        if i > 0 {
            let p = b.parent.min(i - 1);
            let d = kin.origin[i] - kin.origin[p];
            let wp = kin.omega[p];
            let a = kin.axis[i];
            let (ui, udi) = match model.joint_dof(i) {
                Some(s) => (kin.speed[i], udot[s]),
                None => (0.0, 0.0),
            };
            let base =
                acc[p] + cross(&alpha[p], &d) + cross(&wp, &(kin.v_origin[i] - kin.v_origin[p]));
            match b.joint.kind {
                JointKind::Revolute => {
                    alpha[i] = alpha[p] + a * udi + cross(&wp, &a) * ui;
                    acc[i] = base;
                }
                JointKind::Prismatic => {
                    alpha[i] = alpha[p];
                    acc[i] = base + a * udi + cross(&wp, &a) * ui;
                }
                JointKind::Fixed => {
                    alpha[i] = alpha[p];
                    acc[i] = base;
                }
            }
        }
        let w = kin.omega[i];
        let rho = kin.com[i] - kin.origin[i];
        let ma = (acc[i] + cross(&alpha[i], &rho) + cross(&w, &cross(&w, &rho))) * b.inertial.mass;
        let ii = &kin.inertia[i];
        f[i] = ma;
        m[i] = ii * alpha[i] + cross(&w, &(ii * w)) + cross(&rho, &ma);
    }
    subtract_wrenches(kin, wrenches, nb, &mut f, &mut m);
    inward(model, kin, f, m)
}

fn subtract_wrenches<const N: usize>(
    kin: &SpatialKinematics<N>,
    wrenches: &[ExternalWrench],
    nb: usize,
    f: &mut [Vector3<f64>; N],
    m: &mut [Vector3<f64>; N],
) {
    for e in wrenches {
        if e.body < nb {
            f[e.body] -= e.force;
            m[e.body] -= e.torque + cross(&(e.point - kin.origin[e.body]), &e.force);
        }
    }
}

fn inward<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
    mut f: [Vector3<f64>; N],
    mut m: [Vector3<f64>; N],
) -> SpatialInverseDynamics<N> {
    let mut tau = SVector::<f64, N>::zeros();
    let nb = kin.n_bodies().min(model.n_bodies());
    for (i, b) in model.bodies().iter().enumerate().take(nb).skip(1).rev() {
        let p = b.parent.min(i - 1);
        if let Some(s) = model.joint_dof(i) {
            tau[s] = match b.joint.kind {
                JointKind::Prismatic => kin.axis[i].dot(&f[i]),
                _ => kin.axis[i].dot(&m[i]),
            };
        }
        let d = kin.origin[i] - kin.origin[p];
        let fi = f[i];
        f[p] += fi;
        m[p] += m[i] + cross(&d, &fi);
    }
    if model.base_dofs() == 6 {
        for a in 0..3 {
            tau[a] = f[0][a];
            tau[a + 3] = m[0][a];
        }
    }
    SpatialInverseDynamics {
        tau,
        joint_force: f,
        joint_moment: m,
    }
}

/// [x]×, the matrix of x × ·.
#[inline(always)]
fn skew(x: &Vector3<f64>) -> Matrix3<f64> {
    x.cross_matrix()
}

/// The generalized mass matrix M(q) by the composite-rigid-body algorithm (Featherstone), on the
/// leading n × n block.
///
/// Spatial quantities are Plücker coordinates at the world origin O, motion (ω, v_O) and force
/// (n_O, f). Body inertia: Î = [[I* + m [c]×[c]×ᵀ, m [c]×], [m [c]×ᵀ, m 1]] with c the centre of
/// mass; composite inertias Îᶜᵢ = Σ_{subtree(i)} Î; joint columns S = (λ, r × λ) (revolute at r),
/// (0, λ) (prismatic), and for a free base (0, eₖ), (eₖ, r⁰ × eₖ). Then M_rs = S_rᵀ Îᶜ S_s for s
/// on the path from r's body to the root. It shares no code with the recursion.
pub fn spatial_mass_matrix<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
) -> SMatrix<f64, N, N> {
    let nb = kin.n_bodies().min(model.n_bodies());
    let mut ic = [SMatrix::<f64, 6, 6>::zeros(); N];
    for (i, b) in model.bodies().iter().enumerate().take(nb) {
        let mass = b.inertial.mass;
        let c = skew(&kin.com[i]);
        let mut s = SMatrix::<f64, 6, 6>::zeros();
        s.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(kin.inertia[i] + c * c.transpose() * mass));
        s.fixed_view_mut::<3, 3>(0, 3).copy_from(&(c * mass));
        s.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(c.transpose() * mass));
        s.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * mass));
        ic[i] = s;
    }
    for (i, b) in model.bodies().iter().enumerate().take(nb).skip(1).rev() {
        let p = b.parent.min(i - 1);
        let ci = ic[i];
        ic[p] += ci;
    }
    let column = |i: usize| -> Option<SVector<f64, 6>> {
        let b = model.bodies().get(i)?;
        let a = kin.axis[i];
        match b.joint.kind {
            JointKind::Revolute => {
                let v = cross(&kin.origin[i], &a);
                Some(SVector::<f64, 6>::new(a.x, a.y, a.z, v.x, v.y, v.z))
            }
            JointKind::Prismatic => Some(SVector::<f64, 6>::new(0.0, 0.0, 0.0, a.x, a.y, a.z)),
            JointKind::Fixed => None,
        }
    };
    let base_column = |k: usize| -> SVector<f64, 6> {
        let mut s = SVector::<f64, 6>::zeros();
        if k < 3 {
            s[k + 3] = 1.0;
        } else {
            let e = Vector3::ith(k - 3, 1.0);
            let v = cross(&kin.origin[0], &e);
            s[k - 3] = 1.0;
            s[3] = v.x;
            s[4] = v.y;
            s[5] = v.z;
        }
        s
    };
    let free = model.base_dofs() == 6;
    let mut mm = SMatrix::<f64, N, N>::zeros();
    for (i, ici) in ic.iter().enumerate().take(nb).skip(1) {
        let (Some(r), Some(sr)) = (model.joint_dof(i), column(i)) else {
            continue;
        };
        let force = ici * sr;
        let mut k = i;
        loop {
            if let (Some(s), Some(ss)) = (model.joint_dof(k), column(k)) {
                let v = ss.dot(&force);
                mm[(r, s)] = v;
                mm[(s, r)] = v;
            }
            if k == 0 {
                break;
            }
            k = model.bodies().get(k).map_or(0, |b| b.parent.min(k - 1));
            if k == 0 {
                break;
            }
        }
        if free {
            for kb in 0..6 {
                let v = base_column(kb).dot(&force);
                mm[(r, kb)] = v;
                mm[(kb, r)] = v;
            }
        }
    }
    if free {
        for a in 0..6 {
            let f = ic[0] * base_column(a);
            for c in 0..6 {
                mm[(c, a)] = base_column(c).dot(&f);
            }
        }
    }
    mm
}

/// The velocity-product terms C(q, u) (N or N·m per speed): Kane's generalized inertia forces at
/// u̇ = 0, Σᵢ vⁱ*ₛ · mⁱ aⁱ*_b + ωⁱₛ · (Iⁱ αⁱ_b + ωⁱ × Iⁱ ωⁱ), from the kinematics' bias
/// accelerations and partial velocities (no recursion).
pub fn spatial_bias_forces<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
) -> SVector<f64, N> {
    let mut c = SVector::<f64, N>::zeros();
    for (i, b) in model.bodies().iter().enumerate().take(kin.n_bodies()) {
        let ma = kin.a_com_bias[i] * b.inertial.mass;
        let w = kin.omega[i];
        let ii = &kin.inertia[i];
        let n = ii * kin.alpha_bias[i] + cross(&w, &(ii * w));
        kin.for_each_partial(model, i, &kin.com[i], |s, v, om| {
            c[s] += v.dot(&ma) + om.dot(&n);
        });
    }
    c
}

/// Generalized active forces of external wrenches, Q_s = Σ vₛ(point)·F + ωₛ·M.
pub fn spatial_generalized_loads<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
    wrenches: &[ExternalWrench],
) -> SVector<f64, N> {
    let mut q = SVector::<f64, N>::zeros();
    for e in wrenches {
        if e.body < kin.n_bodies() {
            kin.for_each_partial(model, e.body, &e.point, |s, v, w| {
                q[s] += v.dot(&e.force) + w.dot(&e.torque);
            });
        }
    }
    q
}

/// τ = M u̇ + C − Q^ext by the mass-matrix method: the baseline for the recursion.
pub fn spatial_mass_matrix_method<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
    udot: &SVector<f64, N>,
    wrenches: &[ExternalWrench],
) -> SVector<f64, N> {
    let n = model.dofs();
    let m = spatial_mass_matrix(model, kin);
    let mut tau = spatial_bias_forces(model, kin) - spatial_generalized_loads(model, kin, wrenches);
    for r in 0..n {
        for c in 0..n {
            tau[r] += m[(r, c)] * udot[c];
        }
    }
    tau
}

/// Forward dynamics u̇ = M⁻¹ (τ + Q^ext − C) by Cholesky, for applied generalized forces `tau`
/// (joint torques; on a free base's speeds, the base wrench) and external `wrenches`.
pub fn spatial_forward_dynamics<const N: usize>(
    model: &SpatialModel<N>,
    kin: &SpatialKinematics<N>,
    tau: &SVector<f64, N>,
    wrenches: &[ExternalWrench],
) -> Result<SVector<f64, N>, FactorError> {
    let m = spatial_mass_matrix(model, kin);
    let rhs =
        tau + spatial_generalized_loads(model, kin, wrenches) - spatial_bias_forces(model, kin);
    let ch = Cholesky::new(&m, model.dofs())?;
    Ok(ch.solve(&rhs))
}
