//! `sera check` and `sera scene export`.

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use sera_scene::{export_shapes, PairMask, QueryContext, Scene};
use serde_json::json;

use crate::input::{parse_list, print_json};

/// A scene and one configuration per arm.
#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// `builtin:dual_manipulator_h` or a TOML scene file.
    #[arg(long, default_value = "builtin:dual_manipulator_h")]
    pub scene: String,
    /// Joint values of arm_1 (DoF order, comma-separated).
    #[arg(long, allow_hyphen_values = true)]
    pub q1: String,
    /// Joint values of arm_2 (omit for a one-arm scene).
    #[arg(long, allow_hyphen_values = true)]
    pub q2: Option<String>,
}

impl ConfigArgs {
    /// Loads the scene and checks the joint vectors against it.
    pub fn load(&self) -> Result<(Scene, Vec<Vec<f64>>)> {
        let scene =
            Scene::load(&self.scene).with_context(|| format!("loading scene {}", self.scene))?;
        let mut qs = vec![parse_list("--q1", &self.q1)?];
        if let Some(q2) = &self.q2 {
            qs.push(parse_list("--q2", q2)?);
        }
        let refs: Vec<&[f64]> = qs.iter().map(|v| v.as_slice()).collect();
        scene.check_joints(&refs)?;
        Ok((scene, qs))
    }
}

/// `sera check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// `sera check`: in_collision, clearance, the closest pair and its points.
pub fn check(a: &CheckArgs) -> Result<()> {
    let (scene, qs) = a.config.load()?;
    let refs: Vec<&[f64]> = qs.iter().map(|v| v.as_slice()).collect();
    let mut ctx = QueryContext::new(&scene);
    let in_collision = ctx.in_collision_with(&refs, PairMask::ALL);
    let clearance = ctx.clearance_with(&refs, PairMask::ALL);
    let colliding = ctx.colliding_pairs(&refs, PairMask::ALL);
    if a.json {
        return print_json(&json!({
            "scene": scene.name,
            "in_collision": in_collision,
            "clearance": clearance,
            "colliding_pairs": colliding.iter().map(|(x, y, k)| json!({"a": x.to_string(), "b": y.to_string(), "kind": k})).collect::<Vec<_>>(),
        }));
    }
    println!("scene {}: in_collision = {in_collision}", scene.name);
    println!("clearance = {:.6} m", clearance.distance_m);
    if let Some(c) = &clearance.closest {
        println!(
            "closest pair ({:?}): {} — {} (signed distance {:.6} m)",
            c.kind, c.a, c.b, c.signed_distance_m
        );
        println!(
            "  on {}: world {:?}, link frame {:?}",
            c.a, c.a_in_world, c.a_in_link
        );
        println!(
            "  on {}: world {:?}, link frame {:?}",
            c.b, c.b_in_world, c.b_in_link
        );
    }
    for (x, y, k) in &colliding {
        println!("colliding ({k:?}): {x} — {y}");
    }
    Ok(())
}

/// `sera scene …`.
#[derive(Debug, Subcommand)]
pub enum SceneCommand {
    /// Every collision shape (type, size or mesh, world pose) at a configuration.
    Export(ExportArgs),
    /// Compute the allowed-collision matrix (MoveIt's rules: adjacent, in collision by
    /// default, always, never in N samples) and write it as TOML for the scene's `[collision] acm` key.
    Acm(AcmArgs),
}

/// `sera scene acm`.
#[derive(Debug, Args)]
pub struct AcmArgs {
    /// `builtin:dual_manipulator_h` or a TOML scene file (an `acm` key in it is ignored:
    /// the matrix is computed afresh; with `mesh_mode = "obb"` on the meshes' convex hulls,
    /// which the boxes only approximate).
    #[arg(long, default_value = "builtin:dual_manipulator_h")]
    scene: String,
    /// Where to write the matrix.
    #[arg(long)]
    out: std::path::PathBuf,
    /// Configurations sampled per arm.
    #[arg(long, default_value_t = 10_000)]
    samples: usize,
    /// Seed of the sampler.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// A pair in collision in at least this share of the samples is disabled as `always`.
    #[arg(long, default_value_t = 0.95)]
    always_fraction: f64,
    /// Also write each arm's self pairs as an SRDF (`DIR/<arm>.srdf`, MoveIt's format; pairs
    /// with the table or the other arm have no place there).
    #[arg(long, value_name = "DIR")]
    srdf: Option<std::path::PathBuf>,
}

/// `sera scene acm`: samples, classifies, writes `--out` and prints a JSON summary.
fn acm(a: &AcmArgs) -> Result<()> {
    let scene = sera_scene::Scene::load_for_acm(&a.scene)
        .with_context(|| format!("loading scene {}", a.scene))?;
    let settings = sera_scene::AcmSettings {
        samples: a.samples,
        seed: a.seed,
        always_fraction: a.always_fraction,
    };
    let report = sera_scene::compute_acm(&scene, &settings)?;
    sera_pipeline::error::write_atomic(&a.out, report.file.to_toml().as_bytes())
        .with_context(|| format!("writing {}", a.out.display()))?;
    let mut srdf_files = Vec::new();
    if let Some(dir) = &a.srdf {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        for arm in &scene.arms {
            let path = dir.join(format!("{}.srdf", arm.name));
            let text = report.file.to_srdf(&arm.name, &arm.robot.name);
            sera_pipeline::error::write_atomic(&path, text.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
            srdf_files.push(path);
        }
    }
    let count =
        |r: sera_scene::acm::AcmReason| report.file.pairs.iter().filter(|p| p.reason == r).count();
    print_json(&json!({
        "scene": scene.name,
        "geometry": format!("{:?}", scene.mesh_mode),
        "out": a.out,
        "srdf": srdf_files,
        "samples": a.samples,
        "seed": a.seed,
        "always_fraction": a.always_fraction,
        "disabled": {
            "adjacent": count(sera_scene::acm::AcmReason::Adjacent),
            "default": count(sera_scene::acm::AcmReason::Default),
            "always": count(sera_scene::acm::AcmReason::Always),
            "never": count(sera_scene::acm::AcmReason::Never),
        },
        "checked": report.checked,
        "colliding_share_before": report.colliding_share_before,
        "colliding_share_after": report.colliding_share_after,
    }))
}

/// `sera scene export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Print JSON (the default and only format; accepted for symmetry).
    #[arg(long)]
    json: bool,
}

/// Dispatches `sera scene …`.
pub fn run(c: &SceneCommand) -> Result<()> {
    match c {
        SceneCommand::Acm(a) => acm(a),
        SceneCommand::Export(a) => {
            let (scene, qs) = a.config.load()?;
            let refs: Vec<&[f64]> = qs.iter().map(|v| v.as_slice()).collect();
            let mut ctx = QueryContext::new(&scene);
            ctx.set_configuration(&refs);
            print_json(&json!({
                "scene": scene.name,
                "arms": scene.arms.iter().zip(&qs).map(|(arm, q)| json!({
                    "name": arm.name, "robot": arm.robot.name, "source": arm.robot.source,
                    "joint_names": arm.robot.dof_names(), "q": q,
                })).collect::<Vec<_>>(),
                "shapes": export_shapes(&ctx),
            }))
        }
    }
}
