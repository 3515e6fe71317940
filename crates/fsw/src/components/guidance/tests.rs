use super::*;
use crate::components::estimator::OBJECT_COORDINATE;
use crate::components::modes::Cause;
use crate::components::tracker::Track;
use dynamics::arl::{ARL_CAPACITY, ArlParams, ArlRobot, ObjectParams};
use dynamics::{BaseJoint, Inertial, SVector};

type V = SVector<f64, ARL_CAPACITY>;

fn at(s: f64) -> Instant {
    Instant::EPOCH + Duration::from_secs_f64(s).unwrap()
}

fn bar() -> KnownObject {
    KnownObject {
        params: ObjectParams {
            inertial: Inertial {
                mass: 4.0,
                com: Vector2::zeros(),
                inertia: 0.065,
            },
            cups: [Vector2::new(-0.098, 0.146), Vector2::new(0.002, -0.176)],
        },
        cups: 2,
    }
}

/// The robot standing at `base` with the laboratory's arm angles.
fn robot_at(base: [f64; 3]) -> Estimate {
    let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
    let q = V::from_column_slice(&[base[0], base[1], base[2], -0.2, -1.2, 0.2, 1.2, 0.0]);
    Estimate::at_state(robot, &q, &V::zeros())
}

fn guidance(object: Option<KnownObject>) -> Guidance {
    Guidance::new(GuidanceConfig {
        object,
        ..GuidanceConfig::DEFAULT
    })
}

fn go(g: &mut Guidance, from: Mode, to: Mode, now: Instant, est: &Estimate, tracks: &Tracks) {
    g.on_transition(
        &Transition {
            from,
            to,
            cause: Cause::Commanded,
        },
        now,
        est,
        tracks,
    );
}

/// Guidance for `object` that went from Idle to station keeping at 0 s, its station point
/// where `est` stands.
fn keeping(object: Option<KnownObject>, est: &Estimate, tracks: &Tracks) -> Guidance {
    keeping_at(object, est.pose2(), est, tracks)
}

/// As [`keeping`], the station point `station`.
fn keeping_at(
    object: Option<KnownObject>,
    station: Pose2,
    est: &Estimate,
    tracks: &Tracks,
) -> Guidance {
    let mut g = guidance(object);
    g.set_station_point(station, at(0.0), est);
    go(&mut g, Mode::Idle, Mode::StationKeep, at(0.0), est, tracks);
    g
}

/// Guidance for the bar that went to Capture at `t` s from station keeping ([`keeping`]),
/// and its capture plan.
fn capturing(est: &Estimate, tracks: &Tracks, t: f64) -> (Guidance, CapturePlan) {
    let mut g = keeping(Some(bar()), est, tracks);
    go(&mut g, Mode::StationKeep, Mode::Capture, at(t), est, tracks);
    let Phase::Capture(plan) = g.phase else {
        panic!("not capturing")
    };
    (g, plan)
}

/// A bar drifting at a constant velocity, its track exact (or off by `noise` m).
fn bar_track(t: f64, noise: f64) -> Tracks {
    let v = [-0.01, -0.015, 0.002];
    let wobble = noise * libm::sin(37.0 * t);
    [
        Some(Track {
            id: 0,
            pose: Pose2 {
                x: 1.0 + v[0] * t + wobble,
                y: 1.2 + v[1] * t - wobble,
                theta: v[2] * t,
            },
            velocity: v,
            seen: at(t),
        }),
        None,
    ]
}

/// A limp arm takes no cup: of a two-cup bar the healthy tip takes the cup nearer to where
/// it is held, whichever that is, and of a one-cup object the only cup, even when the limp
/// tip is the nearer; with both arms limp no tip takes any; with none, the pairing is the
/// two-arm one.
#[test]
fn a_limp_arm_takes_no_cup() {
    // The base placed so that tip 0 is on cup 0 (and tip 1 near cup 1).
    let tracks = bar_track(0.0, 0.0);
    let cup0 = tracks[0].unwrap().point(&bar().params.cups[0]);
    let off = cup0 - robot_at([0.3, 1.0, 0.0]).tip(0);
    let mut est = robot_at([0.3 + off.x, 1.0 + off.y, 0.0]);
    let held = core::array::from_fn(|a| est.tip_in_base_frame(a));
    let g = guidance(Some(bar()));
    let track = tracks[0].unwrap();
    let tip_at = |est: &Estimate, a: usize| est.tip(a);
    let nearer = |est: &Estimate, a: usize| {
        let d = |c: usize| (track.point(&bar().params.cups[c]) - tip_at(est, a)).norm();
        usize::from(d(1) < d(0))
    };
    let both = g.capture_pairing(&est, &tracks, &held);
    assert!(both[0].is_some() && both[1].is_some(), "{both:?}");
    for limp in [0, 1] {
        est.limp = [limp == 0, limp == 1];
        let healthy = 1 - limp;
        let cups = g.capture_pairing(&est, &tracks, &held);
        assert_eq!(cups[limp], None, "limp {limp}");
        assert_eq!(cups[healthy], Some(nearer(&est, healthy)), "limp {limp}");
    }
    // The two tips prefer different cups here, so the check above tells them apart.
    assert_ne!(nearer(&est, 0), nearer(&est, 1));
    let one_cup = KnownObject { cups: 1, ..bar() };
    let g = guidance(Some(one_cup));
    for limp in [0, 1] {
        est.limp = [limp == 0, limp == 1];
        let cups = g.capture_pairing(&est, &tracks, &held);
        assert_eq!(cups[limp], None);
        assert_eq!(cups[1 - limp], Some(0));
    }
    est.limp = [true, true];
    assert_eq!(g.capture_pairing(&est, &tracks, &held), [None, None]);
}

fn base_ref(g: &Guidance, t: f64, est: &Estimate) -> Ref3 {
    g.sample(at(t), est).base.unwrap().r
}

/// The references sampled just before a re-plan at `t` and at `t` after it agree in
/// position, velocity and acceleration.
fn continuous(before: &References, after: &References, tol: f64) -> Result<(), &'static str> {
    let same = |a: &Ref3, b: &Ref3| {
        (a.p - b.p).norm() <= tol && (a.v - b.v).norm() <= tol && (a.a - b.a).norm() <= tol
    };
    if let (Some(a), Some(b)) = (before.base, after.base)
        && a.point == b.point
        && !same(&a.r, &b.r)
    {
        return Err("base");
    }
    for k in 0..2 {
        if let (Some(a), Some(b)) = (before.tips[k], after.tips[k])
            && !same(&a, &b)
        {
            return Err("tip");
        }
    }
    if let (Some(a), Some(b)) = (before.object, after.object)
        && !same(&a, &b)
    {
        return Err("object");
    }
    Ok(())
}

/// Capture: the approach, re-planned every 20 ms as the track moves (here with a 2 mm
/// wobble the real track does not have), stays continuous at every re-plan, within the
/// plan's acceleration limit, and arrives on the intercept with the target's velocity.
#[test]
fn capture_approach_arrives_with_the_targets_velocity_within_limits() {
    for noise in [0.0, 0.002] {
        let est = robot_at([0.1, -0.2, 0.3]);
        let mut g = guidance(Some(bar()));
        g.set_station_point(est.pose2(), at(0.0), &est);
        go(
            &mut g,
            Mode::Idle,
            Mode::StationKeep,
            at(0.0),
            &est,
            &bar_track(0.0, noise),
        );
        let t0 = 1.0;
        go(
            &mut g,
            Mode::StationKeep,
            Mode::Capture,
            at(t0),
            &est,
            &bar_track(t0, noise),
        );
        let Phase::Capture(plan) = g.phase else {
            panic!("not capturing")
        };
        // The cups are out of reach: no tip reaches yet.
        assert_eq!(plan.reach, [None; 2]);
        // The approach takes as long as a minimum-jerk move of its length at the plan's
        // acceleration limit (5.77 d / T² at its peak).
        let arrival = plan.arrival.expect("an approach").seconds_since(at(0.0));
        let (p, _) = g.intercept(&plan, &est, &bar_track(t0, noise)).unwrap();
        let d = libm::hypot(p.x - est.pose[0], p.y - est.pose[1]);
        let want = libm::sqrt(5.77 * d / BASE_ACCEL);
        assert!(want > CAPTURE_MIN_DURATION && d > 0.5, "{want} s for {d} m");
        assert!((arrival - t0 - want).abs() < 1e-6, "{arrival} vs {want}");
        let mut peak: f64 = 0.0;
        let mut on_arrival = None;
        let mut k = 0u32;
        loop {
            // The medium group's 20 ms, the fast group's 4 ms, on the integer grid.
            let t = t0 + f64::from(k) * 0.004;
            if t > arrival + 3.0 {
                break;
            }
            if k.is_multiple_of(5) {
                let before = g.sample(at(t), &est);
                g.step(at(t), &est, &bar_track(t, noise));
                let after = g.sample(at(t), &est);
                assert_eq!(continuous(&before, &after, 1e-9), Ok(()), "re-plan at {t}");
            }
            let r = base_ref(&g, t, &est);
            peak = peak.max(libm::hypot(r.a[0], r.a[1]));
            if on_arrival.is_none() && t >= arrival {
                on_arrival = Some((t, r));
            }
            k += 1;
        }
        // Arrival: on the intercept, at the target's velocity.
        let (t, r) = on_arrival.unwrap();
        let (p, v) = g.intercept(&plan, &est, &bar_track(t, noise)).unwrap();
        let tol = if noise == 0.0 { 1e-6 } else { 3.0 * noise };
        assert!(
            libm::hypot(r.p[0] - p.x, r.p[1] - p.y) < tol,
            "{:?} vs {p:?}",
            r.p
        );
        assert!(
            libm::hypot(r.v[0] - v.x, r.v[1] - v.y) < 1e-6 + 0.1 * noise,
            "{:?} vs {v:?}",
            r.v
        );
        // The jets give four times the plan's limit; the plan keeps to it, re-plans and all.
        let limit = if noise == 0.0 { 1.05 } else { 1.5 } * BASE_ACCEL;
        assert!(peak <= limit, "peak {peak} m/s² with {noise} m of noise");
    }
}

/// A cup within reach draws its tip onto it, arriving at the planned time on the cup's
/// motion, within the tips' acceleration limit; a cup that gets away lets the tip go back.
#[test]
fn reach_draws_the_tip_onto_its_cup_and_lets_go_of_one_that_gets_away() {
    let est = robot_at([0.1, -0.2, 0.3]);
    // Put the bar where its cups sit 5 cm from the held tips: cup pairing then reach.
    let mut g = guidance(Some(bar()));
    let held = [est.tip_in_base_frame(0), est.tip_in_base_frame(1)];
    let plan = CapturePlan {
        cups: [Some(0), Some(1)],
        held,
        arrival: None,
        reach: [None; 2],
        holding: false,
    };
    let probe = |pose: Pose2| -> Tracks {
        [
            Some(Track {
                id: 0,
                pose,
                velocity: [0.004, 0.0, 0.0],
                seen: at(0.0),
            }),
            None,
        ]
    };
    // The bar's pose that puts the cups' midpoint on the held tips' midpoint plus 5 cm.
    let mid_tips = (est.tip(0) + est.tip(1)) / 2.0;
    let mut pose = Pose2 {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
    };
    let cups = bar().params.cups;
    let d = rotate_by(est.pose[2], &(held[1] - held[0]));
    pose.theta = libm::atan2(d.y, d.x) - libm::atan2(cups[1].y - cups[0].y, cups[1].x - cups[0].x);
    let mid_cups = rotate_by(pose.theta, &((cups[0] + cups[1]) / 2.0));
    pose.x = mid_tips.x - mid_cups.x + 0.05;
    pose.y = mid_tips.y - mid_cups.y;
    let track_at = |t: f64| {
        let mut p = pose;
        p.x += 0.004 * t;
        probe(p)
    };
    go(
        &mut g,
        Mode::Idle,
        Mode::StationKeep,
        at(0.0),
        &est,
        &track_at(0.0),
    );
    g.phase = Phase::Capture(plan);
    g.hold_tips(at(0.0), &est);
    let mut due = [None; 2];
    let mut on_cup = [None; 2];
    let mut peak: f64 = 0.0;
    for k in 0..750u32 {
        let t = f64::from(k) * 0.004;
        if k.is_multiple_of(5) {
            let before = g.sample(at(t), &est);
            g.step(at(t), &est, &track_at(t));
            let after = g.sample(at(t), &est);
            assert_eq!(continuous(&before, &after, 1e-9), Ok(()), "re-plan at {t}");
            if let Phase::Capture(p) = g.phase {
                for (d, r) in due.iter_mut().zip(p.reach) {
                    *d = d.or(r);
                }
            }
        }
        let refs = g.sample(at(t), &est);
        for a in 0..2 {
            let r = refs.tips[a].unwrap();
            peak = peak.max(libm::hypot(r.a[0], r.a[1]));
            if on_cup[a].is_none() && due[a].is_some_and(|d| at(t) >= d) {
                on_cup[a] = Some((t, r));
            }
        }
    }
    assert!(peak <= 1.05 * TIP_ACCEL, "peak {peak}");
    for a in 0..2 {
        let due = due[a].expect("reached for").seconds_since(at(0.0));
        assert!(due < 1.6, "tip {a} due at {due}");
        // At its due time the tip's reference is on its cup, moving with it.
        let (t, r) = on_cup[a].unwrap();
        let cup = g.cup_motion(&plan, a, &track_at(t)).unwrap();
        assert!(
            libm::hypot(r.p[0] - cup.p[0], r.p[1] - cup.p[1]) < 1e-6,
            "tip {a}"
        );
        assert!(
            libm::hypot(r.v[0] - cup.v[0], r.v[1] - cup.v[1]) < 1e-6,
            "tip {a}"
        );
    }
    // The bar jumps 20 cm away: both tips go back to where they were held.
    let gone = |t: f64| {
        let mut p = pose;
        p.x += 0.2 + 0.004 * t;
        probe(p)
    };
    g.step(at(3.0), &est, &gone(3.0));
    let Phase::Capture(p) = g.phase else { panic!() };
    assert_eq!(p.reach, [None; 2]);
    let r = g.sample(at(3.0 + REACH_TIME), &est);
    for a in 0..2 {
        let back = est.tip(a);
        let tip = r.tips[a].unwrap();
        assert!(
            libm::hypot(tip.p[0] - back.x, tip.p[1] - back.y) < 1e-9,
            "tip {a}"
        );
    }
    // Nothing asks to seat unless a tip is over its cup.
    assert_eq!(g.seat_request(&est, &gone(3.0)), 0);
}

/// Caught on one pin first, a two-cup object still gets its second gripper: the base stops
/// chasing and the seated tip is held, but the other tip goes on reaching for its cup and
/// asks to seat once over it; caught on both, nothing reaches any more.
#[test]
fn the_second_tip_goes_on_reaching_after_the_first_seats() {
    let est = robot_at([0.1, -0.2, 0.3]);
    let cups = bar().params.cups;
    let held = [est.tip_in_base_frame(0), est.tip_in_base_frame(1)];
    // The bar turned so that its cups' line is the held tips' line, `off` m beyond them
    // along x, drifting at 4 mm/s (or at rest).
    let d = rotate_by(est.pose[2], &(held[1] - held[0]));
    let theta = libm::atan2(d.y, d.x) - libm::atan2(cups[1].y - cups[0].y, cups[1].x - cups[0].x);
    let mid_tips = (est.tip(0) + est.tip(1)) / 2.0;
    let mid_cups = rotate_by(theta, &((cups[0] + cups[1]) / 2.0));
    let bar_at = |off: f64, vx: f64, t: f64| -> Tracks {
        [
            Some(Track {
                id: 0,
                pose: Pose2 {
                    x: mid_tips.x - mid_cups.x + off + vx * t,
                    y: mid_tips.y - mid_cups.y,
                    theta,
                },
                velocity: [vx, 0.0, 0.0],
                seen: at(t),
            }),
            None,
        ]
    };
    let start = |g: &mut Guidance| {
        go(
            g,
            Mode::Idle,
            Mode::StationKeep,
            at(0.0),
            &est,
            &bar_at(0.05, 0.004, 0.0),
        );
        g.phase = Phase::Capture(CapturePlan {
            cups: [Some(0), Some(1)],
            held,
            arrival: None,
            reach: [None; 2],
            holding: false,
        });
        g.hold_tips(at(0.0), &est);
        g.step(at(0.0), &est, &bar_at(0.05, 0.004, 0.0));
        let Phase::Capture(p) = g.phase else { panic!() };
        assert!(p.reach.iter().all(Option::is_some), "both tips reach");
    };
    let t1 = 0.5;
    // Tip 1 seated first: tip 0 goes on reaching.
    let mut g = guidance(Some(bar()));
    start(&mut g);
    g.on_grasp(
        GraspChange::Took(Configuration::OneArmHolding { arm: 1 }),
        at(t1),
        &est,
    );
    let Phase::Capture(p) = g.phase else { panic!() };
    assert!(
        p.reach[1].is_none() && p.reach[0].is_some(),
        "{:?}",
        p.reach
    );
    let mut g = guidance(Some(bar()));
    start(&mut g);
    // Tip 0 seats at 0.5 s.
    g.on_grasp(
        GraspChange::Took(Configuration::OneArmHolding { arm: 0 }),
        at(t1),
        &est,
    );
    let Phase::Capture(p) = g.phase else { panic!() };
    assert!(p.holding && p.arrival.is_none());
    assert!(
        p.reach[0].is_none() && p.reach[1].is_some(),
        "{:?}",
        p.reach
    );
    // The tip still reaching flies on: at its cup, with its velocity, 2 s later.
    let mut t = t1;
    while t < t1 + 2.0 {
        t += 0.02;
        g.step(at(t), &est, &bar_at(0.05, 0.004, t));
    }
    let refs = g.sample(at(t), &est);
    let cup = g.cup_motion(&p, 1, &bar_at(0.05, 0.004, t)).unwrap();
    let r1 = refs.tips[1].unwrap();
    assert!(
        libm::hypot(r1.p[0] - cup.p[0], r1.p[1] - cup.p[1]) < 1e-3,
        "{r1:?} vs {cup:?}"
    );
    assert!(libm::hypot(r1.v[0] - cup.v[0], r1.v[1] - cup.v[1]) < 1e-3);
    // The seated tip is held, at rest; so is the base (the estimate stands still here).
    let r0 = refs.tips[0].unwrap();
    assert!(libm::hypot(r0.v[0], r0.v[1]) < 1e-9, "{r0:?}");
    assert!(refs.base.unwrap().r.v.norm() < 1e-9);
    // Over its cup and moving with it, the tip asks to seat; the seated one does not.
    let c1 = est.tip(1) - rotate_by(theta, &cups[1]);
    let mut over = bar_at(0.0, 0.0, t);
    if let Some(tr) = &mut over[0] {
        (tr.pose.x, tr.pose.y) = (c1.x, c1.y);
    }
    assert_eq!(g.seat_request(&est, &over), 0b10);
    // Within GRIP_DISTANCE of the cup and GRIP_SPEED of its speed, not at or beyond (the
    // tip is at rest here, so the cup's own speed is the difference).
    let shifted = |dx: f64, vy: f64| {
        let mut o = over;
        if let Some(tr) = &mut o[0] {
            tr.pose.x += dx;
            tr.velocity = [0.0, vy, 0.0];
        }
        o
    };
    for (dx, vy, want) in [
        (0.99 * GRIP_DISTANCE, 0.0, 0b10),
        (1.01 * GRIP_DISTANCE, 0.0, 0),
        (-1.01 * GRIP_DISTANCE, 0.0, 0),
        (0.0, 0.99 * GRIP_SPEED, 0b10),
        (0.0, 1.01 * GRIP_SPEED, 0),
        (0.0, -1.01 * GRIP_SPEED, 0),
    ] {
        assert_eq!(
            g.seat_request(&est, &shifted(dx, vy)),
            want,
            "cup {dx} m off, {vy} m/s"
        );
    }
    // The base drifting at 1 cm/s each way: a cup moving with the tip asks, one at rest
    // (1.4 cm/s from it) does not.
    let moving = {
        let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
        let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.0]);
        let u = V::from_column_slice(&[0.01, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        Estimate::at_state(robot, &q, &u)
    };
    let tv = moving.tip_velocity(1);
    assert!(tv.x.abs() > 0.005 && tv.y.abs() > 0.005, "{tv:?}");
    let mut with_tip = over;
    if let Some(tr) = &mut with_tip[0] {
        tr.velocity = [tv.x, tv.y, 0.0];
    }
    assert_eq!(g.seat_request(&moving, &with_tip), 0b10);
    assert_eq!(g.seat_request(&moving, &over), 0);
    // Both seated: nothing reaches, nothing asks.
    g.on_grasp(
        GraspChange::Took(Configuration::TwoArmHolding { first: 0 }),
        at(t),
        &est,
    );
    let Phase::Capture(p) = g.phase else { panic!() };
    assert_eq!(p.reach, [None; 2]);
    assert_eq!(g.seat_request(&est, &over), 0);
    // Nothing reaches and the base chases nothing: a guidance cycle changes nothing.
    let (phase, later) = (g.phase, g.sample(at(t + 1.0), &est));
    g.step(at(t + 0.02), &est, &bar_at(0.05, 0.004, t + 0.02));
    assert_eq!((g.phase, g.sample(at(t + 1.0), &est)), (phase, later));
}

/// The cups the tips take. Two cups: the pairing whose cup line points the held tips' way
/// (turning the bar half a turn swaps it); one cup: the tip held nearer; a limp arm takes
/// none and the other takes the cup nearer to it; no track, no cups.
#[test]
fn capture_pairs_cups_by_the_tips_line_the_nearer_tip_and_the_healthy_arm() {
    let mut est = robot_at([0.1, -0.2, 0.3]);
    let held = [est.tip_in_base_frame(0), est.tip_in_base_frame(1)];
    let two = bar();
    let cups = two.params.cups;
    let d = rotate_by(est.pose[2], &(held[1] - held[0]));
    let along = libm::atan2(d.y, d.x) - libm::atan2(cups[1].y - cups[0].y, cups[1].x - cups[0].x);
    // The track placed so that the bar's cup `c`, turned by `theta`, sits on tip `a`.
    let on_tip = |est: &Estimate, c: usize, a: usize, theta: f64| -> Tracks {
        let at_tip = est.tip(a) - rotate_by(theta, &cups[c]);
        [
            Some(Track {
                id: 0,
                pose: Pose2 {
                    x: at_tip.x,
                    y: at_tip.y,
                    theta,
                },
                velocity: [0.0; 3],
                seen: at(0.0),
            }),
            None,
        ]
    };
    let g = guidance(Some(two));
    let pair = |g: &Guidance, est: &Estimate, t: &Tracks| g.capture_pairing(est, t, &held);
    assert_eq!(
        pair(&g, &est, &on_tip(&est, 0, 0, along)),
        [Some(0), Some(1)]
    );
    let turned = along + core::f64::consts::PI;
    assert_eq!(
        pair(&g, &est, &on_tip(&est, 0, 0, turned)),
        [Some(1), Some(0)]
    );
    // Turned 1.4 rad back, the cup line still leans the tips' way (cos 1.4 > 0); the line
    // through the cups' sum would not.
    let leaning = along - 1.4;
    assert_eq!(
        pair(&g, &est, &on_tip(&est, 0, 0, leaning)),
        [Some(0), Some(1)]
    );
    assert_eq!(pair(&g, &est, &[None, None]), [None; 2]);
    // One cup: the tip it is on takes it.
    let one = guidance(Some(KnownObject { cups: 1, ..two }));
    assert_eq!(
        pair(&one, &est, &on_tip(&est, 0, 1, along)),
        [None, Some(0)]
    );
    assert_eq!(
        pair(&one, &est, &on_tip(&est, 0, 0, along)),
        [Some(0), None]
    );
    // Arm 0 limp: arm 1 takes whichever cup is on it; both limp, nothing.
    est.limp = [true, false];
    assert_eq!(pair(&g, &est, &on_tip(&est, 0, 1, along)), [None, Some(0)]);
    assert_eq!(pair(&g, &est, &on_tip(&est, 1, 1, along)), [None, Some(1)]);
    est.limp = [false, true];
    assert_eq!(pair(&g, &est, &on_tip(&est, 1, 0, along)), [Some(1), None]);
    est.limp = [true, true];
    assert_eq!(pair(&g, &est, &on_tip(&est, 0, 0, along)), [None; 2]);
}

/// Every mode change re-plans from the references as they are: nothing steps in position,
/// velocity or acceleration, whichever mode follows which.
#[test]
fn mode_changes_keep_the_references_continuous() {
    let est = robot_at([0.1, -0.2, 0.3]);
    let tracks = bar_track(0.0, 0.0);
    let mut g = guidance(Some(bar()));
    g.set_station_point(est.pose2(), at(0.0), &est);
    let path = [
        (Mode::Idle, Mode::StationKeep),
        (Mode::StationKeep, Mode::EndpointTrack),
        (Mode::EndpointTrack, Mode::StationKeep),
        (Mode::StationKeep, Mode::Slew),
        (Mode::Slew, Mode::StationKeep),
        (Mode::StationKeep, Mode::Capture),
        (Mode::Capture, Mode::Release),
        (Mode::Release, Mode::StationKeep),
        (Mode::StationKeep, Mode::Idle),
    ];
    let mut t = 0.3;
    for (from, to) in path {
        let before = g.sample(at(t), &est);
        go(&mut g, from, to, at(t), &est, &tracks);
        let after = g.sample(at(t), &est);
        assert_eq!(
            continuous(&before, &after, 1e-9),
            Ok(()),
            "{from:?} → {to:?} at {t}"
        );
        // Mid-transition, a second later, still finite and moving on.
        let r = g.sample(at(t + 1.0), &est);
        assert!(r.tips.iter().flatten().all(|r| r.is_finite()));
        t += 1.7;
    }
    let r = g.sample(at(t), &est);
    assert!(
        r.base.is_none() && r.tips == [None; 2],
        "Idle flies nothing"
    );
}

/// Object moves chain: a move commanded during another starts from where the reference is,
/// with its velocity, and ends its own displacement from there, at rest.
#[test]
fn object_moves_chain_smoothly() {
    let mut robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
    robot.grasp(0, 0, &bar().params).unwrap();
    robot.close_chain().unwrap();
    let mut q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.0]);
    q[OBJECT_COORDINATE] = 0.4;
    let est = Estimate::at_state(robot, &q, &V::zeros());
    let mut g = guidance(Some(bar()));
    g.phase = Phase::Carry;
    g.on_grasp(
        GraspChange::Took(Configuration::TwoArmHolding { first: 0 }),
        at(0.0),
        &est,
    );
    let start = est
        .base()
        .to_base(&Ref3::at_rest(est.object().unwrap().0))
        .p;
    let m1 = ObjectMove {
        dx: 0.05,
        dy: -0.03,
        dtheta: 0.1,
        duration: 6.0,
    };
    let m2 = ObjectMove {
        dx: -0.02,
        dy: 0.04,
        dtheta: -0.05,
        duration: 4.0,
    };
    assert!(g.move_object(&m1, at(1.0), &est));
    let before = g.sample(at(3.0), &est);
    assert!(g.move_object(&m2, at(3.0), &est));
    let after = g.sample(at(3.0), &est);
    assert_eq!(continuous(&before, &after, 1e-9), Ok(()));
    assert!(
        before.object.unwrap().v.norm() > 1e-3,
        "the first move was under way"
    );
    // The second move is from where the reference was when it came, by its own amount:
    // the rest of the first is dropped, as the command says ("relative to where it is").
    let then = est.base().to_base(&after.object.unwrap()).p;
    assert!(
        (then - start).norm() > 0.01,
        "the first move had gone some way"
    );
    let end = est.base().to_base(&g.sample(at(7.5), &est).object.unwrap());
    let want = then + Vector3::new(m2.dx, m2.dy, m2.dtheta);
    assert!((end.p - want).norm() < 1e-9, "{:?} vs {want:?}", end.p);
    assert!(end.v.norm() < 1e-9 && end.a.norm() < 1e-9);
    // Nothing carried: a move is refused.
    let mut free = guidance(None);
    assert!(!free.move_object(&m1, at(0.0), &robot_at([0.0; 3])));
}

/// The slew ends when its time is up and the centre of mass has arrived and stopped; the
/// release when its back-away is over and nothing is held.
#[test]
fn slew_and_release_report_their_end() {
    let est = robot_at([0.1, -0.2, 0.3]);
    // A slew to a station point `dx` from where the centre of mass stands still.
    let slewing = |dx: f64| {
        let c = est.kin.system_com;
        let mut g = guidance(None);
        let p = Pose2 {
            x: c.x + dx,
            y: c.y,
            theta: 0.3,
        };
        g.set_station_point(p, at(0.0), &est);
        go(
            &mut g,
            Mode::StationKeep,
            Mode::Slew,
            at(0.0),
            &est,
            &[None; 2],
        );
        g
    };
    let d = GuidanceConfig::DEFAULT.slew.duration;
    let mut g = slewing(0.0);
    g.step(at(d - 0.1), &est, &[None; 2]);
    assert!(!g.slew_complete(), "not before its time");
    g.step(at(d + 0.02), &est, &[None; 2]);
    assert!(g.slew_complete());
    // A station point a metre away: not arrived.
    let mut g = slewing(1.0);
    g.step(at(d + 0.02), &est, &[None; 2]);
    assert!(!g.slew_complete());
    go(
        &mut g,
        Mode::Capture,
        Mode::Release,
        at(20.0),
        &est,
        &[None; 2],
    );
    assert!(!g.release_complete(at(20.0 + RELEASE_TIME - 0.01), &est));
    assert!(g.release_complete(at(20.0 + RELEASE_TIME), &est));
    // The back-away: 10 cm along the base's −x when nothing is tracked.
    let r = g
        .sample(at(20.0 + RELEASE_TIME + 1.0), &est)
        .base
        .unwrap()
        .r;
    let back = rotate_by(0.3, &Vector2::new(-RELEASE_BACKOFF, 0.0));
    assert!(
        libm::hypot(r.p[0] - 0.1 - back.x, r.p[1] + 0.2 - back.y) < 1e-9,
        "{:?}",
        r.p
    );
}

/// Backing off a let-go object: the unit vector from its tracked centre to the base
/// (base at (0.1, −0.2), object at (0.5, 0.1): (−0.8, −0.6)); untracked, or tracked on the
/// base's own centre, straight back along the base's −x (heading 0.3).
#[test]
fn backoff_is_away_from_the_object_or_straight_back() {
    let est = robot_at([0.1, -0.2, 0.3]);
    let track = |x: f64, y: f64| Track {
        id: 0,
        pose: Pose2 { x, y, theta: 0.0 },
        velocity: [0.0; 3],
        seen: Instant::EPOCH,
    };
    let d = backoff_direction(&est, &[Some(track(0.5, 0.1)), None]);
    assert!((d - Vector2::new(-0.8, -0.6)).norm() < 1e-12, "{d:?}");
    let back = Vector2::new(-libm::cos(0.3), -libm::sin(0.3));
    for tracks in [[None, None], [Some(track(0.1, -0.2)), None]] {
        let d = backoff_direction(&est, &tracks);
        assert!((d - back).norm() < 1e-12, "{d:?}");
    }
}

/// Station keeping entered from Idle flies to the station point set before; only a release
/// ending in station keeping holds the base where it is.
#[test]
fn station_keeping_from_idle_flies_to_the_station_point() {
    let est = robot_at([0.1, -0.2, 0.3]);
    let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
    let station = Pose2 {
        x: 0.4,
        y: -0.3,
        theta: 0.2,
    };
    let g = keeping_at(None, station, &est, &tracks);
    let r = base_ref(&g, 200.0, &est);
    assert!(
        (r.p - Vector3::new(0.4, -0.3, 0.2)).norm() < 1e-9,
        "{:?}",
        r.p
    );
}

/// Taking hold of something in station keeping holds the tips where they are: they stop
/// circling (without the grasp they are still on their circles).
#[test]
fn a_grasp_in_station_keeping_holds_the_tips() {
    let est = robot_at([0.1, -0.2, 0.3]);
    let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
    let mut free = guidance(None);
    go(
        &mut free,
        Mode::Idle,
        Mode::StationKeep,
        at(0.0),
        &est,
        &tracks,
    );
    let mut g = free;
    g.on_grasp(
        GraspChange::Took(Configuration::OneArmHolding { arm: 0 }),
        at(5.0),
        &est,
    );
    for a in 0..2 {
        let circling = free.sample(at(60.0), &est).tips[a].unwrap();
        assert!(circling.v.norm() > 1e-3, "{a}: {circling:?}");
        let held = g.sample(at(60.0), &est).tips[a].unwrap();
        assert!(
            held.v.norm() < 1e-9 && held.a.norm() < 1e-9,
            "{a}: {held:?}"
        );
    }
}

const NO_TRACKS: Tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];

fn near(r: &Ref3, p: Pose2) -> bool {
    (r.p - Vector3::new(p.x, p.y, p.theta)).norm() < 1e-9
}

/// A release ends with the base held where it backed away to: from Release, StationKeep
/// makes the estimate its station point; from any other mode, or from Release to any
/// other mode, the point set stays.
#[test]
fn after_a_release_the_station_point_is_where_the_base_is() {
    let est = robot_at([0.1, -0.2, 0.3]);
    let station = Pose2 {
        x: 0.4,
        y: -0.3,
        theta: 0.2,
    };
    for (from, want) in [
        (Mode::Release, est.pose2()),
        (Mode::Idle, station),
        (Mode::EndpointTrack, station),
    ] {
        let mut g = guidance(None);
        g.set_station_point(station, at(0.0), &est);
        go(&mut g, from, Mode::StationKeep, at(0.0), &est, &NO_TRACKS);
        let r = base_ref(&g, 200.0, &est);
        assert!(near(&r, want), "from {from:?}: {:?}", r.p);
    }
    let mut g = guidance(None);
    g.set_station_point(station, at(0.0), &est);
    go(&mut g, Mode::Release, Mode::Idle, at(0.0), &est, &NO_TRACKS);
    go(
        &mut g,
        Mode::Idle,
        Mode::StationKeep,
        at(1.0),
        &est,
        &NO_TRACKS,
    );
    let r = base_ref(&g, 200.0, &est);
    assert!(near(&r, station), "{:?}", r.p);
}

/// A new station point is flown to at once in station keeping; in another mode it is kept
/// for the next station keeping, and the base is not flown for it.
#[test]
fn a_new_station_point_is_flown_only_in_station_keeping() {
    let est = robot_at([0.1, -0.2, 0.3]);
    let p = Pose2 {
        x: 0.4,
        y: -0.3,
        theta: 0.2,
    };
    let mut g = keeping(None, &est, &NO_TRACKS);
    g.set_station_point(p, at(1.0), &est);
    assert!(near(&base_ref(&g, 200.0, &est), p));
    let mut g = guidance(None);
    go(
        &mut g,
        Mode::Idle,
        Mode::EndpointTrack,
        at(0.0),
        &est,
        &NO_TRACKS,
    );
    g.set_station_point(p, at(1.0), &est);
    assert!(g.sample(at(2.0), &est).base.is_none());
    go(
        &mut g,
        Mode::EndpointTrack,
        Mode::StationKeep,
        at(2.0),
        &est,
        &NO_TRACKS,
    );
    assert!(near(&base_ref(&g, 200.0, &est), p));
}

/// The release backs away from where the base's reference is, not from the estimate: 10 cm
/// from the reference of the instant it starts, at that reference's heading.
#[test]
fn a_release_backs_away_from_the_reference() {
    let est = robot_at([0.1, -0.2, 0.3]);
    let mut g = keeping_at(
        None,
        Pose2 {
            x: 0.4,
            y: -0.3,
            theta: 0.0,
        },
        &est,
        &NO_TRACKS,
    );
    let p0 = base_ref(&g, 3.0, &est).p;
    let e = Vector3::from(est.pose);
    assert!(
        (p0 - e).norm() > 0.01,
        "the reference is on its way: {p0:?}"
    );
    go(
        &mut g,
        Mode::StationKeep,
        Mode::Release,
        at(3.0),
        &est,
        &NO_TRACKS,
    );
    let end = base_ref(&g, 30.0, &est).p;
    let backed = libm::hypot(end.x - p0.x, end.y - p0.y);
    assert!(
        (backed - RELEASE_BACKOFF).abs() < 1e-9,
        "{backed} m from {p0:?}"
    );
    assert!((end.z - p0.z).abs() < 1e-9, "heading {} vs {}", end.z, p0.z);
}

/// The object's reference lives only while the chain is closed: a mode change with the
/// chain closed keeps it, one with the chain open drops it, and so does letting go to
/// fewer than both grippers.
#[test]
fn the_object_reference_lives_while_the_chain_is_closed() {
    let mut robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
    robot.grasp(0, 0, &bar().params).unwrap();
    robot.close_chain().unwrap();
    let mut q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.0]);
    q[OBJECT_COORDINATE] = 0.4;
    let closed = Estimate::at_state(robot, &q, &V::zeros());
    let open = robot_at([0.1, -0.2, 0.3]);
    let carrying = || {
        let mut g = guidance(Some(bar()));
        g.phase = Phase::Carry;
        g.on_grasp(
            GraspChange::Took(Configuration::TwoArmHolding { first: 0 }),
            at(0.0),
            &closed,
        );
        assert!(g.sample_object(at(0.0), &closed).is_some());
        g
    };
    for (from, to, est, kept) in [
        (Mode::Capture, Mode::TwoArmCarry, &closed, true),
        (Mode::TwoArmCarry, Mode::Release, &open, false),
    ] {
        let mut g = carrying();
        go(&mut g, from, to, at(1.0), est, &NO_TRACKS);
        let object = g.sample_object(at(1.0), est);
        assert_eq!(object.is_some(), kept, "{from:?} → {to:?}");
    }
    for (left, kept) in [
        (Configuration::OneArmHolding { arm: 1 }, false),
        (Configuration::TwoArmHolding { first: 0 }, true),
    ] {
        let mut g = carrying();
        g.on_grasp(GraspChange::LetGo(left), at(1.0), &closed);
        let object = g.sample_object(at(1.0), &closed);
        assert_eq!(object.is_some(), kept, "let go to {left:?}");
    }
}

/// Entering Capture with a cup already within reach reaches for it in the same cycle.
#[test]
fn a_cup_in_reach_is_reached_for_on_entering_capture() {
    let tracks = bar_track(0.0, 0.0);
    let cup0 = tracks[0].unwrap().point(&bar().params.cups[0]);
    let off = cup0 - robot_at([0.3, 1.0, 0.0]).tip(0);
    let est = robot_at([0.3 + off.x, 1.0 + off.y, 0.0]);
    let (_, plan) = capturing(&est, &tracks, 0.0);
    assert!(plan.reach.iter().any(Option::is_some), "{:?}", plan.reach);
}

/// An arm disabled in a Capture that holds nothing gives up its cup and the other arm's
/// plan is made again; once something is held the plan stands.
#[test]
fn a_disabled_arm_gives_up_its_cup_until_something_is_held() {
    let mut est = robot_at([0.1, -0.2, 0.3]);
    let tracks = bar_track(1.0, 0.0);
    let (mut g, plan) = capturing(&est, &tracks, 1.0);
    assert!(plan.cups.iter().all(Option::is_some), "{:?}", plan.cups);
    est.limp = [true, false];
    g.on_arm_disabled(at(1.1), &est, &tracks);
    let Phase::Capture(plan) = g.phase else {
        panic!("not capturing")
    };
    assert_eq!(plan.cups[0], None);
    assert!(plan.cups[1].is_some());
    est.limp = [false; 2];
    let (mut g, _) = capturing(&est, &tracks, 1.0);
    g.on_grasp(
        GraspChange::Took(Configuration::OneArmHolding { arm: 1 }),
        at(1.05),
        &est,
    );
    let Phase::Capture(before) = g.phase else {
        panic!("not capturing")
    };
    est.limp = [true, false];
    g.on_arm_disabled(at(1.1), &est, &tracks);
    assert_eq!(g.phase, Phase::Capture(before));
}

/// Station keeping circles each tip about a centre one radius to the −x side of where it
/// was, tip 0 counter-clockwise and tip 1 clockwise.
#[test]
fn station_keeping_circles_the_tips_each_its_own_way() {
    let est = robot_at([0.1, -0.2, 0.3]);
    let g = keeping(None, &est, &NO_TRACKS);
    let c = GuidanceConfig::DEFAULT.circle;
    for (a, sense) in [(0, 1.0), (1, -1.0)] {
        let centre = est.tip(a) - Vector2::new(c.radius, 0.0);
        for k in 0..16 {
            let t = 100.0 + c.period * f64::from(k) / 16.0;
            let r = g.sample(at(t), &est).tips[a].unwrap();
            let p = Vector2::new(r.p[0], r.p[1]) - centre;
            let v = Vector2::new(r.v[0], r.v[1]);
            assert!(
                (p.norm() - c.radius).abs() < 1e-9,
                "tip {a} at {t} s: {p:?}"
            );
            let rate = (p.x * v.y - p.y * v.x) / (c.radius * c.radius);
            let want = sense * 2.0 * core::f64::consts::PI / c.period;
            assert!((rate - want).abs() < 1e-9, "tip {a}: {rate} rad/s");
        }
    }
}

/// A slew holds the tips where they are on the base: they stop circling.
#[test]
fn a_slew_holds_the_tips() {
    let est = robot_at([0.1, -0.2, 0.3]);
    let mut g = keeping(None, &est, &NO_TRACKS);
    assert!(g.sample(at(40.0), &est).tips[0].unwrap().v.norm() > 1e-3);
    go(
        &mut g,
        Mode::StationKeep,
        Mode::Slew,
        at(5.0),
        &est,
        &NO_TRACKS,
    );
    for a in 0..2 {
        let r = g.sample(at(40.0), &est).tips[a].unwrap();
        assert!(r.v.norm() < 1e-9 && r.a.norm() < 1e-9, "tip {a}: {r:?}");
    }
}

/// A new station point while the base is on its way to another: the transition is sized
/// from where the reference is and how it moves, not from the estimate, so a point
/// where the base stands takes longer than the shortest transition to reach.
#[test]
fn a_transition_is_sized_from_the_moving_reference() {
    let est = robot_at([0.1, -0.2, 0.3]);
    let far = Pose2 {
        x: 0.7,
        y: -0.2,
        theta: 0.3,
    };
    let mut g = keeping_at(None, far, &est, &NO_TRACKS);
    let t = 5.0;
    let moving = base_ref(&g, t, &est);
    assert!(moving.v.norm() > 0.01 && (moving.p - Vector3::from(est.pose)).norm() > 0.05);
    g.set_station_point(est.pose2(), at(t), &est);
    let shortest = base_ref(&g, t + BASE_SETTLE_MIN, &est);
    assert!(!near(&shortest, est.pose2()), "{shortest:?}");
    let later = base_ref(&g, t + BASE_SETTLE_MAX, &est);
    assert!(near(&later, est.pose2()), "{later:?}");
}

/// The intercept puts the base where the tips, held as they were at Capture entry, sit on
/// their cups: on the two cups' midpoint with both, on the one cup with one; moving with
/// the target's point there.
#[test]
fn the_intercept_sits_the_held_tips_on_their_cups() {
    let est = robot_at([0.1, -0.2, 0.3]);
    let tracks = bar_track(2.0, 0.0);
    let track = tracks[0].unwrap();
    let cups = bar().params.cups;
    let held = [est.tip_in_base_frame(0), est.tip_in_base_frame(1)];
    let g = guidance(Some(bar()));
    let plan = |pairing: [Option<usize>; 2]| CapturePlan {
        cups: pairing,
        held,
        arrival: None,
        reach: [None; 2],
        holding: false,
    };
    let (c, s) = (libm::cos(est.pose[2]), libm::sin(est.pose[2]));
    let in_table = |v: Vector2<f64>| Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y);
    let cases = [
        (
            [Some(0), Some(1)],
            (held[0] + held[1]) / 2.0,
            (cups[0] + cups[1]) / 2.0,
        ),
        (
            [Some(1), Some(0)],
            (held[0] + held[1]) / 2.0,
            (cups[0] + cups[1]) / 2.0,
        ),
        ([Some(1), None], held[0], cups[1]),
        ([None, Some(0)], held[1], cups[0]),
    ];
    for (pairing, tips, on) in cases {
        let (p, v) = g.intercept(&plan(pairing), &est, &tracks).unwrap();
        let want = track.point(&on);
        let sits = p + in_table(tips);
        assert!(
            (sits - want).norm() < 1e-12,
            "{pairing:?}: {sits:?} vs {want:?}"
        );
        let m = track.point_motion(&on);
        assert!(
            (v - Vector2::new(m.v[0], m.v[1])).norm() < 1e-12,
            "{pairing:?}"
        );
    }
    assert_eq!(g.intercept(&plan([None; 2]), &est, &tracks), None);
}

/// A re-plan's horizon: the time left while more than the last call is, none inside the
/// last call, and the follower's own from the arrival on (the arrival instant included).
#[test]
fn the_horizon_is_the_time_left_then_none_then_the_followers() {
    let due = at(2.0);
    assert_eq!(horizon(at(1.0), due, 0.1, 0.3), Some(1.0));
    assert_eq!(
        horizon(at(1.9), due, 0.1, 0.3),
        Some(due.seconds_since(at(1.9)))
    );
    assert_eq!(horizon(at(1.95), due, 0.1, 0.3), None);
    assert_eq!(horizon(due, due, 0.1, 0.3), Some(0.3));
    assert_eq!(horizon(at(2.5), due, 0.1, 0.3), Some(0.3));
}

/// An approach to an intercept close by takes the shortest capture duration.
#[test]
fn a_short_approach_takes_the_shortest_capture_duration() {
    let tracks = bar_track(0.0, 0.0);
    let capture = |est: &Estimate| capturing(est, &tracks, 1.0);
    // The intercept does not depend on where the base stands, only on its heading.
    let (g, plan) = capture(&robot_at([0.3, 1.0, 0.0]));
    let (p, _) = g
        .intercept(&plan, &robot_at([0.3, 1.0, 0.0]), &tracks)
        .unwrap();
    let est = robot_at([p.x + 0.01, p.y, 0.0]);
    let (g, plan) = capture(&est);
    let (q, _) = g.intercept(&plan, &est, &tracks).unwrap();
    let d = libm::hypot(q.x - est.pose[0], q.y - est.pose[1]);
    assert!(
        libm::sqrt(5.77 * d / BASE_ACCEL) < CAPTURE_MIN_DURATION,
        "{d} m"
    );
    let arrival = plan.arrival.unwrap().seconds_since(at(1.0));
    assert!((arrival - CAPTURE_MIN_DURATION).abs() < 1e-9, "{arrival}");
}
