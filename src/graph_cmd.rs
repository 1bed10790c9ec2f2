//! `sera build-graph` and `sera plan`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_graph::plan::PlanStatus;
use sera_graph::{BuildSettings, Builder, Planner, Trajectory};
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

/// Writes `roadmap.safetensors` and `graph.json` (what was built from what, and `extra`)
/// to `--out`.
fn save_graph(
    a: &BuildArgs,
    scene: &sera_scene::Scene,
    roadmap: &sera_graph::Roadmap,
    extra: serde_json::Value,
) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    roadmap.save(&a.out.join("roadmap.safetensors"))?;
    let mut summary = serde_json::json!({
        "model": a.model.display().to_string(),
        "scene": scene.name,
        "arm": scene.arms[roadmap.arm].name,
        "nodes": roadmap.nodes.len(),
        "edges": roadmap.edges.len(),
        "components": 1,
        "file": "roadmap.safetensors",
    });
    if let (Some(o), serde_json::Value::Object(e)) = (summary.as_object_mut(), extra) {
        o.extend(e);
    }
    let path = a.out.join("graph.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", path.display()))
}

/// `sera build-graph --decoded N`: the decoder's prior as a joint-space roadmap.
fn build_decoded(a: &BuildArgs, samples: usize) -> Result<()> {
    let (vae, card) =
        sera_vae::load(&a.model).with_context(|| format!("loading model {}", a.model.display()))?;
    let scene = scene_of(&card, &a.model)?;
    let arm = sera_scene::ADAPTIVE;
    let t0 = std::time::Instant::now();
    let roadmap = Builder::new(&vae, &scene, arm)?.decoded(samples, a.k, a.seed)?;
    let build_s = t0.elapsed().as_secs_f64();
    save_graph(
        a,
        &scene,
        &roadmap,
        serde_json::json!({
            "decoded": {"prior_samples": samples, "latent": vae.config.latent, "k": a.k, "seed": a.seed},
            "build_s": build_s,
        }),
    )?;
    println!(
        "{} nodes, {} edges from {samples} samples of the {}-D prior; {build_s:.1} s\ngraph: {}",
        roadmap.nodes.len(),
        roadmap.edges.len(),
        vae.config.latent,
        a.out.display()
    );
    Ok(())
}

/// `sera build-graph`.
pub fn build(a: &BuildArgs) -> Result<()> {
    if let Some(samples) = a.decoded {
        return build_decoded(a, samples);
    }
    let (vae, card) =
        sera_vae::load(&a.model).with_context(|| format!("loading model {}", a.model.display()))?;
    let scene = scene_of(&card, &a.model)?;
    let latent_box = match &a.latent_box {
        Some(t) => {
            let v = parse_list("--latent-box", t)?;
            if v.len() != 4 || !(v[0] < v[1] && v[2] < v[3]) || v.iter().any(|x| !x.is_finite()) {
                bail!("--latent-box: expected x_min,x_max,y_min,y_max with min < max, got {t}");
            }
            [v[0], v[1], v[2], v[3]]
        }
        None => card
            .latent_box
            .context("the model has no latent box in config.json (retrain with this sera, or pass --latent-box)")?,
    };
    let settings = BuildSettings {
        samples: a.samples,
        k: a.k,
        joint_k: a.joint_k,
        max_rounds: a.max_rounds,
        seed: a.seed,
        latent_box: Some(latent_box),
        ..BuildSettings::default()
    };
    let arm = sera_scene::ADAPTIVE;
    let builder = Builder::new(&vae, &scene, arm)?;
    eprintln!(
        "decoding {} latent samples and checking edges for {} …",
        a.samples, scene.arms[arm].name
    );
    let (mut roadmap, report) = builder.build(&settings, latent_box)?;
    let mut enriched = serde_json::Value::Null;
    if let Some(dir) = &a.enrich_data {
        let rows = crate::vae_cmd::dataset_rows(dir, 0)?;
        let offset: usize = scene.arms[..arm].iter().map(|x| x.robot.dof()).sum();
        let extra = sera_graph::roadmap::nodes_from_rows(
            &vae,
            &rows.rows,
            rows.names.len() + 1,
            offset,
            scene.arms[arm].robot.dof(),
            a.enrich_nodes,
        );
        let (nodes_added, edges_added) = builder.enrich(&mut roadmap, &extra, a.k);
        println!(
            "enriched with {nodes_added} joint-space nodes and {edges_added} edges from {}",
            dir.display()
        );
        enriched = serde_json::json!({"data": dir.display().to_string(), "nodes_added": nodes_added, "edges_added": edges_added});
    }
    if a.joint_space {
        roadmap = sera_graph::roadmap::joint_space_roadmap_of_size(
            &scene,
            arm,
            roadmap.nodes.len(),
            a.k,
            a.seed,
        )?;
        println!(
            "joint-space roadmap (no VAE): {} nodes, {} edges",
            roadmap.nodes.len(),
            roadmap.edges.len()
        );
        enriched = serde_json::json!({"joint_space_only": true});
    }
    if a.joint_nodes > 0 {
        let extra =
            sera_graph::roadmap::random_joint_nodes(&scene, arm, a.joint_nodes, a.seed ^ 0x101);
        let (nodes_added, edges_added) =
            sera_graph::roadmap::join_in_joint_space(&scene, &mut roadmap, &extra, a.k)?;
        println!("added {nodes_added} random joint-space nodes and {edges_added} edges");
        enriched = serde_json::json!({"previous": enriched, "joint_nodes_added": nodes_added, "joint_edges_added": edges_added});
    }
    save_graph(
        a,
        &scene,
        &roadmap,
        serde_json::json!({
            "enriched": enriched,
            "build_s": report.build_s,
            "report": report,
            "format": "safetensors: latent [N,2] F64, q [N,dof] F64 (planning arm), q_other [N,other] F64, safe_prob [N] F64, edges [E,2] U32, weights [E] F64 (joint-space length); metadata arm",
        }),
    )?;
    println!(
        "{} nodes, {} edges (of {} tested) from {} decoded points ({} labelled safe, {} valid); {} initial components, {} densification rounds, {} components dropped ({} nodes); {:.1} s",
        report.nodes,
        report.edges,
        report.edges_tested,
        report.decoded,
        report.labelled_safe,
        report.valid,
        report.initial_components,
        report.rounds,
        report.dropped_components,
        report.dropped_nodes,
        report.build_s
    );
    println!("graph: {}", a.out.display());
    if !a.no_plots {
        let planner = Planner::new(&roadmap, &scene)?;
        // A start -> goal shortest path between two far-apart nodes (seeded).
        let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
        let n = roadmap.nodes.len();
        let s = rng.random_range(0..n);
        let g = (0..n)
            .max_by(|&x, &y| {
                let d = |i: usize| {
                    let (p, q) = (roadmap.nodes[i].latent, roadmap.nodes[s].latent);
                    (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)
                };
                d(x).total_cmp(&d(y))
            })
            .unwrap_or(s);
        let path = planner
            .search(s as u32, g as u32, &vec![false; n], true)
            .map(|(_, p)| p)
            .unwrap_or_default();
        sera_plot::latent::roadmap(&a.out, &vae, &roadmap, latent_box, &path)?;
        println!(
            "plots: {}, {}",
            a.out.join("graph.png").display(),
            a.out.join("path.png").display()
        );
    }
    Ok(())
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
