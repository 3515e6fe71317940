//! Parameters: gains and limits with defaults and bounds, settable from the ground.
//!
//! The table in `params!` below is the parameter dictionary: each entry's doc comment, id, name,
//! SI unit, default and bounds. It generates [`ParamId`], [`SPECS`] and the look-ups by id and
//! by name that the command codec and the ground use.
//!
//! Rule: a value is accepted only if it is finite and `min ≤ value ≤ max` of its [`ParamSpec`];
//! a refused set leaves the old value in place.

macro_rules! params {
    ($( $(#[doc = $doc:literal])* $name:ident = $id:expr, $unit:expr, $default:expr, $min:expr, $max:expr; )*) => {
        /// A parameter. The discriminant is its id on the link.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        #[repr(u16)]
        pub enum ParamId {
            $( $(#[doc = $doc])* $name = $id, )*
        }

        /// The parameter table: id, name, unit, default, bounds, in id order.
        pub const SPECS: &[ParamSpec] = &[
            $( ParamSpec {
                id: ParamId::$name,
                name: stringify!($name),
                description: concat!($($doc),*),
                unit: $unit,
                default: $default,
                min: $min,
                max: $max,
            }, )*
        ];

        impl ParamId {
            /// Every parameter, in id order.
            pub const ALL: &'static [ParamId] = &[$(ParamId::$name,)*];

            /// The parameter for its link id.
            pub const fn from_u16(v: u16) -> Option<ParamId> {
                match v {
                    $( $id => Some(ParamId::$name), )*
                    _ => None,
                }
            }
        }
    };
}

params! {
    /// Base position stiffness for station keeping, kp (s⁻²): a = kp·e + kd·ė.
    StationKpPos = 0, "1/s^2", 4.0, 0.0, 100.0;
    /// Base position damping for station keeping, kd (s⁻¹).
    StationKdPos = 1, "1/s", 4.0, 0.0, 50.0;
    /// Base attitude stiffness, kp (s⁻²).
    StationKpAtt = 2, "1/s^2", 4.0, 0.0, 100.0;
    /// Base attitude damping, kd (s⁻¹).
    StationKdAtt = 3, "1/s", 4.0, 0.0, 50.0;
    /// Tip (endpoint) stiffness, kp (s⁻²).
    TipKp = 4, "1/s^2", 100.0, 0.0, 2500.0;
    /// Tip (endpoint) damping, kd (s⁻¹).
    TipKd = 5, "1/s", 20.0, 0.0, 200.0;
    /// Largest commanded squeeze on a carried object (N).
    SqueezeMax = 6, "N", 5.0, 0.0, 20.0;
    /// Motor torque limit applied to every joint command (N·m).
    TorqueLimit = 7, "N*m", 2.0, 0.0, 10.0;
    /// Allocation weight on force error (N⁻²).
    AllocForceWeight = 8, "1/N^2", 1.0, 0.0, 1000.0;
    /// Allocation weight on torque error ((N·m)⁻²).
    AllocTorqueWeight = 9, "1/(N*m)^2", 32.0, 0.0, 10000.0;
    /// Allocation cost of one open valve (cost units per valve).
    AllocGasWeight = 10, "1", 1.0, 0.0, 10.0;
    /// Valve minimum time open once open (s); the robot description's valves hold 12 ms.
    ValveMinOn = 11, "s", 0.012, 0.001, 0.05;
    /// Tank pressure below which gas is low (Pa).
    GasLowPressure = 12, "Pa", 5.0e5, 0.0, 2.0e7;
    /// Vision loss timeout (s).
    VisionTimeout = 13, "s", 0.5, 0.05, 10.0;
    /// Joint-limit approach margin (rad).
    JointLimitMargin = 14, "rad", 0.1, 0.0, 1.0;
    /// Thruster anomaly threshold on |a_expected − a_observed| (m/s²).
    ThrusterAnomalyAccel = 15, "m/s^2", 0.01, 0.0, 1.0;
    /// Estimator divergence threshold on the position innovation (m).
    EstimatorInnovationLimit = 16, "m", 0.05, 0.001, 1.0;
    /// Valve opening delay, drive bit to gas flowing (s); robot description: 8 ms.
    ValveOpenDelay = 17, "s", 0.008, 0.0, 0.05;
    /// Valve closing delay, drive bit cleared to gas stopped (s); robot description: 6 ms.
    ValveCloseDelay = 18, "s", 0.006, 0.0, 0.05;
    /// Battery voltage below which the motor amplifiers and valve drivers brown out (V); the
    /// robot description's battery runs 25.2 V full to 21 V empty.
    BatteryLowVoltage = 19, "V", 20.0, 0.0, 50.0;
    /// Disagreement of a joint's RVDT with its integrated rate, over the estimator's 3 s window,
    /// beyond which the RVDT is judged stuck (rad).
    RvdtResidualLimit = 20, "rad", 0.02, 0.001, 1.0;
    /// Age of the sensor frame beyond which the I/O link is lost (s): actuators off at once,
    /// link loss evented and Safe at the next FDIR sample.
    LinkTimeout = 21, "s", 0.02, 0.002, 1.0;
    /// Efficiency below which the jet that explains the acceleration residual is judged weak
    /// and the allocation counts it at what it gives (1).
    ThrusterWeakEfficiency = 22, "1", 0.8, 0.0, 1.0;
    /// Efficiency below which a jet is not weak but dead (a valve stuck shut): left to the
    /// thruster-anomaly monitor and Safe (1).
    ThrusterDeadEfficiency = 23, "1", 0.25, 0.0, 1.0;
    /// Share of a motor's torque, fitted over the estimator's 0.5 s window, that may fail to act
    /// before its amplifier is judged dead and its arm disabled (1).
    MotorLostLimit = 24, "1", 0.5, 0.0, 1.0;
    /// RMS torque a motor must have been sent over that window for its fit to be judged
    /// (N·m): below it the joints' noise decides the share.
    MotorDriveMin = 25, "N*m", 0.02, 0.0, 2.0;
}

/// Number of parameters.
pub const PARAM_COUNT: usize = SPECS.len();

/// One parameter's description.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamSpec {
    /// Id.
    pub id: ParamId,
    /// Name, as the ground writes it (`TipKp`).
    pub name: &'static str,
    /// What it is (the table's doc comment).
    pub description: &'static str,
    /// SI unit.
    pub unit: &'static str,
    /// Value at start.
    pub default: f64,
    /// Smallest accepted value.
    pub min: f64,
    /// Largest accepted value.
    pub max: f64,
}

impl ParamSpec {
    /// Whether `v` is acceptable: finite and inside `[min, max]`.
    pub fn accepts(&self, v: f64) -> Result<(), ParamError> {
        if !v.is_finite() {
            Err(ParamError::NotFinite)
        } else if v < self.min || v > self.max {
            Err(ParamError::OutOfBounds)
        } else {
            Ok(())
        }
    }
}

impl ParamId {
    /// This parameter's spec.
    #[allow(
        clippy::indexing_slicing,
        reason = "indexed by its own discriminant, in bounds by construction"
    )]
    pub fn spec(self) -> &'static ParamSpec {
        // SPECS is in id order with ids 0..PARAM_COUNT (checked by a test).
        &SPECS[self as usize]
    }

    /// Its name (`TipKp`).
    pub fn name(self) -> &'static str {
        self.spec().name
    }

    /// The parameter called `name`.
    pub fn from_name(name: &str) -> Option<ParamId> {
        SPECS.iter().find(|s| s.name == name).map(|s| s.id)
    }
}

impl core::fmt::Display for ParamId {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a set was refused. The discriminant is its code on the downlink.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum ParamError {
    /// NaN or infinite.
    NotFinite = 1,
    /// Outside the parameter's bounds.
    OutOfBounds = 2,
}

impl ParamError {
    /// The reason for its downlink code.
    pub const fn from_u8(v: u8) -> Option<ParamError> {
        match v {
            1 => Some(ParamError::NotFinite),
            2 => Some(ParamError::OutOfBounds),
            _ => None,
        }
    }
}

impl core::fmt::Display for ParamError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ParamError::NotFinite => "the value is not a finite number",
            ParamError::OutOfBounds => "the value is outside the parameter's bounds",
        })
    }
}

impl core::error::Error for ParamError {}

/// The live parameter values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    values: [f64; PARAM_COUNT],
}

impl Default for Params {
    fn default() -> Self {
        Self::new()
    }
}

impl Params {
    /// Every parameter at its default.
    pub fn new() -> Self {
        let mut values = [0.0; PARAM_COUNT];
        for (v, s) in values.iter_mut().zip(SPECS) {
            *v = s.default;
        }
        Self { values }
    }

    /// The current value of `id` (in its unit).
    #[allow(
        clippy::indexing_slicing,
        reason = "indexed by its own discriminant, in bounds by construction"
    )]
    pub fn get(&self, id: ParamId) -> f64 {
        self.values[id as usize]
    }

    /// Sets `id` to `v` if its spec accepts it.
    #[allow(
        clippy::indexing_slicing,
        reason = "indexed by its own discriminant, in bounds by construction"
    )]
    pub fn set(&mut self, id: ParamId, v: f64) -> Result<(), ParamError> {
        id.spec().accepts(v)?;
        self.values[id as usize] = v;
        Ok(())
    }
}

#[cfg(test)]
mod tests;
