//! The run's standard telemetry channels. `assets/foxglove/layout.json` plots these topics and
//! fields, and a test checks that every path it plots is declared here; add fields freely, but
//! rename one only together with the layout.
//!
//! Joints are ordered arm 0 shoulder, arm 0 elbow, arm 1 shoulder, arm 1 elbow (and so on for
//! more arms); thrusters in the robot file's order. Values are logged as a flat `&[f64]` in the
//! order the fields are declared (see [`TelemetrySpec::sample_len`]).

use crate::telemetry::TelemetrySpec;

/// `/telemetry/base`: base pose and velocity, plant truth and FSW estimate.
pub fn base() -> TelemetrySpec {
    TelemetrySpec::new("/telemetry/base", "freeflyer.BaseState")
        .scalar("x_true", "m", "base x, plant truth")
        .scalar("y_true", "m", "base y, plant truth")
        .scalar("theta_true", "rad", "base heading, plant truth")
        .scalar("x_est", "m", "base x, FSW estimate")
        .scalar("y_est", "m", "base y, FSW estimate")
        .scalar("theta_est", "rad", "base heading, FSW estimate")
        .scalar("vx_true", "m/s", "base x velocity, plant truth")
        .scalar("vy_true", "m/s", "base y velocity, plant truth")
        .scalar("omega_true", "rad/s", "base angular velocity, plant truth")
        .scalar("vx_est", "m/s", "base x velocity, FSW estimate")
        .scalar("vy_est", "m/s", "base y velocity, FSW estimate")
        .scalar("omega_est", "rad/s", "base angular velocity, FSW estimate")
}

/// `/telemetry/joints`: angles, rates and torques of `joints` joints.
pub fn joints(joints: usize) -> TelemetrySpec {
    TelemetrySpec::new("/telemetry/joints", "freeflyer.Joints")
        .array("q_true", joints, "rad", "joint angles, plant truth")
        .array(
            "q_meas",
            joints,
            "rad",
            "joint angles, RVDT as read by the FSW",
        )
        .array("rate_true", joints, "rad/s", "joint rates, plant truth")
        .array(
            "rate_meas",
            joints,
            "rad/s",
            "joint rates, tachometer as read by the FSW",
        )
        .array(
            "torque_cmd",
            joints,
            "N·m",
            "motor torques commanded by the FSW",
        )
        .array(
            "torque_applied",
            joints,
            "N·m",
            "motor torques applied by the plant (limited)",
        )
}

/// `/telemetry/tracking`: tracking errors of `arms` tips, the carried object and the base.
pub fn tracking(arms: usize) -> TelemetrySpec {
    TelemetrySpec::new("/telemetry/tracking", "freeflyer.Tracking")
        .array(
            "tip_error",
            arms,
            "m",
            "tip distance from its desired point, per arm",
        )
        .scalar(
            "object_error",
            "m",
            "object distance from its desired position",
        )
        .scalar("object_angle_error", "rad", "object heading error")
        .scalar("base_error", "m", "base distance from its desired position")
        .scalar("base_angle_error", "rad", "base heading error")
}

/// `/telemetry/momentum`: system momentum about the centre of mass, from plant truth.
pub fn momentum() -> TelemetrySpec {
    TelemetrySpec::new("/telemetry/momentum", "freeflyer.Momentum")
        .scalar("linear_x", "kg·m/s", "linear momentum, x")
        .scalar("linear_y", "kg·m/s", "linear momentum, y")
        .scalar("angular", "kg·m²/s", "central angular momentum")
        .scalar(
            "linear_x_expected",
            "kg·m/s",
            "x momentum from the commanded thrust impulse",
        )
        .scalar(
            "linear_y_expected",
            "kg·m/s",
            "y momentum from the commanded thrust impulse",
        )
        .scalar(
            "angular_expected",
            "kg·m²/s",
            "angular momentum from the commanded impulse",
        )
}

/// `/telemetry/thrusters`: per-thruster thrust and valve state, and their resultant.
pub fn thrusters(thrusters: usize) -> TelemetrySpec {
    TelemetrySpec::new("/telemetry/thrusters", "freeflyer.Thrusters")
        .array(
            "thrust",
            thrusters,
            "N",
            "thrust produced by each jet (plant)",
        )
        .array(
            "valve_cmd",
            thrusters,
            "",
            "valve commanded open (1) or shut (0)",
        )
        .scalar("force_x", "N", "resultant thrust on the base, world x")
        .scalar("force_y", "N", "resultant thrust on the base, world y")
        .scalar(
            "torque",
            "N·m",
            "resultant thrust torque about the base centre",
        )
}

/// `/telemetry/resources`: gas and battery.
pub fn resources() -> TelemetrySpec {
    TelemetrySpec::new("/telemetry/resources", "freeflyer.Resources")
        .scalar("gas_pressure", "Pa", "tank pressure as read by the FSW")
        .scalar("gas_mass", "kg", "gas left in the tank, plant truth")
        .scalar("battery_voltage", "V", "battery voltage")
        .scalar("battery_charge", "", "battery charge left, fraction 0..1")
}

/// `/telemetry/mode`: the FSW mode, an index into `modes` (the FSW's mode names).
pub fn mode(modes: &[&str]) -> TelemetrySpec {
    TelemetrySpec::new("/telemetry/mode", "freeflyer.Mode").enumeration("mode", modes, "FSW mode")
}

/// `/telemetry/timing`: execution time and slips of each rate group, ordered fast, medium, slow.
pub fn timing() -> TelemetrySpec {
    TelemetrySpec::new("/telemetry/timing", "freeflyer.RateGroups")
        .array("exec_time", 3, "s", "last execution time per rate group")
        .array(
            "exec_time_max",
            3,
            "s",
            "longest execution time so far per rate group",
        )
        .array("slips", 3, "", "deadlines missed so far per rate group")
}
