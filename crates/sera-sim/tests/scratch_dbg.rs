use sera_graph::roadmap::{distance, join_in_joint_space, joint_space_roadmap, Node};
use sera_scene::Scene;
use sera_sensors::{face_centre_sites, UltrasonicModel};
use sera_sim::{generate, run_episode, Behaviour, Mode, SeraController, SeraSettings};

#[test]
fn dbg() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let mut map = joint_space_roadmap(&scene, 1, 6000, 10, 7).unwrap();
    let seed: u64 = std::env::var("SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(4);
    let sc = generate(&scene, seed, Mode::A, Behaviour::Scripted);
    let mut from = sc.q2_start.clone();
    let mut line = Vec::new();
    for (_, q) in &sc.arm2_targets {
        let n = (distance(&from, q) / 0.05).ceil().max(2.0) as usize;
        for k in 0..=n {
            let s = k as f64 / n as f64;
            line.push(Node { latent: [f64::NAN, f64::NAN], q: from.iter().zip(q).map(|(a, b)| a + s * (b - a)).collect(), q_other: vec![0.0; 6], safe_prob: 1.0 });
        }
        from = q.clone();
    }
    join_in_joint_space(&scene, &mut map, &line, 8).unwrap();
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let sites = face_centre_sites(&scene, 1);
    let mut c = SeraController::new(&scene, &map, sites.clone(), model.clone(), SeraSettings::default()).unwrap();
    let r = run_episode(&scene, &sc, &sites, &model, &mut c, 10);
    println!("{:?} {:?} {}", r.outcome, r.states.iter().take(60).collect::<Vec<_>>(), r.min_clearance_m);
    for row in r.trace.iter().step_by(10) {
        println!("{:.2} {:.3} {:?} {:.2} {:.3} {}", row.t, row.clearance_m, row.telemetry.state, row.telemetry.speed_scale, row.telemetry.sensed_distance_m, row.obstacles);
    }
}
