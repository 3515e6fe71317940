//! Kinematics of the spatial tree: frame poses, velocities and bias accelerations, centre of
//! mass, momenta and Jacobians (paper §1.1, §2, §5), all in the world frame.

use nalgebra::{
    Isometry3, Matrix3, Rotation3, SMatrix, SVector, Translation3, Unit, UnitQuaternion, Vector3,
};

use super::model::{BodyId, FrameId, JointKind, SpatialBase, SpatialModel};

/// The state of a spatial model: base pose, joint coordinates and generalized speeds.
///
/// `q` has the layout of `u` (see [`SpatialModel`]); its base entries are unused, the base pose
/// being `base`. For a fixed base, `base` is ignored and the model's pose used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialState<const N: usize> {
    /// Base frame to world (m, unit quaternion).
    pub base: Isometry3<f64>,
    /// Joint coordinates qⁱ (rad or m) at their speeds' indices.
    pub q: SVector<f64, N>,
    /// Generalized speeds u (m/s, rad/s).
    pub u: SVector<f64, N>,
}

impl<const N: usize> SpatialState<N> {
    /// At the base pose `base` with all joint coordinates and speeds zero.
    pub fn at_rest(base: Isometry3<f64>) -> Self {
        Self {
            base,
            q: SVector::zeros(),
            u: SVector::zeros(),
        }
    }

    /// The configuration moved by `h` along the speeds `du` (s × rad/s or m/s): joints
    /// qⁱ += h duⁱ, base position += h v, base orientation ← exp(h ω) · orientation (ω in the
    /// world, as the base speeds are). Speeds unchanged.
    pub fn displaced(&self, model: &SpatialModel<N>, du: &SVector<f64, N>, h: f64) -> Self {
        let mut s = *self;
        if model.base_dofs() == 6 {
            let v = Vector3::new(du[0], du[1], du[2]);
            let w = Vector3::new(du[3], du[4], du[5]);
            s.base.translation.vector += v * h;
            s.base.rotation = UnitQuaternion::from_scaled_axis(w * h) * s.base.rotation;
        }
        for i in 1..model.n_bodies() {
            if let Some(k) = model.joint_dof(i) {
                s.q[k] += h * du[k];
            }
        }
        s
    }
}

/// Everything the rows and the recursions need about one state, from one outward pass.
///
/// "Bias" accelerations are those with u̇ = 0: the J̇u part of every acceleration (paper §2.1).
/// With ωᵖ the parent's angular velocity, λⁱ the world joint axis and d = rⁱ − rᵖ:
/// αⁱ_b = αᵖ_b + ωᵖ × λⁱ q̇ⁱ (revolute), aⁱ_b = aᵖ_b + αᵖ_b × d + ωᵖ × (vⁱ − vᵖ) [+ ωᵖ × λⁱ q̇ⁱ
/// prismatic].
#[derive(Clone, Debug)]
pub struct SpatialKinematics<const N: usize> {
    n_bodies: usize,
    /// Orientation of each body frame (body to world).
    pub rot: [Matrix3<f64>; N],
    /// World position of each body frame's origin rⁱ (m): its joint, the base's reference point.
    pub origin: [Vector3<f64>; N],
    /// World joint axis λⁱ (unit); zero for the base and fixed joints.
    pub axis: [Vector3<f64>; N],
    /// Joint speed q̇ⁱ (rad/s or m/s); zero for the base and fixed joints.
    pub speed: [f64; N],
    /// World position of each centre of mass rⁱ* (m).
    pub com: [Vector3<f64>; N],
    /// Central inertia in the world frame, Rⁱ Iⁱ Rⁱᵀ (kg·m²).
    pub inertia: [Matrix3<f64>; N],
    /// Angular velocity ωⁱ (rad/s).
    pub omega: [Vector3<f64>; N],
    /// Velocity of each frame origin vⁱ (m/s).
    pub v_origin: [Vector3<f64>; N],
    /// Velocity of each centre of mass vⁱ* (m/s).
    pub v_com: [Vector3<f64>; N],
    /// Bias angular acceleration αⁱ_b (rad/s²).
    pub alpha_bias: [Vector3<f64>; N],
    /// Bias acceleration of each frame origin (m/s²).
    pub a_origin_bias: [Vector3<f64>; N],
    /// Bias acceleration of each centre of mass (m/s²).
    pub a_com_bias: [Vector3<f64>; N],
    /// Total mass (kg).
    pub total_mass: f64,
    /// System centre of mass r^cm (m).
    pub system_com: Vector3<f64>,
    /// Velocity of the system centre of mass (m/s).
    pub system_com_velocity: Vector3<f64>,
}

/// x × y.
#[inline(always)]
pub(crate) fn cross(x: &Vector3<f64>, y: &Vector3<f64>) -> Vector3<f64> {
    x.cross(y)
}

impl<const N: usize> SpatialKinematics<N> {
    /// One outward pass over the tree at `state`.
    pub fn new(model: &SpatialModel<N>, state: &SpatialState<N>) -> Self {
        let z = Vector3::zeros();
        let mut k = Self {
            n_bodies: model.n_bodies(),
            rot: [Matrix3::identity(); N],
            origin: [z; N],
            axis: [z; N],
            speed: [0.0; N],
            com: [z; N],
            inertia: [Matrix3::zeros(); N],
            omega: [z; N],
            v_origin: [z; N],
            v_com: [z; N],
            alpha_bias: [z; N],
            a_origin_bias: [z; N],
            a_com_bias: [z; N],
            total_mass: 0.0,
            system_com: z,
            system_com_velocity: z,
        };
        let (q, u) = (&state.q, &state.u);
        let base = match model.base() {
            SpatialBase::Free => {
                k.v_origin[0] = Vector3::new(u[0], u[1], u[2]);
                k.omega[0] = Vector3::new(u[3], u[4], u[5]);
                state.base
            }
            SpatialBase::Fixed(p) => p,
        };
        k.rot[0] = base.rotation.to_rotation_matrix().into_inner();
        k.origin[0] = base.translation.vector;
        let mut mass = 0.0;
        let mut first = z;
        let mut momentum = z;
        for (i, b) in model.bodies().iter().enumerate() {
            if i > 0 {
                let p = b.parent.min(i - 1);
                let j = &b.joint;
                let r_joint = k.rot[p] * j.origin.rotation.to_rotation_matrix().into_inner();
                let o = k.origin[p] + k.rot[p] * j.origin.translation.vector;
                let a = r_joint * j.axis;
                let (wp, vp, ap_b, alp_b) = (
                    k.omega[p],
                    k.v_origin[p],
                    k.a_origin_bias[p],
                    k.alpha_bias[p],
                );
                let (qi, ui) = match model.joint_dof(i) {
                    Some(s) => (q[s], u[s]),
                    None => (0.0, 0.0),
                };
                let (rot, origin, omega, v, alpha_b, extra) = match j.kind {
                    JointKind::Revolute => {
                        let rq = Rotation3::from_axis_angle(&Unit::new_unchecked(j.axis), qi);
                        let v = vp + cross(&wp, &(o - k.origin[p]));
                        (
                            r_joint * rq.into_inner(),
                            o,
                            wp + a * ui,
                            v,
                            alp_b + cross(&wp, &a) * ui,
                            z,
                        )
                    }
                    JointKind::Prismatic => {
                        let origin = o + a * qi;
                        let v = vp + cross(&wp, &(origin - k.origin[p])) + a * ui;
                        (r_joint, origin, wp, v, alp_b, cross(&wp, &a) * ui)
                    }
                    JointKind::Fixed => {
                        let v = vp + cross(&wp, &(o - k.origin[p]));
                        (r_joint, o, wp, v, alp_b, z)
                    }
                };
                let d = origin - k.origin[p];
                k.rot[i] = rot;
                k.origin[i] = origin;
                if j.kind != JointKind::Fixed {
                    k.axis[i] = a;
                    k.speed[i] = ui;
                }
                k.omega[i] = omega;
                k.v_origin[i] = v;
                k.alpha_bias[i] = alpha_b;
                k.a_origin_bias[i] = ap_b + cross(&alp_b, &d) + cross(&wp, &(v - vp)) + extra;
            }
            let inr = &b.inertial;
            let r = k.rot[i] * inr.com;
            k.com[i] = k.origin[i] + r;
            k.inertia[i] = k.rot[i] * inr.inertia * k.rot[i].transpose();
            let w = k.omega[i];
            k.v_com[i] = k.v_origin[i] + cross(&w, &r);
            k.a_com_bias[i] =
                k.a_origin_bias[i] + cross(&k.alpha_bias[i], &r) + cross(&w, &cross(&w, &r));
            mass += inr.mass;
            first += k.com[i] * inr.mass;
            momentum += k.v_com[i] * inr.mass;
        }
        k.total_mass = mass;
        if mass > 0.0 {
            k.system_com = first / mass;
            k.system_com_velocity = momentum / mass;
        }
        k
    }

    /// Number of bodies the pass covered.
    pub fn n_bodies(&self) -> usize {
        self.n_bodies
    }

    /// World position of a point at `local` in body `i` (m).
    pub fn world_point(&self, i: BodyId, local: &Vector3<f64>) -> Vector3<f64> {
        match (self.origin.get(i), self.rot.get(i)) {
            (Some(o), Some(r)) => o + r * local,
            _ => Vector3::zeros(),
        }
    }

    /// Pose of body `i`'s frame (body to world).
    pub fn body_pose(&self, i: BodyId) -> Option<Isometry3<f64>> {
        let (o, r) = (self.origin.get(i)?, self.rot.get(i)?);
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
        Some(Isometry3::from_parts(Translation3::from(*o), rot))
    }

    /// Pose of the named frame `f` (frame to world).
    pub fn frame_pose(&self, model: &SpatialModel<N>, f: FrameId) -> Option<Isometry3<f64>> {
        let fr = model.frame(f)?;
        Some(self.body_pose(fr.body)? * fr.local)
    }

    /// Velocity of the world point `r` moving with body `i` (m/s).
    pub fn velocity_at(&self, i: BodyId, r: &Vector3<f64>) -> Vector3<f64> {
        match (self.v_origin.get(i), self.omega.get(i), self.origin.get(i)) {
            (Some(v), Some(w), Some(o)) => v + cross(w, &(r - o)),
            _ => Vector3::zeros(),
        }
    }

    /// Bias acceleration of the world point `r` moving with body `i` (m/s²):
    /// aⁱ_b + αⁱ_b × ρ + ωⁱ × (ωⁱ × ρ), ρ = r − rⁱ.
    pub fn bias_acceleration_at(&self, i: BodyId, r: &Vector3<f64>) -> Vector3<f64> {
        match (
            self.a_origin_bias.get(i),
            self.alpha_bias.get(i),
            self.omega.get(i),
            self.origin.get(i),
        ) {
            (Some(a), Some(al), Some(w), Some(o)) => {
                let rho = r - o;
                a + cross(al, &rho) + cross(w, &cross(w, &rho))
            }
            _ => Vector3::zeros(),
        }
    }

    /// Calls `f(s, vₛ, ωₛ)` for every speed s moving the world point `r` of body `i`: its partial
    /// velocity vₛ = ∂v/∂uₛ and partial angular velocity ωₛ = ∂ωⁱ/∂uₛ (Kane; paper §2.1).
    /// Revolute: ωₛ = λ, vₛ = λ × (r − rʲ); prismatic: ωₛ = 0, vₛ = λ; free base: unit vectors,
    /// with vₛ = eₛ × (r − r⁰) for the base's rotations.
    #[inline]
    pub fn for_each_partial(
        &self,
        model: &SpatialModel<N>,
        i: BodyId,
        r: &Vector3<f64>,
        mut f: impl FnMut(usize, Vector3<f64>, Vector3<f64>),
    ) {
        let bodies = model.bodies();
        let mut k = i;
        let z = Vector3::zeros();
        while k > 0 && k < self.n_bodies {
            let Some(b) = bodies.get(k) else { break };
            if let (Some(s), Some(a), Some(o)) =
                (model.joint_dof(k), self.axis.get(k), self.origin.get(k))
            {
                match b.joint.kind {
                    JointKind::Revolute => f(s, cross(a, &(r - o)), *a),
                    JointKind::Prismatic => f(s, *a, z),
                    JointKind::Fixed => {}
                }
            }
            k = b.parent.min(k - 1);
        }
        if model.base_dofs() == 6 {
            let rho = r - self.origin[0];
            for (s, e) in [Vector3::x(), Vector3::y(), Vector3::z()]
                .iter()
                .enumerate()
            {
                f(s, *e, z);
                f(s + 3, cross(e, &rho), *e);
            }
        }
    }

    /// The frame Jacobian of the world point `r` moving with body `i`: rows 0..3 map u to its
    /// angular velocity ωⁱ, rows 3..6 to its velocity v_r (the 6 × n Jacobian of §5).
    pub fn jacobian(
        &self,
        model: &SpatialModel<N>,
        i: BodyId,
        r: &Vector3<f64>,
    ) -> SMatrix<f64, 6, N> {
        let mut j = SMatrix::<f64, 6, N>::zeros();
        self.for_each_partial(model, i, r, |s, v, w| {
            for a in 0..3 {
                j[(a, s)] = w[a];
                j[(a + 3, s)] = v[a];
            }
        });
        j
    }

    /// The 3 × n point Jacobian of the world point `r` moving with body `i`: v_r = J u.
    pub fn point_jacobian(
        &self,
        model: &SpatialModel<N>,
        i: BodyId,
        r: &Vector3<f64>,
    ) -> SMatrix<f64, 3, N> {
        self.jacobian(model, i, r).fixed_rows::<3>(3).into_owned()
    }

    /// Linear momentum L = Σ mⁱ vⁱ* (kg·m/s).
    pub fn linear_momentum(&self) -> Vector3<f64> {
        self.system_com_velocity * self.total_mass
    }

    /// Angular momentum about the fixed world point `r`: H_r = Σ Iⁱ ωⁱ + (rⁱ* − r) × mⁱ vⁱ*
    /// (kg·m²/s).
    pub fn angular_momentum_about(
        &self,
        model: &SpatialModel<N>,
        r: &Vector3<f64>,
    ) -> Vector3<f64> {
        let mut h = Vector3::zeros();
        for (i, b) in model.bodies().iter().enumerate().take(self.n_bodies) {
            h += self.inertia[i] * self.omega[i]
                + cross(&(self.com[i] - r), &(self.v_com[i] * b.inertial.mass));
        }
        h
    }

    /// Angular momentum about the system centre of mass H (kg·m²/s) (§2.2).
    pub fn central_angular_momentum(&self, model: &SpatialModel<N>) -> Vector3<f64> {
        self.angular_momentum_about(model, &self.system_com)
    }

    /// Kinetic energy ½ Σ (mⁱ |vⁱ*|² + ωⁱ·Iⁱωⁱ) (J).
    pub fn kinetic_energy(&self, model: &SpatialModel<N>) -> f64 {
        let mut e = 0.0;
        for (i, b) in model.bodies().iter().enumerate().take(self.n_bodies) {
            e += b.inertial.mass * self.v_com[i].norm_squared()
                + self.omega[i].dot(&(self.inertia[i] * self.omega[i]));
        }
        0.5 * e
    }
}
