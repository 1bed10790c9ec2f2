//! The closed loop, on a roadmap built here without a VAE (random joint-space nodes plus
//! the straight line from arm_2's start to its target, so the shortest unblocked path is
//! that line): scripted scenarios park arm_1 across it.
//! - with its sensors, SERA's controller replans around the parked arm and succeeds
//!   without contact;
//! - blind, the same controller on the same roadmap drives into arm_1 and the ground-truth
//!   monitor reports the contact;
//! - with arm_1 standing still out of the way, no replan happens;
//! - in mode B, told arm_1's joints, it reaches all three targets without contact; on its
//!   sensors any contact is with a part of arm_1 no sensor heard;
//! - the same seed gives the same trace.

use sera_graph::roadmap::{distance, join_in_joint_space, joint_space_roadmap, Node};
use sera_graph::Roadmap;
use sera_scene::Scene;
use sera_sensors::{face_centre_sites, UltrasonicModel};
use sera_sim::{
    generate, run_episode, Behaviour, EpisodeResult, Mode, Outcome, PerceptionKind, Scenario,
    SeraController, SeraSettings,
};

/// Random joint-space nodes plus arm_2's straight line of every leg of `sc`.
fn roadmap_for(scene: &Scene, base: &Roadmap, sc: &Scenario) -> Roadmap {
    let mut map = base.clone();
    let mut from = sc.q2_start.clone();
    let mut line = Vec::new();
    for (_, q) in &sc.arm2_targets {
        let n = (distance(&from, q) / 0.05).ceil().max(2.0) as usize;
        for k in 0..=n {
            let s = k as f64 / n as f64;
            line.push(Node {
                latent: [f64::NAN, f64::NAN],
                q: from.iter().zip(q).map(|(a, b)| a + s * (b - a)).collect(),
                q_other: vec![0.0; 6],
                safe_prob: 1.0,
            });
        }
        from = q.clone();
    }
    join_in_joint_space(scene, &mut map, &line, 8).unwrap();
    map
}

fn run(scene: &Scene, map: &Roadmap, sc: &Scenario, blind: bool) -> EpisodeResult {
    run_with(scene, map, sc, blind, PerceptionKind::Sensors)
}

fn run_with(
    scene: &Scene,
    map: &Roadmap,
    sc: &Scenario,
    blind: bool,
    kind: PerceptionKind,
) -> EpisodeResult {
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let sites = face_centre_sites(scene, 1);
    let mut settings = SeraSettings::default();
    settings.separation.blind = blind;
    let mut c = SeraController::new(scene, map, sites.clone(), model.clone(), settings)
        .unwrap()
        .with_perception(kind);
    run_episode(scene, sc, &sites, &model, &mut c, 10)
}

/// arm_1 still and turned away, arm_2's target on its own side of the table (x ≥ 0.45 m).
fn out_of_the_way(scene: &Scene) -> Scenario {
    (0..)
        .map(|seed| Scenario {
            q1_start: vec![-1.5, -0.3, 0.6, 0.0, 0.3, 0.0],
            ..generate(scene, seed, Mode::A, Behaviour::Still)
        })
        .find(|sc| sc.arm2_targets[0].0[0] >= 0.45)
        .unwrap()
}

fn base(scene: &Scene) -> Roadmap {
    joint_space_roadmap(scene, 1, 6000, 10, 7).unwrap()
}

#[test]
fn sera_replans_around_arm_1_parked_across_its_path_and_blind_it_collides() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let base = base(&scene);
    let (mut seeing_ok, mut blind_hits, mut replans) = (0, 0, 0);
    let seeds = 0..6u64;
    for seed in seeds.clone() {
        let sc = generate(&scene, seed, Mode::A, Behaviour::Scripted);
        assert_eq!(sc.arm2_targets.len(), 1);
        let map = roadmap_for(&scene, &base, &sc);
        let seeing = run(&scene, &map, &sc, false);
        let blind = run(&scene, &map, &sc, true);
        println!(
            "seed {seed}: sensors {:?} (replans {}, stops {}, min clearance {:.3} m), blind {:?} {:?}",
            seeing.outcome,
            seeing.stats.replans,
            seeing.stats.stops,
            seeing.min_clearance_m,
            blind.outcome,
            blind.contact
        );
        // It waits or goes round; it never touches the parked arm.
        assert_ne!(
            seeing.outcome,
            Outcome::Collision,
            "seed {seed}: {:?}",
            seeing.contact
        );
        if seeing.outcome == Outcome::Success {
            assert!(seeing.min_clearance_m > 0.0);
            seeing_ok += 1;
            replans += seeing.stats.replans;
        }
        if blind.outcome == Outcome::Collision {
            let c = blind.contact.as_ref().expect("a collision has its contact");
            assert!(c.to_string().contains("arm_1"), "{c}");
            // Blind, arm_2 drives into the parked arm_1: its fault, and no sensor was read.
            assert_eq!(c.fault, sera_sim::Fault::Arm2Moving, "{c:?}");
            assert!(blind.min_clearance_m <= 0.0);
            assert_eq!(blind.stats.replans, 0);
            blind_hits += 1;
        }
    }
    let n = seeds.count();
    assert!(
        seeing_ok >= n - 1,
        "with sensors: {seeing_ok}/{n} successes"
    );
    assert!(blind_hits >= n - 1, "blind: {blind_hits}/{n} collisions");
    assert!(
        replans >= n,
        "the way around is found by replanning ({replans} replans)"
    );
}

#[test]
fn with_arm_1_standing_still_the_arm_reaches_its_target_without_replanning() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let base = base(&scene);
    let sc = out_of_the_way(&scene);
    let map = roadmap_for(&scene, &base, &sc);
    let r = run(&scene, &map, &sc, false);
    assert_eq!(r.outcome, Outcome::Success, "{:?}", r.stats);
    assert_eq!(r.stats.replans, 0);
    assert_eq!(r.stats.stops, 0);
    assert!(r.min_clearance_m > 0.0);
    // Every cycle timed by both clocks: a thread's CPU time never exceeds the wall time
    // that passed (nothing here waits for another thread); 50 µs for the two clocks'
    // different sources.
    let c = r.cycles;
    assert!(c.cycles > 0);
    if cfg!(unix) {
        // (Cycle by cycle CPU ≤ wall, so every order statistic is too.)
        let (cpu_max, cpu_p99) = (c.cpu_max_us.unwrap(), c.cpu_p99_us.unwrap());
        assert!(cpu_max > 0.0 && cpu_max <= c.max_us + 50.0, "{c:?}");
        assert!(cpu_p99 <= c.p99_us + 50.0, "{c:?}");
        assert!(c.cpu_over_1ms.unwrap() <= c.cycles);
    }
}

#[test]
fn mode_b_told_the_joints_reaches_three_targets_and_a_seed_repeats_its_trace() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let base = base(&scene);
    let sc = generate(&scene, 1, Mode::B, Behaviour::Scripted);
    assert_eq!(sc.arm2_targets.len(), 3);
    let map = roadmap_for(&scene, &base, &sc);
    // Told arm_1's joints (10 ms late, 100 Hz), the controller reaches all three targets
    // without contact.
    let told = run_with(&scene, &map, &sc, false, PerceptionKind::JOINT_STATES);
    println!("joint states: {:?} {:?}", told.outcome, told.stats);
    assert_eq!(told.outcome, Outcome::Success, "{:?}", told.contact);
    assert_eq!(told.targets_reached, 3);
    assert!(told.min_clearance_m > 0.0);
    // On its sensors, on this seed, the parked arm_1's wrist stands where none of the 42
    // cones reaches and arm_2, going round what it heard, drives into it before its first
    // target (measured; the limit of the sensors that issue 30's estimator is for): any
    // contact must be with a part of arm_1 no sensor had heard.
    let a = run(&scene, &map, &sc, false);
    println!("sensors: {:?} {:?} {:?}", a.outcome, a.stats, a.contact);
    if let Some(c) = &a.contact {
        assert_eq!(c.heard_before, Some(false), "{c:?}");
    }
    let b = run(&scene, &map, &sc, false);
    assert_eq!(a.trace, b.trace);
    assert_eq!(a.stats.replans, b.stats.replans);
}

#[test]
fn a_tight_cap_on_a_cycles_planning_still_goes_round_the_parked_arm() {
    // A cycle's planning capped at a third of its default work: the checks the cap cuts are
    // taken up again at the next cycle (a search's motion, a plan's adoption, a goal
    // entry), so the arm still finds its way, later; and no cycle plans past the cap by
    // more than the queries it never cuts.
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let base = base(&scene);
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let sites = face_centre_sites(&scene, 1);
    for seed in 0..3u64 {
        let sc = generate(&scene, seed, Mode::A, Behaviour::Scripted);
        let map = roadmap_for(&scene, &base, &sc);
        let mut settings = SeraSettings::default();
        settings.spacetime.cycle_work = 40;
        settings.spacetime.cycle_cap = 80;
        let mut c = SeraController::new(&scene, &map, sites.clone(), model.clone(), settings)
            .unwrap()
            .with_perception(PerceptionKind::JOINT_STATES);
        let r = run_episode(&scene, &sc, &sites, &model, &mut c, 10);
        println!("seed {seed}: {:?} {:?}", r.outcome, r.stats);
        assert_eq!(r.outcome, Outcome::Success, "seed {seed}: {:?}", r.contact);
        assert!(r.stats.work.cuts > 0, "seed {seed}: the cap cut nothing");
        // (Single queries are not cut: the plan check's clearance where the arm stands, a way
        // out's slope, the goal entries looked at when none may be clear.)
        assert!(
            r.stats.work.plan_max <= 80 + 16,
            "seed {seed}: {:?}",
            r.stats
        );
    }
}
