//! The spatial tree of rigid bodies (paper §5, the general 3D case): a base, free-floating or
//! fixed, and bodies on revolute, prismatic or fixed joints about any axis; named frames.

use nalgebra::{Isometry3, Matrix3, SymmetricEigen, Vector3};

/// Most named frames a model holds (tips, grasp frames, thruster mounts, sensors).
pub const MAX_FRAMES: usize = 48;

/// Length of a frame's name, in bytes.
pub const FRAME_NAME_LEN: usize = 24;

/// Index of a body in a [`SpatialModel`]; body 0 is the base.
pub type BodyId = usize;

/// Index of a named frame in a [`SpatialModel`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FrameId(pub usize);

/// How the base moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SpatialBase {
    /// Free-floating, 6 DoF. Pose: position of the base frame's origin (m, world) and a unit
    /// quaternion from the base frame to the world. Speeds u₀..u₂: the origin's velocity (m/s,
    /// world); u₃..u₅: the base's angular velocity ω⁰ (rad/s, world).
    Free,
    /// Held at a fixed pose (base frame to world). No base speeds.
    Fixed(Isometry3<f64>),
}

/// The joint connecting a body to its parent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation by qⁱ (rad) about the axis.
    Revolute,
    /// Translation by qⁱ (m) along the axis.
    Prismatic,
    /// No motion: the body is welded to its parent (no speed).
    Fixed,
}

/// A joint: the child frame sits at `origin` in the parent frame at q = 0 and moves about or
/// along `axis`, given in the child (joint) frame, as URDF has it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    /// Kind of motion.
    pub kind: JointKind,
    /// Child frame in the parent frame at zero joint coordinate.
    pub origin: Isometry3<f64>,
    /// Unit axis λⁱ in the child frame (normalised on insertion; ignored for a fixed joint).
    pub axis: Vector3<f64>,
}

impl Joint {
    /// A revolute joint at `origin` about `axis`.
    pub fn revolute(origin: Isometry3<f64>, axis: Vector3<f64>) -> Self {
        Self {
            kind: JointKind::Revolute,
            origin,
            axis,
        }
    }

    /// A prismatic joint at `origin` along `axis`.
    pub fn prismatic(origin: Isometry3<f64>, axis: Vector3<f64>) -> Self {
        Self {
            kind: JointKind::Prismatic,
            origin,
            axis,
        }
    }

    /// A fixed joint at `origin`.
    pub fn fixed(origin: Isometry3<f64>) -> Self {
        Self {
            kind: JointKind::Fixed,
            origin,
            axis: Vector3::z(),
        }
    }
}

/// Mass properties of one body, in its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialInertial {
    /// Mass mⁱ (kg); zero is allowed for a massless link of a passive joint chain.
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: Vector3<f64>,
    /// Central inertia tensor Iⁱ/ⁱ* in the body frame (kg·m²), symmetric positive semidefinite
    /// with principal moments meeting the triangle inequality.
    pub inertia: Matrix3<f64>,
}

impl SpatialInertial {
    /// A body of mass `mass` (kg) centred at `com` (m) with principal moments `diag` (kg·m²)
    /// along the body axes.
    pub fn new(mass: f64, com: Vector3<f64>, diag: Vector3<f64>) -> Self {
        Self {
            mass,
            com,
            inertia: Matrix3::from_diagonal(&diag),
        }
    }
}

/// One rigid body of the tree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialBody {
    /// Parent body; ignored for the base. Must be smaller than this body's index.
    pub parent: BodyId,
    /// The joint to the parent.
    pub joint: Joint,
    /// Mass properties.
    pub inertial: SpatialInertial,
}

impl Default for SpatialBody {
    fn default() -> Self {
        Self {
            parent: 0,
            joint: Joint::fixed(Isometry3::identity()),
            inertial: SpatialInertial::new(1.0, Vector3::zeros(), Vector3::new(1.0, 1.0, 1.0)),
        }
    }
}

/// A frame fixed in a body, with a short name. Its origin is the point the point objectives use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// The body it is fixed in.
    pub body: BodyId,
    /// Its pose in the body frame.
    pub local: Isometry3<f64>,
    name: [u8; FRAME_NAME_LEN],
    name_len: u8,
}

impl Frame {
    /// The frame's name.
    pub fn name(&self) -> &str {
        let n = usize::from(self.name_len).min(FRAME_NAME_LEN);
        self.name
            .get(..n)
            .and_then(|b| core::str::from_utf8(b).ok())
            .unwrap_or("")
    }
}

impl Default for Frame {
    fn default() -> Self {
        Self {
            body: 0,
            local: Isometry3::identity(),
            name: [0; FRAME_NAME_LEN],
            name_len: 0,
        }
    }
}

/// Why a spatial model was rejected.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SpatialModelError {
    /// Mass not finite and non-negative (kg).
    BadMass {
        /// The body.
        body: BodyId,
        /// The value given.
        mass: f64,
    },
    /// Inertia tensor not finite, not symmetric, not positive semidefinite, or its principal
    /// moments break the triangle inequality (no rigid body has it).
    BadInertia {
        /// The body.
        body: BodyId,
    },
    /// A pose, axis, centre of mass or frame location is not finite, or an axis is zero.
    BadGeometry {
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
        /// Bodies or speeds asked for.
        requested: usize,
        /// What fits.
        capacity: usize,
    },
    /// More named frames than [`MAX_FRAMES`], or a name longer than [`FRAME_NAME_LEN`].
    TooManyFrames,
    /// A frame or body index that is not in the model.
    NoSuchBody {
        /// The index given.
        body: BodyId,
    },
}

impl core::fmt::Display for SpatialModelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::BadMass { body, mass } => write!(
                f,
                "body {body} has mass {mass} kg, which is not finite and non-negative"
            ),
            Self::BadInertia { body } => write!(
                f,
                "body {body} has an inertia tensor that is not finite, symmetric and physical \
                 (positive semidefinite, principal moments meeting the triangle inequality)"
            ),
            Self::BadGeometry { body } => write!(
                f,
                "a pose, axis or location of body {body} is not finite, or its axis is zero"
            ),
            Self::ParentAfterChild { body, parent } => write!(
                f,
                "body {body} names parent {parent}, which does not come before it"
            ),
            Self::CapacityExceeded {
                requested,
                capacity,
            } => write!(
                f,
                "{requested} bodies or speeds asked for, but the model holds {capacity}"
            ),
            Self::TooManyFrames => write!(
                f,
                "more than {MAX_FRAMES} named frames, or a name longer than {FRAME_NAME_LEN} bytes"
            ),
            Self::NoSuchBody { body } => write!(f, "the model has no body {body}"),
        }
    }
}

impl core::error::Error for SpatialModelError {}

fn finite_iso(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.coords.iter().all(|v| v.is_finite())
}

fn check_inertial(body: BodyId, i: &SpatialInertial) -> Result<(), SpatialModelError> {
    if !(i.mass.is_finite() && i.mass >= 0.0) {
        return Err(SpatialModelError::BadMass { body, mass: i.mass });
    }
    if !i.com.iter().all(|v| v.is_finite()) {
        return Err(SpatialModelError::BadGeometry { body });
    }
    let t = &i.inertia;
    let scale = t.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if !t.iter().all(|v| v.is_finite()) || (t - t.transpose()).amax() > 1e-9 * scale {
        return Err(SpatialModelError::BadInertia { body });
    }
    let e = SymmetricEigen::new(*t).eigenvalues;
    let tol = 1e-9 * scale;
    let (a, b, c) = (e.x, e.y, e.z);
    let physical = a >= -tol
        && b >= -tol
        && c >= -tol
        && a + b >= c - tol
        && b + c >= a - tol
        && a + c >= b - tol;
    if physical {
        Ok(())
    } else {
        Err(SpatialModelError::BadInertia { body })
    }
}

/// A spatial tree of at most `N` bodies with at most `N` generalized speeds.
///
/// Speeds u: for a free base the 6 base speeds first (see [`SpatialBase::Free`]), then one per
/// revolute or prismatic joint in body order; fixed joints have none. Joint coordinates q are
/// held in a vector of the same layout (entries of the base speeds unused), with u = q̇ on the
/// joints: the paper's footnote 1, the standard Jacobian.
#[derive(Clone, Debug)]
pub struct SpatialModel<const N: usize> {
    base: SpatialBase,
    bodies: [SpatialBody; N],
    /// Speed index of each body's joint; `None` for the base and for fixed joints.
    dof: [Option<usize>; N],
    n_bodies: usize,
    n_dofs: usize,
    frames: [Frame; MAX_FRAMES],
    n_frames: usize,
}

impl<const N: usize> SpatialModel<N> {
    /// A model holding only its base.
    pub fn new(base: SpatialBase, inertial: SpatialInertial) -> Result<Self, SpatialModelError> {
        let base_dofs = if matches!(base, SpatialBase::Free) {
            6
        } else {
            0
        };
        if N == 0 || base_dofs > N {
            return Err(SpatialModelError::CapacityExceeded {
                requested: base_dofs.max(1),
                capacity: N,
            });
        }
        if let SpatialBase::Fixed(p) = base
            && !finite_iso(&p)
        {
            return Err(SpatialModelError::BadGeometry { body: 0 });
        }
        check_inertial(0, &inertial)?;
        let mut bodies = [SpatialBody::default(); N];
        if let Some(b0) = bodies.first_mut() {
            b0.inertial = inertial;
        }
        Ok(Self {
            base,
            bodies,
            dof: [None; N],
            n_bodies: 1,
            n_dofs: base_dofs,
            frames: [Frame::default(); MAX_FRAMES],
            n_frames: 0,
        })
    }

    /// Appends a body on its joint to `body.parent`; returns its index.
    pub fn add_body(&mut self, mut body: SpatialBody) -> Result<BodyId, SpatialModelError> {
        let id = self.n_bodies;
        if body.parent >= id {
            return Err(SpatialModelError::ParentAfterChild {
                body: id,
                parent: body.parent,
            });
        }
        check_inertial(id, &body.inertial)?;
        let j = &mut body.joint;
        let norm = j.axis.norm();
        if !finite_iso(&j.origin)
            || !(norm.is_finite() && (norm > 1e-12 || j.kind == JointKind::Fixed))
        {
            return Err(SpatialModelError::BadGeometry { body: id });
        }
        if j.kind != JointKind::Fixed {
            j.axis /= norm;
        }
        let moving = j.kind != JointKind::Fixed;
        let dofs = self.n_dofs + usize::from(moving);
        let needed = (id + 1).max(dofs);
        if needed > N {
            return Err(SpatialModelError::CapacityExceeded {
                requested: needed,
                capacity: N,
            });
        }
        let (Some(slot), Some(dof)) = (self.bodies.get_mut(id), self.dof.get_mut(id)) else {
            return Err(SpatialModelError::CapacityExceeded {
                requested: id + 1,
                capacity: N,
            });
        };
        *slot = body;
        *dof = moving.then_some(self.n_dofs);
        self.n_dofs = dofs;
        self.n_bodies += 1;
        Ok(id)
    }

    /// Adds a named frame fixed in `body` at `local` (its pose in the body frame).
    pub fn add_frame(
        &mut self,
        name: &str,
        body: BodyId,
        local: Isometry3<f64>,
    ) -> Result<FrameId, SpatialModelError> {
        if body >= self.n_bodies {
            return Err(SpatialModelError::NoSuchBody { body });
        }
        if !finite_iso(&local) {
            return Err(SpatialModelError::BadGeometry { body });
        }
        let id = self.n_frames;
        let bytes = name.as_bytes();
        let Some(f) = self.frames.get_mut(id) else {
            return Err(SpatialModelError::TooManyFrames);
        };
        let Some(dst) = f.name.get_mut(..bytes.len()) else {
            return Err(SpatialModelError::TooManyFrames);
        };
        dst.copy_from_slice(bytes);
        f.name_len = bytes.len() as u8;
        f.body = body;
        f.local = local;
        self.n_frames += 1;
        Ok(FrameId(id))
    }

    /// The frame called `name`, if any.
    pub fn frame_by_name(&self, name: &str) -> Option<FrameId> {
        self.frames()
            .iter()
            .position(|p| p.name() == name)
            .map(FrameId)
    }

    /// The frame `id`, if it exists.
    pub fn frame(&self, id: FrameId) -> Option<&Frame> {
        self.frames().get(id.0)
    }

    /// The named frames.
    pub fn frames(&self) -> &[Frame] {
        self.frames.get(..self.n_frames).unwrap_or(&[])
    }

    /// The base joint.
    pub fn base(&self) -> SpatialBase {
        self.base
    }

    /// Number of base speeds: 6 for a free base, 0 for a fixed one.
    pub fn base_dofs(&self) -> usize {
        match self.base {
            SpatialBase::Free => 6,
            SpatialBase::Fixed(_) => 0,
        }
    }

    /// Number of generalized speeds n.
    pub fn dofs(&self) -> usize {
        self.n_dofs
    }

    /// Number of bodies, base included.
    pub fn n_bodies(&self) -> usize {
        self.n_bodies
    }

    /// The bodies, base first.
    pub fn bodies(&self) -> &[SpatialBody] {
        self.bodies.get(..self.n_bodies).unwrap_or(&[])
    }

    /// The speed index of body `i`'s joint; `None` for the base and fixed joints.
    pub fn joint_dof(&self, i: BodyId) -> Option<usize> {
        self.dof.get(i).copied().flatten()
    }

    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.bodies().iter().map(|b| b.inertial.mass).sum()
    }
}
