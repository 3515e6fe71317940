//! The air-cushion table and the robot's hardware, simulated on rapier2d.
//!
//! The plant reads an [`fsw::hw::ActuatorFrame`] and produces an [`fsw::hw::SensorFrame`], as the
//! laboratory's I/O boards did. It never calls `dynamics` for its physics, so that it is an
//! independent check of the model.
