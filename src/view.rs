//! What the ground knows of the flight software: housekeeping reports and events as they came
//! down, read with the flight software's dictionaries ([`fsw::tlm`], [`fsw::pus`]). Nothing here
//! reads flight memory; criteria and log topics on flight-software quantities come from here.

use fsw::controller::BasePoint;
use fsw::events::EventArgs;
use fsw::hw::{JOINT_COUNT, Pose2};
use fsw::modes::Mode;
use fsw::pus::{HK_COUNT, HK_STRUCTURES, HkStructure, MAX_HK_POINTS};
use fsw::sched::ROBOT_BASE_HZ;
use fsw::tlm::{Point, ref_flags};

/// One housekeeping report as it came down.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Housekeeping {
    /// Its on-board timestamp (s).
    pub t: f64,
    /// Its structure.
    pub structure: &'static HkStructure,
    /// Its points' values, in structure order.
    pub values: [f64; MAX_HK_POINTS],
}

impl Housekeeping {
    /// The report of structure `sid` at `t`, or `None` for a structure the dictionary lacks.
    pub fn new(t: f64, sid: u8, values: [f64; MAX_HK_POINTS]) -> Option<Self> {
        HK_STRUCTURES
            .iter()
            .find(|s| s.sid == sid)
            .map(|structure| Self {
                t,
                structure,
                values,
            })
    }

    /// The values of its points (structure order).
    pub fn points(&self) -> &[f64] {
        &self.values[..self.structure.points.len()]
    }

    /// Point `p`'s value, if this structure carries it.
    pub fn get(&self, p: Point) -> Option<f64> {
        let i = self.structure.points.iter().position(|&q| q == p)?;
        Some(self.values[i])
    }

    fn pose(&self, x: Point, y: Point, theta: Point) -> Option<Pose2> {
        Some(Pose2 {
            x: self.get(x)?,
            y: self.get(y)?,
            theta: self.get(theta)?,
        })
    }

    /// When the fast cycle its estimate and references are from ran (s, on board): the instant
    /// they are of, which the report's own timestamp (its slow cycle's) is not.
    pub fn fast_cycle_time(&self) -> Option<f64> {
        Some(self.get(Point::FastTick)? / f64::from(ROBOT_BASE_HZ))
    }

    /// The base estimate and its velocity [vx, vy (m/s), ω (rad/s)], from an `estimate`
    /// report.
    pub fn estimate(&self) -> Option<(Pose2, [f64; 3])> {
        let pose = self.pose(Point::EstX, Point::EstY, Point::EstTheta)?;
        let v = [
            self.get(Point::EstVx)?,
            self.get(Point::EstVy)?,
            self.get(Point::EstOmega)?,
        ];
        Some((pose, v))
    }

    /// The references flown, from a `references` report.
    pub fn references(&self) -> Option<Flown> {
        let flags = self.get(Point::RefFlags)? as u8;
        let tips = [
            [self.get(Point::TipRef0X)?, self.get(Point::TipRef0Y)?],
            [self.get(Point::TipRef1X)?, self.get(Point::TipRef1Y)?],
        ];
        let base = self.pose(Point::BaseRefX, Point::BaseRefY, Point::BaseRefTheta)?;
        let object = self.pose(Point::ObjectRefX, Point::ObjectRefY, Point::ObjectRefTheta)?;
        let point = if flags & ref_flags::BASE_AT_COM != 0 {
            BasePoint::CentreOfMass
        } else {
            BasePoint::Origin
        };
        Some(Flown {
            tips: (flags & ref_flags::TIPS != 0).then_some(tips),
            base: (flags & ref_flags::BASE != 0).then_some((point, base)),
            object: (flags & ref_flags::OBJECT != 0).then_some(object),
        })
    }

    /// The commanded joint torques (N·m), from a `control` report.
    pub fn torques(&self) -> Option<[f64; JOINT_COUNT]> {
        Some([
            self.get(Point::Torque0)?,
            self.get(Point::Torque1)?,
            self.get(Point::Torque2)?,
            self.get(Point::Torque3)?,
        ])
    }

    /// The mode, from a `status` report.
    pub fn mode(&self) -> Option<Mode> {
        Mode::from_u8(self.get(Point::Mode)? as u8)
    }
}

/// The references the flight software flew in one cycle, as downlinked (table frame).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Flown {
    /// Each tip's (m), when the arms fly the tips.
    pub tips: Option<[[f64; 2]; 2]>,
    /// The base's: which point, and where it should be.
    pub base: Option<(BasePoint, Pose2)>,
    /// The carried object's, while carrying.
    pub object: Option<Pose2>,
}

/// One thing the downlink said of the mode.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ModeFix {
    /// On-board time (s).
    t: f64,
    /// The mode from then on.
    mode: Mode,
    /// The mode until then, when the report was a change.
    before: Option<Mode>,
}

/// The ground's picture of the flight software, built from the downlink alone.
#[derive(Clone, Debug, Default)]
pub struct GroundView {
    modes: Vec<ModeFix>,
    /// The newest thing told of the mode, by on-board time.
    latest_mode: Option<(f64, Mode)>,
    latest_estimate: Option<(f64, Pose2)>,
    /// Largest commanded joint torque magnitude in housekeeping (N·m).
    pub peak_torque: [f64; JOINT_COUNT],
    /// The latest `timing` report: longest execution of the fast, medium, slow and health
    /// groups (s), slips and overruns (counts).
    pub timing: Option<([f64; 4], u64, u64)>,
    /// Housekeeping reports received, per structure ID.
    pub reports: [u32; HK_COUNT],
}

impl GroundView {
    /// Takes in a housekeeping report.
    pub fn housekeeping(&mut self, hk: &Housekeeping) {
        if let Some(n) = self.reports.get_mut(usize::from(hk.structure.sid)) {
            *n += 1;
        }
        if let Some((pose, _)) = hk.estimate()
            && self.latest_estimate.is_none_or(|(t, _)| hk.t >= t)
        {
            self.latest_estimate = Some((hk.t, pose));
        }
        if let Some(tau) = hk.torques() {
            for (peak, t) in self.peak_torque.iter_mut().zip(tau) {
                *peak = peak.max(t.abs());
            }
        }
        if let Some(mode) = hk.mode() {
            self.fix(ModeFix {
                t: hk.t,
                mode,
                before: None,
            });
        }
        if let (Some(fast), Some(medium), Some(slow), Some(health), Some(slips), Some(overruns)) = (
            hk.get(Point::FastMaxExec),
            hk.get(Point::MediumMaxExec),
            hk.get(Point::SlowMaxExec),
            hk.get(Point::HealthMaxExec),
            hk.get(Point::Slips),
            hk.get(Point::Overruns),
        ) {
            self.timing = Some(([fast, medium, slow, health], slips as u64, overruns as u64));
        }
    }

    /// Takes in an event stamped `t` (on board, s): mode changes and heartbeats tell the mode.
    pub fn event(&mut self, t: f64, args: &EventArgs) {
        match *args {
            EventArgs::ModeChanged { from, to } => self.fix(ModeFix {
                t,
                mode: to,
                before: Some(from),
            }),
            EventArgs::Heartbeat { mode } => self.fix(ModeFix {
                t,
                mode,
                before: None,
            }),
            _ => {}
        }
    }

    /// Keeps a report of the mode, unless it only repeats the newest one (so that a long run's
    /// timeline holds its changes, not every report).
    fn fix(&mut self, f: ModeFix) {
        let repeat = f.before.is_none()
            && self
                .latest_mode
                .is_some_and(|(t, m)| f.t >= t && f.mode == m);
        if self.latest_mode.is_none_or(|(t, _)| f.t >= t) {
            self.latest_mode = Some((f.t, f.mode));
        }
        if !repeat {
            self.modes.push(f);
        }
    }

    /// The newest mode the downlink told of (Safe, the mode at boot, before any).
    pub fn mode(&self) -> Mode {
        self.latest_mode.map_or(Mode::Safe, |(_, m)| m)
    }

    /// The base pose of the newest estimate downlinked.
    pub fn latest_estimate(&self) -> Option<Pose2> {
        self.latest_estimate.map(|(_, p)| p)
    }

    /// The mode timeline: (time from which, mode), in time order, starting in Safe (the flight
    /// software's mode at boot) unless the first report says otherwise.
    pub fn mode_timeline(&self) -> Vec<(f64, Mode)> {
        let mut fixes = self.modes.clone();
        // A change and a report at the same instant: the report is of the mode after it.
        fixes.sort_by(|a, b| {
            a.t.total_cmp(&b.t)
                .then(b.before.is_some().cmp(&a.before.is_some()))
        });
        let first = fixes
            .first()
            .map_or(Mode::Safe, |f| f.before.unwrap_or(f.mode));
        let mut out = vec![(f64::NEG_INFINITY, first)];
        for f in fixes {
            if out.last().is_some_and(|&(_, m)| m != f.mode) {
                out.push((f.t, f.mode));
            }
        }
        out
    }

    /// The last mode the downlink told of.
    pub fn final_mode(&self) -> Mode {
        self.mode_timeline().last().map_or(Mode::Safe, |&(_, m)| m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(sid: u8, t: f64, set: &[(Point, f64)]) -> Housekeeping {
        let s = HK_STRUCTURES.iter().find(|s| s.sid == sid).unwrap();
        let mut values = [0.0; MAX_HK_POINTS];
        for &(p, v) in set {
            let i = s.points.iter().position(|&q| q == p).unwrap();
            values[i] = v;
        }
        Housekeeping::new(t, sid, values).unwrap()
    }

    #[test]
    fn references_read_by_their_flags() {
        let hk = report(
            4,
            1.0,
            &[
                (
                    Point::RefFlags,
                    f64::from(ref_flags::BASE | ref_flags::BASE_AT_COM),
                ),
                (Point::TipRef0X, 0.4),
                (Point::BaseRefX, 0.1),
                (Point::BaseRefTheta, -0.2),
            ],
        );
        let f = hk.references().unwrap();
        assert_eq!(f.tips, None);
        assert_eq!(f.object, None);
        let (point, p) = f.base.unwrap();
        assert_eq!((point, p.x, p.theta), (BasePoint::CentreOfMass, 0.1, -0.2));
        let hk = report(
            4,
            1.0,
            &[
                (
                    Point::RefFlags,
                    f64::from(ref_flags::TIPS | ref_flags::OBJECT),
                ),
                (Point::TipRef1Y, -0.3),
                (Point::ObjectRefY, 0.7),
            ],
        );
        let f = hk.references().unwrap();
        assert_eq!(f.tips.unwrap()[1][1], -0.3);
        assert_eq!(f.object.unwrap().y, 0.7);
        assert_eq!(f.base, None);
        // Another structure carries none of these.
        assert_eq!(report(3, 1.0, &[]).references(), None);
        assert!(Housekeeping::new(0.0, HK_COUNT as u8, [0.0; MAX_HK_POINTS]).is_none());
    }

    #[test]
    fn mode_timeline_from_changes_and_reports() {
        let mut v = GroundView::default();
        assert_eq!(v.mode_timeline(), vec![(f64::NEG_INFINITY, Mode::Safe)]);
        // Arrival order is not time order: a report that came down before an earlier change.
        v.housekeeping(&report(
            1,
            2.0,
            &[(Point::Mode, Mode::StationKeep as u8 as f64)],
        ));
        v.event(
            0.5,
            &EventArgs::ModeChanged {
                from: Mode::Idle,
                to: Mode::StationKeep,
            },
        );
        v.event(
            3.0,
            &EventArgs::ModeChanged {
                from: Mode::StationKeep,
                to: Mode::Safe,
            },
        );
        // The mode report at the instant of the change is of the mode after it.
        v.housekeeping(&report(1, 3.0, &[(Point::Mode, Mode::Safe as u8 as f64)]));
        assert_eq!(
            v.mode_timeline(),
            vec![
                (f64::NEG_INFINITY, Mode::Idle),
                (0.5, Mode::StationKeep),
                (3.0, Mode::Safe)
            ]
        );
        assert_eq!(v.final_mode(), Mode::Safe);
        assert_eq!(v.mode(), Mode::Safe);
        // Repeats of the newest mode are not kept; a change, and an older report, are.
        let kept = v.modes.len();
        v.housekeeping(&report(1, 3.2, &[(Point::Mode, Mode::Safe as u8 as f64)]));
        v.event(4.0, &EventArgs::Heartbeat { mode: Mode::Safe });
        assert_eq!(v.modes.len(), kept);
        v.housekeeping(&report(
            1,
            1.0,
            &[(Point::Mode, Mode::StationKeep as u8 as f64)],
        ));
        assert_eq!(v.modes.len(), kept + 1);
        assert_eq!(v.mode(), Mode::Safe);
    }

    #[test]
    fn latest_estimate_is_the_newest_by_time_and_torque_peaks_keep() {
        let mut v = GroundView::default();
        v.housekeeping(&report(
            3,
            2.0,
            &[(Point::EstX, 0.2), (Point::FastTick, 1996.0)],
        ));
        v.housekeeping(&report(3, 1.0, &[(Point::EstX, 0.1)]));
        assert_eq!(v.latest_estimate().unwrap().x, 0.2);
        assert_eq!(
            report(3, 2.0, &[(Point::FastTick, 1996.0)]).fast_cycle_time(),
            Some(1.996)
        );
        assert_eq!(report(1, 2.0, &[]).fast_cycle_time(), None);
        v.housekeeping(&report(0, 1.0, &[(Point::Torque2, -0.8)]));
        v.housekeeping(&report(
            0,
            1.1,
            &[(Point::Torque2, 0.5), (Point::Torque0, 0.1)],
        ));
        assert_eq!(v.peak_torque, [0.1, 0.0, 0.8, 0.0]);
        assert_eq!(v.reports[0], 2);
        assert_eq!(v.reports[3], 2);
    }
}
