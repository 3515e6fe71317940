//! The plant: table, robot and objects in a rapier2d world, stepped against actuator frames.

use std::collections::VecDeque;

use rapier2d_f64::prelude::{
    CoefficientCombineRule, ColliderBuilder, GenericJoint, Group, ImpulseJointHandle,
    InteractionGroups, InteractionTestMode, JointAxesMask, JointAxis, MassProperties, PhysicsWorld,
    Pose, RevoluteJointBuilder, RigidBodyBuilder, RigidBodyHandle, Rotation, Vector,
};

use crate::G;
use crate::gripper::{Gripper, GripperEvent, GripperState};
use crate::noise::Noise;
use crate::power::{Battery, GasTank};
use crate::scenario::{
    Fault, InitialState, LIMIT_ROW_MARGIN, LimitRows, ObjectSpec, PlantConfig, Scenario, TableSpec,
};
use crate::spec::RobotSpec;
use crate::thrusters::{ThrusterBank, ValveFault};
use dynamics::wrap_angle as wrap;
use fsw::hw::{
    ActuatorFrame, Calibration, GRIPPER_COUNT, JOINT_COUNT, MAX_VISION_OBJECTS, ObjectSighting,
    Pose2, SensorFrame, THRUSTER_COUNT, VisionPacket, quantize_signed,
};
use fsw::time::{Duration, Instant};

/// Generalized coordinates count: base x, y, θ and four joints.
pub const DOF: usize = 3 + JOINT_COUNT;

/// Speed below which air-film drag fades linearly to zero instead of flipping sign (m/s).
const DRAG_SPEED_SCALE: f64 = 1e-3;
/// Angular speed below which grounded friction torque fades linearly (rad/s).
const FRICTION_SPIN_SCALE: f64 = 1e-3;

/// Which input of [`Plant::new`] a [`PlantError`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// The robot description ([`RobotSpec`]): the field is a path in the robot file.
    Robot,
    /// The scenario ([`Scenario`]): the field is a path in the scenario's plant table.
    Scenario,
    /// The integration settings ([`PlantConfig`]).
    Config,
}

/// Why a plant could not be built.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantError {
    /// Which input is at fault, so that a message can name its file.
    pub part: Part,
    /// Dotted path of the offending field in that input.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

impl core::fmt::Display for PlantError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let part = match self.part {
            Part::Robot => "robot",
            Part::Scenario => "scenario",
            Part::Config => "plant configuration",
        };
        write!(f, "{part} field `{}`: {}", self.field, self.reason)
    }
}

impl std::error::Error for PlantError {}

impl PlantError {
    fn in_part(mut self, part: Part) -> Self {
        self.part = part;
        self
    }
}

fn err(field: impl Into<String>, reason: impl Into<String>) -> PlantError {
    PlantError {
        part: Part::Scenario,
        field: field.into(),
        reason: reason.into(),
    }
}

/// Robot configuration in generalized coordinates (the dynamics model's terms).
///
/// Base pose and velocity refer to the base frame's origin (the geometric centre), not its
/// centre of mass. Joint angles: child relative to parent (shoulder: relative to the mount angle).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GeneralizedState {
    /// Base frame pose (m, m, rad).
    pub base: Pose2,
    /// Base origin velocity and angular velocity: [vx (m/s), vy (m/s), ω (rad/s)].
    pub base_velocity: [f64; 3],
    /// Joint angles (rad).
    pub q: [f64; JOINT_COUNT],
    /// Joint rates (rad/s).
    pub qd: [f64; JOINT_COUNT],
}

impl GeneralizedState {
    /// Generalized speeds u = [vx, vy, ω, q̇1..q̇4].
    pub fn speeds(&self) -> [f64; DOF] {
        let mut u = [0.0; DOF];
        u[..3].copy_from_slice(&self.base_velocity);
        u[3..].copy_from_slice(&self.qd);
        u
    }
}

/// One rigid body's ground truth.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BodyState {
    /// Pose of the body frame (m, m, rad).
    pub pose: Pose2,
    /// Centre of mass in the world (m).
    pub com: [f64; 2],
    /// Velocity of the centre of mass (m/s).
    pub velocity: [f64; 2],
    /// Angular velocity (rad/s).
    pub omega: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Inertia about the centre of mass (kg·m²).
    pub inertia: f64,
}

/// Momentum of a set of bodies.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Momentum {
    /// Total mass (kg).
    pub mass: f64,
    /// Centre of mass (m).
    pub com: [f64; 2],
    /// Velocity of the centre of mass (m/s).
    pub com_velocity: [f64; 2],
    /// Linear momentum (kg·m/s).
    pub linear: [f64; 2],
    /// Angular momentum about the centre of mass (kg·m²/s).
    pub angular: f64,
}

/// Total mass (kg) and centre of mass (m) of bodies given as (mass, centre of mass).
fn mass_centre(bodies: impl Iterator<Item = (f64, [f64; 2])> + Clone) -> (f64, [f64; 2]) {
    let mass: f64 = bodies.clone().map(|b| b.0).sum();
    let mut com = [0.0; 2];
    for (m, c) in bodies {
        for k in 0..2 {
            com[k] += m * c[k] / mass;
        }
    }
    (mass, com)
}

impl Momentum {
    /// Momentum of `bodies`: L = Σ m v, H = Σ (I ω + m (r − r_cm) × v).
    pub fn of<'a, I>(bodies: I) -> Momentum
    where
        I: IntoIterator<Item = &'a BodyState>,
        I::IntoIter: Clone,
    {
        let bodies = bodies.into_iter();
        let (mass, com) = mass_centre(bodies.clone().map(|b| (b.mass, b.com)));
        let mut lin = [0.0; 2];
        for b in bodies.clone() {
            lin[0] += b.mass * b.velocity[0];
            lin[1] += b.mass * b.velocity[1];
        }
        let angular = bodies
            .map(|b| {
                let r = [b.com[0] - com[0], b.com[1] - com[1]];
                b.inertia * b.omega + b.mass * (r[0] * b.velocity[1] - r[1] * b.velocity[0])
            })
            .sum();
        Momentum {
            mass,
            com,
            com_velocity: [lin[0] / mass, lin[1] / mass],
            linear: lin,
            angular,
        }
    }
}

/// The jets' resultant over the last step: the part of [`Truth`] a log integrates every step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JetLoad {
    /// Jets that had gas flowing (bit mask).
    pub firing: u8,
    /// Total jet force on the base, world frame (N).
    pub force: [f64; 2],
    /// Total jet torque on the base about the base's centre of mass (N·m).
    pub torque: f64,
}

/// Everything the plant knows, for logs and tests.
#[derive(Clone, Debug, PartialEq)]
pub struct Truth {
    /// Plant time.
    pub time: Instant,
    /// The base.
    pub base: BodyState,
    /// Links, joint order (link `j` is the child of joint `j`).
    pub links: [BodyState; JOINT_COUNT],
    /// Objects, scenario order.
    pub objects: Vec<BodyState>,
    /// Generalized coordinates and speeds.
    pub state: GeneralizedState,
    /// Generalized accelerations over the last step, finite-differenced (see
    /// [`Plant::accelerations`]).
    pub accelerations: [f64; DOF],
    /// Joint torques applied in the last step, after saturation and faults (N·m).
    pub joint_torques: [f64; JOINT_COUNT],
    /// Jets that had gas flowing in the last step (bit mask).
    pub thrusters_firing: u8,
    /// Total jet force on the base in the last step, world frame (N).
    pub thrust_force: [f64; 2],
    /// Total jet torque on the base about the base's centre of mass (N·m).
    pub thrust_torque: f64,
    /// Where the jet force acts as a single force, world frame (m): the base's centre of mass.
    pub thrust_point: [f64; 2],
    /// Gas left (kg).
    pub gas_mass: f64,
    /// Tank pressure (Pa).
    pub gas_pressure: f64,
    /// Gas drawn so far by the jets (kg).
    pub gas_used_by_thrusters: f64,
    /// Whether the base still floats.
    pub floating: bool,
    /// Battery energy left (J).
    pub battery_energy: f64,
    /// Battery voltage (V).
    pub battery_voltage: f64,
    /// Gripper states.
    pub grippers: [GripperState; GRIPPER_COUNT],
    /// Arm tip positions, world (m).
    pub tips: [[f64; 2]; GRIPPER_COUNT],
    /// Momentum of the robot and all objects about their joint centre of mass.
    pub momentum: Momentum,
    /// Arm joint constraint forces: force on the child link from its parent, world frame (N).
    /// Rapier's last substep, its impulses taken back through the solver's row
    /// orthogonalisation (exact in statics: tests/squeeze_static.rs); within ~1 % of the step
    /// average in smooth motion, further off on the step where the loads jump
    /// (tests/constraint_forces.rs).
    pub joint_forces: [[f64; 2]; JOINT_COUNT],
    /// Gripper pin constraint forces: force on the object from the tip, world frame (N), when
    /// engaged; same caveats as `joint_forces`.
    pub pin_forces: [Option<[f64; 2]>; GRIPPER_COUNT],
    /// Where each engaged plunger sits relative to its cup centre, object frame (m).
    pub grasp_offsets: [Option<[f64; 2]>; GRIPPER_COUNT],
    /// Largest separation of any joint's two anchor points (m): the joints' constraint error.
    pub max_joint_gap: f64,
}

/// Fault flags in force.
#[derive(Clone, Copy, Debug, Default)]
struct ActiveFaults {
    valve: [ValveFault; THRUSTER_COUNT],
    sensor_dropout: [bool; JOINT_COUNT],
    sensor_frozen: [bool; JOINT_COUNT],
    rvdt_stuck: [bool; JOINT_COUNT],
    vision_dropout: bool,
    leak: f64,
    motor_dead: [bool; JOINT_COUNT],
    gripper_no_engage: [bool; GRIPPER_COUNT],
    /// Battery voltage lost (V).
    battery_sag: f64,
    /// Fraction of each jet's thrust (and flow) lost (1).
    thrust_lost: [f64; THRUSTER_COUNT],
}

impl ActiveFaults {
    fn apply(&mut self, f: &Fault) {
        match *f {
            Fault::ValveStuckOpen { thruster } => self.valve[thruster] = ValveFault::StuckOpen,
            Fault::ValveStuckShut { thruster } => self.valve[thruster] = ValveFault::StuckShut,
            Fault::JointSensorDropout { joint } => self.sensor_dropout[joint] = true,
            Fault::JointSensorFrozen { joint } => self.sensor_frozen[joint] = true,
            Fault::RvdtStuck { joint } => self.rvdt_stuck[joint] = true,
            Fault::VisionDropout => self.vision_dropout = true,
            Fault::GasLeak { mass_flow } => self.leak += mass_flow,
            Fault::MotorDead { joint } => self.motor_dead[joint] = true,
            Fault::GripperNoEngage { gripper } => self.gripper_no_engage[gripper] = true,
            Fault::BatterySag { drop } => self.battery_sag += drop,
            Fault::ThrusterWeak {
                thruster,
                efficiency,
            } => self.thrust_lost[thruster] = 1.0 - efficiency,
        }
    }
}

/// Sampling state of the joint and vision sensors.
#[derive(Clone, Debug)]
struct Sensors {
    rvdt_period: u64,
    rate_period: u64,
    vision_period: u64,
    vision_latency: u64,
    next_rvdt: u64,
    next_rate: u64,
    next_vision: u64,
    /// Differentiator outputs, low-passed true rates (rad/s).
    rate_filter: [f64; JOINT_COUNT],
    angle_counts: [i16; JOINT_COUNT],
    rate_counts: [i16; JOINT_COUNT],
    pending: VecDeque<(u64, VisionPacket)>,
    vision: VisionPacket,
    vision_seq: u32,
    frame_seq: u32,
}

/// A revolute joint's constraint rows as rapier's solver builds them, to turn the impulses it
/// writes back into the impulse it applied.
///
/// Rapier solves a joint's rows (lock along the two axes of joint frame 1, then the angular
/// limit) after a modified Gram–Schmidt orthogonalisation in the inverse-mass metric
/// (`JointConstraintHelper::finalize_constraints`): row i's Jacobian loses its projection on
/// every earlier unbounded row, and the impulse it writes back for row i is the multiplier of
/// that modified Jacobian. The lock rows couple through the anchors' lever arms (r × e terms),
/// so `impulses[1]` is not the force along axis 1 alone: reading the written-back impulses as
/// plain components along the frame axes misreports the force whenever an anchor sits off
/// its body's centre of mass. For the two-arm-carry bar squeezed with 2 N that read 1.848 N,
/// each pin's force turned 6.6° off the grasp line and 0.43 N net on a bar at rest
/// (tests/squeeze_static.rs).
struct JointRows {
    /// Joint frame 1's axes, world.
    axes: [[f64; 2]; 2],
    /// Anchors from each body's centre of mass, world (m).
    r1: [f64; 2],
    r2: [f64; 2],
    /// Sum of the two bodies' inverse masses per world axis (1/kg).
    inv_mass: [f64; 2],
    /// The bodies' inverse inertias (1/(kg·m²)).
    inv_inertia: [f64; 2],
    /// Whether the joint carries an angular limit row.
    limited: bool,
}

impl JointRows {
    /// Linear impulse on body 1 (world, N·s) from the written-back lock impulses along the two
    /// axes and the limit impulse.
    fn linear_impulse(&self, lambda: [f64; 3]) -> [f64; 2] {
        // Each row: linear Jacobian, angular Jacobians on body 1 and body 2.
        let lock = |e: [f64; 2]| (e, cross(self.r1, e), cross(self.r2, e));
        let mut rows = [lock(self.axes[0]), lock(self.axes[1]), ([0.0; 2], 1.0, 1.0)];
        let rows = &mut rows[..if self.limited { 3 } else { 2 }];
        let dot = |a: &([f64; 2], f64, f64), b: &([f64; 2], f64, f64)| {
            a.0[0] * self.inv_mass[0] * b.0[0]
                + a.0[1] * self.inv_mass[1] * b.0[1]
                + self.inv_inertia[0] * a.1 * b.1
                + self.inv_inertia[1] * a.2 * b.2
        };
        // The lock rows have unbounded impulses and are orthogonalised against; the limit row
        // (bounded) comes last and is not.
        for j in 0..2 {
            let djj = dot(&rows[j], &rows[j]);
            if djj <= 0.0 {
                continue;
            }
            for i in j + 1..rows.len() {
                let c = dot(&rows[i], &rows[j]) / djj;
                let rj = rows[j];
                let ri = &mut rows[i];
                ri.0 = [ri.0[0] - c * rj.0[0], ri.0[1] - c * rj.0[1]];
                ri.1 -= c * rj.1;
                ri.2 -= c * rj.2;
            }
        }
        let mut out = [0.0; 2];
        for (row, l) in rows.iter().zip(lambda) {
            out[0] += l * row.0[0];
            out[1] += l * row.0[1];
        }
        out
    }
}

/// An engaged gripper's pin joint. It is made where the plunger landed, within the capture
/// radius of the cup centre, not at the centre itself: a pin whose two anchors start apart makes
/// rapier's joint correction act as a couple and changes angular momentum (measured: ≈3e-6
/// kg·m²/s for a 1 mm offset, whether the anchor jumps or slides to the centre), while a pin
/// made at the landing point captures with a pure point impulse. The offset is reported.
#[derive(Clone, Copy, Debug)]
struct Pin {
    handle: ImpulseJointHandle,
    /// Anchor on the object, object frame (m).
    anchor: [f64; 2],
    /// Cup centre, object frame (m).
    cup: [f64; 2],
}

struct ObjectBody {
    spec: ObjectSpec,
    handle: RigidBodyHandle,
}

/// The simulated laboratory: the robot on its air-cushion table, objects, and the I/O boards.
pub struct Plant {
    spec: RobotSpec,
    calibration: Calibration,
    table: TableSpec,
    config: PlantConfig,
    faults_schedule: Vec<crate::scenario::ScheduledFault>,
    world: PhysicsWorld,
    base: RigidBodyHandle,
    links: [RigidBodyHandle; JOINT_COUNT],
    joints: [ImpulseJointHandle; JOINT_COUNT],
    /// Whether each arm joint's stop row is in the solver ([`LimitRows`]).
    limit_rows: [bool; JOINT_COUNT],
    /// Whether each arm joint started the step within reach of a stop (with hysteresis).
    near_stop: [bool; JOINT_COUNT],
    /// [`Plant::state`] as the last step left it; `None` once bodies were placed by hand.
    state_after_step: Option<GeneralizedState>,
    objects: Vec<ObjectBody>,
    pins: [Option<Pin>; GRIPPER_COUNT],
    thrusters: ThrusterBank,
    grippers: [Gripper; GRIPPER_COUNT],
    gas: GasTank,
    battery: Battery,
    sensors: Sensors,
    noise: Noise,
    faults: ActiveFaults,
    now: u64,
    joint_torques: [f64; JOINT_COUNT],
    thrust: ([f64; 2], f64, [f64; 2]),
    accelerations: [f64; DOF],
    frame: SensorFrame,
}

fn v(a: [f64; 2]) -> Vector {
    Vector::new(a[0], a[1])
}

fn arr(a: Vector) -> [f64; 2] {
    [a.x, a.y]
}

fn rotate(theta: f64, p: [f64; 2]) -> [f64; 2] {
    let (s, c) = theta.sin_cos();
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// ẑ × r scaled by ω: the velocity of a point at offset r on a body spinning at ω.
fn spin(omega: f64, r: [f64; 2]) -> [f64; 2] {
    [-omega * r[1], omega * r[0]]
}

/// Largest count of an unsigned converter of `bits` bits.
fn adc_max(bits: u32) -> f64 {
    ((1u64 << bits.min(16)) - 1) as f64
}

fn hz_period(hz: f64, field: &str) -> Result<u64, PlantError> {
    let p = (1e9 / hz).round();
    if !(p.is_finite() && p >= 1.0) {
        return Err(err(field, "rate must be positive and below 1 GHz").in_part(Part::Robot));
    }
    Ok(p as u64)
}

const WALLS: Group = Group::GROUP_1;
const ROBOT: Group = Group::GROUP_2;
const OBJECTS: Group = Group::GROUP_3;
const LINKS: Group = Group::GROUP_4;

/// The robot file with every jet's direction made a unit vector, whatever the caller built.
fn unit_jets(spec: &RobotSpec) -> RobotSpec {
    let mut spec = spec.clone();
    for t in &mut spec.thrusters {
        let n = t.direction[0].hypot(t.direction[1]);
        t.direction = [t.direction[0] / n, t.direction[1] / n];
    }
    spec
}

/// The integrator's settings, checked.
fn check_config(config: &PlantConfig) -> Result<(), PlantError> {
    if config.step_ns == 0 || config.step_ns > 1_000_000 {
        return Err(err("step_ns", "plant step must be 1 ns ..= 1 ms").in_part(Part::Config));
    }
    if config.substeps == 0 || config.substeps > 1000 {
        return Err(err("substeps", "must be 1..=1000").in_part(Part::Config));
    }
    if config.stop_substeps > 1000 {
        return Err(err("stop_substeps", "must be 0..=1000").in_part(Part::Config));
    }
    if config.stabilization_iterations > 100 {
        return Err(err("stabilization_iterations", "must be 0..=100").in_part(Part::Config));
    }
    Ok(())
}

impl Sensors {
    /// The robot file's sensors before their first sample, the rate filters at the initial
    /// joint rates.
    fn new(spec: &RobotSpec, init: &InitialState) -> Result<Sensors, PlantError> {
        let s = &spec.sensors;
        Ok(Sensors {
            rvdt_period: hz_period(s.rvdt.sample_rate, "sensors.rvdt.sample_rate")?,
            rate_period: hz_period(s.rate.sample_rate, "sensors.rate.sample_rate")?,
            vision_period: hz_period(s.vision.rate, "sensors.vision.rate")?,
            // At most 0.25 s by the robot file's ranges; `as` saturates whatever a caller built.
            vision_latency: (s.vision.latency * 1e9).round() as u64,
            next_rvdt: 0,
            next_rate: 0,
            next_vision: 0,
            rate_filter: init.joint_rates,
            angle_counts: [0; JOINT_COUNT],
            rate_counts: [0; JOINT_COUNT],
            pending: VecDeque::new(),
            vision: VisionPacket::default(),
            vision_seq: 0,
            frame_seq: 0,
        })
    }
}

/// The rapier world and the handles of what is in it, in the order they were inserted (the
/// order is part of the simulation: the solver visits bodies and joints in it).
struct Bodies {
    world: PhysicsWorld,
    base: RigidBodyHandle,
    links: [RigidBodyHandle; JOINT_COUNT],
    joints: [ImpulseJointHandle; JOINT_COUNT],
    objects: Vec<ObjectBody>,
}

impl Bodies {
    /// The table's walls, the robot, then the objects, in a world stepped as `config` says.
    fn build(spec: &RobotSpec, scenario: &Scenario, config: &PlantConfig) -> Bodies {
        let t = &scenario.table;
        let mut world = PhysicsWorld::new();
        world.gravity = v(t.tilt);
        world.integration_parameters.dt = config.step_ns as f64 * 1e-9;
        world.integration_parameters.num_solver_iterations =
            config.stop_substeps.max(config.substeps);
        world
            .integration_parameters
            .num_internal_stabilization_iterations = config.stabilization_iterations;
        insert_walls(&mut world, t);
        let (base, links, joints) = insert_robot(&mut world, spec);
        let objects = insert_objects(&mut world, &scenario.objects);
        Bodies {
            world,
            base,
            links,
            joints,
            objects,
        }
    }
}

/// Edge walls: four fixed boxes just outside the table's top.
fn insert_walls(world: &mut PhysicsWorld, t: &TableSpec) {
    let wall_body = world.insert_body(RigidBodyBuilder::fixed());
    let th = 0.05;
    let (hw, hl) = (t.width / 2.0, t.length / 2.0);
    for (cx, cy, hx, hy) in [
        (hw + th, 0.0, th, hl + 2.0 * th),
        (-hw - th, 0.0, th, hl + 2.0 * th),
        (0.0, hl + th, hw + 2.0 * th, th),
        (0.0, -hl - th, hw + 2.0 * th, th),
    ] {
        world.insert_collider(
            ColliderBuilder::cuboid(hx, hy)
                .translation(Vector::new(cx, cy))
                .restitution(t.wall_restitution)
                .restitution_combine_rule(CoefficientCombineRule::Max)
                .friction(0.1)
                .collision_groups(InteractionGroups::new(
                    WALLS,
                    Group::ALL,
                    InteractionTestMode::And,
                )),
            Some(wall_body),
        );
    }
}

/// The base, its four links and their revolute joints (limited at the stops).
fn insert_robot(
    world: &mut PhysicsWorld,
    spec: &RobotSpec,
) -> (
    RigidBodyHandle,
    [RigidBodyHandle; JOINT_COUNT],
    [ImpulseJointHandle; JOINT_COUNT],
) {
    let robot_groups = InteractionGroups::new(ROBOT, WALLS | OBJECTS, InteractionTestMode::And);
    // The arms ride above the objects (the plunger comes down into a cup on top of the
    // object) and above the edge bumpers: links touch nothing.
    let link_groups = InteractionGroups::new(LINKS, Group::NONE, InteractionTestMode::And);
    let b = &spec.base;
    let base = world.insert_body(
        RigidBodyBuilder::dynamic()
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(v(b.com), b.mass, b.inertia)),
    );
    world.insert_collider(
        ColliderBuilder::ball(b.radius)
            .density(0.0)
            .friction(0.1)
            .collision_groups(robot_groups),
        Some(base),
    );
    let mut links = [base; JOINT_COUNT];
    for (j, link) in links.iter_mut().enumerate() {
        let l = spec.link(j);
        let h = world.insert_body(
            RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .additional_mass_properties(MassProperties::new(
                    Vector::new(l.com, 0.0),
                    l.mass,
                    l.inertia,
                )),
        );
        world.insert_collider(
            ColliderBuilder::capsule_x(l.length / 2.0, l.half_width)
                .translation(Vector::new(l.length / 2.0, 0.0))
                .density(0.0)
                .friction(0.1)
                .collision_groups(link_groups),
            Some(h),
        );
        *link = h;
    }
    let mut joints = Vec::with_capacity(JOINT_COUNT);
    for j in 0..JOINT_COUNT {
        let arm = &spec.arms[j / 2];
        let js = spec.joint(j);
        let (parent, frame1) = if j.is_multiple_of(2) {
            (base, Pose::new(v(arm.mount), arm.mount_angle))
        } else {
            (
                links[j - 1],
                Pose::new(Vector::new(arm.upper.length, 0.0), 0.0),
            )
        };
        let mut g: GenericJoint = RevoluteJointBuilder::new()
            .contacts_enabled(false)
            .limits([js.lower_limit, js.upper_limit])
            .into();
        g.set_local_frame1(frame1);
        g.set_limits(JointAxis::AngX, [js.lower_limit, js.upper_limit]);
        joints.push(world.insert_impulse_joint(parent, links[j], g));
    }
    let joints: [ImpulseJointHandle; JOINT_COUNT] = core::array::from_fn(|j| joints[j]);
    (base, links, joints)
}

/// The scenario's objects, each a free disc.
fn insert_objects(world: &mut PhysicsWorld, specs: &[ObjectSpec]) -> Vec<ObjectBody> {
    let mut objects = Vec::new();
    for o in specs {
        let h = world.insert_body(
            RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .additional_mass_properties(MassProperties::new(Vector::ZERO, o.mass, o.inertia))
                .translation(Vector::new(o.pose.x, o.pose.y))
                .rotation(o.pose.theta)
                .linvel(Vector::new(o.velocity.vx, o.velocity.vy))
                .angvel(o.velocity.omega),
        );
        world.insert_collider(
            ColliderBuilder::ball(o.radius)
                .density(0.0)
                .friction(0.1)
                .collision_groups(InteractionGroups::new(
                    OBJECTS,
                    WALLS | ROBOT | OBJECTS,
                    InteractionTestMode::And,
                )),
            Some(h),
        );
        objects.push(ObjectBody {
            spec: o.clone(),
            handle: h,
        });
    }
    objects
}

impl Plant {
    /// Builds the table, the robot at its initial state and the objects.
    pub fn new(
        spec: &RobotSpec,
        scenario: &Scenario,
        config: &PlantConfig,
    ) -> Result<Plant, PlantError> {
        spec.validate()
            .map_err(|(f, r)| err(f, r).in_part(Part::Robot))?;
        let spec = &unit_jets(spec);
        check_config(config)?;
        scenario
            .validate_for(spec)
            .map_err(|(f, r)| err(f, r).in_part(Part::Scenario))?;
        let t = &scenario.table;
        let init = &scenario.initial;
        let base_pose = Pose2 {
            x: init.base.x,
            y: init.base.y,
            theta: init.base.theta,
        };
        let sensors = Sensors::new(spec, init)?;
        let Bodies {
            world,
            base,
            links,
            joints,
            objects,
        } = Bodies::build(spec, scenario, config);
        let mut plant = Plant {
            calibration: spec.calibration(),
            table: t.clone(),
            config: *config,
            faults_schedule: scenario.faults.clone(),
            world,
            base,
            links,
            joints,
            limit_rows: [true; JOINT_COUNT],
            near_stop: [true; JOINT_COUNT],
            state_after_step: None,
            objects,
            pins: [None; GRIPPER_COUNT],
            thrusters: ThrusterBank::new(&spec.thrusters),
            grippers: core::array::from_fn(|i| Gripper::new(&spec.arms[i].gripper)),
            gas: GasTank::new(&spec.gas),
            battery: Battery::new(&spec.battery),
            sensors,
            noise: Noise::new(config.seed),
            faults: ActiveFaults::default(),
            now: 0,
            joint_torques: [0.0; JOINT_COUNT],
            thrust: ([0.0; 2], 0.0, [0.0; 2]),
            accelerations: [0.0; DOF],
            frame: SensorFrame::default(),
            spec: spec.clone(),
        };
        plant
            .set_state(&GeneralizedState {
                base: base_pose,
                base_velocity: [
                    init.base_velocity.vx,
                    init.base_velocity.vy,
                    init.base_velocity.omega,
                ],
                q: init.joint_angles,
                qd: init.joint_rates,
            })
            .map_err(|e| err(format!("initial.{}", e.field), e.reason).in_part(Part::Scenario))?;
        plant.update_faults();
        plant.sample_sensors();
        Ok(plant)
    }

    /// The robot description in use.
    pub fn spec(&self) -> &RobotSpec {
        &self.spec
    }

    /// The I/O scale factors (same as [`RobotSpec::calibration`]).
    pub fn calibration(&self) -> Calibration {
        self.calibration
    }

    /// Plant time.
    pub fn time(&self) -> Instant {
        Instant::from_nanos(self.now)
    }

    /// Plant step (s).
    pub fn dt(&self) -> f64 {
        self.config.step_ns as f64 * 1e-9
    }

    /// Plant step.
    pub fn step_period(&self) -> Duration {
        Duration::from_nanos(self.config.step_ns)
    }

    /// The latest sensor frame.
    pub fn sensor_frame(&self) -> SensorFrame {
        self.frame
    }

    /// Switches air-film drag and table tilt on (as in the scenario) or off (an ideal table,
    /// for momentum checks and the model comparison).
    pub fn set_table_effects(&mut self, drag_ratio: f64, tilt: [f64; 2]) {
        self.table.drag_ratio = drag_ratio.max(0.0);
        self.table.tilt = tilt;
        self.world.gravity = v(tilt);
    }

    /// Injects a fault now (it stays until [`Plant::clear_faults`]).
    pub fn inject_fault(&mut self, fault: Fault) {
        self.faults_schedule.push(crate::scenario::ScheduledFault {
            start: self.now as f64 * 1e-9,
            end: None,
            fault,
        });
        self.update_faults();
    }

    /// Removes every fault, scheduled or injected.
    pub fn clear_faults(&mut self) {
        self.faults_schedule.clear();
        self.update_faults();
    }

    /// One plant step under an actuator frame from the flight software; returns the new sensor
    /// frame. Motor torque is `dac × motor_nm_per_count`, saturated at the joint's peak torque.
    pub fn step(&mut self, cmd: &ActuatorFrame) -> SensorFrame {
        let torques = core::array::from_fn(|j| self.calibration.torque(j, cmd.motor_dac[j]));
        self.step_with_torques(torques, cmd)
    }

    /// One plant step with joint torques given directly (N·m), bypassing DAC quantisation (still
    /// saturated and subject to faults); valves and grippers from `cmd`. For model checks.
    pub fn step_with_torques(
        &mut self,
        torques: [f64; JOINT_COUNT],
        cmd: &ActuatorFrame,
    ) -> SensorFrame {
        let dt = self.dt();
        let t = self.now as f64 * 1e-9;
        self.update_faults();
        let u0_state = self.state();
        let u0 = u0_state.speeds();
        let powered = self.battery.alive();

        // Valves and grippers.
        for (i, jet) in self.thrusters.jets.iter_mut().enumerate() {
            jet.fault = self.faults.valve[i];
        }
        self.thrusters
            .update(t, if powered { cmd.valves } else { 0 });
        for g in 0..GRIPPER_COUNT {
            self.grippers[g].fails_to_engage = self.faults.gripper_no_engage[g];
            let extend = powered && cmd.gripper_extended(g);
            match self.grippers[g].update(t, extend) {
                GripperEvent::None => {}
                GripperEvent::StrokeEnd => self.seat_gripper(g),
                GripperEvent::Release => {
                    if let Some(pin) = self.pins[g].take() {
                        self.world.remove_impulse_joint(pin.handle);
                    }
                }
            }
        }

        // Forces: rapier keeps user forces until reset, so start from zero every step.
        for (_, rb) in self.world.bodies.iter_mut() {
            rb.reset_forces(false);
            rb.reset_torques(false);
        }
        for (j, &requested) in torques.iter().enumerate() {
            let max = self.spec.joint(j).max_joint_torque();
            let tau = if !powered || self.faults.motor_dead[j] || !requested.is_finite() {
                0.0
            } else {
                requested.clamp(-max, max)
            };
            self.joint_torques[j] = tau;
            let parent = if j.is_multiple_of(2) {
                self.base
            } else {
                self.links[j - 1]
            };
            self.world.bodies[self.links[j]].add_torque(tau, false);
            self.world.bodies[parent].add_torque(-tau, false);
        }
        let mut thrust_flow = 0.0;
        let mut force = [0.0; 2];
        let mut torque = 0.0;
        let base_rb = &self.world.bodies[self.base];
        let base_theta = base_rb.rotation().angle();
        let base_origin = arr(base_rb.translation());
        let base_com = {
            let c = rotate(base_theta, self.spec.base.com);
            [base_origin[0] + c[0], base_origin[1] + c[1]]
        };
        if self.gas.has_gas() {
            for (i, jet) in self.thrusters.jets.iter().enumerate() {
                if !jet.flowing() {
                    continue;
                }
                // A weak jet: a partly blocked nozzle passes less gas at the same exhaust speed.
                let share = 1.0 - self.faults.thrust_lost[i];
                let d = rotate(base_theta, jet.spec.direction);
                let f = [
                    d[0] * jet.spec.thrust * share,
                    d[1] * jet.spec.thrust * share,
                ];
                let p = rotate(base_theta, jet.spec.position);
                let p = [base_origin[0] + p[0], base_origin[1] + p[1]];
                force[0] += f[0];
                force[1] += f[1];
                torque += cross([p[0] - base_com[0], p[1] - base_com[1]], f);
                thrust_flow += jet.spec.mass_flow * share;
            }
        }
        self.thrust = (force, torque, base_com);
        {
            let rb = &mut self.world.bodies[self.base];
            rb.add_force(v(force), false);
            rb.add_torque(torque, false);
        }
        self.apply_drag_and_friction(dt);
        self.update_near_stops(&u0_state, dt);
        self.world.integration_parameters.num_solver_iterations = if self.near_stop.contains(&true)
        {
            self.config.stop_substeps.max(self.config.substeps)
        } else {
            self.config.substeps
        };

        self.world.step();
        self.now += self.config.step_ns;

        // Consumables.
        let floating = self.gas.has_gas();
        let flotation = if floating {
            self.gas.spec.flotation_mass_flow
        } else {
            0.0
        };
        self.gas.draw(thrust_flow, flotation, self.faults.leak, dt);
        let mut power = self.spec.battery.base_load;
        for j in 0..JOINT_COUNT {
            let js = self.spec.joint(j);
            power +=
                js.power_at_max_torque * (self.joint_torques[j] / js.max_joint_torque()).powi(2);
        }
        for jet in &self.thrusters.jets {
            if jet.flowing() {
                power += jet.spec.solenoid_power;
            }
        }
        for g in &self.grippers {
            if g.driven() {
                power += g.spec.solenoid_power;
            }
        }
        self.battery.draw(if powered { power } else { 0.0 }, dt);

        let after = self.state_from_bodies();
        self.state_after_step = Some(after);
        let u1 = after.speeds();
        for k in 0..DOF {
            self.accelerations[k] = (u1[k] - u0[k]) / dt;
        }
        self.sample_sensors();
        self.frame
    }

    /// Marks each arm joint that starts the step within reach of a stop, and with
    /// [`LimitRows::NearStops`] puts its stop row into the solver then and takes it out when it
    /// is well clear. Rapier bounds a stop row's impulse to zero at every substep that starts
    /// inside the range, so a joint that cannot reach its stop within the step gets nothing
    /// from it. The reach is [`LIMIT_ROW_MARGIN`] plus four steps at the joint's rate; a joint
    /// leaves the mark again at twice that (hysteresis, so that a joint near the margin does
    /// not toggle it each step: every row change rebuilds rapier's joint assembly). While any
    /// joint is marked the step takes [`PlantConfig::stop_substeps`].
    fn update_near_stops(&mut self, s: &GeneralizedState, dt: f64) {
        for j in 0..JOINT_COUNT {
            let js = self.spec.joint(j);
            let clearance = (s.q[j] - js.lower_limit).min(js.upper_limit - s.q[j]);
            let reach = LIMIT_ROW_MARGIN + 4.0 * s.qd[j].abs() * dt;
            let near = if self.near_stop[j] {
                clearance.is_nan() || clearance < 2.0 * reach
            } else {
                clearance.is_nan() || clearance < reach
            };
            self.near_stop[j] = near;
            if self.config.limit_rows != LimitRows::NearStops || near == self.limit_rows[j] {
                continue;
            }
            if let Some(joint) = self.world.impulse_joints.get_mut(self.joints[j], false) {
                if near {
                    joint.data.limit_axes.insert(JointAxesMask::ANG_X);
                } else {
                    joint.data.limit_axes.remove(JointAxesMask::ANG_X);
                    joint.data.limits[JointAxis::AngX as usize].impulse = 0.0;
                }
                self.limit_rows[j] = near;
            }
        }
    }

    /// Air-film drag on every body, and Coulomb friction on the base once the gas is gone.
    fn apply_drag_and_friction(&mut self, dt: f64) {
        let ratio = self.table.drag_ratio;
        let grounded = !self.gas.has_gas();
        let mu = self.spec.gas.grounded_friction;
        let base = self.base;
        let radius = self.spec.base.radius;
        let (spec, links) = (&self.spec, &self.links);
        let bodies = core::iter::once((base, spec.base.mass))
            .chain((0..JOINT_COUNT).map(|j| (links[j], spec.link(j).mass)))
            .chain(self.objects.iter().map(|o| (o.handle, o.spec.mass)));
        for (h, m) in bodies {
            let rb = &mut self.world.bodies[h];
            let vel = arr(rb.linvel());
            let speed = vel[0].hypot(vel[1]);
            if ratio > 0.0 && speed > 0.0 {
                let k = ratio * m * G / speed.max(DRAG_SPEED_SCALE);
                rb.add_force(Vector::new(-k * vel[0], -k * vel[1]), false);
            }
            if grounded && h == base && mu > 0.0 {
                // Kinetic friction, capped so that it cannot reverse the motion within a step.
                let cap = m * speed / dt;
                let f = (mu * m * G).min(cap);
                if speed > 0.0 {
                    rb.add_force(Vector::new(-f * vel[0] / speed, -f * vel[1] / speed), false);
                }
                let w = rb.angvel();
                let inertia = spec.base.inertia;
                // A uniform disc's friction torque: μ m g · 2r/3.
                let tmax = mu * m * G * 2.0 * radius / 3.0;
                let t = (tmax * (w / FRICTION_SPIN_SCALE).clamp(-1.0, 1.0))
                    .clamp(-inertia * w.abs() / dt, inertia * w.abs() / dt);
                rb.add_torque(-t, false);
            }
        }
    }

    /// The stroke reached the bottom: seat in the nearest cup within the capture radius, or miss.
    fn seat_gripper(&mut self, g: usize) {
        let tip = self.tip(g);
        let capture = self.grippers[g].spec.capture_radius;
        let mut best: Option<(usize, usize, f64)> = None;
        if !self.grippers[g].fails_to_engage {
            for (oi, o) in self.objects.iter().enumerate() {
                let rb = &self.world.bodies[o.handle];
                let th = rb.rotation().angle();
                let p = arr(rb.translation());
                for (ci, c) in o.spec.cups.iter().enumerate() {
                    let w = rotate(th, c.position);
                    let d = (p[0] + w[0] - tip[0]).hypot(p[1] + w[1] - tip[1]);
                    if d <= capture && best.is_none_or(|b| d < b.2) {
                        best = Some((oi, ci, d));
                    }
                }
            }
        }
        match best {
            Some((oi, ci, _)) => {
                let fore = self.links[2 * g + 1];
                let len = self.spec.arms[g].fore.length;
                let cup = self.objects[oi].spec.cups[ci].position;
                let landed = arr(self.world.bodies[self.objects[oi].handle]
                    .position()
                    .inverse_transform_point(v(tip)));
                let mut joint: GenericJoint = RevoluteJointBuilder::new()
                    .local_anchor1(Vector::new(len, 0.0))
                    .local_anchor2(v(landed))
                    .contacts_enabled(false)
                    .into();
                joint.set_contacts_enabled(false);
                let h = self
                    .world
                    .insert_impulse_joint(fore, self.objects[oi].handle, joint);
                self.pins[g] = Some(Pin {
                    handle: h,
                    anchor: landed,
                    cup,
                });
                self.grippers[g].state = GripperState::Engaged {
                    object: oi,
                    cup: ci,
                };
            }
            None => self.grippers[g].state = GripperState::Missed,
        }
    }

    fn update_faults(&mut self) {
        let t = self.now as f64 * 1e-9;
        let mut f = ActiveFaults::default();
        for s in &self.faults_schedule {
            if t + 1e-12 >= s.start && s.end.is_none_or(|e| t < e) {
                f.apply(&s.fault);
            }
        }
        // A sensor that has just frozen keeps the counts it last read.
        self.faults = f;
    }

    /// Ground truth of a body from its rapier pose and velocity and its known mass properties
    /// (rapier refreshes its own centre of mass only inside a step, so it is not used here).
    fn body_state(
        &self,
        h: RigidBodyHandle,
        mass: f64,
        inertia: f64,
        local_com: [f64; 2],
    ) -> BodyState {
        let rb = &self.world.bodies[h];
        let p = rb.translation();
        let theta = rb.rotation().angle();
        let c = arr(rb.rotation().transform_vector(v(local_com)));
        BodyState {
            pose: Pose2 {
                x: p.x,
                y: p.y,
                theta,
            },
            com: [p.x + c[0], p.y + c[1]],
            velocity: arr(rb.linvel()),
            omega: rb.angvel(),
            mass,
            inertia,
        }
    }

    /// Ground truth of the base.
    pub fn base_state(&self) -> BodyState {
        let b = &self.spec.base;
        self.body_state(self.base, b.mass, b.inertia, b.com)
    }

    /// Ground truth of link `j` (child of joint `j`).
    pub fn link_state(&self, j: usize) -> BodyState {
        let l = self.spec.link(j);
        self.body_state(self.links[j], l.mass, l.inertia, [l.com, 0.0])
    }

    /// Ground truth of object `i`, if it exists.
    pub fn object_state(&self, i: usize) -> Option<BodyState> {
        self.objects
            .get(i)
            .map(|o| self.body_state(o.handle, o.spec.mass, o.spec.inertia, [0.0, 0.0]))
    }

    /// Number of objects.
    pub fn object_count(&self) -> usize {
        self.objects.len()
    }

    /// Tip of arm `g`'s forearm, world (m).
    pub fn tip(&self, g: usize) -> [f64; 2] {
        let rb = &self.world.bodies[self.links[2 * g + 1]];
        arr(rb
            .position()
            .transform_point(Vector::new(self.spec.arms[g].fore.length, 0.0)))
    }

    /// All bodies: base, links, objects.
    pub fn bodies(&self) -> Vec<BodyState> {
        let mut out = vec![self.base_state()];
        out.extend((0..JOINT_COUNT).map(|j| self.link_state(j)));
        out.extend((0..self.objects.len()).filter_map(|i| self.object_state(i)));
        out
    }

    /// Centre of mass of robot and objects together (m): [`Plant::momentum`]'s `com`, to the
    /// bit, without the rest of every body's state.
    pub fn centre_of_mass(&self) -> [f64; 2] {
        let at = |h: RigidBodyHandle, mass: f64, local: [f64; 2]| {
            let rb = &self.world.bodies[h];
            let c = rb.position().transform_point(v(local));
            (mass, [c.x, c.y])
        };
        let base = at(self.base, self.spec.base.mass, self.spec.base.com);
        let links = (0..JOINT_COUNT).map(|j| {
            let l = self.spec.link(j);
            at(self.links[j], l.mass, [l.com, 0.0])
        });
        let objects = self
            .objects
            .iter()
            .map(|o| at(o.handle, o.spec.mass, [0.0, 0.0]));
        mass_centre(core::iter::once(base).chain(links).chain(objects)).1
    }

    /// The jets' resultant over the last step ([`Truth`]'s `thrusters_firing`, `thrust_force`
    /// and `thrust_torque`).
    pub fn jet_load(&self) -> JetLoad {
        JetLoad {
            firing: if self.gas.has_gas() {
                self.thrusters.flowing_mask()
            } else {
                0
            },
            force: self.thrust.0,
            torque: self.thrust.1,
        }
    }

    /// Momentum of robot and objects together.
    pub fn momentum(&self) -> Momentum {
        Momentum::of(&self.bodies())
    }

    /// Momentum of the robot alone (base and links), objects excluded.
    pub fn robot_momentum(&self) -> Momentum {
        let base = self.base_state();
        let links: [BodyState; JOINT_COUNT] = core::array::from_fn(|j| self.link_state(j));
        Momentum::of(core::iter::once(&base).chain(&links))
    }

    /// Generalized coordinates and speeds of the robot.
    pub fn state(&self) -> GeneralizedState {
        self.state_after_step
            .unwrap_or_else(|| self.state_from_bodies())
    }

    fn state_from_bodies(&self) -> GeneralizedState {
        let b = self.base_state();
        let r = [b.pose.x - b.com[0], b.pose.y - b.com[1]];
        let vo = spin(b.omega, r);
        let mut s = GeneralizedState {
            base: b.pose,
            base_velocity: [b.velocity[0] + vo[0], b.velocity[1] + vo[1], b.omega],
            ..Default::default()
        };
        let mut parent = b;
        for j in 0..JOINT_COUNT {
            let l = self.link_state(j);
            let offset = if j.is_multiple_of(2) {
                self.spec.arms[j / 2].mount_angle
            } else {
                0.0
            };
            s.q[j] = wrap(l.pose.theta - parent.pose.theta - offset);
            s.qd[j] = l.omega - parent.omega;
            parent = if j.is_multiple_of(2) { l } else { b };
        }
        s
    }

    /// Generalized accelerations over the last step, `(u_after − u_before) / dt`, in the terms
    /// of [`GeneralizedState::speeds`]: [base origin ẍ, ÿ (m/s²), θ̈, q̈1..q̈4 (rad/s²)].
    pub fn accelerations(&self) -> [f64; DOF] {
        self.accelerations
    }

    /// Places the robot at `s` (poses and velocities of all bodies from forward kinematics).
    /// Engaged grippers are not moved with it: release them first.
    pub fn set_state(&mut self, s: &GeneralizedState) -> Result<(), PlantError> {
        let all = [s.base.x, s.base.y, s.base.theta];
        if all
            .iter()
            .chain(&s.base_velocity)
            .chain(&s.q)
            .chain(&s.qd)
            .any(|x| !x.is_finite())
        {
            return Err(err("state", "must be finite"));
        }
        // Outside the stops the joint limits would fling the links back.
        for j in 0..JOINT_COUNT {
            let js = self.spec.joint(j);
            if !(js.lower_limit..=js.upper_limit).contains(&s.q[j]) {
                return Err(err(
                    format!("joint_angles[{j}]"),
                    format!(
                        "{} rad is outside the stops [{}, {}] rad",
                        s.q[j], js.lower_limit, js.upper_limit
                    ),
                ));
            }
        }
        self.state_after_step = None;
        let bo = [s.base.x, s.base.y];
        let w0 = s.base_velocity[2];
        let vo = [s.base_velocity[0], s.base_velocity[1]];
        let place = |world: &mut PhysicsWorld,
                     h: RigidBodyHandle,
                     o: [f64; 2],
                     th: f64,
                     vo: [f64; 2],
                     w: f64,
                     com: [f64; 2]| {
            let rb = &mut world.bodies[h];
            rb.set_position(Pose::new(v(o), th), false);
            let c = rotate(th, com);
            let vc = spin(w, c);
            rb.set_linvel(Vector::new(vo[0] + vc[0], vo[1] + vc[1]), false);
            rb.set_angvel(w, false);
        };
        place(
            &mut self.world,
            self.base,
            bo,
            s.base.theta,
            vo,
            w0,
            self.spec.base.com,
        );
        for a in 0..GRIPPER_COUNT {
            let arm = &self.spec.arms[a];
            // Shoulder axis, its velocity (a point of the base).
            let m = rotate(s.base.theta, arm.mount);
            let p1 = [bo[0] + m[0], bo[1] + m[1]];
            let v1 = {
                let w = spin(w0, m);
                [vo[0] + w[0], vo[1] + w[1]]
            };
            let th1 = s.base.theta + arm.mount_angle + s.q[2 * a];
            let w1 = w0 + s.qd[2 * a];
            place(
                &mut self.world,
                self.links[2 * a],
                p1,
                th1,
                v1,
                w1,
                [arm.upper.com, 0.0],
            );
            let e = rotate(th1, [arm.upper.length, 0.0]);
            let p2 = [p1[0] + e[0], p1[1] + e[1]];
            let v2 = {
                let w = spin(w1, e);
                [v1[0] + w[0], v1[1] + w[1]]
            };
            let th2 = th1 + s.q[2 * a + 1];
            let w2 = w1 + s.qd[2 * a + 1];
            place(
                &mut self.world,
                self.links[2 * a + 1],
                p2,
                th2,
                v2,
                w2,
                [arm.fore.com, 0.0],
            );
        }
        for h in self.joints {
            if let Some(j) = self.world.impulse_joints.get_mut(h, false) {
                j.impulses = Default::default();
            }
        }
        Ok(())
    }

    /// Sets object `i`'s pose and velocity (of its centre of mass).
    pub fn set_object_state(
        &mut self,
        i: usize,
        pose: Pose2,
        velocity: [f64; 3],
    ) -> Result<(), PlantError> {
        let o = self
            .objects
            .get(i)
            .ok_or_else(|| err("object", "no such object"))?;
        self.state_after_step = None;
        let rb = &mut self.world.bodies[o.handle];
        rb.set_position(Pose::new(Vector::new(pose.x, pose.y), pose.theta), false);
        rb.set_linvel(Vector::new(velocity[0], velocity[1]), false);
        rb.set_angvel(velocity[2], false);
        Ok(())
    }

    fn joint_gap_and_force(&self, h: ImpulseJointHandle) -> Option<(f64, [f64; 2])> {
        let j = self.world.impulse_joints.get(h)?;
        let b1 = &self.world.bodies[j.body1()];
        let b2 = &self.world.bodies[j.body2()];
        let a1 = b1
            .position()
            .transform_point(j.data.local_frame1.translation);
        let a2 = b2
            .position()
            .transform_point(j.data.local_frame2.translation);
        let gap = (a1 - a2).length();
        let rot: Rotation = b1.rotation() * j.data.local_frame1.rotation;
        let sub_dt = self.dt() / self.last_substeps() as f64;
        let p1 = b1.mass_properties();
        let p2 = b2.mass_properties();
        let rows = JointRows {
            axes: [
                arr(rot.transform_vector(Vector::new(1.0, 0.0))),
                arr(rot.transform_vector(Vector::new(0.0, 1.0))),
            ],
            r1: arr(a1 - b1.center_of_mass()),
            r2: arr(a2 - b2.center_of_mass()),
            inv_mass: arr(p1.effective_inv_mass + p2.effective_inv_mass),
            inv_inertia: [
                p1.effective_world_inv_inertia,
                p2.effective_world_inv_inertia,
            ],
            limited: j.data.limit_axes.contains(JointAxesMask::ANG_X),
        };
        let limit = j.data.limits[JointAxis::AngX as usize].impulse;
        let impulse = rows.linear_impulse([j.impulses[0], j.impulses[1], limit]);
        // Rapier applies the impulse to body 1; the force on body 2 is its opposite.
        Some((gap, [-impulse[0] / sub_dt, -impulse[1] / sub_dt]))
    }

    /// Largest anchor separation over all arm joints and engaged pins (m).
    pub fn max_joint_gap(&self) -> f64 {
        self.joints
            .iter()
            .chain(self.pins.iter().flatten().map(|p| &p.handle))
            .filter_map(|h| self.joint_gap_and_force(*h).map(|x| x.0))
            .fold(0.0, f64::max)
    }

    /// Which arm joints carry their stop row in the solver this step ([`LimitRows`]).
    pub fn stop_rows(&self) -> [bool; JOINT_COUNT] {
        self.limit_rows
    }

    /// Rapier substeps of the last step: [`PlantConfig::stop_substeps`] while a joint was
    /// within reach of a stop, else [`PlantConfig::substeps`].
    pub fn last_substeps(&self) -> usize {
        self.world.integration_parameters.num_solver_iterations
    }

    /// Gripper states.
    pub fn grippers(&self) -> [GripperState; GRIPPER_COUNT] {
        core::array::from_fn(|g| self.grippers[g].state)
    }

    /// The gas tank.
    pub fn gas(&self) -> &GasTank {
        &self.gas
    }

    /// The battery's terminal voltage with any sag a fault puts on it (V).
    pub fn battery_voltage(&self) -> f64 {
        (self.battery.voltage() - self.faults.battery_sag).max(0.0)
    }

    /// The battery.
    pub fn battery(&self) -> &Battery {
        &self.battery
    }

    /// The jets.
    pub fn thrusters(&self) -> &ThrusterBank {
        &self.thrusters
    }

    /// Ground truth, everything at once.
    pub fn truth(&self) -> Truth {
        let objects: Vec<BodyState> = (0..self.objects.len())
            .filter_map(|i| self.object_state(i))
            .collect();
        let base = self.base_state();
        let links: [BodyState; JOINT_COUNT] = core::array::from_fn(|j| self.link_state(j));
        // The bodies' order of `bodies()`, so that the sums are `momentum()`'s to the bit.
        let momentum = Momentum::of(core::iter::once(&base).chain(&links).chain(&objects));
        Truth {
            time: self.time(),
            base,
            links,
            objects,
            state: self.state(),
            accelerations: self.accelerations,
            joint_torques: self.joint_torques,
            thrusters_firing: if self.gas.has_gas() {
                self.thrusters.flowing_mask()
            } else {
                0
            },
            thrust_force: self.thrust.0,
            thrust_torque: self.thrust.1,
            thrust_point: self.thrust.2,
            gas_mass: self.gas.mass,
            gas_pressure: self.gas.pressure(),
            gas_used_by_thrusters: self.gas.used_by_thrusters,
            floating: self.gas.has_gas(),
            battery_energy: self.battery.energy,
            battery_voltage: self.battery_voltage(),
            grippers: self.grippers(),
            tips: core::array::from_fn(|g| self.tip(g)),
            momentum,
            joint_forces: core::array::from_fn(|j| {
                self.joint_gap_and_force(self.joints[j])
                    .map_or([0.0; 2], |x| x.1)
            }),
            grasp_offsets: core::array::from_fn(|g| {
                self.pins[g].map(|p| [p.anchor[0] - p.cup[0], p.anchor[1] - p.cup[1]])
            }),
            pin_forces: core::array::from_fn(|g| {
                self.pins[g]
                    .and_then(|p| self.joint_gap_and_force(p.handle))
                    .map(|x| x.1)
            }),
            max_joint_gap: self.max_joint_gap(),
        }
    }

    /// Samples each sensor whose time has come and assembles the sensor frame.
    fn sample_sensors(&mut self) {
        let now = self.now;
        let dt = self.dt();
        let st = self.state();
        let spec = self.spec.sensors.clone();
        let cal = self.calibration;
        // The differentiator runs continuously; the ADC samples it.
        let tau = 1.0 / (core::f64::consts::TAU * spec.rate.bandwidth);
        let alpha = 1.0 - (-dt / tau).exp();
        for j in 0..JOINT_COUNT {
            self.sensors.rate_filter[j] += alpha * (st.qd[j] - self.sensors.rate_filter[j]);
        }
        let s = &mut self.sensors;
        if now >= s.next_rvdt {
            s.next_rvdt = now - now % s.rvdt_period + s.rvdt_period;
            for j in 0..JOINT_COUNT {
                let reading = st.q[j] + self.noise.gaussian(spec.rvdt.noise);
                let c = quantize_signed(reading / cal.angle_rad_per_count);
                if self.faults.sensor_dropout[j] {
                    s.angle_counts[j] = 0;
                } else if !self.faults.sensor_frozen[j] && !self.faults.rvdt_stuck[j] {
                    s.angle_counts[j] = c;
                }
            }
        }
        if now >= s.next_rate {
            s.next_rate = now - now % s.rate_period + s.rate_period;
            for j in 0..JOINT_COUNT {
                let reading = s.rate_filter[j] + self.noise.gaussian(spec.rate.noise);
                let c = quantize_signed(reading / cal.rate_rad_s_per_count);
                if self.faults.sensor_dropout[j] {
                    s.rate_counts[j] = 0;
                } else if !self.faults.sensor_frozen[j] {
                    s.rate_counts[j] = c;
                }
            }
        }
        if now >= s.next_vision {
            s.next_vision = now - now % s.vision_period + s.vision_period;
            if !self.faults.vision_dropout {
                let pn = spec.vision.position_noise;
                let hn = spec.vision.heading_noise;
                let sight = |noise: &mut Noise, p: Pose2| Pose2 {
                    x: p.x + noise.gaussian(pn),
                    y: p.y + noise.gaussian(pn),
                    theta: wrap(p.theta + noise.gaussian(hn)),
                };
                let base = sight(&mut self.noise, st.base);
                let mut objects = [None; MAX_VISION_OBJECTS];
                for (i, slot) in objects.iter_mut().enumerate() {
                    if let Some(o) = self.objects.get(i) {
                        let rb = &self.world.bodies[o.handle];
                        let p = rb.translation();
                        let pose = Pose2 {
                            x: p.x,
                            y: p.y,
                            theta: rb.rotation().angle(),
                        };
                        *slot = Some(ObjectSighting {
                            id: i as u8,
                            pose: sight(&mut self.noise, pose),
                        });
                    }
                }
                s.pending.push_back((
                    // Saturating: a packet due past the end of time never arrives.
                    now.saturating_add(s.vision_latency),
                    VisionPacket {
                        seq: 0,
                        stamp: Instant::from_nanos(now),
                        base: Some(base),
                        objects,
                    },
                ));
            }
        }
        while s.pending.front().is_some_and(|(due, _)| *due <= now) {
            if let Some((_, mut p)) = s.pending.pop_front() {
                s.vision_seq = s.vision_seq.wrapping_add(1);
                p.seq = s.vision_seq;
                s.vision = p;
            }
        }
        s.frame_seq = s.frame_seq.wrapping_add(1);
        let pressure =
            (self.gas.pressure() / cal.pressure_pa_per_count).min(adc_max(self.spec.gas.adc_bits));
        let volts = ((self.battery.voltage() - self.faults.battery_sag).max(0.0)
            / cal.battery_v_per_count)
            .min(adc_max(self.spec.battery.adc_bits));
        self.frame = SensorFrame {
            seq: s.frame_seq,
            stamp: Instant::from_nanos(now),
            joint_angle_adc: s.angle_counts,
            joint_rate_adc: s.rate_counts,
            grippers: core::array::from_fn(|g| self.grippers[g].switches()),
            tank_pressure_adc: pressure.round().clamp(0.0, f64::from(u16::MAX)) as u16,
            battery_voltage_adc: volts.round().clamp(0.0, f64::from(u16::MAX)) as u16,
            vision: s.vision,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flown_plant() -> Plant {
        let spec = RobotSpec::from_toml_str(crate::ROBOT_TOML, "robot.toml").unwrap();
        let mut scenario = Scenario::default();
        scenario.initial.base_velocity.omega = 0.05;
        scenario.initial.joint_rates = [0.1, -0.2, 0.3, -0.1];
        Plant::new(&spec, &scenario, &PlantConfig::default()).unwrap()
    }

    #[test]
    fn the_state_kept_from_a_step_is_the_bodies_state() {
        let mut p = flown_plant();
        let fire = ActuatorFrame {
            valves: 0b0000_0101,
            ..ActuatorFrame::SAFE
        };
        for k in 0..200 {
            let tau = [0.3, -0.2, 0.1, 0.25].map(|t| t * if k % 50 < 25 { 1.0 } else { -1.0 });
            p.step_with_torques(tau, &fire);
            assert!(p.state_after_step.is_some());
            assert_eq!(p.state(), p.state_from_bodies(), "step {k}");
        }
        let mut placed = p.state();
        placed.q[1] += 0.1;
        p.set_state(&placed).unwrap();
        assert!(
            p.state_after_step.is_none(),
            "a placement drops the kept state"
        );
        assert!((p.state().q[1] - placed.q[1]).abs() < 1e-12);
    }

    #[test]
    fn the_light_accessors_are_the_truths_figures() {
        let mut p = flown_plant();
        let fire = ActuatorFrame {
            valves: 0b0001_0010,
            ..ActuatorFrame::SAFE
        };
        let mut fired = 0;
        for _ in 0..300 {
            p.step_with_torques([0.2, -0.1, -0.2, 0.1], &fire);
            let t = p.truth();
            assert_eq!(p.centre_of_mass(), t.momentum.com);
            assert_eq!(p.momentum(), t.momentum);
            let bodies = p.bodies();
            assert_eq!(p.robot_momentum(), Momentum::of(&bodies[..1 + JOINT_COUNT]));
            let load = p.jet_load();
            assert_eq!(load.firing, t.thrusters_firing);
            assert_eq!(load.force, t.thrust_force);
            assert_eq!(load.torque, t.thrust_torque);
            fired += usize::from(load.firing != 0);
        }
        assert!(fired > 100, "the jets fired on {fired} steps only");
    }
}
