//! The hardware interface: fixed-size frames exchanged with the robot's I/O, and their calibration.
//!
//! This is the flight software's interface definition. The plant implements the hardware side;
//! the flight software reads a [`SensorFrame`] and writes an [`ActuatorFrame`] every fast cycle.
//! Nothing here allocates. [`wire`] gives both frames a fixed little-endian form with a
//! time stamp, a sequence number and a CRC-32, for a flight computer on the far side of a link.
//!
//! Joint order everywhere: arm 0 shoulder, arm 0 elbow, arm 1 shoulder, arm 1 elbow.

use crate::base::time::Instant;

#[allow(
    clippy::indexing_slicing,
    reason = "the wire layouts are byte offsets into fixed frames (34 sites)"
)]
pub mod wire;

pub use wire::{ACTUATOR_WIRE_LEN, FrameDigest, SENSOR_WIRE_LEN, SequenceCheck, WireError};

/// Arm joints (two arms × shoulder and elbow).
pub const JOINT_COUNT: usize = 4;
/// On/off gas jets on the base.
pub const THRUSTER_COUNT: usize = 8;
/// Pneumatic grippers, one per arm tip.
pub const GRIPPER_COUNT: usize = 2;
/// Objects the vision system reports besides the base.
pub const MAX_VISION_OBJECTS: usize = 2;

/// A planar pose in the table (world) frame: position (m) and heading (rad).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose2 {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading about +z (rad).
    pub theta: f64,
}

/// Commands to the actuators. The flight software returns one every base tick (1 kHz): motor and
/// gripper commands change once per fast cycle, the valve byte every tick, because the thruster
/// modulator plans one valve pattern per 1 ms slot of the fast cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ActuatorFrame {
    /// Incremented by the flight software every frame.
    pub seq: u32,
    /// Motor amplifier DAC counts, signed; torque = counts × [`Calibration::motor_nm_per_count`].
    pub motor_dac: [i16; JOINT_COUNT],
    /// Thruster valve drive: bit `i` set opens valve `i`.
    pub valves: u8,
    /// Gripper solenoids: bit `i` set extends gripper `i`'s plunger, clear retracts it.
    pub gripper_extend: u8,
}

impl ActuatorFrame {
    /// Everything off: motors at zero, valves shut, grippers retracted.
    pub const SAFE: ActuatorFrame = ActuatorFrame {
        seq: 0,
        motor_dac: [0; JOINT_COUNT],
        valves: 0,
        gripper_extend: 0,
    };

    /// Whether valve `i` is commanded open.
    pub fn valve_open(&self, i: usize) -> bool {
        i < THRUSTER_COUNT && self.valves & (1 << i) != 0
    }

    /// Whether gripper `i` is commanded extended.
    pub fn gripper_extended(&self, i: usize) -> bool {
        i < GRIPPER_COUNT && self.gripper_extend & (1 << i) != 0
    }
}

/// Limit switches and cup contact of one gripper.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GripperSwitches {
    /// Plunger fully retracted.
    pub retracted: bool,
    /// Plunger fully extended (it went down without meeting a cup: a miss when a grasp was meant).
    pub extended: bool,
    /// Plunger seated in a cup: the tip is pinned to the object.
    pub engaged: bool,
}

/// One object seen by the vision system.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObjectSighting {
    /// The object's index in the scenario.
    pub id: u8,
    /// Pose of the object's reference frame.
    pub pose: Pose2,
}

/// The latest packet from the off-board vision system. It arrives late and at a low rate, so it
/// carries the time at which its image was taken.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VisionPacket {
    /// Packet counter; unchanged while no new packet has arrived.
    pub seq: u32,
    /// Time the image was taken (plant clock).
    pub stamp: Instant,
    /// The base's pose, if the base was seen.
    pub base: Option<Pose2>,
    /// Objects seen, in no particular order.
    pub objects: [Option<ObjectSighting>; MAX_VISION_OBJECTS],
}

/// What the I/O boards read, sampled by the plant at each sensor's own rate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorFrame {
    /// Frame counter.
    pub seq: u32,
    /// Time of sampling (plant clock).
    pub stamp: Instant,
    /// RVDT joint angles, signed ADC counts; angle = counts × [`Calibration::angle_rad_per_count`].
    pub joint_angle_adc: [i16; JOINT_COUNT],
    /// Analog-differentiator joint rates, signed ADC counts.
    pub joint_rate_adc: [i16; JOINT_COUNT],
    /// Gripper switches.
    pub grippers: [GripperSwitches; GRIPPER_COUNT],
    /// Gas tank pressure, ADC counts.
    pub tank_pressure_adc: u16,
    /// Battery voltage, ADC counts.
    pub battery_voltage_adc: u16,
    /// Latest vision packet.
    pub vision: VisionPacket,
}

/// Scale factors between engineering units and counts, shared by both sides of the interface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// Joint angle per RVDT count (rad).
    pub angle_rad_per_count: f64,
    /// Joint rate per count (rad/s).
    pub rate_rad_s_per_count: f64,
    /// Motor torque per DAC count (N·m), per joint.
    pub motor_nm_per_count: [f64; JOINT_COUNT],
    /// Tank pressure per count (Pa).
    pub pressure_pa_per_count: f64,
    /// Battery voltage per count (V).
    pub battery_v_per_count: f64,
}

impl Calibration {
    /// Joint angle (rad) from counts.
    pub fn angle(&self, counts: i16) -> f64 {
        f64::from(counts) * self.angle_rad_per_count
    }

    /// Joint rate (rad/s) from counts.
    pub fn rate(&self, counts: i16) -> f64 {
        f64::from(counts) * self.rate_rad_s_per_count
    }

    /// Tank pressure (Pa) from counts.
    pub fn pressure(&self, counts: u16) -> f64 {
        f64::from(counts) * self.pressure_pa_per_count
    }

    /// Battery voltage (V) from counts.
    pub fn battery_voltage(&self, counts: u16) -> f64 {
        f64::from(counts) * self.battery_v_per_count
    }

    /// Motor torque (N·m) that `counts` command on joint `j`.
    pub fn torque(&self, j: usize, counts: i16) -> f64 {
        // A joint past the table has no motor: no torque.
        self.motor_nm_per_count
            .get(j)
            .map_or(0.0, |k| f64::from(counts) * k)
    }

    /// DAC counts for torque `nm` (N·m) on joint `j`, rounded to nearest and clamped to the DAC's
    /// range; a non-finite torque gives zero counts.
    pub fn dac_counts(&self, j: usize, nm: f64) -> i16 {
        self.motor_nm_per_count
            .get(j)
            .map_or(0, |k| quantize_signed(nm / k))
    }
}

/// Rounds to the nearest count and clamps to `i16`; NaN gives 0.
pub fn quantize_signed(counts: f64) -> i16 {
    if counts.is_nan() {
        return 0;
    }
    let c = if counts >= 0.0 {
        counts + 0.5
    } else {
        counts - 0.5
    };
    // `as` saturates on overflow and truncates toward zero.
    c as i16
}

#[cfg(test)]
mod tests;
