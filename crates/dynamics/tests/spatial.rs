//! The spatial (3D) model against checks independent of the code under test: finite differences
//! of the kinematics for every Jacobian and bias term, the composite-rigid-body mass matrix with
//! Kane's bias forces for the Newton–Euler recursion, conservation of momentum in forward
//! simulation, and the planar crate as the special case with every axis along z.

mod common;

use common::{Draws, runner};
use dynamics::Kinematics;
use dynamics::arl::{ARL_CAPACITY, ArlParams, ArlRobot};
use dynamics::inverse::closed_chain_inverse_dynamics;
use dynamics::jacobian::AugmentedJacobian;
use dynamics::mass_matrix::mass_matrix_method;
use dynamics::model::BaseJoint;
use dynamics::rows::ExternalLoad;
use dynamics::rows::Objective;
use dynamics::spatial::planar::{from_planar, planar_speed};
use dynamics::spatial::rows::{
    SpatialCut, SpatialObjective, spatial_closed_chain, write_spatial_objective,
};
use dynamics::spatial::{
    ExternalWrench, Joint, SpatialBase, SpatialBody, SpatialInertial, SpatialKinematics,
    SpatialModel, SpatialState, spatial_forward_dynamics, spatial_inverse_dynamics,
    spatial_mass_matrix, spatial_mass_matrix_method,
};
use dynamics::{Configuration, inverse_dynamics};
use nalgebra::{
    Isometry3, Matrix3, SMatrix, SVector, Translation3, UnitQuaternion, Vector2, Vector3,
};
use proptest::collection::vec;
use proptest::prelude::*;
use std::cell::Cell;

/// A unit quaternion from three draws (uniform on SO(3), Shoemake).
fn quat(d: &mut Draws) -> UnitQuaternion<f64> {
    let (u1, u2, u3) = (d.next(0.0, 1.0), d.next(0.0, 1.0), d.next(0.0, 1.0));
    let tau = 2.0 * core::f64::consts::PI;
    let q = nalgebra::Quaternion::new(
        (u1).sqrt() * (tau * u3).cos(),
        (1.0 - u1).sqrt() * (tau * u2).sin(),
        (1.0 - u1).sqrt() * (tau * u2).cos(),
        (u1).sqrt() * (tau * u3).sin(),
    );
    UnitQuaternion::from_quaternion(q)
}

fn vec3(d: &mut Draws, s: f64) -> Vector3<f64> {
    Vector3::new(d.next(-s, s), d.next(-s, s), d.next(-s, s))
}

/// A physical inertia: principal moments from a random box, rotated randomly.
fn inertial(d: &mut Draws, mass: f64) -> SpatialInertial {
    let (a, b, c) = (d.next(0.05, 0.5), d.next(0.05, 0.5), d.next(0.05, 0.5));
    let k = mass / 12.0;
    let diag = Matrix3::from_diagonal(&Vector3::new(
        k * (b * b + c * c),
        k * (a * a + c * c),
        k * (a * a + b * b),
    ));
    let r = quat(d).to_rotation_matrix().into_inner();
    SpatialInertial {
        mass,
        com: vec3(d, 0.1),
        inertia: r * diag * r.transpose(),
    }
}

/// A random tree of `n` bodies: random parents, kinds (revolute, prismatic, fixed), axes,
/// joint poses and inertias.
fn random_tree<const N: usize>(n: usize, free: bool, d: &mut Draws) -> SpatialModel<N> {
    let base = if free {
        SpatialBase::Free
    } else {
        SpatialBase::Fixed(Isometry3::from_parts(
            Translation3::from(vec3(d, 1.0)),
            quat(d),
        ))
    };
    let mut m = SpatialModel::<N>::new(base, inertial(d, 20.0)).unwrap();
    for i in 1..n {
        let parent = (d.next(0.0, i as f64) as usize).min(i - 1);
        let origin = Isometry3::from_parts(Translation3::from(vec3(d, 0.4)), quat(d));
        let axis = vec3(d, 1.0) + Vector3::new(0.0, 0.0, 0.2);
        let kind = d.next(0.0, 1.0);
        let joint = if kind < 0.6 {
            Joint::revolute(origin, axis)
        } else if kind < 0.85 {
            Joint::prismatic(origin, axis)
        } else {
            Joint::fixed(origin)
        };
        let mass = d.next(0.2, 3.0);
        m.add_body(SpatialBody {
            parent,
            joint,
            inertial: inertial(d, mass),
        })
        .unwrap();
    }
    m
}

fn random_state<const N: usize>(m: &SpatialModel<N>, d: &mut Draws) -> SpatialState<N> {
    let mut s = SpatialState::<N>::at_rest(Isometry3::from_parts(
        Translation3::from(vec3(d, 1.0)),
        quat(d),
    ));
    for k in 0..m.dofs() {
        s.q[k] = d.next(-1.5, 1.5);
        s.u[k] = d.next(-1.0, 1.0);
    }
    s
}

fn random_udot<const N: usize>(m: &SpatialModel<N>, d: &mut Draws) -> SVector<f64, N> {
    let mut v = SVector::<f64, N>::zeros();
    for k in 0..m.dofs() {
        v[k] = d.next(-2.0, 2.0);
    }
    v
}

/// ‖a − b‖∞ / max(‖b‖∞, floor) over `n` entries.
fn rel<const N: usize>(a: &SVector<f64, N>, b: &SVector<f64, N>, n: usize, floor: f64) -> f64 {
    let (mut num, mut den) = (0.0f64, floor);
    for i in 0..n {
        num = num.max((a[i] - b[i]).abs());
        den = den.max(b[i].abs());
    }
    num / den
}

fn rel3(a: &Vector3<f64>, b: &Vector3<f64>, floor: f64) -> f64 {
    (a - b).amax() / b.amax().max(floor)
}

/// World angular velocity from orientations at ±h: vee(ΔR − ΔRᵀ)/2 / 2h, ΔR = R₊ R₋ᵀ. The skew
/// part is sin θ times the axis, θ = 2h|ω|, so its error is θ²/6 ≈ 1e-9 relative (acos of the
/// trace, as a generic log takes, would lose half the digits at these angles).
fn fd_omega(r_plus: &Matrix3<f64>, r_minus: &Matrix3<f64>, h: f64) -> Vector3<f64> {
    let d = r_plus * r_minus.transpose();
    let s = (d - d.transpose()) * 0.5;
    Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)]) / (2.0 * h)
}

const CAP: usize = 24;

/// Every body's origin, centre of mass and a far point: v = J u and ω = J_ω u against central
/// differences of positions and orientations along q̇ = u; the bias accelerations against
/// differences of velocities along the curve with accelerations u̇.
fn check_jacobians_and_bias(
    m: &SpatialModel<CAP>,
    s: &SpatialState<CAP>,
    udot: &SVector<f64, CAP>,
) -> f64 {
    let h = 1e-5;
    let k = SpatialKinematics::new(m, s);
    let kp = SpatialKinematics::new(m, &s.displaced(m, &s.u, h));
    let km = SpatialKinematics::new(m, &s.displaced(m, &s.u, -h));
    // The curve q(t) with q̇(0) = u, q̈(0) = u̇: displaced by ±h along u ± h u̇ / 2, speeds u ± h u̇.
    let curve = |sign: f64| {
        let dir = s.u + udot * (0.5 * sign * h);
        let mut c = s.displaced(m, &dir, sign * h);
        c.u = s.u + udot * (sign * h);
        SpatialKinematics::new(m, &c)
    };
    let (cp, cm) = (curve(1.0), curve(-1.0));
    let mut worst = 0.0f64;
    for i in 0..m.n_bodies() {
        let local_far = Vector3::new(0.3, -0.2, 0.5);
        let pts = [Vector3::zeros(), m.bodies()[i].inertial.com, local_far];
        let j6 = |kin: &SpatialKinematics<CAP>, r: &Vector3<f64>| kin.jacobian(m, i, r);
        for local in pts {
            let r = k.world_point(i, &local);
            let j = j6(&k, &r);
            let ju = j * s.u;
            let v_fd = (kp.world_point(i, &local) - km.world_point(i, &local)) / (2.0 * h);
            let v = Vector3::new(ju[3], ju[4], ju[5]);
            worst = worst.max(rel3(&v, &v_fd, 1.0));
            worst = worst.max(rel3(&k.velocity_at(i, &r), &v_fd, 1.0));
            // a = J u̇ + b against the difference of velocities along the curve.
            let jud = j * udot;
            let a = Vector3::new(jud[3], jud[4], jud[5]) + k.bias_acceleration_at(i, &r);
            let rp = cp.world_point(i, &local);
            let rm = cm.world_point(i, &local);
            let a_fd = (cp.velocity_at(i, &rp) - cm.velocity_at(i, &rm)) / (2.0 * h);
            worst = worst.max(rel3(&a, &a_fd, 1.0));
        }
        let w_fd = fd_omega(&kp.rot[i], &km.rot[i], h);
        let ju = j6(&k, &k.origin[i]) * s.u;
        worst = worst.max(rel3(&Vector3::new(ju[0], ju[1], ju[2]), &w_fd, 1.0));
        worst = worst.max(rel3(&k.omega[i], &w_fd, 1.0));
        let jud = j6(&k, &k.origin[i]) * udot;
        let alpha = Vector3::new(jud[0], jud[1], jud[2]) + k.alpha_bias[i];
        let al_fd = (cp.omega[i] - cm.omega[i]) / (2.0 * h);
        worst = worst.max(rel3(&alpha, &al_fd, 1.0));
    }
    worst
}

#[test]
fn jacobians_and_bias_terms_match_finite_differences() {
    let worst = Cell::new(0.0f64);
    runner(64, 26)
        .run(
            &(vec(0.0f64..1.0, 256), 2usize..CAP - 6, any::<bool>()),
            |(unit, n, free)| {
                let mut d = Draws::new(&unit);
                let m = random_tree::<CAP>(n, free, &mut d);
                let s = random_state(&m, &mut d);
                let udot = random_udot(&m, &mut d);
                let w = check_jacobians_and_bias(&m, &s, &udot);
                worst.set(worst.get().max(w));
                prop_assert!(w < 1e-7, "relative error {w:e} on {n} bodies");
                Ok(())
            },
        )
        .unwrap();
    println!(
        "Jacobians and bias terms against finite differences: worst relative {:.2e}",
        worst.get()
    );
}

/// τ from the recursion against M u̇ + C − Q on random trees of up to 64 bodies, free and fixed,
/// with external wrenches on random bodies.
#[test]
fn recursion_matches_the_mass_matrix_method_on_random_trees() {
    const C64: usize = 70;
    let worst = Cell::new(0.0f64);
    runner(48, 64)
        .run(
            &(vec(0.0f64..1.0, 512), 1usize..=64, any::<bool>()),
            |(unit, n, free)| {
                let mut d = Draws::new(&unit);
                let m = random_tree::<C64>(n, free, &mut d);
                let mut s = SpatialState::<C64>::at_rest(Isometry3::from_parts(
                    Translation3::from(vec3(&mut d, 1.0)),
                    quat(&mut d),
                ));
                let mut udot = SVector::<f64, C64>::zeros();
                for k in 0..m.dofs() {
                    s.q[k] = d.next(-1.5, 1.5);
                    s.u[k] = d.next(-1.0, 1.0);
                    udot[k] = d.next(-2.0, 2.0);
                }
                let k = SpatialKinematics::new(&m, &s);
                let wrenches: Vec<ExternalWrench> = (0..3)
                    .map(|_| {
                        let body = (d.next(0.0, n as f64) as usize).min(n - 1);
                        ExternalWrench {
                            body,
                            point: k.origin[body] + vec3(&mut d, 0.3),
                            force: vec3(&mut d, 10.0),
                            torque: vec3(&mut d, 2.0),
                        }
                    })
                    .collect();
                let rnea = spatial_inverse_dynamics(&m, &k, &udot, &wrenches);
                let crba = spatial_mass_matrix_method(&m, &k, &udot, &wrenches);
                let e = rel(&rnea.tau, &crba, m.dofs(), 1e-9);
                worst.set(worst.get().max(e));
                prop_assert!(e < 1e-12, "relative {e:e} on {n} bodies, free {free}");
                if !free {
                    // A fixed base: the mount's wrench is the total external rate of momentum.
                    let (f0, _) = rnea.base_wrench();
                    prop_assert!(f0.iter().all(|v| v.is_finite()));
                }
                Ok(())
            },
        )
        .unwrap();
    println!(
        "recursion against mass-matrix method, ≤ 64 bodies: worst relative {:.2e}",
        worst.get()
    );
}

/// The mass matrix is symmetric positive definite and ½ uᵀ M u is the kinetic energy summed body
/// by body (an independent check of M itself).
#[test]
fn mass_matrix_gives_the_kinetic_energy() {
    runner(32, 3)
        .run(
            &(vec(0.0f64..1.0, 256), 1usize..CAP - 6, any::<bool>()),
            |(unit, n, free)| {
                let mut d = Draws::new(&unit);
                let m = random_tree::<CAP>(n, free, &mut d);
                let s = random_state(&m, &mut d);
                let k = SpatialKinematics::new(&m, &s);
                let mm = spatial_mass_matrix(&m, &k);
                let e = 0.5 * (s.u.transpose() * mm * s.u)[0];
                let t = k.kinetic_energy(&m);
                prop_assert!((e - t).abs() <= 1e-12 * t.max(1e-9), "{e} vs {t}");
                prop_assert!((mm - mm.transpose()).amax() <= 1e-12 * mm.amax());
                Ok(())
            },
        )
        .unwrap();
}

/// The state as a plain vector for RK4: base position, the quaternion's four coordinates (an
/// ODE in R⁴, q̇ = ½ (0, ω) ⊗ q, normalised between steps: stepping on the group by exp(hω̄)
/// instead, without the dexp correction, would be only second order), joint coordinates, speeds.
#[derive(Clone, Copy)]
struct Flat<const N: usize> {
    /// Angular impulse of the external wrenches about the world origin so far (N·m·s).
    imp: Vector3<f64>,
    p: Vector3<f64>,
    quat: nalgebra::Quaternion<f64>,
    q: SVector<f64, N>,
    u: SVector<f64, N>,
}

impl<const N: usize> Flat<N> {
    fn of(s: &SpatialState<N>) -> Self {
        Self {
            imp: Vector3::zeros(),
            p: s.base.translation.vector,
            quat: *s.base.rotation.quaternion(),
            q: s.q,
            u: s.u,
        }
    }
    fn state(&self) -> SpatialState<N> {
        SpatialState {
            base: Isometry3::from_parts(
                Translation3::from(self.p),
                UnitQuaternion::from_quaternion(self.quat),
            ),
            q: self.q,
            u: self.u,
        }
    }
    fn axpy(&self, d: &Self, h: f64) -> Self {
        Self {
            imp: self.imp + d.imp * h,
            p: self.p + d.p * h,
            quat: self.quat + d.quat * h,
            q: self.q + d.q * h,
            u: self.u + d.u * h,
        }
    }
}

fn rk4<const N: usize>(
    m: &SpatialModel<N>,
    s: &SpatialState<N>,
    h: f64,
    tau: &SVector<f64, N>,
    wrench: &dyn Fn(&SpatialKinematics<N>) -> Vec<ExternalWrench>,
) -> (SpatialState<N>, Vector3<f64>) {
    let rate = |x: &Flat<N>| -> Flat<N> {
        let st = x.state();
        let k = SpatialKinematics::new(m, &st);
        let ws = wrench(&k);
        let udot = spatial_forward_dynamics(m, &k, tau, &ws).unwrap();
        let moment: Vector3<f64> = ws.iter().map(|e| e.torque + e.point.cross(&e.force)).sum();
        let w = nalgebra::Quaternion::new(0.0, x.u[3], x.u[4], x.u[5]);
        let mut qd = x.u;
        for k in 0..6.min(m.base_dofs()) {
            qd[k] = 0.0;
        }
        Flat {
            imp: moment,
            p: Vector3::new(x.u[0], x.u[1], x.u[2]),
            quat: w * x.quat * 0.5,
            q: qd,
            u: udot,
        }
    };
    let x = Flat::of(s);
    let k1 = rate(&x);
    let k2 = rate(&x.axpy(&k1, 0.5 * h));
    let k3 = rate(&x.axpy(&k2, 0.5 * h));
    let k4 = rate(&x.axpy(&k3, h));
    let next = x
        .axpy(&k1, h / 6.0)
        .axpy(&k2, h / 3.0)
        .axpy(&k3, h / 3.0)
        .axpy(&k4, h / 6.0);
    (next.state(), next.imp)
}

/// 10 s free-floating with internal torques only: L and H about the world origin conserved; then
/// with a thruster on the base, ΔL and ΔH equal to its impulse and angular impulse (the
/// latter integrated alongside, ∫ r_jet(t) × F dt).
#[test]
fn free_floating_simulation_conserves_momentum() {
    const C: usize = 16;
    let unit: Vec<f64> = (0..400)
        .map(|i| (i as f64 * 0.618_033_988_75) % 1.0)
        .collect();
    let mut d = Draws::new(&unit);
    let m = random_tree::<C>(6, true, &mut d);
    let mut s = random_state(&m, &mut d);
    for k in 0..m.dofs() {
        s.u[k] *= 0.2;
    }
    let mut tau = SVector::<f64, C>::zeros();
    for k in 6..m.dofs() {
        tau[k] = d.next(-0.2, 0.2);
    }
    let h = 1e-3;
    let k0 = SpatialKinematics::new(&m, &s);
    let (l0, h0) = (
        k0.linear_momentum(),
        k0.angular_momentum_about(&m, &Vector3::zeros()),
    );
    let scale = l0.norm().max(h0.norm());
    let none = |_: &SpatialKinematics<C>| Vec::new();
    let mut st = s;
    for _ in 0..10_000 {
        st = rk4(&m, &st, h, &tau, &none).0;
    }
    let k1 = SpatialKinematics::new(&m, &st);
    let dl = (k1.linear_momentum() - l0).norm() / scale;
    let dh = (k1.angular_momentum_about(&m, &Vector3::zeros()) - h0).norm() / scale;
    println!("10 s free-floating: |ΔL|/|p| = {dl:.2e}, |ΔH|/|p| = {dh:.2e}");
    assert!(dl < 1e-10 && dh < 1e-10, "ΔL {dl:e}, ΔH {dh:e}");
    // With a constant thruster force F for T = 2 s: ΔL = F T.
    let f = Vector3::new(3.0, -2.0, 1.0);
    let jet = move |k: &SpatialKinematics<C>| {
        vec![ExternalWrench {
            body: 0,
            point: k.world_point(0, &Vector3::new(0.2, 0.1, 0.0)),
            force: f,
            torque: Vector3::zeros(),
        }]
    };
    let mut st = s;
    let mut angular_impulse = Vector3::zeros();
    for _ in 0..2_000 {
        let (next, imp) = rk4(&m, &st, h, &SVector::zeros(), &jet);
        st = next;
        angular_impulse += imp;
    }
    let k2 = SpatialKinematics::new(&m, &st);
    let e = (k2.linear_momentum() - l0 - f * 2.0).norm() / (f * 2.0).norm();
    let dh = k2.angular_momentum_about(&m, &Vector3::zeros()) - h0;
    let eh = (dh - angular_impulse).norm() / angular_impulse.norm();
    println!("2 s of thrust: |ΔL − F T| / |F T| = {e:.2e}, |ΔH − ∫r×F| / |∫r×F| = {eh:.2e}");
    assert!(e < 1e-10, "{e:e}");
    assert!(eh < 1e-10, "{eh:e}");
}

/// The ARL robot built as a spatial model (z axes) gives the planar crate's τ, momenta and
/// point accelerations to 1e-12 in free-floating, fixed-base and object-holding configurations.
#[test]
fn planar_robot_as_a_spatial_model_gives_the_planar_results() {
    const S: usize = 12;
    type P = SVector<f64, ARL_CAPACITY>;
    let params = ArlParams::representative();
    let mut robots = vec![
        ArlRobot::new(&params, BaseJoint::Free).unwrap(),
        ArlRobot::new(
            &params,
            BaseJoint::Fixed {
                x: 1.0,
                y: 2.0,
                theta: 0.3,
            },
        )
        .unwrap(),
    ];
    let mut holding = ArlRobot::new(&params, BaseJoint::Free).unwrap();
    let obj = dynamics::arl::ObjectParams {
        inertial: dynamics::model::Inertial {
            mass: 3.0,
            com: Vector2::new(0.01, -0.005),
            inertia: 0.025,
        },
        cups: [Vector2::new(-0.15, 0.0), Vector2::new(0.15, 0.0)],
    };
    holding.grasp(0, 0, &obj).unwrap();
    robots.push(holding);
    let worst = Cell::new(0.0f64);
    runner(64, 7)
        .run(&vec(0.0f64..1.0, 64), |unit| {
            let mut d = Draws::new(&unit);
            for robot in &robots {
                let pm = &robot.model;
                let sm = from_planar::<ARL_CAPACITY, S>(pm).unwrap();
                let n = pm.dofs();
                let (mut q, mut u, mut ud) = (P::zeros(), P::zeros(), P::zeros());
                for i in 0..n {
                    q[i] = d.next(-2.0, 2.0);
                    u[i] = d.next(-1.0, 1.0);
                    ud[i] = d.next(-3.0, 3.0);
                }
                let mut st = SpatialState::<S>::at_rest(Isometry3::identity());
                let mut udot = SVector::<f64, S>::zeros();
                if pm.base_dofs() == 3 {
                    st.base =
                        Isometry3::new(Vector3::new(q[0], q[1], 0.0), Vector3::new(0.0, 0.0, q[2]));
                }
                for i in 0..n {
                    let j = planar_speed(pm, i);
                    if j >= sm.base_dofs() {
                        st.q[j] = q[i];
                    }
                    st.u[j] = u[i];
                    udot[j] = ud[i];
                }
                let pk = Kinematics::new(pm, &q, &u);
                let sk = SpatialKinematics::new(&sm, &st);
                let force = Vector2::new(d.next(-5.0, 5.0), d.next(-5.0, 5.0));
                let jet = robot.thrusters[0];
                let loads = [ExternalLoad::at_point(pm, &pk, jet, force).unwrap()];
                let wr = [ExternalWrench {
                    body: 0,
                    point: Vector3::new(loads[0].point.x, loads[0].point.y, 0.0),
                    force: Vector3::new(force.x, force.y, 0.0),
                    torque: Vector3::new(0.0, 0.0, loads[0].torque),
                }];
                let tp = inverse_dynamics(pm, &pk, &ud, &loads).tau;
                let ts = spatial_inverse_dynamics(&sm, &sk, &udot, &wr).tau;
                let tm = mass_matrix_method(pm, &pk, &ud, &loads);
                let scale = tp.amax().max(1e-9);
                for i in 0..n {
                    let e = (ts[planar_speed(pm, i)] - tp[i]).abs() / scale;
                    worst.set(worst.get().max(e));
                    prop_assert!(
                        e < 1e-12,
                        "τ[{i}] {} vs {} ({e:e})",
                        ts[planar_speed(pm, i)],
                        tp[i]
                    );
                    prop_assert!((tm[i] - tp[i]).abs() / scale < 1e-11);
                }
                // Out of the plane nothing is needed from the base (no gravity on the table).
                if sm.base_dofs() == 6 {
                    for j in [2, 3, 4] {
                        prop_assert!(
                            ts[j].abs() / scale < 1e-12,
                            "out-of-plane τ[{j}] = {}",
                            ts[j]
                        );
                    }
                }
                let (lp, ls) = (pk.linear_momentum(), sk.linear_momentum());
                let (hp, hs) = (
                    pk.central_angular_momentum(pm),
                    sk.central_angular_momentum(&sm),
                );
                let pscale = lp.amax().max(hp.abs()).max(1e-9);
                let e = ((lp.x - ls.x)
                    .abs()
                    .max((lp.y - ls.y).abs())
                    .max(ls.z.abs())
                    .max((hp - hs.z).abs()))
                    / pscale;
                worst.set(worst.get().max(e));
                prop_assert!(e < 1e-12, "momenta {e:e}");
                // Every named point: position, velocity and bias acceleration.
                for (pi, p) in pm.points().iter().enumerate() {
                    let f = sm.frame_by_name(p.name()).unwrap();
                    let fr = sm.frame(f).unwrap();
                    let rs = sk.world_point(fr.body, &fr.local.translation.vector);
                    let rp = pk.point_position(pm, dynamics::model::PointId(pi)).unwrap();
                    let vp = pk.velocity_at(p.body, &rp);
                    let vs = sk.velocity_at(fr.body, &rs);
                    let ap = pk.bias_acceleration_at(p.body, &rp);
                    let as_ = sk.bias_acceleration_at(fr.body, &rs);
                    let e = [
                        rp.x - rs.x,
                        rp.y - rs.y,
                        vp.x - vs.x,
                        vp.y - vs.y,
                        ap.x - as_.x,
                        ap.y - as_.y,
                    ]
                    .iter()
                    .fold(0.0f64, |a, v| a.max(v.abs()))
                        / rp.amax().max(vp.amax()).max(ap.amax()).max(1.0);
                    worst.set(worst.get().max(e));
                    prop_assert!(e < 1e-12, "point {} {e:e}", p.name());
                }
            }
            Ok(())
        })
        .unwrap();
    println!("planar equivalence: worst relative {:.2e}", worst.get());
}

/// The planar objective's spatial counterpart, and which of its rows (x, y or z) carry the
/// planar rows, in order.
fn spatial_counterpart(
    pm: &dynamics::Model<ARL_CAPACITY>,
    sm: &SpatialModel<12>,
    o: Objective,
) -> (SpatialObjective, &'static [usize]) {
    let frame = |p: dynamics::PointId| {
        sm.frame_by_name(pm.point(p).unwrap().name())
            .unwrap_or_else(|| panic!("no frame for point {p:?}"))
    };
    match o {
        Objective::PointAcceleration(p) => (SpatialObjective::PointAcceleration(frame(p)), &[0, 1]),
        Objective::BodyAngularAcceleration(b) => {
            // Any frame on the body: its angular acceleration is the body's.
            let f = pm.points().iter().position(|p| p.body == b).unwrap();
            (
                SpatialObjective::AngularAcceleration(frame(dynamics::PointId(f))),
                &[2],
            )
        }
        Objective::LinearMomentumRate => (SpatialObjective::LinearMomentumRate, &[0, 1]),
        Objective::AngularMomentumRate => (SpatialObjective::AngularMomentumRate, &[2]),
        Objective::PinClosure(a, b) => (
            SpatialObjective::SphericalClosure(frame(a), frame(b)),
            &[0, 1],
        ),
        Objective::RigidClosure(..) => unreachable!("the ARL robot has no rigid closure"),
    }
}

/// Item 7 of issue 26 in full: in every configuration the flight software flies — free arms
/// with the base free or held, one arm holding an object (either arm), both arms on it (the
/// chain cut at either arm) — the ARL robot built as a spatial model (z axes) gives the planar
/// crate's rows J^S, b^S and the closed-chain split (τ with the cut force, the cut force itself,
/// the squeeze met, the passive pin free) to 1e-12, and nothing out of the plane.
#[test]
fn planar_rows_and_closed_chain_squeeze_match_the_spatial_model() {
    const S: usize = 12;
    type P = SVector<f64, ARL_CAPACITY>;
    let params = ArlParams::representative();
    let obj = dynamics::arl::ObjectParams {
        inertial: dynamics::model::Inertial {
            mass: 3.0,
            com: Vector2::new(0.01, -0.005),
            inertia: 0.025,
        },
        cups: [Vector2::new(-0.15, 0.0), Vector2::new(0.15, 0.0)],
    };
    let mut robots = vec![
        ArlRobot::new(&params, BaseJoint::Free).unwrap(),
        ArlRobot::new(
            &params,
            BaseJoint::Fixed {
                x: -0.4,
                y: 0.7,
                theta: -1.2,
            },
        )
        .unwrap(),
    ];
    for arm in 0..2 {
        let mut one = ArlRobot::new(&params, BaseJoint::Free).unwrap();
        one.grasp(arm, arm, &obj).unwrap();
        robots.push(one.clone());
        one.close_chain().unwrap();
        robots.push(one);
    }
    let configurations: Vec<_> = robots.iter().map(|r| r.configuration()).collect();
    assert!(configurations.contains(&Configuration::FixedBase));
    assert!(configurations.contains(&Configuration::FreeFlying));
    for k in 0..2 {
        assert!(configurations.contains(&Configuration::OneArmHolding { arm: k }));
        assert!(configurations.contains(&Configuration::TwoArmHolding { first: k }));
    }
    let worst_rows = Cell::new(0.0f64);
    let worst_split = Cell::new(0.0f64);
    let squeezes = Cell::new(0usize);
    runner(64, 11)
        .run(&vec(0.0f64..1.0, 64), |unit| {
            let mut d = Draws::new(&unit);
            for robot in &robots {
                let pm = &robot.model;
                let sm = from_planar::<ARL_CAPACITY, S>(pm).unwrap();
                let n = pm.dofs();
                let (mut q, mut u, mut ud) = (P::zeros(), P::zeros(), P::zeros());
                for i in 0..n {
                    q[i] = d.next(-2.0, 2.0);
                    u[i] = d.next(-1.0, 1.0);
                    ud[i] = d.next(-3.0, 3.0);
                }
                let mut st = SpatialState::<S>::at_rest(Isometry3::identity());
                let mut udot = SVector::<f64, S>::zeros();
                if pm.base_dofs() == 3 {
                    st.base =
                        Isometry3::new(Vector3::new(q[0], q[1], 0.0), Vector3::new(0.0, 0.0, q[2]));
                }
                for i in 0..n {
                    let j = planar_speed(pm, i);
                    if j >= sm.base_dofs() {
                        st.q[j] = q[i];
                    }
                    st.u[j] = u[i];
                    udot[j] = ud[i];
                }
                let pk = Kinematics::new(pm, &q, &u);
                let sk = SpatialKinematics::new(&sm, &st);
                let in_plane: Vec<usize> = (0..n).map(|i| planar_speed(pm, i)).collect();

                // Rows: each objective of the configuration, alone and stacked.
                let objectives = robot.objectives();
                let js = AugmentedJacobian::assemble(pm, &pk, objectives.as_slice()).unwrap();
                prop_assert_eq!(js.rows(), n, "J^S is square");
                let mut at = 0;
                for &o in objectives.as_slice() {
                    let (so, picks) = spatial_counterpart(pm, &sm, o);
                    let mut jsp = SMatrix::<f64, S, S>::zeros();
                    let mut bsp = SVector::<f64, S>::zeros();
                    write_spatial_objective(&sm, &sk, so, 0, &mut jsp, &mut bsp).unwrap();
                    for (k, &sr) in picks.iter().enumerate() {
                        let r = at + k;
                        let scale = (0..n)
                            .map(|c| js.j[(r, c)].abs())
                            .fold(js.bias[r].abs(), f64::max)
                            .max(1.0);
                        let mut e = (js.bias[r] - bsp[sr]).abs();
                        for c in 0..n {
                            e = e.max((js.j[(r, c)] - jsp[(sr, in_plane[c])]).abs());
                        }
                        // The out-of-plane speeds (base z, roll, pitch) move no in-plane row.
                        for c in (0..sm.dofs()).filter(|c| !in_plane.contains(c)) {
                            e = e.max(jsp[(sr, c)].abs());
                        }
                        let e = e / scale;
                        worst_rows.set(worst_rows.get().max(e));
                        prop_assert!(e < 1e-12, "{o:?} row {k}: {e:e}");
                    }
                    at += o.rows();
                }

                // The closed-chain split, with a jet firing and a commanded squeeze.
                let Some(cut) = robot.chain_cut() else {
                    continue;
                };
                let force = Vector2::new(d.next(-5.0, 5.0), d.next(-5.0, 5.0));
                let loads = [ExternalLoad::at_point(pm, &pk, robot.thrusters[3], force).unwrap()];
                let wr = [ExternalWrench {
                    body: 0,
                    point: Vector3::new(loads[0].point.x, loads[0].point.y, 0.0),
                    force: Vector3::new(force.x, force.y, 0.0),
                    torque: Vector3::zeros(),
                }];
                let squeeze = d.next(-20.0, 20.0);
                let pc =
                    closed_chain_inverse_dynamics(pm, &pk, &ud, &loads, &cut, squeeze).unwrap();
                let (_, _, cups) = robot.held_object().unwrap();
                let (_, first_cup) = robot.first_grasp().unwrap();
                let frame =
                    |p: dynamics::PointId| sm.frame_by_name(pm.point(p).unwrap().name()).unwrap();
                // The first grasp's cup is the pin: the planar squeeze acts along the line from
                // the cut cup to it, as the spatial one does.
                let scut = SpatialCut {
                    object_frame: frame(cut.object_cup),
                    tip: frame(cut.tip),
                    first_grasp: frame(cups[first_cup]),
                    rigid: false,
                };
                let passive = [planar_speed(pm, pm.joint_dof(cut.passive_body))];
                let sc =
                    spatial_closed_chain(&sm, &sk, &udot, &wr, &scut, &passive, squeeze).unwrap();
                let tp = pc.dynamics.tau;
                let ts = sc.dynamics.tau;
                let scale = tp.amax().max(pc.cut_force.amax()).max(1.0);
                let mut e = 0.0f64;
                for i in 0..n {
                    e = e.max((ts[in_plane[i]] - tp[i]).abs());
                }
                for c in (0..sm.dofs()).filter(|c| !in_plane.contains(c)) {
                    e = e.max(ts[c].abs());
                }
                e = e
                    .max((sc.cut_force.x - pc.cut_force.x).abs())
                    .max((sc.cut_force.y - pc.cut_force.y).abs())
                    .max(sc.cut_force.z.abs())
                    .max((sc.grasp_line.x - pc.grasp_line.x).abs() * scale)
                    .max((sc.grasp_line.y - pc.grasp_line.y).abs() * scale)
                    .max((sc.internal_force - pc.internal_force).abs())
                    .max((sc.internal_force - squeeze).abs())
                    .max(pc.passive_torque.abs())
                    .max(sc.passive_residual);
                let e = e / scale;
                worst_split.set(worst_split.get().max(e));
                squeezes.set(squeezes.get() + 1);
                prop_assert!(e < 1e-12, "{:?}: split {e:e}", robot.configuration());
            }
            Ok(())
        })
        .unwrap();
    assert!(
        squeezes.get() >= 2 * 64,
        "every case split both closed chains"
    );
    println!(
        "planar equivalence: rows worst relative {:.2e}, closed-chain split worst relative {:.2e} \
         ({} splits)",
        worst_rows.get(),
        worst_split.get(),
        squeezes.get()
    );
}
