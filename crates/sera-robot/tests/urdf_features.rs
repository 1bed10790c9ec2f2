//! URDF features on small hand-written robots with analytic answers: a link tree with
//! continuous, prismatic, revolute and fixed joints, `<mimic>`, every geometry type, mesh
//! `scale`, `package://` resolution; and FK properties on the shipped model.

use std::path::PathBuf;

use nalgebra::{Isometry3, Vector3};
use proptest::prelude::*;
use sera_robot::{
    builtin, load_urdf_file, parse_urdf, Geometry, JointKind, LoadOptions, RobotError,
};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sera-robot-{}-{name}", std::process::id()));
    std::fs::create_dir_all(d.join("my_pkg/meshes")).unwrap();
    d
}

const TREE: &str = r#"<?xml version="1.0"?>
<robot name="tree">
  <link name="base">
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.1" length="0.1"/></geometry></collision>
  </link>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="turret"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="turret">
    <collision><geometry><capsule radius="0.02" length="0.3"/></geometry></collision>
  </link>
  <joint name="lift" type="prismatic">
    <parent link="turret"/><child link="carriage"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/><axis xyz="0 0 2"/>
    <limit lower="0" upper="0.4" velocity="0.5" effort="10"/>
  </joint>
  <link name="carriage">
    <collision><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="left" type="revolute">
    <parent link="carriage"/><child link="left_finger"/>
    <origin xyz="0 0.1 0" rpy="0 0 1.5707963267948966"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/>
  </joint>
  <link name="left_finger">
    <collision><geometry><mesh filename="package://my_pkg/meshes/tri.obj" scale="2 2 2"/></geometry></collision>
  </link>
  <joint name="right" type="revolute">
    <parent link="carriage"/><child link="right_finger"/>
    <origin xyz="0 -0.1 0"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" velocity="1" effort="1"/>
    <mimic joint="left" multiplier="-2" offset="0.1"/>
  </joint>
  <link name="right_finger"/>
  <joint name="tool" type="fixed">
    <parent link="turret"/><child link="tool"/>
    <origin xyz="0 0 0.2"/>
  </joint>
  <link name="tool"/>
</robot>
"#;

fn load_tree() -> sera_robot::RobotModel {
    // One directory per test thread: two tests writing one file raced (CI saw "no triangles").
    let thread = format!("{:?}", std::thread::current().id()).replace(['(', ')'], "");
    let d = temp_dir(&format!("tree-{thread}"));
    std::fs::write(
        d.join("my_pkg/meshes/tri.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
    )
    .unwrap();
    let options = LoadOptions {
        package_paths: vec![d.clone()],
    };
    parse_urdf(TREE, "tree.urdf", None, &options).unwrap()
}

#[test]
fn a_tree_with_every_joint_type_has_the_analytic_fk() {
    let r = load_tree();
    assert_eq!(r.dof_names(), vec!["spin", "lift", "left"]);
    assert_eq!(r.joints[1].axis.into_inner(), Vector3::z()); // "0 0 2" is normalised
    let spin = 3.5; // beyond π: continuous joints have no limits
    let (lift, left) = (0.25, 0.4);
    let poses = r.fk(&[spin, lift, left]).unwrap();
    let at = |n: &str| poses[r.link_id(n).unwrap().0];
    // turret at z = 0.1, turned by `spin`; carriage 0.5 out along the turned x, lifted.
    let carriage = at("carriage").translation.vector;
    let expected = Vector3::new(0.5 * spin.cos(), 0.5 * spin.sin(), 0.1 + lift);
    assert!((carriage - expected).norm() < 1e-12);
    // The tool is fixed 0.2 above the turret.
    assert!((at("tool").translation.vector - Vector3::new(0.0, 0.0, 0.3)).norm() < 1e-12);
    // Mimic: right = -2 * left + 0.1 about x.
    let right_rel = at("carriage").inverse() * at("right_finger");
    let angle = right_rel.rotation.scaled_axis();
    assert!((angle - Vector3::x() * (-2.0 * left + 0.1)).norm() < 1e-12);
    // Limits: continuous is unbounded; prismatic keeps its own.
    assert!(r.check_joints(&[100.0, 0.1, 0.0]).is_ok());
    assert!(matches!(
        r.check_joints(&[0.0, 0.5, 0.0]),
        Err(RobotError::OutOfLimits { .. })
    ));
    assert_eq!(r.joints[1].limits.velocity, 0.5);
    assert_eq!(r.joints[1].kind, JointKind::Prismatic);
}

#[test]
fn every_geometry_type_and_mesh_scale_is_read() {
    let r = load_tree();
    let geom = |n: &str| &r.links[r.link_id(n).unwrap().0].collisions[0].geometry;
    assert!(
        matches!(geom("base"), Geometry::Cylinder { radius, length } if *radius == 0.1 && *length == 0.1)
    );
    assert!(
        matches!(geom("turret"), Geometry::Capsule { radius, length } if *radius == 0.02 && *length == 0.3)
    );
    assert!(matches!(geom("carriage"), Geometry::Sphere { radius } if *radius == 0.03));
    match geom("left_finger") {
        Geometry::Mesh { mesh, path } => {
            assert!(path.ends_with("my_pkg/meshes/tri.obj"));
            let (_, hi) = mesh.bounds().unwrap();
            assert_eq!(hi.coords, Vector3::new(2.0, 2.0, 2.0)); // scale 2 applied
            assert_eq!(mesh.triangles.len(), 4);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn package_paths_that_do_not_resolve_are_reported() {
    let err = parse_urdf(TREE, "tree.urdf", None, &LoadOptions::default()).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("package://my_pkg/meshes/tri.obj") && msg.contains("left_finger"),
        "{msg}"
    );
}

#[test]
fn a_second_root_or_a_cycle_is_rejected() {
    let two_roots = "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/></robot>";
    let e = parse_urdf(two_roots, "x.urdf", None, &LoadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("2 root links"), "{e}");
    let cycle = "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/>\
        <joint name=\"j1\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint>\
        <joint name=\"j2\" type=\"fixed\"><parent link=\"b\"/><child link=\"a\"/></joint></robot>";
    let e = parse_urdf(cycle, "x.urdf", None, &LoadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("cycle"), "{e}");
    let floating = "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/>\
        <joint name=\"j\" type=\"floating\"><parent link=\"a\"/><child link=\"b\"/></joint></robot>";
    let e = parse_urdf(floating, "x.urdf", None, &LoadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("'floating' is not supported"), "{e}");
}

#[test]
fn stl_meshes_of_the_robotis_model_load_in_metres() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/robots/manipulator_h/manipulator_h.urdf");
    // The shipped URDF has boxes for collision; load one STL directly (binary, mm, scale 0.001).
    let stl = p.parent().unwrap().join("meshes/link_3.stl");
    let m = sera_robot::mesh::load_mesh(&stl, [0.001; 3]).unwrap();
    let (lo, hi) = m.bounds().unwrap();
    // robots/README.md: link3 AABB (−0.0290, −0.1410, −0.0235) … (0.0668, 0.0030, 0.3008).
    assert!((lo.coords - Vector3::new(-0.0290, -0.1410, -0.0235)).amax() < 1e-4);
    assert!((hi.coords - Vector3::new(0.0668, 0.0030, 0.3008)).amax() < 1e-4);
    assert!(load_urdf_file(&p, &LoadOptions::default()).is_ok());
}

proptest! {
    #[test]
    fn fk_rotations_are_orthonormal_and_compose_along_the_chain(q in proptest::collection::vec(-1.57..1.57f64, 6)) {
        let r = builtin("manipulator_h").unwrap();
        let poses = r.fk(&q).unwrap();
        for p in &poses {
            let m = p.rotation.to_rotation_matrix().into_inner();
            prop_assert!((m.transpose() * m - nalgebra::Matrix3::identity()).amax() < 1e-12);
            prop_assert!((m.determinant() - 1.0).abs() < 1e-12);
        }
        // Chain product written out from the joint transforms.
        let mut acc = Isometry3::identity();
        for j in r.chain_to(r.link_id("end_link").unwrap()) {
            acc *= r.joint_transform(&r.joints[j.0], &q);
        }
        let end = poses[r.link_id("end_link").unwrap().0];
        prop_assert!((acc.translation.vector - end.translation.vector).norm() < 1e-12);
        prop_assert!(acc.rotation.angle_to(&end.rotation) < 1e-12);
        // joint1 turns everything about z: the end link's distance from the z axis is
        // independent of q[0].
        let mut q2 = q.clone();
        q2[0] = -q[0] * 0.5;
        let end2 = r.fk(&q2).unwrap()[r.link_id("end_link").unwrap().0];
        prop_assert!((end.translation.vector.xy().norm() - end2.translation.vector.xy().norm()).abs() < 1e-12);
    }
}

/// Issue 15: a NaN or infinite vertex, and a scale of 0 or 1e308, are refused by the mesh
/// reader by name (they once reached the collision library and tripped its assertions).
#[test]
fn non_finite_vertices_and_absurd_scales_are_refused_by_name() {
    let dir = std::env::temp_dir().join(format!("sera-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stl = |name: &str, v: &str| {
        let p = dir.join(name);
        std::fs::write(
            &p,
            format!("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex {v}\nendloop\nendfacet\nendsolid t\n"),
        )
        .unwrap();
        p
    };
    let good = stl("good.stl", "0 1 0");
    assert!(sera_robot::mesh::load_mesh(&good, [1.0; 3]).is_ok());
    for (file, scale, needle) in [
        (stl("nan.stl", "0 nan 0"), [1.0; 3], "vertex 2"),
        (stl("inf.stl", "0 1 inf"), [1.0; 3], "not finite"),
        (good.clone(), [0.0, 1.0, 1.0], "scale"),
        (good.clone(), [1e308; 3], "scale"),
        (good.clone(), [5e3; 3], "wrong units"),
    ] {
        let e = sera_robot::mesh::load_mesh(&file, scale)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(file.file_name().unwrap().to_str().unwrap()) && e.contains(needle),
            "{e}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
