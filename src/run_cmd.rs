//! `sera run`: closed-loop episodes of SERA's controller against arm_1.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use sera_graph::Roadmap;
use sera_scene::Scene;
use sera_sensors::{face_centre_sites, SensorSite, SiteRecord, UltrasonicModel};
use sera_sim::{generate, run_episode, Behaviour, Mode, Outcome, SeraController, SeraSettings};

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
    /// Chases arm_2's end effector.
    Adversarial,
    /// Does not move.
    Still,
}

/// `sera run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Model directory (for the scene).
    #[arg(long)]
    model: PathBuf,
    /// Graph directory (from `sera build-graph`).
    #[arg(long)]
    graph: PathBuf,
    /// Sensors file (from `sera place-sensors`); default: one sensor at the centre of every
    /// face of arm_2's links.
    #[arg(long)]
    sensors: Option<PathBuf>,
    /// Sensor layout when no `--sensors` file is given: `faces` (one per face of arm_2's
    /// link boxes, 42), `grid3` (a 3 × 3 grid on every face, 378), `grid2` (2 × 2, 168).
    #[arg(long, default_value = "faces")]
    layout: String,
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
    /// Planner of arm_2: `sera` (the latent roadmap), `drrt` (the Dynamic RRT* baseline,
    /// same sensors and governor; `--graph` then only serves the latent plot), `mpnet` (the
    /// MPNet baseline, with `--mpnet`) or `oracle` (SERA told arm_1's
    /// true link boxes instead of its sensors: an upper bound, labelled as such).
    #[arg(long, default_value = "sera")]
    method: String,
    /// MPNet's networks (from `sera train-mpnet`), for `--method mpnet`.
    #[arg(long)]
    mpnet: Option<PathBuf>,
    /// Ignore the sensors (blind ablation).
    #[arg(long)]
    blind: bool,
    /// Controller settings (JSON object with any of `SeraSettings`' fields).
    #[arg(long)]
    settings: Option<PathBuf>,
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

/// Loads sensor sites: a `sensors.json` or the face-centre default.
pub fn load_sites(scene: &Scene, path: Option<&PathBuf>) -> Result<Vec<SensorSite>> {
    match path {
        Some(p) => {
            let v: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            )
            .with_context(|| format!("parsing {}", p.display()))?;
            let recs: Vec<SiteRecord> = serde_json::from_value(v["sensors"].clone())
                .with_context(|| format!("{}: field 'sensors'", p.display()))?;
            recs.iter()
                .map(|r| SensorSite::from_record(scene, r).map_err(anyhow::Error::msg))
                .collect()
        }
        None => Ok(face_centre_sites(scene, 1)),
    }
}

/// Wilson score interval (95%) of `k` successes in `n`.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, n, p) = (1.96f64, n as f64, k as f64 / n as f64);
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * ((p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt()) / d;
    ((c - h).max(0.0), (c + h).min(1.0))
}

/// The `p`-quantile (nearest rank) of `v`; 0 when empty.
pub fn quantile(v: &[f64], p: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        0.0
    } else {
        v[((v.len() - 1) as f64 * p).round() as usize]
    }
}

/// One episode's line of the summary.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EpisodeRow {
    /// Seed.
    pub seed: u64,
    /// Outcome.
    pub outcome: Outcome,
    /// Targets reached / of.
    pub targets_reached: usize,
    /// Targets.
    pub targets: usize,
    /// T (s).
    pub total_s: f64,
    /// Compute part (s).
    pub compute_s: f64,
    /// Execution part (s).
    pub execution_s: f64,
    /// Replans.
    pub replans: usize,
    /// Protective stops.
    pub stops: usize,
    /// Evasions.
    pub evasions: usize,
    /// Smallest true clearance (m).
    pub min_clearance_m: f64,
    /// Contact, for collisions.
    pub contact: Option<String>,
}

/// Writes an episode's trace as CSV (one row per logged instant).
fn write_trace_csv(path: &std::path::Path, r: &sera_sim::EpisodeResult) -> Result<()> {
    use std::fmt::Write as _;
    let mut s = String::from("t_s");
    for arm in ["arm_1", "arm_2"] {
        for j in 1..=6 {
            let _ = write!(s, ",{arm}_joint{j}");
        }
    }
    s.push_str(",clearance_m,sensed_distance_m,safety_m,speed_scale,stopped,evading,echoes,obstacles,replans,target\n");
    for row in &r.trace {
        let _ = write!(s, "{}", row.t);
        for v in row.q1.iter().chain(&row.q2) {
            let _ = write!(s, ",{v}");
        }
        let tl = &row.telemetry;
        let sensed = if tl.sensed_distance_m.is_finite() {
            tl.sensed_distance_m.to_string()
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            ",{},{sensed},{},{},{},{},{},{},{},{}",
            row.clearance_m,
            tl.safety_m,
            tl.speed_scale,
            u8::from(tl.stopped),
            u8::from(tl.evading),
            row.echoes,
            row.obstacles,
            row.replans,
            row.target
        );
    }
    std::fs::write(path, s).with_context(|| format!("writing {}", path.display()))
}

/// The planners' models: the roadmap SERA plans on, MPNet's networks when loaded.
#[derive(Debug, Clone, Copy)]
pub struct Models<'a> {
    /// SERA's roadmap.
    pub roadmap: &'a Roadmap,
    /// MPNet's networks (`--mpnet DIR`).
    pub mpnet: Option<&'a sera_mpnet::Mpnet>,
}

/// Loads MPNet's networks from `dir` when given.
pub fn load_mpnet(dir: Option<&PathBuf>) -> Result<Option<sera_mpnet::Mpnet>> {
    dir.map(|d| {
        sera_mpnet::io::load(d)
            .map(|(net, _)| net)
            .with_context(|| format!("loading MPNet model {}", d.display()))
    })
    .transpose()
}

/// A controller of arm_2 by name: `sera` (on the roadmap), `oracle` (SERA told arm_1's true
/// geometry), `drrt` (the Dynamic RRT* baseline) or `mpnet` (the MPNet baseline; needs its
/// networks); the baselines are seeded by the episode's `seed`.
///
/// # Errors
/// An unknown name, `mpnet` without networks, or an arm the scene lacks.
pub fn controller<'a>(
    method: &str,
    scene: &Scene,
    models: Models<'a>,
    sites: &[SensorSite],
    model: &UltrasonicModel,
    settings: &SeraSettings,
    seed: u64,
) -> Result<Box<dyn sera_sim::Controller + 'a>> {
    let roadmap = models.roadmap;
    Ok(match method {
        "sera" | "oracle" => Box::new(SeraController::new(
            scene,
            roadmap,
            sites.to_vec(),
            model.clone(),
            SeraSettings {
                oracle: method == "oracle",
                ..settings.clone()
            },
        )?),
        "drrt" => Box::new(
            sera_sim::DynamicRrtStar::new(
                scene,
                1,
                sites.to_vec(),
                model.clone(),
                settings.clone(),
                sera_sim::DrrtSettings {
                    seed,
                    ..Default::default()
                },
            )
            .map_err(anyhow::Error::msg)?,
        ),
        "mpnet" => {
            let net = models.mpnet.context(
                "method mpnet needs its networks: --mpnet DIR (from `sera train-mpnet`)",
            )?;
            Box::new(
                sera_sim::MpnetController::new(
                    scene,
                    net,
                    sites.to_vec(),
                    model.clone(),
                    settings.clone(),
                    seed,
                )
                .map_err(anyhow::Error::msg)?,
            )
        }
        other => anyhow::bail!("--method {other}: unknown planner (sera, drrt, mpnet, oracle)"),
    })
}

/// `sera run`.
pub fn run(a: &RunArgs) -> Result<()> {
    use rayon::prelude::*;
    let (vae, card) =
        sera_vae::load(&a.model).with_context(|| format!("loading model {}", a.model.display()))?;
    let scene = crate::graph_cmd::scene_of(&card)?;
    let roadmap = Roadmap::load(&a.graph.join("roadmap.safetensors"))?;
    let mpnet = load_mpnet(a.mpnet.as_ref())?;
    let sites = match (&a.sensors, a.layout.as_str()) {
        (Some(_), _) | (None, "faces") => load_sites(&scene, a.sensors.as_ref())?,
        (None, "grid2" | "grid3") => sera_sensors::placement::candidates(
            &scene,
            1,
            &sera_sensors::PlacementSettings {
                grid: if a.layout == "grid2" { 2 } else { 3 },
                tilt_deg: 0.0,
                ..Default::default()
            },
        ),
        (None, other) => {
            anyhow::bail!("--layout {other}: unknown sensor layout (faces, grid2, grid3)")
        }
    };
    let model = UltrasonicModel::default();
    let mode = match a.mode {
        ModeArg::A => Mode::A,
        ModeArg::B => Mode::B,
    };
    let behaviour = match a.behaviour {
        BehaviourArg::Scripted => Behaviour::Scripted,
        BehaviourArg::Random => Behaviour::Random,
        BehaviourArg::Adversarial => Behaviour::Adversarial,
        BehaviourArg::Still => Behaviour::Still,
    };
    let mut settings: SeraSettings = match &a.settings {
        Some(p) => serde_json::from_str(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("{}: not a valid controller settings object", p.display()))?,
        None => SeraSettings::default(),
    };
    settings.blind |= a.blind;
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()?;
    let progress = crate::dataset_cmd::Progress::new("episodes");
    let done = std::sync::atomic::AtomicU64::new(0);
    let seeds: Vec<u64> = (a.seed..a.seed + a.episodes).collect();
    let results: Vec<Result<(EpisodeRow, Vec<u64>)>> = pool.install(|| {
        seeds
            .par_iter()
            .map(|&seed| -> Result<(EpisodeRow, Vec<u64>)> {
                let scenario = generate(&scene, seed, mode, behaviour);
                anyhow::ensure!(
                    !scenario.arm2_targets.is_empty(),
                    "seed {seed}: no reachable target for arm_2 was found"
                );
                let models = Models {
                    roadmap: &roadmap,
                    mpnet: mpnet.as_ref(),
                };
                let mut c = controller(&a.method, &scene, models, &sites, &model, &settings, seed)?;
                let r = run_episode(&scene, &scenario, &sites, &model, c.as_mut(), 10);
                if let Some(dir) = &a.out {
                    let f = dir.join(format!("episode_{seed}.json"));
                    std::fs::write(
                        &f,
                        serde_json::to_string(
                            &serde_json::json!({"scenario": scenario, "result": r}),
                        )?,
                    )
                    .with_context(|| format!("writing {}", f.display()))?;
                    write_trace_csv(&dir.join(format!("episode_{seed}.csv")), &r)?;
                    if seed < a.seed + a.plots {
                        if let Some(bx) = card.latent_box {
                            crate::plots::episode_latent(
                                &dir.join(format!("episode_{seed}_latent.png")),
                                &vae,
                                &roadmap,
                                bx,
                                &r,
                            )?;
                        }
                        crate::plots::episode_clearance(
                            &dir.join(format!("episode_{seed}_clearance.png")),
                            &r,
                        )?;
                    }
                }
                let row = EpisodeRow {
                    seed,
                    outcome: r.outcome,
                    targets_reached: r.targets_reached,
                    targets: scenario.arm2_targets.len(),
                    total_s: r.total_s,
                    compute_s: r.compute_s,
                    execution_s: r.execution_s,
                    replans: r.stats.replans,
                    stops: r.stats.stops,
                    evasions: r.stats.evasions,
                    min_clearance_m: r.min_clearance_m,
                    contact: r.contact.as_ref().map(|c| c.to_string()),
                };
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                progress.update(n, seeds.len() as u64);
                Ok((row, r.stats.replan_ns.clone()))
            })
            .collect()
    });
    progress.finish();
    let mut rows = Vec::new();
    let mut latencies = Vec::new();
    for r in results {
        let (row, lat) = r?;
        rows.push(row);
        latencies.extend(lat.into_iter().map(|ns| ns as f64 / 1e3));
    }
    let count = |o: Outcome| rows.iter().filter(|r| r.outcome == o).count();
    let (ok, coll, timeout) = (
        count(Outcome::Success),
        count(Outcome::Collision),
        count(Outcome::Timeout),
    );
    let n = rows.len();
    let (lo, hi) = wilson(ok, n);
    let succ: Vec<&EpisodeRow> = rows
        .iter()
        .filter(|r| r.outcome == Outcome::Success)
        .collect();
    let mean = |v: Vec<f64>| {
        if v.is_empty() {
            0.0
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let summary = serde_json::json!({
        "controller": if settings.blind { format!("{} (blind ablation)", a.method) } else { a.method.clone() },
        "mode": format!("{mode:?}"),
        "behaviour": format!("{behaviour:?}").to_lowercase(),
        "episodes": n,
        "first_seed": a.seed,
        "success": ok,
        "collision": coll,
        "timeout": timeout,
        "success_ratio": ok as f64 / n.max(1) as f64,
        "success_ratio_ci95": [lo, hi],
        "total_s_mean_success": mean(succ.iter().map(|r| r.total_s).collect()),
        "compute_s_mean_success": mean(succ.iter().map(|r| r.compute_s).collect()),
        "execution_s_mean_success": mean(succ.iter().map(|r| r.execution_s).collect()),
        "replans_per_episode": mean(rows.iter().map(|r| r.replans as f64).collect()),
        "stops_per_episode": mean(rows.iter().map(|r| r.stops as f64).collect()),
        "replan_latency_us_p50": quantile(&latencies, 0.5),
        "replan_latency_us_p99": quantile(&latencies, 0.99),
        "replans_timed": latencies.len(),
        "roadmap": {"nodes": roadmap.nodes.len(), "edges": roadmap.edges.len()},
        "sensors": sites.len(),
        "settings": settings,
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
        println!(
            "seed {}: {:?} ({} of {} targets) T = {:.2} s (compute {:.4} s + execution {:.2} s), replans {}, stops {}, evasions {}, min clearance {:.3} m{}",
            r.seed,
            r.outcome,
            r.targets_reached,
            r.targets,
            r.total_s,
            r.compute_s,
            r.execution_s,
            r.replans,
            r.stops,
            r.evasions,
            r.min_clearance_m,
            r.contact.as_ref().map(|c| format!(", contact {c}")).unwrap_or_default()
        );
    }
    println!(
        "{n} episodes: {ok} success ({:.1}%, 95% CI {:.1}–{:.1}%), {coll} collision, {timeout} timeout; T {:.2} s mean over successes; replans {:.2}/episode, latency p50 {:.0} µs, p99 {:.0} µs",
        100.0 * ok as f64 / n.max(1) as f64,
        100.0 * lo,
        100.0 * hi,
        summary["total_s_mean_success"].as_f64().unwrap_or(0.0),
        summary["replans_per_episode"].as_f64().unwrap_or(0.0),
        summary["replan_latency_us_p50"].as_f64().unwrap_or(0.0),
        summary["replan_latency_us_p99"].as_f64().unwrap_or(0.0),
    );
    Ok(())
}
