//! The library API end to end on the built-in scene: load, solve IK for a table target,
//! check collision and clearance, print the closest points in each link's own frame, and
//! check a straight joint-space motion with the swept check.
//!
//! Run: `cargo run --release --example clearance`

use sera_robot::{IkSettings, IkSolver, IkTarget};
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scene = Scene::builtin("dual_manipulator_h")?;
    let arm2 = &scene.arms[sera_scene::ADAPTIVE];

    // A target 0.2 m above the table, 0.25 m in front of arm_2's base (world frame).
    let target_in_world = nalgebra::Point3::new(0.45, 0.10, 0.20);
    let target_in_base = arm2
        .world_from_base
        .inverse_transform_point(&target_in_world);
    let ik = IkSolver::new(&arm2.robot, arm2.end_link);
    let goal = ik.solve(
        &IkTarget::position(target_in_base.x, target_in_base.y, target_in_base.z),
        &[0.0; 6],
        &IkSettings::default(),
    )?;
    println!("arm_2 goal q = {:?}", goal.q);

    let q1 = [1.0, -0.2, 0.3, 0.0, 0.2, 0.0];
    let mut ctx = QueryContext::new(&scene);
    let c = ctx.clearance(&q1, &goal.q);
    println!(
        "in collision: {}, clearance {:.4} m",
        c.in_collision, c.distance_m
    );
    if let Some(p) = c.closest {
        println!("closest pair {} — {}", p.a, p.b);
        println!("  {} point in its link frame: {:?}", p.a, p.a_in_link);
        println!("  {} point in its link frame: {:?}", p.b, p.b_in_link);
    }
    let start = [0.0; 6];
    let swept = ctx.swept_check(
        &[&q1, &start],
        &[&q1, &goal.q],
        PairMask::ALL,
        &SweptSettings::default(),
    );
    println!("straight motion of arm_2 from q = 0 to the goal: {swept:?}");
    Ok(())
}
