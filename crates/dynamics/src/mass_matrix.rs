//! The baseline the paper compares against (§4): the mass-matrix method M(q) u̇ + C(q, u) = Q,
//! with forward dynamics u̇ = M⁻¹(Q − C) by Cholesky.
//!
//! M comes from the composite-rigid-body algorithm, C from the bias accelerations of the
//! kinematics (Kane's generalized inertia forces with u̇ = 0): neither uses the Newton–Euler
//! recursion, so each checks the other.

use nalgebra::{SMatrix, SVector};

use crate::kinematics::{Kinematics, SubtreeMoments};
use crate::linalg::{Cholesky, FactorError};
use crate::model::Model;
use crate::planar::perp;
use crate::rows::{ExternalLoad, generalized_loads};

/// The generalized mass matrix M(q) (composite-rigid-body algorithm), leading n × n block.
///
/// For speeds r, s whose "joints" sit at r_r, r_s (base θ at the base reference point), with r
/// outboard of s, M_rs = Σ_{i ∈ subtree(r)} [Iⁱ + mⁱ (rⁱ* − r_r)·(rⁱ* − r_s)], from the subtree's
/// mass, first and second moments. Base x, y rows: M_xx = M_yy = Σm, M_{x,r} = x̂·ẑ×S_r.
pub fn mass_matrix<const N: usize>(model: &Model<N>, kin: &Kinematics<N>) -> SMatrix<f64, N, N> {
    let nb = model.n_bodies();
    let SubtreeMoments {
        mass,
        first,
        second,
    } = kin.subtree_moments(model);
    let free = model.base_dofs() == 3;
    let mut mm = SMatrix::<f64, N, N>::zeros();
    // Rotational speed of body j (base θ for j = 0 when free): column against each rotational
    // speed on its path, and against base x, y.
    for j in 0..nb {
        let dof_j = match (j, free) {
            (0, true) => 2,
            (0, false) => continue,
            _ => model.joint_dof(j),
        };
        let pj = kin.origin[j];
        let moment = first[j] - pj * mass[j];
        let mut k = j;
        loop {
            let dof_k = if k == 0 { 2 } else { model.joint_dof(k) };
            if k == 0 && !free {
                break;
            }
            let pk = kin.origin[k];
            let v = second[j] - first[j].dot(&(pj + pk)) + mass[j] * pj.dot(&pk);
            mm[(dof_j, dof_k)] = v;
            mm[(dof_k, dof_j)] = v;
            if k == 0 {
                break;
            }
            k = model.bodies()[k].parent;
        }
        if free {
            let s = perp(&moment);
            mm[(0, dof_j)] = s.x;
            mm[(dof_j, 0)] = s.x;
            mm[(1, dof_j)] = s.y;
            mm[(dof_j, 1)] = s.y;
        }
    }
    if free {
        mm[(0, 0)] = mass[0];
        mm[(1, 1)] = mass[0];
    }
    mm
}

/// The velocity-product terms C(q, u) = Σ mⁱ vⁱ*_r · aⁱ*_bias (N or N·m per speed): the generalized
/// inertia forces at u̇ = 0 (in the plane the rotational part Iⁱ αⁱ vanishes there).
pub fn bias_forces<const N: usize>(model: &Model<N>, kin: &Kinematics<N>) -> SVector<f64, N> {
    let mut c = SVector::<f64, N>::zeros();
    for (i, b) in model.bodies().iter().enumerate() {
        let ma = kin.a_com_bias[i] * b.inertial.mass;
        kin.for_each_partial(model, i, &kin.com[i], |s, v, _| {
            c[s] += v.dot(&ma);
        });
    }
    c
}

/// Generalized forces by the mass-matrix method, τ = M u̇ + C − Q^ext: the baseline for the
/// recursion.
pub fn mass_matrix_method<const N: usize>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    udot: &SVector<f64, N>,
    loads: &[ExternalLoad],
) -> SVector<f64, N> {
    let n = model.dofs();
    let m = mass_matrix(model, kin);
    let mut tau = bias_forces(model, kin) - generalized_loads(model, kin, loads);
    for r in 0..n {
        for c in 0..n {
            tau[r] += m[(r, c)] * udot[c];
        }
    }
    tau
}

/// Forward dynamics u̇ = M⁻¹ (τ + Q^ext − C) by Cholesky, for applied generalized forces `tau`
/// (joint torques; zero on a free base's speeds) and external `loads`.
pub fn forward_dynamics<const N: usize>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    tau: &SVector<f64, N>,
    loads: &[ExternalLoad],
) -> Result<SVector<f64, N>, FactorError> {
    let m = mass_matrix(model, kin);
    let rhs = tau + generalized_loads(model, kin, loads) - bias_forces(model, kin);
    let ch = Cholesky::new(&m, model.dofs())?;
    Ok(ch.solve(&rhs))
}
