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
    /// The sensor-fault campaign: the same certified episodes with dropouts, a stuck
    /// sensor, noise bursts and a slow period.
    Faults(Box<FaultsArgs>),
    /// The estimate of arm_1 from the readings (a particle filter over its joints), scored
    /// against the truth beside a method that drives arm_2: containment, position error.
    Perception(Box<PerceptionArgs>),
}

/// `sera bench perception`.
#[derive(Debug, Args)]
pub struct PerceptionArgs {
    /// Model directory (the scene).
    #[arg(long)]
    pub model: PathBuf,
    /// The roadmaps, sensors and settings of the driving method.
    #[command(flatten)]
    pub inputs: crate::run_cmd::InputArgs,
    /// Seeds per mode and arm_1 behaviour.
    #[arg(long, default_value_t = 10)]
    pub trials: u64,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Time limit per arm_2 target (s of simulated time).
    #[arg(long = "time-limit", default_value_t = 20.0)]
    pub time_limit: f64,
    /// The method that drives arm_2 (the estimator reads its sensors' readings).
    #[arg(long, value_enum, default_value = "sera")]
    pub method: sera_bench::Method,
    /// arm_1 behaviours, comma-separated.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "scripted,random"
    )]
    pub behaviours: Vec<crate::run_cmd::BehaviourArg>,
    /// Particles of the estimator.
    #[arg(long, default_value_t = sera_sim::EstimatorSettings::default().particles)]
    pub particles: usize,
    /// Each kept particle's links grown by this to form the estimated volume (m).
    #[arg(long = "inflate", default_value_t = sera_sim::EstimatorSettings::default().inflate_m)]
    pub inflate_m: f64,
    /// Share of the weight the volume keeps (the heaviest particles first), in (0, 1].
    #[arg(long, default_value_t = sera_sim::EstimatorSettings::default().confidence)]
    pub confidence: f64,
    /// Times the spread of a link's position over the particles it is grown by.
    #[arg(long = "spread", default_value_t = sera_sim::EstimatorSettings::default().spread_k)]
    pub spread_k: f64,
    /// Also write every scored update here as CSV (per link: contained, error, reach).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Also draw the estimate over the first `--plot-episodes` episodes into this directory.
    #[arg(long)]
    pub plots: Option<PathBuf>,
    /// Episodes drawn with `--plots`.
    #[arg(long = "plot-episodes", default_value_t = 4)]
    pub plot_episodes: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

fn perception(a: &PerceptionArgs) -> Result<()> {
    if a.particles == 0 {
        anyhow::bail!("--particles must be at least 1 (got 0)");
    }
    if !(a.confidence > 0.0 && a.confidence <= 1.0) {
        anyhow::bail!("--confidence must be in (0, 1] (got {})", a.confidence);
    }
    if !(a.spread_k.is_finite() && a.spread_k >= 0.0) {
        anyhow::bail!("--spread must be a finite factor >= 0 (got {})", a.spread_k);
    }
    if !(a.inflate_m.is_finite() && a.inflate_m >= 0.0) {
        anyhow::bail!(
            "--inflate must be a finite distance >= 0 m (got {})",
            a.inflate_m
        );
    }
    let mut exp = sera_bench::Experiment::table1(
        vec![a.method],
        a.behaviours
            .iter()
            .map(|&b| sera_sim::Behaviour::from(b))
            .collect(),
        a.seed,
        a.trials,
        a.time_limit,
    );
    exp.certify = false;
    exp.validate()?;
    let loaded = a.inputs.load(&a.model, &exp.methods, a.seed)?;
    let progress = sera_pipeline::Terminal::default();
    let update = |stage: &str, done: u64, total: u64| {
        sera_pipeline::Progress::update(&progress, stage, done, total)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .context("starting the worker threads")?;
    let settings = sera_sim::EstimatorSettings {
        particles: a.particles,
        inflate_m: a.inflate_m,
        confidence: a.confidence,
        spread_k: a.spread_k,
        ..sera_sim::EstimatorSettings::default()
    };
    let (report, scored) = pool.install(|| -> Result<_> {
        let drawn = sera_bench::draw(&loaded.scene, &exp, &update)?;
        Ok(sera_bench::perception::run(
            &loaded.inputs(),
            &drawn,
            a.method,
            &settings,
            &update,
        )?)
    })?;
    progress.finish();
    if let Some(path) = &a.csv {
        sera_bench::perception::write_csv(path, &loaded.scene, &scored)?;
        eprintln!("{} scored updates -> {}", scored.len(), path.display());
    }
    if let Some(dir) = &a.plots {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let names = sera_bench::perception::link_names(&loaded.scene);
        let mut episodes: Vec<usize> = scored.iter().map(|s| s.episode).collect();
        episodes.dedup();
        for e in episodes.into_iter().take(a.plot_episodes) {
            let rows: Vec<&sera_bench::perception::Scored> =
                scored.iter().filter(|s| s.episode == e).collect();
            let Some(first) = rows.first() else { continue };
            let share = rows.iter().filter(|r| r.contained).count() as f64 / rows.len() as f64;
            let path = dir.join(format!(
                "estimate_{:?}_{:?}_{}.png",
                first.mode, first.behaviour, first.seed
            ));
            let title = format!(
                "estimate of arm_1: mode {:?}, {:?}, seed {} (contained {:.1}%)",
                first.mode,
                first.behaviour,
                first.seed,
                100.0 * share
            );
            sera_plot::perception::estimate_episode(&path, &title, &names, &rows)
                .with_context(|| format!("drawing {}", path.display()))?;
            eprintln!("-> {}", path.display());
        }
    }
    print_json(&report)
}

/// `sera bench faults`.
#[derive(Debug, Args)]
pub struct FaultsArgs {
    /// Model directory (the scene).
    #[arg(long)]
    pub model: PathBuf,
    /// The roadmaps, networks, sensors and settings (every method alike).
    #[command(flatten)]
    pub inputs: crate::run_cmd::InputArgs,
    /// Seeds per mode and arm_1 behaviour.
    #[arg(long, default_value_t = 25)]
    pub trials: u64,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Time limit per arm_2 target (s of simulated time).
    #[arg(long = "time-limit", default_value_t = 20.0)]
    pub time_limit: f64,
    /// Methods, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "sera")]
    pub methods: Vec<sera_bench::Method>,
    /// arm_1 behaviours, comma-separated (certified ones: scripted, random).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "scripted,random"
    )]
    pub behaviours: Vec<crate::run_cmd::BehaviourArg>,
    /// Where `faults.json` and `faults.md` go.
    #[arg(long, default_value = "faults")]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

fn faults(a: &FaultsArgs) -> Result<()> {
    let exp = sera_bench::Experiment::table1(
        a.methods.clone(),
        a.behaviours
            .iter()
            .map(|&b| sera_sim::Behaviour::from(b))
            .collect(),
        a.seed,
        a.trials,
        a.time_limit,
    );
    exp.validate()?;
    let loaded = a.inputs.load(&a.model, &exp.methods, a.seed)?;
    let progress = sera_pipeline::Terminal::default();
    let campaign = sera_pipeline::faults::run(
        &loaded,
        &exp,
        &sera_sim::SensorFaults::CAMPAIGN,
        a.threads,
        &progress,
    )?;
    progress.finish();
    campaign.write(&a.out)?;
    print!("{}", campaign.markdown());
    eprintln!(
        "{} episodes in {:.0} s -> {}/faults.md, faults.json",
        campaign.episodes.len(),
        campaign.wall_s,
        a.out.display()
    );
    Ok(())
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
        BenchCommand::Faults(a) => faults(a),
        BenchCommand::Perception(a) => perception(a),
    }
}
