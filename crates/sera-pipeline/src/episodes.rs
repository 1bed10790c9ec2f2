//! `sera run` as a step: closed-loop episodes of one method through `sera-bench`'s runner
//! (the one Table 1 uses: the same scenarios, certificates and records), each episode's
//! files and figures, and `summary.json`.

use std::path::PathBuf;

use sera_bench::load::Loaded;
use sera_bench::table::Summary;
use sera_bench::{Episode, Experiment};
use sera_sim::{EpisodeResult, Scenario};

use crate::error::{create_dir, write_json, PipelineError, Result};
use crate::progress::Progress;
use sera_robot::chain;

/// Runs `exp` on `loaded` (on the current rayon pool), reporting each stage's progress;
/// `on_episode` sees every finished episode (and may write its files).
///
/// # Errors
/// The runner's, or `on_episode`'s.
pub fn run_experiment(
    loaded: &Loaded,
    exp: &Experiment,
    progress: &dyn Progress,
    on_episode: &(dyn Fn(&Scenario, &EpisodeResult, &Episode) -> Result<()> + Sync),
) -> Result<Vec<Episode>> {
    let callback = |sc: &Scenario, r: &EpisodeResult, e: &Episode| {
        on_episode(sc, r, e).map_err(|err| sera_bench::BenchError::Invalid(chain(&err)))
    };
    let update = |stage: &str, done: u64, total: u64| progress.update(stage, done, total);
    Ok(sera_bench::run(&loaded.inputs(), exp, &update, &callback)?)
}

/// `sera run`'s episodes: one method, one mode, one behaviour.
#[derive(Debug)]
pub struct RunRequest<'l> {
    /// The scene, sensors, roadmaps and settings.
    pub loaded: &'l Loaded,
    /// The episodes (one method, mode and behaviour).
    pub exp: Experiment,
    /// Where each episode's trace (JSON + CSV), figures and `summary.json` go.
    pub out: Option<PathBuf>,
    /// Figures for the first this many episodes.
    pub plots: u64,
    /// Worker threads (all cores when `None`).
    pub threads: Option<usize>,
}

/// What [`run`] did.
#[derive(Debug)]
pub struct Ran {
    /// Every episode's record.
    pub episodes: Vec<Episode>,
    /// `summary.json`.
    pub summary: serde_json::Value,
    /// The figures of the episodes, with their counts.
    pub stats: Summary,
    /// Scenarios certified (`None` without certification).
    pub certified: Option<usize>,
}

/// Writes episode `sc`'s files into `dir`, with its figures when `plot`.
fn write_episode(
    loaded: &Loaded,
    dir: &std::path::Path,
    sc: &Scenario,
    r: &EpisodeResult,
    e: &Episode,
    plot: bool,
) -> Result<()> {
    let seed = sc.seed;
    sera_bench::record::write_episode(dir, &loaded.scene, sc, r, e)?;
    if !plot {
        return Ok(());
    }
    // The episode on the latent plane, when the roadmap has one (a decoded or joint-space
    // roadmap's latents are NaN).
    let planar = loaded.roadmap.as_ref().filter(|m| {
        m.nodes
            .iter()
            .all(|n| n.latent.iter().all(|x| x.is_finite()))
    });
    if let (Some(bx), Some(map)) = (loaded.card.latent_box, planar) {
        let f = dir.join(format!("episode_{seed}_latent.png"));
        sera_plot::latent::episode(&f, &loaded.vae, map, bx, r)?;
    }
    sera_plot::episode::clearance(&dir.join(format!("episode_{seed}_clearance.png")), r)?;
    Ok(())
}

/// Runs the episodes of `req`, writing their files as they finish.
///
/// # Errors
/// A method that cannot run the behaviour, the runner's, or the outputs.
pub fn run(req: &RunRequest, progress: &dyn Progress) -> Result<Ran> {
    let (loaded, exp) = (req.loaded, &req.exp);
    let (method, mode, behaviour) = match (&exp.methods[..], &exp.modes[..], &exp.behaviours[..]) {
        ([m], [mo], [b]) => (*m, *mo, *b),
        _ => {
            return Err(PipelineError::Invalid(
                "sera run takes one method, one mode and one behaviour".into(),
            ))
        }
    };
    if !method.runs_in(behaviour) {
        return Err(PipelineError::Invalid(
            "--method omniscient cannot run an adversarial arm_1: it reacts to arm_2, so its motion cannot be known in advance".into(),
        ));
    }
    if let Some(dir) = &req.out {
        create_dir(dir)?;
    }
    let pool = crate::pool(req.threads)?;
    let write = |sc: &Scenario, r: &EpisodeResult, e: &Episode| -> Result<()> {
        match &req.out {
            Some(dir) => write_episode(loaded, dir, sc, r, e, sc.seed < exp.first_seed + req.plots),
            None => Ok(()),
        }
    };
    let rows = pool.install(|| run_experiment(loaded, exp, progress, &write))?;
    let all: Vec<&Episode> = rows.iter().collect();
    let s = Summary::of(&all);
    let latencies = rows.iter().map(|r| r.replan_us.len()).sum::<usize>();
    let certified = exp
        .certify
        .then(|| rows.iter().filter(|r| r.certified == Some(true)).count());
    let blind = loaded.settings.separation.blind;
    let summary = serde_json::json!({
        "controller": if blind { format!("{} (blind ablation)", method.name()) } else { method.name().to_string() },
        "mode": mode,
        "behaviour": behaviour,
        "episodes": rows.len(),
        "first_seed": exp.first_seed,
        "time_limit_s": exp.time_limit_s,
        "success": s.success,
        "collision": s.collision,
        "collision_arm2_moving": s.collision_arm2_moving,
        "collision_arm1_into_stopped_arm2": s.collision_arm1_into_stopped_arm2,
        "timeout": s.timeout,
        "certified": certified,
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
        "replans_timed": latencies,
        "roadmap": loaded.roadmap.as_ref().map(|m| serde_json::json!({"nodes": m.nodes.len(), "edges": m.edges.len()})),
        "sensors": loaded.sites.len(),
        "settings": loaded.settings,
        "perception": loaded.perception,
        "episodes_detail": rows,
    });
    if let Some(dir) = &req.out {
        write_json(&dir.join("summary.json"), &summary)?;
    }
    Ok(Ran {
        episodes: rows,
        summary,
        stats: s,
        certified,
    })
}

impl std::fmt::Display for Ran {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for r in &self.episodes {
            let cert = match (r.certified, r.t_star_s) {
                (Some(true), Some(t)) => format!(", certified (T* {t:.2} s)"),
                (Some(false), _) => ", not certified".to_string(),
                _ => String::new(),
            };
            let contact = r
                .contact
                .as_ref()
                .map(|c| format!(", contact {c} at {:.3} s ({:?})", c.t_s, c.fault))
                .unwrap_or_default();
            writeln!(
                f,
                "seed {}: {:?} ({} of {} targets) T = {:.2} s (compute {:.4} s + execution {:.2} s), replans {}, stops {}, evasions {}, min clearance {:.3} m{contact}{cert}",
                r.seed, r.outcome, r.targets_reached, r.targets, r.t_total_s, r.compute_s,
                r.execution_s, r.replans, r.stops, r.evasions, r.min_clearance_m,
            )?;
        }
        let s = &self.stats;
        let opt = |x: Option<f64>, p: usize| x.map_or("—".to_string(), |v| format!("{v:.p$}"));
        write!(
            f,
            "{} episodes: {} success ({:.1}%, 95% CI {:.1}–{:.1}%), {} collision ({} with arm_2 moving), {} timeout{}; T {} s mean over successes; replans {:.2}/episode, latency p50 {} µs, p99 {} µs",
            self.episodes.len(),
            s.success,
            100.0 * s.success_ratio,
            100.0 * s.success_ci95.0,
            100.0 * s.success_ci95.1,
            s.collision,
            s.collision_arm2_moving,
            s.timeout,
            self.certified.map(|c| format!("; {c} certified")).unwrap_or_default(),
            opt(s.t_total_s, 2),
            s.replans_per_episode,
            opt(s.replan_us_p50, 0),
            opt(s.replan_us_p99, 0),
        )
    }
}
