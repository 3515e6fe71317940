//! Wiring between the robot file, the plant, the flight software and the logger.
//!
//! The flight software carries its own model of the robot (`dynamics`); the plant simulates the
//! hardware on rapier2d. Both are built here from the same robot file, the way the laboratory's
//! flight code was configured from the robot's measured parameters.

pub mod campaign;
pub mod config;
pub mod dictionary;
pub mod ground;
pub mod inputs;
pub mod link;
pub mod logging;
pub mod qemu;
pub mod radio;
pub mod record;
pub mod run;
pub mod scenario;
pub mod sim;
pub mod spacelink;
pub mod splitmix;
pub mod view;
