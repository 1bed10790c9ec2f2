//! `sera bench faults` as a step: the same certified scenarios run under every sensor-fault
//! condition of [`SensorFaults::CAMPAIGN`] (healthy, 10 % and 30 % dropouts, a silently
//! stuck sensor, noise bursts, a silently doubled period), one row per method and condition.
//!
//! The scenarios are drawn and certified once; each condition changes only what the
//! sensors report. The goal: no collision with arm_2 at fault in any condition.

use std::path::Path;

use sera_bench::load::Loaded;
use sera_bench::table::{Machine, Summary};
use sera_bench::{Episode, Experiment, Method};
use sera_sim::SensorFaults;
use serde::{Deserialize, Serialize};

use crate::error::{create_dir, write_json, Result};
use crate::progress::Progress;

/// One method under one condition.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Row {
    /// The condition.
    pub condition: SensorFaults,
    /// Its name.
    pub name: String,
    /// The method.
    pub method: Method,
    /// Its episodes' summary.
    pub summary: Summary,
}

/// The campaign: the experiment (its `faults` healthy), one row per condition and method,
/// and every episode, tagged with its condition.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Campaign {
    /// The scenarios and methods.
    pub experiment: Experiment,
    /// The rows, condition by condition.
    pub rows: Vec<Row>,
    /// Every episode (condition, record).
    pub episodes: Vec<(SensorFaults, Episode)>,
    /// Where it ran.
    pub machine: Machine,
    /// Wall-clock seconds.
    pub wall_s: f64,
}

/// Runs `exp` (its scenarios drawn and certified once) under each of `conditions`.
///
/// # Errors
/// The experiment's settings, or the runner's.
pub fn run(
    loaded: &Loaded,
    exp: &Experiment,
    conditions: &[SensorFaults],
    threads: Option<usize>,
    progress: &dyn Progress,
) -> Result<Campaign> {
    exp.validate()?;
    let pool = crate::pool(threads)?;
    let t0 = std::time::Instant::now();
    let update = |stage: &str, done: u64, total: u64| progress.update(stage, done, total);
    let drawn = pool.install(|| sera_bench::draw(&loaded.scene, exp, &update))?;
    let mut rows = Vec::new();
    let mut episodes = Vec::new();
    for &condition in conditions {
        let this = Experiment {
            faults: condition,
            ..exp.clone()
        };
        progress.note(&format!("sensor faults: {}", condition.name()));
        let label = format!("episodes ({})", condition.name());
        let update = |_: &str, done: u64, total: u64| progress.update(&label, done, total);
        let eps = pool.install(|| {
            sera_bench::run_drawn(
                &loaded.inputs(),
                &this,
                drawn.clone(),
                &update,
                &|_, _, _| Ok(()),
            )
        })?;
        for &method in &exp.methods {
            let mine: Vec<&Episode> = eps.iter().filter(|e| e.method == method).collect();
            rows.push(Row {
                condition,
                name: condition.name(),
                method,
                summary: Summary::of(&mine),
            });
        }
        episodes.extend(eps.into_iter().map(|e| (condition, e)));
    }
    Ok(Campaign {
        experiment: exp.clone(),
        rows,
        episodes,
        machine: Machine::here(pool.current_num_threads()),
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

impl Campaign {
    /// Collisions with arm_2 at fault, over every condition and method.
    pub fn arm2_at_fault(&self) -> usize {
        self.rows
            .iter()
            .map(|r| r.summary.collision_arm2_moving)
            .sum()
    }

    /// The table as markdown.
    pub fn markdown(&self) -> String {
        let e = &self.experiment;
        let mut s = format!(
            "# Sensor-fault campaign\n\nSeeds {}..{} per mode ({}) and arm_1 behaviour ({}); the same certified scenarios under every condition.\n\n",
            e.first_seed,
            e.first_seed + e.trials,
            e.modes.iter().map(|m| format!("{m:?}")).collect::<Vec<_>>().join(", "),
            e.behaviours.iter().map(|b| format!("{b:?}").to_lowercase()).collect::<Vec<_>>().join(", "),
        );
        s.push_str("| condition | method | episodes | SR % | collisions, arm_2 at fault | arm_1 into stopped arm_2 | timeouts | T s (successes) |\n|---|---|---|---|---|---|---|---|\n");
        for r in &self.rows {
            let m = &r.summary;
            s.push_str(&format!(
                "| {} | {} | {} | {:.1} | {} | {} | {} | {} |\n",
                r.name,
                r.method.name(),
                m.episodes,
                100.0 * m.success_ratio,
                m.collision_arm2_moving,
                m.collision_arm1_into_stopped_arm2,
                m.timeout,
                m.t_total_s.map_or("—".into(), |t| format!("{t:.2}")),
            ));
        }
        s.push_str(&format!(
            "\n{} collision(s) with arm_2 at fault in all.\n",
            self.arm2_at_fault()
        ));
        s
    }

    /// Writes `faults.json` and `faults.md` into `out`.
    ///
    /// # Errors
    /// The directory or a file cannot be written.
    pub fn write(&self, out: &Path) -> Result<()> {
        create_dir(out)?;
        write_json(&out.join("faults.json"), self)?;
        crate::error::write_atomic(&out.join("faults.md"), self.markdown().as_bytes())
    }
}
