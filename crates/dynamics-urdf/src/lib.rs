//! Spatial models for [`dynamics::spatial`] from URDF robot descriptions, on the host.
//!
//! A URDF's links become bodies (the root link the base, fixed or free-floating on request),
//! its revolute, continuous, prismatic and fixed joints the tree's joints; the inertial element
//! of each link gives its mass, centre of mass and central inertia (rotated into the link frame).
//! Parsing is [`urdf_rs`]'s. Several descriptions can be grafted onto one model ([`graft`]): two
//! arms on a free-flying base.

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use dynamics::spatial::{
    BodyId, Joint, SpatialBase, SpatialBody, SpatialInertial, SpatialModel, SpatialModelError,
};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

pub use urdf_rs;

/// How the URDF's root link moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RootJoint {
    /// Held at this pose (root link frame to world).
    Fixed(Isometry3<f64>),
    /// A 6-DoF free-floating base added (the URDF's root link is the base body).
    Free,
}

/// Why a description could not become a model: the source (file), the element and the reason.
#[derive(Debug)]
pub struct UrdfError {
    /// The file or source name.
    pub source: String,
    /// What went wrong.
    pub kind: UrdfErrorKind,
}

/// The reason of a [`UrdfError`].
#[derive(Debug)]
pub enum UrdfErrorKind {
    /// Not readable or not a URDF document.
    Parse(String),
    /// No link is the root (every link is some joint's child), or more than one is.
    Root(String),
    /// A link is the child of two joints (a closed loop URDF cannot describe), or a joint names
    /// a link the description does not have.
    Structure(String),
    /// A joint type the tree does not model (floating, planar, spherical).
    UnsupportedJoint {
        /// The joint's name.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// The model rejected a link's values.
    Link {
        /// The link's name.
        link: String,
        /// Which field, as URDF names it.
        field: &'static str,
        /// The model's reason.
        error: SpatialModelError,
    },
}

impl fmt::Display for UrdfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.source)?;
        match &self.kind {
            UrdfErrorKind::Parse(e) => write!(f, "not a readable URDF document: {e}"),
            UrdfErrorKind::Root(e) | UrdfErrorKind::Structure(e) => f.write_str(e),
            UrdfErrorKind::UnsupportedJoint { joint, kind } => write!(
                f,
                "joint '{joint}' has type {kind}, which the tree does not model (revolute, \
                 continuous, prismatic and fixed are)"
            ),
            UrdfErrorKind::Link { link, field, error } => {
                write!(f, "link '{link}', <{field}>: {error}")
            }
        }
    }
}

impl std::error::Error for UrdfError {}

/// A model built from a description, with its names.
#[derive(Clone, Debug)]
pub struct UrdfModel<const N: usize> {
    /// The spatial tree.
    pub model: SpatialModel<N>,
    /// Link name of each body, by body index.
    pub links: Vec<String>,
    /// Each moving joint's name and its speed index.
    pub joints: Vec<(String, usize)>,
}

impl<const N: usize> UrdfModel<N> {
    /// The body of link `name`.
    pub fn body(&self, name: &str) -> Option<BodyId> {
        self.links.iter().position(|l| l == name)
    }

    /// The speed index of joint `name`.
    pub fn speed(&self, name: &str) -> Option<usize> {
        self.joints.iter().find(|(j, _)| j == name).map(|(_, s)| *s)
    }
}

/// URDF pose (xyz, roll-pitch-yaw about fixed x, y, z: R = R_z(y) R_y(p) R_x(r)) as an isometry.
fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

/// A link's inertial element in the link frame: centre of mass at the inertial origin, the
/// tensor given in the inertial frame rotated into the link's, R I Rᵀ.
fn inertial(link: &urdf_rs::Link) -> SpatialInertial {
    let i = &link.inertial;
    let t = &i.inertia;
    let local = Matrix3::new(
        t.ixx, t.ixy, t.ixz, //
        t.ixy, t.iyy, t.iyz, //
        t.ixz, t.iyz, t.izz,
    );
    let frame = pose(&i.origin);
    let r = frame.rotation.to_rotation_matrix().into_inner();
    SpatialInertial {
        mass: i.mass.value,
        com: frame.translation.vector,
        inertia: r * local * r.transpose(),
    }
}

fn err(source: &str, kind: UrdfErrorKind) -> UrdfError {
    UrdfError {
        source: source.to_string(),
        kind,
    }
}

fn link_error(source: &str, link: &str, e: SpatialModelError) -> UrdfError {
    let field = match e {
        SpatialModelError::BadMass { .. } => "inertial/mass",
        SpatialModelError::BadInertia { .. } => "inertial/inertia",
        SpatialModelError::BadGeometry { .. } => "joint origin, axis or inertial origin",
        _ => "link",
    };
    err(
        source,
        UrdfErrorKind::Link {
            link: link.to_string(),
            field,
            error: e,
        },
    )
}

/// Parses the URDF text `text`; `source` names it in errors.
pub fn parse(text: &str, source: &str) -> Result<urdf_rs::Robot, UrdfError> {
    urdf_rs::read_from_string(text).map_err(|e| err(source, UrdfErrorKind::Parse(e.to_string())))
}

/// Reads and parses the URDF file at `path`.
pub fn read(path: &Path) -> Result<urdf_rs::Robot, UrdfError> {
    let source = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| err(&source, UrdfErrorKind::Parse(e.to_string())))?;
    parse(&text, &source)
}

/// The model of the URDF file at `path` with its root link moving as `root`.
pub fn load<const N: usize>(path: &Path, root: RootJoint) -> Result<UrdfModel<N>, UrdfError> {
    let robot = read(path)?;
    build(&robot, &path.display().to_string(), root)
}

/// The model of a parsed description; `source` names it in errors.
pub fn build<const N: usize>(
    robot: &urdf_rs::Robot,
    source: &str,
    root: RootJoint,
) -> Result<UrdfModel<N>, UrdfError> {
    let plan = Plan::new(robot, source)?;
    let base = match root {
        RootJoint::Fixed(p) => SpatialBase::Fixed(p),
        RootJoint::Free => SpatialBase::Free,
    };
    let root_link = plan.links[plan.root];
    let model = SpatialModel::<N>::new(base, inertial(root_link))
        .map_err(|e| link_error(source, &root_link.name, e))?;
    let mut out = UrdfModel {
        model,
        links: vec![root_link.name.clone()],
        joints: Vec::new(),
    };
    plan.add_children(source, "", &mut out, 0)?;
    Ok(out)
}

/// Grafts the description `robot` onto body `parent` of `target`: its root link becomes a body
/// welded to `parent` at `mount`, its links and joints follow with their names prefixed by
/// `prefix`. Returns the root link's body.
pub fn graft<const N: usize>(
    target: &mut UrdfModel<N>,
    parent: BodyId,
    mount: Isometry3<f64>,
    robot: &urdf_rs::Robot,
    source: &str,
    prefix: &str,
) -> Result<BodyId, UrdfError> {
    let plan = Plan::new(robot, source)?;
    let root_link = plan.links[plan.root];
    let id = target
        .model
        .add_body(SpatialBody {
            parent,
            joint: Joint::fixed(mount),
            inertial: inertial(root_link),
        })
        .map_err(|e| link_error(source, &root_link.name, e))?;
    target.links.push(format!("{prefix}{}", root_link.name));
    plan.add_children(source, prefix, target, id)?;
    Ok(id)
}

/// The description's tree: root and children of each link.
struct Plan<'a> {
    links: Vec<&'a urdf_rs::Link>,
    root: usize,
    /// Joints whose parent is link k.
    children: Vec<Vec<&'a urdf_rs::Joint>>,
    index: HashMap<&'a str, usize>,
}

impl<'a> Plan<'a> {
    fn new(robot: &'a urdf_rs::Robot, source: &str) -> Result<Self, UrdfError> {
        let links: Vec<&urdf_rs::Link> = robot.links.iter().collect();
        let index: HashMap<&str, usize> = links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.as_str(), i))
            .collect();
        let mut children = vec![Vec::new(); links.len()];
        let mut has_parent = vec![false; links.len()];
        for j in &robot.joints {
            let find = |name: &str| {
                index.get(name).copied().ok_or_else(|| {
                    err(
                        source,
                        UrdfErrorKind::Structure(format!(
                            "joint '{}' names link '{name}', which the description does not have",
                            j.name
                        )),
                    )
                })
            };
            let (p, c) = (find(&j.parent.link)?, find(&j.child.link)?);
            if has_parent[c] {
                return Err(err(
                    source,
                    UrdfErrorKind::Structure(format!(
                        "link '{}' is the child of two joints (a closed loop); cut it and close \
                         it with a closure objective",
                        j.child.link
                    )),
                ));
            }
            has_parent[c] = true;
            children[p].push(j);
        }
        let roots: Vec<usize> = (0..links.len()).filter(|&i| !has_parent[i]).collect();
        let [root] = roots[..] else {
            let names: Vec<&str> = roots.iter().map(|&i| links[i].name.as_str()).collect();
            return Err(err(
                source,
                UrdfErrorKind::Root(format!(
                    "a URDF tree has one root link, this one has {} ({})",
                    roots.len(),
                    names.join(", ")
                )),
            ));
        };
        Ok(Self {
            links,
            root,
            children,
            index,
        })
    }

    /// Adds the subtree below link `self.root`, depth first, parents before children, under
    /// body `at`.
    fn add_children<const N: usize>(
        &self,
        source: &str,
        prefix: &str,
        out: &mut UrdfModel<N>,
        at: BodyId,
    ) -> Result<(), UrdfError> {
        // (link index, its body)
        let mut stack = vec![(self.root, at)];
        while let Some((link, body)) = stack.pop() {
            for j in self.children[link].iter().rev() {
                let child = self.index[j.child.link.as_str()];
                let origin = pose(&j.origin);
                let axis = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
                use urdf_rs::JointType as T;
                let joint = match j.joint_type {
                    T::Revolute | T::Continuous => Joint::revolute(origin, axis),
                    T::Prismatic => Joint::prismatic(origin, axis),
                    T::Fixed => Joint::fixed(origin),
                    ref other => {
                        return Err(err(
                            source,
                            UrdfErrorKind::UnsupportedJoint {
                                joint: j.name.clone(),
                                kind: format!("{other:?}").to_lowercase(),
                            },
                        ));
                    }
                };
                let l = self.links[child];
                let id = out
                    .model
                    .add_body(SpatialBody {
                        parent: body,
                        joint,
                        inertial: inertial(l),
                    })
                    .map_err(|e| link_error(source, &l.name, e))?;
                out.links.push(format!("{prefix}{}", l.name));
                if let Some(s) = out.model.joint_dof(id) {
                    out.joints.push((format!("{prefix}{}", j.name), s));
                }
                stack.push((child, id));
            }
        }
        Ok(())
    }
}
