//! The MPNet baseline end to end on the default scene: its expert demonstrations are free
//! in the true scene (checked here independently) and lead to the scenario's target; a
//! small network trained on them drives arm_2 to a static target and around arm_1 parked
//! across its path without contact; the same seed gives the same trace.

use rand::SeedableRng;
use sera_baselines::mpnet::{Mpnet, MpnetConfig, ObstacleGrid, Samples, TrainSettings};
use sera_baselines::{demonstration, DemonstrationSettings, MpnetController};
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};
use sera_sensors::{face_centre_sites, UltrasonicModel};
use sera_sim::{
    generate, run_episode, Behaviour, EpisodeResult, Mode, Outcome, Scenario, Separation,
};

fn trained(scene: &Scene) -> (Mpnet, usize, usize) {
    let sites = face_centre_sites(scene, 1);
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let settings = DemonstrationSettings::default();
    let demos: Vec<_> = (1000..1100)
        .filter_map(|s| demonstration(scene, &sites, &model, s, &settings))
        .collect();
    let grid = ObstacleGrid::over_statics(scene, 1.0, [8, 6, 5]);
    let mut samples = Samples {
        cells: grid.cells(),
        dof: 6,
        ..Samples::default()
    };
    for d in &demos {
        samples.add_path(&grid.encode(&d.points), &d.path);
    }
    let net = Mpnet::new(
        MpnetConfig::new(grid, 6),
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(0),
    );
    let t = TrainSettings {
        epochs: 20,
        ..TrainSettings::default()
    };
    let (net, report) = sera_baselines::mpnet::net::train(net, &samples, &t, &mut |_, _, _| {});
    assert!(
        report.validation_rms_rad < report.baseline_rms_rad,
        "the network learned nothing: {report:?}"
    );
    let with_points = demos.iter().filter(|d| !d.points.is_empty()).count();
    (net, demos.len(), with_points)
}

#[test]
fn demonstrations_are_free_in_the_true_scene_and_reach_the_target() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let sites = face_centre_sites(&scene, 1);
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let s = DemonstrationSettings::default();
    let mut ctx = QueryContext::new(&scene);
    let mut made = 0;
    for seed in 0..12u64 {
        let Some(d) = demonstration(&scene, &sites, &model, seed, &s) else {
            continue;
        };
        made += 1;
        let sc = generate(&scene, seed, Mode::A, d_behaviour(seed));
        let goal = &sc.arm2_targets[0].1;
        assert_eq!(d.path.last().unwrap(), goal, "seed {seed}");
        for w in d.path.windows(2) {
            let step = sera_graph::roadmap::distance(&w[0], &w[1]);
            assert!(step <= s.step_rad + 1e-9, "seed {seed}: step {step}");
            let free = ctx
                .swept_check(
                    &[&d.q_other, &w[0]],
                    &[&d.q_other, &w[1]],
                    PairMask::ALL,
                    &SweptSettings {
                        tolerance_m: 1e-5,
                        ..SweptSettings::default()
                    },
                )
                .is_free();
            assert!(free, "seed {seed}: the expert's path touches something");
        }
    }
    assert!(made >= 10, "only {made}/12 demonstrations");
}

fn d_behaviour(seed: u64) -> Behaviour {
    if seed % 2 == 0 {
        Behaviour::Scripted
    } else {
        Behaviour::Random
    }
}

fn run(scene: &Scene, net: &Mpnet, sc: &Scenario) -> EpisodeResult {
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let sites = face_centre_sites(scene, 1);
    let mut c = MpnetController::new(
        scene,
        net,
        sites.clone(),
        model.clone(),
        Separation::default(),
        sc.seed,
    )
    .unwrap();
    run_episode(scene, sc, &sites, &model, &mut c, 10)
}

#[test]
fn mpnet_reaches_a_static_target_and_gets_around_a_parked_arm_1() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let (net, demos, with_points) = trained(&scene);
    assert!(demos >= 90, "{demos}/100 demonstrations");
    assert!(
        with_points >= 30,
        "{with_points} demonstrations sensed arm_1"
    );
    // arm_1 still and turned away.
    let sc = (0..)
        .map(|seed| Scenario {
            q1_start: vec![-1.5, -0.3, 0.6, 0.0, 0.3, 0.0],
            ..generate(&scene, seed, Mode::A, Behaviour::Still)
        })
        .find(|sc| sc.arm2_targets[0].0[0] >= 0.45)
        .unwrap();
    let r = run(&scene, &net, &sc);
    assert_eq!(r.outcome, Outcome::Success, "{:?}", r.stats);
    assert!(r.compute_s > 0.0);
    // Parked across the straight path: no contact, most seeds succeed.
    let mut ok = 0;
    for seed in 0..4 {
        let sc = generate(&scene, seed, Mode::A, Behaviour::Scripted);
        let r = run(&scene, &net, &sc);
        println!("seed {seed}: {:?} replans {}", r.outcome, r.stats.replans);
        assert_ne!(r.outcome, Outcome::Collision, "seed {seed}");
        if r.outcome == Outcome::Success {
            assert!(r.min_clearance_m > 0.0);
            ok += 1;
        }
    }
    assert!(ok >= 3, "{ok}/4 scripted successes");
    let sc = generate(&scene, 1, Mode::A, Behaviour::Scripted);
    assert_eq!(run(&scene, &net, &sc).trace, run(&scene, &net, &sc).trace);
}
