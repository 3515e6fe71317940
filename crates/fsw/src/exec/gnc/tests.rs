use super::*;
use crate::base::hw::{GripperSwitches, ObjectSighting, SensorFrame, VisionPacket};
use crate::base::time::Instant;
use crate::components::estimator::MotorFit;
use crate::components::modes::{Cause, Mode};
use crate::dict::params::Params;
use crate::exec::TEST_CALIBRATION;
use dynamics::{Vector2, rotate_by};

/// The components and what the executive would hand them, cycle by cycle, on a robot that
/// stays where its sensors say: joints at `ARMS`, the base where vision last saw it.
struct Bench {
    ctl: ArlGnc,
    io: Io,
}

/// What the executive hands the components.
struct Io {
    frame: SensorFrame,
    params: Params,
    mode: Mode,
    k: u64,
    new_vision: bool,
    thrust: Wrench,
}

impl Io {
    fn now(&self) -> Instant {
        Instant::from_nanos(self.k * 4_000_000)
    }

    /// The release time of the cycle just run.
    fn last(&self) -> Instant {
        Instant::from_nanos(self.k.saturating_sub(1) * 4_000_000)
    }

    fn ctx(&self) -> Cycle<'_> {
        Cycle {
            now: self.now(),
            tick: self.k * 4,
            dt: 0.004,
            mode: self.mode,
            sensors: &self.frame,
            calibration: &TEST_CALIBRATION,
            params: &self.params,
            new_vision: self.new_vision,
            last_thrust: self.thrust,
            last_torque: [0.0; JOINT_COUNT],
        }
    }
}

const ARMS: [f64; JOINT_COUNT] = [-0.2, -1.2, 0.2, 1.2];

impl Bench {
    fn new(cfg: GncConfig) -> Self {
        let mut frame = SensorFrame::default();
        for (adc, q) in frame.joint_angle_adc.iter_mut().zip(ARMS) {
            *adc = (q / TEST_CALIBRATION.angle_rad_per_count).round() as i16;
        }
        Self {
            ctl: ArlGnc::new(cfg).unwrap(),
            io: Io {
                frame,
                params: Params::new(),
                mode: Mode::Idle,
                k: 0,
                new_vision: false,
                thrust: Wrench::ZERO,
            },
        }
    }

    fn arl() -> Self {
        Self::new(GncConfig::new(ArlParams::representative()))
    }

    /// A vision packet taken now: the base at `base`, the objects at `objects`.
    fn see(&mut self, base: Pose2, objects: &[Pose2]) {
        let mut v = VisionPacket {
            seq: self.io.frame.vision.seq + 1,
            stamp: self.io.now(),
            base: Some(base),
            ..VisionPacket::default()
        };
        for (i, p) in objects.iter().enumerate() {
            v.objects[i] = Some(ObjectSighting {
                id: i as u8,
                pose: *p,
            });
        }
        self.io.frame.vision = v;
        self.io.new_vision = true;
    }

    /// One fast cycle in the executive's order, the guidance every fifth; the status, the
    /// base demand and the arm command.
    fn cycle(&mut self) -> (EstimatorStatus, Wrench, ArmCommand) {
        self.io.frame.stamp = self.io.now();
        let ctx = self.io.ctx();
        let status = self.ctl.navigate(&ctx);
        let demand = if self.io.mode.thrusters_enabled() {
            self.ctl.base_law(&ctx)
        } else {
            Wrench::ZERO
        };
        let arms = self.ctl.arm_law(&ctx, &demand);
        if self.io.k.is_multiple_of(5) {
            self.ctl.guidance(&ctx);
        }
        self.io.k += 1;
        self.io.new_vision = false;
        (status, demand, arms)
    }

    fn enter(&mut self, to: Mode) {
        let t = Transition {
            from: self.io.mode,
            to,
            cause: Cause::Commanded,
        };
        self.io.mode = to;
        self.ctl.on_transition(&t, &self.io.ctx());
    }

    fn command(&mut self, c: GncCommand) {
        self.ctl.on_command(&c, &self.io.ctx());
    }

    fn housekeeping(&self) -> Telemetry {
        let mut t = Telemetry::new();
        self.ctl.housekeeping(&mut t);
        t
    }
}

/// A value as the housekeeping points hold it (single precision).
fn f32_of(x: f64) -> f64 {
    f64::from(x as f32)
}

const AT: Pose2 = Pose2 {
    x: 0.1,
    y: -0.2,
    theta: 0.3,
};

/// The status is the estimate's, field by field: healthy once a fix has started the
/// estimator and its innovation is within the limit, the observed acceleration the
/// expected one plus the unmodelled, the unmodelled wrench the total mass times it; the
/// telemetry carries the same estimate and the tracks.
#[test]
fn the_status_and_telemetry_are_the_estimate_s() {
    let mut b = Bench::arl();
    b.io.thrust = Wrench::new(0.4, -0.2, 0.02);
    let (s, _, _) = b.cycle();
    assert!(!s.healthy && s.accel_observed.is_none() && !s.target_tracked);
    b.see(
        AT,
        &[Pose2 {
            x: 0.6,
            y: 0.0,
            theta: 0.0,
        }],
    );
    let (s, _, _) = b.cycle();
    assert!(s.healthy && s.target_tracked, "{s:?}");
    // A second fix 5 mm off a quarter second later: an innovation, and an unmodelled force.
    for _ in 0..60 {
        b.cycle();
    }
    b.see(
        Pose2 {
            x: AT.x + 0.005,
            ..AT
        },
        &[],
    );
    let (s, _, _) = b.cycle();
    let e = b.ctl.estimate();
    assert!(e.innovation > 1e-3 && e.unmodelled[0] != 0.0, "{e:?}");
    let expected = e.thrust_acceleration(&b.io.thrust);
    assert_eq!(s.accel_expected, expected);
    assert_eq!(
        s.accel_observed,
        Some([expected[0] + e.unmodelled[0], expected[1] + e.unmodelled[1]])
    );
    assert_eq!(
        s.unmodelled_wrench,
        [
            e.total_mass * e.unmodelled[0],
            e.total_mass * e.unmodelled[1],
            e.unmodelled_torque
        ]
    );
    assert_eq!((s.innovation, s.base), (e.innovation, e.pose2()));
    assert_eq!(s.rvdt_residual, e.rvdt_residual);
    assert_eq!(s.motor_fit, e.motor_fit);
    // Past the innovation limit it is no longer healthy.
    b.io.params
        .set(ParamId::EstimatorInnovationLimit, e.innovation * 0.5)
        .unwrap();
    b.see(
        Pose2 {
            x: AT.x + 0.02,
            ..AT
        },
        &[],
    );
    assert!(!b.cycle().0.healthy);
    let e = b.ctl.estimate();
    let t = b.ctl.telemetry();
    assert_eq!((t.base, t.base_velocity), (e.pose2(), e.velocity));
    assert_eq!((t.joint_angle, t.joint_rate), (e.q, e.qd));
    assert_eq!(t.momentum, e.momentum);
    assert_eq!(t.com, [e.kin.system_com.x, e.kin.system_com.y]);
    assert_eq!(t.tip[1], [e.tip(1).x, e.tip(1).y]);
    assert_eq!(
        (t.innovation, t.unmodelled_accel),
        (e.innovation, e.unmodelled)
    );
    assert!(t.objects[0].is_some());
    assert_eq!(t.objects, *b.ctl.tracks());
    assert!(!t.holding);
}

/// Each mode's references, in the housekeeping points and their flags: station keeping
/// flies the base origin and the tips, a slew the centre of mass, endpoint tracking the
/// tips alone (and no base demand stays on the books), Idle nothing.
#[test]
fn the_references_flown_come_down_with_their_flags() {
    use crate::dict::tlm::ref_flags::{BASE, BASE_AT_COM, OBJECT, TIPS};
    let mut b = Bench::arl();
    b.see(AT, &[]);
    b.cycle();
    let flags = |b: &Bench| b.housekeeping().get(Point::RefFlags) as u8;
    assert_eq!(flags(&b), 0);
    b.enter(Mode::StationKeep);
    b.cycle();
    assert_eq!(flags(&b), BASE | TIPS);
    let hk = b.housekeeping();
    let t = b.ctl.telemetry();
    let tips = t.tip_desired.unwrap();
    assert_eq!(hk.get(Point::TipRef1X), f32_of(tips[1][0]));
    assert_eq!(hk.get(Point::TipRef0Y), f32_of(tips[0][1]));
    assert!((hk.get(Point::BaseRefX) - AT.x).abs() < 1e-6);
    assert!((hk.get(Point::BaseRefTheta) - AT.theta).abs() < 1e-6);
    assert_eq!(hk.get(Point::EstX), f32_of(t.base.x));
    assert_eq!(hk.get(Point::EstOmega), f32_of(t.base_velocity[2]));
    assert_eq!(
        (hk.get(Point::ObjectRefX), hk.get(Point::ObjectRefTheta)),
        (0.0, 0.0)
    );
    // A station point 10 cm away: the base reference leaves for it, the demand with it.
    let far = Pose2 {
        x: AT.x + 0.1,
        ..AT
    };
    b.command(GncCommand::SetStationPoint(far));
    let mut demand = Wrench::ZERO;
    for _ in 0..500 {
        demand = b.cycle().1;
    }
    // The tips flown are guidance's, on their circles by now, not where the tips are.
    let e = b.ctl.estimate();
    let want = b.ctl.guidance.sample_tips(b.io.last(), e);
    let flown = b.ctl.telemetry().tip_desired.unwrap();
    for a in 0..2 {
        let r = want[a].unwrap();
        assert_eq!(flown[a], [r.p[0], r.p[1]]);
        assert!((e.tip(a) - Vector2::new(r.p[0], r.p[1])).norm() > 1e-3);
    }
    assert!(b.housekeeping().get(Point::BaseRefX) > AT.x + 0.01);
    // Along +x of the table, which is the base's x turned by −θ.
    let want = rotate_by(-AT.theta, &Vector2::new(1.0, 0.0));
    assert!(demand.fx * want.x + demand.fy * want.y > 0.1, "{demand:?}");
    assert_eq!(b.ctl.telemetry().demand, demand);
    b.enter(Mode::Slew);
    b.cycle();
    assert_eq!(flags(&b), BASE | BASE_AT_COM | TIPS);
    b.enter(Mode::EndpointTrack);
    b.cycle();
    assert_eq!(flags(&b), TIPS);
    assert_eq!(b.ctl.telemetry().demand, Wrench::ZERO);
    b.enter(Mode::Idle);
    let (_, _, arms) = b.cycle();
    assert_eq!(flags(&b) & (TIPS | OBJECT), 0);
    assert!(arms.torque.iter().all(|t| t.is_finite()));
}

/// A slew to where the centre of mass already is completes at its end, as the guidance
/// cycle finds it.
#[test]
fn a_slew_completes_in_the_guidance_cycle_after_its_end() {
    let mut cfg = GncConfig::new(ArlParams::representative());
    cfg.slew = SlewProfile { duration: 0.1 };
    let mut b = Bench::new(cfg);
    b.see(AT, &[]);
    b.cycle();
    let c = b.ctl.estimate().kin.system_com;
    b.command(GncCommand::SetStationPoint(Pose2 {
        x: c.x,
        y: c.y,
        theta: AT.theta,
    }));
    b.enter(Mode::Slew);
    let mut done = None;
    for k in 0..100 {
        if done.is_none() && b.cycle().0.slew_complete {
            done = Some(k);
        }
    }
    // 25 cycles of 4 ms, then the next guidance cycle (every fifth).
    let k = done.expect("the slew completed");
    assert!((25..=31).contains(&k), "{k}");
}

/// FDIR's isolations reach the estimator: a stuck RVDT's joint is carried on its rate, a
/// dead motor's arm (joint / 2) goes limp.
#[test]
fn isolations_reach_the_estimator() {
    let mut b = Bench::arl();
    b.see(AT, &[]);
    b.cycle();
    let isolate = |b: &mut Bench, i: Isolation| b.ctl.on_isolation(&i, &b.io.ctx());
    isolate(&mut b, Isolation::RvdtStuck { joint: 1 });
    assert_eq!(
        b.ctl.estimate().angle_from_rate,
        [false, true, false, false]
    );
    isolate(&mut b, Isolation::MotorDead { joint: 2 });
    assert_eq!(b.ctl.estimate().limp, [false, true]);
    isolate(&mut b, Isolation::MotorDead { joint: 1 });
    assert_eq!(b.ctl.estimate().limp, [true, true]);
    assert_eq!(
        b.ctl.estimate().motor_fit,
        [MotorFit::default(); JOINT_COUNT]
    );
}

/// Both grippers seated on the known object close the chain: the carry flies the object's
/// reference (held where it was taken) with the squeeze the ground set.
#[test]
fn a_carry_flies_the_object_with_the_squeeze_commanded() {
    use crate::dict::tlm::ref_flags::OBJECT;
    let mut cfg = GncConfig::new(ArlParams::representative());
    cfg.object = Some(crate::components::estimator::test_puck());
    let mut b = Bench::new(cfg);
    b.see(AT, &[]);
    b.cycle();
    b.enter(Mode::StationKeep);
    b.cycle();
    b.enter(Mode::Capture);
    for g in 0..2 {
        b.io.frame.grippers[g] = GripperSwitches {
            retracted: false,
            extended: true,
            engaged: true,
        };
    }
    b.cycle();
    assert!(b.ctl.telemetry().holding);
    b.enter(Mode::TwoArmCarry);
    b.command(GncCommand::SetSqueeze(3.0));
    for _ in 0..3 {
        b.cycle();
    }
    let t = *b.ctl.telemetry();
    let (pose, _) = b.ctl.estimate().object().unwrap();
    let want = t.object_desired.expect("the object's reference is flown");
    assert!((want.x - pose.x).abs() < 1e-6 && (want.theta - pose.z).abs() < 1e-6);
    // Moved 5 cm along the base's x over 1 s: half way, the reference flown is guidance's,
    // away from where the object is.
    b.command(GncCommand::MoveObject(crate::dict::cmd::ObjectMove {
        dx: 0.05,
        dy: 0.0,
        dtheta: 0.0,
        duration: 1.0,
    }));
    for _ in 0..125 {
        b.cycle();
    }
    let e = b.ctl.estimate();
    let r = b.ctl.guidance.sample_object(b.io.last(), e).unwrap();
    let flown = b.ctl.telemetry().object_desired.unwrap();
    assert_eq!((flown.x, flown.y, flown.theta), (r.p[0], r.p[1], r.p[2]));
    let (pose, _) = e.object().unwrap();
    assert!(
        libm::hypot(flown.x - pose.x, flown.y - pose.y) > 0.01,
        "{flown:?}"
    );
    let t = *b.ctl.telemetry();
    let want = flown;
    let hk = b.housekeeping();
    assert_ne!(hk.get(Point::RefFlags) as u8 & OBJECT, 0);
    assert_eq!(
        (
            hk.get(Point::ObjectRefX),
            hk.get(Point::ObjectRefY),
            hk.get(Point::ObjectRefTheta)
        ),
        (f32_of(want.x), f32_of(want.y), f32_of(want.theta))
    );
    assert!((t.arms.internal_force - 3.0).abs() < 1e-6, "{:?}", t.arms);
}

/// Parameters the model refuses make no controller, and the error says so and keeps the
/// model's reason as its source.
#[test]
fn a_bad_model_is_refused_with_its_reason() {
    let mut p = ArlParams::representative();
    p.base.mass = -1.0;
    let Err(e) = ArlGnc::new(GncConfig::new(p)) else {
        panic!("a negative base mass made a controller");
    };
    assert!(
        e.to_string()
            .starts_with("the robot parameters do not make a model: "),
        "{e}"
    );
    let source = core::error::Error::source(&e).expect("the model's error");
    assert!(e.to_string().ends_with(&source.to_string()), "{e}");
}
