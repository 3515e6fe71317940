//! The pneumatic plunger grippers: a state machine driven by the solenoid bit; the plant turns
//! an engagement into a pin joint between the tip and the object's cup.

use crate::spec::GripperSpec;
use fsw::hw::GripperSwitches;

/// Plunger state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GripperState {
    /// Up, limit switch made.
    Retracted,
    /// Travelling down since `since` (s).
    Extending {
        /// Plant time the stroke began (s).
        since: f64,
    },
    /// Seated in cup `cup` of object `object`: the tip is pinned to it.
    Engaged {
        /// Object index in the scenario.
        object: usize,
        /// Cup index on that object.
        cup: usize,
    },
    /// Fully extended without meeting a cup.
    Missed,
    /// Travelling up since `since` (s).
    Retracting {
        /// Plant time the stroke began (s).
        since: f64,
    },
}

/// What the plant must do after a gripper update.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GripperEvent {
    /// Nothing changes in the mechanics.
    None,
    /// The stroke has reached the bottom: look for a cup under the tip and engage or miss.
    StrokeEnd,
    /// The plunger left the cup: remove the pin joint.
    Release,
}

/// One gripper.
#[derive(Clone, Debug)]
pub struct Gripper {
    /// Its description.
    pub spec: GripperSpec,
    /// Plunger state.
    pub state: GripperState,
    /// Fault: every stroke is a miss.
    pub fails_to_engage: bool,
}

impl Gripper {
    /// Retracted, no fault.
    pub fn new(spec: &GripperSpec) -> Self {
        Gripper {
            spec: spec.clone(),
            state: GripperState::Retracted,
            fails_to_engage: false,
        }
    }

    /// Advances the plunger to plant time `t` (s) under solenoid bit `extend`.
    pub fn update(&mut self, t: f64, extend: bool) -> GripperEvent {
        const EPS: f64 = 1e-9;
        let stroke = self.spec.stroke_time;
        let (next, event) = match self.state {
            GripperState::Retracted if extend => {
                (GripperState::Extending { since: t }, GripperEvent::None)
            }
            GripperState::Extending { since } if !extend => {
                // Reverses mid-stroke: back up over the distance travelled.
                let travelled = (t - since).min(stroke);
                (
                    GripperState::Retracting {
                        since: t - (stroke - travelled),
                    },
                    GripperEvent::None,
                )
            }
            GripperState::Extending { since } if t - since + EPS >= stroke => {
                (self.state, GripperEvent::StrokeEnd)
            }
            GripperState::Engaged { .. } if !extend => {
                (GripperState::Retracting { since: t }, GripperEvent::Release)
            }
            GripperState::Missed if !extend => {
                (GripperState::Retracting { since: t }, GripperEvent::None)
            }
            GripperState::Retracting { since } if t - since + EPS >= stroke => {
                (GripperState::Retracted, GripperEvent::None)
            }
            s => (s, GripperEvent::None),
        };
        self.state = next;
        event
    }

    /// The limit switches as the I/O board reads them.
    pub fn switches(&self) -> GripperSwitches {
        GripperSwitches {
            retracted: self.state == GripperState::Retracted,
            extended: self.state == GripperState::Missed,
            engaged: matches!(self.state, GripperState::Engaged { .. }),
        }
    }

    /// Whether the solenoid is driven (it draws power).
    pub fn driven(&self) -> bool {
        matches!(
            self.state,
            GripperState::Extending { .. } | GripperState::Engaged { .. } | GripperState::Missed
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stroke_reaches_bottom_then_retracts() {
        let spec = GripperSpec {
            stroke_time: 0.2,
            capture_radius: 0.01,
            solenoid_power: 1.0,
        };
        let mut g = Gripper::new(&spec);
        assert!(g.switches().retracted);
        assert_eq!(g.update(0.0, true), GripperEvent::None);
        assert_eq!(g.update(0.1, true), GripperEvent::None);
        assert_eq!(g.update(0.2, true), GripperEvent::StrokeEnd);
        g.state = GripperState::Missed;
        assert!(g.switches().extended);
        assert_eq!(g.update(0.3, false), GripperEvent::None);
        assert!(!g.switches().retracted);
        g.update(0.5, false);
        assert!(g.switches().retracted);
        // Engaged, then released: the plant is told to remove the pin.
        g.state = GripperState::Engaged { object: 0, cup: 0 };
        assert_eq!(g.update(1.0, false), GripperEvent::Release);
    }
}
