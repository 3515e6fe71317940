//! The general 3D case of paper §5: any free-flying (or fixed) tree of rigid bodies on revolute,
//! prismatic and fixed joints about any axis, with the same formulation as the planar crate.
//!
//! - [`model`]: the fixed-capacity spatial tree and its named frames.
//! - [`kinematics`]: poses, velocities, bias accelerations, momenta, Jacobians.
//! - [`dynamics`]: the O(n) Newton–Euler recursion, and the composite-rigid-body mass matrix
//!   with forward dynamics as the independent second algorithm.
//!
//! Conventions: SI, f64, vectors in the world frame; a free base's speeds are its origin's
//! velocity then its angular velocity, both in the world; its orientation a unit quaternion
//! (base to world).

pub mod dynamics;
pub mod freeflyer;
pub mod kinematics;
pub mod model;
pub mod planar;
pub mod rows;

pub use dynamics::{
    ExternalWrench, SpatialInverseDynamics, spatial_bias_forces, spatial_forward_dynamics,
    spatial_generalized_loads, spatial_inverse_dynamics, spatial_mass_matrix,
    spatial_mass_matrix_method,
};
pub use kinematics::{SpatialKinematics, SpatialState};
pub use model::{
    BodyId, Frame, FrameId, Joint, JointKind, SpatialBase, SpatialBody, SpatialInertial,
    SpatialModel, SpatialModelError,
};
