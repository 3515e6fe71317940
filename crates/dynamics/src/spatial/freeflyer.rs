//! A dual-arm free flyer of the kind §5 has in mind: two 7-DoF arms on a 6-DoF free base,
//! 20 speeds; and an object both can hold. The arms have the KUKA LBR iiwa 7 R800's
//! Denavit–Hartenberg lengths (0.34, 0.40, 0.40, 0.126 m) and axes (z, y, z, −y, z, y, z);
//! masses and inertias are representative values of the same order, not the vendor's data.

use nalgebra::{Isometry3, Vector3};

use super::kinematics::SpatialState;
use super::model::{
    FrameId, Joint, SpatialBase, SpatialBody, SpatialInertial, SpatialModel, SpatialModelError,
};

/// Capacity of the free flyer's model: 6 base speeds and 14 joints, with room for an object and
/// a passive spherical grasp (3 more speeds).
pub const FREE_FLYER_CAPACITY: usize = 24;

/// The free flyer's model type.
pub type FreeFlyerModel = SpatialModel<FREE_FLYER_CAPACITY>;

/// The robot with its named frames and speed indices, in a model of capacity `N` (20 fits the
/// open chains; [`DualArmFreeFlyer`] has room for a held object).
#[derive(Clone, Debug)]
pub struct DualArm<const N: usize> {
    /// The tree.
    pub model: SpatialModel<N>,
    /// Tool frames of arm 0 and arm 1 (z out of the flange).
    pub tips: [FrameId; 2],
    /// The base's frame at its origin.
    pub base_frame: FrameId,
    /// Speed index of each arm's first joint; the arm's joints follow it in order.
    pub arm_speeds: [usize; 2],
}

/// Link masses of one arm (kg), joint 1 to 7.
const LINK_MASS: [f64; 7] = [3.4, 3.4, 2.7, 2.7, 1.7, 1.8, 0.3];

/// (translation of the joint in the previous link's frame (m), axis): the iiwa's chain with the
/// wrist links' lengths lumped at the joints of the z axes.
const CHAIN: [([f64; 3], [f64; 3]); 7] = [
    ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
    ([0.0, 0.0, 0.34], [0.0, 1.0, 0.0]),
    ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
    ([0.0, 0.0, 0.40], [0.0, -1.0, 0.0]),
    ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
    ([0.0, 0.0, 0.40], [0.0, 1.0, 0.0]),
    ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
];

/// Centre of mass of link k along its z (m): half-way to the next joint.
const LINK_COM: [f64; 7] = [0.17, 0.0, 0.2, 0.0, 0.2, 0.0, 0.063];

/// Appends one 7-DoF arm to body `parent` of `model`, its first joint at `mount` (z the first
/// axis); returns the flange body and the first joint's speed index.
pub fn add_arm<const N: usize>(
    model: &mut SpatialModel<N>,
    parent: usize,
    mount: Isometry3<f64>,
) -> Result<(usize, usize), SpatialModelError> {
    let mut parent = parent;
    let mut first = 0;
    for (k, ((t, axis), (mass, com))) in CHAIN
        .iter()
        .zip(LINK_MASS.iter().zip(LINK_COM.iter()))
        .enumerate()
    {
        let local = Isometry3::translation(t[0], t[1], t[2]);
        let origin = if k == 0 { mount * local } else { local };
        let r = 0.06;
        let len = 2.0 * com.max(0.05);
        let side_moment = mass * (3.0 * r * r + len * len) / 12.0;
        let id = model.add_body(SpatialBody {
            parent,
            joint: Joint::revolute(origin, Vector3::new(axis[0], axis[1], axis[2])),
            inertial: SpatialInertial::new(
                *mass,
                Vector3::new(0.0, 0.0, *com),
                Vector3::new(side_moment, side_moment, 0.5 * mass * r * r),
            ),
        })?;
        if k == 0 {
            first = model.joint_dof(id).unwrap_or(0);
        }
        parent = id;
    }
    Ok((parent, first))
}

/// The 7-DoF arm alone on a fixed pedestal (identity pose), with its tool frame "tip".
pub fn fixed_arm<const N: usize>() -> Result<(SpatialModel<N>, FrameId), SpatialModelError> {
    let pedestal = SpatialInertial::new(10.0, Vector3::zeros(), Vector3::new(0.1, 0.1, 0.1));
    let mut m = SpatialModel::<N>::new(SpatialBase::Fixed(Isometry3::identity()), pedestal)?;
    let (flange, _) = add_arm(&mut m, 0, Isometry3::identity())?;
    let tip = m.add_frame("tip", flange, Isometry3::translation(0.0, 0.0, 0.126))?;
    Ok((m, tip))
}

/// The free flyer at [`FREE_FLYER_CAPACITY`].
pub type DualArmFreeFlyer = DualArm<FREE_FLYER_CAPACITY>;

impl<const N: usize> DualArm<N> {
    /// Builds the robot: a 150 kg base (1.0 × 0.8 × 0.6 m box) with both arms' first joints on
    /// its front face at y = ±0.3 m, their z axes forward (+x).
    pub fn new() -> Result<Self, SpatialModelError> {
        let (a, b, c) = (1.0f64, 0.8f64, 0.6f64);
        let mb = 150.0;
        let base = SpatialInertial::new(
            mb,
            Vector3::zeros(),
            Vector3::new(
                mb * (b * b + c * c) / 12.0,
                mb * (a * a + c * c) / 12.0,
                mb * (a * a + b * b) / 12.0,
            ),
        );
        let mut model = SpatialModel::<N>::new(SpatialBase::Free, base)?;
        let base_frame = model.add_frame("base", 0, Isometry3::identity())?;
        let mut tips = [FrameId(0); 2];
        let mut arm_speeds = [0; 2];
        for (arm, side) in [1.0f64, -1.0].iter().enumerate() {
            // z of the arm along +x of the base.
            let mount = Isometry3::new(
                Vector3::new(0.5 * a, 0.3 * side, 0.0),
                Vector3::new(0.0, core::f64::consts::FRAC_PI_2, 0.0),
            );
            let (parent, first) = add_arm(&mut model, 0, mount)?;
            arm_speeds[arm] = first;
            let name = if arm == 0 { "tip0" } else { "tip1" };
            tips[arm] = model.add_frame(name, parent, Isometry3::translation(0.0, 0.0, 0.126))?;
        }
        Ok(Self {
            model,
            tips,
            base_frame,
            arm_speeds,
        })
    }

    /// A state at rest with both arms bent: elbows at 1.2 rad, wrists at −0.8 rad, shoulders
    /// at ∓0.4 rad (tips ahead of the base, apart).
    pub fn bent() -> SpatialState<N> {
        let mut s = SpatialState::at_rest(Isometry3::identity());
        for (arm, side) in [1.0, -1.0].iter().enumerate() {
            let k0 = 6 + 7 * arm;
            let q = [0.3 * side, -0.4, 0.2 * side, 1.2, 0.1, -0.8, 0.0];
            for (j, v) in q.iter().enumerate() {
                s.q[k0 + j] = *v;
            }
        }
        s
    }
}
