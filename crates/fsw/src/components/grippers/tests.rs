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
