//! The robot model: a tree of links joined by joints, with limits and collision geometry.
//!
//! A [`RobotModel`] is immutable once loaded. Joint values are passed as a slice in
//! *DoF order*: every movable (revolute, continuous, prismatic) joint that does not
//! `<mimic>` another, in URDF file order. Mimic joints are computed from their master.

use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};

use crate::error::{Result, RobotError};
use crate::mesh::TriangleMesh;

/// Index of a link in [`RobotModel::links`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LinkId(pub usize);

/// Index of a joint in [`RobotModel::joints`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct JointId(pub usize);

/// The joint types sera supports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rigid connection.
    Fixed,
    /// Rotation about `axis` within position limits (radians).
    Revolute,
    /// Rotation about `axis` without position limits.
    Continuous,
    /// Translation along `axis` within position limits (metres).
    Prismatic,
}

impl JointKind {
    /// `true` for every kind but [`JointKind::Fixed`].
    pub fn is_movable(self) -> bool {
        !matches!(self, JointKind::Fixed)
    }
}

/// Position, velocity and effort limits of a joint. Continuous joints have infinite
/// position limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (rad or m).
    pub lower: f64,
    /// Upper position limit (rad or m).
    pub upper: f64,
    /// Velocity limit (rad/s or m/s).
    pub velocity: f64,
    /// Effort limit (N·m or N), as written in the URDF.
    pub effort: f64,
}

impl JointLimits {
    /// The position range to sample from: the limits, or [-π, π] where a limit is infinite.
    pub fn sampling_range(&self) -> (f64, f64) {
        let pi = std::f64::consts::PI;
        (
            if self.lower.is_finite() {
                self.lower
            } else {
                -pi
            },
            if self.upper.is_finite() {
                self.upper
            } else {
                pi
            },
        )
    }
}

/// `value = multiplier * master + offset`, as URDF `<mimic>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mimic {
    /// The joint this one follows (never itself a mimic joint after loading).
    pub master: JointId,
    /// Factor applied to the master's value.
    pub multiplier: f64,
    /// Offset added after scaling.
    pub offset: f64,
}

/// One joint of the tree.
#[derive(Debug, Clone)]
pub struct Joint {
    /// Name from the URDF.
    pub name: String,
    /// Joint type.
    pub kind: JointKind,
    /// Parent link.
    pub parent: LinkId,
    /// Child link.
    pub child: LinkId,
    /// `<origin>`: the joint frame (= child link frame at q = 0) in the parent link frame.
    pub parent_from_joint: Isometry3<f64>,
    /// Unit axis in the joint frame (x for fixed joints).
    pub axis: Unit<Vector3<f64>>,
    /// Limits (infinite position limits for continuous joints; zeros for fixed).
    pub limits: JointLimits,
    /// Set when this joint mimics another.
    pub mimic: Option<Mimic>,
    /// Index into the DoF vector, for movable joints that are not mimic joints.
    pub dof_index: Option<usize>,
}

/// A collision or shape primitive, in the frame given by [`Collision::link_from_geometry`].
#[derive(Debug, Clone)]
pub enum Geometry {
    /// Box centred on its frame.
    Box {
        /// Half the side lengths along x, y, z (metres).
        half_extents: Vector3<f64>,
    },
    /// Sphere centred on its frame.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// Cylinder along z, centred on its frame.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Full length along z (m).
        length: f64,
    },
    /// Capsule along z (a cylinder of `length` with hemispherical caps), centred.
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length of the cylindrical part along z (m).
        length: f64,
    },
    /// Triangle mesh, scaled to metres.
    Mesh {
        /// The resolved file the mesh was read from.
        path: PathBuf,
        /// The triangles (shared: two arms of one model share one copy).
        mesh: Arc<TriangleMesh>,
    },
}

/// One `<collision>` element of a link.
#[derive(Debug, Clone)]
pub struct Collision {
    /// The optional `name` attribute.
    pub name: Option<String>,
    /// `<origin>` of the collision element: geometry frame in the link frame.
    pub link_from_geometry: Isometry3<f64>,
    /// The shape.
    pub geometry: Geometry,
}

/// One link of the tree.
#[derive(Debug, Clone)]
pub struct Link {
    /// Name from the URDF.
    pub name: String,
    /// The joint whose child this link is (`None` for the root).
    pub parent_joint: Option<JointId>,
    /// Collision geometry (possibly empty).
    pub collisions: Vec<Collision>,
}

/// A loaded robot: links, joints, DoF order and a precomputed FK plan.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// `<robot name>`.
    pub name: String,
    /// Where it came from (`builtin:NAME` or the URDF path).
    pub source: String,
    /// Links in URDF file order.
    pub links: Vec<Link>,
    /// Joints in URDF file order.
    pub joints: Vec<Joint>,
    /// The root link (the only link that is no joint's child).
    pub root: LinkId,
    /// The DoF joints, in DoF order.
    pub dof_joints: Vec<JointId>,
    /// Joints in an order where every joint comes after the joint of its parent link,
    /// flattened for [`RobotModel::fk_into`].
    pub(crate) fk_plan: Vec<FkStep>,
}

impl RobotModel {
    /// Number of independent joint values.
    pub fn dof(&self) -> usize {
        self.dof_joints.len()
    }

    /// Names of the DoF joints, in DoF order.
    pub fn dof_names(&self) -> Vec<&str> {
        self.dof_joints
            .iter()
            .map(|j| self.joints[j.0].name.as_str())
            .collect()
    }

    /// Lower and upper position limits of the DoF joints.
    pub fn dof_limits(&self) -> Vec<(f64, f64)> {
        self.dof_joints
            .iter()
            .map(|j| (self.joints[j.0].limits.lower, self.joints[j.0].limits.upper))
            .collect()
    }

    /// A configuration drawn uniformly within the position limits (DoF order); a joint
    /// without limits (continuous) is drawn from [-π, π].
    pub fn random_configuration(&self, rng: &mut impl rand::Rng) -> Vec<f64> {
        self.dof_joints
            .iter()
            .map(|j| {
                let (lo, hi) = self.joints[j.0].limits.sampling_range();
                rng.random_range(lo..=hi)
            })
            .collect()
    }

    /// Looks a link up by name.
    ///
    /// # Errors
    /// [`RobotError::UnknownLink`] when there is no such link.
    pub fn link_id(&self, name: &str) -> Result<LinkId> {
        self.links
            .iter()
            .position(|l| l.name == name)
            .map(LinkId)
            .ok_or_else(|| RobotError::UnknownLink {
                robot: self.name.clone(),
                link: name.to_owned(),
            })
    }

    /// The chain of joints from the root to `link` (root side first).
    pub fn chain_to(&self, link: LinkId) -> Vec<JointId> {
        let mut chain = Vec::new();
        let mut cur = link;
        while let Some(j) = self.links[cur.0].parent_joint {
            chain.push(j);
            cur = self.joints[j.0].parent;
        }
        chain.reverse();
        chain
    }

    /// The links rigidly attached to the root (the root and every link reached from it
    /// through fixed joints only): the robot's base, which may rest on a table.
    pub fn base_links(&self) -> Vec<LinkId> {
        (0..self.links.len())
            .map(LinkId)
            .filter(|&l| {
                self.chain_to(l)
                    .iter()
                    .all(|j| self.joints[j.0].kind == JointKind::Fixed)
            })
            .collect()
    }

    /// `true` when two links are joined directly by one joint.
    pub fn adjacent(&self, a: LinkId, b: LinkId) -> bool {
        self.joints
            .iter()
            .any(|j| (j.parent == a && j.child == b) || (j.parent == b && j.child == a))
    }

    /// For every link `l` and DoF `d`, an upper bound `R[l][d]` on how far (metres) any
    /// point within `reach_of_link[l]` of link `l`'s origin moves per unit change of DoF
    /// `d` (radian or metre), over *all* configurations within the limits.
    ///
    /// Why it holds: a point moving because revolute joint `j` turns by `δ` travels at most
    /// `|δ|` times its distance from `j`'s axis, which is at most the distance from `j`'s
    /// origin, which is at most the sum of the joint-origin offsets between `j` and the
    /// link (plus prismatic travel) plus the point's distance from the link origin
    /// (triangle inequality; rotations keep lengths). A prismatic joint moves every
    /// point by exactly `|δ|`. Mimic joints add `|multiplier|` times their own lever.
    /// Summing over joints bounds the path length of the point along any straight
    /// joint-space segment, which is what swept collision checks need.
    pub fn displacement_bounds(&self, reach_of_link: &[f64]) -> Vec<Vec<f64>> {
        let mut out = vec![vec![0.0; self.dof()]; self.links.len()];
        for (l, row) in out.iter_mut().enumerate() {
            let chain = self.chain_to(LinkId(l));
            for (k, &jid) in chain.iter().enumerate() {
                let joint = &self.joints[jid.0];
                let (dof, mult) = match (joint.dof_index, joint.mimic) {
                    (Some(d), _) => (d, 1.0),
                    (None, Some(m)) => match self.joints[m.master.0].dof_index {
                        Some(d) => (d, m.multiplier.abs()),
                        None => continue,
                    },
                    _ => continue,
                };
                let lever = match joint.kind {
                    JointKind::Prismatic => 1.0,
                    JointKind::Fixed => continue,
                    _ => {
                        let mut len = reach_of_link.get(l).copied().unwrap_or(0.0);
                        for &later in &chain[k + 1..] {
                            let lj = &self.joints[later.0];
                            len += lj.parent_from_joint.translation.vector.norm();
                            if lj.kind == JointKind::Prismatic {
                                len += lj.limits.lower.abs().max(lj.limits.upper.abs());
                            }
                        }
                        len
                    }
                };
                row[dof] += mult * lever;
            }
        }
        out
    }

    /// A link with no children that is the farthest (in joints) from the root: the
    /// default IK tip and end effector.
    pub fn default_tip(&self) -> LinkId {
        (0..self.links.len())
            .map(LinkId)
            .max_by_key(|&l| (self.chain_to(l).len(), std::cmp::Reverse(l.0)))
            .unwrap_or(self.root)
    }

    /// Checks a DoF vector: its length, that every value is finite and within limits.
    ///
    /// # Errors
    /// [`RobotError::JointCount`], [`RobotError::NonFinite`] or [`RobotError::OutOfLimits`],
    /// naming the joint, the value and the limit.
    pub fn check_joints(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.dof() {
            return Err(RobotError::JointCount {
                robot: self.name.clone(),
                expected: self.dof(),
                got: q.len(),
                names: self.dof_names().join(", "),
            });
        }
        for (&v, j) in q.iter().zip(&self.dof_joints) {
            let joint = &self.joints[j.0];
            if !v.is_finite() {
                return Err(RobotError::NonFinite {
                    joint: joint.name.clone(),
                    value: v,
                });
            }
            if v < joint.limits.lower || v > joint.limits.upper {
                return Err(RobotError::OutOfLimits {
                    joint: joint.name.clone(),
                    value: v,
                    lower: joint.limits.lower,
                    upper: joint.limits.upper,
                });
            }
        }
        Ok(())
    }

    /// Accepts either a DoF vector or a vector over *all* movable joints in URDF order
    /// (mimic joints included, as `fk_reference.json` lists them) and returns the DoF vector.
    /// Mimic entries of a full vector are ignored: they follow their master.
    ///
    /// # Errors
    /// [`RobotError::JointCount`] when the length matches neither.
    pub fn dof_from_any(&self, q: &[f64]) -> Result<Vec<f64>> {
        let movable: Vec<&Joint> = self.joints.iter().filter(|j| j.kind.is_movable()).collect();
        if q.len() == self.dof() {
            return Ok(q.to_vec());
        }
        if q.len() == movable.len() {
            return Ok(movable
                .iter()
                .zip(q)
                .filter(|(j, _)| j.mimic.is_none())
                .map(|(_, &v)| v)
                .collect());
        }
        Err(RobotError::JointCount {
            robot: self.name.clone(),
            expected: self.dof(),
            got: q.len(),
            names: self.dof_names().join(", "),
        })
    }

    /// The value of a joint given the DoF vector (mimic joints resolved, fixed joints 0).
    #[inline]
    pub fn joint_value(&self, joint: &Joint, q: &[f64]) -> f64 {
        match (joint.dof_index, joint.mimic) {
            (Some(i), _) => q[i],
            (None, Some(m)) => {
                let master = &self.joints[m.master.0];
                master.dof_index.map_or(0.0, |i| q[i]) * m.multiplier + m.offset
            }
            _ => 0.0,
        }
    }
}

// The FK plan: the joints flattened in evaluation order (built by `crate::fk::plan` when
// the model is loaded, evaluated by `crate::fk`).

/// Where a joint's value comes from in the DoF vector.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Source {
    /// `q[i]`.
    Dof(usize),
    /// `multiplier * q[i] + offset`.
    Mimic(usize, f64, f64),
}

impl Source {
    #[inline]
    pub(crate) fn value(self, q: &[f64]) -> f64 {
        match self {
            Source::Dof(i) => q[i],
            Source::Mimic(i, m, o) => m * q[i] + o,
        }
    }
}

/// The motion a joint adds after its origin.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Motion {
    Fixed,
    Rotate { axis: Vector3<f64>, source: Source },
    Slide { axis: Vector3<f64>, source: Source },
}

/// One joint of the FK plan, flattened for the hot loop (link indices, origin split into
/// translation and an optional rotation, the value source resolved).
#[derive(Debug, Clone)]
pub(crate) struct FkStep {
    pub(crate) parent: usize,
    pub(crate) child: usize,
    pub(crate) origin_translation: Vector3<f64>,
    pub(crate) origin_rotation: Option<UnitQuaternion<f64>>,
    pub(crate) motion: Motion,
}
