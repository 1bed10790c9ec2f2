//! Scene features for third-party robots: oriented-box meshes (`mesh_mode = "obb"`), joint
//! limits narrowed in the scene file, sensor-face boxes of hull links.

use std::path::PathBuf;

use rand::SeedableRng;
use sera_robot::Geometry;
use sera_scene::{Owner, QueryContext, Scene};

fn ur5_scene(mesh_mode: &str, arm_extra: &str) -> String {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots/ur5/ur5.urdf");
    format!(
        "name = \"t\"\n[[arm]]\nname = \"arm_1\"\nurdf = \"{}\"\n{arm_extra}\n[collision]\nmesh_mode = \"{mesh_mode}\"\n",
        urdf.display()
    )
}

/// Every mesh vertex lies inside its link's oriented box, so a box scene collides whenever
/// the hull scene does (conservative), on random configurations.
#[test]
fn oriented_boxes_contain_the_meshes() {
    let boxes = Scene::from_toml_str(&ur5_scene("obb", ""), "t", None).unwrap();
    let hulls = Scene::from_toml_str(&ur5_scene("convex_hull", ""), "t", None).unwrap();
    assert_eq!(boxes.bodies.len(), hulls.bodies.len());
    let robot = &boxes.arms[0].robot;
    for b in &boxes.bodies {
        let Owner::Arm { link, .. } = b.owner else {
            continue;
        };
        let c = b.cuboid.expect("every UR5 mesh becomes a cuboid");
        for col in &robot.links[link.0].collisions {
            let Geometry::Mesh { mesh, .. } = &col.geometry else {
                continue;
            };
            let box_from_mesh = b.frame_from_shape.inverse() * col.link_from_geometry;
            for v in &mesh.vertices {
                let p = box_from_mesh * v;
                let out = (p.coords.abs() - c.half_extents).max();
                assert!(
                    out <= 1e-9,
                    "{}: vertex outside its box by {out}",
                    b.description
                );
            }
        }
    }
    let (mut cb, mut ch) = (QueryContext::new(&boxes), QueryContext::new(&hulls));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    for _ in 0..500 {
        let q = robot.random_configuration(&mut rng);
        if ch.in_collision_with(&[&q], sera_scene::PairMask::ALL) {
            assert!(
                cb.in_collision_with(&[&q], sera_scene::PairMask::ALL),
                "hulls touch but their boxes do not at {q:?}"
            );
        }
    }
}

#[test]
fn narrowed_limits_apply_and_bad_ones_are_named() {
    let s = Scene::from_toml_str(
        &ur5_scene(
            "convex_hull",
            "limits = { shoulder_lift_joint = [-3.0, 0.0] }",
        ),
        "t",
        None,
    )
    .unwrap();
    let limits = s.arms[0].robot.dof_limits();
    assert_eq!(limits[1], (-3.0, 0.0));
    assert!(
        (limits[0].1 - std::f64::consts::TAU).abs() < 1e-12,
        "others untouched"
    );
    for (extra, needle) in [
        ("limits = { nope = [0.0, 1.0] }", "arm[0].limits.nope"),
        ("limits = { elbow_joint = [-4.0, 0.0] }", "inside the URDF"),
        ("limits = { elbow_joint = [1.0, 0.0] }", "rising"),
    ] {
        let e = Scene::from_toml_str(&ur5_scene("convex_hull", extra), "t", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle), "{extra}: {e}");
    }
}

/// A hull link's sensor-face box contains the hull (sensors sit on its faces).
#[test]
fn hull_face_boxes_contain_the_hull() {
    let hulls = Scene::from_toml_str(&ur5_scene("convex_hull", ""), "t", None).unwrap();
    for b in &hulls.bodies {
        let (Some((frame_from_box, half)), Some(h)) = (&b.face_box, &b.hull) else {
            continue;
        };
        let box_from_shape = frame_from_box.inverse() * b.frame_from_shape;
        for v in h.points() {
            let p = box_from_shape * v;
            assert!((p.coords.abs() - half).max() <= 1e-9);
        }
        // And the box is not much larger than the hull: its centre is within the hull's
        // bounding sphere.
        let centre = b
            .frame_from_shape
            .inverse_transform_point(&frame_from_box.translation.vector.into());
        let d = b.shape.distance_to_local_point(&centre, true);
        assert!(d <= b.sphere_radius);
    }
}

/// The point distance of hull links (GJK on the hull's climbing support map) is parry's
/// own (GJK on the polyhedron's scan of every vertex), on random configurations and points
/// near and far, inside included (0).
#[test]
fn hull_point_distances_are_parrys() {
    use nalgebra::{Point3, Vector3};
    use rand::Rng;
    let scene = Scene::from_toml_str(&ur5_scene("convex_hull", ""), "t", None).unwrap();
    let robot = &scene.arms[0].robot;
    let mut ctx = QueryContext::new(&scene);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (mut checked, mut inside) = (0, 0);
    for _ in 0..200 {
        let q = robot.random_configuration(&mut rng);
        ctx.set_configuration(&[&q]);
        for (i, b) in scene.bodies.iter().enumerate() {
            if b.hull.is_none() {
                continue;
            }
            let centre = ctx.body_pose(i) * b.sphere_center;
            for _ in 0..4 {
                let off = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ) * b.sphere_radius
                    * 1.5;
                let p = Point3::from(centre.coords + off);
                let ours = ctx.body_point_distance(i, &p);
                let parry = b.shape.distance_to_point(ctx.body_pose(i), &p, true);
                assert!(
                    (ours - parry).abs() < 1e-12,
                    "{}: {ours} vs parry's {parry}",
                    b.description
                );
                checked += 1;
                inside += usize::from(parry == 0.0);
            }
        }
    }
    assert!(
        checked > 1000 && inside > 10,
        "{checked} points, {inside} inside"
    );
}
