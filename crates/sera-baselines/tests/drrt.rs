//! Dynamic RRT* in the closed loop on the default scene: it reaches a target with arm_1
//! out of the way, gets around arm_1 parked across its straight path without contact, and
//! the same seed gives the same trace.

use sera_baselines::{DrrtSettings, DynamicRrtStar};
use sera_scene::Scene;
use sera_sensors::{face_centre_sites, UltrasonicModel};
use sera_sim::{
    generate, run_episode, Behaviour, EpisodeResult, Mode, Outcome, Scenario, Separation,
};

/// arm_1 standing still out of the way (as `sera-sim`'s loop tests).
fn out_of_the_way(scene: &Scene) -> Scenario {
    (0..)
        .map(|seed| Scenario {
            q1_start: vec![-1.5, -0.3, 0.6, 0.0, 0.3, 0.0],
            ..generate(scene, seed, Mode::A, Behaviour::Still)
        })
        .find(|sc| sc.arm2_targets[0].0[0] >= 0.45)
        .unwrap()
}

fn run_drrt(scene: &Scene, sc: &Scenario) -> EpisodeResult {
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let sites = face_centre_sites(scene, 1);
    let mut c = DynamicRrtStar::new(
        scene,
        1,
        sites.clone(),
        model.clone(),
        Separation::default(),
        DrrtSettings {
            seed: sc.seed,
            ..Default::default()
        },
    )
    .unwrap();
    run_episode(scene, sc, &sites, &model, &mut c, 10)
}

#[test]
fn dynamic_rrt_star_reaches_a_static_target_and_gets_around_a_parked_arm_1() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let sc = out_of_the_way(&scene);
    let r = run_drrt(&scene, &sc);
    assert_eq!(r.outcome, Outcome::Success, "{:?}", r.stats);
    assert!(r.compute_s > 0.0);
    // Parked across the straight path: most seeds succeed without contact, none collide.
    let mut ok = 0;
    for seed in 0..4 {
        let sc = generate(&scene, seed, Mode::A, Behaviour::Scripted);
        let r = run_drrt(&scene, &sc);
        println!("seed {seed}: {:?} {:?}", r.outcome, r.stats.replans);
        assert_ne!(r.outcome, Outcome::Collision, "seed {seed}");
        if r.outcome == Outcome::Success {
            assert!(r.min_clearance_m > 0.0);
            ok += 1;
        }
    }
    assert!(ok >= 3, "{ok}/4 scripted successes");
    // Same seed, same trace.
    let sc = generate(&scene, 0, Mode::A, Behaviour::Scripted);
    assert_eq!(run_drrt(&scene, &sc).trace, run_drrt(&scene, &sc).trace);
}
