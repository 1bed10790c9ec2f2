//! `sera demo`: the main job on the built-in default scene.
//!
//! For now (the robot-and-scene stage of the pipeline) it loads the default scene, shows
//! its geometry, solves IK for a target in the shared touch frame, checks a colliding and a
//! safe configuration, checks a swept motion, and runs the geometry benchmark.

use anyhow::{Context, Result};
use clap::Args;
use sera_robot::{IkSettings, IkSolver, IkTarget};
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};

/// `sera demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Scene to run on.
    #[arg(long, default_value = "builtin:dual_manipulator_h")]
    pub scene: String,
}

fn fmt_q(q: &[f64]) -> String {
    q.iter()
        .map(|v| format!("{v:+.3}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Runs the demo.
pub fn run(a: &DemoArgs) -> Result<()> {
    let scene = Scene::load(&a.scene).with_context(|| format!("loading scene {}", a.scene))?;
    println!("== scene {} ==", scene.name);
    for arm in &scene.arms {
        let t = arm.world_from_base.translation.vector;
        println!(
            "  {}: {} ({} DoF), base at ({:.2}, {:.2}, {:.2}), yaw {:.3} rad, end link {}",
            arm.name,
            arm.robot.name,
            arm.robot.dof(),
            t.x,
            t.y,
            t.z,
            arm.world_from_base.rotation.euler_angles().2,
            arm.robot.links[arm.end_link.0].name
        );
    }
    for s in &scene.statics {
        println!("  {}: box {:?} m", s.name, s.size.as_slice());
    }
    println!(
        "  {} collision bodies, {} checked pairs, {} excluded (adjacent, base, allowed, out of reach)",
        scene.bodies.len(),
        scene.pairs.len(),
        scene.excluded.len()
    );

    // A touch-frame target for arm_2: pixel (200, 300) is the frame centre, 0.15 m up.
    let arm2 = &scene.arms[1];
    let target_world = nalgebra::Point3::new(0.35, 0.0, 0.15);
    let target_base = arm2.world_from_base.inverse_transform_point(&target_world);
    let ik = IkSolver::new(&arm2.robot, arm2.end_link);
    let sol = ik.solve(
        &IkTarget::position(target_base.x, target_base.y, target_base.z),
        &[0.0; 6],
        &IkSettings::default(),
    )?;
    println!("\n== IK: arm_2 end link to the touch-frame centre, 0.15 m above the table ==");
    println!(
        "  q2 = [{}]  (error {:.1e} m)",
        fmt_q(&sol.q),
        sol.position_error_m
    );

    let mut ctx = QueryContext::new(&scene);
    let zero = [0.0; 6];
    println!("\n== checks ==");
    let c = ctx.clearance(&zero, &zero);
    let pair = c
        .closest
        .as_ref()
        .map(|p| format!("{} — {}", p.a, p.b))
        .unwrap_or_default();
    println!(
        "  both arms at q = 0: in_collision = {} ({pair}): the forearms overlap mid-table",
        c.in_collision
    );
    let q1_safe = [0.8, -0.3, 0.2, 0.0, 0.0, 0.0];
    let c = ctx.clearance(&q1_safe, &sol.q);
    if let Some(p) = &c.closest {
        println!(
            "  arm_1 turned away [{}], arm_2 at the IK solution: clearance {:.4} m ({} — {})",
            fmt_q(&q1_safe),
            c.distance_m,
            p.a,
            p.b
        );
        println!(
            "    closest point on {} in its own link frame: {:?}",
            p.b, p.b_in_link
        );
    }
    let swept = ctx.swept_check(
        &[&q1_safe, &zero],
        &[&q1_safe, &sol.q],
        PairMask::ALL,
        &SweptSettings::default(),
    );
    println!("  swept arm_2 from q = 0 to the IK solution: {swept:?}");

    println!("\n== geometry benchmark (one core, medians) ==");
    let report = crate::bench::geometry(&crate::bench::GeometryArgs {
        scene: a.scene.clone(),
        seed: 0,
        pool: 1024,
        batches: 11,
        json: false,
    })?;
    println!(
        "  FK (one arm, all links): {:.0} ns   ({:.2e} /s)",
        report.fk_ns_median, report.fk_per_s
    );
    println!(
        "  in_collision (both arms' FK included): {:.0} ns   ({:.2e} /s)",
        report.in_collision_ns_median, report.collision_checks_per_s
    );
    println!(
        "  clearance (both arms' FK included): {:.0} ns   ({:.2e} /s)",
        report.clearance_ns_median, report.clearance_queries_per_s
    );
    println!(
        "  swept check of a short segment: {:.2e} /s",
        report.swept_checks_per_s
    );
    println!(
        "  share of random configurations in collision: {:.1}%",
        100.0 * report.pool_collision_share
    );
    println!("\nnext: `sera generate --out data/`, `sera place-sensors --data data/`, `sera train --data data/ --out model/`,");
    println!("      `sera build-graph --model model/ --out graph/`, `sera run --model model/ --graph graph/`,");
    println!("      `sera bench table1 --model model/ --graph graph/`");
    println!("(not built yet: the MPNet baseline, this demo's full pipeline and report)");
    Ok(())
}
