//! The Stanford ARL dual-arm free-flying robot (paper §6, Fig. 2): a base with two 2-link planar
//! arms on rays 90° apart, 7 speeds free-flying; and its configurations (paper §5): fixed base,
//! free-flying open chains, one arm holding an object (a longer chain), both arms holding one
//! object (a closed chain, cut at the second grasp).

use nalgebra::Vector2;

use crate::inverse::ChainCut;
use crate::model::{BaseJoint, Body, BodyId, Inertial, Model, ModelError, PointId};
use crate::rows::Objective;

/// Capacity of the ARL model: 3 base speeds + 4 joints + 1 object pin.
pub const ARL_CAPACITY: usize = 8;

/// The ARL robot's model type.
pub type ArlModel = Model<ARL_CAPACITY>;

/// One link of an arm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkParams {
    /// Joint-to-joint (or joint-to-tip) length (m).
    pub length: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Distance of the centre of mass from the link's joint, along the link (m).
    pub com: f64,
    /// Central moment of inertia (kg·m²).
    pub inertia: f64,
}

/// One arm: shoulder mount on the base and two links.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmParams {
    /// Shoulder joint in the base frame (m).
    pub mount: Vector2<f64>,
    /// Direction of the arm's ray in the base frame at zero shoulder angle (rad).
    pub mount_angle: f64,
    /// Shoulder link, then elbow link.
    pub links: [LinkParams; 2],
}

/// Plain parameters of the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArlParams {
    /// Base mass properties, centre of mass in the base frame.
    pub base: Inertial,
    /// The two arms.
    pub arms: [ArmParams; 2],
    /// Thruster mount points in the base frame (m); their forces are given per cycle.
    pub thruster_mounts: [Vector2<f64>; 8],
}

impl ArlParams {
    /// Representative values for the laboratory robot. The paper gives ≈ 50 kg and Ø 0.5 m;
    /// link lengths, masses and inertias here are assumptions of the same order.
    pub fn representative() -> Self {
        let r = 0.25;
        let link = |length: f64, mass: f64| LinkParams {
            length,
            mass,
            com: 0.5 * length,
            inertia: mass * length * length / 12.0,
        };
        let arm = |angle: f64| ArmParams {
            mount: Vector2::new(r * libm::cos(angle), r * libm::sin(angle)),
            mount_angle: angle,
            links: [link(0.35, 2.5), link(0.30, 1.5)],
        };
        let q = core::f64::consts::FRAC_PI_4;
        // Four 90° pairs at the corners of the square inscribed in the base circle.
        let corner = |k: f64| {
            let a = q + k * 2.0 * q;
            Vector2::new(r * libm::cos(a), r * libm::sin(a))
        };
        let c = [corner(0.0), corner(1.0), corner(2.0), corner(3.0)];
        Self {
            base: Inertial {
                mass: 42.0,
                com: Vector2::zeros(),
                inertia: 0.5 * 42.0 * r * r,
            },
            arms: [arm(q), arm(-q)],
            thruster_mounts: [c[0], c[0], c[1], c[1], c[2], c[2], c[3], c[3]],
        }
    }
}

/// A rigid object the grippers can hold: mass properties and its two cups, in the object's own
/// frame (whose origin is the object's reference point).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectParams {
    /// Mass properties; `com` in the object frame.
    pub inertial: Inertial,
    /// Cup grasp points in the object frame (m).
    pub cups: [Vector2<f64>; 2],
}

/// Which paper configuration the model is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Configuration {
    /// Base held fixed: only tip rows.
    FixedBase,
    /// Free-flying base, both arms open chains: tip rows + momentum rows.
    FreeFlying,
    /// One arm holds an object through a pin: object pose rows + other tip + momentum.
    OneArmHolding {
        /// The arm that holds it.
        arm: usize,
    },
    /// Both arms hold the object: object pose + momentum + pin closure at the second grasp.
    TwoArmHolding {
        /// The arm whose grasp is part of the tree; the other closes the loop.
        first: usize,
    },
}

/// Why a configuration change was refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ArlError {
    /// The model rejected a body or point.
    Model(ModelError),
    /// Arm index not 0 or 1.
    NoSuchArm(usize),
    /// Cup index not 0 or 1.
    NoSuchCup(usize),
    /// An object is already held / none is held.
    WrongConfiguration(Configuration),
    /// The fixed-base model has no momentum rows; holding objects needs a free base.
    FixedBase,
}

impl core::fmt::Display for ArlError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ArlError::Model(e) => write!(f, "the model refused the change: {e}"),
            ArlError::NoSuchArm(a) => write!(f, "there is no arm {a}: the robot has arms 0 and 1"),
            ArlError::NoSuchCup(c) => {
                write!(f, "there is no cup {c}: an object has cups 0 and 1")
            }
            ArlError::WrongConfiguration(c) => {
                write!(f, "the change is not possible in configuration {c:?}")
            }
            ArlError::FixedBase => write!(
                f,
                "the fixed-base model has no momentum rows; holding an object needs a free base"
            ),
        }
    }
}

impl core::error::Error for ArlError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            ArlError::Model(e) => Some(e),
            _ => None,
        }
    }
}

impl From<ModelError> for ArlError {
    fn from(e: ModelError) -> Self {
        ArlError::Model(e)
    }
}

/// A short list of objectives, no heap.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Objectives {
    items: [Objective; 6],
    len: usize,
}

impl Objectives {
    fn from(items: &[Objective]) -> Self {
        let mut o = Self {
            items: [Objective::LinearMomentumRate; 6],
            len: 0,
        };
        // Every list below has at most 6 items; a longer one would be cut, never a panic.
        for (dst, src) in o.items.iter_mut().zip(items) {
            *dst = *src;
            o.len += 1;
        }
        o
    }

    /// The objectives, in row order.
    pub fn as_slice(&self) -> &[Objective] {
        self.items.get(..self.len).unwrap_or(&[])
    }

    /// Total rows.
    pub fn rows(&self) -> usize {
        self.as_slice().iter().map(|o| o.rows()).sum()
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Held {
    body: BodyId,
    arm: usize,
    cup: usize,
    reference: PointId,
    cups: [PointId; 2],
    closed: bool,
}

/// The ARL robot model with its named points and current configuration.
#[derive(Clone, Debug)]
pub struct ArlRobot {
    /// The tree.
    pub model: ArlModel,
    /// Tip points of arm 0 and arm 1.
    pub tips: [PointId; 2],
    /// Bodies of [arm][link].
    pub links: [[BodyId; 2]; 2],
    /// Thruster mount points on the base.
    pub thrusters: [PointId; 8],
    params: ArlParams,
    held: Option<Held>,
}

const TIP_NAMES: [&str; 2] = ["tip0", "tip1"];
const JET_NAMES: [&str; 8] = [
    "jet0", "jet1", "jet2", "jet3", "jet4", "jet5", "jet6", "jet7",
];

impl ArlRobot {
    /// Builds the robot: base, arm 0 (shoulder, elbow), arm 1 (shoulder, elbow). Coordinates:
    /// [x, y, θ, q₀ₛ, q₀ₑ, q₁ₛ, q₁ₑ] for a free base.
    pub fn new(params: &ArlParams, base: BaseJoint) -> Result<Self, ArlError> {
        let mut model = ArlModel::new(base, params.base)?;
        let mut links = [[0; 2]; 2];
        let mut tips = [PointId(0); 2];
        for (a, arm) in params.arms.iter().enumerate() {
            let [l1, l2] = arm.links;
            let link_inertial = |l: &LinkParams| Inertial {
                mass: l.mass,
                com: Vector2::new(l.com, 0.0),
                inertia: l.inertia,
            };
            let s = model.add_body(Body {
                parent: 0,
                joint: arm.mount,
                joint_offset: arm.mount_angle,
                inertial: link_inertial(&l1),
            })?;
            let e = model.add_body(Body {
                parent: s,
                joint: Vector2::new(l1.length, 0.0),
                joint_offset: 0.0,
                inertial: link_inertial(&l2),
            })?;
            links[a] = [s, e];
            tips[a] = model.add_point(TIP_NAMES[a], e, Vector2::new(l2.length, 0.0))?;
        }
        let mut thrusters = [PointId(0); 8];
        for (k, p) in params.thruster_mounts.iter().enumerate() {
            thrusters[k] = model.add_point(JET_NAMES[k], 0, *p)?;
        }
        Ok(Self {
            model,
            tips,
            links,
            thrusters,
            params: *params,
            held: None,
        })
    }

    /// The parameters it was built from.
    pub fn params(&self) -> &ArlParams {
        &self.params
    }

    /// The current configuration.
    pub fn configuration(&self) -> Configuration {
        match (self.model.base(), self.held) {
            (BaseJoint::Fixed { .. }, _) => Configuration::FixedBase,
            (_, None) => Configuration::FreeFlying,
            (_, Some(h)) if h.closed => Configuration::TwoArmHolding { first: h.arm },
            (_, Some(h)) => Configuration::OneArmHolding { arm: h.arm },
        }
    }

    /// Arm `arm` grasps cup `cup` of an object: the object is appended to that arm's chain
    /// through a pin at the tip. The new coordinate (last) is the object's angle relative to
    /// the elbow link.
    pub fn grasp(&mut self, arm: usize, cup: usize, object: &ObjectParams) -> Result<(), ArlError> {
        if arm > 1 {
            return Err(ArlError::NoSuchArm(arm));
        }
        if cup > 1 {
            return Err(ArlError::NoSuchCup(cup));
        }
        if matches!(self.model.base(), BaseJoint::Fixed { .. }) {
            return Err(ArlError::FixedBase);
        }
        if self.held.is_some() {
            return Err(ArlError::WrongConfiguration(self.configuration()));
        }
        let at = object.cups[cup];
        let elbow = self.links[arm][1];
        let tip_local = self.model.point(self.tips[arm]).map(|p| p.local);
        let body = self.model.add_body(Body {
            parent: elbow,
            joint: tip_local.unwrap_or_else(Vector2::zeros),
            joint_offset: 0.0,
            inertial: Inertial {
                com: object.inertial.com - at,
                ..object.inertial
            },
        })?;
        let added = (|| {
            let reference = self.model.add_point("object", body, -at)?;
            let c0 = self.model.add_point("cup0", body, object.cups[0] - at)?;
            let c1 = self.model.add_point("cup1", body, object.cups[1] - at)?;
            Ok::<_, ModelError>((reference, [c0, c1]))
        })();
        match added {
            Ok((reference, cups)) => {
                self.held = Some(Held {
                    body,
                    arm,
                    cup,
                    reference,
                    cups,
                    closed: false,
                });
                Ok(())
            }
            Err(e) => {
                // Leave the model as it was.
                let _ = self.model.remove_last_body();
                Err(e.into())
            }
        }
    }

    /// The other arm grasps the object's other cup: the chain closes (cut at this grasp).
    pub fn close_chain(&mut self) -> Result<(), ArlError> {
        match &mut self.held {
            Some(h) if !h.closed => {
                h.closed = true;
                Ok(())
            }
            _ => Err(ArlError::WrongConfiguration(self.configuration())),
        }
    }

    /// The second arm lets go: back to one arm holding.
    pub fn open_chain(&mut self) -> Result<(), ArlError> {
        match &mut self.held {
            Some(h) if h.closed => {
                h.closed = false;
                Ok(())
            }
            _ => Err(ArlError::WrongConfiguration(self.configuration())),
        }
    }

    /// The object is let go: the model loses its last body and coordinate.
    pub fn release(&mut self) -> Result<(), ArlError> {
        match self.held {
            Some(h) if !h.closed => {
                self.model.remove_last_body()?;
                self.held = None;
                Ok(())
            }
            _ => Err(ArlError::WrongConfiguration(self.configuration())),
        }
    }

    /// The object's body, reference point and cups while one is held.
    pub fn held_object(&self) -> Option<(BodyId, PointId, [PointId; 2])> {
        self.held.map(|h| (h.body, h.reference, h.cups))
    }

    /// The arm and cup of the first grasp (the one in the tree).
    pub fn first_grasp(&self) -> Option<(usize, usize)> {
        self.held.map(|h| (h.arm, h.cup))
    }

    /// The rows of J^S for the current configuration, in order; their targets are, row by row:
    /// tip or object accelerations (m/s², rad/s²), L̇ (N), Ḣ (N·m), closure (0).
    pub fn objectives(&self) -> Objectives {
        use Objective::*;
        match (self.configuration(), self.held) {
            (Configuration::FixedBase, _) => Objectives::from(&[
                PointAcceleration(self.tips[0]),
                PointAcceleration(self.tips[1]),
            ]),
            (Configuration::FreeFlying, _) => Objectives::from(&[
                PointAcceleration(self.tips[0]),
                PointAcceleration(self.tips[1]),
                LinearMomentumRate,
                AngularMomentumRate,
            ]),
            (Configuration::OneArmHolding { arm }, Some(h)) => Objectives::from(&[
                PointAcceleration(h.reference),
                BodyAngularAcceleration(h.body),
                PointAcceleration(self.tips[other(arm)]),
                LinearMomentumRate,
                AngularMomentumRate,
            ]),
            (Configuration::TwoArmHolding { first }, Some(h)) => Objectives::from(&[
                PointAcceleration(h.reference),
                BodyAngularAcceleration(h.body),
                LinearMomentumRate,
                AngularMomentumRate,
                PinClosure(self.tips[other(first)], h.cups[other(h.cup)]),
            ]),
            // `configuration()` reports holding only when `held` is set.
            _ => Objectives::from(&[]),
        }
    }

    /// Where the closed chain is cut, in the two-arm configuration.
    pub fn chain_cut(&self) -> Option<ChainCut> {
        let h = self.held.filter(|h| h.closed)?;
        Some(ChainCut {
            object_cup: h.cups[other(h.cup)],
            tip: self.tips[other(h.arm)],
            passive_body: h.body,
        })
    }
}

/// The other of two arms or cups: 1 − i for i in {0, 1}, in a form the optimiser sees is an index
/// of a pair.
#[inline]
const fn other(i: usize) -> usize {
    if i == 0 { 1 } else { 0 }
}
