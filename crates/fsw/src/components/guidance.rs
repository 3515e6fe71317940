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

mod tuning;

pub use tuning::*;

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
mod tests;
