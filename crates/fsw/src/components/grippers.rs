//! The gripper manager (fast group): the one owner of what the plunger drives are told.
//!
//! Per gripper, the drive is on when the ground commanded it down or Capture sent it down to
//! seat in its cup, and never in Safe. The state table:
//!
//! | event | effect |
//! |---|---|
//! | ground extend / retract | drive on / off (kept until the next ground command, a miss or Safe) |
//! | seat request in Capture | drive on, latched through Capture and the TwoArmCarry that follows |
//! | leaving Capture or TwoArmCarry (but not for the other) | the seat latch drops: the plunger retracts unless the ground holds it down (Release lets go this way) |
//! | plunger at full stroke and not seated | a miss: drive off, the ground's command and the seat latch dropped, reported once; a new seat request once the plunger is back tries again |
//! | entering Safe | every drive off, every latch and ground command dropped |

use crate::base::hw::{GRIPPER_COUNT, GripperSwitches};
use crate::components::modes::{Mode, Transition};
use crate::dict::cmd::{Command, Reject};

/// What the manager reads each fast cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripperInputs {
    /// Current mode.
    pub mode: Mode,
    /// The plungers' switches.
    pub switches: [GripperSwitches; GRIPPER_COUNT],
    /// Grippers whose tips are over their cups and moving with them (bit per gripper), from
    /// guidance in Capture.
    pub seat_request: u8,
}

/// What the manager decided this cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GripperOutput {
    /// Drives on (bit per gripper).
    pub extend: u8,
    /// Grippers that missed their cup this cycle (bit per gripper).
    pub missed: u8,
}

/// The gripper manager.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GripperManager {
    /// Drives the ground has commanded on.
    ground: u8,
    /// Drives Capture has latched on.
    seating: u8,
    /// Grippers in a miss, until their plunger is back.
    missing: u8,
}

const ALL: u8 = (1 << GRIPPER_COUNT) - 1;

impl GripperManager {
    /// All drives off.
    pub const fn new() -> Self {
        Self {
            ground: 0,
            seating: 0,
            missing: 0,
        }
    }

    /// A ground command for gripper `index` (out-of-range indices are refused by the command's
    /// validation before they get here; a drive that does not exist is never driven).
    pub fn command(&mut self, index: u8, extend: bool) {
        let Some(bit) = 1u8.checked_shl(u32::from(index)) else {
            return;
        };
        if extend {
            self.ground |= bit;
        } else {
            self.ground &= !bit;
        }
    }

    /// Handles a command it owns: `gripper` ([`GripperManager::command`]). Others change
    /// nothing.
    pub fn handle(&mut self, c: &Command) -> Result<(), Reject> {
        if let Command::Gripper { index, extend } = *c {
            self.command(index, extend);
        }
        Ok(())
    }

    /// A mode change, in the slow cycle it happens.
    pub fn on_transition(&mut self, t: &Transition) {
        let holding = |m: Mode| matches!(m, Mode::Capture | Mode::TwoArmCarry);
        if t.to == Mode::Safe {
            self.ground = 0;
            self.seating = 0;
        } else if holding(t.from) && !holding(t.to) {
            self.seating = 0;
        }
    }

    /// One fast cycle.
    pub fn step(&mut self, x: &GripperInputs) -> GripperOutput {
        for (g, sw) in x.switches.iter().enumerate() {
            if sw.retracted {
                self.missing &= !(1u8 << g);
            }
        }
        if x.mode == Mode::Capture {
            self.seating |= x.seat_request & !self.missing & ALL;
        }
        let mut extend = (self.ground | self.seating) & ALL;
        let mut missed = 0;
        for (g, sw) in x.switches.iter().enumerate() {
            let bit = 1u8 << g;
            if self.missing & bit != 0 {
                extend &= !bit;
            } else if extend & bit != 0 && sw.extended && !sw.engaged {
                extend &= !bit;
                self.ground &= !bit;
                self.seating &= !bit;
                self.missing |= bit;
                missed |= bit;
            }
        }
        if x.mode == Mode::Safe {
            extend = 0;
        }
        GripperOutput { extend, missed }
    }
}

#[cfg(test)]
mod tests;
