//! The closed loop on a hand-made roadmap (the straight joint-space line from arm_2's start
//! to its target, cut into nodes): the ground-truth monitor catches a blind arm_2 driving
//! into arm_1 parked across its way, and the same seed gives the same trace.

use sera_graph::roadmap::Node;
use sera_graph::Roadmap;
use sera_scene::Scene;
use sera_sensors::{face_centre_sites, SensorSite, UltrasonicModel};
use sera_sim::{generate, run_episode, Behaviour, Mode, Outcome, SeraController, SeraSettings};

fn line_roadmap(a: &[f64], b: &[f64], n: usize) -> Roadmap {
    let nodes = (0..n)
        .map(|k| {
            let s = k as f64 / (n - 1) as f64;
            Node {
                latent: [s, 0.0],
                q: a.iter().zip(b).map(|(x, y)| x + s * (y - x)).collect(),
                q_other: vec![0.0; 6],
                safe_prob: 1.0,
            }
        })
        .collect::<Vec<Node>>();
    let edges = (0..n - 1)
        .map(|k| {
            (
                k as u32,
                k as u32 + 1,
                sera_graph::roadmap::distance(&nodes[k].q, &nodes[k + 1].q),
            )
        })
        .collect();
    Roadmap {
        arm: 1,
        nodes,
        edges,
    }
}

fn sites(scene: &Scene) -> Vec<SensorSite> {
    face_centre_sites(scene, 1)
}

#[test]
fn a_blind_arm_drives_into_arm_1_and_the_monitor_sees_it_and_runs_repeat() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let model = UltrasonicModel::default();
    let sites = sites(&scene);
    let mut collisions = 0;
    for seed in 0..4 {
        let sc = generate(&scene, seed, Mode::A, Behaviour::Scripted);
        let map = line_roadmap(&sc.q2_start, &sc.arm2_targets[0].1, 25);
        let run = |blind: bool| {
            let settings = SeraSettings {
                blind,
                ..SeraSettings::default()
            };
            let mut c =
                SeraController::new(&scene, &map, sites.clone(), model.clone(), settings).unwrap();
            run_episode(&scene, &sc, &sites, &model, &mut c, 20)
        };
        let blind = run(true);
        if blind.outcome == Outcome::Collision {
            collisions += 1;
            assert!(
                blind.contact.as_deref().unwrap_or("").contains("arm_1"),
                "{:?}",
                blind.contact
            );
            assert!(blind.min_clearance_m <= 0.0);
        }
        // Same seed, same trace.
        let again = run(true);
        assert_eq!(blind.trace, again.trace);
        assert_eq!(blind.outcome, again.outcome);
        // With its sensors (not asserted yet: the controller is work in progress).
        let seeing = run(false);
        println!(
            "seed {seed}: blind {:?}, with sensors {:?} (replans {}, stops {})",
            blind.outcome, seeing.outcome, seeing.stats.replans, seeing.stats.stops
        );
    }
    assert!(
        collisions >= 3,
        "arm_1 parks across arm_2's way: the blind arm must hit it ({collisions}/4)"
    );
}
