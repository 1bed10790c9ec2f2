//! `sera bench …`: how fast each step runs, printed as one JSON object (the measurements are
//! `sera_bench::speed`'s; `sera bench table1` is `crate::table1`).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use sera_bench::speed::{generate, geometry, replan, sensors, vae};
use sera_scene::Scene;

use crate::input::print_json;

/// `sera bench …`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// FK, collision and clearance throughput on one core.
    Geometry(SceneBench<geometry::GeometrySettings>),
    /// Range readings per second for a full set of sensors on arm_2, one core.
    Sensors(SensorsArgs),
    /// Labelled samples per second of dataset generation (in memory, all threads).
    Generate(SceneBench<generate::GenerateSettings>),
    /// VAE batch decoding and training throughput (all threads).
    Vae(VaeArgs),
    /// Replanning latency on a roadmap after a sensed obstacle blocks the path (one core).
    Replan(ReplanArgs),
    /// The paper's Table 1: every method on the same seeded episodes, modes A and B.
    Table1(Box<crate::table1::Table1Args>),
}

/// A benchmark on a scene.
#[derive(Debug, Args)]
pub struct SceneBench<S: Args> {
    /// Scene.
    #[arg(long, default_value = "builtin:dual_manipulator_h")]
    pub scene: String,
    /// The benchmark's settings.
    #[command(flatten)]
    pub settings: S,
    /// Print JSON (the output is JSON either way; the flag is accepted for scripts).
    #[arg(long)]
    pub json: bool,
}

impl<S: Args> SceneBench<S> {
    fn scene(&self) -> Result<Scene> {
        Scene::load(&self.scene).with_context(|| format!("loading scene {}", self.scene))
    }
}

/// `sera bench sensors`.
#[derive(Debug, Args)]
pub struct SensorsArgs {
    /// The scene and settings.
    #[command(flatten)]
    pub bench: SceneBench<sensors::SensorsSettings>,
    /// What each sensor is.
    #[arg(long, value_enum, default_value = "ultrasonic")]
    pub sensor_model: crate::run_cmd::SensorModelArg,
}

/// `sera bench vae`.
#[derive(Debug, Args)]
pub struct VaeArgs {
    /// The benchmark's settings.
    #[command(flatten)]
    pub settings: vae::VaeSettings,
    /// Print JSON (the output is JSON either way).
    #[arg(long)]
    pub json: bool,
}

/// `sera bench replan`.
#[derive(Debug, Args)]
pub struct ReplanArgs {
    /// Graph directory (from `sera build-graph`).
    #[arg(long)]
    pub graph: PathBuf,
    /// The model the graph was built from (for the scene).
    #[arg(long)]
    pub model: PathBuf,
    /// The benchmark's settings.
    #[command(flatten)]
    pub settings: replan::ReplanSettings,
    /// Print JSON (the output is JSON either way).
    #[arg(long)]
    pub json: bool,
}

/// Dispatches `sera bench …`.
pub fn run(c: &BenchCommand) -> Result<()> {
    match c {
        BenchCommand::Geometry(a) => print_json(&geometry::run(&a.scene()?, &a.settings)?),
        BenchCommand::Sensors(a) => print_json(&sensors::run(
            &a.bench.scene()?,
            a.sensor_model.sensor(),
            &a.bench.settings,
        )?),
        BenchCommand::Generate(a) => print_json(&generate::run(&a.scene()?, &a.settings)?),
        BenchCommand::Vae(a) => print_json(&vae::run(&a.settings)?),
        BenchCommand::Replan(a) => {
            let (_, card) = sera_vae::load(&a.model)
                .with_context(|| format!("loading model {}", a.model.display()))?;
            let scene = crate::input::scene_of(&card, &a.model)?;
            let roadmap = sera_bench::load::roadmap(&scene, &a.graph)?;
            print_json(&replan::run(&scene, &roadmap, &a.settings)?)
        }
        BenchCommand::Table1(a) => crate::table1::run(a),
    }
}
