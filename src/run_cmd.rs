//! `sera run`: closed-loop episodes of one method against arm_1, through `sera-bench`'s
//! runner (the one `sera bench table1` uses: the same scenarios, certificates and
//! records). This file parses arguments, loads the inputs and writes what it is asked to.

use std::path::PathBuf;
use std::sync::Mutex;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use sera_bench::load::{Loaded, Sources};
use sera_bench::table::Summary;
use sera_bench::{Episode, Experiment, Method, OmniscientSettings, Shard};
use sera_sensors::UltrasonicModel;
use sera_sim::{Behaviour, EpisodeResult, Mode, Scenario, SeraSettings};

/// Mode of operation (SPEC.md).
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ModeArg {
    /// One target per arm.
    A,
    /// Three targets in sequence.
    B,
}

/// arm_1 behaviour.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum BehaviourArg {
    /// Given targets near arm_2's.
    Scripted,
    /// Random targets in the overlap.
    Random,
    /// Chases arm_2 (per seed: start, re-aim period, aim, speed, delay).
    Adversarial,
    /// Does not move.
    Still,
}

impl From<BehaviourArg> for Behaviour {
    fn from(b: BehaviourArg) -> Self {
        match b {
            BehaviourArg::Scripted => Behaviour::Scripted,
            BehaviourArg::Random => Behaviour::Random,
            BehaviourArg::Adversarial => Behaviour::Adversarial,
            BehaviourArg::Still => Behaviour::Still,
        }
    }
}

/// `sera run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Model directory (for the scene).
    #[arg(long)]
    model: PathBuf,
    /// The roadmaps, networks, sensors and settings.
    #[command(flatten)]
    inputs: InputArgs,
    /// Mode A or B.
    #[arg(long, value_enum, default_value = "a")]
    mode: ModeArg,
    /// arm_1 behaviour.
    #[arg(long, value_enum, default_value = "scripted")]
    behaviour: BehaviourArg,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Episodes (seeds seed, seed+1, …).
    #[arg(long, default_value_t = 1)]
    episodes: u64,
    /// Time limit per arm_2 target (s of simulated time).
    #[arg(long = "time-limit", default_value_t = 20.0)]
    time_limit: f64,
    /// Planner of arm_2: `sera` (the latent roadmap), `drrt` (the Dynamic RRT* baseline,
    /// same sensors and governor), `mpnet` (the MPNet baseline, with `--mpnet`),
    /// `sera-joint` (SERA on a joint-space roadmap of the latent roadmap's size), `oracle`
    /// (SERA told arm_1's true link boxes: an ablation, labelled as such) or `omniscient`
    /// (the bound that knows arm_1's whole motion and plays its certificate).
    #[arg(long, value_enum, default_value = "sera")]
    method: Method,
    /// Ignore the sensors (blind ablation).
    #[arg(long)]
    blind: bool,
    /// Do not certify the scenarios (no omniscient planning; `certified` is then null).
    #[arg(long)]
    no_certify: bool,
    /// Write each episode's trace (JSON + CSV), plots and `summary.json` here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Plots for the first this many episodes (with `--out`).
    #[arg(long, default_value_t = 4)]
    plots: u64,
    /// Worker threads (episodes run in parallel; default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

/// What the sensed methods run with, read the same way by `sera run` and `sera bench
/// table1`.
#[derive(Debug, Clone, Args)]
pub struct InputArgs {
    /// Graph directory (SERA's latent roadmap, from `sera build-graph`); needed by the
    /// roadmap methods and the latent plots.
    #[arg(long)]
    pub graph: Option<PathBuf>,
    /// The roadmap `sera` (and `oracle`) plan on, when not `--graph` (which `sera-paper`
    /// keeps): Table 1's sera runs on the 6-D decoded roadmap, `assets/demo/graph-6d`.
    #[arg(long)]
    pub sera_graph: Option<PathBuf>,
    /// MPNet's networks (from `sera train-mpnet`), for the method `mpnet`.
    #[arg(long)]
    pub mpnet: Option<PathBuf>,
    /// Sensors file (from `sera place-sensors`) for every sensed method; default: the
    /// `--layout`.
    #[arg(long)]
    pub sensors: Option<PathBuf>,
    /// Sensor layout when no `--sensors` file is given: `faces` (one per face of arm_2's
    /// link boxes, 42), `grid3` (a 3 × 3 grid on every face, 378), `grid2` (2 × 2, 168).
    #[arg(long, default_value = "faces")]
    pub layout: String,
    /// What each sensor is: the paper's ultrasonic sensor (15° cone, 20 Hz, σ 3 mm) or a
    /// time-of-flight one (25° field, 4 cm – 4 m, 30 Hz, σ 5 mm).
    #[arg(long, value_enum, default_value = "ultrasonic")]
    pub sensor_model: SensorModelArg,
    /// Controller settings (JSON object with any of `SeraSettings`' fields; the separation
    /// model in it applies to every sensed method).
    #[arg(long)]
    pub settings: Option<PathBuf>,
    /// sera's changes to the paper's controller to turn on or off.
    #[command(flatten)]
    pub features: FeatureArgs,
}

impl InputArgs {
    /// Loads what `methods` need for the model in `model` (see [`Loaded::load`]), with the
    /// settings file, the features and the sensor model applied.
    ///
    /// # Errors
    /// A file that cannot be read, an input a method needs that is not given, or an
    /// unknown feature.
    pub fn load(&self, model: &std::path::Path, methods: &[Method], seed: u64) -> Result<Loaded> {
        let mut loaded = Loaded::load(
            Sources {
                model,
                graph: self.graph.as_deref(),
                mpnet: self.mpnet.as_deref(),
                sensors: self.sensors.as_deref(),
                layout: &self.layout,
            },
            methods,
            seed,
        )?;
        report_joint_roadmap(&loaded);
        if let Some(g) = &self.sera_graph {
            loaded.with_sera_graph(g)?;
        }
        if let Some(p) = &self.settings {
            loaded.settings = sera_bench::load::settings(p)?;
        }
        self.features.apply(&mut loaded.settings)?;
        loaded.model = self.sensor_model.sensor();
        Ok(loaded)
    }
}

/// `--with` / `--without`: sera's flags ([`SeraSettings::FLAGS`]) to turn on or off (shared by
/// `sera run` and `sera bench table1`).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct FeatureArgs {
    /// Turn off some of sera's changes to the paper's controller (an ablation),
    /// comma-separated: memory, straight, directional, back-off, anytime, wait, unseen
    /// (memory, directional and unseen are perception and governor, shared by every sensed
    /// method but sera-paper; the others are SERA's controller's, so sera and sera-joint).
    #[arg(long, value_delimiter = ',')]
    pub without: Vec<String>,
    /// Turn on some that sera leaves off (same names as `--without`).
    #[arg(long, value_delimiter = ',')]
    pub with: Vec<String>,
}

impl FeatureArgs {
    /// Turns on the features named in `with`, then off those in `without`.
    ///
    /// # Errors
    /// A name that is not a feature's, naming the features.
    pub fn apply(&self, settings: &mut SeraSettings) -> Result<()> {
        for (names, on, arg) in [
            (&self.with, true, "--with"),
            (&self.without, false, "--without"),
        ] {
            for n in names {
                let flag = settings.flag(n).with_context(|| {
                    format!(
                        "{arg}: unknown feature '{n}' (one of: {})",
                        SeraSettings::FLAGS.join(", ")
                    )
                })?;
                *flag = on;
            }
        }
        Ok(())
    }
}

/// `--sensor-model`: the kind of range sensor on arm_2's sites.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SensorModelArg {
    /// The paper's ultrasonic sensor (sera_sensors::UltrasonicModel).
    Ultrasonic,
    /// A time-of-flight sensor (sera_sensors::TofModel).
    Tof,
}

impl SensorModelArg {
    /// The sensor model, with its default parameters.
    pub fn sensor(self) -> sera_sensors::Sensor {
        match self {
            Self::Ultrasonic => std::sync::Arc::new(UltrasonicModel::default()),
            Self::Tof => std::sync::Arc::new(sera_sensors::TofModel::default()),
        }
    }
}

/// Runs `exp` on `loaded` with a progress display on standard error; `on_episode` sees
/// every finished episode (and may write its files).
///
/// # Errors
/// The runner's, or `on_episode`'s.
pub fn run_with_progress(
    loaded: &Loaded,
    exp: &Experiment,
    on_episode: &(dyn Fn(&Scenario, &EpisodeResult, &Episode) -> Result<()> + Sync),
) -> Result<Vec<Episode>> {
    let bar: Mutex<Option<(String, crate::dataset_cmd::Progress)>> = Mutex::new(None);
    let progress = |stage: &str, done: u64, total: u64| {
        if let Ok(mut g) = bar.lock() {
            if g.as_ref().is_none_or(|(s, _)| s != stage) {
                if let Some((_, p)) = g.take() {
                    p.finish();
                }
                let label: &'static str = Box::leak(stage.to_string().into_boxed_str());
                *g = Some((stage.to_string(), crate::dataset_cmd::Progress::new(label)));
            }
            if let Some((_, p)) = g.as_ref() {
                p.update(done, total);
            }
        }
    };
    let callback = |sc: &Scenario, r: &EpisodeResult, e: &Episode| {
        on_episode(sc, r, e).map_err(|err| sera_bench::BenchError::Invalid(format!("{err:#}")))
    };
    let out = sera_bench::run(&loaded.inputs(), exp, &progress, &callback);
    if let Ok(mut g) = bar.lock() {
        if let Some((_, p)) = g.take() {
            p.finish();
        }
    }
    Ok(out?)
}

/// Says which joint-space roadmap the ablation (`sera-joint`) plans on, when it has one.
pub fn report_joint_roadmap(loaded: &Loaded) {
    if let (Some(map), Some(r)) = (&loaded.joint_roadmap, &loaded.roadmap) {
        eprintln!(
            "ablation roadmap: {} joint-space nodes, {} edges (latent roadmap: {} nodes, {} edges)",
            map.nodes.len(),
            map.edges.len(),
            r.nodes.len(),
            r.edges.len()
        );
    }
}

/// `sera run`.
pub fn run(a: &RunArgs) -> Result<()> {
    let mut loaded = a.inputs.load(&a.model, &[a.method], a.seed)?;
    let mode = match a.mode {
        ModeArg::A => Mode::A,
        ModeArg::B => Mode::B,
    };
    let behaviour = Behaviour::from(a.behaviour);
    loaded.settings.separation.blind |= a.blind;
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let exp = Experiment {
        methods: vec![a.method],
        modes: vec![mode],
        behaviours: vec![behaviour],
        first_seed: a.seed,
        trials: a.episodes,
        time_limit_s: a.time_limit,
        certify: !a.no_certify,
        omniscient: OmniscientSettings::default(),
        log_every: 10,
        shard: Shard::ALL,
    };
    anyhow::ensure!(
        a.method.runs_in(behaviour),
        "--method omniscient cannot run an adversarial arm_1: it reacts to arm_2, so its motion cannot be known in advance"
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()?;
    let write_files = |sc: &Scenario, r: &EpisodeResult, e: &Episode| -> Result<()> {
        let Some(dir) = &a.out else { return Ok(()) };
        let seed = sc.seed;
        sera_bench::record::write_episode(dir, &loaded.scene, sc, r, e)?;
        if seed < a.seed + a.plots {
            // The episode on the latent plane, when the roadmap has one (a decoded or
            // joint-space roadmap's latents are NaN).
            let planar = loaded.roadmap.as_ref().filter(|m| {
                m.nodes
                    .iter()
                    .all(|n| n.latent.iter().all(|x| x.is_finite()))
            });
            if let (Some(bx), Some(map)) = (loaded.card.latent_box, planar) {
                sera_plot::latent::episode(
                    &dir.join(format!("episode_{seed}_latent.png")),
                    &loaded.vae,
                    map,
                    bx,
                    r,
                )?;
            }
            sera_plot::episode::clearance(&dir.join(format!("episode_{seed}_clearance.png")), r)?;
        }
        Ok(())
    };
    let rows = pool.install(|| run_with_progress(&loaded, &exp, &write_files))?;
    let all: Vec<&Episode> = rows.iter().collect();
    let s = Summary::of(&all);
    let latencies: Vec<f64> = rows
        .iter()
        .flat_map(|r| r.replan_us.iter().copied())
        .collect();
    let certified = rows.iter().filter(|r| r.certified == Some(true)).count();
    let summary = serde_json::json!({
        "controller": if loaded.settings.separation.blind { format!("{} (blind ablation)", a.method.name()) } else { a.method.name().to_string() },
        "mode": mode,
        "behaviour": behaviour,
        "episodes": rows.len(),
        "first_seed": a.seed,
        "time_limit_s": a.time_limit,
        "success": s.success,
        "collision": s.collision,
        "collision_arm2_moving": s.collision_arm2_moving,
        "collision_arm1_into_stopped_arm2": s.collision_arm1_into_stopped_arm2,
        "timeout": s.timeout,
        "certified": if a.no_certify { None } else { Some(certified) },
        "success_ratio": s.success_ratio,
        "success_ratio_ci95": [s.success_ci95.0, s.success_ci95.1],
        "total_s_mean_success": s.t_total_s,
        "compute_s_mean_success": s.compute_s,
        "execution_s_mean_success": s.execution_s,
        "t_over_t_star_median": s.t_over_t_star,
        "replans_per_episode": s.replans_per_episode,
        "stops_per_episode": sera_bench::stats::mean(&rows.iter().map(|r| r.stops as f64).collect::<Vec<_>>()),
        "replan_latency_us_p50": s.replan_us_p50,
        "replan_latency_us_p99": s.replan_us_p99,
        "replans_timed": latencies.len(),
        "roadmap": loaded.roadmap.as_ref().map(|m| serde_json::json!({"nodes": m.nodes.len(), "edges": m.edges.len()})),
        "sensors": loaded.sites.len(),
        "settings": loaded.settings,
        "episodes_detail": rows,
    });
    if let Some(dir) = &a.out {
        let f = dir.join("summary.json");
        std::fs::write(&f, serde_json::to_string_pretty(&summary)?)
            .with_context(|| format!("writing {}", f.display()))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
        return Ok(());
    }
    for r in &rows {
        let cert = match (r.certified, r.t_star_s) {
            (Some(true), Some(t)) => format!(", certified (T* {t:.2} s)"),
            (Some(false), _) => ", not certified".to_string(),
            _ => String::new(),
        };
        println!(
            "seed {}: {:?} ({} of {} targets) T = {:.2} s (compute {:.4} s + execution {:.2} s), replans {}, stops {}, evasions {}, min clearance {:.3} m{}{cert}",
            r.seed,
            r.outcome,
            r.targets_reached,
            r.targets,
            r.t_total_s,
            r.compute_s,
            r.execution_s,
            r.replans,
            r.stops,
            r.evasions,
            r.min_clearance_m,
            r.contact
                .as_ref()
                .map(|c| format!(", contact {c} at {:.3} s ({:?})", c.t_s, c.fault))
                .unwrap_or_default()
        );
    }
    let n = rows.len();
    let opt = |x: Option<f64>, p: usize| x.map_or("—".to_string(), |v| format!("{v:.p$}"));
    println!(
        "{n} episodes: {} success ({:.1}%, 95% CI {:.1}–{:.1}%), {} collision ({} with arm_2 moving), {} timeout{}; T {} s mean over successes; replans {:.2}/episode, latency p50 {} µs, p99 {} µs",
        s.success,
        100.0 * s.success_ratio,
        100.0 * s.success_ci95.0,
        100.0 * s.success_ci95.1,
        s.collision,
        s.collision_arm2_moving,
        s.timeout,
        if a.no_certify { String::new() } else { format!("; {certified} certified") },
        opt(s.t_total_s, 2),
        s.replans_per_episode,
        opt(s.replan_us_p50, 0),
        opt(s.replan_us_p99, 0),
    );
    Ok(())
}
