//! Guidance (medium group, 50 Hz): every reference the controller flies, as [`segment`]s.
//!
//! | mode | base | tips | object |
//! |---|---|---|---|
//! | StationKeep | held at the station point | circles | — |
//! | EndpointTrack | (free-floating) | circles | — |
//! | Slew | centre of mass on a minimum-jerk line to the station point (paper §8) | held | — |
//! | Capture | a quintic to the intercept, arriving with the target's velocity, re-planned at 50 Hz as the track improves, then following the intercept | held; each drawn onto its cup once the cup is within reach | — |
//! | TwoArmCarry | held where the grasp was made | held | held relative to the base, or flown along a commanded move |
//! | Release | backs away from the object on a minimum-jerk line | held | held until the plungers are out |
//!
//! Every re-plan — a mode change, a grasp, a station point, an object move, a new track — is a
//! transition from the reference as it is onto the new one (see [`segment::Channel`]), so the
//! references stay continuous in position, velocity and acceleration. Mode changes reach guidance
//! through [`Guidance::on_transition`], in the cycle they happen; grasps through
//! [`Guidance::on_grasp`]; commands through [`Guidance::set_station_point`] and
//! [`Guidance::move_object`]. The fast group samples the segments ([`Guidance::sample`]) and asks
//! which grippers are ready to seat ([`Guidance::seat_request`]).

use dynamics::arl::Configuration;
use dynamics::{Vector2, rotate_by};

use crate::base::hw::Pose2;
use crate::base::time::{Duration, Instant};
use crate::components::controller::{BasePoint, BaseReference, References};
use crate::components::estimator::{Estimate, GraspChange, KnownObject};
use crate::components::modes::{Mode, Transition};
use crate::components::segment::{self, Channel, Circle, Frame, Ref3, Segment, Vector3};
use crate::components::tracker::Tracks;
use crate::dict::cmd::ObjectMove;

/// Distance from a tip's held position within which Capture draws it onto its cup (m).
pub const CAPTURE_REACH: f64 = 0.08;

/// A gripper is ready to seat when its tip is this close to its cup (m) and moves with it to
/// within this speed (m/s): over the plunger's 0.2 s stroke the tip then stays well inside the
/// cup's 1 cm lead-in.
pub const GRIP_DISTANCE: f64 = 0.004;
/// See [`GRIP_DISTANCE`].
pub const GRIP_SPEED: f64 = 0.008;

/// Time a tip takes from its held position onto its cup once the cup is in reach (s): a step
/// would ask the arm for several N·m.
pub const REACH_TIME: f64 = 1.5;

/// Peak acceleration the base's plans allow (m/s²): a quarter of what the jets give the 50 kg
/// robot, leaving the rest for the feedback (a plan at the jets' limit saturates them for
/// seconds and the base estimate drifts).
pub const BASE_ACCEL: f64 = 0.04;

/// Peak angular acceleration the base's plans allow (rad/s²).
pub const BASE_ANGULAR_ACCEL: f64 = 0.05;

/// Shortest capture approach (s).
pub const CAPTURE_MIN_DURATION: f64 = 2.0;

/// How far the base backs away from a released object (m), and in how long (s).
pub const RELEASE_BACKOFF: f64 = 0.1;
/// See [`RELEASE_BACKOFF`].
pub const RELEASE_TIME: f64 = 4.0;

/// Horizons of the followers (s): the base after the intercept, a tip on its cup. A receding
/// quintic of horizon T follows with poles near −3/T: about 2 rad/s for the base (its station
/// keeping's own bandwidth), 10 rad/s for a tip.
const BASE_FOLLOW: f64 = 1.5;
const TIP_FOLLOW: f64 = 0.3;

/// Before a planned arrival, re-plans aim at the arrival itself (a shrinking horizon) until
/// this long before it, then let the last plan land (s): a re-plan's initial jerk grows as
/// 1/T³, so a late change of the target is better left to the follower after the arrival.
const BASE_LAST_CALL: f64 = 0.5;
const TIP_LAST_CALL: f64 = 0.1;

/// Peak acceleration of a tip's transitions (m/s²): an 8 cm reach then takes the 1.5 s of
/// [`REACH_TIME`], and a tip already over its cup only the time to match the cup's velocity.
const TIP_ACCEL: f64 = 0.2;

/// Shortest transition of a tip's reference (s).
const TIP_SETTLE_MIN: f64 = 0.2;

/// Transition of the base's reference when a release begins (s).
const RELEASE_SETTLE: f64 = 0.5;

/// Bounds of a base transition sized by [`segment::settle_time`] (s).
const BASE_SETTLE_MIN: f64 = 1.0;
const BASE_SETTLE_MAX: f64 = 60.0;

/// A slew is complete when the centre of mass is this close to the station point (m) and this
/// slow (m/s), after its planned duration.
const SLEW_DONE_DISTANCE: f64 = 0.01;
const SLEW_DONE_SPEED: f64 = 0.005;

/// Circles the tips follow in endpoint tracking and, with the base held, in station keeping.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipCircle {
    /// Radius (m).
    pub radius: f64,
    /// Period of one revolution (s).
    pub period: f64,
    /// Time over which the angular rate ramps up from rest (s).
    pub ramp: f64,
}

/// A centre-of-mass slew.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlewProfile {
    /// Duration of the minimum-jerk move (s).
    pub duration: f64,
}

/// Settings of guidance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuidanceConfig {
    /// Tip circles.
    pub circle: TipCircle,
    /// Slew timing.
    pub slew: SlewProfile,
    /// The object the grippers may close on, if the mission knows it.
    pub object: Option<KnownObject>,
}

impl GuidanceConfig {
    /// 5 cm circles in 10 s ramped over 2 s, 12 s slews, no object.
    pub const DEFAULT: GuidanceConfig = GuidanceConfig {
        circle: TipCircle {
            radius: 0.05,
            period: 10.0,
            ramp: 2.0,
        },
        slew: SlewProfile { duration: 12.0 },
        object: None,
    };
}

/// What Capture has planned.
#[derive(Clone, Copy, Debug, PartialEq)]
struct CapturePlan {
    /// The cup each tip goes for (none: that tip stays held).
    cups: [Option<usize>; 2],
    /// Where each tip was held at entry, base frame (m).
    held: [Vector2<f64>; 2],
    /// When the base's approach arrives at the intercept; `None` without a target.
    arrival: Option<Instant>,
    /// When each reaching tip is due on its cup.
    reach: [Option<Instant>; 2],
    /// Something is held: nothing more to plan.
    holding: bool,
}

/// What the current mode asks of guidance.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// No references (Safe, Idle).
    Off,
    /// Base held at the station point, tips on circles.
    Station,
    /// Tips on circles, base free.
    Track,
    /// Centre of mass slewing to the station point.
    Slew { end: Instant, complete: bool },
    /// Intercept and grasp.
    Capture(CapturePlan),
    /// Carrying.
    Carry,
    /// Backing away from what was let go.
    Release { end: Instant },
}

/// Guidance.
#[derive(Clone, Copy, Debug)]
pub struct Guidance {
    cfg: GuidanceConfig,
    station: Pose2,
    phase: Phase,
    base: Option<(BasePoint, Channel)>,
    tips: [Option<Channel>; 2],
    object: Option<Channel>,
}

fn after(now: Instant, s: f64) -> Instant {
    now + Duration::from_secs_f64(s).unwrap_or(Duration::ZERO)
}

fn xy(v: Vector2<f64>) -> Vector3 {
    Vector3::new(v.x, v.y, 0.0)
}

impl Guidance {
    /// Guidance with no references yet, the station point at the table's centre.
    pub const fn new(cfg: GuidanceConfig) -> Self {
        Self {
            cfg,
            station: Pose2 {
                x: 0.0,
                y: 0.0,
                theta: 0.0,
            },
            phase: Phase::Off,
            base: None,
            tips: [None; 2],
            object: None,
        }
    }

    /// The slew has ended where it was aimed.
    pub fn slew_complete(&self) -> bool {
        matches!(self.phase, Phase::Slew { complete: true, .. })
    }

    /// The release's back-away has ended and nothing is held.
    pub fn release_complete(&self, now: Instant, est: &Estimate) -> bool {
        matches!(self.phase, Phase::Release { end } if now >= end)
            && est.robot.held_object().is_none()
    }

    /// Every reference at `now` in the table frame, base-frame segments carried by the estimate.
    pub fn sample(&self, now: Instant, est: &Estimate) -> References {
        References {
            base: self.sample_base(now, est),
            tips: self.sample_tips(now, est),
            object: self.sample_object(now, est),
        }
    }

    /// The base's reference at `now` (table frame), if it has one.
    pub fn sample_base(&self, now: Instant, est: &Estimate) -> Option<BaseReference> {
        // By reference: a channel is two segments, a few hundred bytes to copy.
        self.base.as_ref().map(|(point, ch)| BaseReference {
            point: *point,
            r: ch.at(now, &est.base()),
        })
    }

    /// The tips' references at `now` (table frame).
    pub fn sample_tips(&self, now: Instant, est: &Estimate) -> [Option<Ref3>; 2] {
        let base = est.base();
        [0, 1].map(|a| self.tips[a].as_ref().map(|c| c.at(now, &base)))
    }

    /// The carried object's reference at `now` (table frame), while one is carried.
    pub fn sample_object(&self, now: Instant, est: &Estimate) -> Option<Ref3> {
        self.object.as_ref().map(|c| c.at(now, &est.base()))
    }

    /// A mode change: the new mode's references, each a transition from what was flown.
    pub fn on_transition(&mut self, t: &Transition, now: Instant, est: &Estimate, tracks: &Tracks) {
        // A release ends with the base held where it backed away to, not flown back to a
        // station point set before the grasp.
        if t.from == Mode::Release && t.to == Mode::StationKeep {
            self.station = est.pose2();
        }
        let closed = matches!(
            est.robot.configuration(),
            Configuration::TwoArmHolding { .. }
        );
        if !closed {
            self.object = None;
        }
        self.phase = match t.to {
            Mode::Safe | Mode::Idle => {
                self.base = None;
                self.tips = [None; 2];
                self.object = None;
                Phase::Off
            }
            Mode::StationKeep => {
                self.hold_base_at_station(now, est);
                self.circle_tips(now, est);
                Phase::Station
            }
            Mode::EndpointTrack => {
                self.base = None;
                self.circle_tips(now, est);
                Phase::Track
            }
            Mode::Slew => {
                // The centre of mass from where it is (the reference was for another point);
                // the heading from where its reference is.
                let c = est.kin.system_com;
                let heading = self.base_position(now, est)[2];
                let from = Vector3::new(c.x, c.y, heading);
                let to = Vector3::new(self.station.x, self.station.y, self.station.theta);
                let d = self.cfg.slew.duration;
                self.base = Segment::min_jerk(now, Frame::Table, from, to, d)
                    .map(|s| (BasePoint::CentreOfMass, Channel::new(s)));
                self.hold_tips(now, est);
                Phase::Slew {
                    end: after(now, d),
                    complete: false,
                }
            }
            Mode::Capture => {
                self.hold_tips(now, est);
                let held = core::array::from_fn(|a| est.tip_in_base_frame(a));
                let mut plan = CapturePlan {
                    cups: self.capture_pairing(est, tracks, &held),
                    held,
                    arrival: None,
                    reach: [None; 2],
                    holding: est.robot.held_object().is_some(),
                };
                self.plan_approach(&mut plan, now, est, tracks);
                // A cup already in reach is reached for at once, not a guidance cycle later.
                if !plan.holding {
                    self.follow_capture(&mut plan, now, est, tracks);
                }
                Phase::Capture(plan)
            }
            Mode::TwoArmCarry => Phase::Carry,
            Mode::Release => {
                let start = self.base_position(now, est);
                let d = backoff_direction(est, tracks) * RELEASE_BACKOFF;
                if let Some(s) = Segment::min_jerk(
                    now,
                    Frame::Table,
                    start,
                    start + Vector3::new(d.x, d.y, 0.0),
                    RELEASE_TIME,
                ) {
                    self.fly_base(now, est, s, RELEASE_SETTLE);
                }
                self.hold_tips(now, est);
                Phase::Release {
                    end: after(now, RELEASE_TIME),
                }
            }
        };
    }

    /// A change of what is held, in the fast cycle the model made it. Taking hold of something
    /// holds everything where it is; letting go of the closed chain drops the object's
    /// reference.
    pub fn on_grasp(&mut self, change: GraspChange, now: Instant, est: &Estimate) {
        match change {
            GraspChange::Took(config) => {
                // Whatever was caught now moves with the robot: the base stops chasing it. A
                // gripper already sent down stays down (the gripper manager's latch), so a
                // two-cup object whose second plunger is on its way seats on both. Caught on
                // one pin, the other tip goes on reaching for its cup, which now swings on
                // that pin, slowly, relative to the base: it seats when it is over it.
                let mut reaching = [false; 2];
                if let Phase::Capture(plan) = &mut self.phase {
                    plan.holding = true;
                    plan.arrival = None;
                    let free = match config {
                        Configuration::OneArmHolding { arm } => 1usize.checked_sub(arm),
                        _ => None,
                    };
                    for (a, (reach, r)) in plan.reach.iter_mut().zip(&mut reaching).enumerate() {
                        if Some(a) != free {
                            *reach = None;
                        }
                        *r = reach.is_some();
                    }
                }
                if self.phase != Phase::Off {
                    if self.base.is_some() {
                        let here = Vector3::from(est.pose);
                        self.fly_base_sized(now, est, Segment::hold(now, Frame::Table, here));
                    }
                    self.hold_tips_but(now, est, reaching);
                }
                if let (Configuration::TwoArmHolding { .. }, Some((pose, _))) =
                    (config, est.object())
                {
                    let local = est.base().to_base(&Ref3::at_rest(pose));
                    self.object = Some(Channel::new(Segment::hold(now, Frame::Base, local.p)));
                }
            }
            GraspChange::LetGo(config) => {
                if !matches!(config, Configuration::TwoArmHolding { .. }) {
                    self.object = None;
                }
            }
        }
    }

    /// An arm disabled for a dead motor ([`Estimate::limp`]): in a Capture that holds nothing
    /// yet, its cup goes to the other arm, the cups re-paired and the base's approach re-planned
    /// from the tips' held places.
    pub fn on_arm_disabled(&mut self, now: Instant, est: &Estimate, tracks: &Tracks) {
        if let Phase::Capture(mut plan) = self.phase
            && !plan.holding
        {
            plan.cups = self.capture_pairing(est, tracks, &plan.held);
            plan.reach = [None; 2];
            self.plan_approach(&mut plan, now, est, tracks);
            self.follow_capture(&mut plan, now, est, tracks);
            self.phase = Phase::Capture(plan);
        }
    }

    /// A new station point: held from now on where the mode holds the base there.
    pub fn set_station_point(&mut self, p: Pose2, now: Instant, est: &Estimate) {
        self.station = p;
        if self.phase == Phase::Station {
            self.hold_base_at_station(now, est);
        }
    }

    /// Moves the carried object by `m` (base frame) from where its reference is now, on a
    /// quintic that comes to rest after `m.duration`; moves chain. `false` if nothing is carried.
    pub fn move_object(&mut self, m: &ObjectMove, now: Instant, est: &Estimate) -> bool {
        let Some(ch) = &mut self.object else {
            return false;
        };
        let here = ch.local(now).p;
        let target = Segment::hold(now, Frame::Base, here + Vector3::new(m.dx, m.dy, m.dtheta));
        ch.replan(now, &est.base(), target, m.duration);
        true
    }

    /// The medium-group cycle: re-plans onto live targets (the intercept, the cups) and judges
    /// the slew's end.
    pub fn step(&mut self, now: Instant, est: &Estimate, tracks: &Tracks) {
        match self.phase {
            // Once something is held and no tip reaches any more, this changes nothing.
            Phase::Capture(mut plan) => {
                self.follow_capture(&mut plan, now, est, tracks);
                self.phase = Phase::Capture(plan);
            }
            Phase::Slew {
                end,
                complete: false,
            } if now >= end => {
                let c = est.kin.system_com;
                let v = est.kin.system_com_velocity;
                let miss = libm::hypot(self.station.x - c.x, self.station.y - c.y);
                if miss < SLEW_DONE_DISTANCE && v.norm() < SLEW_DONE_SPEED {
                    self.phase = Phase::Slew {
                        end,
                        complete: true,
                    };
                }
            }
            _ => {}
        }
    }

    /// Grippers ready to go down in Capture: a reaching tip within [`GRIP_DISTANCE`] of its
    /// cup and moving with it to within [`GRIP_SPEED`] (bit per gripper).
    pub fn seat_request(&self, est: &Estimate, tracks: &Tracks) -> u8 {
        let Phase::Capture(plan) = self.phase else {
            return 0;
        };
        let mut bits = 0;
        for a in 0..2 {
            if plan.reach[a].is_none() || est.limp[a] {
                continue;
            }
            let Some(cup) = self.cup_motion(&plan, a, tracks) else {
                continue;
            };
            let (tip, tv) = (est.tip(a), est.tip_velocity(a));
            if libm::hypot(cup.p[0] - tip.x, cup.p[1] - tip.y) < GRIP_DISTANCE
                && libm::hypot(cup.v[0] - tv.x, cup.v[1] - tv.y) < GRIP_SPEED
            {
                bits |= 1 << a;
            }
        }
        bits
    }

    /// Where the base's reference has its origin now, or the estimate if it has none (or
    /// flies the centre of mass).
    fn base_position(&self, now: Instant, est: &Estimate) -> Vector3 {
        match &self.base {
            Some((BasePoint::Origin, ch)) => ch.at(now, &est.base()).p,
            _ => Vector3::from(est.pose),
        }
    }

    /// Flies the base's origin onto `target`: a transition of `settle` s from the reference as
    /// it is, or from the estimate if the base was not flown (or flew the centre of mass).
    fn fly_base(&mut self, now: Instant, est: &Estimate, target: Segment, settle: f64) {
        let base = est.base();
        match &mut self.base {
            Some((BasePoint::Origin, ch)) => ch.replan(now, &base, target, settle),
            _ => {
                let here = Ref3 {
                    p: Vector3::from(est.pose),
                    v: Vector3::from(est.velocity),
                    a: Vector3::zeros(),
                };
                let mut ch = Channel::new(Segment::extrapolation(now, Frame::Table, &here));
                ch.replan(now, &base, target, settle);
                self.base = Some((BasePoint::Origin, ch));
            }
        }
    }

    /// As [`Guidance::fly_base`], the transition as short as the base's acceleration limits
    /// allow (at least [`BASE_SETTLE_MIN`]).
    fn fly_base_sized(&mut self, now: Instant, est: &Estimate, target: Segment) {
        let from = match &self.base {
            Some((BasePoint::Origin, ch)) => ch.at(now, &est.base()),
            _ => Ref3 {
                p: Vector3::from(est.pose),
                v: Vector3::from(est.velocity),
                a: Vector3::zeros(),
            },
        };
        let settle = segment::settle_time(
            &from,
            &target.at(now),
            BASE_ACCEL,
            BASE_ANGULAR_ACCEL,
            BASE_SETTLE_MIN,
            BASE_SETTLE_MAX,
        );
        self.fly_base(now, est, target, settle);
    }

    fn hold_base_at_station(&mut self, now: Instant, est: &Estimate) {
        let s = self.station;
        let target = Segment::hold(now, Frame::Table, Vector3::new(s.x, s.y, s.theta));
        self.fly_base_sized(now, est, target);
    }

    /// Both tips held where they are relative to the base (transitions from what they flew).
    fn hold_tips(&mut self, now: Instant, est: &Estimate) {
        self.hold_tips_but(now, est, [false; 2]);
    }

    /// As [`Guidance::hold_tips`], leaving the tips marked in `keep` on their references.
    fn hold_tips_but(&mut self, now: Instant, est: &Estimate, keep: [bool; 2]) {
        let base = est.base();
        for (a, kept) in keep.into_iter().enumerate() {
            if kept {
                continue;
            }
            let target = Segment::hold(now, Frame::Base, xy(est.tip_in_base_frame(a)));
            match &mut self.tips[a] {
                Some(ch) => {
                    let settle = tip_settle(&ch.at(now, &base), &base.to_table(&target.at(now)));
                    ch.replan(now, &base, target, settle)
                }
                none => *none = Some(Channel::new(target)),
            }
        }
    }

    /// Both tips on circles starting where their references are (or the tips, if none).
    fn circle_tips(&mut self, now: Instant, est: &Estimate) {
        let base = est.base();
        let c = self.cfg.circle;
        for a in 0..2 {
            let start = match &self.tips[a] {
                Some(ch) => {
                    let p = ch.at(now, &base).p;
                    Vector2::new(p[0], p[1])
                }
                None => est.tip(a),
            };
            let target = Segment::circle(
                now,
                Circle {
                    centre: start - Vector2::new(c.radius, 0.0),
                    radius: c.radius,
                    period: c.period,
                    ramp: c.ramp,
                    sense: if a == 0 { 1.0 } else { -1.0 },
                },
            );
            match &mut self.tips[a] {
                Some(ch) => {
                    let settle = tip_settle(&ch.at(now, &base), &target.at(now));
                    ch.replan(now, &base, target, settle)
                }
                none => *none = Some(Channel::new(target)),
            }
        }
    }

    /// The cup each tip takes in Capture. Two cups: the pairing whose cup-to-cup line points
    /// the way the held tips' line does, so that one translation of the base brings both tips
    /// onto their cups. One cup: the tip held nearer to it; the other stays held. A limp arm
    /// takes none: the other takes the one cup, or of two the nearer (and the object hangs on
    /// its pin).
    fn capture_pairing(
        &self,
        est: &Estimate,
        tracks: &Tracks,
        held: &[Vector2<f64>; 2],
    ) -> [Option<usize>; 2] {
        let (Some(object), Some(track)) = (self.cfg.object, tracks[0]) else {
            return [None; 2];
        };
        // `a` is an arm, 0 or 1; `& 1` says so to the optimiser (no bounds check left).
        let held_at = |a: usize| {
            Vector2::new(est.pose[0], est.pose[1]) + rotate_by(est.pose[2], &held[a & 1])
        };
        if let Some(healthy) = match est.limp {
            [false, false] => None,
            [true, false] => Some(1),
            [false, true] => Some(0),
            [true, true] => return [None; 2],
        } {
            let cups = object.cups.clamp(1, 2);
            let near = (0..cups)
                .min_by(|&c, &d| {
                    let dist =
                        |c: usize| (track.point(&object.params.cups[c]) - held_at(healthy)).norm();
                    dist(c).total_cmp(&dist(d))
                })
                .unwrap_or(0);
            let mut out = [None; 2];
            if let Some(slot) = out.get_mut(healthy) {
                *slot = Some(near);
            }
            return out;
        }
        if object.cups < 2 {
            let cup = track.point(&object.params.cups[0]);
            return if (cup - held_at(1)).norm() < (cup - held_at(0)).norm() {
                [None, Some(0)]
            } else {
                [Some(0), None]
            };
        }
        let tips = rotate_by(est.pose[2], &(held[1] - held[0]));
        let cups = rotate_by(
            track.pose.theta,
            &(object.params.cups[1] - object.params.cups[0]),
        );
        let c0 = usize::from(tips.dot(&cups) < 0.0);
        [Some(c0), Some(1 - c0)]
    }

    /// Where the base should be, and how fast it should move, for the tracked cups to sit where
    /// their tips were held at Capture entry (on average over the tips that have a cup).
    fn intercept(
        &self,
        plan: &CapturePlan,
        est: &Estimate,
        tracks: &Tracks,
    ) -> Option<(Vector2<f64>, Vector2<f64>)> {
        let object = self.cfg.object?;
        let track = tracks[0]?;
        let (mut mid, mut held_mid, mut n) = (Vector2::zeros(), Vector2::zeros(), 0.0);
        for a in 0..2 {
            if let Some(cup) = plan.cups[a].and_then(|c| object.params.cups.get(c)) {
                mid += cup;
                held_mid += plan.held[a];
                n += 1.0;
            }
        }
        if n == 0.0 {
            return None;
        }
        let motion = track.point_motion(&(mid / n));
        let off = rotate_by(est.pose[2], &(held_mid / n));
        Some((
            Vector2::new(motion.p[0] - off.x, motion.p[1] - off.y),
            Vector2::new(motion.v[0], motion.v[1]),
        ))
    }

    /// The intercept as a segment to follow from `now`: where it is, drifting with the target,
    /// at the station point's heading.
    fn intercept_target(
        &self,
        plan: &CapturePlan,
        now: Instant,
        est: &Estimate,
        tracks: &Tracks,
    ) -> Option<Segment> {
        let (p, v) = self.intercept(plan, est, tracks)?;
        Some(Segment::extrapolation(
            now,
            Frame::Table,
            &Ref3 {
                p: Vector3::new(p.x, p.y, self.station.theta),
                v: Vector3::new(v.x, v.y, 0.0),
                a: Vector3::zeros(),
            },
        ))
    }

    /// The approach: its duration from the distance at [`BASE_ACCEL`] (a minimum-jerk move of
    /// length d in T peaks at 5.77 d / T²), then a quintic arriving on the intercept with the
    /// target's velocity.
    fn plan_approach(
        &mut self,
        plan: &mut CapturePlan,
        now: Instant,
        est: &Estimate,
        tracks: &Tracks,
    ) {
        if plan.holding {
            return;
        }
        let Some((p, _)) = self.intercept(plan, est, tracks) else {
            return;
        };
        let dist = libm::hypot(p.x - est.pose[0], p.y - est.pose[1]);
        let duration = libm::sqrt(5.77 * dist / BASE_ACCEL).max(CAPTURE_MIN_DURATION);
        if let Some(target) = self.intercept_target(plan, now, est, tracks) {
            self.fly_base(now, est, target, duration);
            plan.arrival = Some(after(now, duration));
        }
    }

    /// The motion of the cup tip `a` goes for, by the track (θ left at zero: a tip's).
    fn cup_motion(&self, plan: &CapturePlan, a: usize, tracks: &Tracks) -> Option<Ref3> {
        let object = self.cfg.object?;
        let track = tracks[0]?;
        let mut m = track.point_motion(object.params.cups.get(plan.cups.get(a).copied()??)?);
        m.p[2] = 0.0;
        m.v[2] = 0.0;
        Some(m)
    }

    /// Capture's re-plans at 50 Hz: the base onto the intercept as the track has it now
    /// (arriving at the planned time, then following), each tip onto its cup once in reach.
    fn follow_capture(
        &mut self,
        plan: &mut CapturePlan,
        now: Instant,
        est: &Estimate,
        tracks: &Tracks,
    ) {
        // The intercept is worked out only when a re-plan is due.
        if let Some(arrival) = plan.arrival
            && let Some(h) = horizon(now, arrival, BASE_LAST_CALL, BASE_FOLLOW)
            && let Some(target) = self.intercept_target(plan, now, est, tracks)
        {
            self.fly_base(now, est, target, h);
        }
        let base = est.base();
        for a in 0..2 {
            // Something held: only a tip still reaching goes on.
            if plan.holding && plan.reach[a].is_none() {
                continue;
            }
            let Some(cup) = self.cup_motion(plan, a, tracks) else {
                continue;
            };
            let held_at =
                Vector2::new(est.pose[0], est.pose[1]) + rotate_by(est.pose[2], &plan.held[a]);
            let d = libm::hypot(cup.p[0] - held_at.x, cup.p[1] - held_at.y);
            let onto_cup = Segment::extrapolation(now, Frame::Table, &cup);
            let Some(ch) = &mut self.tips[a] else {
                continue;
            };
            plan.reach[a] = match plan.reach[a] {
                None if d <= CAPTURE_REACH => {
                    let settle = tip_settle(&ch.at(now, &base), &cup);
                    ch.replan(now, &base, onto_cup, settle);
                    Some(after(now, settle))
                }
                // The cup got away: back to where the tip was held.
                Some(_) if d > 2.0 * CAPTURE_REACH => {
                    let back = Segment::hold(now, Frame::Base, xy(plan.held[a]));
                    ch.replan(now, &base, back, REACH_TIME);
                    None
                }
                Some(due) => {
                    if let Some(h) = horizon(now, due, TIP_LAST_CALL, TIP_FOLLOW) {
                        ch.replan(now, &base, onto_cup, h);
                    }
                    Some(due)
                }
                None => None,
            };
        }
    }
}

/// The horizon of a re-plan at `now` onto a target due at `due`: the time left while more than
/// `last_call` is; none in the last call (the plan in flight lands); after the arrival, the
/// follower's `follow`.
fn horizon(now: Instant, due: Instant, last_call: f64, follow: f64) -> Option<f64> {
    let left = due.seconds_since(now);
    if left >= last_call {
        Some(left)
    } else if left > 0.0 {
        None
    } else {
        Some(follow)
    }
}

/// How long a tip's reference takes from `from` to `to` within [`TIP_ACCEL`] (s).
fn tip_settle(from: &Ref3, to: &Ref3) -> f64 {
    segment::settle_time(
        from,
        to,
        TIP_ACCEL,
        f64::INFINITY,
        TIP_SETTLE_MIN,
        REACH_TIME,
    )
}

/// Away from the object being let go: from its tracked centre to the base, or straight back
/// along the base's −x (the arms reach along +x) when it is not tracked.
fn backoff_direction(est: &Estimate, tracks: &Tracks) -> Vector2<f64> {
    if let Some(t) = tracks[0] {
        let d = Vector2::new(est.pose[0] - t.pose.x, est.pose[1] - t.pose.y);
        let n = d.norm();
        if n > 1e-3 {
            return d / n;
        }
    }
    rotate_by(est.pose[2], &Vector2::new(-1.0, 0.0))
}

#[cfg(test)]
mod tests {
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
        pose.theta =
            libm::atan2(d.y, d.x) - libm::atan2(cups[1].y - cups[0].y, cups[1].x - cups[0].x);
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
        let theta =
            libm::atan2(d.y, d.x) - libm::atan2(cups[1].y - cups[0].y, cups[1].x - cups[0].x);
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
        let along =
            libm::atan2(d.y, d.x) - libm::atan2(cups[1].y - cups[0].y, cups[1].x - cups[0].x);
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
}
