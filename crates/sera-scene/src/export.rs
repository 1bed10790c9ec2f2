//! Exporting every collision shape with its world pose, so outside tools can rebuild the
//! exact geometry of a configuration.

use parry3d_f64::shape::TypedShape;
use serde::Serialize;

use crate::query::QueryContext;

/// One collision shape in the world.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShapeExport {
    /// `arm_1/link3` or a box name.
    pub owner: String,
    /// `box`, `sphere`, `cylinder`, `capsule`, `convex_mesh`, `trimesh`.
    #[serde(rename = "type")]
    pub kind: String,
    /// Box: full sizes; sphere: `[r]`; cylinder and capsule: `[r, length]` (along the local
    /// z axis of the pose, like URDF).
    pub size: Vec<f64>,
    /// Mesh source file, when the shape came from one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh: Option<String>,
    /// Shape-centre position in the world (m).
    pub xyz: [f64; 3],
    /// Shape orientation in the world, quaternion `x, y, z, w` with `w ≥ 0`.
    pub xyzw: [f64; 4],
}

/// Every collision body at the context's current configuration.
pub fn export_shapes(ctx: &QueryContext) -> Vec<ShapeExport> {
    let scene = ctx.scene();
    scene
        .bodies
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let mut pose = *ctx.body_pose(i);
            let (kind, size) = match b.shape.as_typed_shape() {
                TypedShape::Cuboid(c) => ("box", (c.half_extents * 2.0).as_slice().to_vec()),
                TypedShape::Ball(s) => ("sphere", vec![s.radius]),
                TypedShape::Cylinder(c) => {
                    // parry's cylinder is along y; report it along z like URDF.
                    pose *= nalgebra::UnitQuaternion::from_axis_angle(
                        &nalgebra::Vector3::x_axis(),
                        -std::f64::consts::FRAC_PI_2,
                    );
                    ("cylinder", vec![c.radius, 2.0 * c.half_height])
                }
                TypedShape::Capsule(c) => ("capsule", vec![c.radius, c.height()]),
                TypedShape::ConvexPolyhedron(_) => ("convex_mesh", vec![]),
                TypedShape::TriMesh(_) => ("trimesh", vec![]),
                _ => ("other", vec![]),
            };
            let mesh = b.description.strip_prefix("mesh ").map(str::to_owned);
            let mut q = pose.rotation.into_inner().coords;
            if q.w < 0.0 {
                q = -q;
            }
            ShapeExport {
                owner: scene.owner_ref(b.owner).to_string(),
                kind: kind.to_owned(),
                size,
                mesh,
                xyz: [pose.translation.x, pose.translation.y, pose.translation.z],
                xyzw: [q.x, q.y, q.z, q.w],
            }
        })
        .collect()
}
