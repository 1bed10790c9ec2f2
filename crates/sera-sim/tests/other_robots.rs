//! Scenarios and a closed loop on third-party robots of any DoF (the shipped UR5 pair, the
//! 8-DoF Panda pair with its mimic finger, and the mixed UR5 + Manipulator-H pair): every
//! drawn scenario has its targets, each target reaches its touch point, the starts are the
//! scene's, and every configuration has the arm's own number of joints.

use std::path::PathBuf;

use sera_scene::{PairMask, QueryContext, Scene, ADAPTIVE, OTHER};
use sera_sim::{generate, Behaviour, Mode};

fn shipped(name: &str) -> Scene {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/scenes")
        .join(name);
    Scene::load(p.to_str().unwrap()).unwrap()
}

#[test]
fn scenarios_are_drawn_for_other_robots() {
    for name in ["dual_ur5.toml", "dual_panda.toml", "ur5_manipulator_h.toml"] {
        let scene = shipped(name);
        let (d1, d2) = (
            scene.arms[OTHER].robot.dof(),
            scene.arms[ADAPTIVE].robot.dof(),
        );
        let solo = scene.only_arm(ADAPTIVE).unwrap();
        let mut ctx = QueryContext::new(&solo);
        for (seed, mode, behaviour) in [
            (1, Mode::A, Behaviour::Scripted),
            (2, Mode::B, Behaviour::Random),
            (3, Mode::A, Behaviour::Adversarial),
        ] {
            let sc = generate(&scene, seed, mode, behaviour);
            assert_eq!(
                sc.arm2_targets.len(),
                sera_sim::Scenario::targets_of(mode),
                "{name} seed {seed} {mode:?} {behaviour:?}"
            );
            assert_eq!(sc.q2_start, scene.start_configuration(ADAPTIVE));
            assert_eq!(sc.q1_start.len(), d1);
            for (xyz, q) in &sc.arm2_targets {
                assert_eq!(q.len(), d2);
                scene.arms[ADAPTIVE].robot.check_joints(q).unwrap();
                assert!(
                    !ctx.in_collision_with(&[q], PairMask::ALL),
                    "{name}: target in contact"
                );
                // The target configuration puts the end link on its touch point.
                let arm = &scene.arms[ADAPTIVE];
                let poses = arm.robot.fk(q).unwrap();
                let p = arm.world_from_base
                    * nalgebra::Point3::from(poses[arm.end_link.0].translation.vector);
                let err = (p - nalgebra::Point3::from(*xyz)).norm();
                assert!(err < 2e-3, "{name}: target {xyz:?} missed by {err}");
            }
            for q in sc.arm1_targets.iter().chain(&sc.arm1_random) {
                assert_eq!(q.len(), d1);
            }
        }
    }
}
