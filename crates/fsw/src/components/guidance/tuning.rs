//! Guidance's tuning: reaches, speeds, accelerations and settling times (SI units).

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
pub(super) const BASE_FOLLOW: f64 = 1.5;
pub(super) const TIP_FOLLOW: f64 = 0.3;

/// Before a planned arrival, re-plans aim at the arrival itself (a shrinking horizon) until
/// this long before it, then let the last plan land (s): a re-plan's initial jerk grows as
/// 1/T³, so a late change of the target is better left to the follower after the arrival.
pub(super) const BASE_LAST_CALL: f64 = 0.5;
pub(super) const TIP_LAST_CALL: f64 = 0.1;

/// Peak acceleration of a tip's transitions (m/s²): an 8 cm reach then takes the 1.5 s of
/// [`REACH_TIME`], and a tip already over its cup only the time to match the cup's velocity.
pub(super) const TIP_ACCEL: f64 = 0.2;

/// Shortest transition of a tip's reference (s).
pub(super) const TIP_SETTLE_MIN: f64 = 0.2;

/// Transition of the base's reference when a release begins (s).
pub(super) const RELEASE_SETTLE: f64 = 0.5;

/// Bounds of a base transition sized by [`segment::settle_time`] (s).
pub(super) const BASE_SETTLE_MIN: f64 = 1.0;
pub(super) const BASE_SETTLE_MAX: f64 = 60.0;

/// A slew is complete when the centre of mass is this close to the station point (m) and this
/// slow (m/s), after its planned duration.
pub(super) const SLEW_DONE_DISTANCE: f64 = 0.01;
pub(super) const SLEW_DONE_SPEED: f64 = 0.005;
