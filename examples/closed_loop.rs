//! The planning side of the library end to end, on the shipped models: load the latent
//! roadmap, plan arm_2 to a table target, block the path with a "sensed" obstacle point,
//! repair it the way SERA's controller does, then run one closed-loop episode against a
//! scripted arm_1 and print its outcome.
//!
//! Run: `cargo run --release --example closed_loop`

use std::path::Path;
use std::time::Instant;

use sera_graph::threat::{LazyClass, NodeSpheres};
use sera_graph::{Planner, Repair, Roadmap, Trajectory};
use sera_scene::Scene;
use sera_sensors::{face_centre_sites, UltrasonicModel};
use sera_sim::{generate, run_episode, Behaviour, Mode, SeraController, SeraSettings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scene = Scene::builtin("dual_manipulator_h")?;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo/graph");
    let roadmap = Roadmap::load(&dir.join("roadmap.safetensors"))?;
    println!(
        "roadmap: {} nodes, {} edges",
        roadmap.nodes.len(),
        roadmap.edges.len()
    );

    // Plan between two roadmap configurations (start and goal attach to their nodes).
    let planner = Planner::new(&roadmap, &scene)?;
    let (start, goal) = (roadmap.nodes[10].q.clone(), roadmap.nodes[3000].q.clone());
    let free = vec![false; roadmap.nodes.len()];
    let plan = planner.plan(&start, &goal, &free, true);
    println!(
        "plan: {:?}, {} nodes, {:.2} rad, {} µs",
        plan.status,
        plan.nodes.len(),
        plan.cost,
        plan.elapsed_ns / 1000
    );
    let Some(&goal_node) = plan.nodes.last() else {
        return Ok(());
    };

    // A sensed point where the arm's last link passes mid-path blocks every node within
    // 10 cm of it; the repair searches again from the arm's node, guided by the exact
    // distance-to-goal field (computed once per target).
    let field = planner.distance_field(goal_node);
    let spheres = NodeSpheres::new(&scene, &roadmap);
    let mid = plan.nodes[plan.nodes.len() / 2] as usize;
    let point = spheres.spheres[mid * spheres.per_node + spheres.per_node - 1].0;
    let points = [point];
    let t0 = Instant::now();
    let blocked = LazyClass::blocking(&spheres, &points, 0.10, roadmap.nodes.len());
    let repaired = planner.repair(
        &plan.nodes,
        &|i| blocked.blocked(i),
        &|_| 0.0,
        &|i| field[i],
        Repair::default(),
    );
    match repaired {
        Some((path, _)) => {
            let mut wps = vec![start.clone()];
            wps.extend(path.iter().map(|&i| roadmap.nodes[i as usize].q.clone()));
            wps.push(goal.clone());
            let traj = Trajectory::new(wps, 1.0, 2.0);
            println!(
                "repaired around the point in {} µs ({} nodes tested): {} nodes, {:.2} s at 1 rad/s",
                t0.elapsed().as_micros(),
                blocked.tested.get(),
                path.len(),
                traj.duration()
            );
        }
        None => println!("no path avoids the point: the arm would hold (protective stop)"),
    }

    // One closed-loop episode: arm_1 parks across arm_2's way, seen only by arm_2's sensors.
    let sites = face_centre_sites(&scene, sera_scene::ADAPTIVE);
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let scenario = generate(&scene, 3, Mode::A, Behaviour::Scripted);
    let mut controller = SeraController::new(
        &scene,
        &roadmap,
        sites.clone(),
        model.clone(),
        SeraSettings::default(),
    )?;
    let r = run_episode(&scene, &scenario, &sites, &model, &mut controller, 10);
    println!(
        "episode: {:?}, T = {:.2} s, {} replans, min clearance {:.3} m",
        r.outcome, r.total_s, r.stats.replans, r.min_clearance_m
    );
    Ok(())
}
