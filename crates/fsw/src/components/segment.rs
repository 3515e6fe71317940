//! Reference segments: what guidance (50 Hz) plans and the fast group (250 Hz) samples.
//!
//! A reference has three coordinates: (x, y) of a point (m) and an angle θ (rad), the heading of
//! the base or of a carried object; a tip's reference leaves θ at zero. A [`Segment`] is a
//! function of time in closed form — a polynomial of degree ≤ 5, or a ramped circle for the tip
//! paths — in one [`Frame`]: the table's, or the base's (a reference that moves rigidly with the
//! estimated base, such as a tip held where it is relative to the base).
//!
//! A [`Channel`] is a target segment and, while a re-plan settles, a transition: the quintic that
//! leaves the previous reference with its position, velocity and acceleration and meets the
//! target's at the end, so a re-plan never steps the reference or its first two derivatives.
//! Re-planning towards a moving target over a fixed horizon `T` again and again is a stable
//! third-order follower: the quintic's initial jerk is −(60e + 36ėT + 9ëT²)/T³ for an offset
//! (e, ė, ë), whose poles are (−3.64, −2.68 ± 3.05i)/T.

use dynamics::{Reference, SVector, Vector2, rotate_by, wrap_angle};

use crate::base::time::Instant;

/// Three coordinates (m, m, rad).
pub type Vector3 = SVector<f64, 3>;

/// A reference at one instant: (x, y, θ) with rates and accelerations.
pub type Ref3 = Reference<3>;

/// The frame a segment is written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Frame {
    /// The table (world) frame.
    Table,
    /// The estimated base's frame: (x, y) relative to the base's origin along its axes, θ
    /// relative to its heading.
    Base,
}

/// The base's estimated pose and velocity, to carry a base-frame reference into the table's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BaseState {
    /// Position (m) and heading (rad), table frame.
    pub pose: Vector3,
    /// Velocity (m/s) and angular rate (rad/s), table frame.
    pub velocity: Vector3,
}

impl BaseState {
    /// `r` (base frame) in the table frame: p = r_b + R g, ṗ = v_b + ω × R g + R ġ, p̈ = R g̈
    /// (the base's own acceleration and the Coriolis terms are left to the feedback, as their
    /// estimates are noise), θ = θ_b + g_θ, ω = ω_b + ġ_θ.
    pub fn to_table(&self, r: &Ref3) -> Ref3 {
        let th = self.pose[2];
        let w = self.velocity[2];
        let off = rotate_by(th, &Vector2::new(r.p[0], r.p[1]));
        let off_v = rotate_by(th, &Vector2::new(r.v[0], r.v[1]));
        let acc = rotate_by(th, &Vector2::new(r.a[0], r.a[1]));
        Ref3 {
            p: Vector3::new(self.pose[0] + off.x, self.pose[1] + off.y, th + r.p[2]),
            v: Vector3::new(
                self.velocity[0] - w * off.y + off_v.x,
                self.velocity[1] + w * off.x + off_v.y,
                w + r.v[2],
            ),
            a: Vector3::new(acc.x, acc.y, r.a[2]),
        }
    }

    /// The inverse of [`BaseState::to_table`].
    pub fn to_base(&self, r: &Ref3) -> Ref3 {
        let th = self.pose[2];
        let w = self.velocity[2];
        let d = Vector2::new(r.p[0] - self.pose[0], r.p[1] - self.pose[1]);
        let rel_v = Vector2::new(
            r.v[0] - self.velocity[0] + w * d.y,
            r.v[1] - self.velocity[1] - w * d.x,
        );
        let p = rotate_by(-th, &d);
        let v = rotate_by(-th, &rel_v);
        let a = rotate_by(-th, &Vector2::new(r.a[0], r.a[1]));
        Ref3 {
            p: Vector3::new(p.x, p.y, wrap_angle(r.p[2] - th)),
            v: Vector3::new(v.x, v.y, r.v[2] - w),
            a: Vector3::new(a.x, a.y, r.a[2]),
        }
    }

    /// `r` from frame `from` into the table frame.
    pub fn from_frame(&self, from: Frame, r: &Ref3) -> Ref3 {
        match from {
            Frame::Table => *r,
            Frame::Base => self.to_table(r),
        }
    }

    /// `r` (table frame) into frame `to`.
    pub fn into_frame(&self, to: Frame, r: &Ref3) -> Ref3 {
        match to {
            Frame::Table => *r,
            Frame::Base => self.to_base(r),
        }
    }
}

/// A tip's circle with an angular rate ramped up from rest: φ̇ rises linearly to 2π/period over
/// `ramp`, then holds; the point is centre + r (cos φ, s sin φ), s = ±1 the sense.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    /// Centre (m).
    pub centre: Vector2<f64>,
    /// Radius (m).
    pub radius: f64,
    /// Period of one revolution once ramped up (s).
    pub period: f64,
    /// Time over which the rate ramps up (s).
    pub ramp: f64,
    /// +1 counter-clockwise, −1 clockwise.
    pub sense: f64,
}

/// The closed form of a segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Path {
    /// At rest there (m, m, rad): the commonest reference, kept apart so that sampling it costs
    /// nothing.
    Rest(Vector3),
    /// p(τ) = Σ cᵢ τⁱ (i = 0..=5) for 0 ≤ τ ≤ `until`, τ the time since the start (s); after
    /// `until` it stays at `rest`, where it ended.
    Polynomial {
        /// Coefficients c₀…c₅ (m, m/s, m/s², …; rad likewise).
        c: [Vector3; 6],
        /// Where the polynomial ends (s); infinite for one that does not.
        until: f64,
        /// Where it ends (m, m, rad), if it does.
        rest: Vector3,
    },
    /// A ramped circle in (x, y); θ stays zero.
    Circle(Circle),
}

/// A reference as a function of time from `start`, in `frame`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Where τ = 0 is.
    pub start: Instant,
    /// The frame the path is written in.
    pub frame: Frame,
    /// When the path stops changing shape (a polynomial's end); `None` for one that goes on.
    end: Option<Instant>,
    /// The path.
    pub path: Path,
}

/// Value, rate and acceleration of Σ cᵢ τⁱ.
fn polynomial(c: &[Vector3; 6], t: f64) -> Ref3 {
    let mut p = c[5];
    let mut v = c[5] * 5.0;
    let mut a = c[5] * 20.0;
    for i in (0..5).rev() {
        p = p * t + c[i];
        if i >= 1 {
            v = v * t + c[i] * i as f64;
        }
        if i >= 2 {
            a = a * t + c[i] * (i * (i - 1)) as f64;
        }
    }
    Ref3 { p, v, a }
}

/// The quintic that starts at `from` and reaches `to` after `duration` s, with position,
/// velocity and acceleration matched at both ends (θ goes the short way round).
fn quintic(from: &Ref3, to: &Ref3, duration: f64) -> [Vector3; 6] {
    let t = duration;
    let (p0, v0, a0) = (from.p, from.v, from.a);
    let mut p1 = to.p;
    p1[2] = p0[2] + wrap_angle(to.p[2] - p0[2]);
    let (v1, a1) = (to.v, to.a);
    let d = p1 - p0;
    let (t2, t3) = (t * t, t * t * t);
    [
        p0,
        v0,
        a0 * 0.5,
        (d * 20.0 - (v1 * 8.0 + v0 * 12.0) * t - (a0 * 3.0 - a1) * t2) / (2.0 * t3),
        (-d * 30.0 + (v1 * 14.0 + v0 * 16.0) * t + (a0 * 3.0 - a1 * 2.0) * t2) / (2.0 * t3 * t),
        (d * 12.0 - (v1 + v0) * 6.0 * t - (a0 - a1) * t2) / (2.0 * t3 * t2),
    ]
}

impl Segment {
    /// Standing still at `p` in `frame` from `start` on.
    pub fn hold(start: Instant, frame: Frame, p: Vector3) -> Self {
        Self {
            start,
            frame,
            end: None,
            path: Path::Rest(p),
        }
    }

    /// From `from` to `to` in `duration` s (position, velocity and acceleration matched at both
    /// ends), then at rest where it ended; `to` should be at rest for that to be smooth.
    /// `None` unless the duration is positive and everything finite.
    pub fn quintic(
        start: Instant,
        frame: Frame,
        from: &Ref3,
        to: &Ref3,
        duration: f64,
    ) -> Option<Self> {
        if !(duration > 0.0 && duration.is_finite() && from.is_finite() && to.is_finite()) {
            return None;
        }
        let c = quintic(from, to, duration);
        Some(Self {
            start,
            frame,
            end: Some(start + crate::base::time::Duration::from_secs_f64(duration)?),
            path: Path::Polynomial {
                rest: polynomial(&c, duration).p,
                c,
                until: duration,
            },
        })
    }

    /// A minimum-jerk move from rest at `from` to rest at `to` in `duration` s.
    pub fn min_jerk(
        start: Instant,
        frame: Frame,
        from: Vector3,
        to: Vector3,
        duration: f64,
    ) -> Option<Self> {
        Self::quintic(
            start,
            frame,
            &Ref3::at_rest(from),
            &Ref3::at_rest(to),
            duration,
        )
    }

    /// The motion of `r` carried on at its velocity and acceleration: r.p + r.v τ + r.a τ²/2.
    pub fn extrapolation(start: Instant, frame: Frame, r: &Ref3) -> Self {
        let mut c = [Vector3::zeros(); 6];
        c[0] = r.p;
        c[1] = r.v;
        c[2] = r.a * 0.5;
        Self {
            start,
            frame,
            end: None,
            path: Path::Polynomial {
                c,
                until: f64::INFINITY,
                rest: r.p,
            },
        }
    }

    /// A ramped circle in the table frame from `start`.
    pub fn circle(start: Instant, circle: Circle) -> Self {
        Self {
            start,
            frame: Frame::Table,
            end: None,
            path: Path::Circle(circle),
        }
    }

    /// The instant after which the segment no longer changes shape (a polynomial's end); `None`
    /// for one that goes on.
    pub fn end(&self) -> Option<Instant> {
        self.end
    }

    /// The reference at `t`, in the segment's own frame. Before the start it is the start.
    pub fn at(&self, t: Instant) -> Ref3 {
        match &self.path {
            Path::Rest(p) => Ref3::at_rest(*p),
            Path::Polynomial { c, until, rest } => {
                let tau = t.seconds_since(self.start).max(0.0);
                if tau <= *until {
                    polynomial(c, tau)
                } else {
                    Ref3::at_rest(*rest)
                }
            }
            Path::Circle(c) => circle_at(c, t.seconds_since(self.start).max(0.0)),
        }
    }
}

fn circle_at(c: &Circle, tau: f64) -> Ref3 {
    let w = 2.0 * core::f64::consts::PI / c.period;
    let (phi, phid, phidd) = if tau < c.ramp {
        (w * tau * tau / (2.0 * c.ramp), w * tau / c.ramp, w / c.ramp)
    } else {
        (w * (tau - c.ramp / 2.0), w, 0.0)
    };
    let (sn, cs) = (libm::sin(phi), libm::cos(phi));
    let (r, s) = (c.radius, c.sense);
    Ref3 {
        p: Vector3::new(c.centre.x + r * cs, c.centre.y + s * r * sn, 0.0),
        v: Vector3::new(-r * sn * phid, s * r * cs * phid, 0.0),
        a: Vector3::new(
            -r * (sn * phidd + cs * phid * phid),
            s * r * (cs * phidd - sn * phid * phid),
            0.0,
        ),
    }
}

/// One reference as flown: a target segment and, while a re-plan settles, the transition onto
/// it. The transition is written in the target's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Channel {
    transition: Option<Segment>,
    target: Segment,
}

impl Channel {
    /// Flying `target` from now on, with no transition (a reference that starts afresh).
    pub fn new(target: Segment) -> Self {
        Self {
            transition: None,
            target,
        }
    }

    /// The target segment.
    pub fn target(&self) -> &Segment {
        &self.target
    }

    /// Whether a transition is still under way at `t`.
    pub fn settling(&self, t: Instant) -> bool {
        self.transition
            .as_ref()
            .and_then(|s| s.end())
            .is_some_and(|end| t < end)
    }

    /// The reference at `t` in the target's frame.
    pub fn local(&self, t: Instant) -> Ref3 {
        match &self.transition {
            Some(tr) if tr.end().is_some_and(|end| t < end) => tr.at(t),
            _ => self.target.at(t),
        }
    }

    /// The reference at `t` in the table frame, base-frame segments carried by `base`.
    pub fn at(&self, t: Instant, base: &BaseState) -> Ref3 {
        base.from_frame(self.target.frame, &self.local(t))
    }

    /// Re-plans onto `target` at `now`: a quintic from the reference as it is now (carried into
    /// the target's frame by `base` if the frame changes) to the target's state `settle` s
    /// later. Keeps the old plan if the transition cannot be built (non-finite values).
    pub fn replan(&mut self, now: Instant, base: &BaseState, target: Segment, settle: f64) {
        let from = if target.frame == self.target.frame {
            self.local(now)
        } else {
            base.into_frame(target.frame, &self.at(now, base))
        };
        let Some(arrive) = crate::base::time::Duration::from_secs_f64(settle).map(|d| now + d)
        else {
            return;
        };
        let to = target.at(arrive);
        if let Some(tr) = Segment::quintic(now, target.frame, &from, &to, settle) {
            self.transition = Some(tr);
            self.target = target;
        }
    }
}

/// The shortest time, from `shortest` up in steps of √2, in which the quintic from `from` to
/// `to` keeps every (x, y) acceleration within `accel` (m/s²) and θ's within `angular`
/// (rad/s²); `longest` if none does. Sampled at 32 points: a quintic's acceleration is a cubic,
/// so between samples it overshoots by far less than the margin a limit leaves.
///
/// An end that already accelerates harder than a limit raises that limit to its own
/// acceleration: no duration changes where the quintic starts or ends, and refusing every
/// duration would hand back `longest`, a transition so slow that the reference wanders off on
/// the velocity it started with.
pub fn settle_time(
    from: &Ref3,
    to: &Ref3,
    accel: f64,
    angular: f64,
    shortest: f64,
    longest: f64,
) -> f64 {
    let linear = |r: &Ref3| libm::hypot(r.a[0], r.a[1]);
    let accel = accel.max(linear(from)).max(linear(to));
    let angular = angular.max(libm::fabs(from.a[2])).max(libm::fabs(to.a[2]));
    let mut t = shortest;
    while t < longest {
        let c = quintic(from, to, t);
        let within = (0..=32).all(|k| {
            let r = polynomial(&c, t * f64::from(k) / 32.0);
            libm::hypot(r.a[0], r.a[1]) <= accel && libm::fabs(r.a[2]) <= angular
        });
        if within {
            return t;
        }
        t *= core::f64::consts::SQRT_2;
    }
    longest
}

#[cfg(test)]
mod tests {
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
}
