//! `sera bench table1`: the paper's Table 1 — every method on the same seeded scenarios,
//! modes A and B, arm_1 scripted / random / adversarial — with our measured T and success
//! ratio beside the paper's published numbers.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use rayon::prelude::*;
use sera_graph::Roadmap;
use sera_sensors::UltrasonicModel;
use sera_sim::{generate, run_episode, Behaviour, DrrtSettings, Mode, Outcome, SeraSettings};
use serde::{Deserialize, Serialize};

use crate::run_cmd::{quantile, wilson};

/// `sera bench table1`.
#[derive(Debug, Args)]
pub struct Table1Args {
    /// Model directory (the scene and the latent map of the plots).
    #[arg(long)]
    pub model: PathBuf,
    /// Graph directory (SERA's latent roadmap).
    #[arg(long)]
    pub graph: PathBuf,
    /// Episodes per method, mode and arm_1 behaviour.
    #[arg(long, default_value_t = 20)]
    pub trials: u64,
    /// First seed (episode seeds are seed, seed+1, …; the same for every method).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Where `table1.md`, `table1.json` and the plots go.
    #[arg(long, default_value = "table1")]
    pub out: PathBuf,
    /// Methods, comma-separated: sera, drrt, mpnet (needs `--mpnet`), sera-joint (the
    /// ablation: SERA's replanning on a joint-space roadmap of the same size, no VAE),
    /// oracle (SERA told arm_1's true link boxes instead of its sensors). Default: all,
    /// mpnet only when `--mpnet` is given.
    #[arg(long)]
    pub methods: Option<String>,
    /// MPNet's networks (from `sera train-mpnet`).
    #[arg(long)]
    pub mpnet: Option<PathBuf>,
    /// Worker threads (episodes run in parallel; default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Do not run anything: re-render `table1.md` and the plots of `--out` from its
    /// `table1.json`.
    #[arg(long)]
    pub render: bool,
}

/// One episode of the table.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Row {
    /// Method.
    pub method: String,
    /// Mode.
    pub mode: String,
    /// arm_1 behaviour.
    pub behaviour: String,
    /// Seed.
    pub seed: u64,
    /// Outcome.
    pub outcome: Outcome,
    /// Targets reached.
    pub targets_reached: usize,
    /// T (s).
    pub total_s: f64,
    /// Compute part (s).
    pub compute_s: f64,
    /// Execution part (s).
    pub execution_s: f64,
    /// Smallest true clearance (m, at 50 ms samples and at a contact).
    #[serde(deserialize_with = "nan_if_null")]
    pub min_clearance_m: f64,
    /// Replans.
    pub replans: usize,
    /// Replanning latencies (µs).
    pub replan_us: Vec<f64>,
}

/// JSON has no NaN/infinity (serde_json writes null): read null back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// One (method, mode) cell of the table.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// Method.
    pub method: String,
    /// Mode.
    pub mode: String,
    /// Episodes.
    pub episodes: usize,
    /// Success ratio.
    pub success_ratio: f64,
    /// Its Wilson 95% interval.
    pub success_ci95: (f64, f64),
    /// Collision share.
    pub collision_ratio: f64,
    /// Timeout share.
    pub timeout_ratio: f64,
    /// Mean T over successes (s).
    pub total_s: f64,
    /// Its compute part (s).
    pub compute_s: f64,
    /// Its execution part (s).
    pub execution_s: f64,
    /// Replans per episode.
    pub replans_per_episode: f64,
    /// Replanning latency p50 (µs).
    pub replan_us_p50: f64,
    /// Replanning latency p99 (µs).
    pub replan_us_p99: f64,
}

/// The paper's Table 1 (T in s, SR in %): method, T A, T B, SR A, SR B.
pub const PAPER: [(&str, f64, f64, f64, f64); 3] = [
    ("SERA", 5.3, 9.1, 99.6, 95.3),
    ("DynamicRRT*", 52.6, 68.1, 79.3, 66.7),
    ("MPNet", 22.6, 25.4, 85.1, 82.5),
];

fn label(method: &str) -> &'static str {
    match method {
        "sera" => "SERA (sera)",
        "drrt" => "Dynamic RRT* (sera)",
        "mpnet" => "MPNet (sera)",
        "sera-joint" => "ablation: SERA on a joint-space roadmap, no VAE",
        "oracle" => "oracle: SERA told arm_1's true geometry (meant as an upper bound)",
        _ => "?",
    }
}

/// Aggregates rows into cells.
pub fn cells(rows: &[Row], methods: &[String]) -> Vec<Cell> {
    let mut out = Vec::new();
    for m in methods {
        for mode in ["A", "B"] {
            let r: Vec<&Row> = rows
                .iter()
                .filter(|r| &r.method == m && r.mode == mode)
                .collect();
            let n = r.len();
            let count = |o: Outcome| r.iter().filter(|x| x.outcome == o).count();
            let ok = count(Outcome::Success);
            let succ: Vec<&&Row> = r.iter().filter(|x| x.outcome == Outcome::Success).collect();
            let mean = |f: &dyn Fn(&Row) -> f64| {
                if succ.is_empty() {
                    f64::NAN
                } else {
                    succ.iter().map(|x| f(x)).sum::<f64>() / succ.len() as f64
                }
            };
            let lat: Vec<f64> = r.iter().flat_map(|x| x.replan_us.iter().copied()).collect();
            out.push(Cell {
                method: m.clone(),
                mode: mode.into(),
                episodes: n,
                success_ratio: ok as f64 / n.max(1) as f64,
                success_ci95: wilson(ok, n),
                collision_ratio: count(Outcome::Collision) as f64 / n.max(1) as f64,
                timeout_ratio: count(Outcome::Timeout) as f64 / n.max(1) as f64,
                total_s: mean(&|x| x.total_s),
                compute_s: mean(&|x| x.compute_s),
                execution_s: mean(&|x| x.execution_s),
                replans_per_episode: r.iter().map(|x| x.replans as f64).sum::<f64>()
                    / n.max(1) as f64,
                replan_us_p50: quantile(&lat, 0.5),
                replan_us_p99: quantile(&lat, 0.99),
            });
        }
    }
    out
}

/// The markdown of the table: the paper's layout, then the details.
pub fn markdown(cells: &[Cell], rows: &[Row], methods: &[String], trials: u64) -> String {
    use std::fmt::Write as _;
    let get = |m: &str, mode: &str| cells.iter().find(|c| c.method == m && c.mode == mode);
    let t = |c: Option<&Cell>| match c {
        Some(c) if c.total_s.is_finite() => format!("{:.1}", c.total_s),
        _ => "—".into(),
    };
    let sr = |c: Option<&Cell>| match c {
        Some(c) => format!(
            "{:.1} ({:.1}–{:.1})",
            100.0 * c.success_ratio,
            100.0 * c.success_ci95.0,
            100.0 * c.success_ci95.1
        ),
        None => "—".into(),
    };
    let mut s = String::new();
    let _ = writeln!(s, "# Table 1, regenerated\n");
    let _ = writeln!(
        s,
        "{trials} episodes per method, mode and arm_1 behaviour (scripted, random, adversarial; the same seeds for every method). T = compute + simulated execution, mean over successful episodes; SR with its Wilson 95% interval. Rows marked *paper* are the published numbers (Dastider & Lin, Table 1), not measured here.\n"
    );
    let _ = writeln!(s, "| Method | T (s) A | T (s) B | SR (%) A | SR (%) B |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for m in methods {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            label(m),
            t(get(m, "A")),
            t(get(m, "B")),
            sr(get(m, "A")),
            sr(get(m, "B"))
        );
    }
    if !methods.iter().any(|m| m == "mpnet") {
        let _ = writeln!(
            s,
            "| MPNet (sera) | not run (no `--mpnet`: train one with `sera train-mpnet`) | | | |"
        );
    }
    for (name, ta, tb, sa, sb) in PAPER {
        let _ = writeln!(s, "| *paper:* {name} | {ta} | {tb} | {sa} | {sb} |");
    }
    let _ = writeln!(s, "\n## Details\n");
    let _ = writeln!(
        s,
        "| Method | mode | episodes | SR % | collision % | timeout % | T s | compute s | execution s | replans/episode | replan p50 µs | replan p99 µs |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for c in cells {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.1} | {:.1} | {:.1} | {} | {:.3} | {:.2} | {:.2} | {:.0} | {:.0} |",
            label(&c.method),
            c.mode,
            c.episodes,
            100.0 * c.success_ratio,
            100.0 * c.collision_ratio,
            100.0 * c.timeout_ratio,
            t(Some(c)),
            c.compute_s,
            c.execution_s,
            c.replans_per_episode,
            c.replan_us_p50,
            c.replan_us_p99
        );
    }
    let _ = writeln!(s, "\n## Success ratio by arm_1 behaviour\n");
    let _ = writeln!(s, "| Method | mode | scripted | random | adversarial |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for m in methods {
        for mode in ["A", "B"] {
            let by = |b: &str| {
                let r: Vec<&Row> = rows
                    .iter()
                    .filter(|r| &r.method == m && r.mode == mode && r.behaviour == b)
                    .collect();
                let ok = r.iter().filter(|x| x.outcome == Outcome::Success).count();
                let col = r.iter().filter(|x| x.outcome == Outcome::Collision).count();
                format!(
                    "{:.0}% ({ok}/{}; {col} collisions)",
                    100.0 * ok as f64 / r.len().max(1) as f64,
                    r.len()
                )
            };
            let _ = writeln!(
                s,
                "| {} | {mode} | {} | {} | {} |",
                label(m),
                by("scripted"),
                by("random"),
                by("adversarial")
            );
        }
    }
    s
}

/// Re-renders `table1.md` and the plots from `table1.json`.
fn render(a: &Table1Args) -> Result<()> {
    let f = a.out.join("table1.json");
    let v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&f).with_context(|| format!("reading {}", f.display()))?,
    )
    .with_context(|| format!("parsing {}", f.display()))?;
    let rows: Vec<Row> = serde_json::from_value(v["episodes"].clone())
        .with_context(|| format!("{}: field 'episodes'", f.display()))?;
    let methods: Vec<String> = serde_json::from_value(v["methods"].clone())
        .with_context(|| format!("{}: field 'methods'", f.display()))?;
    let trials = v["trials_per_cell"].as_u64().unwrap_or(0);
    let cells = cells(&rows, &methods);
    let md = markdown(&cells, &rows, &methods, trials);
    std::fs::write(a.out.join("table1.md"), &md)
        .with_context(|| format!("writing {}", a.out.join("table1.md").display()))?;
    crate::plots::table1(&a.out, &cells, &rows, &methods)?;
    print!("{md}");
    Ok(())
}

/// Runs the table.
pub fn run(a: &Table1Args) -> Result<()> {
    if a.render {
        return render(a);
    }
    let (_, card) =
        sera_vae::load(&a.model).with_context(|| format!("loading model {}", a.model.display()))?;
    let scene = crate::graph_cmd::scene_of(&card)?;
    let roadmap = Roadmap::load(&a.graph.join("roadmap.safetensors"))?;
    let default = if a.mpnet.is_some() {
        "sera,drrt,mpnet,sera-joint,oracle"
    } else {
        "sera,drrt,sera-joint,oracle"
    };
    let methods: Vec<String> = a
        .methods
        .as_deref()
        .unwrap_or(default)
        .split(',')
        .map(|m| m.trim().to_string())
        .collect();
    for m in &methods {
        anyhow::ensure!(
            ["sera", "drrt", "mpnet", "sera-joint", "oracle"].contains(&m.as_str()),
            "--methods: unknown method '{m}' (sera, drrt, mpnet, sera-joint, oracle)"
        );
    }
    let mpnet = crate::run_cmd::load_mpnet(a.mpnet.as_ref())?;
    anyhow::ensure!(
        mpnet.is_some() || !methods.iter().any(|m| m == "mpnet"),
        "--methods includes mpnet: give its networks with --mpnet DIR (from `sera train-mpnet`)"
    );
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()?;
    // The ablation's roadmap: random joint-space nodes, as many as the latent roadmap has.
    let joint_map = if methods.iter().any(|m| m == "sera-joint") {
        let map = pool.install(|| {
            sera_graph::roadmap::joint_space_roadmap_of_size(
                &scene,
                1,
                roadmap.nodes.len(),
                8,
                a.seed,
            )
        })?;
        eprintln!(
            "ablation roadmap: {} joint-space nodes, {} edges (latent roadmap: {} nodes, {} edges)",
            map.nodes.len(),
            map.edges.len(),
            roadmap.nodes.len(),
            roadmap.edges.len()
        );
        Some(map)
    } else {
        None
    };
    let sites = crate::run_cmd::load_sites(&scene, None)?;
    let model = UltrasonicModel::default();
    let settings = SeraSettings::default();
    let mut jobs = Vec::new();
    for m in &methods {
        for mode in [Mode::A, Mode::B] {
            for b in [
                Behaviour::Scripted,
                Behaviour::Random,
                Behaviour::Adversarial,
            ] {
                for seed in a.seed..a.seed + a.trials {
                    jobs.push((m.clone(), mode, b, seed));
                }
            }
        }
    }
    let progress = crate::dataset_cmd::Progress::new("episodes");
    let done = std::sync::atomic::AtomicU64::new(0);
    let total = jobs.len() as u64;
    let t0 = std::time::Instant::now();
    let rows: Vec<Result<Row>> = pool.install(|| {
        jobs.par_iter()
            .map(|(m, mode, b, seed)| -> Result<Row> {
                let sc = generate(&scene, *seed, *mode, *b);
                anyhow::ensure!(!sc.arm2_targets.is_empty(), "seed {seed}: no target");
                // The ablation is SERA's controller on the joint-space roadmap.
                let (name, map) = match (m.as_str(), &joint_map) {
                    ("sera-joint", Some(j)) => ("sera", j),
                    _ => (m.as_str(), &roadmap),
                };
                let models = crate::run_cmd::Models {
                    roadmap: map,
                    mpnet: mpnet.as_ref(),
                };
                let mut c = crate::run_cmd::controller(
                    name, &scene, models, &sites, &model, &settings, *seed,
                )?;
                let r = run_episode(&scene, &sc, &sites, &model, c.as_mut(), 10);
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                progress.update(n, total);
                Ok(Row {
                    method: m.clone(),
                    mode: format!("{mode:?}"),
                    behaviour: format!("{b:?}").to_lowercase(),
                    seed: *seed,
                    outcome: r.outcome,
                    targets_reached: r.targets_reached,
                    total_s: r.total_s,
                    compute_s: r.compute_s,
                    execution_s: r.execution_s,
                    min_clearance_m: r.min_clearance_m,
                    replans: r.stats.replans,
                    replan_us: r
                        .stats
                        .replan_ns
                        .iter()
                        .map(|&ns| ns as f64 / 1e3)
                        .collect(),
                })
            })
            .collect()
    });
    progress.finish();
    let rows: Vec<Row> = rows.into_iter().collect::<Result<_>>()?;
    let cells = cells(&rows, &methods);
    let md = markdown(&cells, &rows, &methods, a.trials);
    std::fs::write(a.out.join("table1.md"), &md)
        .with_context(|| format!("writing {}", a.out.join("table1.md").display()))?;
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_default();
    let json = serde_json::json!({
        "trials_per_cell": a.trials,
        "first_seed": a.seed,
        "methods": methods,
        "behaviours": ["scripted", "random", "adversarial"],
        "modes": ["A", "B"],
        "wall_s": t0.elapsed().as_secs_f64(),
        "machine": {
            "cpu": cpu,
            "threads": pool.current_num_threads(),
        },
        "configuration": {
            "controller": settings,
            "drrt": DrrtSettings::default(),
            "sensor_model": model,
            "sensors": sites.len(),
            "roadmap": {"nodes": roadmap.nodes.len(), "edges": roadmap.edges.len()},
            "joint_space_roadmap": joint_map.as_ref().map(|m| serde_json::json!({"nodes": m.nodes.len(), "edges": m.edges.len()})),
            "model": a.model,
            "graph": a.graph,
        },
        "paper": PAPER.iter().map(|(n, ta, tb, sa, sb)| serde_json::json!({"method": n, "T_A_s": ta, "T_B_s": tb, "SR_A_percent": sa, "SR_B_percent": sb})).collect::<Vec<_>>(),
        "cells": cells,
        "episodes": rows,
    });
    std::fs::write(
        a.out.join("table1.json"),
        serde_json::to_string_pretty(&json)?,
    )
    .with_context(|| format!("writing {}", a.out.join("table1.json").display()))?;
    crate::plots::table1(&a.out, &cells, &rows, &methods)?;
    print!("{md}");
    eprintln!(
        "{} episodes in {:.0} s -> {}/table1.md, table1.json, sr.png, t.png",
        rows.len(),
        t0.elapsed().as_secs_f64(),
        a.out.display()
    );
    Ok(())
}
