use super::*;

#[test]
fn quantize_rounds_and_clamps() {
    assert_eq!(quantize_signed(1.49), 1);
    assert_eq!(quantize_signed(1.5), 2);
    assert_eq!(quantize_signed(-1.5), -2);
    assert_eq!(quantize_signed(1e9), i16::MAX);
    assert_eq!(quantize_signed(-1e9), i16::MIN);
    assert_eq!(quantize_signed(f64::NAN), 0);
}

#[test]
fn frame_bits() {
    let f = ActuatorFrame {
        valves: 0b1000_0001,
        gripper_extend: 0b10,
        ..ActuatorFrame::SAFE
    };
    assert!(f.valve_open(0) && f.valve_open(7) && !f.valve_open(3) && !f.valve_open(8));
    assert!(!f.gripper_extended(0) && f.gripper_extended(1));
}
