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

/// The torque read back from a joint's DAC counts is the torque those counts were quantized
/// from, to within half a count, with its sign; a joint past the table has no motor.
#[test]
fn torque_reads_back_the_counts_a_torque_was_quantized_to() {
    let cal = crate::exec::TEST_CALIBRATION;
    for (j, k) in cal.motor_nm_per_count.iter().enumerate() {
        for nm in [-0.73, -0.1, 0.0, 0.05, 0.42, 1.1] {
            let c = cal.dac_counts(j, nm);
            let back = cal.torque(j, c);
            assert!(
                (back - nm).abs() <= 0.5 * k,
                "joint {j}: {nm} -> {c} -> {back}"
            );
            assert!(nm == 0.0 || back.signum() == nm.signum() || back == 0.0);
        }
        assert_eq!(cal.torque(j, 1000), 1000.0 * k, "joint {j}");
    }
    let past = cal.motor_nm_per_count.len();
    assert_eq!(cal.torque(past, 1000), 0.0);
    assert_eq!(cal.dac_counts(past, 1.0), 0);
}
