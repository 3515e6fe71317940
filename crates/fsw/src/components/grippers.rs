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
mod tests {
    use super::*;
    use crate::components::modes::Cause;

    fn sw(retracted: bool, extended: bool, engaged: bool) -> GripperSwitches {
        GripperSwitches {
            retracted,
            extended,
            engaged,
        }
    }
    const IN: GripperSwitches = GripperSwitches {
        retracted: true,
        extended: false,
        engaged: false,
    };
    const MOVING: GripperSwitches = GripperSwitches {
        retracted: false,
        extended: false,
        engaged: false,
    };

    fn inputs(mode: Mode, switches: [GripperSwitches; 2], seat_request: u8) -> GripperInputs {
        GripperInputs {
            mode,
            switches,
            seat_request,
        }
    }

    fn go(g: &mut GripperManager, from: Mode, to: Mode) {
        g.on_transition(&Transition {
            from,
            to,
            cause: Cause::Commanded,
        });
    }

    #[test]
    fn ground_commands_drive_until_retracted_and_never_in_safe() {
        let mut g = GripperManager::new();
        g.command(1, true);
        assert_eq!(g.step(&inputs(Mode::Idle, [IN; 2], 0)).extend, 0b10);
        assert_eq!(g.step(&inputs(Mode::Safe, [IN; 2], 0)).extend, 0);
        g.command(1, false);
        assert_eq!(g.step(&inputs(Mode::Idle, [IN; 2], 0)).extend, 0);
        g.command(0, true);
        g.command(7, true);
        assert_eq!(g.step(&inputs(Mode::Idle, [IN; 2], 0)).extend, 0b01);
        go(&mut g, Mode::Idle, Mode::Safe);
        assert_eq!(g.step(&inputs(Mode::Idle, [IN; 2], 0)).extend, 0);
    }

    /// Each gripper's miss is its own: gripper 1 misses while gripper 0 stays driven, and only
    /// gripper 1's own plunger coming back lets it be sent down again.
    #[test]
    fn grippers_miss_and_recover_independently() {
        let mut g = GripperManager::new();
        go(&mut g, Mode::StationKeep, Mode::Capture);
        assert_eq!(g.step(&inputs(Mode::Capture, [IN; 2], 0b11)).extend, 0b11);
        let one_missed = [sw(false, true, true), sw(false, true, false)];
        assert_eq!(
            g.step(&inputs(Mode::Capture, one_missed, 0b11)),
            GripperOutput {
                extend: 0b01,
                missed: 0b10
            }
        );
        // Gripper 0 seated and driven, gripper 1 on its way back: still out of it.
        let coming_back = [sw(false, true, true), MOVING];
        assert_eq!(
            g.step(&inputs(Mode::Capture, coming_back, 0b11)).extend,
            0b01
        );
        // Gripper 0's switches say retracted (a switch fault): that does not end gripper 1's miss.
        let wrong_one_back = [IN, MOVING];
        assert_eq!(
            g.step(&inputs(Mode::Capture, wrong_one_back, 0b10)).extend,
            0b01
        );
        // Gripper 1 back: asked again, it goes down again.
        let back = [sw(false, true, true), IN];
        assert_eq!(g.step(&inputs(Mode::Capture, back, 0b10)).extend, 0b11);
        // A ground drive on gripper 1 that misses leaves gripper 0's ground drive alone.
        let mut g = GripperManager::new();
        g.command(0, true);
        g.command(1, true);
        let out = g.step(&inputs(
            Mode::Idle,
            [sw(false, true, true), sw(false, true, false)],
            0,
        ));
        assert_eq!(
            out,
            GripperOutput {
                extend: 0b01,
                missed: 0b10
            }
        );
        assert_eq!(
            g.step(&inputs(Mode::Idle, [sw(false, true, true), IN], 0))
                .extend,
            0b01
        );
    }

    #[test]
    fn seat_requests_latch_in_capture_through_the_carry_and_drop_on_release() {
        let mut g = GripperManager::new();
        // Outside Capture a request does nothing.
        assert_eq!(g.step(&inputs(Mode::StationKeep, [IN; 2], 0b11)).extend, 0);
        go(&mut g, Mode::StationKeep, Mode::Capture);
        assert_eq!(g.step(&inputs(Mode::Capture, [IN; 2], 0b01)).extend, 0b01);
        // Asked down by the ground as well: still down, once.
        g.command(0, true);
        assert_eq!(
            g.step(&inputs(Mode::Capture, [MOVING; 2], 0b01)).extend,
            0b01
        );
        g.command(0, false);
        // Latched: the request may go away.
        assert_eq!(g.step(&inputs(Mode::Capture, [MOVING; 2], 0)).extend, 0b01);
        assert_eq!(
            g.step(&inputs(Mode::Capture, [MOVING; 2], 0b10)).extend,
            0b11
        );
        let seated = [sw(false, true, true); 2];
        go(&mut g, Mode::Capture, Mode::TwoArmCarry);
        assert_eq!(g.step(&inputs(Mode::TwoArmCarry, seated, 0)).extend, 0b11);
        go(&mut g, Mode::TwoArmCarry, Mode::Release);
        assert_eq!(g.step(&inputs(Mode::Release, seated, 0b11)).extend, 0);
        // The ground's own command survives a release; Safe clears it.
        g.command(0, true);
        assert_eq!(g.step(&inputs(Mode::Release, seated, 0)).extend, 0b01);
        go(&mut g, Mode::Release, Mode::Safe);
        assert_eq!(g.step(&inputs(Mode::Safe, seated, 0)).extend, 0);
        // Leaving Capture for Safe drops the latch too.
        go(&mut g, Mode::Safe, Mode::Capture);
        g.step(&inputs(Mode::Capture, [IN; 2], 0b10));
        go(&mut g, Mode::Capture, Mode::Safe);
        assert_eq!(g.step(&inputs(Mode::Idle, [IN; 2], 0)).extend, 0);
    }

    #[test]
    fn a_miss_releases_the_drive_once_and_only_a_new_request_tries_again() {
        let mut g = GripperManager::new();
        g.command(0, true);
        let missed = [sw(false, true, false), IN];
        let out = g.step(&inputs(Mode::Idle, missed, 0));
        assert_eq!(
            out,
            GripperOutput {
                extend: 0,
                missed: 0b01
            }
        );
        // Still at full stroke: no second report, drive stays off; the ground must ask again.
        assert_eq!(
            g.step(&inputs(Mode::Idle, missed, 0)),
            GripperOutput::default()
        );
        assert_eq!(
            g.step(&inputs(Mode::Idle, [IN; 2], 0)),
            GripperOutput::default()
        );
        // In Capture a miss drops the seat latch too: only a new request, once the plunger is
        // back, sends it down again.
        go(&mut g, Mode::Idle, Mode::Capture);
        assert_eq!(g.step(&inputs(Mode::Capture, [IN; 2], 0b01)).extend, 0b01);
        assert_eq!(g.step(&inputs(Mode::Capture, missed, 0)).missed, 0b01);
        // Still out at full stroke, asked again: neither driven nor reported again.
        assert_eq!(
            g.step(&inputs(Mode::Capture, missed, 0b01)),
            GripperOutput::default()
        );
        assert_eq!(g.step(&inputs(Mode::Capture, [MOVING, IN], 0)).extend, 0);
        assert_eq!(g.step(&inputs(Mode::Capture, [IN; 2], 0)).extend, 0);
        assert_eq!(g.step(&inputs(Mode::Capture, [IN; 2], 0b01)).extend, 0b01);
        // Seated is not a miss.
        let seated = [sw(false, true, true), IN];
        assert_eq!(
            g.step(&inputs(Mode::Capture, seated, 0)),
            GripperOutput {
                extend: 0b01,
                missed: 0
            }
        );
        // A plunger out and unseated that nobody drives (on its way back) is no miss.
        let mut g = GripperManager::new();
        assert_eq!(
            g.step(&inputs(Mode::Idle, [sw(false, true, false); 2], 0)),
            GripperOutput::default()
        );
    }
}
