//! The run's standard telemetry channels, each a struct declared with
//! [`telemetry_channel!`](crate::telemetry_channel): fill a sample's fields by name and log it
//! with [`Logger::log_sample`](crate::Logger::log_sample). `assets/foxglove/layout.json` plots
//! these topics and fields, and a test checks that every path it plots is declared here; add
//! fields freely, but rename one only together with the layout. (`/telemetry/mode`, whose
//! names are the flight software's modes, is declared where those are known.)
//!
//! Joints are ordered arm 0 shoulder, arm 0 elbow, arm 1 shoulder, arm 1 elbow (and so on for
//! more arms); thrusters in the robot file's order.

crate::telemetry_channel! {
    /// `/telemetry/base`: base pose and velocity, plant truth and FSW estimate.
    pub struct BaseState = ("/telemetry/base", "freeflyer.BaseState") {
        /// base x, plant truth
        x_true: scalar, "m";
        /// base y, plant truth
        y_true: scalar, "m";
        /// base heading, plant truth
        theta_true: scalar, "rad";
        /// base x, FSW estimate
        x_est: scalar, "m";
        /// base y, FSW estimate
        y_est: scalar, "m";
        /// base heading, FSW estimate
        theta_est: scalar, "rad";
        /// base x velocity, plant truth
        vx_true: scalar, "m/s";
        /// base y velocity, plant truth
        vy_true: scalar, "m/s";
        /// base angular velocity, plant truth
        omega_true: scalar, "rad/s";
        /// base x velocity, FSW estimate
        vx_est: scalar, "m/s";
        /// base y velocity, FSW estimate
        vy_est: scalar, "m/s";
        /// base angular velocity, FSW estimate
        omega_est: scalar, "rad/s";
    }
}

crate::telemetry_channel! {
    /// `/telemetry/joints`: angles, rates and torques of `J` joints.
    pub struct Joints<const J: usize> = ("/telemetry/joints", "freeflyer.Joints") {
        /// joint angles, plant truth
        q_true: array[J], "rad";
        /// joint angles, RVDT as read by the FSW
        q_meas: array[J], "rad";
        /// joint rates, plant truth
        rate_true: array[J], "rad/s";
        /// joint rates, tachometer as read by the FSW
        rate_meas: array[J], "rad/s";
        /// motor torques commanded by the FSW
        torque_cmd: array[J], "N·m";
        /// motor torques applied by the plant (limited)
        torque_applied: array[J], "N·m";
    }
}

crate::telemetry_channel! {
    /// `/telemetry/tracking`: tracking errors of `A` tips, the carried object and the base.
    pub struct Tracking<const A: usize> = ("/telemetry/tracking", "freeflyer.Tracking") {
        /// tip distance from its desired point, per arm
        tip_error: array[A], "m";
        /// object distance from its desired position
        object_error: scalar, "m";
        /// object heading error
        object_angle_error: scalar, "rad";
        /// base distance from its desired position
        base_error: scalar, "m";
        /// base heading error
        base_angle_error: scalar, "rad";
    }
}

crate::telemetry_channel! {
    /// `/telemetry/momentum`: system momentum about the centre of mass, from plant truth.
    pub struct Momentum = ("/telemetry/momentum", "freeflyer.Momentum") {
        /// linear momentum, x
        linear_x: scalar, "kg·m/s";
        /// linear momentum, y
        linear_y: scalar, "kg·m/s";
        /// central angular momentum
        angular: scalar, "kg·m²/s";
        /// x momentum from the commanded thrust impulse
        linear_x_expected: scalar, "kg·m/s";
        /// y momentum from the commanded thrust impulse
        linear_y_expected: scalar, "kg·m/s";
        /// angular momentum from the commanded impulse
        angular_expected: scalar, "kg·m²/s";
    }
}

crate::telemetry_channel! {
    /// `/telemetry/thrusters`: per-thruster thrust and valve state of `T` jets, and their
    /// resultant.
    pub struct Thrusters<const T: usize> = ("/telemetry/thrusters", "freeflyer.Thrusters") {
        /// thrust produced by each jet (plant)
        thrust: array[T], "N";
        /// valve commanded open (1) or shut (0)
        valve_cmd: array[T], "";
        /// resultant thrust on the base, world x
        force_x: scalar, "N";
        /// resultant thrust on the base, world y
        force_y: scalar, "N";
        /// resultant thrust torque about the base centre
        torque: scalar, "N·m";
    }
}

crate::telemetry_channel! {
    /// `/telemetry/resources`: gas and battery.
    pub struct Resources = ("/telemetry/resources", "freeflyer.Resources") {
        /// tank pressure as read by the FSW
        gas_pressure: scalar, "Pa";
        /// gas left in the tank, plant truth
        gas_mass: scalar, "kg";
        /// battery voltage
        battery_voltage: scalar, "V";
        /// battery charge left, fraction 0..1
        battery_charge: scalar, "";
    }
}

crate::telemetry_channel! {
    /// `/telemetry/timing`: execution time and slips of each rate group, ordered fast, medium,
    /// slow.
    pub struct RateGroups = ("/telemetry/timing", "freeflyer.RateGroups") {
        /// last execution time per rate group
        exec_time: array[3], "s";
        /// longest execution time so far per rate group
        exec_time_max: array[3], "s";
        /// deadlines missed so far per rate group
        slips: array[3], "";
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Channel, FieldKind, TelemetrySpec};

    fn check<C: Channel + Default>() -> TelemetrySpec {
        let spec = C::spec();
        spec.validate().unwrap();
        let mut v = Vec::new();
        C::default().values(&mut v);
        assert_eq!(v.len(), spec.sample_len(), "{}", spec.topic);
        for f in &spec.fields {
            assert!(!f.description.is_empty(), "{}.{}", spec.topic, f.name);
        }
        spec
    }

    #[test]
    fn declarations_make_valid_specs_of_the_right_length() {
        check::<BaseState>();
        let joints = check::<Joints<4>>();
        assert_eq!(joints.fields[0].kind, FieldKind::Array(4));
        assert_eq!(joints.fields[0].description, "joint angles, plant truth");
        assert_eq!(joints.fields[4].unit, "N·m");
        check::<Tracking<2>>();
        check::<Momentum>();
        assert_eq!(check::<Thrusters<8>>().sample_len(), 19);
        check::<Resources>();
        check::<RateGroups>();
    }

    #[test]
    fn values_follow_the_declaration_not_the_literal() {
        // Fields written in another order than declared still land in declaration order.
        let s = Tracking::<2> {
            base_angle_error: 5.0,
            base_error: 4.0,
            object_angle_error: 3.0,
            object_error: 2.0,
            tip_error: [0.0, 1.0],
        };
        let mut v = Vec::new();
        s.values(&mut v);
        assert_eq!(v, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    }
}
