//! The run's truth channels, each a struct declared with
//! [`telemetry_channel!`](crate::telemetry_channel): what the plant does, as a laboratory's
//! motion capture and test equipment would record it, beside (never mixed with) what the flight
//! software downlinks. Fill a sample's fields by name and log it with
//! [`Logger::log_sample`](crate::Logger::log_sample). `assets/foxglove/layout.json` plots these
//! topics and the flight software's housekeeping; a test checks that every path it plots is
//! written by a run.
//!
//! Joints are ordered arm 0 shoulder, arm 0 elbow, arm 1 shoulder, arm 1 elbow (and so on for
//! more arms); thrusters in the robot file's order.

crate::telemetry_channel! {
    /// `/truth/base`: base pose and velocity (table frame).
    pub struct TruthBase = ("/truth/base", "freeflyer.truth.Base") {
        /// base x
        x: scalar, "m";
        /// base y
        y: scalar, "m";
        /// base heading
        theta: scalar, "rad";
        /// base x velocity
        vx: scalar, "m/s";
        /// base y velocity
        vy: scalar, "m/s";
        /// base angular velocity
        omega: scalar, "rad/s";
    }
}

crate::telemetry_channel! {
    /// `/truth/joints`: angles, rates and torques of `J` joints, and what their sensors read.
    pub struct TruthJoints<const J: usize> = ("/truth/joints", "freeflyer.truth.Joints") {
        /// joint angles
        q: array[J], "rad";
        /// joint rates
        rate: array[J], "rad/s";
        /// joint angles as the RVDTs read them (sensor frame, calibrated)
        q_sensed: array[J], "rad";
        /// joint rates as the tachometers read them (sensor frame, calibrated)
        rate_sensed: array[J], "rad/s";
        /// motor torques applied (after the amplifiers' limits)
        torque: array[J], "N·m";
    }
}

crate::telemetry_channel! {
    /// `/truth/tracking`: the truth against the flight software's downlinked references, at
    /// the instants they are of (each references report).
    pub struct TruthTracking<const A: usize> = ("/truth/tracking", "freeflyer.truth.Tracking") {
        /// true tip's distance from its reference, per arm (null where the tips are not flown)
        tip_error: array[A], "m";
        /// carried object's distance from its reference (null unless carrying)
        object_error: scalar, "m";
        /// carried object's heading error (null unless carrying)
        object_angle_error: scalar, "rad";
        /// base's distance from its reference (null unless the jets fly one)
        base_error: scalar, "m";
        /// base's heading error (null unless the jets fly one)
        base_angle_error: scalar, "rad";
    }
}

crate::telemetry_channel! {
    /// `/truth/momentum`: system momentum about the centre of mass, and the same from the jets'
    /// impulse alone (the two agree while nothing else pushes the robot).
    pub struct TruthMomentum = ("/truth/momentum", "freeflyer.truth.Momentum") {
        /// linear momentum, x
        linear_x: scalar, "kg·m/s";
        /// linear momentum, y
        linear_y: scalar, "kg·m/s";
        /// central angular momentum
        angular: scalar, "kg·m²/s";
        /// x momentum from the jets' impulse
        linear_x_from_jets: scalar, "kg·m/s";
        /// y momentum from the jets' impulse
        linear_y_from_jets: scalar, "kg·m/s";
        /// angular momentum from the jets' impulse
        angular_from_jets: scalar, "kg·m²/s";
    }
}

crate::telemetry_channel! {
    /// `/truth/thrusters`: each of `T` jets' thrust and their resultant, each the mean over the
    /// sample's interval (the jets switch at the base rate; a mean is what a person can read).
    pub struct TruthThrusters<const T: usize> = ("/truth/thrusters", "freeflyer.truth.Thrusters") {
        /// mean thrust of each jet over the interval
        thrust: array[T], "N";
        /// mean resultant force on the base over the interval, base frame x
        force_x: scalar, "N";
        /// mean resultant force on the base over the interval, base frame y
        force_y: scalar, "N";
        /// mean resultant torque about the base's centre of mass over the interval
        torque: scalar, "N·m";
    }
}

crate::telemetry_channel! {
    /// `/truth/resources`: gas and battery.
    pub struct TruthResources = ("/truth/resources", "freeflyer.truth.Resources") {
        /// tank pressure
        gas_pressure: scalar, "Pa";
        /// gas left in the tank
        gas_mass: scalar, "kg";
        /// battery voltage
        battery_voltage: scalar, "V";
        /// battery charge left, fraction 0..1
        battery_charge: scalar, "";
    }
}
