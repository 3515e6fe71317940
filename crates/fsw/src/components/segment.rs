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
mod tests;
