//! The flight software's components: each owns its state and is called by the executive's rate
//! groups.

pub mod controller;
pub mod dispatch;
pub mod estimator;
pub mod fdir;
pub mod grippers;
pub mod guidance;
pub mod housekeeping;
pub mod jets;
pub mod modes;
pub mod noise;
pub mod propulsion;
pub mod sched;
pub mod segment;
pub mod thrusters;
pub mod timetag;
pub mod tracker;
