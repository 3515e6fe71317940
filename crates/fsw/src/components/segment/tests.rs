use super::*;
use crate::base::time::Duration;

fn at(s: f64) -> Instant {
    Instant::EPOCH + Duration::from_secs_f64(s).unwrap()
}

fn state(p: [f64; 3], v: [f64; 3], a: [f64; 3]) -> Ref3 {
    Ref3 {
        p: Vector3::from(p),
        v: Vector3::from(v),
        a: Vector3::from(a),
    }
}

fn close(a: &Ref3, b: &Ref3, tol: f64) -> bool {
    (a.p - b.p).norm() <= tol && (a.v - b.v).norm() <= tol && (a.a - b.a).norm() <= tol
}

#[test]
fn a_start_already_past_the_limit_settles_in_a_short_time_not_the_longest() {
    // The capture follower hands over a reference accelerating at 0.06 m/s² against a
    // 0.04 m/s² limit: the transition to a hold must still be short, and no harder than
    // where it starts.
    let from = state([0.30, -0.14, 0.30], [0.02, 0.01, 0.0], [-0.06, 0.0, 0.0]);
    let to = state([0.30, -0.138, 0.296], [0.0; 3], [0.0; 3]);
    let t = settle_time(&from, &to, 0.04, 0.05, 1.0, 60.0);
    assert!(t < 5.0, "settle {t} s");
    let c = quintic(&from, &to, t);
    for k in 0..=200 {
        let r = polynomial(&c, t * f64::from(k) / 200.0);
        assert!(libm::hypot(r.a[0], r.a[1]) <= 0.06 * 1.05, "{k}: {:?}", r.a);
    }
    // Within the limit at the start, the limit is the limit.
    let calm = state([0.30, -0.14, 0.30], [0.02, 0.01, 0.0], [-0.01, 0.0, 0.0]);
    let t = settle_time(&calm, &to, 0.04, 0.05, 1.0, 60.0);
    let c = quintic(&calm, &to, t);
    assert!((0..=200).all(|k| {
        let r = polynomial(&c, t * f64::from(k) / 200.0);
        libm::hypot(r.a[0], r.a[1]) <= 0.04 * 1.05
    }));
}

#[test]
fn quintic_meets_both_ends_and_its_derivatives_are_consistent() {
    let from = state([0.1, -0.2, 3.0], [0.01, 0.02, -0.1], [0.001, -0.002, 0.03]);
    let to = state([0.4, 0.3, -3.0], [-0.02, 0.0, 0.05], [0.0, 0.003, 0.0]);
    let s = Segment::quintic(at(2.0), Frame::Table, &from, &to, 3.0).unwrap();
    assert!(close(&s.at(at(2.0)), &from, 1e-12));
    let mut want = to;
    // θ went the short way: from 3.0 rad to −3.0 + 2π.
    want.p[2] = -3.0 + 2.0 * core::f64::consts::PI;
    assert!(close(&s.at(at(5.0)), &want, 1e-9), "{:?}", s.at(at(5.0)));
    // Velocity and acceleration are the derivatives of position (central differences).
    let h = 1e-4;
    for k in 1..30 {
        let t = 2.0 + 0.1 * f64::from(k);
        let (m, c, p) = (s.at(at(t - h)), s.at(at(t)), s.at(at(t + h)));
        assert!(((p.p - m.p) / (2.0 * h) - c.v).norm() < 1e-6, "v at {t}");
        assert!(((p.v - m.v) / (2.0 * h) - c.a).norm() < 1e-6, "a at {t}");
    }
}

#[test]
fn min_jerk_is_the_textbook_profile_and_rests_after_its_end() {
    let s = Segment::min_jerk(
        Instant::EPOCH,
        Frame::Table,
        Vector3::zeros(),
        Vector3::new(1.0, 0.0, 0.0),
        2.0,
    )
    .unwrap();
    for k in 0..=20 {
        let tau = f64::from(k) / 20.0;
        let want = 10.0 * tau.powi(3) - 15.0 * tau.powi(4) + 6.0 * tau.powi(5);
        assert!((s.at(at(2.0 * tau)).p[0] - want).abs() < 1e-12);
    }
    // Peak acceleration of a minimum-jerk move of d in T: 5.7735 d / T².
    let peak = (0..=2000)
        .map(|k| s.at(at(f64::from(k) * 1e-3)).a[0].abs())
        .fold(0.0, f64::max);
    assert!((peak - 5.7735 / 4.0).abs() < 1e-3, "{peak}");
    assert_eq!(s.at(at(7.0)), Ref3::at_rest(Vector3::new(1.0, 0.0, 0.0)));
    assert_eq!(s.end(), Some(at(2.0)));
    assert!(
        Segment::min_jerk(
            at(0.0),
            Frame::Table,
            Vector3::zeros(),
            Vector3::zeros(),
            0.0
        )
        .is_none()
    );
    assert!(
        Segment::min_jerk(
            at(0.0),
            Frame::Table,
            Vector3::new(f64::NAN, 0.0, 0.0),
            Vector3::zeros(),
            1.0
        )
        .is_none()
    );
}

#[test]
fn base_frame_round_trip() {
    let base = BaseState {
        pose: Vector3::new(0.3, -0.1, 0.7),
        velocity: Vector3::new(0.02, -0.01, 0.05),
    };
    let r = state([0.5, 0.2, 0.1], [0.01, 0.03, -0.02], [0.001, 0.002, 0.0]);
    let back = base.to_base(&base.to_table(&r));
    assert!(close(&back, &r, 1e-14), "{back:?}");
    // A point held still in the base frame moves with the base: v = v_b + ω × (p − r_b).
    let held = base.to_table(&Ref3::at_rest(Vector3::new(0.5, 0.0, 0.0)));
    let d = Vector2::new(held.p[0] - 0.3, held.p[1] + 0.1);
    assert!((held.v[0] - (0.02 - 0.05 * d.y)).abs() < 1e-15);
    assert!((held.v[1] - (-0.01 + 0.05 * d.x)).abs() < 1e-15);
    assert!((held.p[2] - 0.7).abs() < 1e-15 && (held.v[2] - 0.05).abs() < 1e-15);
}

/// A re-plan at any instant leaves position, velocity and acceleration continuous, and the
/// transition ends on the target's own motion.
#[test]
fn replans_are_continuous_in_p_v_a() {
    let circle = Circle {
        centre: Vector2::new(0.6, 0.2),
        radius: 0.05,
        period: 10.0,
        ramp: 2.0,
        sense: 1.0,
    };
    let base = BaseState::default();
    let mut ch = Channel::new(Segment::circle(at(0.0), circle));
    let eps = 1e-6;
    let mut t = 0.5;
    for k in 0..40 {
        let now = at(t);
        let before = ch.at(at(t - eps), &base);
        // Alternate between the circle and holds at scattered points, 0.2–0.6 s apart.
        let target = if k % 2 == 0 {
            Segment::hold(
                now,
                Frame::Table,
                Vector3::new(0.6 + 0.01 * f64::from(k % 5), 0.2, 0.0),
            )
        } else {
            Segment::circle(at(0.0), circle)
        };
        ch.replan(now, &base, target, 0.3);
        let after = ch.at(at(t + eps), &base);
        // Over 2 µs: p moves by v·2µs, v by a·2µs, a by jerk·2µs.
        assert!((after.p - before.p).norm() < 1e-6, "p jump at {t}");
        assert!((after.v - before.v).norm() < 1e-4, "v jump at {t}");
        assert!((after.a - before.a).norm() < 5e-3, "a jump at {t}");
        assert!(ch.settling(at(t + 0.29)) && !ch.settling(at(t + 0.31)));
        t += 0.2 + 0.01 * f64::from(k % 7) * 4.0;
    }
    // Left alone, the transition ends on the target exactly.
    let end = at(t + 1.0);
    assert!(close(&ch.at(end, &base), &ch.target().at(end), 1e-9));
}

/// Following a drifting target by re-planning every 20 ms with a fixed horizon converges
/// onto it, velocity included, and stays within a bounded acceleration.
#[test]
fn receding_horizon_follows_a_drifting_target() {
    let base = BaseState::default();
    let mut ch = Channel::new(Segment::hold(at(0.0), Frame::Table, Vector3::zeros()));
    let v = Vector3::new(0.01, -0.006, 0.0);
    let target_at = |t: f64| Ref3 {
        p: Vector3::new(0.05, 0.02, 0.0) + v * t,
        v,
        a: Vector3::zeros(),
    };
    let mut peak: f64 = 0.0;
    for k in 0..500 {
        let t = 0.02 * f64::from(k);
        let target = Segment::extrapolation(at(t), Frame::Table, &target_at(t));
        ch.replan(at(t), &base, target, 0.5);
        for j in 0..5 {
            let s = ch.at(at(t + 0.004 * f64::from(j)), &base);
            peak = peak.max(libm::hypot(s.a[0], s.a[1]));
        }
    }
    let s = ch.at(at(10.0), &base);
    let want = target_at(10.0);
    assert!((s.p - want.p).norm() < 1e-9, "{:?}", s.p - want.p);
    assert!((s.v - want.v).norm() < 1e-9);
    // A 54 mm offset closed in a horizon of 0.5 s: about 5.8·d/T², not more.
    assert!(peak < 1.3, "{peak}");
}

#[test]
fn settle_time_respects_the_limit() {
    let from = state([0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0; 3]);
    let to = Ref3::at_rest(Vector3::new(0.5, 0.0, 0.1));
    let t = settle_time(&from, &to, 0.04, 0.02, 1.0, 64.0);
    let s = Segment::quintic(Instant::EPOCH, Frame::Table, &from, &to, t).unwrap();
    let peak = (0..=1000)
        .map(|k| s.at(at(t * f64::from(k) / 1000.0)))
        .fold((0.0f64, 0.0f64), |(l, a), r| {
            (l.max(libm::hypot(r.a[0], r.a[1])), a.max(r.a[2].abs()))
        });
    assert!(
        peak.0 <= 0.04 * 1.01 && peak.1 <= 0.02 * 1.01,
        "{peak:?} in {t} s"
    );
    // Half that time would break the limit.
    let s = Segment::quintic(Instant::EPOCH, Frame::Table, &from, &to, t / 2.0).unwrap();
    let fast = (0..=1000)
        .map(|k| libm::hypot(s.at(at(t / 2.0 * f64::from(k) / 1000.0)).a[0], 0.0))
        .fold(0.0, f64::max);
    assert!(fast > 0.04);
    // The durations tried are 1 s times powers of √2, and the one a rung shorter breaks
    // the limit.
    let rungs = libm::log(t) / libm::log(core::f64::consts::SQRT_2);
    assert!(
        (rungs - libm::round(rungs)).abs() < 1e-9 && rungs >= 1.0,
        "{t} s"
    );
    let shorter = t / core::f64::consts::SQRT_2;
    assert!(settle_time(&from, &to, 0.04, 0.02, shorter, shorter * 1.01) > shorter);
    assert_eq!(settle_time(&from, &to, 0.0, 0.0, 1.0, 8.0), 8.0);
}

/// A transition is under way up to its last nanosecond and over at its end, where the
/// target takes over.
#[test]
fn a_transition_ends_at_its_end_to_the_nanosecond() {
    let base = BaseState::default();
    let mut ch = Channel::new(Segment::hold(at(0.0), Frame::Table, Vector3::zeros()));
    let target = Segment::hold(at(1.0), Frame::Table, Vector3::new(0.1, 0.0, 0.0));
    ch.replan(at(1.0), &base, target, 0.5);
    let end = at(1.5);
    let before = Instant::from_nanos(end.as_nanos() - 1);
    assert!(ch.settling(before) && !ch.settling(end));
    assert_eq!(ch.local(end), ch.target().at(end));
    assert_ne!(ch.local(before), ch.target().at(before));
}

/// An extrapolation 2 s on: p + 2v + 2a, v + 2a, a (written out).
#[test]
fn extrapolation_two_seconds_on() {
    let r = Ref3 {
        p: Vector3::new(1.0, 2.0, 0.5),
        v: Vector3::new(0.1, -0.2, 0.05),
        a: Vector3::new(0.04, 0.02, -0.01),
    };
    let got = Segment::extrapolation(at(1.0), Frame::Table, &r).at(at(3.0));
    assert!(
        (got.p - Vector3::new(1.28, 1.64, 0.58)).norm() < 1e-12,
        "{got:?}"
    );
    assert!(
        (got.v - Vector3::new(0.18, -0.16, 0.03)).norm() < 1e-12,
        "{got:?}"
    );
    assert!((got.a - r.a).norm() < 1e-12, "{got:?}");
}

/// A circle of period 8 s ramped up over 3 s: at the end of the ramp it has turned
/// 3π/8 (half the steady rate times the ramp), on both sides of that instant; once ramped
/// up it repeats after a period and is opposite after half of one; its velocity and
/// acceleration are its position's and velocity's rates (central differences).
#[test]
fn circle_phase_at_the_ramps_end_and_its_period() {
    let c = Circle {
        centre: Vector2::new(0.5, -0.3),
        radius: 0.2,
        period: 8.0,
        ramp: 3.0,
        sense: -1.0,
    };
    let phi = 3.0 * core::f64::consts::PI / 8.0;
    let want = Vector3::new(0.5 + 0.2 * libm::cos(phi), -0.3 - 0.2 * libm::sin(phi), 0.0);
    for tau in [3.0 - 1e-9, 3.0, 3.0 + 1e-9] {
        let p = circle_at(&c, tau).p;
        assert!((p - want).norm() < 1e-9, "{tau}: {p:?} {want:?}");
    }
    let centre = Vector3::new(0.5, -0.3, 0.0);
    for tau in [3.5, 7.25] {
        let p = circle_at(&c, tau).p;
        assert!((circle_at(&c, tau + 8.0).p - p).norm() < 1e-12);
        let opposite = circle_at(&c, tau + 4.0).p - centre;
        assert!((opposite + (p - centre)).norm() < 1e-12, "{tau}");
    }
    let h = 1e-6;
    for tau in [0.7, 2.2, 5.0] {
        let fd = (circle_at(&c, tau + h).p - circle_at(&c, tau - h).p) / (2.0 * h);
        assert!((fd - circle_at(&c, tau).v).norm() < 1e-8, "{tau}");
        let fd = (circle_at(&c, tau + h).v - circle_at(&c, tau - h).v) / (2.0 * h);
        assert!((fd - circle_at(&c, tau).a).norm() < 1e-8, "{tau}");
    }
}
