//! Collision bodies: one parry shape per URDF `<collision>` element, with a bounding sphere.
//!
//! Meshes become their convex hull by default (every parry query supports convex
//! polyhedra, and the distance is exact for the hull); [`MeshMode::TriMesh`] keeps the
//! triangles for intersection tests where concavity matters.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::shape::{Ball, Capsule, Cuboid, Cylinder, SharedShape};
use sera_robot::{Geometry, LinkId};

use crate::bound::{BoundCapsule, HullMap};
use crate::error::{Result, SceneError};
use std::sync::Arc;

/// How mesh collision geometry is represented.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeshMode {
    /// Convex hull of the vertices (default).
    #[default]
    ConvexHull,
    /// The triangle mesh itself.
    TriMesh,
    /// An oriented box containing every vertex (the smaller of the box along the vertices'
    /// principal axes and the box along the link frame's axes): the planar-faced model the
    /// SERA paper mounts sensors on, as sera's built-in Manipulator-H is of ROBOTIS' meshes.
    /// Conservative: the box contains the mesh.
    Obb,
}

/// Who a body belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Owner {
    /// Link `link` of arm `arm`.
    Arm {
        /// Arm index in the scene.
        arm: usize,
        /// Link of that arm's robot.
        link: LinkId,
    },
    /// Static box `index` of the scene.
    Static {
        /// Index into the scene's static boxes.
        index: usize,
    },
}

/// A collision body.
#[derive(Debug, Clone)]
pub struct Body {
    /// Owner (arm link or static box).
    pub owner: Owner,
    /// For arm bodies `link_from_shape`; for static bodies `world_from_shape`.
    pub frame_from_shape: Isometry3<f64>,
    /// The parry shape.
    pub shape: SharedShape,
    /// The cuboid, when the shape is one (fast SAT path).
    pub cuboid: Option<Cuboid>,
    /// Bounding-sphere centre in the shape frame.
    pub sphere_center: Point3<f64>,
    /// Bounding-sphere radius.
    pub sphere_radius: f64,
    /// Bit `d` set when DoF `d` of the owning arm moves this body (its chain's joints);
    /// 0 for static bodies.
    pub dof_mask: u64,
    /// Bit `j` set when movable joint `j` of the owning arm's robot is in this body's chain
    /// (all bits when the robot has more than 64 joints): with a mimic joint, one DoF moves
    /// two joints, so two bodies sharing a DoF need not move rigidly together.
    pub joint_mask: u64,
    /// A short description for reports: `box 0.054x0.054x0.126`, `mesh path`, ...
    pub description: String,
    /// For a convex hull: the same hull with vertex adjacency, whose support points the
    /// narrow phase uses (same answers, fewer vertices read; [`crate::bound`]).
    pub hull: Option<Arc<HullMap>>,
    /// The box whose faces sensors are mounted on, `(frame_from_box, half_extents)` in the
    /// owner's frame: a cuboid itself, or the oriented box of a hull's vertices
    /// ([`crate::bound::fit_obb`]); `None` for other shapes.
    pub face_box: Option<(Isometry3<f64>, Vector3<f64>)>,
    /// For a convex hull: capsules whose union contains it (shape frame; one to three,
    /// [`BoundCapsule::fit_pieces`]), the tighter broad phase.
    pub capsules: Vec<BoundCapsule>,
}

impl Body {
    /// Builds the body of one URDF collision element.
    pub(crate) fn from_geometry(
        owner: Owner,
        link_name: &str,
        frame_from_shape: Isometry3<f64>,
        geometry: &Geometry,
        mesh_mode: MeshMode,
    ) -> Result<Self> {
        let (shape, description) = match geometry {
            Geometry::Box { half_extents } => (
                SharedShape::cuboid(half_extents.x, half_extents.y, half_extents.z),
                format!(
                    "box {}x{}x{}",
                    2.0 * half_extents.x,
                    2.0 * half_extents.y,
                    2.0 * half_extents.z
                ),
            ),
            Geometry::Sphere { radius } => (
                SharedShape::new(Ball::new(*radius)),
                format!("sphere r={radius}"),
            ),
            Geometry::Cylinder { radius, length } => (
                // URDF cylinders are along z; parry's along y: rotate in frame_from_shape.
                SharedShape::new(Cylinder::new(length / 2.0, *radius)),
                format!("cylinder r={radius} l={length}"),
            ),
            Geometry::Capsule { radius, length } => (
                SharedShape::new(Capsule::new_z(length / 2.0, *radius)),
                format!("capsule r={radius} l={length}"),
            ),
            Geometry::Mesh { path, mesh } if mesh_mode == MeshMode::Obb => {
                let (box_pose, half) =
                    crate::bound::fit_obb(&mesh.vertices).ok_or_else(|| SceneError::Shape {
                        link: link_name.to_owned(),
                        path: path.clone(),
                        message: "no vertices".into(),
                    })?;
                let body = Self::new(
                    owner,
                    frame_from_shape * box_pose,
                    SharedShape::cuboid(half.x, half.y, half.z),
                    format!(
                        "box {:.4}x{:.4}x{:.4} (oriented box of mesh {})",
                        2.0 * half.x,
                        2.0 * half.y,
                        2.0 * half.z,
                        path.display()
                    ),
                );
                return Ok(body);
            }
            Geometry::Mesh { path, mesh } => {
                let shape = match mesh_mode {
                    MeshMode::ConvexHull | MeshMode::Obb => {
                        SharedShape::convex_hull(&mesh.vertices)
                    }
                    MeshMode::TriMesh => {
                        SharedShape::trimesh(mesh.vertices.clone(), mesh.triangles.clone()).ok()
                    }
                }
                .ok_or_else(|| SceneError::Shape {
                    link: link_name.to_owned(),
                    path: path.clone(),
                    message: "degenerate mesh (flat or too few distinct vertices)".into(),
                })?;
                (shape, format!("mesh {}", path.display()))
            }
        };
        let frame_from_shape = match geometry {
            Geometry::Cylinder { .. } => {
                frame_from_shape
                    * nalgebra::UnitQuaternion::from_axis_angle(
                        &Vector3::x_axis(),
                        std::f64::consts::FRAC_PI_2,
                    )
            }
            _ => frame_from_shape,
        };
        Ok(Self::new(owner, frame_from_shape, shape, description))
    }

    /// A body from a parry shape.
    pub(crate) fn new(
        owner: Owner,
        frame_from_shape: Isometry3<f64>,
        shape: SharedShape,
        description: String,
    ) -> Self {
        let aabb = shape.compute_local_aabb();
        let cuboid = shape.as_cuboid().copied();
        let hull = shape
            .as_convex_polyhedron()
            .map(|h| Arc::new(HullMap::new(h)));
        let capsules = hull
            .as_ref()
            .map(|h| BoundCapsule::fit_pieces(h, 3))
            .unwrap_or_default();
        let (sphere_center, sphere_radius) = match &hull {
            Some(h) => crate::bound::bounding_sphere(
                h.points(),
                &[
                    aabb.center(),
                    capsules
                        .first()
                        .map_or(aabb.center(), |c| nalgebra::center(&c.a, &c.b)),
                ],
            ),
            None => (aabb.center(), aabb.half_extents().norm()),
        };
        let face_box = match (&cuboid, &hull) {
            (Some(c), _) => Some((frame_from_shape, c.half_extents)),
            (None, Some(h)) => crate::bound::fit_obb(h.points())
                .map(|(pose, half)| (frame_from_shape * pose, half)),
            _ => None,
        };
        Self {
            owner,
            frame_from_shape,
            shape,
            cuboid,
            sphere_center,
            sphere_radius,
            dof_mask: 0,
            joint_mask: 0,
            description,
            hull,
            capsules,
            face_box,
        }
    }

    /// The support map narrow-phase calls use: the climbing hull, or the shape's own.
    #[inline]
    pub fn support_map(&self) -> Support<'_> {
        match &self.hull {
            Some(h) => Support::Hull(h),
            None => match self.shape.as_support_map() {
                Some(m) => Support::Shape(m),
                None => Support::None,
            },
        }
    }
}

/// What [`Body::support_map`] gives.
#[allow(missing_debug_implementations)]
pub enum Support<'a> {
    /// A convex hull, climbing.
    Hull(&'a crate::bound::HullMap),
    /// The shape's own support map (cuboids, balls, …).
    Shape(&'a dyn parry3d_f64::shape::SupportMap),
    /// No support map (a triangle mesh).
    None,
}

impl Support<'_> {
    /// As a trait object, when there is one.
    #[inline]
    pub fn get(&self) -> Option<&dyn parry3d_f64::shape::SupportMap> {
        match self {
            Support::Hull(h) => Some(*h),
            Support::Shape(m) => Some(*m),
            Support::None => None,
        }
    }
}
