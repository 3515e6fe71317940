//! The planar crate's models as spatial ones (paper §5: the air table is the general case with
//! every joint axis along z): the bridge the planar equivalence is checked through.

use nalgebra::{Isometry3, Vector3};

use super::model::{
    Joint, SpatialBase, SpatialBody, SpatialInertial, SpatialModel, SpatialModelError,
};
use crate::model::{BaseJoint, Inertial, Model};

/// A planar body's mass properties as a flat plate in z = 0: moments (I/2, I/2, I), the
/// thinnest body the triangle inequality allows. Out of the plane they enter no in-plane result.
fn plate(i: &Inertial) -> SpatialInertial {
    let iz = i.inertia;
    SpatialInertial::new(
        i.mass,
        Vector3::new(i.com.x, i.com.y, 0.0),
        Vector3::new(0.5 * iz, 0.5 * iz, iz),
    )
}

/// The spatial model of a planar one: revolute joints about z, the same bodies and points (as
/// frames with the planar names). A free planar base becomes a 6-DoF free base, of whose speeds
/// x, y and θ are [`planar_speed`]'s images.
pub fn from_planar<const P: usize, const N: usize>(
    model: &Model<P>,
) -> Result<SpatialModel<N>, SpatialModelError> {
    let base = match model.base() {
        BaseJoint::Free => SpatialBase::Free,
        BaseJoint::Fixed { x, y, theta } => SpatialBase::Fixed(Isometry3::new(
            Vector3::new(x, y, 0.0),
            Vector3::new(0.0, 0.0, theta),
        )),
    };
    let bodies = model.bodies();
    let b0 = bodies
        .first()
        .ok_or(SpatialModelError::NoSuchBody { body: 0 })?;
    let mut s = SpatialModel::<N>::new(base, plate(&b0.inertial))?;
    for b in bodies.iter().skip(1) {
        let origin = Isometry3::new(
            Vector3::new(b.joint.x, b.joint.y, 0.0),
            Vector3::new(0.0, 0.0, b.joint_offset),
        );
        s.add_body(SpatialBody {
            parent: b.parent,
            joint: Joint::revolute(origin, Vector3::z()),
            inertial: plate(&b.inertial),
        })?;
    }
    for p in model.points() {
        let local = Isometry3::translation(p.local.x, p.local.y, 0.0);
        s.add_frame(p.name(), p.body, local)?;
    }
    Ok(s)
}

/// The spatial speed that planar speed `s` maps to: x → 0, y → 1, θ → 5 (ω_z) for a free base;
/// joints keep their order after the base's speeds.
pub fn planar_speed<const P: usize>(model: &Model<P>, s: usize) -> usize {
    match (model.base_dofs(), s) {
        (3, 0) => 0,
        (3, 1) => 1,
        (3, 2) => 5,
        (3, _) => s + 3,
        _ => s,
    }
}
