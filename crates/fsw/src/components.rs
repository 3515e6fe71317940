//! The flight software's components: each owns its state and is called by the executive's rate
//! groups.

#[allow(
    clippy::indexing_slicing,
    reason = "the arm law indexes its joint and arm arrays in its kinematics (22 sites)"
)]
pub mod controller;
pub mod dispatch;
#[allow(
    clippy::indexing_slicing,
    reason = "the estimator indexes joints, cups and matrix rows (42 sites)"
)]
pub mod estimator;
#[allow(
    clippy::indexing_slicing,
    reason = "the joint monitors index the joint and monitor tables by id (6 sites, on the fast path)"
)]
pub mod fdir;
pub mod grippers;
#[allow(
    clippy::indexing_slicing,
    reason = "the guidance indexes the plan's arms, cups and segments (23 sites)"
)]
pub mod guidance;
pub mod housekeeping;
#[allow(
    clippy::indexing_slicing,
    reason = "the jet health indexes jets by number through its tables (8 sites)"
)]
pub mod jets;
pub mod modes;
pub mod noise;
pub mod propulsion;
pub mod sched;
#[allow(
    clippy::indexing_slicing,
    reason = "the trajectory segments index their polynomial coefficients (26 sites)"
)]
pub mod segment;
#[allow(
    clippy::indexing_slicing,
    reason = "the allocation's search and the valve timing index jets and candidates (28 sites)"
)]
pub mod thrusters;
pub mod timetag;
pub mod tracker;
