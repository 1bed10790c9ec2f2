//! Collision and clearance against closed-form answers: cubes and spheres on prismatic
//! sliders at known distances, touching, overlapping and nested; a tilted cube; the table.

use std::path::PathBuf;

use sera_scene::{PairKind, PairMask, QueryContext, Scene};

fn data(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
        .display()
        .to_string()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn cubes_at_known_distances() {
    let scene = Scene::load(&data("boxes.toml")).unwrap();
    let mut ctx = QueryContext::new(&scene);
    // Centres at x = q1 and 1 - q2; faces 0.1 apart at q = 0 ... gap = 0.9 - q1 - q2.
    for (q1, q2) in [(0.0, 0.0), (0.2, 0.3), (-0.4, 0.1), (0.44, 0.45)] {
        let c = ctx.clearance_with(&[&[q1], &[q2]], PairMask::ARM_ARM);
        let expected = 0.9 - q1 - q2;
        assert!(
            close(c.distance_m, expected, 1e-9),
            "{q1} {q2}: {} vs {expected}",
            c.distance_m
        );
        assert!(!c.in_collision);
        let p = c.closest.unwrap();
        assert_eq!(p.kind, PairKind::ArmArm);
        // The closest points lie on the facing faces: x = q1 + 0.05 and x = 1 - q2 - 0.05.
        assert!(close(p.a_in_world[0], q1 + 0.05, 1e-9));
        assert!(close(p.b_in_world[0], 1.0 - q2 - 0.05, 1e-9));
        // In each block's own frame the point is on its +x face (the right block is yawed by pi).
        assert!(close(p.a_in_link[0], 0.05, 1e-9) && close(p.b_in_link[0], 0.05, 1e-9));
        assert!(!ctx.in_collision_with(&[&[q1], &[q2]], PairMask::ALL));
    }
}

#[test]
fn touching_overlapping_and_nested_cubes_collide() {
    let scene = Scene::load(&data("boxes.toml")).unwrap();
    let mut ctx = QueryContext::new(&scene);
    // Touching: gap exactly 0.
    assert!(ctx.in_collision(&[0.45], &[0.45]));
    let c = ctx.clearance(&[0.45], &[0.45]);
    assert!(c.in_collision && c.distance_m == 0.0);
    // Overlapping by 0.03: penetration depth 0.03.
    let c = ctx.clearance(&[0.46], &[0.47]);
    assert!(c.in_collision);
    let p = c.closest.unwrap();
    assert!(
        close(p.signed_distance_m, -0.03, 1e-6),
        "{}",
        p.signed_distance_m
    );
    // Nested: same centre (q1 = 0.5, 1 - q2 = 0.5).
    assert!(ctx.in_collision(&[0.5], &[0.5]));
    let c = ctx.clearance(&[0.5], &[0.5]);
    assert!(close(c.closest.unwrap().signed_distance_m, -0.1, 1e-6));
    // Just apart: 1 micrometre.
    let c = ctx.clearance(&[0.4499995], &[0.4499995]);
    assert!(!c.in_collision && close(c.distance_m, 1e-6, 1e-9));
}

#[test]
fn spheres_at_known_distances() {
    let scene = Scene::load(&data("spheres.toml")).unwrap();
    let mut ctx = QueryContext::new(&scene);
    // Centres at q1 and 1 + q2, radii 0.05: distance 0.9 + q2 - q1.
    for (q1, q2) in [(0.0, 0.0), (0.5, -0.3), (0.9, -0.05)] {
        let c = ctx.clearance(&[q1], &[q2]);
        let expected = (0.9f64 + q2 - q1).max(0.0);
        assert!(
            close(c.distance_m, expected, 1e-9),
            "{} vs {expected}",
            c.distance_m
        );
        assert_eq!(c.in_collision, expected == 0.0);
        // Both blocks are 0.45 m above the floor: the floor pair is the closest when the
        // balls are farther apart than that.
        assert!(c.closest.is_some());
    }
}

#[test]
fn a_tilted_cube_is_closer_by_its_corner() {
    // Yaw the right block by 45° more: its vertical edge points at the left block; the
    // half-diagonal is 0.05·√2, so the gap shrinks by 0.05·(√2 − 1).
    let text = std::fs::read_to_string(data("boxes.toml"))
        .unwrap()
        .replace(
            "rpy = [0.0, 0.0, 3.141592653589793]",
            "rpy = [0.0, 0.0, 3.9269908169872414]",
        );
    let scene = Scene::from_toml_str(&text, "tilted", Some(&PathBuf::from(data("")))).unwrap();
    let mut ctx = QueryContext::new(&scene);
    // With yaw 5π/4 the slide axis is tilted too: keep q2 = 0 so the centre stays at x = 1.
    let c = ctx.clearance_with(&[&[0.0], &[0.0]], PairMask::ARM_ARM);
    let expected = 1.0 - 0.05 - 0.05 * 2f64.sqrt();
    assert!(
        close(c.distance_m, expected, 1e-9),
        "{} vs {expected}",
        c.distance_m
    );
}

#[test]
fn the_table_is_a_collision_for_every_link_but_the_base() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let mut ctx = QueryContext::new(&scene);
    // Upright arms do not touch the table although link1 stands on it.
    assert!(ctx
        .colliding_pairs(
            &[&[0.0; 6], &[0.0; 6]],
            PairMask {
                arm_arm: false,
                arm_static: true,
                self_collision: false
            }
        )
        .is_empty());
    // arm_1 bent down hard: the wrist goes through the table top.
    let down = [0.0, 1.5, 1.2, 0.0, 0.0, 0.0];
    let hits = ctx.colliding_pairs(&[&down, &[-1.5, 0.0, 0.0, 0.0, 0.0, 0.0]], PairMask::ALL);
    assert!(
        hits.iter().any(|(a, b, k)| *k == PairKind::ArmStatic
            && a.to_string().starts_with("arm_1/")
            && b.to_string() == "table"),
        "{hits:?}"
    );
    // The pair list never contains a base link against the table.
    for (a, b, why) in &scene.excluded {
        if b.name == "table" {
            assert_eq!(*why, "base");
            assert_eq!(a.name, "link1");
        }
    }
}

#[test]
fn builtin_scene_equals_its_toml_file() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/scenes/dual_manipulator_h.toml");
    let a = Scene::builtin("dual_manipulator_h").unwrap();
    let b = Scene::load(&path.display().to_string()).unwrap();
    assert_eq!(a.pairs.len(), b.pairs.len());
    assert_eq!(a.excluded, b.excluded);
    assert_eq!(a.arms[1].world_from_base, b.arms[1].world_from_base);
    // SPEC.md: arm_2 at (0.70, 0, 0) with yaw π; table top at z = 0, 1.4 × 1.0 × 0.05.
    let t = a.arms[1].world_from_base.translation.vector;
    assert!(close(t.x, 0.70, 1e-12) && t.y == 0.0 && t.z == 0.0);
    assert!(close(
        a.arms[1].world_from_base.rotation.angle(),
        std::f64::consts::PI,
        1e-12
    ));
    let table = &a.statics[0];
    assert_eq!(table.size.as_slice(), &[1.4, 1.0, 0.05]);
    assert!(close(
        table.world_from_box.translation.vector.z + table.size.z / 2.0,
        0.0,
        1e-12
    ));
}
