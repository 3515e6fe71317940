//! Kinematics of the tree: body poses, point positions, velocities and bias accelerations,
//! the system centre of mass and the momenta (paper §1.1, §2.2).

use nalgebra::{SVector, Vector2};

use crate::model::{BaseJoint, BodyId, Model, PointId};
use crate::planar::{cross, perp, rotate, sin_cos};

/// Per-subtree mass moments, from [`Kinematics::subtree_moments`].
#[derive(Clone, Debug)]
pub struct SubtreeMoments<const N: usize> {
    /// Subtree mass (kg).
    pub mass: [f64; N],
    /// Subtree first moment Σ m r* about the world origin (kg·m).
    pub first: [Vector2<f64>; N],
    /// Subtree second moment Σ (I + m |r*|²) about the world origin (kg·m²).
    pub second: [f64; N],
}

/// Everything the rows and the recursion need about one state (q, u), from one outward pass.
///
/// "Bias" accelerations are those with u̇ = 0: the J̇u part of every acceleration (paper §2.1).
/// In the plane only the centripetal −ω²r terms survive.
#[derive(Clone, Debug)]
pub struct Kinematics<const N: usize> {
    n_bodies: usize,
    /// Absolute heading φⁱ of each body frame (rad).
    pub angle: [f64; N],
    /// (cos φⁱ, sin φⁱ).
    pub rot: [(f64, f64); N],
    /// World position of each body's frame origin (its joint; the base's reference point) (m).
    pub origin: [Vector2<f64>; N],
    /// World position of each centre of mass rⁱ* (m).
    pub com: [Vector2<f64>; N],
    /// Angular velocity ωⁱ (rad/s).
    pub omega: [f64; N],
    /// Velocity of each frame origin (m/s).
    pub v_origin: [Vector2<f64>; N],
    /// Velocity of each centre of mass vⁱ* (m/s).
    pub v_com: [Vector2<f64>; N],
    /// Bias acceleration of each frame origin (m/s²).
    pub a_origin_bias: [Vector2<f64>; N],
    /// Bias acceleration of each centre of mass (m/s²).
    pub a_com_bias: [Vector2<f64>; N],
    /// Total mass (kg).
    pub total_mass: f64,
    /// System centre of mass r^cm (m).
    pub system_com: Vector2<f64>,
    /// Velocity of the system centre of mass (m/s).
    pub system_com_velocity: Vector2<f64>,
}

impl<const N: usize> Kinematics<N> {
    /// One outward pass over the tree at coordinates `q` and speeds `u` (first `model.dofs()`
    /// entries used).
    pub fn new(model: &Model<N>, q: &SVector<f64, N>, u: &SVector<f64, N>) -> Self {
        let z = Vector2::zeros();
        let mut k = Self {
            n_bodies: model.n_bodies(),
            angle: [0.0; N],
            rot: [(1.0, 0.0); N],
            origin: [z; N],
            com: [z; N],
            omega: [0.0; N],
            v_origin: [z; N],
            v_com: [z; N],
            a_origin_bias: [z; N],
            a_com_bias: [z; N],
            total_mass: 0.0,
            system_com: z,
            system_com_velocity: z,
        };
        match model.base() {
            BaseJoint::Free => {
                k.origin[0] = Vector2::new(q[0], q[1]);
                k.angle[0] = q[2];
                k.v_origin[0] = Vector2::new(u[0], u[1]);
                k.omega[0] = u[2];
            }
            BaseJoint::Fixed { x, y, theta } => {
                k.origin[0] = Vector2::new(x, y);
                k.angle[0] = theta;
            }
        }
        // Sums in locals: the struct is never borrowed while it is built, so it is built in the
        // caller's place rather than copied there.
        let (mut total_mass, mut mass_com, mut mass_v_com) = (0.0, z, z);
        for (i, b) in model.bodies().iter().enumerate() {
            // Parents come first, every joint has its coordinate and the bodies fit the
            // capacity (the model refuses anything else): the guards only let the optimiser
            // drop the bounds checks.
            if i >= N {
                break;
            }
            if i > 0 {
                let p = b.parent;
                let dof = model.joint_dof(i);
                if p >= N || dof >= N {
                    continue;
                }
                let d = rotate(k.rot[p], &b.joint);
                k.angle[i] = k.angle[p] + b.joint_offset + q[dof];
                k.origin[i] = k.origin[p] + d;
                k.omega[i] = k.omega[p] + u[dof];
                k.v_origin[i] = k.v_origin[p] + perp(&d) * k.omega[p];
                k.a_origin_bias[i] = k.a_origin_bias[p] - d * (k.omega[p] * k.omega[p]);
            }
            let (s, c) = sin_cos(k.angle[i]);
            k.rot[i] = (c, s);
            let c_rel = rotate(k.rot[i], &b.inertial.com);
            k.com[i] = k.origin[i] + c_rel;
            k.v_com[i] = k.v_origin[i] + perp(&c_rel) * k.omega[i];
            k.a_com_bias[i] = k.a_origin_bias[i] - c_rel * (k.omega[i] * k.omega[i]);
            let m = b.inertial.mass;
            total_mass += m;
            mass_com += k.com[i] * m;
            mass_v_com += k.v_com[i] * m;
        }
        k.total_mass = total_mass;
        k.system_com = mass_com / total_mass;
        k.system_com_velocity = mass_v_com / total_mass;
        k
    }

    /// Number of bodies this pass covered.
    pub fn n_bodies(&self) -> usize {
        self.n_bodies
    }

    /// World position of a body-fixed point given in body `i`'s frame (m); NaN for a body
    /// past the capacity (never a panic).
    pub fn world_point(&self, i: BodyId, local: &Vector2<f64>) -> Vector2<f64> {
        match (self.origin.get(i), self.rot.get(i)) {
            (Some(o), Some(&r)) => o + rotate(r, local),
            _ => Vector2::repeat(f64::NAN),
        }
    }

    /// Velocity of the point of body `i` at world position `r` (m/s); NaN for a body past the
    /// capacity.
    pub fn velocity_at(&self, i: BodyId, r: &Vector2<f64>) -> Vector2<f64> {
        match (self.v_origin.get(i), self.origin.get(i), self.omega.get(i)) {
            (Some(v), Some(o), Some(&w)) => v + perp(&(r - o)) * w,
            _ => Vector2::repeat(f64::NAN),
        }
    }

    /// Bias acceleration (u̇ = 0) of the point of body `i` at world position `r` (m/s²); NaN
    /// for a body past the capacity.
    pub fn bias_acceleration_at(&self, i: BodyId, r: &Vector2<f64>) -> Vector2<f64> {
        match (
            self.a_origin_bias.get(i),
            self.origin.get(i),
            self.omega.get(i),
        ) {
            (Some(a), Some(o), Some(&w)) => a - (r - o) * (w * w),
            _ => Vector2::repeat(f64::NAN),
        }
    }

    /// World position of a named point (m); `None` if the point is not in the model.
    pub fn point_position(&self, model: &Model<N>, p: PointId) -> Option<Vector2<f64>> {
        let pt = model.point(p)?;
        Some(self.world_point(pt.body, &pt.local))
    }

    /// Velocity of a named point (m/s).
    pub fn point_velocity(&self, model: &Model<N>, p: PointId) -> Option<Vector2<f64>> {
        let pt = model.point(p)?;
        Some(self.velocity_at(pt.body, &self.world_point(pt.body, &pt.local)))
    }

    /// Linear momentum L = Σ mⁱ vⁱ* (N·s), paper §2.2.
    pub fn linear_momentum(&self) -> Vector2<f64> {
        self.system_com_velocity * self.total_mass
    }

    /// Central angular momentum H = Σ (Iⁱ/ⁱ* ωⁱ + (rⁱ* − r^cm) × mⁱ vⁱ*) (N·m·s), paper §2.2.
    pub fn central_angular_momentum(&self, model: &Model<N>) -> f64 {
        model
            .bodies()
            .iter()
            .enumerate()
            .map(|(i, b)| {
                b.inertial.inertia * self.omega[i]
                    + cross(&(self.com[i] - self.system_com), &self.v_com[i]) * b.inertial.mass
            })
            .sum()
    }

    /// Kinetic energy T = ½ Σ (mⁱ |vⁱ*|² + Iⁱ (ωⁱ)²) (J).
    pub fn kinetic_energy(&self, model: &Model<N>) -> f64 {
        model
            .bodies()
            .iter()
            .enumerate()
            .map(|(i, b)| {
                0.5 * (b.inertial.mass * self.v_com[i].norm_squared()
                    + b.inertial.inertia * self.omega[i] * self.omega[i])
            })
            .sum()
    }

    /// Mass, first moment Σ mⁱ rⁱ* (kg·m) and second moment Σ (Iⁱ + mⁱ |rⁱ*|²) (kg·m²) about the
    /// world origin of the subtree rooted at each body: one inward pass, O(ν). The momentum rows
    /// and the composite-rigid-body mass matrix are built from these.
    pub fn subtree_moments(&self, model: &Model<N>) -> SubtreeMoments<N> {
        let mut m = SubtreeMoments {
            mass: [0.0; N],
            first: [Vector2::zeros(); N],
            second: [0.0; N],
        };
        self.subtree_moments_into(model, &mut m);
        m
    }

    /// As [`Self::subtree_moments`], into `m` (entries past the model's bodies untouched).
    pub fn subtree_moments_into(&self, model: &Model<N>, m: &mut SubtreeMoments<N>) {
        let own = m
            .mass
            .iter_mut()
            .zip(m.first.iter_mut())
            .zip(m.second.iter_mut())
            .zip(model.bodies().iter().zip(&self.com));
        for (((mass, first), second), (b, com)) in own {
            let mi = b.inertial.mass;
            *mass = mi;
            *first = com * mi;
            *second = b.inertial.inertia + mi * com.norm_squared();
        }
        for (i, b) in model.bodies().iter().enumerate().skip(1).rev() {
            let p = b.parent;
            if i >= N || p >= N {
                continue;
            }
            m.mass[p] += m.mass[i];
            let f = m.first[i];
            m.first[p] += f;
            m.second[p] += m.second[i];
        }
    }

    /// Calls `f(dof, v_r, ω_r)` for every generalized speed r that moves the point of body `i` at
    /// world position `r_p`: its partial velocity v_r (m/s per unit u_r) and the body's partial
    /// angular velocity ω_r (paper §1.1). Speeds not on the path to the base have zero partials
    /// and are skipped.
    ///
    /// Base x → x̂, base y → ŷ, base θ → ẑ×(r_P − r_base), joint j on the path → ẑ×(r_P − r_j).
    #[inline]
    pub fn for_each_partial(
        &self,
        model: &Model<N>,
        i: BodyId,
        r_p: &Vector2<f64>,
        mut f: impl FnMut(usize, Vector2<f64>, f64),
    ) {
        let mut j = i;
        // Each step goes to a smaller index (parents come first), so the walk ends.
        while j > 0 {
            let (Some(o), Some(b)) = (self.origin.get(j), model.bodies().get(j)) else {
                return;
            };
            f(model.joint_dof(j), perp(&(r_p - o)), 1.0);
            if b.parent >= j {
                return;
            }
            j = b.parent;
        }
        if model.base_dofs() == 3
            && let Some(o) = self.origin.first()
        {
            f(0, Vector2::new(1.0, 0.0), 0.0);
            f(1, Vector2::new(0.0, 1.0), 0.0);
            f(2, perp(&(r_p - o)), 1.0);
        }
    }
}
