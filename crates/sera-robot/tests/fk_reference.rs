//! FK against independent truth: `shared/robots/*/fk_reference.json` (Pinocchio 4.1.0,
//! cross-checked with pybullet and a plain chain product). Every link pose of every sample
//! must match within 1e-9 m and 1e-9 rad.

use std::path::PathBuf;

use nalgebra::{Isometry3, Quaternion, UnitQuaternion, Vector3};
use sera_robot::{builtin, load_urdf_file, LoadOptions, RobotModel};
use serde_json::Value;

fn shared_robots() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/robots");
    assert!(
        p.is_dir(),
        "reference data not found at {} (the tests read ../shared beside the repo)",
        p.display()
    );
    p
}

fn pose(v: &Value) -> Isometry3<f64> {
    let xyz: Vec<f64> = serde_json::from_value(v["xyz"].clone()).unwrap();
    let q: Vec<f64> = serde_json::from_value(v["xyzw"].clone()).unwrap();
    Isometry3::from_parts(
        Vector3::new(xyz[0], xyz[1], xyz[2]).into(),
        UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2])),
    )
}

/// Max (position, rotation) error over all samples and links.
fn compare(robot: &RobotModel, reference: &Value) -> (f64, f64, usize) {
    let names: Vec<String> = serde_json::from_value(reference["joint_names"].clone()).unwrap();
    let movable: Vec<&str> = robot
        .joints
        .iter()
        .filter(|j| j.kind.is_movable())
        .map(|j| j.name.as_str())
        .collect();
    assert_eq!(names, movable, "joint order differs from the reference");
    let mut samples: Vec<&Value> = reference["samples"].as_array().unwrap().iter().collect();
    samples.push(&reference["zero"]);
    let (mut max_p, mut max_r, mut count) = (0.0f64, 0.0f64, 0);
    let mut out = vec![Isometry3::identity(); robot.links.len()];
    for s in samples {
        let q_all: Vec<f64> = serde_json::from_value(s["q"].clone()).unwrap();
        let q = robot.dof_from_any(&q_all).unwrap();
        robot.fk_into(&q, &mut out);
        let links = s["links"].as_object().unwrap();
        assert_eq!(links.len(), robot.links.len());
        for (name, v) in links {
            let id = robot.link_id(name).unwrap();
            let expected = pose(v);
            let got = out[id.0];
            max_p = max_p.max((got.translation.vector - expected.translation.vector).norm());
            max_r = max_r.max(got.rotation.angle_to(&expected.rotation));
            count += 1;
        }
    }
    (max_p, max_r, count)
}

fn check(folder: &str, urdf: &str, json: &str) {
    let dir = shared_robots().join(folder);
    let robot = load_urdf_file(&dir.join(urdf), &LoadOptions::default()).unwrap();
    let reference: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join(json)).unwrap()).unwrap();
    let (p, r, n) = compare(&robot, &reference);
    println!("{folder}/{urdf}: {n} link poses, max position error {p:.3e} m, max rotation error {r:.3e} rad");
    assert!(
        p < 1e-9 && r < 1e-9,
        "{folder}: position {p} m, rotation {r} rad"
    );
}

#[test]
fn manipulator_h_matches_pinocchio() {
    check("manipulator_h", "manipulator_h.urdf", "fk_reference.json");
}

#[test]
fn manipulator_h_with_gripper_matches_pinocchio() {
    check(
        "manipulator_h",
        "manipulator_h_with_gripper.urdf",
        "fk_reference_with_gripper.json",
    );
}

#[test]
fn franka_panda_with_mimic_matches_pinocchio() {
    let dir = shared_robots().join("franka_panda");
    let robot = load_urdf_file(&dir.join("panda.urdf"), &LoadOptions::default()).unwrap();
    // The finger joint2 mimics joint1: 8 DoF from 9 movable joints.
    assert_eq!(robot.dof(), 8);
    check("franka_panda", "panda.urdf", "fk_reference.json");
}

#[test]
fn ur5_matches_pinocchio() {
    check("ur5", "ur5.urdf", "fk_reference.json");
}

#[test]
fn builtin_equals_robotis_urdf_for_the_six_arm_joints() {
    let dir = shared_robots().join("manipulator_h");
    let reference: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("fk_reference.json")).unwrap())
            .unwrap();
    let robot = builtin("manipulator_h").unwrap();
    let (p, r, n) = compare(&robot, &reference);
    println!("builtin:manipulator_h: {n} poses, max errors {p:.3e} m, {r:.3e} rad");
    assert!(p < 1e-9 && r < 1e-9);
    let robotis = load_urdf_file(&dir.join("manipulator_h.urdf"), &LoadOptions::default()).unwrap();
    assert_eq!(robot.dof_names(), robotis.dof_names());
    assert_eq!(robot.dof_limits(), robotis.dof_limits());
}
