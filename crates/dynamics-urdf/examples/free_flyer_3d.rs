//! A dual-arm free flyer under computed torque in 3D (paper §3–§5), simulated by the
//! mass-matrix forward dynamics (not by the recursion the controller uses), logged to MCAP for
//! Foxglove's 3D panel and plots (layout: `assets/foxglove/free_flyer_3d.json`).
//!
//! 0–6 s: the base floats free, thrusters off; both tool frames follow 3D circles while the
//! momentum rows hold L̇ = Ḣ = 0. 6–12 s: the thrusters hold the base (base rows instead of
//! momentum rows); the log's momentum change equals the thrusters' impulse. 12–20 s: both
//! arms hold one bar rigidly, its motion commanded, the cut wrench squeezing it with 20 N; the
//! closed chain is simulated with its constraint (Lagrange multipliers), and the squeeze the
//! simulation finds is logged beside the one commanded.
//!
//! `cargo run --release -p dynamics-urdf --example free_flyer_3d -- free_flyer_3d.mcap`

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;

use dynamics::spatial::freeflyer::{DualArmFreeFlyer, FREE_FLYER_CAPACITY, FreeFlyerModel};
use dynamics::spatial::rows::{
    SpatialCut, SpatialObjective, spatial_augmented_jacobian, spatial_closed_chain,
};
use dynamics::spatial::{
    ExternalWrench, FrameId, Joint, SpatialBody, SpatialInertial, SpatialKinematics, SpatialState,
    spatial_bias_forces, spatial_forward_dynamics, spatial_generalized_loads,
    spatial_inverse_dynamics, spatial_mass_matrix,
};
use foxglove::Encode;
use foxglove::messages as fx;
use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix3, Quaternion, SVector, UnitQuaternion, Vector3,
};

const C: usize = FREE_FLYER_CAPACITY;
type V = SVector<f64, C>;
const H: f64 = 1e-3;
const SQUEEZE: f64 = 20.0;

/// The state as a plain vector for RK4 (quaternion as 4 numbers, renormalised each step).
#[derive(Clone, Copy)]
struct Flat {
    p: Vector3<f64>,
    quat: Quaternion<f64>,
    q: V,
    u: V,
}

impl Flat {
    fn of(s: &SpatialState<C>) -> Self {
        Self {
            p: s.base.translation.vector,
            quat: *s.base.rotation.quaternion(),
            q: s.q,
            u: s.u,
        }
    }
    fn state(&self) -> SpatialState<C> {
        SpatialState {
            base: Isometry3::from_parts(self.p.into(), UnitQuaternion::from_quaternion(self.quat)),
            q: self.q,
            u: self.u,
        }
    }
    fn axpy(&self, d: &Self, h: f64) -> Self {
        Self {
            p: self.p + d.p * h,
            quat: self.quat + d.quat * h,
            q: self.q + d.q * h,
            u: self.u + d.u * h,
        }
    }
}

/// The plant: forward dynamics by the mass matrix, with the closure (if any) as a constraint
/// [M −Jᵀ; J 0][u̇; λ] = [τ + Q − C; −b − 2ζω ė − ω² e] (Baumgarte on the relative velocity).
fn plant_accel(
    m: &FreeFlyerModel,
    s: &SpatialState<C>,
    tau: &V,
    wrenches: &[ExternalWrench],
    closure: Option<SpatialObjective>,
) -> (V, Option<DVector<f64>>) {
    let k = SpatialKinematics::new(m, s);
    let Some(cl) = closure else {
        let udot = spatial_forward_dynamics(m, &k, tau, wrenches).expect("M positive definite");
        return (udot, None);
    };
    let n = m.dofs();
    let js = spatial_augmented_jacobian(m, &k, &[cl]).expect("closure rows");
    let rows = cl.rows();
    let mm = spatial_mass_matrix(m, &k);
    let rhs_q = tau + spatial_generalized_loads(m, &k, wrenches) - spatial_bias_forces(m, &k);
    let vel = js.j * s.u; // relative velocity of the grasp
    let mut a = DMatrix::<f64>::zeros(n + rows, n + rows);
    let mut rhs = DVector::<f64>::zeros(n + rows);
    for i in 0..n {
        for j in 0..n {
            a[(i, j)] = mm[(i, j)];
        }
        rhs[i] = rhs_q[i];
        for r in 0..rows {
            a[(i, n + r)] = -js.j[(r, i)];
            a[(n + r, i)] = js.j[(r, i)];
        }
    }
    for r in 0..rows {
        rhs[n + r] = -js.bias[r] - 20.0 * vel[r];
    }
    let x = a.lu().solve(&rhs).expect("constrained dynamics solvable");
    (
        V::from_fn(|i, _| if i < n { x[i] } else { 0.0 }),
        Some(x.rows(n, rows).into_owned()),
    )
}

fn rk4(
    m: &FreeFlyerModel,
    s: &SpatialState<C>,
    tau: &V,
    jets: &[ExternalWrench],
    closure: Option<SpatialObjective>,
) -> SpatialState<C> {
    let rate = |x: &Flat| {
        let st = x.state();
        let (udot, _) = plant_accel(m, &st, tau, jets_at(m, &st, jets).as_slice(), closure);
        let w = Quaternion::new(0.0, x.u[3], x.u[4], x.u[5]);
        let mut qd = x.u;
        for k in 0..6 {
            qd[k] = 0.0;
        }
        Flat {
            p: Vector3::new(x.u[0], x.u[1], x.u[2]),
            quat: w * x.quat * 0.5,
            q: qd,
            u: udot,
        }
    };
    let x = Flat::of(s);
    let k1 = rate(&x);
    let k2 = rate(&x.axpy(&k1, 0.5 * H));
    let k3 = rate(&x.axpy(&k2, 0.5 * H));
    let k4 = rate(&x.axpy(&k3, H));
    x.axpy(&k1, H / 6.0)
        .axpy(&k2, H / 3.0)
        .axpy(&k3, H / 3.0)
        .axpy(&k4, H / 6.0)
        .state()
}

/// The thrusters' wrench is held fixed in the base frame over a step: moved with the base.
fn jets_at(
    m: &FreeFlyerModel,
    s: &SpatialState<C>,
    jets: &[ExternalWrench],
) -> Vec<ExternalWrench> {
    let _ = m;
    jets.iter()
        .map(|j| ExternalWrench {
            point: s.base.translation.vector,
            ..*j
        })
        .collect()
}

/// Rotation vector of R_a R_bᵀ (rad, world): the orientation error of a against b.
fn rot_error(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Vector3<f64> {
    UnitQuaternion::from_matrix(&(a * b.transpose())).scaled_axis()
}

struct Log {
    w: mcap::Writer<BufWriter<File>>,
    tf: u16,
    scene: u16,
    plots: BTreeMap<&'static str, u16>,
    seq: u32,
}

impl Log {
    fn proto<T: Encode>(w: &mut mcap::Writer<BufWriter<File>>, topic: &str) -> u16 {
        let s = T::get_schema().expect("well-known schema");
        let id = w.add_schema(&s.name, &s.encoding, &s.data).expect("schema");
        w.add_channel(id, topic, &T::get_message_encoding(), &BTreeMap::new())
            .expect("channel")
    }
    fn new(path: &str) -> Result<Self, String> {
        let file = File::create(path).map_err(|e| format!("cannot create {path}: {e}"))?;
        let mut w = mcap::Writer::new(BufWriter::new(file)).map_err(|e| format!("{path}: {e}"))?;
        let tf = Self::proto::<fx::FrameTransforms>(&mut w, "/tf");
        let scene = Self::proto::<fx::SceneUpdate>(&mut w, "/scene");
        let mut plots = BTreeMap::new();
        for topic in ["/ff3d/tracking", "/ff3d/momentum", "/ff3d/squeeze"] {
            let schema = br#"{"type":"object"}"#;
            let id = w.add_schema(topic, "jsonschema", schema).expect("schema");
            plots.insert(
                topic,
                w.add_channel(id, topic, "json", &BTreeMap::new())
                    .expect("channel"),
            );
        }
        Ok(Self {
            w,
            tf,
            scene,
            plots,
            seq: 0,
        })
    }
    fn write(&mut self, channel: u16, t: f64, data: &[u8]) {
        let ns = (t * 1e9).round() as u64;
        self.seq += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time: ns,
            publish_time: ns,
        };
        self.w.write_to_known_channel(&header, data).expect("write");
    }
    fn proto_msg<T: Encode>(&mut self, channel: u16, t: f64, msg: &T) {
        let mut buf = Vec::new();
        msg.encode(&mut buf).expect("encode");
        self.write(channel, t, &buf);
    }
    fn json(&mut self, topic: &'static str, t: f64, value: serde_json::Value) {
        let id = self.plots[topic];
        self.write(id, t, value.to_string().as_bytes());
    }
}

fn ts(t: f64) -> fx::Timestamp {
    let ns = (t * 1e9).round() as u64;
    fx::Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn pose(p: &Vector3<f64>, r: &UnitQuaternion<f64>) -> fx::Pose {
    fx::Pose {
        position: Some(fx::Vector3 {
            x: p.x,
            y: p.y,
            z: p.z,
        }),
        orientation: Some(fx::Quaternion {
            x: r.i,
            y: r.j,
            z: r.k,
            w: r.w,
        }),
    }
}

fn color(r: f64, g: f64, b: f64) -> Option<fx::Color> {
    Some(fx::Color { r, g, b, a: 1.0 })
}

fn point(p: &Vector3<f64>) -> fx::Point3 {
    fx::Point3 {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

fn draw(
    log: &mut Log,
    t: f64,
    m: &FreeFlyerModel,
    k: &SpatialKinematics<C>,
    paths: &[Vec<Vector3<f64>>; 2],
    object: Option<usize>,
) {
    let base_q = UnitQuaternion::from_matrix(&k.rot[0]);
    let tf = fx::FrameTransforms {
        transforms: vec![fx::FrameTransform {
            timestamp: Some(ts(t)),
            parent_frame_id: "world".into(),
            child_frame_id: "base".into(),
            translation: Some(fx::Vector3 {
                x: k.origin[0].x,
                y: k.origin[0].y,
                z: k.origin[0].z,
            }),
            rotation: Some(fx::Quaternion {
                x: base_q.i,
                y: base_q.j,
                z: base_q.k,
                w: base_q.w,
            }),
        }],
    };
    log.proto_msg(log.tf, t, &tf);
    let mut links = Vec::new();
    for (i, b) in m.bodies().iter().enumerate().skip(1) {
        if Some(i) == object {
            continue;
        }
        links.push(point(&k.origin[b.parent]));
        links.push(point(&k.origin[i]));
    }
    let mut lines = vec![fx::LinePrimitive {
        r#type: fx::line_primitive::Type::LineList as i32,
        pose: Some(pose(&Vector3::zeros(), &UnitQuaternion::identity())),
        thickness: 0.04,
        scale_invariant: false,
        points: links,
        color: color(0.9, 0.5, 0.1),
        ..Default::default()
    }];
    for path in paths {
        lines.push(fx::LinePrimitive {
            r#type: fx::line_primitive::Type::LineStrip as i32,
            pose: Some(pose(&Vector3::zeros(), &UnitQuaternion::identity())),
            thickness: 0.01,
            points: path.iter().map(point).collect(),
            color: color(0.1, 0.8, 0.9),
            ..Default::default()
        });
    }
    let mut cubes = vec![fx::CubePrimitive {
        pose: Some(pose(&k.origin[0], &base_q)),
        size: Some(fx::Vector3 {
            x: 1.0,
            y: 0.8,
            z: 0.6,
        }),
        color: Some(fx::Color {
            r: 0.5,
            g: 0.5,
            b: 0.55,
            a: 0.6,
        }),
    }];
    if let Some(o) = object {
        let c = k.com[o];
        cubes.push(fx::CubePrimitive {
            pose: Some(pose(&c, &UnitQuaternion::from_matrix(&k.rot[o]))),
            size: Some(fx::Vector3 {
                x: 0.05,
                y: 0.4,
                z: 0.05,
            }),
            color: color(0.2, 0.8, 0.2),
        });
    }
    let scene = fx::SceneUpdate {
        deletions: vec![],
        entities: vec![fx::SceneEntity {
            timestamp: Some(ts(t)),
            frame_id: "world".into(),
            id: "robot".into(),
            lifetime: Some(fx::Duration::default()),
            frame_locked: false,
            lines,
            cubes,
            ..Default::default()
        }],
    };
    log.proto_msg(log.scene, t, &scene);
}

fn main() {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "free_flyer_3d.mcap".into());
    if out == "--help" || out == "-h" {
        println!("usage: free_flyer_3d [OUT.mcap]   (default free_flyer_3d.mcap)");
        return;
    }
    let ff = DualArmFreeFlyer::new().expect("model");
    let mut m = ff.model.clone();
    let elbows = [ff.arm_speeds[0] + 2, ff.arm_speeds[1] + 2];
    let mut s = DualArmFreeFlyer::bent();
    let k0 = SpatialKinematics::new(&m, &s);
    let tip = |m: &FreeFlyerModel, k: &SpatialKinematics<C>, f: FrameId| {
        k.frame_pose(m, f).expect("tip frame")
    };
    let start = [tip(&m, &k0, ff.tips[0]), tip(&m, &k0, ff.tips[1])];
    let rot0 = start.map(|p| p.rotation.to_rotation_matrix().into_inner());
    let q_elbow = elbows.map(|e| s.q[e]);
    let base0 = (k0.origin[0], k0.rot[0]);
    let (mut l0, mut h0) = (
        k0.linear_momentum(),
        k0.angular_momentum_about(&m, &Vector3::zeros()),
    );
    // 6 cm circles in planes through the base's x (towards the shoulders first), 0.25 Hz.
    let (radius, w) = (0.06, 2.0 * std::f64::consts::PI * 0.25);
    // The phase φ ramps up over the first 2 s (φ̇ from 0 to ω), so the tips start at rest.
    let ramp = 2.0;
    let desired = |a: usize, t: f64| {
        let sgn = if a == 0 { 1.0 } else { -1.0 };
        let (phi, dphi, ddphi) = if t < ramp {
            (0.5 * w * t * t / ramp, w * t / ramp, w / ramp)
        } else {
            (w * (t - 0.5 * ramp), w, 0.0)
        };
        let (sn, cs) = phi.sin_cos();
        let e1 = Vector3::new(0.0, 1.0, 0.0) * sgn;
        let e2 = Vector3::new(-1.0, 0.0, -0.3).normalize();
        let c = start[a].translation.vector - e1 * radius;
        let radial = e1 * cs + e2 * sn;
        let tangent = -e1 * sn + e2 * cs;
        (
            c + radial * radius,
            tangent * (radius * dphi),
            tangent * (radius * ddphi) - radial * (radius * dphi * dphi),
        )
    };
    let mut log = match Log::new(&out) {
        Ok(log) => log,
        Err(e) => {
            eprintln!("free_flyer_3d: {e}");
            std::process::exit(2);
        }
    };
    let paths: [Vec<Vector3<f64>>; 2] = [0, 1].map(|a| {
        (0..=64)
            .map(|i| desired(a, ramp + i as f64 / 64.0 * 4.0).0)
            .collect()
    });
    let (kp, kd) = (100.0, 20.0);
    let mut impulse = Vector3::zeros();
    let mut angular_impulse = Vector3::zeros();
    let mut object: Option<(usize, FrameId, FrameId)> = None;
    let mut obj_start = Isometry3::identity();
    let (mut worst_track, mut worst_l, mut worst_h, mut worst_sq) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let steps = 20_000;
    for step in 0..=steps {
        let t = step as f64 * H;
        if step == 12_000 && object.is_none() {
            // Grasp: a 0.4 m bar welded to tip 0, its far cup where tip 1 is now.
            let k = SpatialKinematics::new(&m, &s);
            let (p0, p1) = (tip(&m, &k, ff.tips[0]), tip(&m, &k, ff.tips[1]));
            let rel = p0.inverse() * p1;
            let tip_body = m.frame(ff.tips[0]).expect("tip").body;
            let tip_local = m.frame(ff.tips[0]).expect("tip").local;
            let mid = rel.translation.vector * 0.5;
            let bar = SpatialInertial::new(2.0, mid, Vector3::new(0.03, 0.03, 0.002));
            let body = m
                .add_body(SpatialBody {
                    parent: tip_body,
                    joint: Joint::fixed(tip_local),
                    inertial: bar,
                })
                .expect("object");
            let cup0 = m
                .add_frame("cup0", body, Isometry3::identity())
                .expect("frame");
            let cup1 = m.add_frame("cup1", body, rel).expect("frame");
            object = Some((body, cup0, cup1));
            obj_start = p0;
            // The grasp is an impact: the impulse Jᵀλ that makes the grasp's relative velocity
            // zero, Δu = −M⁻¹Jᵀ (J M⁻¹ Jᵀ)⁻¹ J u (internal, so the momenta keep their values).
            let k = SpatialKinematics::new(&m, &s);
            let cl = SpatialObjective::RigidClosure(cup1, ff.tips[1]);
            let js = spatial_augmented_jacobian(&m, &k, &[cl]).expect("closure rows");
            let n = m.dofs();
            let mm = spatial_mass_matrix(&m, &k);
            let md = DMatrix::<f64>::from_fn(n, n, |i, j| mm[(i, j)]);
            let jd = DMatrix::<f64>::from_fn(6, n, |r, c| js.j[(r, c)]);
            let ud = DVector::<f64>::from_fn(n, |i, _| s.u[i]);
            let minv = md.try_inverse().expect("M invertible");
            let g = &jd * &minv * jd.transpose();
            let lam = g.lu().solve(&(&jd * &ud)).expect("grasp impulse");
            let du = &minv * jd.transpose() * lam;
            for i in 0..n {
                s.u[i] -= du[i];
            }
            let k = SpatialKinematics::new(&m, &s);
            // The bar joins with the tip's velocity: the momenta's baseline takes it in.
            l0 = k.linear_momentum() - impulse;
            h0 = k.angular_momentum_about(&m, &Vector3::zeros()) - angular_impulse;
        }
        let k = SpatialKinematics::new(&m, &s);
        let phase = if t < 6.0 {
            0
        } else if t < 12.0 {
            1
        } else {
            2
        };
        let mut rows: Vec<SpatialObjective> = Vec::new();
        let mut target = V::zeros();
        let mut r = 0;
        let mut push = |o: SpatialObjective,
                        vals: &[f64],
                        rows: &mut Vec<SpatialObjective>,
                        target: &mut V| {
            for (i, v) in vals.iter().enumerate() {
                target[r + i] = *v;
            }
            r += o.rows();
            rows.push(o);
        };
        let mut track_err = [0.0; 2];
        if phase < 2 {
            for a in 0..2 {
                let (pd, vd, ad) = desired(a, t);
                let pose_a = tip(&m, &k, ff.tips[a]);
                let fr = m.frame(ff.tips[a]).expect("tip");
                let p = pose_a.translation.vector;
                let v = k.velocity_at(fr.body, &p);
                let acc = ad + (pd - p) * kp + (vd - v) * kd;
                let e_r = rot_error(&pose_a.rotation.to_rotation_matrix().into_inner(), &rot0[a]);
                let alpha = -e_r * kp - k.omega[fr.body] * kd;
                track_err[a] = (pd - p).norm();
                push(
                    SpatialObjective::FrameAcceleration(ff.tips[a]),
                    &[alpha.x, alpha.y, alpha.z, acc.x, acc.y, acc.z],
                    &mut rows,
                    &mut target,
                );
            }
        } else if let Some((body, cup0, cup1)) = object {
            // The bar moves 5 cm along the base's z and back, its orientation held.
            let dz = 0.05 * (1.0 - (w * (t - 12.0)).cos()) * 0.5;
            let dvz = 0.05 * 0.5 * w * (w * (t - 12.0)).sin();
            let daz = 0.05 * 0.5 * w * w * (w * (t - 12.0)).cos();
            let pose_o = k.frame_pose(&m, cup0).expect("cup");
            let pd = obj_start.translation.vector + Vector3::z() * dz;
            let p = pose_o.translation.vector;
            let v = k.velocity_at(body, &p);
            let acc = Vector3::z() * daz + (pd - p) * kp + (Vector3::z() * dvz - v) * kd;
            let e_r = rot_error(
                &pose_o.rotation.to_rotation_matrix().into_inner(),
                &obj_start.rotation.to_rotation_matrix().into_inner(),
            );
            let alpha = -e_r * kp - k.omega[body] * kd;
            track_err[0] = (pd - p).norm();
            push(
                SpatialObjective::FrameAcceleration(cup0),
                &[alpha.x, alpha.y, alpha.z, acc.x, acc.y, acc.z],
                &mut rows,
                &mut target,
            );
            push(
                SpatialObjective::RigidClosure(cup1, ff.tips[1]),
                &[0.0; 6],
                &mut rows,
                &mut target,
            );
        }
        if phase == 0 {
            push(
                SpatialObjective::LinearMomentumRate,
                &[0.0; 3],
                &mut rows,
                &mut target,
            );
            push(
                SpatialObjective::AngularMomentumRate,
                &[0.0; 3],
                &mut rows,
                &mut target,
            );
        } else {
            // Base held where it was at the start: the thrusters give what the base needs.
            let e_p = base0.0 - k.origin[0];
            let e_r = rot_error(&k.rot[0], &base0.1);
            let a = e_p * kp - k.v_origin[0] * kd;
            let al = -e_r * kp - k.omega[0] * kd;
            push(
                SpatialObjective::FrameAcceleration(ff.base_frame),
                &[al.x, al.y, al.z, a.x, a.y, a.z],
                &mut rows,
                &mut target,
            );
        }
        for (e, q0) in elbows.iter().zip(q_elbow) {
            let v = -(s.q[*e] - q0) * kp - s.u[*e] * kd;
            push(
                SpatialObjective::SpeedRate(*e),
                &[v],
                &mut rows,
                &mut target,
            );
        }
        let js = spatial_augmented_jacobian(&m, &k, &rows).expect("rows");
        let udot = js
            .solve(&target)
            .or_else(|_| js.solve_damped(&target, 1e-3))
            .expect("solve");
        let (tau_all, squeeze_cmd) = match object {
            Some((_, cup0, cup1)) if phase == 2 => {
                let cut = SpatialCut {
                    object_frame: cup1,
                    tip: ff.tips[1],
                    first_grasp: cup0,
                    rigid: true,
                };
                let split =
                    spatial_closed_chain(&m, &k, &udot, &[], &cut, &[], SQUEEZE).expect("split");
                (
                    split.dynamics.tau,
                    Some((split.grasp_line, split.internal_force)),
                )
            }
            _ => (spatial_inverse_dynamics(&m, &k, &udot, &[]).tau, None),
        };
        // Joint torques to the motors; the base's share to the thrusters (phase ≥ 1) or nowhere.
        let mut tau = tau_all;
        let jet_f = Vector3::new(tau_all[0], tau_all[1], tau_all[2]);
        let jet_m = Vector3::new(tau_all[3], tau_all[4], tau_all[5]);
        for a in 0..6 {
            tau[a] = 0.0;
        }
        let jets = if phase >= 1 {
            vec![ExternalWrench {
                body: 0,
                point: k.origin[0],
                force: jet_f,
                torque: jet_m,
            }]
        } else {
            vec![]
        };
        let closure = object
            .filter(|_| phase == 2)
            .map(|(_, _, cup1)| SpatialObjective::RigidClosure(cup1, ff.tips[1]));
        if step % 20 == 0 {
            let l = k.linear_momentum();
            let h = k.angular_momentum_about(&m, &Vector3::zeros());
            let dl = l - l0 - impulse;
            let dh = h - h0 - angular_impulse;
            worst_l = worst_l.max(dl.norm());
            worst_h = worst_h.max(dh.norm());
            if phase < 2 {
                worst_track = worst_track.max(track_err[0].max(track_err[1]));
            }
            log.json(
                "/ff3d/tracking",
                t,
                serde_json::json!({"tip_error": track_err, "phase": phase}),
            );
            log.json(
                "/ff3d/momentum",
                t,
                serde_json::json!({
                    "L": [l.x, l.y, l.z], "H": [h.x, h.y, h.z],
                    "impulse": [impulse.x, impulse.y, impulse.z],
                    "L_minus_impulse_error": dl.norm(), "H_minus_impulse_error": dh.norm(),
                }),
            );
            if let (Some((n, cmd)), Some(cl)) = (squeeze_cmd, closure) {
                let (_, lambda) = plant_accel(&m, &s, &tau, &jets, Some(cl));
                let lam = lambda.expect("multipliers");
                let f = Vector3::new(lam[3], lam[4], lam[5]);
                worst_sq = worst_sq.max((f.dot(&n) - cmd).abs());
                log.json(
                    "/ff3d/squeeze",
                    t,
                    serde_json::json!({"commanded": cmd, "simulated": f.dot(&n)}),
                );
            }
            draw(&mut log, t, &m, &k, &paths, object.map(|o| o.0));
        }
        if step == steps {
            break;
        }
        // Thruster impulse over the step (the wrench is held; its moment about the world origin
        // moves with the base, taken at the step's start: an O(h²) error per step).
        impulse += jet_f * H;
        angular_impulse += (jet_m + k.origin[0].cross(&jet_f)) * H;
        s = rk4(&m, &s, &tau, &jets, closure);
    }
    log.w.finish().expect("finish log");
    println!(
        "wrote {out}: 20 s, tips' worst tracking error {worst_track:.2e} m (0–12 s), |L − L₀ − thrust impulse| ≤ {worst_l:.2e} N·s, |H − H₀ − angular impulse| ≤ {worst_h:.2e} N·m·s, squeeze error ≤ {worst_sq:.2e} N"
    );
}
