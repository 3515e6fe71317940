//! O(n) inverse dynamics by Newton–Euler recursion (paper §4), and the closed-chain squeeze split.

use nalgebra::{SVector, Vector2};

use crate::kinematics::Kinematics;
use crate::model::{BodyId, Model, PointId};
use crate::planar::{cross, perp};
use crate::rows::ExternalLoad;

/// Result of the recursion: the generalized forces and the joint reaction forces.
#[derive(Clone, Debug)]
pub struct InverseDynamics<const N: usize> {
    /// Generalized force per speed: the joint torques Tⁱ·λⁱ (N·m) for joint speeds, and for a free
    /// base the base residual (F_x, F_y in N, moment about the base reference point in N·m).
    pub tau: SVector<f64, N>,
    /// Force exerted on each body by its parent at the joint (N, world); for a free base the
    /// force still needed on the base, which is the residual.
    pub joint_force: [Vector2<f64>; N],
    base_dofs: usize,
    /// Moment about the base reference point still needed (N·m): the mount's for a fixed base.
    base_moment: f64,
}

impl<const N: usize> InverseDynamics<N> {
    /// Base residual [F_x, F_y, M_z]: what the base would need from outside for these
    /// accelerations. Zero (to rounding) when u̇ met the momentum rows: the consistency check.
    /// For a fixed base it is the reaction the mount supplies.
    pub fn base_residual(&self) -> (Vector2<f64>, f64) {
        if self.base_dofs == 3 {
            (Vector2::new(self.tau[0], self.tau[1]), self.tau[2])
        } else {
            (self.joint_force[0], self.base_moment)
        }
    }
}

/// The outward pass for accelerations `udot`: calls `visit(i, αⁱ, aⁱ*)` body by body, parents
/// first. aⁱ = a^p + α^p × d + ω^p × ω^p × d (the link recursion of §4), αⁱ = α^p + u̇ⁱ.
#[inline(always)]
fn outward<const N: usize>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    udot: &SVector<f64, N>,
    mut visit: impl FnMut(usize, f64, Vector2<f64>),
) {
    let mut alpha = [0.0; N];
    let mut a = [Vector2::zeros(); N];
    if model.base_dofs() == 3 {
        a[0] = Vector2::new(udot[0], udot[1]);
        alpha[0] = udot[2];
    }
    for (i, b) in model.bodies().iter().enumerate() {
        if i >= N {
            break;
        }
        if i > 0 {
            let p = b.parent;
            let dof = model.joint_dof(i);
            // Parents come first, every joint has its coordinate: the model refuses anything
            // else, and the guard lets the optimiser drop the bounds checks.
            if p >= N || dof >= N {
                continue;
            }
            let d = kin.origin[i] - kin.origin[p];
            alpha[i] = alpha[p] + udot[dof];
            a[i] = a[p] + perp(&d) * alpha[p] - d * (kin.omega[p] * kin.omega[p]);
        }
        let c = kin.com[i] - kin.origin[i];
        visit(
            i,
            alpha[i],
            a[i] + perp(&c) * alpha[i] - c * (kin.omega[i] * kin.omega[i]),
        );
    }
}

/// Accelerations of the outward pass: αⁱ (rad/s²) and centre-of-mass accelerations aⁱ*
/// (m/s²).
pub fn accelerations<const N: usize>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    udot: &SVector<f64, N>,
) -> ([f64; N], [Vector2<f64>; N]) {
    let mut alpha = [0.0; N];
    let mut a_com = [Vector2::zeros(); N];
    outward(model, kin, udot, |i, al, ac| {
        alpha[i] = al;
        a_com[i] = ac;
    });
    (alpha, a_com)
}

/// Joint torques for accelerations `udot` under external `loads`: the O(n) Newton–Euler
/// recursion of paper §4.
///
/// Outward: αⁱ = α^p + u̇ⁱ, aⁱ = a^p + α^p × d − (ω^p)² d. Inward from the tips, with Fⁱ the force
/// from the parent at the joint and Nⁱ the moment about the joint:
/// Fⁱ = mⁱ aⁱ* − F^ext + Σ_c F^c,
/// Nⁱ = Iⁱ αⁱ + (rⁱ* − rⁱ) × mⁱ aⁱ* − M^ext + Σ_c (N^c + (r^c − rⁱ) × F^c),
/// and the joint torque is Tⁱ·λⁱ = Nⁱ. Cost: one pass each way, O(ν).
pub fn inverse_dynamics<const N: usize>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    udot: &SVector<f64, N>,
    loads: &[ExternalLoad],
) -> InverseDynamics<N> {
    let nb = model.n_bodies();
    // Per body: net force still to supply (F) and moment about its joint (M), children included.
    let mut f = [Vector2::zeros(); N];
    let mut m = [0.0; N];
    let bodies = model.bodies();
    outward(model, kin, udot, |i, alpha, a_com| {
        let (Some(b), Some(fi), Some(mi)) = (bodies.get(i), f.get_mut(i), m.get_mut(i)) else {
            return;
        };
        let b = &b.inertial;
        let ma = a_com * b.mass;
        *fi = ma;
        *mi = b.inertia * alpha + cross(&(kin.com[i] - kin.origin[i]), &ma);
    });
    add_loads(kin, loads, nb, &mut f, &mut m);
    inward(model, kin, f, m)
}

/// Subtracts external loads from each body's force and moment about its joint.
fn add_loads<const N: usize>(
    kin: &Kinematics<N>,
    loads: &[ExternalLoad],
    nb: usize,
    f: &mut [Vector2<f64>; N],
    m: &mut [f64; N],
) {
    for e in loads {
        if e.body < nb
            && let (Some(fb), Some(mb), Some(o)) =
                (f.get_mut(e.body), m.get_mut(e.body), kin.origin.get(e.body))
        {
            *fb -= e.force;
            *mb -= e.torque + cross(&(e.point - o), &e.force);
        }
    }
}

/// The inward pass: each body's force and moment pushed onto its parent, tips first.
fn inward<const N: usize>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    mut f: [Vector2<f64>; N],
    mut m: [f64; N],
) -> InverseDynamics<N> {
    let mut tau = SVector::<f64, N>::zeros();
    for (i, b) in model.bodies().iter().enumerate().skip(1).rev() {
        let p = b.parent;
        let dof = model.joint_dof(i);
        if i >= N || p >= N || dof >= N {
            continue;
        }
        tau[dof] = m[i];
        let d = kin.origin[i] - kin.origin[p];
        let fi = f[i];
        f[p] += fi;
        m[p] += m[i] + cross(&d, &fi);
    }
    let base_dofs = model.base_dofs();
    if base_dofs == 3 {
        tau[0] = f[0].x;
        tau[1] = f[0].y;
        tau[2] = m[0];
    }
    InverseDynamics {
        tau,
        joint_force: f,
        base_dofs,
        base_moment: m[0],
    }
}

/// Where a closed chain is cut: the second grasp (paper §4: "conceptually cutting the closed
/// chain into two").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChainCut {
    /// The cup on the object where the loop is cut (second grasp point).
    pub object_cup: PointId,
    /// The arm tip that holds that cup.
    pub tip: PointId,
    /// The passive pin of the first grasp: the body whose joint is the gripper pin (the object).
    pub passive_body: BodyId,
}

/// Joint torques and internal force of a closed chain with a commanded squeeze.
#[derive(Clone, Debug)]
pub struct ClosedChainDynamics<const N: usize> {
    /// Generalized forces with the cut force applied; the passive pin entry is ≈ 0.
    pub dynamics: InverseDynamics<N>,
    /// Cut force λ on the object at the cut cup, from the tip (N, world); −λ acts on the tip.
    pub cut_force: Vector2<f64>,
    /// Unit vector along the grasp line, from the cut cup towards the first grasp.
    pub grasp_line: Vector2<f64>,
    /// Internal force along the grasp line λ·n̂ (N, positive squeezing the object).
    pub internal_force: f64,
    /// Torque left on the passive pin (N·m); zero to rounding.
    pub passive_torque: f64,
}

/// Why the closed-chain split failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClosedChainError {
    /// The cut names a point or body the model does not have.
    BadCut,
    /// The passive pin cannot be balanced by a force at the cut (cut cup on the pin axis).
    Degenerate,
}

impl core::fmt::Display for ClosedChainError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ClosedChainError::BadCut => "the cut names a point or body the model does not have",
            ClosedChainError::Degenerate => {
                "no force at the cut balances the passive pin (the cut cup lies on the pin axis)"
            }
        })
    }
}

impl core::error::Error for ClosedChainError {}

/// The squeeze split of DESIGN.md: the cut force λ (2 components) is not free, for the passive
/// grasp pin must carry zero torque. τ_passive(λ) = τ₀ + g·λ is affine in λ, so
/// λ = λ_particular + s n̂ with n̂ ⟂ g along the grasp line and s the commanded `squeeze` (N).
pub fn closed_chain_inverse_dynamics<const N: usize>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    udot: &SVector<f64, N>,
    loads: &[ExternalLoad],
    cut: &ChainCut,
    squeeze: f64,
) -> Result<ClosedChainDynamics<N>, ClosedChainError> {
    let cup = model
        .point(cut.object_cup)
        .ok_or(ClosedChainError::BadCut)?;
    let tip = model.point(cut.tip).ok_or(ClosedChainError::BadCut)?;
    if cut.passive_body == 0 || cut.passive_body >= model.n_bodies() {
        return Err(ClosedChainError::BadCut);
    }
    let r_cup = kin.world_point(cup.body, &cup.local);
    let r_tip = kin.world_point(tip.body, &tip.local);
    let passive = model.joint_dof(cut.passive_body);
    let Some(&first_grasp) = kin.origin.get(cut.passive_body) else {
        return Err(ClosedChainError::BadCut);
    };
    if passive >= N {
        return Err(ClosedChainError::BadCut);
    }
    let base = inverse_dynamics(model, kin, udot, loads);
    let tau0 = base.tau[passive];
    // g = ∂τ_passive/∂λ: the load +λ at the cup and −λ at the tip enter the recursion as
    // −(v_r^cup − v_r^tip)·λ on every speed r.
    let mut g = Vector2::zeros();
    kin.for_each_partial(model, cup.body, &r_cup, |s, v, _| {
        if s == passive {
            g -= v;
        }
    });
    kin.for_each_partial(model, tip.body, &r_tip, |s, v, _| {
        if s == passive {
            g += v;
        }
    });
    let g2 = g.norm_squared();
    if g2.is_nan() || g2 <= 1e-18 {
        return Err(ClosedChainError::Degenerate);
    }
    let mut n = perp(&g) / libm::sqrt(g2);
    if n.dot(&(first_grasp - r_cup)) < 0.0 {
        n = -n;
    }
    let lambda = g * (-tau0 / g2) + n * squeeze;
    let all = [
        ExternalLoad {
            body: cup.body,
            point: r_cup,
            force: lambda,
            torque: 0.0,
        },
        ExternalLoad {
            body: tip.body,
            point: r_tip,
            force: -lambda,
            torque: 0.0,
        },
    ];
    // τ is linear in the loads: add the cut loads' contribution to the free-chain torques.
    let cut_only = inverse_dynamics_loads_only(model, kin, &all);
    let mut dynamics = base;
    for (t, c) in dynamics
        .tau
        .iter_mut()
        .zip(&cut_only.tau)
        .take(model.dofs())
    {
        *t += c;
    }
    for (f, c) in dynamics
        .joint_force
        .iter_mut()
        .zip(&cut_only.joint_force)
        .take(model.n_bodies())
    {
        *f += c;
    }
    dynamics.base_moment += cut_only.base_moment;
    let passive_torque = dynamics.tau[passive];
    Ok(ClosedChainDynamics {
        dynamics,
        cut_force: lambda,
        grasp_line: n,
        internal_force: lambda.dot(&n),
        passive_torque,
    })
}

/// The recursion with the loads alone: what they add to the generalized forces.
fn inverse_dynamics_loads_only<const N: usize>(
    model: &Model<N>,
    kin: &Kinematics<N>,
    loads: &[ExternalLoad],
) -> InverseDynamics<N> {
    let mut f = [Vector2::zeros(); N];
    let mut m = [0.0; N];
    add_loads(kin, loads, model.n_bodies(), &mut f, &mut m);
    inward(model, kin, f, m)
}
