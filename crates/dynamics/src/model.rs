//! The planar tree of rigid bodies (paper §1.1, Fig. 2): a base and bodies on revolute joints.

use nalgebra::Vector2;

/// Most named points a model holds (tips, grasp points, thruster mounts).
pub const MAX_POINTS: usize = 32;

/// Length of a point's name, in bytes.
pub const POINT_NAME_LEN: usize = 16;

/// Index of a body in a [`Model`]; body 0 is the base.
pub type BodyId = usize;

/// Index of a named point in a [`Model`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PointId(pub usize);

/// How the base moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BaseJoint {
    /// Free in the plane: generalized coordinates x, y (m) and θ (rad) come first.
    Free,
    /// Held at a fixed pose: position (m) and heading (rad). No base coordinates.
    Fixed {
        /// x (m).
        x: f64,
        /// y (m).
        y: f64,
        /// Heading (rad).
        theta: f64,
    },
}

/// Mass properties of one body, in its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    /// Mass mⁱ (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m). For a joint body the frame's origin is its joint.
    pub com: Vector2<f64>,
    /// Central moment of inertia Iⁱ/ⁱ* about +z (kg·m²).
    pub inertia: f64,
}

/// One rigid body of the tree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// Parent body; ignored for the base. Must be smaller than this body's index.
    pub parent: BodyId,
    /// Joint location in the parent's frame (m); this body's frame origin sits there.
    pub joint: Vector2<f64>,
    /// Angle of this body's frame relative to the parent's at zero joint angle (rad).
    pub joint_offset: f64,
    /// Mass properties.
    pub inertial: Inertial,
}

impl Default for Body {
    fn default() -> Self {
        Self {
            parent: 0,
            joint: Vector2::zeros(),
            joint_offset: 0.0,
            inertial: Inertial {
                mass: 1.0,
                com: Vector2::zeros(),
                inertia: 1.0,
            },
        }
    }
}

/// A point fixed in a body, with a short name.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// The body it is fixed in.
    pub body: BodyId,
    /// Location in the body frame (m).
    pub local: Vector2<f64>,
    name: [u8; POINT_NAME_LEN],
    name_len: u8,
}

impl Point {
    /// The point's name.
    pub fn name(&self) -> &str {
        self.name
            .get(..usize::from(self.name_len))
            .and_then(|n| core::str::from_utf8(n).ok())
            .unwrap_or("")
    }
}

impl Default for Point {
    fn default() -> Self {
        Self {
            body: 0,
            local: Vector2::zeros(),
            name: [0; POINT_NAME_LEN],
            name_len: 0,
        }
    }
}

/// Why a model was rejected.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ModelError {
    /// Mass not finite and positive (kg).
    NonPositiveMass {
        /// The body.
        body: BodyId,
        /// The value given.
        mass: f64,
    },
    /// Central inertia not finite and positive (kg·m²).
    NonPositiveInertia {
        /// The body.
        body: BodyId,
        /// The value given.
        inertia: f64,
    },
    /// A geometric parameter (joint location, offset, centre of mass, point location) is not finite.
    NonFiniteGeometry {
        /// The body.
        body: BodyId,
    },
    /// A body names a parent that does not come before it.
    ParentAfterChild {
        /// The body.
        body: BodyId,
        /// Its parent.
        parent: BodyId,
    },
    /// More bodies or generalized speeds than the model's capacity `N`.
    CapacityExceeded {
        /// Bodies or coordinates asked for.
        requested: usize,
        /// What fits.
        capacity: usize,
    },
    /// More named points than [`MAX_POINTS`], or a name longer than [`POINT_NAME_LEN`].
    TooManyPoints,
    /// A point or body index that is not in the model.
    NoSuchBody {
        /// The index given.
        body: BodyId,
    },
    /// Only a leaf body that is the last one added can be removed.
    NotRemovableBody {
        /// The body.
        body: BodyId,
    },
}

impl core::fmt::Display for ModelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ModelError::NonPositiveMass { body, mass } => write!(
                f,
                "body {body} has mass {mass} kg, which is not finite and positive"
            ),
            ModelError::NonPositiveInertia { body, inertia } => write!(
                f,
                "body {body} has central inertia {inertia} kg·m², which is not finite and positive"
            ),
            ModelError::NonFiniteGeometry { body } => {
                write!(f, "a geometric parameter of body {body} is not finite")
            }
            ModelError::ParentAfterChild { body, parent } => write!(
                f,
                "body {body} names parent {parent}, which does not come before it"
            ),
            ModelError::CapacityExceeded {
                requested,
                capacity,
            } => write!(
                f,
                "{requested} bodies or coordinates asked for, but the model holds {capacity}"
            ),
            ModelError::TooManyPoints => write!(
                f,
                "more than {MAX_POINTS} named points, or a name longer than {POINT_NAME_LEN} bytes"
            ),
            ModelError::NoSuchBody { body } => write!(f, "the model has no body {body}"),
            ModelError::NotRemovableBody { body } => write!(
                f,
                "body {body} cannot be removed: only the last body added, a leaf, can"
            ),
        }
    }
}

impl core::error::Error for ModelError {}

/// A planar tree of at most `N` bodies with at most `N` generalized coordinates.
///
/// Coordinates q: for a free base x, y, θ first, then one joint angle qᵢ per body i ≥ 1, in body
/// order. Generalized speeds u = q̇ (the paper's footnote 1: the standard Jacobian).
#[derive(Clone, Debug)]
pub struct Model<const N: usize> {
    base: BaseJoint,
    bodies: [Body; N],
    n_bodies: usize,
    points: [Point; MAX_POINTS],
    n_points: usize,
}

fn check_inertial(body: BodyId, b: &Body) -> Result<(), ModelError> {
    let m = b.inertial.mass;
    if !(m.is_finite() && m > 0.0) {
        return Err(ModelError::NonPositiveMass { body, mass: m });
    }
    let i = b.inertial.inertia;
    if !(i.is_finite() && i > 0.0) {
        return Err(ModelError::NonPositiveInertia { body, inertia: i });
    }
    let finite = b.joint.iter().all(|v| v.is_finite())
        && b.inertial.com.iter().all(|v| v.is_finite())
        && b.joint_offset.is_finite();
    if !finite {
        return Err(ModelError::NonFiniteGeometry { body });
    }
    Ok(())
}

impl<const N: usize> Model<N> {
    /// A model holding only its base.
    pub fn new(base: BaseJoint, inertial: Inertial) -> Result<Self, ModelError> {
        let base_dofs = if matches!(base, BaseJoint::Free) {
            3
        } else {
            0
        };
        if N == 0 || base_dofs > N {
            return Err(ModelError::CapacityExceeded {
                requested: base_dofs.max(1),
                capacity: N,
            });
        }
        if let BaseJoint::Fixed { x, y, theta } = base
            && !(x.is_finite() && y.is_finite() && theta.is_finite())
        {
            return Err(ModelError::NonFiniteGeometry { body: 0 });
        }
        let b0 = Body {
            inertial,
            ..Body::default()
        };
        check_inertial(0, &b0)?;
        let mut bodies = [Body::default(); N];
        // N ≥ 1 was checked above.
        if let Some(first) = bodies.first_mut() {
            *first = b0;
        }
        Ok(Self {
            base,
            bodies,
            n_bodies: 1,
            points: [Point::default(); MAX_POINTS],
            n_points: 0,
        })
    }

    /// A model from a base and a list of bodies, each checked: the whole tree in one call.
    pub fn from_bodies(
        base: BaseJoint,
        base_inertial: Inertial,
        bodies: &[Body],
    ) -> Result<Self, ModelError> {
        let mut m = Self::new(base, base_inertial)?;
        for b in bodies {
            m.add_body(*b)?;
        }
        Ok(m)
    }

    /// Appends a body on a revolute joint of `body.parent`; returns its index.
    pub fn add_body(&mut self, body: Body) -> Result<BodyId, ModelError> {
        let id = self.n_bodies;
        if body.parent >= id {
            return Err(ModelError::ParentAfterChild {
                body: id,
                parent: body.parent,
            });
        }
        check_inertial(id, &body)?;
        let needed = (id + 1).max(self.base_dofs() + id);
        if needed > N {
            return Err(ModelError::CapacityExceeded {
                requested: needed,
                capacity: N,
            });
        }
        // id < needed ≤ N.
        let Some(slot) = self.bodies.get_mut(id) else {
            return Err(ModelError::CapacityExceeded {
                requested: needed,
                capacity: N,
            });
        };
        *slot = body;
        self.n_bodies += 1;
        Ok(id)
    }

    /// Removes the last body if it is a leaf, with the points fixed in it (an object let go).
    pub fn remove_last_body(&mut self) -> Result<(), ModelError> {
        let last = self.n_bodies - 1;
        if last == 0 {
            return Err(ModelError::NotRemovableBody { body: 0 });
        }
        // The last body is always a leaf: children come after their parents.
        let mut kept = 0;
        for i in 0..self.n_points.min(MAX_POINTS) {
            if let Some(&p) = self.points.get(i)
                && p.body != last
                && let Some(slot) = self.points.get_mut(kept)
            {
                *slot = p;
                kept += 1;
            }
        }
        self.n_points = kept;
        self.n_bodies -= 1;
        Ok(())
    }

    /// Adds a named point fixed in `body` at `local` (m, body frame).
    pub fn add_point(
        &mut self,
        name: &str,
        body: BodyId,
        local: Vector2<f64>,
    ) -> Result<PointId, ModelError> {
        if body >= self.n_bodies {
            return Err(ModelError::NoSuchBody { body });
        }
        if !local.iter().all(|v| v.is_finite()) {
            return Err(ModelError::NonFiniteGeometry { body });
        }
        if self.n_points >= MAX_POINTS || name.len() > POINT_NAME_LEN {
            return Err(ModelError::TooManyPoints);
        }
        let mut p = Point {
            body,
            local,
            ..Point::default()
        };
        if let Some(dst) = p.name.get_mut(..name.len()) {
            dst.copy_from_slice(name.as_bytes());
        }
        p.name_len = name.len() as u8;
        let Some(slot) = self.points.get_mut(self.n_points) else {
            return Err(ModelError::TooManyPoints);
        };
        *slot = p;
        self.n_points += 1;
        Ok(PointId(self.n_points - 1))
    }

    /// The point called `name`, if any.
    pub fn point_by_name(&self, name: &str) -> Option<PointId> {
        self.points()
            .iter()
            .position(|p| p.name() == name)
            .map(PointId)
    }

    /// The base joint.
    pub fn base(&self) -> BaseJoint {
        self.base
    }

    /// Number of base coordinates: 3 for a free base, 0 for a fixed one.
    pub fn base_dofs(&self) -> usize {
        match self.base {
            BaseJoint::Free => 3,
            BaseJoint::Fixed { .. } => 0,
        }
    }

    /// Number of generalized coordinates n (= number of generalized speeds).
    pub fn dofs(&self) -> usize {
        self.base_dofs() + self.n_bodies - 1
    }

    /// Number of bodies ν, base included.
    pub fn n_bodies(&self) -> usize {
        self.n_bodies
    }

    /// The bodies, base first.
    pub fn bodies(&self) -> &[Body] {
        // n_bodies ≤ N by construction; `get` so that no panic path is left.
        self.bodies.get(..self.n_bodies).unwrap_or(&[])
    }

    /// Body `i`.
    pub fn body(&self, i: BodyId) -> Option<&Body> {
        self.bodies().get(i)
    }

    /// The named points.
    pub fn points(&self) -> &[Point] {
        self.points.get(..self.n_points).unwrap_or(&[])
    }

    /// Point `p`.
    pub fn point(&self, p: PointId) -> Option<&Point> {
        self.points().get(p.0)
    }

    /// The coordinate index of body `i`'s joint angle (i ≥ 1).
    pub fn joint_dof(&self, i: BodyId) -> usize {
        self.base_dofs() + i - 1
    }

    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.bodies().iter().map(|b| b.inertial.mass).sum()
    }

    /// Replaces a body's mass properties (identified payloads, tuning).
    pub fn set_inertial(&mut self, i: BodyId, inertial: Inertial) -> Result<(), ModelError> {
        if i >= self.n_bodies {
            return Err(ModelError::NoSuchBody { body: i });
        }
        let Some(slot) = self.bodies.get_mut(i) else {
            return Err(ModelError::NoSuchBody { body: i });
        };
        let b = Body { inertial, ..*slot };
        check_inertial(i, &b)?;
        *slot = b;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link(parent: BodyId) -> Body {
        Body {
            parent,
            joint: Vector2::new(0.3, 0.0),
            joint_offset: 0.0,
            inertial: Inertial {
                mass: 1.0,
                com: Vector2::new(0.15, 0.0),
                inertia: 0.01,
            },
        }
    }

    const BASE: Inertial = Inertial {
        mass: 40.0,
        com: Vector2::new(0.0, 0.0),
        inertia: 1.2,
    };

    #[test]
    fn bad_parameters_give_their_error() {
        let mut bad = link(0);
        bad.inertial.mass = -1.0;
        assert_eq!(
            Model::<8>::from_bodies(BaseJoint::Free, BASE, &[bad]).unwrap_err(),
            ModelError::NonPositiveMass {
                body: 1,
                mass: -1.0
            }
        );
        let mut bad = link(0);
        bad.inertial.inertia = 0.0;
        assert!(matches!(
            Model::<8>::from_bodies(BaseJoint::Free, BASE, &[bad]),
            Err(ModelError::NonPositiveInertia { body: 1, .. })
        ));
        let mut bad = link(0);
        bad.inertial.mass = f64::NAN;
        assert!(matches!(
            Model::<8>::from_bodies(BaseJoint::Free, BASE, &[bad]),
            Err(ModelError::NonPositiveMass { body: 1, .. })
        ));
        assert_eq!(
            Model::<8>::from_bodies(BaseJoint::Free, BASE, &[link(0), link(2)]).unwrap_err(),
            ModelError::ParentAfterChild { body: 2, parent: 2 }
        );
        // Free base: 3 base coordinates + 6 joints = 9 > 8.
        let chain = [link(0), link(1), link(2), link(3), link(4), link(5)];
        assert_eq!(
            Model::<8>::from_bodies(BaseJoint::Free, BASE, &chain).unwrap_err(),
            ModelError::CapacityExceeded {
                requested: 9,
                capacity: 8
            }
        );
        let mut bad = link(0);
        bad.joint.x = f64::INFINITY;
        assert_eq!(
            Model::<8>::from_bodies(BaseJoint::Free, BASE, &[bad]).unwrap_err(),
            ModelError::NonFiniteGeometry { body: 1 }
        );
    }

    #[test]
    fn points_and_removal() {
        let mut m = Model::<8>::from_bodies(BaseJoint::Free, BASE, &[link(0), link(1)]).unwrap();
        assert_eq!(m.dofs(), 5);
        let tip = m.add_point("tip", 2, Vector2::new(0.3, 0.0)).unwrap();
        m.add_point("jet0", 0, Vector2::new(0.1, 0.1)).unwrap();
        assert_eq!(m.point_by_name("tip"), Some(tip));
        assert_eq!(m.point(tip).unwrap().name(), "tip");
        assert_eq!(
            m.add_point("x", 5, Vector2::zeros()),
            Err(ModelError::NoSuchBody { body: 5 })
        );
        m.remove_last_body().unwrap();
        assert_eq!(m.dofs(), 4);
        assert_eq!(m.points().len(), 1);
        assert_eq!(m.point_by_name("jet0"), Some(PointId(0)));
    }
}
