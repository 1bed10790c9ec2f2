//! `sera build-graph` as a step: a model directory in, a roadmap directory out
//! (`roadmap.safetensors`, `graph.json` saying what was built from what, and its figures).

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_graph::{BuildReport, BuildSettings, Builder, Planner, Roadmap};
use sera_scene::Scene;

use crate::error::{create_dir, write_json, Ctx, PipelineError, Result};
use crate::progress::Progress;

/// Which roadmap to build.
#[derive(Debug, Clone)]
pub enum RoadmapKind {
    /// The paper's latent roadmap (`settings.latent_box`, or the model's training box),
    /// optionally grown past the decoder's surface.
    Latent {
        /// Samples, k, rounds, seed, latent box.
        settings: BuildSettings,
        /// Also add this many safe configurations of this dataset as joint-space nodes.
        enrich: Option<(PathBuf, usize)>,
        /// Also add this many random valid configurations (seeded by the settings' seed).
        joint_nodes: usize,
        /// Replace it by random joint-space nodes, as many as it has (the ablation).
        joint_space: bool,
    },
    /// `samples` draws of the decoder's prior, in any latent dimension, the safe valid ones
    /// joined by joint-space k-NN.
    Decoded {
        /// Prior samples.
        samples: usize,
        /// Neighbours per node.
        k: usize,
        /// Seed of the samples.
        seed: u64,
    },
}

/// What to build from and where.
#[derive(Debug, Clone)]
pub struct BuildRequest {
    /// The model directory.
    pub model: PathBuf,
    /// The roadmap directory to write.
    pub out: PathBuf,
    /// What to build.
    pub kind: RoadmapKind,
    /// Draw `graph.png` and `path.png` (latent roadmaps).
    pub plots: bool,
}

/// What [`build`] made.
#[derive(Debug)]
pub struct Built {
    /// The roadmap as saved.
    pub roadmap: Roadmap,
    /// The latent build's report (`None` for a decoded roadmap).
    pub report: Option<BuildReport>,
    /// What was added or replaced after the latent build, one line each.
    pub changes: Vec<String>,
    /// Prior samples and latent dimension of a decoded roadmap.
    pub decoded: Option<(usize, usize)>,
    /// Seconds to build.
    pub build_s: f64,
    /// The directory.
    pub out: PathBuf,
    /// The figures written.
    pub plots: Vec<PathBuf>,
}

/// Writes `roadmap.safetensors` and `graph.json` (what was built from what, and `extra`).
fn save(
    req: &BuildRequest,
    scene: &Scene,
    roadmap: &Roadmap,
    extra: serde_json::Value,
) -> Result<()> {
    create_dir(&req.out)?;
    roadmap.save(&req.out.join("roadmap.safetensors"))?;
    let mut summary = serde_json::json!({
        "model": req.model.display().to_string(),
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
    write_json(&req.out.join("graph.json"), &summary)
}

/// Builds the roadmap of `req` for the adaptive arm.
///
/// # Errors
/// The model, settings out of range, or the outputs.
pub fn build(req: &BuildRequest, progress: &dyn Progress) -> Result<Built> {
    use sera_graph::roadmap::{MAX_NEIGHBOURS, MAX_SAMPLES};
    let sizes = match &req.kind {
        RoadmapKind::Decoded { samples, k, .. } => {
            vec![
                ("--decoded", *samples, MAX_SAMPLES),
                ("--k", *k, MAX_NEIGHBOURS),
            ]
        }
        RoadmapKind::Latent {
            enrich,
            joint_nodes,
            ..
        } => vec![
            ("--joint-nodes", *joint_nodes, MAX_SAMPLES),
            (
                "--enrich-nodes",
                enrich.as_ref().map_or(0, |e| e.1),
                MAX_SAMPLES,
            ),
        ],
    };
    for (flag, v, max) in sizes {
        if v > max {
            return Err(PipelineError::Invalid(format!("{flag} {v}: at most {max}")));
        }
    }
    let (vae, card) =
        sera_vae::load(&req.model).ctx(|| format!("loading model {}", req.model.display()))?;
    let scene = sera_bench::load::model_scene(&card, &req.model)?;
    let arm = sera_scene::ADAPTIVE;
    let report_edges = |done: u64, total: u64| progress.update("edges swept-checked", done, total);
    let builder = Builder::new(&vae, &scene, arm)?.with_progress(&report_edges);
    let (settings, enrich, joint_nodes, joint_space) = match &req.kind {
        &RoadmapKind::Decoded { samples, k, seed } => {
            let t0 = std::time::Instant::now();
            let roadmap = builder.decoded(samples, k, seed)?;
            let build_s = t0.elapsed().as_secs_f64();
            save(
                req,
                &scene,
                &roadmap,
                serde_json::json!({
                    "decoded": {"prior_samples": samples, "latent": vae.config.latent, "k": k, "seed": seed},
                    "build_s": build_s,
                }),
            )?;
            return Ok(Built {
                roadmap,
                report: None,
                changes: Vec::new(),
                decoded: Some((samples, vae.config.latent)),
                build_s,
                out: req.out.clone(),
                plots: Vec::new(),
            });
        }
        RoadmapKind::Latent {
            settings,
            enrich,
            joint_nodes,
            joint_space,
        } => (settings, enrich, *joint_nodes, *joint_space),
    };
    let latent_box = match settings.latent_box {
        Some(b) => b,
        None => card.latent_box.ok_or_else(|| {
            PipelineError::Invalid(
                "the model has no latent box in config.json (retrain with this sera, or pass --latent-box)".into(),
            )
        })?,
    };
    let settings = BuildSettings {
        latent_box: Some(latent_box),
        ..settings.clone()
    };
    progress.note(&format!(
        "decoding {} latent samples and checking edges for {} …",
        settings.samples, scene.arms[arm].name
    ));
    let (mut roadmap, report) = builder.build(&settings, latent_box)?;
    let (k, seed) = (settings.k, settings.seed);
    let mut changes = Vec::new();
    let mut enriched = serde_json::Value::Null;
    if let Some((dir, nodes)) = enrich {
        let rows = crate::dataset::vae_rows(dir, 0)?;
        let offset: usize = scene.arms[..arm].iter().map(|x| x.robot.dof()).sum();
        let extra = sera_graph::roadmap::nodes_from_rows(
            &vae,
            &rows.rows,
            rows.names.len() + 1,
            offset,
            scene.arms[arm].robot.dof(),
            *nodes,
        );
        let (nodes_added, edges_added) = builder.enrich(&mut roadmap, &extra, k);
        changes.push(format!(
            "enriched with {nodes_added} joint-space nodes and {edges_added} edges from {}",
            dir.display()
        ));
        enriched = serde_json::json!({"data": dir.display().to_string(), "nodes_added": nodes_added, "edges_added": edges_added});
    }
    if joint_space {
        roadmap = sera_graph::roadmap::joint_space_roadmap_of_size(
            &scene,
            arm,
            roadmap.nodes.len(),
            k,
            seed,
        )?;
        changes.push(format!(
            "joint-space roadmap (no VAE): {} nodes, {} edges",
            roadmap.nodes.len(),
            roadmap.edges.len()
        ));
        enriched = serde_json::json!({"joint_space_only": true});
    }
    if joint_nodes > 0 {
        let extra = sera_graph::roadmap::random_joint_nodes(&scene, arm, joint_nodes, seed ^ 0x101);
        let (nodes_added, edges_added) =
            sera_graph::roadmap::join_in_joint_space(&scene, &mut roadmap, &extra, k)?;
        changes.push(format!(
            "added {nodes_added} random joint-space nodes and {edges_added} edges"
        ));
        enriched = serde_json::json!({"previous": enriched, "joint_nodes_added": nodes_added, "joint_edges_added": edges_added});
    }
    save(
        req,
        &scene,
        &roadmap,
        serde_json::json!({
            "enriched": enriched,
            "build_s": report.build_s,
            "report": report,
            "format": "safetensors: latent [N,2] F64, q [N,dof] F64 (planning arm), q_other [N,other] F64, safe_prob [N] F64, edges [E,2] U32, weights [E] F64 (joint-space length); metadata arm",
        }),
    )?;
    let mut plots = Vec::new();
    if req.plots {
        let path = sample_path(&roadmap, &scene, seed)?;
        sera_plot::latent::roadmap(&req.out, &vae, &roadmap, latent_box, &path)?;
        plots = vec![req.out.join("graph.png"), req.out.join("path.png")];
    }
    Ok(Built {
        build_s: report.build_s,
        roadmap,
        report: Some(report),
        changes,
        decoded: None,
        out: req.out.clone(),
        plots,
    })
}

/// A shortest path between a seeded node and the node farthest from it on the latent
/// plane: the figure's example.
fn sample_path(roadmap: &Roadmap, scene: &Scene, seed: u64) -> Result<Vec<u32>> {
    let planner = Planner::new(roadmap, scene)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = roadmap.nodes.len();
    let s = rng.random_range(0..n);
    let d = |i: usize| {
        let (p, q) = (roadmap.nodes[i].latent, roadmap.nodes[s].latent);
        (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)
    };
    let g = (0..n).max_by(|&x, &y| d(x).total_cmp(&d(y))).unwrap_or(s);
    Ok(planner
        .search(s as u32, g as u32, &vec![false; n], true)
        .map(|(_, p)| p)
        .unwrap_or_default())
}

impl std::fmt::Display for Built {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for c in &self.changes {
            writeln!(f, "{c}")?;
        }
        let m = &self.roadmap;
        match (&self.report, self.decoded) {
            (Some(r), _) => writeln!(
                f,
                "{} nodes, {} edges (of {} tested) from {} decoded points ({} labelled safe, {} valid); {} initial components, {} densification rounds, {} components dropped ({} nodes); {:.1} s",
                r.nodes, r.edges, r.edges_tested, r.decoded, r.labelled_safe, r.valid,
                r.initial_components, r.rounds, r.dropped_components, r.dropped_nodes, r.build_s
            )?,
            (None, Some((samples, latent))) => writeln!(
                f,
                "{} nodes, {} edges from {samples} samples of the {latent}-D prior; {:.1} s",
                m.nodes.len(),
                m.edges.len(),
                self.build_s
            )?,
            (None, None) => writeln!(f, "{} nodes, {} edges", m.nodes.len(), m.edges.len())?,
        }
        write!(f, "graph: {}", self.out.display())?;
        if !self.plots.is_empty() {
            let p: Vec<String> = self.plots.iter().map(|p| p.display().to_string()).collect();
            write!(f, "\nplots: {}", p.join(", "))?;
        }
        Ok(())
    }
}
