//! `sera build-graph` and `sera plan`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use sera_graph::plan::PlanStatus;
use sera_graph::{BuildSettings, Planner, Trajectory};
use sera_pipeline::graph::{BuildRequest, RoadmapKind};
use sera_pipeline::Terminal;
use sera_robot::{IkSettings, IkSolver, IkTarget};

use crate::input::{parse3, parse_list, print_json, scene_of};

/// `sera build-graph`.
#[derive(Debug, Args)]
pub struct BuildArgs {
    /// Model directory (from `sera train`).
    #[arg(long)]
    model: PathBuf,
    /// Output graph directory.
    #[arg(long)]
    out: PathBuf,
    /// Uniform latent samples of the first round.
    #[arg(long, default_value_t = BuildSettings::default().samples)]
    samples: usize,
    /// Neighbours per node.
    #[arg(long, default_value_t = BuildSettings::default().k)]
    k: usize,
    /// Extra neighbours per node in arm_2's joint space (0 = latent k-NN only, the paper).
    #[arg(long, default_value_t = BuildSettings::default().joint_k)]
    joint_k: usize,
    /// Most densification rounds.
    #[arg(long, default_value_t = BuildSettings::default().max_rounds)]
    max_rounds: usize,
    /// Seed of the latent samples.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Latent box x_min,x_max,y_min,y_max (default: the model's training box).
    #[arg(long, allow_hyphen_values = true)]
    latent_box: Option<String>,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
    /// Also add arm_2 configurations of this dataset as joint-space nodes (beyond the
    /// decoder's 2-D surface), joined by joint-space k-NN.
    #[arg(long)]
    enrich_data: Option<PathBuf>,
    /// How many dataset configurations to add (evenly spaced safe rows).
    #[arg(long, default_value_t = 3000)]
    enrich_nodes: usize,
    /// Also add this many random valid arm_2 configurations as joint-space nodes (seeded by
    /// `--seed`), joined by joint-space k-NN.
    #[arg(long, default_value_t = 0)]
    joint_nodes: usize,
    /// Replace the latent roadmap by random joint-space nodes, as many as it has (within
    /// 3%), no VAE: the ablation of `sera bench table1` as a graph of its own.
    #[arg(long)]
    joint_space: bool,
    /// Instead of the latent roadmap: this many samples of the decoder's prior N(0, I), in
    /// any latent dimension, the safe valid ones joined by joint-space k-NN (`--k`) — the
    /// latent dimension study. The latent roadmap's own options do not apply to it.
    #[arg(
        long,
        conflicts_with_all = [
            "joint_space", "enrich_data", "latent_box", "joint_nodes", "joint_k", "samples",
            "max_rounds",
        ]
    )]
    decoded: Option<usize>,
}

/// `sera build-graph`.
pub fn build(a: &BuildArgs) -> Result<()> {
    let kind = match a.decoded {
        Some(samples) => RoadmapKind::Decoded {
            samples,
            k: a.k,
            seed: a.seed,
        },
        None => RoadmapKind::Latent {
            settings: BuildSettings {
                samples: a.samples,
                k: a.k,
                joint_k: a.joint_k,
                max_rounds: a.max_rounds,
                seed: a.seed,
                latent_box: a.latent_box.as_deref().map(latent_box).transpose()?,
                ..BuildSettings::default()
            },
            enrich: a.enrich_data.clone().map(|d| (d, a.enrich_nodes)),
            joint_nodes: a.joint_nodes,
            joint_space: a.joint_space,
        },
    };
    let req = BuildRequest {
        model: a.model.clone(),
        out: a.out.clone(),
        kind,
        plots: !a.no_plots,
    };
    println!(
        "{}",
        sera_pipeline::graph::build(&req, &Terminal::default())?
    );
    Ok(())
}

/// `--latent-box x_min,x_max,y_min,y_max`.
fn latent_box(t: &str) -> Result<[f64; 4]> {
    let v = parse_list("--latent-box", t)?;
    if v.len() != 4 || !(v[0] < v[1] && v[2] < v[3]) || v.iter().any(|x| !x.is_finite()) {
        bail!("--latent-box: expected x_min,x_max,y_min,y_max with min < max, got {t}");
    }
    Ok([v[0], v[1], v[2], v[3]])
}

/// `sera plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// Graph directory (from `sera build-graph`).
    #[arg(long)]
    graph: PathBuf,
    /// The model the graph was built from (for the scene).
    #[arg(long)]
    model: PathBuf,
    /// Start configuration of arm_2 (joint values).
    #[arg(long, allow_hyphen_values = true)]
    start: Option<String>,
    /// Goal configuration of arm_2 (joint values).
    #[arg(long, allow_hyphen_values = true)]
    goal: Option<String>,
    /// Goal as an end-effector position x,y,z in the world (solved by IK from the start).
    #[arg(long, allow_hyphen_values = true)]
    goal_xyz: Option<String>,
    /// Plain Dijkstra instead of A*.
    #[arg(long)]
    dijkstra: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// `sera plan`.
pub fn plan(a: &PlanArgs) -> Result<()> {
    let (_, card) =
        sera_vae::load(&a.model).with_context(|| format!("loading model {}", a.model.display()))?;
    let scene = scene_of(&card, &a.model)?;
    let roadmap = sera_bench::load::roadmap(&scene, &a.graph)?;
    let arm = &scene.arms[roadmap.arm];
    let start = match &a.start {
        Some(s) => parse_list("--start", s)?,
        None => vec![0.0; arm.robot.dof()],
    };
    arm.robot.check_joints(&start).context("--start")?;
    let goal = match (&a.goal, &a.goal_xyz) {
        (Some(g), None) => parse_list("--goal", g)?,
        (None, Some(x)) => {
            let p = parse3("--goal-xyz", x)?;
            let local = arm
                .world_from_base
                .inverse_transform_point(&nalgebra::Point3::from(p));
            IkSolver::new(&arm.robot, arm.end_link)
                .solve(
                    &IkTarget::position(local.x, local.y, local.z),
                    &start,
                    &IkSettings::default(),
                )
                .context("--goal-xyz")?
                .q
        }
        _ => bail!("give exactly one of --goal or --goal-xyz"),
    };
    arm.robot.check_joints(&goal).context("--goal")?;
    let planner = Planner::new(&roadmap, &scene)?;
    let out = planner.plan(
        &start,
        &goal,
        &vec![false; roadmap.nodes.len()],
        !a.dijkstra,
    );
    if out.status != PlanStatus::Solved {
        bail!("no plan: {:?}", out.status);
    }
    let traj = Trajectory::new(out.waypoints.clone(), 1.0, 2.0);
    if a.json {
        return print_json(
            &serde_json::json!({"plan": out, "duration_s": traj.duration(), "times": traj.times}),
        );
    }
    println!(
        "{} waypoints through {} roadmap nodes, joint-space length {:.3} rad, {:.2} s at 1 rad/s and 2 rad/s², planned in {:.1} µs",
        out.waypoints.len(),
        out.nodes.len(),
        out.cost,
        traj.duration(),
        out.elapsed_ns as f64 / 1e3
    );
    Ok(())
}
