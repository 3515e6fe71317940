//! Planar multibody dynamics for a free-flying robot, after Koningstein, Ullman & Cannon,
//! "Computed Torque Control of a Free-Flying Cooperating-Arm Robot" (Stanford ARL, 1989).
//!
//! - [`model`]: a fixed-capacity tree of rigid bodies; body 0 the base (free or fixed), every
//!   other body on a revolute joint of its parent; named points.
//! - [`kinematics`]: poses, velocities, bias accelerations, centre of mass and momenta.
//! - [`rows`]: every objective as rows `a = J u̇ + b(q, u)` from partial velocities (§2).
//! - [`jacobian`]: the augmented Jacobian J^S and the solution for u̇ (§3), with its condition
//!   number and damped least squares near singularities.
//! - [`inverse`]: the O(n) Newton–Euler recursion for joint torques (§4) and the closed-chain
//!   squeeze split.
//! - [`mass_matrix`]: the baseline mass-matrix method and forward dynamics.
//! - [`arl`]: the laboratory robot and its configurations.
//!
//! No heap, no I/O, no clock: `no_std` with `libm` when built without the `std` feature. All
//! quantities are SI and f64; vectors are in the world (table) frame unless said otherwise.
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]
// Flight code has no panic of its own making (tests may): a failure is an `Option`, a
// `Result` or a safe mode. What the optimiser cannot prove in bounds is counted on the firmware
// (`.ci/panic-paths`). Indexing and slicing are denied too, but in the modules that allow
// them, each saying why.
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::todo,
        clippy::unimplemented,
        clippy::unreachable,
        clippy::indexing_slicing
    )
)]

#[allow(
    clippy::indexing_slicing,
    reason = "the two-arm model indexes its arms and links (10 sites)"
)]
pub mod arl;
#[allow(
    clippy::indexing_slicing,
    reason = "the inverse dynamics index joints and matrix entries (20 sites)"
)]
pub mod inverse;
#[allow(
    clippy::indexing_slicing,
    reason = "the Jacobians are built entry by entry (13 sites)"
)]
pub mod jacobian;
#[allow(
    clippy::indexing_slicing,
    reason = "the chain's kinematics index links and joints (22 sites)"
)]
pub mod kinematics;
#[allow(
    clippy::indexing_slicing,
    reason = "the dense factorisations index matrix entries (50 sites)"
)]
pub mod linalg;
#[allow(
    clippy::indexing_slicing,
    reason = "the mass matrix is built entry by entry (17 sites)"
)]
pub mod mass_matrix;
pub mod model;
pub mod planar;
pub mod rows;
#[allow(
    clippy::indexing_slicing,
    reason = "the spatial recursions index bodies and joints (105 sites)"
)]
pub mod spatial;

pub use arl::{ArlParams, ArlRobot, Configuration, ObjectParams};
pub use inverse::{ChainCut, ClosedChainDynamics, InverseDynamics, inverse_dynamics};
pub use jacobian::{AugmentedJacobian, SolveError};
pub use kinematics::Kinematics;
pub use mass_matrix::{forward_dynamics, mass_matrix, mass_matrix_method};
pub use model::{BaseJoint, Body, BodyId, Inertial, Model, ModelError, PointId};
pub use nalgebra::{SMatrix, SVector, Vector2};
pub use planar::{Reference, rotate_by, wrap_angle};
pub use rows::{ExternalLoad, Objective, momentum_rates, momentum_rates_about};
