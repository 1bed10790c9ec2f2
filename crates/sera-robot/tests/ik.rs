//! IK(FK(q)) round trips and the unreachable case.

use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_robot::{builtin, IkSettings, IkSolver, IkTarget, RobotError};

fn random_q(rng: &mut ChaCha8Rng, limits: &[(f64, f64)]) -> Vec<f64> {
    limits
        .iter()
        .map(|&(lo, hi)| rng.random_range(lo..=hi))
        .collect()
}

#[test]
fn ik_of_fk_succeeds_for_1000_random_configurations() {
    let robot = builtin("manipulator_h").unwrap();
    let tip = robot.link_id("end_link").unwrap();
    let ik = IkSolver::new(&robot, tip);
    let limits = robot.dof_limits();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut poses = vec![Isometry3::identity(); robot.links.len()];
    let settings = IkSettings::default();
    let (mut ok, mut worst) = (0, 0.0f64);
    for _ in 0..1000 {
        let q = random_q(&mut rng, &limits);
        robot.fk_into(&q, &mut poses);
        let target = IkTarget {
            position: poses[tip.0].translation.vector,
            orientation: None,
        };
        let start = random_q(&mut rng, &limits);
        if let Ok(sol) = ik.solve(&target, &start, &settings) {
            robot.check_joints(&sol.q).unwrap();
            robot.fk_into(&sol.q, &mut poses);
            let err = (poses[tip.0].translation.vector - target.position).norm();
            worst = worst.max(err);
            if err < 1e-4 {
                ok += 1;
            }
        }
    }
    println!("IK(FK(q)): {ok}/1000 within 0.1 mm, worst error {worst:.2e} m");
    assert!(ok >= 990, "only {ok}/1000 succeeded");
}

#[test]
fn ik_with_orientation_reaches_the_full_pose() {
    let robot = builtin("manipulator_h").unwrap();
    let tip = robot.link_id("end_link").unwrap();
    let ik = IkSolver::new(&robot, tip);
    let limits = robot.dof_limits();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut poses = vec![Isometry3::identity(); robot.links.len()];
    let mut ok = 0;
    for _ in 0..100 {
        let q = random_q(&mut rng, &limits);
        robot.fk_into(&q, &mut poses);
        let target = IkTarget {
            position: poses[tip.0].translation.vector,
            orientation: Some(poses[tip.0].rotation),
        };
        if let Ok(sol) = ik.solve(&target, &[0.0; 6], &IkSettings::default()) {
            robot.fk_into(&sol.q, &mut poses);
            assert!((poses[tip.0].translation.vector - target.position).norm() < 1e-4);
            assert!(poses[tip.0].rotation.angle_to(&target.orientation.unwrap()) < 1e-4);
            ok += 1;
        }
    }
    assert!(ok >= 95, "{ok}/100");
}

#[test]
fn the_solution_nearest_to_start_is_returned() {
    let robot = builtin("manipulator_h").unwrap();
    let tip = robot.link_id("end_link").unwrap();
    let ik = IkSolver::new(&robot, tip);
    let q = [0.3, -0.4, 0.5, 0.2, 0.6, -0.1];
    let mut poses = vec![Isometry3::identity(); robot.links.len()];
    robot.fk_into(&q, &mut poses);
    let target = IkTarget {
        position: poses[tip.0].translation.vector,
        orientation: Some(poses[tip.0].rotation),
    };
    // Starting at the answer itself, the answer must come back.
    let sol = ik.solve(&target, &q, &IkSettings::default()).unwrap();
    let d: f64 = sol
        .q
        .iter()
        .zip(q)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(d < 1e-6, "moved {d} rad away from an exact start");
}

#[test]
fn an_unreachable_target_is_an_error_not_a_clamp() {
    let robot = builtin("manipulator_h").unwrap();
    let ik = IkSolver::new(&robot, robot.link_id("end_link").unwrap());
    // 2 m away: far beyond the 0.81 m reach.
    let err = ik
        .solve(
            &IkTarget::position(2.0, 0.0, 0.5),
            &[0.0; 6],
            &IkSettings::default(),
        )
        .unwrap_err();
    match err {
        RobotError::Unreachable {
            best_position_error_m,
            ..
        } => assert!(best_position_error_m > 1.0),
        other => panic!("expected Unreachable, got {other}"),
    }
    // Just beyond the straight-arm reach: joint2's axis is 0.159 m up and the straight arm
    // spans 0.6484 m from it (robots/README.md), so 0.66 m straight ahead cannot be reached.
    assert!(ik
        .solve(
            &IkTarget::position(0.66, 0.0, 0.159),
            &[0.0; 6],
            &IkSettings::default()
        )
        .is_err());
    // ...while 0.64 m can.
    assert!(ik
        .solve(
            &IkTarget::position(0.64, 0.0, 0.159),
            &[0.0; 6],
            &IkSettings::default()
        )
        .is_ok());
}
