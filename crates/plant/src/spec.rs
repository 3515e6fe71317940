//! The robot's description (`assets/robot.toml`): geometry, mass properties, actuators, sensors,
//! gas and power, all in SI units.
//!
//! Quantities are bare numbers in the SI unit given on each field, or strings
//! `"<number> <unit>"` in a unit of the same dimension (see [`crate::units`]). Parsing never
//! panics: every problem comes back as a [`SpecError`] naming the file, the field and the reason.
//!
//! Frames: the base frame has its origin at the base's geometric centre, x forward. Arm geometry
//! is plain numbers so the same values can feed an independent dynamics model: mount point in the
//! base frame, mount angle, and per link its length, mass, centre of mass distance along the link
//! from its proximal joint, and inertia about that centre of mass.

use core::fmt;
use std::path::Path;

use serde::Deserialize;

use crate::ranges::{self, Checker};
use crate::units;
use fsw::hw::{Calibration, GRIPPER_COUNT, JOINT_COUNT, THRUSTER_COUNT};

/// A problem with a spec file: which file, which field (dotted path), and why.
#[derive(Clone, Debug, PartialEq)]
pub struct SpecError {
    /// The file (or source name) being read.
    pub file: String,
    /// Dotted path of the offending field, e.g. `arms[1].upper.mass`; empty if unknown.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file, self.reason)
        } else {
            write!(f, "{}: field `{}`: {}", self.file, self.field, self.reason)
        }
    }
}

impl std::error::Error for SpecError {}

/// The whole robot.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// The free-flying base.
    pub base: BaseSpec,
    /// The eight gas jets, in valve-bit order.
    pub thrusters: Vec<ThrusterSpec>,
    /// The two arms: arm 0 then arm 1 (joint order of [`fsw::hw`]).
    pub arms: Vec<ArmSpec>,
    /// Joint and vision sensors.
    pub sensors: SensorSpec,
    /// The gas tank feeding flotation and thrusters.
    pub gas: GasSpec,
    /// The battery.
    pub battery: BatterySpec,
    /// Where it was read from (the file's path or name), for messages about it.
    #[serde(skip)]
    pub source: String,
}

/// The base: a rigid disc floating on air bearings.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseSpec {
    /// Mass of the base alone, without the arm links (kg).
    #[serde(deserialize_with = "units::kg")]
    pub mass: f64,
    /// Moment of inertia about the vertical axis through the base's centre of mass (kg·m²).
    #[serde(deserialize_with = "units::kg_m2")]
    pub inertia: f64,
    /// Radius of the base's footprint (m).
    #[serde(deserialize_with = "units::m")]
    pub radius: f64,
    /// Centre of mass in the base frame (m).
    #[serde(deserialize_with = "units::m2")]
    pub com: [f64; 2],
}

/// One on/off gas jet.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrusterSpec {
    /// Nozzle position in the base frame (m).
    #[serde(deserialize_with = "units::m2")]
    pub position: [f64; 2],
    /// Direction of the force on the base, in the base frame (unit vector; normalised on load).
    #[serde(deserialize_with = "units::ratio2")]
    pub direction: [f64; 2],
    /// Thrust while the valve is open (N).
    #[serde(deserialize_with = "units::n")]
    pub thrust: f64,
    /// Delay from the drive bit set to the valve open (s).
    #[serde(deserialize_with = "units::s")]
    pub open_delay: f64,
    /// Delay from the drive bit cleared (and minimum on-time served) to the valve shut (s).
    #[serde(deserialize_with = "units::s")]
    pub close_delay: f64,
    /// Once open, the valve stays open at least this long before it can start closing (s).
    #[serde(deserialize_with = "units::s")]
    pub min_on_time: f64,
    /// Gas drawn while open (kg/s).
    #[serde(deserialize_with = "units::kg_s")]
    pub mass_flow: f64,
    /// Electrical power of the valve solenoid while driven (W).
    #[serde(deserialize_with = "units::w")]
    pub solenoid_power: f64,
}

/// One two-link planar arm.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    /// Shoulder axis position in the base frame (m).
    #[serde(deserialize_with = "units::m2")]
    pub mount: [f64; 2],
    /// Direction of the upper link at zero shoulder angle, from the base x axis (rad).
    #[serde(deserialize_with = "units::rad")]
    pub mount_angle: f64,
    /// Upper link (shoulder to elbow).
    pub upper: LinkSpec,
    /// Forearm (elbow to tip); its mass properties include the gripper.
    pub fore: LinkSpec,
    /// Shoulder: direct drive from a base-mounted motor.
    pub shoulder: JointSpec,
    /// Elbow: motor at the shoulder end of the upper link, driving the elbow by cable.
    pub elbow: JointSpec,
    /// The gripper at the forearm's tip.
    pub gripper: GripperSpec,
}

/// A rigid link; its frame has its origin on the proximal joint axis and x along the link.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// Joint to joint (or joint to tip) length (m).
    #[serde(deserialize_with = "units::m")]
    pub length: f64,
    /// Mass (kg).
    #[serde(deserialize_with = "units::kg")]
    pub mass: f64,
    /// Centre of mass distance along the link from the proximal joint (m).
    #[serde(deserialize_with = "units::m")]
    pub com: f64,
    /// Moment of inertia about the centre of mass, vertical axis (kg·m²).
    #[serde(deserialize_with = "units::kg_m2")]
    pub inertia: f64,
    /// Half-width of the link's collision capsule (m).
    #[serde(deserialize_with = "units::m")]
    pub half_width: f64,
}

/// A revolute joint with its limited-angle torque motor.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// Lower mechanical stop, child relative to parent (rad).
    #[serde(deserialize_with = "units::rad")]
    pub lower_limit: f64,
    /// Upper mechanical stop (rad).
    #[serde(deserialize_with = "units::rad")]
    pub upper_limit: f64,
    /// Peak motor torque at the motor shaft (N·m).
    #[serde(deserialize_with = "units::n_m")]
    pub motor_max_torque: f64,
    /// Joint torque per motor torque: 1 for direct drive, the pulley ratio for the cable drive (1).
    #[serde(deserialize_with = "units::ratio")]
    pub drive_ratio: f64,
    /// Amplifier DAC resolution, bits including sign (at most 16).
    pub dac_bits: u32,
    /// Electrical power drawn at peak torque; scales with torque squared (W).
    #[serde(deserialize_with = "units::w")]
    pub power_at_max_torque: f64,
}

impl JointSpec {
    /// Peak torque at the joint axis (N·m).
    pub fn max_joint_torque(&self) -> f64 {
        self.motor_max_torque * self.drive_ratio
    }
}

/// A pneumatic plunger gripper.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperSpec {
    /// Time for the plunger to travel its full stroke either way (s).
    #[serde(deserialize_with = "units::s")]
    pub stroke_time: f64,
    /// Largest tip-to-cup distance at which the plunger still seats in the cup (m).
    #[serde(deserialize_with = "units::m")]
    pub capture_radius: f64,
    /// Solenoid power while extended (W).
    #[serde(deserialize_with = "units::w")]
    pub solenoid_power: f64,
}

/// All sensors.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// Joint angle sensors.
    pub rvdt: RvdtSpec,
    /// Analog joint rate (differentiator) channels.
    pub rate: RateSensorSpec,
    /// Off-board vision.
    pub vision: VisionSpec,
}

/// RVDT joint angle sensor and its ADC channel.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RvdtSpec {
    /// ADC resolution, bits including sign (at most 16).
    pub adc_bits: u32,
    /// Angle at the ADC's positive full scale (rad).
    #[serde(deserialize_with = "units::rad")]
    pub full_scale: f64,
    /// White noise, one standard deviation (rad).
    #[serde(deserialize_with = "units::rad")]
    pub noise: f64,
    /// Sampling rate (Hz).
    #[serde(deserialize_with = "units::hz")]
    pub sample_rate: f64,
}

/// Analog rate channel: a band-limited differentiator and its ADC.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateSensorSpec {
    /// ADC resolution, bits including sign (at most 16).
    pub adc_bits: u32,
    /// Rate at the ADC's positive full scale (rad/s).
    #[serde(deserialize_with = "units::rad_s")]
    pub full_scale: f64,
    /// White noise, one standard deviation (rad/s).
    #[serde(deserialize_with = "units::rad_s")]
    pub noise: f64,
    /// First-order bandwidth of the differentiator (Hz).
    #[serde(deserialize_with = "units::hz")]
    pub bandwidth: f64,
    /// Sampling rate (Hz).
    #[serde(deserialize_with = "units::hz")]
    pub sample_rate: f64,
}

/// Off-board vision: poses of the base and objects, late and at a low rate.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisionSpec {
    /// Image rate (Hz).
    #[serde(deserialize_with = "units::hz")]
    pub rate: f64,
    /// Image-to-delivery latency (s).
    #[serde(deserialize_with = "units::s")]
    pub latency: f64,
    /// Position noise per axis, one standard deviation (m).
    #[serde(deserialize_with = "units::m")]
    pub position_noise: f64,
    /// Heading noise, one standard deviation (rad).
    #[serde(deserialize_with = "units::rad")]
    pub heading_noise: f64,
}

/// The gas tank.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GasSpec {
    /// Usable gas mass when full (kg).
    #[serde(deserialize_with = "units::kg")]
    pub mass: f64,
    /// Tank pressure when full; falls in proportion to the gas left (Pa).
    #[serde(deserialize_with = "units::pa")]
    pub full_pressure: f64,
    /// Gas drawn by the air bearings while floating (kg/s).
    #[serde(deserialize_with = "units::kg_s")]
    pub flotation_mass_flow: f64,
    /// Pressure ADC resolution, bits (unsigned, at most 16).
    pub adc_bits: u32,
    /// Pressure at the ADC's full scale (Pa).
    #[serde(deserialize_with = "units::pa")]
    pub adc_full_scale: f64,
    /// Coefficient of friction between base and table once the bearings have no gas (1).
    #[serde(deserialize_with = "units::ratio")]
    pub grounded_friction: f64,
}

/// The battery.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatterySpec {
    /// Energy when full (J).
    #[serde(deserialize_with = "units::j")]
    pub capacity: f64,
    /// Terminal voltage when full (V).
    #[serde(deserialize_with = "units::v")]
    pub full_voltage: f64,
    /// Terminal voltage when empty (V).
    #[serde(deserialize_with = "units::v")]
    pub empty_voltage: f64,
    /// Constant load of the computer, I/O and sensors (W).
    #[serde(deserialize_with = "units::w")]
    pub base_load: f64,
    /// Voltage ADC resolution, bits (unsigned, at most 16).
    pub adc_bits: u32,
    /// Voltage at the ADC's full scale (V).
    #[serde(deserialize_with = "units::v")]
    pub adc_full_scale: f64,
}

/// Counts at the positive full scale of a signed converter of `bits` bits.
fn signed_full_counts(bits: u32) -> f64 {
    f64::from((1u32 << (bits - 1)) - 1)
}

/// Counts at the full scale of an unsigned converter of `bits` bits.
fn unsigned_full_counts(bits: u32) -> f64 {
    f64::from(((1u64 << bits) - 1) as u32)
}

impl RobotSpec {
    /// Reads and validates a robot file.
    pub fn from_file(path: &Path) -> Result<RobotSpec, SpecError> {
        let name = path.display().to_string();
        let text = read_text(path).map_err(|reason| SpecError {
            file: name.clone(),
            field: String::new(),
            reason,
        })?;
        RobotSpec::from_toml_str(&text, &name)
    }

    /// Parses and validates robot TOML text; `file` names the source in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<RobotSpec, SpecError> {
        let mut spec: RobotSpec = toml::from_str(text).map_err(|e| toml_error(text, file, &e))?;
        spec.source = file.to_string();
        spec.validate().map_err(|(field, reason)| SpecError {
            file: file.to_string(),
            field,
            reason,
        })?;
        for t in &mut spec.thrusters {
            let n = t.direction[0].hypot(t.direction[1]);
            t.direction = [t.direction[0] / n, t.direction[1] / n];
        }
        Ok(spec)
    }

    /// Checks every field against its declared range ([`crate::ranges::ROBOT`]) and the fields
    /// against each other; the error is (the field's path as written in the file, reason).
    pub fn validate(&self) -> Result<(), (String, String)> {
        let mut c = Checker::new(ranges::ROBOT, "");
        let b = &self.base;
        c.range("base.mass", b.mass);
        c.range("base.inertia", b.inertia);
        c.range("base.radius", b.radius);
        c.each("base.com", &b.com);
        if self.thrusters.len() != THRUSTER_COUNT {
            c.fail(
                "thrusters",
                format!(
                    "expected {THRUSTER_COUNT} entries, found {}",
                    self.thrusters.len()
                ),
            );
        }
        for (i, t) in self.thrusters.iter().enumerate() {
            let p = |f: &str| format!("thrusters[{i}].{f}");
            c.each(&p("position"), &t.position);
            c.each(&p("direction"), &t.direction);
            if !c.failed() && t.direction[0].hypot(t.direction[1]) < 1e-9 {
                c.fail(&p("direction"), "must not be the zero vector");
            }
            c.range(&p("thrust"), t.thrust);
            c.range(&p("open_delay"), t.open_delay);
            c.range(&p("close_delay"), t.close_delay);
            c.range(&p("min_on_time"), t.min_on_time);
            c.range(&p("mass_flow"), t.mass_flow);
            c.range(&p("solenoid_power"), t.solenoid_power);
        }
        // The flight software has one value of each valve timing for all jets.
        if let Some(first) = self.thrusters.first() {
            for (i, t) in self.thrusters.iter().enumerate().skip(1) {
                for (name, mine, theirs) in [
                    ("open_delay", t.open_delay, first.open_delay),
                    ("close_delay", t.close_delay, first.close_delay),
                    ("min_on_time", t.min_on_time, first.min_on_time),
                ] {
                    if mine != theirs {
                        c.fail(
                            &format!("thrusters[{i}].{name}"),
                            format!(
                                "{mine} s differs from thrusters[0].{name} ({theirs} s): the \
                                 flight software models every valve with one {name}"
                            ),
                        );
                    }
                }
            }
        }
        if self.arms.len() != GRIPPER_COUNT || 2 * self.arms.len() != JOINT_COUNT {
            c.fail(
                "arms",
                format!(
                    "expected {GRIPPER_COUNT} entries, found {}",
                    self.arms.len()
                ),
            );
        }
        for (i, a) in self.arms.iter().enumerate() {
            let p = |f: &str| format!("arms[{i}].{f}");
            c.each(&p("mount"), &a.mount);
            c.range(&p("mount_angle"), a.mount_angle);
            for (name, l) in [("upper", &a.upper), ("fore", &a.fore)] {
                c.range(&p(&format!("{name}.length")), l.length);
                c.range(&p(&format!("{name}.mass")), l.mass);
                c.range(&p(&format!("{name}.com")), l.com);
                c.range(&p(&format!("{name}.inertia")), l.inertia);
                c.range(&p(&format!("{name}.half_width")), l.half_width);
            }
            for (name, j) in [("shoulder", &a.shoulder), ("elbow", &a.elbow)] {
                let q = |f: &str| p(&format!("{name}.{f}"));
                c.range(&q("lower_limit"), j.lower_limit);
                c.range(&q("upper_limit"), j.upper_limit);
                if !c.failed() && j.lower_limit >= j.upper_limit {
                    c.fail(
                        &q("upper_limit"),
                        format!(
                            "{} rad must exceed lower_limit ({} rad)",
                            j.upper_limit, j.lower_limit
                        ),
                    );
                }
                c.range(&q("motor_max_torque"), j.motor_max_torque);
                c.range(&q("drive_ratio"), j.drive_ratio);
                c.whole(&q("dac_bits"), j.dac_bits);
                c.range(&q("power_at_max_torque"), j.power_at_max_torque);
            }
            c.range(&p("gripper.stroke_time"), a.gripper.stroke_time);
            c.range(&p("gripper.capture_radius"), a.gripper.capture_radius);
            c.range(&p("gripper.solenoid_power"), a.gripper.solenoid_power);
        }
        let s = &self.sensors;
        c.whole("sensors.rvdt.adc_bits", s.rvdt.adc_bits);
        c.range("sensors.rvdt.full_scale", s.rvdt.full_scale);
        c.range("sensors.rvdt.noise", s.rvdt.noise);
        c.range("sensors.rvdt.sample_rate", s.rvdt.sample_rate);
        c.whole("sensors.rate.adc_bits", s.rate.adc_bits);
        c.range("sensors.rate.full_scale", s.rate.full_scale);
        c.range("sensors.rate.noise", s.rate.noise);
        c.range("sensors.rate.bandwidth", s.rate.bandwidth);
        c.range("sensors.rate.sample_rate", s.rate.sample_rate);
        c.range("sensors.vision.rate", s.vision.rate);
        c.range("sensors.vision.latency", s.vision.latency);
        c.range("sensors.vision.position_noise", s.vision.position_noise);
        c.range("sensors.vision.heading_noise", s.vision.heading_noise);
        let g = &self.gas;
        c.range("gas.mass", g.mass);
        c.range("gas.full_pressure", g.full_pressure);
        c.range("gas.flotation_mass_flow", g.flotation_mass_flow);
        c.whole("gas.adc_bits", g.adc_bits);
        c.range("gas.adc_full_scale", g.adc_full_scale);
        c.range("gas.grounded_friction", g.grounded_friction);
        let bt = &self.battery;
        c.range("battery.capacity", bt.capacity);
        c.range("battery.full_voltage", bt.full_voltage);
        c.range("battery.empty_voltage", bt.empty_voltage);
        if !c.failed() && bt.empty_voltage >= bt.full_voltage {
            c.fail(
                "battery.empty_voltage",
                format!(
                    "{} V must be below full_voltage ({} V)",
                    bt.empty_voltage, bt.full_voltage
                ),
            );
        }
        c.range("battery.base_load", bt.base_load);
        c.whole("battery.adc_bits", bt.adc_bits);
        c.range("battery.adc_full_scale", bt.adc_full_scale);
        c.result()
    }

    /// Joint `j` (order of [`fsw::hw`]: arm 0 shoulder, arm 0 elbow, arm 1 shoulder, arm 1 elbow).
    pub fn joint(&self, j: usize) -> &JointSpec {
        let arm = &self.arms[j / 2];
        if j.is_multiple_of(2) {
            &arm.shoulder
        } else {
            &arm.elbow
        }
    }

    /// Link `j` (same order as joints: the child link of joint `j`).
    pub fn link(&self, j: usize) -> &LinkSpec {
        let arm = &self.arms[j / 2];
        if j.is_multiple_of(2) {
            &arm.upper
        } else {
            &arm.fore
        }
    }

    /// Total mass of base and links (kg).
    pub fn total_mass(&self) -> f64 {
        self.base.mass + (0..JOINT_COUNT).map(|j| self.link(j).mass).sum::<f64>()
    }

    /// The I/O scale factors the flight software shares with the plant.
    pub fn calibration(&self) -> Calibration {
        let s = &self.sensors;
        Calibration {
            angle_rad_per_count: s.rvdt.full_scale / signed_full_counts(s.rvdt.adc_bits),
            rate_rad_s_per_count: s.rate.full_scale / signed_full_counts(s.rate.adc_bits),
            motor_nm_per_count: core::array::from_fn(|j| {
                let js = self.joint(j);
                js.max_joint_torque() / signed_full_counts(js.dac_bits)
            }),
            pressure_pa_per_count: self.gas.adc_full_scale
                / unsigned_full_counts(self.gas.adc_bits),
            battery_v_per_count: self.battery.adc_full_scale
                / unsigned_full_counts(self.battery.adc_bits),
        }
    }
}

/// The largest robot or scenario file read (1 MiB): the shipped ones are a few kB, and a file
/// larger than this is a wrong path (a log, a device) rather than a description to parse.
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// The bytes of the regular file at `path`, at most `limit + 1` of them read (more than `limit`
/// tells the caller the file is too large, without reading it all). A FIFO, a device, a socket
/// or a directory is refused before it is opened (opening a FIFO waits for a writer; a device
/// such as `/dev/zero` never ends); the error is the reason.
pub fn read_regular(path: &Path, limit: u64) -> Result<Vec<u8>, String> {
    use std::io::Read as _;
    let kind = |m: &std::fs::Metadata| -> Result<(), String> {
        let t = m.file_type();
        if t.is_file() {
            return Ok(());
        }
        let what = if t.is_dir() {
            "a directory"
        } else {
            #[cfg(unix)]
            {
                use std::os::unix::fs::FileTypeExt as _;
                if t.is_fifo() {
                    "a FIFO (named pipe)"
                } else if t.is_char_device() || t.is_block_device() {
                    "a device"
                } else if t.is_socket() {
                    "a socket"
                } else {
                    "not a regular file"
                }
            }
            #[cfg(not(unix))]
            {
                "not a regular file"
            }
        };
        Err(format!(
            "cannot read the file: it is {what}, not a regular file"
        ))
    };
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read the file: {e}"))?;
    kind(&meta)?;
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read the file: {e}"))?;
    // Checked again on the file opened, in case the path changed in between.
    kind(
        &file
            .metadata()
            .map_err(|e| format!("cannot read the file: {e}"))?,
    )?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot read the file: {e}"))?;
    Ok(bytes)
}

/// The text of a robot or scenario file: at most [`MAX_FILE_BYTES`] read, UTF-8. The error is
/// the reason, to go with the file's name: the OS's for a file that cannot be read, the size
/// for one too large (read no further than the limit, so that a huge or endless file neither
/// fills the memory nor hangs the reader), the line of the first byte that is not UTF-8.
pub fn read_text(path: &Path) -> Result<String, String> {
    let bytes = read_regular(path, MAX_FILE_BYTES)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(format!(
            "the file is larger than {} MiB: a robot or scenario file is a few kB of TOML, is \
             this the right path?",
            MAX_FILE_BYTES >> 20
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|b| **b == b'\n').count() + 1;
        format!("the file is not UTF-8 text: byte {at} (line {line}) is not valid UTF-8; TOML files are UTF-8")
    })
}

/// The reason of a TOML error in words a user acts on: the reader's messages for a duplicate
/// key and for nesting past its depth limit say neither what to do nor that the file is at fault.
pub fn toml_reason(msg: &str) -> String {
    let msg = msg.trim();
    if msg.contains("cannot recurse further") || msg.contains("recursion limit") {
        "the file nests arrays or tables deeper than the TOML reader's limit; no robot or \
         scenario field is nested that deeply"
            .to_string()
    } else if msg.starts_with("duplicate key") {
        format!("{msg}: each key may be given once per table")
    } else if msg.contains(DATETIME_KEY) {
        match msg.split_once("expected one of ") {
            Some((_, keys)) => {
                format!("invalid type: date-time, expected a table (of {keys})")
            }
            None => "invalid type: date-time, expected a table".to_string(),
        }
    } else {
        msg.to_string()
    }
}

/// The key the TOML reader hands a date-time to a table under: a date-time where a table belongs
/// reads as an unknown field of that name, which [`toml_reason`] and [`toml_path`] turn back into
/// what it is.
const DATETIME_KEY: &str = "$__toml_private_datetime";

/// A field's path from a TOML error as written in the file: without the reader's private key of
/// a date-time given where a table belongs (the field is the table's).
pub fn toml_path(field: &str) -> &str {
    match field.strip_suffix(DATETIME_KEY) {
        Some(f) => f.strip_suffix('.').unwrap_or(f),
        None => field,
    }
}

/// Turns a TOML/serde error into a [`SpecError`], recovering the dotted key path from the span.
pub fn toml_error(text: &str, file: &str, e: &toml::de::Error) -> SpecError {
    let msg = toml_reason(e.message());
    let mut field = e
        .span()
        .map(|s| field_at(text, s.start))
        .unwrap_or_default();
    // For a missing or unknown key the span covers the table: append the key named in the message.
    if let Some(name) = backticked(&msg)
        && (msg.starts_with("missing field") || msg.starts_with("unknown field"))
    {
        let leaf = field.rsplit('.').next().unwrap_or("");
        if leaf != name {
            field = if field.is_empty() {
                name.to_string()
            } else {
                format!("{field}.{name}")
            };
        }
    }
    let field = toml_path(&field).to_string();
    let line = e.span().map(|s| line_at(text, s.start));
    let reason = match line {
        Some(l) => format!("{msg} (line {l})"),
        None => msg,
    };
    SpecError {
        file: file.to_string(),
        field,
        reason,
    }
}

/// The line (from 1) of byte `offset` of `text`.
pub fn line_at(text: &str, offset: usize) -> usize {
    text.bytes()
        .take(offset.min(text.len()))
        .filter(|b| *b == b'\n')
        .count()
        + 1
}

fn backticked(msg: &str) -> Option<&str> {
    let a = msg.find('`')?;
    let b = msg[a + 1..].find('`')?;
    Some(&msg[a + 1..a + 1 + b])
}

/// Best-effort dotted path of the key at byte `offset`: the enclosing `[table]` or `[[array]]`
/// header (with the index of each array of tables it is in, `plant.objects[1].cups[0]`) and, if
/// the offset is on a `key = value` line, the key.
pub fn field_at(text: &str, offset: usize) -> String {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let begin = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    let mut header = String::new();
    // Each array of tables seen so far (its dotted name as written) and its current entry.
    let mut arrays: Vec<(String, usize)> = Vec::new();
    for line in text[..end].lines() {
        let t = line.trim();
        if let Some(h) = t.strip_prefix("[[").and_then(|r| r.split("]]").next()) {
            let h = dotted(h);
            match arrays.iter_mut().find(|(k, _)| *k == h) {
                Some((_, n)) => *n += 1,
                None => arrays.push((h.clone(), 0)),
            }
            // A new entry starts its own nested arrays afresh.
            let nested = format!("{h}.");
            arrays.retain(|(k, _)| !k.starts_with(&nested));
            header = indexed_header(&h, &arrays);
        } else if let Some(h) = t.strip_prefix('[').and_then(|r| r.split(']').next()) {
            header = indexed_header(&dotted(h), &arrays);
        }
    }
    let this_line = &text[begin..end];
    let t = this_line.trim_start();
    let key = if t.starts_with('[') || t.starts_with('#') {
        None
    } else {
        t.split_once('=').map(|(k, _)| dotted(k))
    };
    match (header.is_empty(), key) {
        (_, Some(k)) if header.is_empty() => k,
        (_, Some(k)) => format!("{header}.{k}"),
        (_, None) => header,
    }
}

/// A dotted key as written (`a . "b"`) in the form the paths use (`a.b`).
fn dotted(key: &str) -> String {
    key.split('.')
        .map(|part| part.trim().trim_matches('"').trim_matches('\''))
        .collect::<Vec<_>>()
        .join(".")
}

/// Indexes each prefix of `h` that is an array of tables at its current entry:
/// `plant.objects.cups` → `plant.objects[1].cups[0]`.
fn indexed_header(h: &str, arrays: &[(String, usize)]) -> String {
    let mut prefix = String::new();
    let mut out = String::new();
    for part in h.split('.') {
        if !prefix.is_empty() {
            prefix.push('.');
            out.push('.');
        }
        prefix.push_str(part);
        out.push_str(part);
        if let Some((_, n)) = arrays.iter().find(|(k, _)| *k == prefix) {
            out.push_str(&format!("[{n}]"));
        }
    }
    out
}
