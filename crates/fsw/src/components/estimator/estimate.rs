//! The estimate the estimator keeps: the robot model in its configuration, the state, and the
//! kinematics at it.

use super::*;

/// The estimate: the robot model in its configuration, the state, and the kinematics at it.
#[derive(Clone, Debug)]
pub struct Estimate {
    /// The model (bodies, points, what is held).
    pub robot: ArlRobot,
    /// Total mass of the model (kg).
    pub total_mass: f64,
    /// A vision fix has been taken: the base pose is known.
    pub initialized: bool,
    /// Base pose (m, m, rad), table frame.
    pub pose: [f64; 3],
    /// Base velocity (m/s, m/s, rad/s), table frame.
    pub velocity: [f64; 3],
    /// Joint angles (rad).
    pub q: [f64; JOINT_COUNT],
    /// Joint rates (rad/s).
    pub qd: [f64; JOINT_COUNT],
    /// Held object's angle relative to its holding forearm and its rate (rad, rad/s).
    pub object_q: f64,
    /// Rate of `object_q` (rad/s).
    pub object_u: f64,
    /// Linear momentum (N·s) and central angular momentum (N·m·s).
    pub momentum: [f64; 3],
    /// Norm of the last vision position innovation (m).
    pub innovation: f64,
    /// Observed minus commanded base acceleration (m/s², table frame), averaged over 1 s.
    pub unmodelled: [f64; 2],
    /// The torque about the centre of mass nobody commanded (N·m), averaged as
    /// [`Estimate::unmodelled`].
    pub unmodelled_torque: f64,
    /// Each joint's RVDT change minus its integrated rate, leaking over [`RVDT_WINDOW`] (rad):
    /// noise for a healthy pair, −∫q̇ dt for an RVDT stuck on a moving joint.
    pub rvdt_residual: [f64; JOINT_COUNT],
    /// Joints whose angle comes from their integrated rate, their RVDT judged stuck.
    pub angle_from_rate: [bool; JOINT_COUNT],
    /// Each motor's torque fit: the torque sent against the torque the joints' motion implies
    /// through the model (inverse dynamics at the measured accelerations).
    pub motor_fit: [MotorFit; JOINT_COUNT],
    /// Arms judged unable to act (a dead motor): their joints are passive, torques zero.
    pub limp: [bool; 2],
    /// Kinematics at the estimate.
    pub kin: Kinematics<ARL_CAPACITY>,
    /// [J^L; J^H] at the estimate (it does not depend on the speeds); `None` if the model would
    /// not assemble.
    pub momentum_rows: Option<AugmentedJacobian<ARL_CAPACITY>>,
}

impl Estimate {
    /// The estimate of `robot` (in its configuration) at coordinates `q` and speeds `u`
    /// ([x, y, θ, joints…, held object's pin]): a state to check the control laws at.
    pub fn at_state(robot: ArlRobot, q: &V, u: &V) -> Self {
        let mut e = Self {
            total_mass: robot.model.total_mass(),
            kin: Kinematics::new(&robot.model, q, u),
            robot,
            initialized: true,
            pose: [q[0], q[1], q[2]],
            velocity: [u[0], u[1], u[2]],
            q: core::array::from_fn(|j| q[3 + j]),
            qd: core::array::from_fn(|j| u[3 + j]),
            object_q: q[OBJECT_COORDINATE],
            object_u: u[OBJECT_COORDINATE],
            momentum: [0.0; 3],
            innovation: 0.0,
            unmodelled: [0.0; 2],
            unmodelled_torque: 0.0,
            rvdt_residual: [0.0; JOINT_COUNT],
            angle_from_rate: [false; JOINT_COUNT],
            motor_fit: [MotorFit::default(); JOINT_COUNT],
            limp: [false; 2],
            momentum_rows: None,
        };
        e.refresh();
        e
    }

    /// Base pose and velocity as the segments carry base-frame references.
    pub fn base(&self) -> BaseState {
        BaseState {
            pose: Vector3::from(self.pose),
            velocity: Vector3::from(self.velocity),
        }
    }

    /// Base pose.
    pub fn pose2(&self) -> Pose2 {
        Pose2 {
            x: self.pose[0],
            y: self.pose[1],
            theta: self.pose[2],
        }
    }

    /// Tip `a`'s position (m, table frame).
    pub fn tip(&self, a: usize) -> Vector2<f64> {
        self.kin
            .point_position(&self.robot.model, self.robot.tips[a])
            .unwrap_or_else(Vector2::zeros)
    }

    /// Tip `a`'s velocity (m/s, table frame).
    pub fn tip_velocity(&self, a: usize) -> Vector2<f64> {
        self.kin
            .point_velocity(&self.robot.model, self.robot.tips[a])
            .unwrap_or_else(Vector2::zeros)
    }

    /// Tip `a`'s position relative to the base, in the base frame (m).
    pub fn tip_in_base_frame(&self, a: usize) -> Vector2<f64> {
        let tip = self.tip(a);
        rotate_by(
            -self.pose[2],
            &Vector2::new(tip.x - self.pose[0], tip.y - self.pose[1]),
        )
    }

    /// The held object's reference point (its centre of mass) and heading, table frame, and
    /// their rates; `None` unless one is held.
    pub fn object(&self) -> Option<(Vector3, Vector3)> {
        let (body, reference, _) = self.robot.held_object()?;
        let m = &self.robot.model;
        let p = self.kin.point_position(m, reference)?;
        let v = self.kin.point_velocity(m, reference)?;
        Some((
            Vector3::new(p.x, p.y, *self.kin.angle.get(body)?),
            Vector3::new(v.x, v.y, *self.kin.omega.get(body)?),
        ))
    }

    /// Rotational inertia the base sees: the system's about its centre of mass (kg·m²).
    pub fn system_inertia(&self) -> f64 {
        self.momentum_rows
            .as_ref()
            .map_or(1.0, |js| js.j[(2, 2)].max(1e-3))
    }

    /// The thrust `w` (base frame) as a load on the base at the estimate.
    pub fn thrust_load(&self, w: &Wrench) -> ExternalLoad {
        let f = rotate_by(self.pose[2], &Vector2::new(w.fx, w.fy));
        ExternalLoad {
            body: 0,
            point: self.kin.origin[0],
            force: f,
            torque: w.tz,
        }
    }

    /// Base acceleration the thrust `w` (base frame) gives the whole robot (m/s², table frame).
    pub fn thrust_acceleration(&self, w: &Wrench) -> [f64; 2] {
        let f = rotate_by(self.pose[2], &Vector2::new(w.fx, w.fy));
        [f.x / self.total_mass, f.y / self.total_mass]
    }

    pub(super) fn state(&self) -> (V, V) {
        let mut q = V::zeros();
        let mut u = V::zeros();
        for i in 0..3 {
            q[i] = self.pose[i];
            u[i] = self.velocity[i];
        }
        for j in 0..JOINT_COUNT {
            q[3 + j] = self.q[j];
            u[3 + j] = self.qd[j];
        }
        if self.robot.held_object().is_some() {
            q[OBJECT_COORDINATE] = self.object_q;
            u[OBJECT_COORDINATE] = self.object_u;
        }
        (q, u)
    }

    /// Speeds beyond the base: the joint rates, and the object pin's while it is held.
    pub(super) fn internal_speeds(&self) -> ([f64; ARL_CAPACITY - 3], usize) {
        let mut s = [0.0; ARL_CAPACITY - 3];
        s[..JOINT_COUNT].copy_from_slice(&self.qd);
        let mut n = JOINT_COUNT;
        if self.robot.held_object().is_some() {
            s[n] = self.object_u;
            n += 1;
        }
        (s, n)
    }

    /// Recomputes the kinematics and the momentum rows at the current state.
    pub(super) fn refresh(&mut self) {
        let (q, u) = self.state();
        self.kin = Kinematics::new(&self.robot.model, &q, &u);
        self.momentum_rows = AugmentedJacobian::assemble(
            &self.robot.model,
            &self.kin,
            &[
                Objective::LinearMomentumRate,
                Objective::AngularMomentumRate,
            ],
        )
        .ok();
    }

    /// Base velocity from the momenta and the internal speeds.
    pub(super) fn base_velocity_from_momentum(&self) -> Option<[f64; 3]> {
        let js = self.momentum_rows.as_ref()?;
        let mut a = [[0.0; 3]; 3];
        let mut b = [0.0; 3];
        let (w, n) = self.internal_speeds();
        for r in 0..3 {
            let mut s = self.momentum[r];
            for j in 0..n {
                s -= js.j[(r, 3 + j)] * w[j];
            }
            b[r] = s;
            for c in 0..3 {
                a[r][c] = js.j[(r, c)];
            }
        }
        crate::base::num::solve3(a, b)
    }

    /// The momenta that make the base move at `v` with the current internal speeds.
    pub(super) fn momentum_for(&self, v: [f64; 3]) -> Option<[f64; 3]> {
        let js = self.momentum_rows.as_ref()?;
        let (w, n) = self.internal_speeds();
        let mut m = [0.0; 3];
        for (r, mr) in m.iter_mut().enumerate() {
            for c in 0..3 {
                *mr += js.j[(r, c)] * v[c];
            }
            for j in 0..n {
                *mr += js.j[(r, 3 + j)] * w[j];
            }
        }
        Some(m)
    }
}
