use super::*;
use crate::base::hw::{GripperSwitches, VisionPacket};
use crate::base::time::Duration;

/// Parameters at their defaults, for the cycles the tests build.
static PARAMS: std::sync::LazyLock<Params> = std::sync::LazyLock::new(Params::new);

/// Calibration fine enough that quantisation is far below the figures tested.
const CAL: Calibration = Calibration {
    angle_rad_per_count: 1e-4,
    rate_rad_s_per_count: 1e-4,
    motor_nm_per_count: [1e-3; JOINT_COUNT],
    pressure_pa_per_count: 500.0,
    battery_v_per_count: 0.01,
};

/// A known trajectory of the free-floating robot, integrated with the model's own forward
/// dynamics (RK4 at 1 kHz) under a constant thrust and joint torques that swing the arms
/// about their starting angles (internal torques: the momenta do not see them): the truth
/// the synthesised sensor frames are read from.
struct Truth {
    robot: ArlRobot,
    q: V,
    u: V,
    t: f64,
    /// Torques held over the step instead of the swing (N·m), as a flight computer's DAC
    /// holds them; the dead joint's motor gives none of its own.
    held: Option<[f64; JOINT_COUNT]>,
    dead: Option<usize>,
}

impl Truth {
    fn new() -> Self {
        let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
        let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.0]);
        let u = V::from_column_slice(&[0.0, 0.0, 0.0, 0.05, -0.04, -0.03, 0.06, 0.0]);
        Self {
            robot,
            q,
            u,
            t: 0.0,
            held: None,
            dead: None,
        }
    }

    fn accel(&self, q: &V, u: &V, w: &Wrench, t: f64) -> V {
        let m = &self.robot.model;
        let k = Kinematics::new(m, q, u);
        let start = [-0.2, -1.2, 0.2, 1.2];
        let mut tau = V::zeros();
        for j in 0..JOINT_COUNT {
            let swing = 0.2 * libm::sin(0.7 * t + j as f64);
            tau[3 + j] = match self.held {
                Some(_) if self.dead == Some(j) => 0.0,
                Some(h) => h[j],
                None => 0.1 * swing - 0.3 * (q[3 + j] - start[j]) - 0.1 * u[3 + j],
            };
        }
        let f = rotate_by(q[2], &Vector2::new(w.fx, w.fy));
        let load = ExternalLoad {
            body: 0,
            point: k.origin[0],
            force: f,
            torque: w.tz,
        };
        dynamics::forward_dynamics(m, &k, &tau, &[load]).unwrap()
    }

    fn step(&mut self, dt: f64, w: &Wrench) {
        let (q, u, t) = (self.q, self.u, self.t);
        let h = dt / 2.0;
        let k1 = self.accel(&q, &u, w, t);
        let k2 = self.accel(&(q + u * h), &(u + k1 * h), w, t + h);
        let k3 = self.accel(&(q + (u + k1 * h) * h), &(u + k2 * h), w, t + h);
        let k4 = self.accel(&(q + (u + k2 * h) * dt), &(u + k3 * dt), w, t + dt);
        self.t += dt;
        self.q = q + (u * 6.0 + (k1 + k2 + k3) * dt) * (dt / 6.0);
        self.u = u + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
    }

    fn frame(&self, stamp: Instant) -> SensorFrame {
        SensorFrame {
            stamp,
            joint_angle_adc: core::array::from_fn(|j| {
                crate::base::hw::quantize_signed(self.q[3 + j] / CAL.angle_rad_per_count)
            }),
            joint_rate_adc: core::array::from_fn(|j| {
                crate::base::hw::quantize_signed(self.u[3 + j] / CAL.rate_rad_s_per_count)
            }),
            ..SensorFrame::default()
        }
    }
}

/// A cycle of 4 ms with no vision packet, thrust or torque.
fn quiet(now: Instant, frame: &SensorFrame) -> Cycle<'_> {
    Cycle {
        now,
        tick: 0,
        dt: 0.004,
        mode: Mode::Safe,
        params: &PARAMS,
        sensors: frame,
        calibration: &CAL,
        new_vision: false,
        last_thrust: Wrench::ZERO,
        last_torque: [0.0; JOINT_COUNT],
    }
}

fn estimator() -> Estimator {
    Estimator::new(EstimatorConfig {
        model: ArlParams::representative(),
        gains: VisionGains::DEFAULT,
        object: None,
    })
    .unwrap()
}

/// Flies `seconds` of a known trajectory with `thrust` (base frame), vision at 30 Hz,
/// `latency` s late, with `noise` m (and 3× that in rad) of deterministic noise. Returns
/// the worst base position error after the first 0.5 s and the final estimate.
fn fly(seconds: f64, thrust: Wrench, latency: f64, noise: f64) -> (f64, Estimator, Truth) {
    fly_told(seconds, thrust, thrust, latency, noise)
}

/// As [`fly`], with the truth thrusting `actual` while the estimator is told `told`.
fn fly_told(
    seconds: f64,
    actual: Wrench,
    told: Wrench,
    latency: f64,
    noise: f64,
) -> (f64, Estimator, Truth) {
    fly_at(seconds, actual, told, latency, noise, 30.0)
}

/// As [`fly_told`], with images at `rate` Hz.
fn fly_at(
    seconds: f64,
    actual: Wrench,
    told: Wrench,
    latency: f64,
    noise: f64,
    rate: f64,
) -> (f64, Estimator, Truth) {
    let mut truth = Truth::new();
    let mut est = estimator();
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
    let mut vision = VisionPacket::default();
    let mut pending: heapless::Deque<(f64, VisionPacket), 8> = heapless::Deque::new();
    let mut next_image = 0.0;
    let mut seen = 0;
    let mut worst: f64 = 0.0;
    let steps = (seconds * 1000.0) as u32;
    for k in 0..steps {
        let t = f64::from(k) * 1e-3;
        let now = Instant::EPOCH + Duration::from_micros(u64::from(k) * 1000);
        if t + 1e-9 >= next_image {
            let p = Pose2 {
                x: truth.q[0] + noise * rnd(),
                y: truth.q[1] + noise * rnd(),
                theta: truth.q[2] + 3.0 * noise * rnd(),
            };
            let _ = pending.push_back((
                next_image + latency,
                VisionPacket {
                    seq: 0,
                    stamp: now,
                    base: Some(p),
                    objects: [None; 2],
                },
            ));
            next_image += 1.0 / rate;
        }
        while pending.front().is_some_and(|(due, _)| *due <= t + 1e-9) {
            if let Some((_, mut p)) = pending.pop_front() {
                p.seq = vision.seq + 1;
                vision = p;
            }
        }
        // The fast group at 250 Hz; the thrust is constant, so last cycle's is this one's.
        let flying = est.estimate().initialized;
        if k % 4 == 0 {
            let mut frame = truth.frame(now);
            frame.vision = vision;
            let input = Cycle {
                now,
                tick: 0,
                dt: 0.004,
                mode: Mode::Safe,
                params: &PARAMS,
                sensors: &frame,
                calibration: &CAL,
                new_vision: vision.seq != seen,
                last_thrust: if flying { told } else { Wrench::ZERO },
                last_torque: [0.0; JOINT_COUNT],
            };
            seen = vision.seq;
            est.step(&input, &tracks);
            let e = est.estimate();
            if t >= 0.5 {
                worst = worst.max(libm::hypot(e.pose[0] - truth.q[0], e.pose[1] - truth.q[1]));
            }
        }
        // Thrust acts only once the estimator flies (as the flight software thrusts only
        // once healthy).
        truth.step(1e-3, &if flying { actual } else { Wrench::ZERO });
    }
    (worst, est, truth)
}

#[test]
fn dead_reckons_through_the_momenta_with_the_arms_moving() {
    // Noise-free, on time: the estimate follows a base driven by the arms' reaction and a
    // thrust. An image is matched to the fast cycle at or before it, up to 4 ms early: the
    // error that leaves is the base's speed times 4 ms (0.3 mm at the end's 8 cm/s).
    let thrust = Wrench::new(0.4, -0.2, 0.02);
    let (worst, est, truth) = fly(10.0, thrust, 0.0, 0.0);
    let speed = libm::hypot(truth.u[0], truth.u[1]);
    assert!(speed > 0.05, "the base should be moving: {speed}");
    assert!(worst < speed * 0.004 + 5e-5, "worst {worst} at {speed} m/s");
    let e = est.estimate();
    for i in 0..3 {
        assert!(
            (e.velocity[i] - truth.u[i]).abs() < 2e-4,
            "v{i}: {} vs {}",
            e.velocity[i],
            truth.u[i]
        );
    }
    // What the thrust should give is what it gave: nothing unmodelled.
    assert!(
        libm::hypot(e.unmodelled[0], e.unmodelled[1]) < 1e-3,
        "{:?}",
        e.unmodelled
    );
}

#[test]
fn late_noisy_vision_is_matched_against_its_own_instant() {
    let thrust = Wrench::new(0.4, -0.2, 0.02);
    let (worst, est, _) = fly(20.0, thrust, 0.033, 0.001);
    // 1 mm of noise per packet, 33 ms late, filtered: within 2 mm throughout.
    assert!(worst < 2e-3, "worst {worst}");
    assert!(est.estimate().innovation < 5e-3);
}

/// A camera twice as noisy as the gains' design (2 mm and 6 mrad, 1σ) is found so through
/// the innovations, under thrust and 33 ms late; one quieter than the design leaves the
/// gains alone.
#[test]
fn a_noisier_camera_is_found_in_the_innovations() {
    let thrust = Wrench::new(0.4, -0.2, 0.02);
    // The test's noise is uniform on ±a: σ = a/√3, the heading's three times that.
    let a = 2.0 * DESIGN_POSITION_NOISE * libm::sqrt(3.0);
    let (_, est, _) = fly(20.0, thrust, 0.033, a);
    let [p, h] = est.vision_noise();
    assert!((1.7..2.4).contains(&p), "position {p}");
    assert!((1.7..2.4).contains(&h), "heading {h}");
    let (_, est, _) = fly(20.0, thrust, 0.033, 0.001);
    assert_eq!(est.vision_noise(), [1.0, 1.0]);
}

/// The innovations' mean square is averaged over time, not over packets: a camera twice
/// as noisy as the design, seen at 10 Hz or at 30 Hz, is found as far in the same 5 s (one
/// averaging time; a mean square 1 − 1/e of the way would give √(1 + 3·0.63) = 1.70).
/// Measured: 1.55 at 10 Hz, 1.64 at 30 Hz; counting every packet as a 30 Hz one leaves
/// the 10 Hz monitor at 1.32.
#[test]
fn the_camera_noise_is_averaged_over_time_at_any_frame_rate() {
    let thrust = Wrench::new(0.4, -0.2, 0.02);
    let a = 2.0 * DESIGN_POSITION_NOISE * libm::sqrt(3.0);
    let found = |rate| {
        let (_, est, _) = fly_at(
            crate::components::noise::NOISE_TIME,
            thrust,
            thrust,
            0.033,
            a,
            rate,
        );
        est.vision_noise()[0]
    };
    let (slow, fast) = (found(10.0), found(30.0));
    assert!((1.5..1.9).contains(&fast), "30 Hz: {fast}");
    assert!((slow - fast).abs() < 0.12, "10 Hz: {slow}, 30 Hz: {fast}");
}

/// Motors sent nothing show nothing lost and no drive: an empty window is no evidence.
#[test]
fn motors_sent_nothing_show_nothing() {
    let (_, est, _) = fly(2.0, Wrench::new(0.4, -0.2, 0.02), 0.0, 0.0);
    assert!(est.estimate().initialized);
    assert_eq!(est.estimate().motor_fit, [MotorFit::default(); JOINT_COUNT]);
}

/// An arm FDIR disables is limp in the estimate from then on; an index past the arms
/// changes nothing.
#[test]
fn a_disabled_arm_is_limp_in_the_estimate() {
    let mut est = estimator();
    est.disable_arm(2);
    assert_eq!(est.estimate().limp, [false, false]);
    est.disable_arm(1);
    assert_eq!(est.estimate().limp, [false, true]);
    est.disable_arm(0);
    assert_eq!(est.estimate().limp, [true, true]);
}

/// A rate channel biased by two counts against a still joint: the RVDT residual is a leaky
/// sum that settles at the bias times its window (3 s), far below FDIR's stuck limit, and
/// does not grow on however long it runs.
#[test]
fn a_rate_bias_settles_in_the_rvdt_residual_at_the_window_s_worth() {
    let mut truth = Truth::new();
    truth.u = V::zeros();
    let mut est = estimator();
    let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
    let bias = 2.0 * CAL.rate_rad_s_per_count;
    for k in 0..10_000u64 {
        let now = Instant::EPOCH + Duration::from_micros(k * 4000);
        let mut frame = truth.frame(now);
        frame.joint_rate_adc[1] = frame.joint_rate_adc[1].saturating_add(2);
        let input = quiet(now, &frame);
        est.step(&input, &tracks);
    }
    // 40 s, thirteen windows: settled to within e^-13.
    let r = est.estimate().rvdt_residual;
    let want = -bias * RVDT_WINDOW;
    assert!((r[1] / want - 1.0).abs() < 1e-3, "{} against {want}", r[1]);
    assert_eq!([r[0], r[2], r[3]], [0.0; 3]);
}

/// Distrusting an RVDT moves its angle back by the residual once: a second call (FDIR
/// judging it again) and a joint index past the last change nothing.
#[test]
fn an_rvdt_is_distrusted_once() {
    let mut est = estimator();
    est.est.rvdt_residual[2] = 0.01;
    let q = est.estimate().q;
    est.distrust_rvdt(JOINT_COUNT);
    assert_eq!(est.estimate().q, q);
    assert_eq!(est.estimate().angle_from_rate, [false; JOINT_COUNT]);
    est.distrust_rvdt(2);
    est.distrust_rvdt(2);
    assert_eq!(est.estimate().q[2], q[2] - 0.01);
    assert_eq!(est.estimate().angle_from_rate, [false, false, true, false]);
}

#[test]
fn an_unmodelled_force_shows_as_unmodelled_acceleration() {
    // The truth thrusts 1 N more along the base's x than the estimator is told.
    let (_, est, truth) = fly_told(
        8.0,
        Wrench::new(1.4, -0.2, 0.0),
        Wrench::new(0.4, -0.2, 0.0),
        0.033,
        0.0,
    );
    let e = est.estimate();
    // 1 N on the whole robot, in the table frame: rotated by the heading.
    let want = rotate_by(truth.q[2], &Vector2::new(1.0 / e.total_mass, 0.0));
    let got = Vector2::new(e.unmodelled[0], e.unmodelled[1]);
    assert!(
        (got - want).norm() < 0.25 * want.norm(),
        "{got:?} vs {want:?}"
    );
    // And nothing like it when told the truth.
    let (_, est, _) = fly(8.0, Wrench::new(1.4, -0.2, 0.0), 0.033, 0.0);
    let u = est.estimate().unmodelled;
    assert!(libm::hypot(u[0], u[1]) < 0.05 * want.norm(), "{u:?}");
}

/// A joint's RVDT stuck while the arms swing: its residual grows past 0.02 rad while the
/// healthy joints' stay within noise; once distrusted, its angle follows the truth from the
/// rate channel.
#[test]
fn a_stuck_rvdt_shows_in_its_residual_and_the_rate_carries_the_angle() {
    let mut truth = Truth::new();
    let mut est = estimator();
    let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
    let stuck_from = 3000u32;
    let mut stuck_counts = 0i16;
    let mut detected = None;
    let mut healthy_worst: f64 = 0.0;
    let mut after_worst: f64 = 0.0;
    for k in 0..9000u32 {
        let now = Instant::EPOCH + Duration::from_micros(u64::from(k) * 1000);
        if k % 4 == 0 {
            let mut frame = truth.frame(now);
            if k < stuck_from {
                stuck_counts = frame.joint_angle_adc[1];
            } else {
                frame.joint_angle_adc[1] = stuck_counts;
            }
            let input = quiet(now, &frame);
            est.step(&input, &tracks);
            let e = est.estimate();
            for j in [0, 2, 3] {
                healthy_worst = healthy_worst.max(e.rvdt_residual[j].abs());
            }
            if k < stuck_from {
                healthy_worst = healthy_worst.max(e.rvdt_residual[1].abs());
            }
            if detected.is_none() && e.rvdt_residual[1].abs() > 0.02 {
                detected = Some(k);
                est.distrust_rvdt(1);
            }
            if detected.is_some() {
                after_worst = after_worst.max((est.estimate().q[1] - truth.q[4]).abs());
            }
        }
        truth.step(1e-3, &Wrench::ZERO);
    }
    let k = detected.expect("the stuck RVDT stood out");
    assert!(
        k - stuck_from < 1500,
        "detected {} ms after sticking",
        k - stuck_from
    );
    assert!(healthy_worst < 0.005, "healthy residual {healthy_worst}");
    assert!(est.estimate().angle_from_rate[1] && !est.estimate().angle_from_rate[0]);
    // The residual's leak loses a little of the disagreement before the switch, and the
    // rate's counts are 1e-4 rad/s.
    // Measured: detected 436 ms after sticking, the angle within 1.5 mrad afterwards.
    assert!(after_worst < 3e-3, "angle off by {after_worst}");
}

/// Motors driven hard enough to judge (0.3 N·m swings), held over each 4 ms cycle, with
/// white rate noise of 5 mrad/s RMS and the base seen by vision at 30 Hz. Joint 2's
/// amplifier dies at 3 s: its fit's lost share climbs through `MotorLostLimit`'s 0.5 within
/// 0.6 s and ends near 1; every other motor's stays near 0, before and after (the fault
/// does not spread to the joints it is coupled to, as it would in acceleration).
#[test]
fn a_dead_motor_shows_in_its_own_fit_and_no_other() {
    let mut truth = Truth::new();
    let mut est = estimator();
    let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let start = [-0.2, -1.2, 0.2, 1.2];
    let thrust = Wrench::new(0.3, -0.2, 0.01);
    let mut vision = VisionPacket::default();
    let mut sent = [0.0; JOINT_COUNT];
    let (mut healthy_worst, mut before_worst): (f64, f64) = (0.0, 0.0);
    // Samples of healthy motors, and those driven past FDIR's 0.02 N·m floor.
    let (mut samples, mut judged) = (0u32, 0u32);
    let mut crossed = None;
    let mut first_driven = None;
    // The torques sent in the last window's cycles, joint by joint.
    let mut last_window = std::collections::VecDeque::new();
    for k in 0..6000u32 {
        let t = f64::from(k) * 1e-3;
        let now = Instant::EPOCH + Duration::from_micros(u64::from(k) * 1000);
        if k % 33 == 0 {
            vision = VisionPacket {
                seq: vision.seq + 1,
                stamp: now,
                base: Some(Pose2 {
                    x: truth.q[0],
                    y: truth.q[1],
                    theta: truth.q[2],
                }),
                objects: [None; 2],
            };
        }
        if k == 3000 {
            truth.dead = Some(2);
        }
        let flying = est.estimate().initialized;
        if k % 4 == 0 {
            let mut frame = truth.frame(now);
            frame.vision = vision;
            for r in frame.joint_rate_adc.iter_mut() {
                let n = 5e-3 * libm::sqrt(3.0) * rnd() / CAL.rate_rad_s_per_count;
                *r = r.saturating_add(n as i16);
            }
            let input = Cycle {
                now,
                tick: 0,
                dt: 0.004,
                mode: Mode::Safe,
                params: &PARAMS,
                sensors: &frame,
                calibration: &CAL,
                new_vision: k % 33 < 4,
                last_thrust: if flying { thrust } else { Wrench::ZERO },
                last_torque: sent,
            };
            est.step(&input, &tracks);
            last_window.push_back(sent);
            if last_window.len() > (MOTOR_WINDOW / 0.004) as usize {
                last_window.pop_front();
            }
            let fit = est.estimate().motor_fit;
            if first_driven.is_none() && fit.iter().any(|f| f.drive > 0.0) {
                first_driven = Some(t);
            }
            if t >= 1.0 {
                for j in 0..JOINT_COUNT {
                    let driven = fit[j].drive >= 0.02;
                    if j != 2 || t < 3.0 {
                        samples += 1;
                        judged += u32::from(driven);
                    }
                    if j != 2 && driven {
                        healthy_worst = healthy_worst.max(fit[j].lost.abs());
                    } else if j == 2 && t < 3.0 {
                        before_worst = before_worst.max(fit[j].lost.abs());
                    }
                }
                if crossed.is_none() && fit[2].lost > 0.5 {
                    crossed = Some(t);
                }
            }
            sent = core::array::from_fn(|j| {
                let (q, u) = (truth.q[3 + j], truth.u[3 + j]);
                0.3 * libm::sin(2.0 * t + j as f64) - 1.0 * (q - start[j]) - 0.3 * u
            });
            truth.held = Some(sent);
        }
        truth.step(1e-3, &if flying { thrust } else { Wrench::ZERO });
    }
    let fit = est.estimate().motor_fit;
    let crossed = crossed.expect("the dead motor's share passed 0.5");
    std::println!(
        "crossed at {crossed:.3} s; healthy worst {healthy_worst:.4}, joint 2 before \
         {before_worst:.4}, judged {judged} of {samples}, end {fit:?}"
    );
    // The first vision fix at 0 s starts the estimator; the fit's first cycle is the next,
    // and nothing is reported driven until its window has run whole.
    let first_driven = first_driven.expect("driven");
    assert!(
        (0.5..0.51).contains(&first_driven),
        "first driven at {first_driven} s"
    );
    assert!(
        (3.0..3.6).contains(&crossed),
        "joint 2 judged at {crossed} s"
    );
    // White noise at 250 Hz is harsher than the plant's, band-limited to 30 Hz. Measured:
    // crossed 0.26 s after the fault, healthy shares within 0.11, joint 2's within 0.05
    // before it, every sample driven past the floor.
    assert!(
        healthy_worst < 0.2,
        "a healthy motor's share {healthy_worst}"
    );
    assert!(before_worst < 0.2, "joint 2's share before {before_worst}");
    assert!(judged > samples * 9 / 10, "judged {judged} of {samples}");
    assert!((fit[2].lost - 1.0).abs() < 0.05, "{:?}", fit[2]);
    // The drive is the RMS torque sent over the window: the fading sums weigh the last
    // 0.5 s as a boxcar over it would, for a command that changes over seconds. Measured:
    // 0.93 to 1.04 of the boxcar's RMS.
    for j in 0..JOINT_COUNT {
        let n = last_window.len() as f64;
        let rms = libm::sqrt(last_window.iter().map(|t| t[j] * t[j]).sum::<f64>() / n);
        assert!(
            (fit[j].drive / rms - 1.0).abs() < 0.1,
            "joint {j}: drive {} against an RMS of {rms} N·m",
            fit[j].drive
        );
    }
    // A cycle with no time since the last tells nothing of the motors: the fit starts over.
    let now = Instant::EPOCH + Duration::from_secs(6);
    let mut frame = truth.frame(now);
    frame.vision = vision;
    let input = Cycle {
        now,
        tick: 0,
        dt: 0.0,
        mode: Mode::Safe,
        params: &PARAMS,
        sensors: &frame,
        calibration: &CAL,
        new_vision: false,
        last_thrust: thrust,
        last_torque: sent,
    };
    est.step(&input, &tracks);
    assert_eq!(est.estimate().motor_fit, [MotorFit::default(); JOINT_COUNT]);
}

fn switches(engaged: [bool; 2]) -> SensorFrame {
    let mut f = Truth::new().frame(Instant::EPOCH);
    for g in 0..2 {
        f.grippers[g] = GripperSwitches {
            retracted: false,
            extended: true,
            engaged: engaged[g],
        };
    }
    f.vision = VisionPacket {
        seq: 1,
        stamp: Instant::EPOCH,
        base: Some(Pose2::default()),
        objects: [None; 2],
    };
    f
}

/// A quiet cycle `k` (4 ms each) with the seat switches `engaged`, the first one with the
/// base's fix: its grasp change, the kinematics checked fresh after it.
fn seat_cycle(
    e: &mut Estimator,
    engaged: [bool; 2],
    k: u64,
    tracks: &Tracks,
) -> Option<GraspChange> {
    let frame = switches(engaged);
    let mut input = quiet(Instant::EPOCH + Duration::from_millis(4 * k), &frame);
    input.new_vision = k == 0;
    let change = e.step(&input, tracks);
    kinematics_are_fresh(e, k);
    change
}

/// What the controller reads after cycle `k` is the kinematics of the model as it now is.
fn kinematics_are_fresh(e: &Estimator, k: u64) {
    let est = e.estimate();
    let (q, u) = est.state();
    let fresh = Kinematics::new(&est.robot.model, &q, &u);
    let n = est.robot.model.n_bodies();
    assert_eq!(est.kin.n_bodies(), n, "cycle {k}");
    assert_eq!(est.kin.com[..n], fresh.com[..n], "cycle {k}");
    assert_eq!(est.kin.omega[..n], fresh.omega[..n], "cycle {k}");
}

/// The model follows the seat switches through every configuration, a two-cup object held
/// by one gripper included, and the momenta are recounted at each change.
#[test]
fn model_follows_the_grippers() {
    let mut est = Estimator::new(EstimatorConfig {
        model: ArlParams::representative(),
        gains: VisionGains::DEFAULT,
        object: Some(test_puck()),
    })
    .unwrap();
    let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
    let step = |e: &mut Estimator, engaged: [bool; 2], k: u64| {
        let change = seat_cycle(e, engaged, k, &tracks);
        (change, e.estimate().robot.configuration())
    };
    use Configuration::*;
    assert_eq!(step(&mut est, [false, false], 0), (None, FreeFlying));
    let m0 = est.estimate().total_mass;
    // Gripper 1 alone on a two-cup object: one arm holds it on its pin.
    assert_eq!(
        step(&mut est, [false, true], 1),
        (
            Some(GraspChange::Took(OneArmHolding { arm: 1 })),
            OneArmHolding { arm: 1 }
        )
    );
    assert!((est.estimate().robot.model.total_mass() - m0 - 4.0).abs() < 1e-12);
    assert_eq!(
        step(&mut est, [false, true], 2),
        (None, OneArmHolding { arm: 1 })
    );
    // The other seats: the chain closes, cut at gripper 0.
    assert_eq!(
        step(&mut est, [true, true], 3),
        (
            Some(GraspChange::Took(TwoArmHolding { first: 1 })),
            TwoArmHolding { first: 1 }
        )
    );
    assert_eq!(
        step(&mut est, [true, true], 4),
        (None, TwoArmHolding { first: 1 })
    );
    // Gripper 0 lets go: arm 1 still holds.
    assert_eq!(
        step(&mut est, [false, true], 4),
        (
            Some(GraspChange::LetGo(OneArmHolding { arm: 1 })),
            OneArmHolding { arm: 1 }
        )
    );
    // Both seat again, then the tree's arm (1) lets go: freed, then taken by arm 0 alone.
    step(&mut est, [true, true], 5);
    assert_eq!(
        step(&mut est, [true, false], 6),
        (Some(GraspChange::LetGo(FreeFlying)), FreeFlying)
    );
    assert_eq!(
        step(&mut est, [true, false], 7),
        (
            Some(GraspChange::Took(OneArmHolding { arm: 0 })),
            OneArmHolding { arm: 0 }
        )
    );
    assert_eq!(
        step(&mut est, [false, false], 8),
        (Some(GraspChange::LetGo(FreeFlying)), FreeFlying)
    );
    assert!((est.estimate().robot.model.total_mass() - m0).abs() < 1e-12);
    // Both at once: closed chain on arm 0 directly.
    assert_eq!(
        step(&mut est, [true, true], 9),
        (
            Some(GraspChange::Took(TwoArmHolding { first: 0 })),
            TwoArmHolding { first: 0 }
        )
    );
}

/// One gripper seating on a two-cup object takes the cup the track puts on its tip, and
/// while one arm holds, the object's angle on the pin is the track's heading less the
/// forearm's, cycle by cycle, in the kinematics the controller reads too.
#[test]
fn one_arm_takes_the_cup_on_its_tip_and_follows_the_track() {
    let mut est = Estimator::new(EstimatorConfig {
        model: ArlParams::representative(),
        gains: VisionGains::DEFAULT,
        object: Some(test_puck()),
    })
    .unwrap();
    let object = test_puck();
    let step = seat_cycle;
    step(&mut est, [false, false], 0, &[None; 2]);
    // Cup 1 on arm 1's tip, the object turned by `theta`.
    let tip = est.estimate().tip(1);
    let track = |theta: f64| {
        let c = rotate_by(theta, &object.params.cups[1]);
        crate::components::tracker::Track {
            id: 0,
            pose: Pose2 {
                x: tip.x - c.x,
                y: tip.y - c.y,
                theta,
            },
            velocity: [0.0, 0.0, 0.2],
            seen: Instant::EPOCH,
        }
    };
    let change = step(&mut est, [false, true], 1, &[Some(track(0.3)), None]);
    assert_eq!(
        change,
        Some(GraspChange::Took(Configuration::OneArmHolding { arm: 1 }))
    );
    assert_eq!(est.estimate().robot.first_grasp(), Some((1, 1)));
    for (k, theta) in [(1, 0.3), (2, 0.5), (3, -0.4)] {
        if k > 1 {
            assert_eq!(
                step(&mut est, [false, true], k, &[Some(track(theta)), None]),
                None
            );
        }
        let e = est.estimate();
        let forearm = e.robot.links[1][1];
        let want = wrap_angle(theta - e.kin.angle[forearm]);
        assert!(
            (e.object_q - want).abs() < 1e-12,
            "{k}: {} vs {want}",
            e.object_q
        );
        assert!((e.object_u - (0.2 - e.kin.omega[forearm])).abs() < 1e-12);
    }
}

/// The recount keeps the base velocity: taking the object changes the momenta, not the
/// motion the base is estimated to have.
#[test]
fn a_grasp_recounts_the_momenta_not_the_velocity() {
    let mut est = Estimator::new(EstimatorConfig {
        model: ArlParams::representative(),
        gains: VisionGains::DEFAULT,
        object: Some(test_puck()),
    })
    .unwrap();
    let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
    let mut frame = switches([false, false]);
    fn input(frame: &SensorFrame, k: u64) -> Cycle<'_> {
        Cycle {
            now: Instant::EPOCH + Duration::from_millis(4 * k),
            tick: 0,
            dt: 0.004,
            mode: Mode::Safe,
            params: &PARAMS,
            sensors: frame,
            calibration: &CAL,
            new_vision: k == 0,
            last_thrust: Wrench::new(0.5, 0.0, 0.0),
            last_torque: [0.0; JOINT_COUNT],
        }
    }
    for k in 0..50 {
        est.step(&input(&frame, k), &tracks);
    }
    let v = est.estimate().velocity;
    frame.grippers[0].engaged = true;
    frame.grippers[1].engaged = true;
    est.step(&input(&frame, 50), &tracks);
    let after = est.estimate();
    assert!(matches!(
        after.robot.configuration(),
        Configuration::TwoArmHolding { .. }
    ));
    // One cycle of thrust on the heavier robot, nothing more.
    for i in 0..2 {
        assert!(
            (after.velocity[i] - v[i]).abs() < 0.5 * 0.004 / 40.0 + 1e-9,
            "{i}"
        );
    }
}

/// The base pose read back as a `Pose2`, and the system's inertia about its centre of mass
/// against the mass matrix (a second algorithm): the arms locked and the base moving at
/// (v, ω), the kinetic energy uᵀMu/2 is m|v_com|²/2 + Iω²/2.
#[test]
fn pose2_and_the_system_inertia_against_the_mass_matrix() {
    let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
    let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.0]);
    let w = 0.3;
    let u = V::from_column_slice(&[0.02, -0.01, w, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let est = Estimate::at_state(robot, &q, &u);
    assert_eq!(
        est.pose2(),
        Pose2 {
            x: 0.1,
            y: -0.2,
            theta: 0.3
        }
    );
    let mm = dynamics::mass_matrix(&est.robot.model, &est.kin);
    let twice_t = u.dot(&(mm * u));
    let vc = est.kin.system_com_velocity;
    let inertia = (twice_t - est.total_mass * vc.norm_squared()) / (w * w);
    assert!(inertia > 0.1, "{inertia}");
    assert!(
        (est.system_inertia() - inertia).abs() < 1e-9 * inertia,
        "{} {inertia}",
        est.system_inertia()
    );
}

/// One fast cycle of 4 ms on frame `f` with a new sighting, no thrust and no torque sent.
fn sighted(f: &SensorFrame) -> Cycle<'_> {
    Cycle {
        now: f.stamp,
        tick: 0,
        dt: 0.004,
        mode: Mode::Safe,
        params: &PARAMS,
        sensors: f,
        calibration: &CAL,
        new_vision: true,
        last_thrust: Wrench::default(),
        last_torque: [0.0; JOINT_COUNT],
    }
}

/// A base sighting stamped no later than the one before has no interval of its own: the
/// velocity correction takes vision's nominal 1/30 s, g e / (1/30 s) on each axis
/// (0.02 · 1 mm · 30, 0.02 · −2 mm · 30, 0.01 · 3 mrad · 30, each gain as the camera-noise
/// monitor scaled it); the momentum it adds, over
/// that period and averaged over 1 s (a share of 1/30), is the unmodelled force and torque.
/// The correction moves the recorded past with it.
#[test]
fn a_sighting_with_no_interval_takes_the_nominal_period() {
    let mut est = estimator();
    let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
    let mut frame = Truth::new().frame(Instant::EPOCH);
    let input = |frame: &SensorFrame, k: u64| {
        let mut f = *frame;
        f.stamp = Instant::EPOCH + Duration::from_millis(4 * k);
        f
    };
    let sighting = |p: [f64; 3]| VisionPacket {
        seq: 1,
        stamp: Instant::EPOCH,
        base: Some(Pose2 {
            x: p[0],
            y: p[1],
            theta: p[2],
        }),
        objects: [None; 2],
    };
    let mut before = [0.0; 3];
    for (k, p) in [(0, [0.0; 3]), (1, [0.001, -0.002, 0.003])] {
        frame.vision = sighting(p);
        let f = input(&frame, k);
        est.step(&sighted(&f), &tracks);
        if k == 0 {
            assert_eq!(est.estimate().velocity, [0.0; 3]);
            before = est.estimate().momentum;
        }
    }
    let e = est.estimate();
    let g = VisionGains::DEFAULT;
    // The rate gains as the noise monitor left them after this innovation (β / k).
    let [kp, kh] = est.vision_noise();
    assert!(kp >= 1.0 && kh >= 1.0);
    let want = [
        g.velocity * 0.001 * 30.0 / kp,
        g.velocity * -0.002 * 30.0 / kp,
        g.rate * 0.003 * 30.0 / kh,
    ];
    for i in 0..3 {
        assert!(
            (e.velocity[i] - want[i]).abs() < 1e-9,
            "{i}: {:?}",
            e.velocity
        );
    }
    let dm: [f64; 3] = core::array::from_fn(|i| e.momentum[i] - before[i]);
    assert!(dm.iter().all(|d| d.abs() > 1e-6), "{dm:?}");
    for i in 0..2 {
        let want = dm[i] / e.total_mass;
        assert!((e.unmodelled[i] - want).abs() < 1e-9 * want.abs(), "{i}");
    }
    assert!((e.unmodelled_torque - dm[2]).abs() < 1e-9 * dm[2].abs());
    // The correction moved the recorded past with the estimate: the same sighting again,
    // of the same instant, finds the past g_p of the way there (0.15 / √k as the noise
    // monitor scaled it).
    let z = libm::hypot(0.001, 0.002);
    assert!((e.innovation - z).abs() < 1e-12, "{}", e.innovation);
    let f = input(&frame, 2);
    est.step(&sighted(&f), &tracks);
    let innovation = est.estimate().innovation;
    let moved = g.position / libm::sqrt(kp);
    assert!(
        (innovation - (1.0 - moved) * z).abs() < 1e-12,
        "{innovation}"
    );
}

/// A sighting after a dropout longer than the averaging time (1.5 s against 1 s) is the
/// whole of the unmodelled figure: the momentum its correction adds, over its own 1.5 s.
#[test]
fn a_sighting_after_a_long_dropout_replaces_the_unmodelled_figure() {
    let mut est = estimator();
    let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
    let mut frame = Truth::new().frame(Instant::EPOCH);
    let mut before = [0.0; 3];
    for (ms, p) in [(0, [0.0; 3]), (1500, [0.001, -0.002, 0.003])] {
        let at = Instant::EPOCH + Duration::from_millis(ms);
        frame.stamp = at;
        frame.vision = VisionPacket {
            seq: 1 + ms as u32,
            stamp: at,
            base: Some(Pose2 {
                x: p[0],
                y: p[1],
                theta: p[2],
            }),
            objects: [None; 2],
        };
        est.step(&sighted(&frame), &tracks);
        if ms == 0 {
            before = est.estimate().momentum;
        }
    }
    let e = est.estimate();
    let dm: [f64; 3] = core::array::from_fn(|i| e.momentum[i] - before[i]);
    assert!(dm.iter().all(|d| d.abs() > 1e-6), "{dm:?}");
    for i in 0..2 {
        let want = dm[i] / (e.total_mass * 1.5);
        assert!((e.unmodelled[i] - want).abs() < 1e-9 * want.abs(), "{i}");
    }
    let want = dm[2] / 1.5;
    assert!((e.unmodelled_torque - want).abs() < 1e-9 * want.abs());
}

/// A torque nobody commanded (0.05 N·m more than the estimator is told) shows as the
/// unmodelled torque, the rate of the angular momentum the corrections add; told the
/// truth, it shows nothing like it.
#[test]
fn an_unmodelled_torque_shows_as_unmodelled_torque() {
    let told = Wrench::new(0.4, -0.2, 0.02);
    let actual = Wrench::new(0.4, -0.2, 0.07);
    let (_, est, _) = fly_told(8.0, actual, told, 0.033, 0.0);
    // Measured: 0.0499 N·m, and −7e-5 told the truth.
    let t = est.estimate().unmodelled_torque;
    assert!((t - 0.05).abs() < 0.1 * 0.05, "{t}");
    let (_, est, _) = fly(8.0, actual, 0.033, 0.0);
    let t = est.estimate().unmodelled_torque;
    assert!(t.abs() < 0.01 * 0.05, "{t}");
}

/// Both grippers seating at once close the chain with the object laid along the tips: the
/// line from the first tip (its pinned cup) to the cut cup is parallel to the line between
/// the tips, and the object turns at the rate that line turns, (d × ḋ) / |d|².
#[test]
fn a_chain_closed_by_both_tips_lies_along_them() {
    // Untracked, arm 0 takes cup 0; with a track putting cup 1 on tip 0, cup 1.
    for first_cup in [0, 1] {
        let mut est = Estimator::new(EstimatorConfig {
            model: ArlParams::representative(),
            gains: VisionGains::DEFAULT,
            object: Some(test_puck()),
        })
        .unwrap();
        let mut tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
        for (k, engaged) in [(0, [false, false]), (1, [true, true])] {
            if k == 1 && first_cup == 1 {
                let tip = est.estimate().tip(0);
                let c = test_puck().params.cups[1];
                tracks[0] = Some(crate::components::tracker::Track {
                    id: 0,
                    pose: Pose2 {
                        x: tip.x - c.x,
                        y: tip.y - c.y,
                        theta: 0.0,
                    },
                    velocity: [0.0; 3],
                    seen: Instant::EPOCH,
                });
            }
            let mut frame = switches(engaged);
            // The base turned, so that the tips' line is along neither axis.
            frame.vision.base = Some(Pose2 {
                x: 0.0,
                y: 0.0,
                theta: 0.3,
            });
            let input = Cycle {
                now: Instant::EPOCH + Duration::from_millis(4 * k),
                tick: 0,
                dt: 0.004,
                mode: Mode::Safe,
                params: &PARAMS,
                sensors: &frame,
                calibration: &CAL,
                new_vision: k == 0,
                last_thrust: Wrench::ZERO,
                last_torque: [0.0; JOINT_COUNT],
            };
            est.step(&input, &tracks);
        }
        let e = est.estimate();
        assert_eq!(
            e.robot.configuration(),
            Configuration::TwoArmHolding { first: 0 }
        );
        assert_eq!(e.robot.first_grasp(), Some((0, first_cup)));
        let m = &e.robot.model;
        let cut = e.robot.chain_cut().unwrap();
        let cup = e.kin.point_position(m, cut.object_cup).unwrap();
        let (a, b) = (e.tip(0), e.tip(1));
        let (va, vb) = (e.tip_velocity(0), e.tip_velocity(1));
        let (d, r) = (b - a, cup - a);
        let cross = d.x * r.y - d.y * r.x;
        assert!(cross.abs() < 1e-9 * d.norm() * r.norm(), "{d:?} {r:?}");
        assert!(d.dot(&r) > 0.0);
        let dd = vb - va;
        let line_rate = (d.x * dd.y - d.y * dd.x) / d.norm_squared();
        assert!(line_rate.abs() > 1e-3, "{line_rate}");
        let (_, rate) = e.object().unwrap();
        assert!(
            (rate[2] - line_rate).abs() < 1e-9,
            "{} {line_rate}",
            rate[2]
        );
    }
}

/// The nearer cup by the track: the object placed with cup 1 (then cup 0) exactly on a
/// tip, at any heading, picks that cup for that tip; untracked, cup 0.
#[test]
fn the_nearer_cup_by_the_track() {
    let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
    let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.0]);
    let est = Estimate::at_state(robot, &q, &V::zeros());
    let object = test_puck();
    // Either tip, the object at several headings.
    for arm in [0, 1] {
        let tip = est.tip(arm);
        for theta in [0.0, 1.0, 2.5, -2.0] {
            let on_tip = |cup: usize| {
                let c = rotate_by(theta, &object.params.cups[cup]);
                crate::components::tracker::Track {
                    id: 0,
                    pose: Pose2 {
                        x: tip.x - c.x,
                        y: tip.y - c.y,
                        theta,
                    },
                    velocity: [0.0; 3],
                    seen: Instant::EPOCH,
                }
            };
            for cup in [0, 1] {
                assert_eq!(
                    nearer_cup(&est, &object, &[Some(on_tip(cup)), None], arm),
                    cup,
                    "arm {arm}, heading {theta}"
                );
            }
        }
    }
    assert_eq!(nearer_cup(&est, &object, &[None, None], 0), 0);
}

/// With an object on one pin the momenta count every speed of the model: the base's, the
/// four joints' and the pin's. Their linear part is the mass matrix's base rows times the
/// speeds; the base velocity read back from the momenta is the one they came from.
#[test]
fn the_momenta_count_the_joints_and_the_pin_of_a_held_object() {
    let mut robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
    robot.grasp(0, 0, &test_puck().params).unwrap();
    let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.4]);
    let u = V::from_column_slice(&[0.02, -0.01, 0.05, 0.1, -0.2, 0.15, 0.3, -0.25]);
    let mut est = Estimate::at_state(robot, &q, &u);
    let v = [u[0], u[1], u[2]];
    let p = est.momentum_for(v).unwrap();
    let pm = dynamics::mass_matrix(&est.robot.model, &est.kin) * u;
    for r in 0..2 {
        assert!(
            (p[r] - pm[r]).abs() < 1e-12,
            "row {r}: {} vs {}",
            p[r],
            pm[r]
        );
    }
    // The pin's speed counts: without it the momentum is another.
    let mut still = u;
    still[OBJECT_COORDINATE] = 0.0;
    let pm_still = dynamics::mass_matrix(&est.robot.model, &est.kin) * still;
    assert!((pm_still[0] - pm[0]).abs() + (pm_still[1] - pm[1]).abs() > 1e-4);
    est.momentum = p;
    let back = est.base_velocity_from_momentum().unwrap();
    for k in 0..3 {
        assert!((back[k] - v[k]).abs() < 1e-12, "{back:?} vs {v:?}");
    }
}

/// The jets' force (base frame) accelerates the whole robot's mass (the mass matrix's
/// translational entry), turned into the table frame by the heading.
#[test]
fn thrust_accelerates_the_whole_robot_in_the_table_frame() {
    let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
    let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.0]);
    let est = Estimate::at_state(robot, &q, &V::zeros());
    let mass = dynamics::mass_matrix(&est.robot.model, &est.kin)[(0, 0)];
    let a = est.thrust_acceleration(&Wrench::new(2.0, -1.0, 0.3));
    let (c, s) = (libm::cos(0.3), libm::sin(0.3));
    let want = [(2.0 * c + s) / mass, (2.0 * s - c) / mass];
    assert!(
        (a[0] - want[0]).abs() < 1e-12 && (a[1] - want[1]).abs() < 1e-12,
        "{a:?} vs {want:?}"
    );
}
