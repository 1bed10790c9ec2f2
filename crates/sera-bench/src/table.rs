//! Table 1: the paper's protocol over all episodes and over certified ones, collisions by
//! fault, the certified share of every cell, the adversarial stress table, and the
//! document `table1.json` that holds every episode record (and merges from shards).
//!
//! The paper's Table 1 is arm_1 creating occlusions on its own way: the headline columns
//! pool the **scripted** and **random** behaviours of each mode. The adversarial arm_1
//! reacts to arm_2 and is no part of the paper's protocol: it has its own table and is
//! never averaged into the headline.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use sera_sim::{Behaviour, Fault, Mode, Outcome};
use serde::{Deserialize, Serialize};

use crate::method::Method;
use crate::runner::{Episode, Experiment, Shard};
use crate::stats::{mean, quantile, wilson};
use crate::BenchError;

/// The paper's Table 1 (T in s, SR in %): method, T A, T B, SR A, SR B.
pub const PAPER: [(&str, f64, f64, f64, f64); 3] = [
    ("SERA", 5.3, 9.1, 99.6, 95.3),
    ("DynamicRRT*", 52.6, 68.1, 79.3, 66.7),
    ("MPNet", 22.6, 25.4, 85.1, 82.5),
];

/// Which episodes of a (method, mode) a cell pools.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scope {
    /// The paper's protocol: scripted and random, all episodes.
    Paper,
    /// The paper's protocol, certified episodes only.
    PaperCertified,
    /// One behaviour, all episodes.
    Behaviour(Behaviour),
}

/// What a group of episodes came to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Episodes.
    pub episodes: usize,
    /// Successes.
    pub success: usize,
    /// Collisions.
    pub collision: usize,
    /// … of them with arm_2 moving (its fault).
    pub collision_arm2_moving: usize,
    /// … of them arm_1 into a stopped arm_2.
    pub collision_arm1_into_stopped_arm2: usize,
    /// … of them where a sensor had heard the touching link of arm_1 in the 0.5 s before.
    pub collision_heard_before: usize,
    /// Timeouts.
    pub timeout: usize,
    /// Success ratio.
    pub success_ratio: f64,
    /// Its Wilson 95% interval.
    pub success_ci95: (f64, f64),
    /// Mean T over successes (s).
    pub t_total_s: Option<f64>,
    /// Mean compute part over successes (s).
    pub compute_s: Option<f64>,
    /// Mean execution part over successes (s).
    pub execution_s: Option<f64>,
    /// Median of T / T\* over successful certified episodes.
    pub t_over_t_star: Option<f64>,
    /// Successful certified episodes executed faster than T\*.
    pub beats_t_star: usize,
    /// Replans per episode.
    pub replans_per_episode: f64,
    /// Replanning latency p50 (µs).
    pub replan_us_p50: Option<f64>,
    /// Replanning latency p99 (µs).
    pub replan_us_p99: Option<f64>,
    /// Median over episodes of their slowest control cycle (µs).
    #[serde(default)]
    pub cycle_max_us_p50: Option<f64>,
    /// The slowest control cycle of any episode (µs).
    #[serde(default)]
    pub cycle_max_us: Option<f64>,
    /// The 99th percentile of the episodes' 99th-percentile cycle (µs).
    #[serde(default)]
    pub cycle_p99_us_p99: Option<f64>,
    /// Share of all control cycles that took longer than 1 ms.
    #[serde(default)]
    pub cycles_over_1ms: Option<f64>,
    /// The largest CPU time of any control cycle of any episode (µs; the cycle's own thread,
    /// [`sera_sim::CycleTimes`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cycle_cpu_max_us: Option<f64>,
    /// Share of all control cycles whose CPU time was over 1 ms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cycles_over_1ms_cpu: Option<f64>,
}

impl Summary {
    /// Summarises `eps`.
    pub fn of(eps: &[&Episode]) -> Self {
        let n = eps.len();
        let count = |o: Outcome| eps.iter().filter(|e| e.outcome == o).count();
        let faults = |f: Fault| eps.iter().filter(|e| e.fault == Some(f)).count();
        let succ: Vec<&&Episode> = eps
            .iter()
            .filter(|e| e.outcome == Outcome::Success)
            .collect();
        let over =
            |f: &dyn Fn(&Episode) -> f64| mean(&succ.iter().map(|e| f(e)).collect::<Vec<_>>());
        let ratios: Vec<f64> = succ
            .iter()
            .filter(|e| e.certified == Some(true))
            .filter_map(|e| e.t_star_s.map(|t| e.t_total_s / t))
            .collect();
        let lat: Vec<f64> = eps
            .iter()
            .flat_map(|e| e.replan_us.iter().copied())
            .collect();
        let ok = count(Outcome::Success);
        let timed: Vec<&sera_sim::CycleTimes> = eps
            .iter()
            .map(|e| &e.cycles)
            .filter(|c| c.cycles > 0)
            .collect();
        let worst: Vec<f64> = timed.iter().map(|c| c.max_us).collect();
        let p99s: Vec<f64> = timed.iter().map(|c| c.p99_us).collect();
        let all_cycles: usize = timed.iter().map(|c| c.cycles).sum();
        Self {
            episodes: n,
            success: ok,
            collision: count(Outcome::Collision),
            collision_arm2_moving: faults(Fault::Arm2Moving),
            collision_arm1_into_stopped_arm2: faults(Fault::Arm1IntoStoppedArm2),
            collision_heard_before: eps
                .iter()
                .filter(|e| e.contact.as_ref().and_then(|c| c.heard_before) == Some(true))
                .count(),
            timeout: count(Outcome::Timeout),
            success_ratio: ok as f64 / n.max(1) as f64,
            success_ci95: wilson(ok, n),
            t_total_s: over(&|e| e.t_total_s),
            compute_s: over(&|e| e.compute_s),
            execution_s: over(&|e| e.execution_s),
            t_over_t_star: quantile(&ratios, 0.5),
            beats_t_star: succ
                .iter()
                .filter(|e| {
                    e.t_star_s
                        .is_some_and(|t| e.certified == Some(true) && e.execution_s < t - 1e-9)
                })
                .count(),
            replans_per_episode: eps.iter().map(|e| e.replans as f64).sum::<f64>()
                / n.max(1) as f64,
            replan_us_p50: quantile(&lat, 0.5),
            replan_us_p99: quantile(&lat, 0.99),
            cycle_max_us_p50: quantile(&worst, 0.5),
            cycle_max_us: worst.iter().copied().reduce(f64::max),
            cycle_p99_us_p99: quantile(&p99s, 0.99),
            cycles_over_1ms: (all_cycles > 0).then(|| {
                timed.iter().map(|c| c.over_1ms).sum::<usize>() as f64 / all_cycles as f64
            }),
            cycle_cpu_max_us: timed.iter().filter_map(|c| c.cpu_max_us).reduce(f64::max),
            cycles_over_1ms_cpu: {
                // Only over the episodes whose CPU time was measured.
                let cpu: Vec<_> = timed.iter().filter(|c| c.cpu_over_1ms.is_some()).collect();
                let n: usize = cpu.iter().map(|c| c.cycles).sum();
                (n > 0).then(|| {
                    cpu.iter().filter_map(|c| c.cpu_over_1ms).sum::<usize>() as f64 / n as f64
                })
            },
        }
    }
}

/// One cell: a method, a mode, a scope.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Method.
    pub method: Method,
    /// Mode.
    pub mode: Mode,
    /// Which episodes.
    pub scope: Scope,
    /// What they came to.
    #[serde(flatten)]
    pub summary: Summary,
}

/// How many scenarios of a (mode, behaviour) are certified.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Certified {
    /// Mode.
    pub mode: Mode,
    /// Behaviour.
    pub behaviour: Behaviour,
    /// Scenarios.
    pub scenarios: usize,
    /// Certified ones.
    pub certified: usize,
    /// Not certifiable (adversarial) or not computed.
    pub unknown: usize,
    /// Mean T\* over the certified ones (s).
    pub t_star_s: Option<f64>,
    /// Why the others are not, with counts.
    pub why_not: Vec<(String, usize)>,
}

/// The machine a table ran on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    /// CPU model.
    pub cpu: String,
    /// Worker threads.
    pub threads: usize,
}

impl Machine {
    /// This machine, with `threads` workers.
    pub fn here(threads: usize) -> Self {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
            })
            .unwrap_or_default();
        Self { cpu, threads }
    }
}

/// `table1.json`: the experiment, every episode, and what they came to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table1 {
    /// What was run (its shard: which slice this file holds).
    pub experiment: Experiment,
    /// Methods (names as `--methods` takes them).
    pub methods: Vec<Method>,
    /// Seeds per mode and behaviour.
    pub trials_per_cell: u64,
    /// The first seed.
    pub first_seed: u64,
    /// Time limit per target (s).
    pub time_limit_s: f64,
    /// Everything else the episodes ran with (sensors, controller settings, models).
    pub configuration: serde_json::Value,
    /// Where it ran (for a merged table: the first shard's machine).
    pub machine: Machine,
    /// Wall-clock time (s; for a merged table the sum over its shards).
    pub wall_s: f64,
    /// The shards a merged table was joined from (empty for a single run).
    pub merged_from: Vec<Shard>,
    /// The paper's published numbers.
    pub paper: Vec<serde_json::Value>,
    /// Cells.
    pub cells: Vec<Cell>,
    /// The certified share of each mode and behaviour.
    pub certified: Vec<Certified>,
    /// Every episode, in canonical order.
    pub episodes: Vec<Episode>,
}

impl Table1 {
    /// The table of `episodes` of `experiment`.
    pub fn new(
        experiment: Experiment,
        episodes: Vec<Episode>,
        configuration: serde_json::Value,
        machine: Machine,
        wall_s: f64,
    ) -> Self {
        let cells = cells(&experiment, &episodes);
        let certified = certified(&experiment, &episodes);
        Self {
            methods: experiment.methods.clone(),
            trials_per_cell: experiment.trials,
            first_seed: experiment.first_seed,
            time_limit_s: experiment.time_limit_s,
            experiment,
            configuration,
            machine,
            wall_s,
            merged_from: Vec::new(),
            paper: PAPER
                .iter()
                .map(|(n, ta, tb, sa, sb)| serde_json::json!({"method": n, "T_A_s": ta, "T_B_s": tb, "SR_A_percent": sa, "SR_B_percent": sb}))
                .collect(),
            cells,
            certified,
            episodes,
        }
    }

    /// Reads `table1.json`.
    ///
    /// # Errors
    /// [`BenchError::File`] naming the file and what is wrong.
    pub fn load(path: &Path) -> Result<Self, BenchError> {
        let file = |message: String| BenchError::File {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| file(e.to_string()))?;
        serde_json::from_str(&text)
            .map_err(|e| file(format!("not a table1.json of this sera: {e}")))
    }

    /// Writes `table1.json` and `table1.md` into `dir` (each whole or not at all).
    ///
    /// # Errors
    /// [`BenchError::File`].
    pub fn save(&self, dir: &Path) -> Result<(), BenchError> {
        let json =
            serde_json::to_string_pretty(self).map_err(|e| BenchError::Invalid(e.to_string()))?;
        write_atomic(&dir.join("table1.json"), json.as_bytes())?;
        write_atomic(&dir.join("table1.md"), self.markdown().as_bytes())
    }

    /// Joins shards (`table1.json` files of `sera bench table1 --shard i/n`) into the table
    /// one run of the whole experiment writes: the same records, in the same order.
    ///
    /// # Errors
    /// [`BenchError::Invalid`] when the shards are of different experiments, a shard is
    /// missing or given twice, or an episode is missing or repeated.
    pub fn merge(parts: Vec<(PathBuf, Table1)>) -> Result<Self, BenchError> {
        let Some((first_path, first)) = parts.first() else {
            return Err(BenchError::Invalid("--merge: no shard given".into()));
        };
        let whole = Experiment {
            shard: Shard::ALL,
            ..first.experiment.clone()
        };
        let count = first.experiment.shard.count;
        // More shards than tables: name the first missing one without allocating `count`
        // flags (a file may say anything).
        if count as usize > parts.len() {
            let given: std::collections::HashSet<u32> = parts
                .iter()
                .map(|(_, t)| t.experiment.shard.index)
                .collect();
            let missing = (0..count).find(|i| !given.contains(i)).unwrap_or(0);
            return Err(BenchError::Invalid(format!(
                "--merge: shard {missing}/{count} is missing"
            )));
        }
        let mut seen = vec![false; count as usize];
        let mut episodes = Vec::new();
        let mut wall = 0.0;
        let mut merged_from = Vec::new();
        for (path, t) in &parts {
            let this = Experiment {
                shard: Shard::ALL,
                ..t.experiment.clone()
            };
            if this != whole || t.configuration != first.configuration {
                return Err(BenchError::Invalid(format!(
                    "{}: a shard of another experiment than {} (methods, seeds, modes, behaviours, time limit or configuration differ)",
                    path.display(),
                    first_path.display()
                )));
            }
            let s = t.experiment.shard;
            if s.count != count || seen.get(s.index as usize).copied().unwrap_or(true) {
                return Err(BenchError::Invalid(format!(
                    "{}: shard {s} given twice or not one of {count}",
                    path.display()
                )));
            }
            seen[s.index as usize] = true;
            merged_from.push(s);
            wall += t.wall_s;
            episodes.extend(t.episodes.iter().cloned());
        }
        if let Some(i) = seen.iter().position(|s| !s) {
            return Err(BenchError::Invalid(format!(
                "--merge: shard {i}/{count} is missing"
            )));
        }
        episodes.sort_by_key(|e| whole.order(e));
        if episodes
            .windows(2)
            .any(|w| whole.order(&w[0]) == whole.order(&w[1]))
            || episodes.len() != whole.episodes()
        {
            return Err(BenchError::Invalid(format!(
                "--merge: {} episodes where the experiment has {} (one missing or repeated)",
                episodes.len(),
                whole.episodes()
            )));
        }
        merged_from.sort_by_key(|s| s.index);
        let mut t = Table1::new(
            whole,
            episodes,
            first.configuration.clone(),
            first.machine.clone(),
            wall,
        );
        t.merged_from = merged_from;
        Ok(t)
    }

    /// The cell of `method`, `mode`, `scope`.
    pub fn cell(&self, method: Method, mode: Mode, scope: Scope) -> Option<&Summary> {
        self.cells
            .iter()
            .find(|c| c.method == method && c.mode == mode && c.scope == scope)
            .map(|c| &c.summary)
    }

    /// The markdown of the table.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let modes = [Mode::A, Mode::B];
        let pct = |x: f64| format!("{:.1}", 100.0 * x);
        let sr = |c: Option<&Summary>| match c {
            Some(c) if c.episodes > 0 => format!(
                "{} ({}–{})",
                pct(c.success_ratio),
                pct(c.success_ci95.0),
                pct(c.success_ci95.1)
            ),
            _ => "—".into(),
        };
        let num = |x: Option<f64>, p: usize| x.map_or("—".into(), |v| format!("{v:.p$}"));
        let e = &self.experiment;
        let _ = writeln!(s, "# Table 1, regenerated\n");
        let _ = writeln!(
            s,
            "Seeds {}–{} ({} per mode and arm_1 behaviour, the same for every method), time limit {} s per target. **The paper's protocol** is arm_1 creating occlusions on its own way: its columns pool the *scripted* and *random* behaviours. T = compute + simulated execution, mean over successful episodes; SR with its Wilson 95% interval. An episode is **certified** when the omniscient planner, told arm_1's whole motion, found a timed trajectory through every target within the time limit keeping 1 cm from arm_1; **T\\*** is that trajectory's execution time (planned leg by leg, not always the optimum: a method may beat it). Rows marked *paper* are the published numbers (Dastider & Lin, Table 1), not measured here.{}\n",
            e.first_seed,
            e.first_seed + e.trials.max(1) - 1,
            e.trials,
            e.time_limit_s,
            if self.merged_from.is_empty() { String::new() } else { format!(" Merged from {} shards.", self.merged_from.len()) }
        );
        // How sera (and its joint-space ablation) learned of arm_1, when not by its sensors.
        if let Some(p) = self
            .configuration
            .get("perception")
            .filter(|p| p["kind"] != "sensors")
        {
            let _ = writeln!(
                s,
                "**Perception** of `sera` and `sera-joint`: `{}`{} (every other sensed method: the sensors; `oracle`: arm_1's true configuration every step).\n",
                p["kind"].as_str().unwrap_or("?"),
                match (p["delay_s"].as_f64(), p["period_s"].as_f64()) {
                    (Some(d), Some(t)) if t > 0.0 => format!(", delay {:.0} ms, {:.0} Hz", d * 1e3, 1.0 / t),
                    _ => String::new(),
                }
            );
        }
        let paper_share = |mode: Mode| {
            let c: Vec<&Certified> = self
                .certified
                .iter()
                .filter(|c| c.mode == mode && c.behaviour != Behaviour::Adversarial)
                .collect();
            let (k, n) = (
                c.iter().map(|c| c.certified).sum::<usize>(),
                c.iter().map(|c| c.scenarios).sum::<usize>(),
            );
            format!("{k}/{n} ({:.1}%)", 100.0 * k as f64 / n.max(1) as f64)
        };
        let _ = writeln!(
            s,
            "## The paper's protocol (arm_1 scripted and random), all episodes\n"
        );
        let _ = writeln!(s, "| Method | T (s) A | T (s) B | SR (%) A | SR (%) B |");
        let _ = writeln!(s, "|---|---|---|---|---|");
        for &m in &self.methods {
            let c = |mode| self.cell(m, mode, Scope::Paper);
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} |",
                m.label(),
                num(c(Mode::A).and_then(|c| c.t_total_s), 1),
                num(c(Mode::B).and_then(|c| c.t_total_s), 1),
                sr(c(Mode::A)),
                sr(c(Mode::B))
            );
        }
        for (name, ta, tb, sa, sb) in PAPER {
            let _ = writeln!(s, "| *paper:* {name} | {ta} | {tb} | {sa} | {sb} |");
        }
        let _ = writeln!(
            s,
            "\n## The paper's protocol, certified episodes only\n\nCertified: mode A {}, mode B {} of the scenarios. T/T\\*: median over successful certified episodes; \"beats T\\*\": successful certified episodes executed faster than the certificate.\n",
            paper_share(Mode::A),
            paper_share(Mode::B)
        );
        let _ = writeln!(s, "| Method | SR (%) A | SR (%) B | T (s) A | T (s) B | T/T\\* A | T/T\\* B | beats T\\* A | beats T\\* B |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
        for &m in &self.methods {
            let c = |mode| self.cell(m, mode, Scope::PaperCertified);
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                m.label(),
                sr(c(Mode::A)),
                sr(c(Mode::B)),
                num(c(Mode::A).and_then(|c| c.t_total_s), 1),
                num(c(Mode::B).and_then(|c| c.t_total_s), 1),
                num(c(Mode::A).and_then(|c| c.t_over_t_star), 2),
                num(c(Mode::B).and_then(|c| c.t_over_t_star), 2),
                c(Mode::A).map_or(0, |c| c.beats_t_star),
                c(Mode::B).map_or(0, |c| c.beats_t_star),
            );
        }
        let _ = writeln!(s, "\n## Collisions by fault (the paper's protocol)\n");
        let _ = writeln!(s, "| Method | mode | episodes | collisions | arm_2 moving | arm_1 into a stopped arm_2 | touching link heard in the 0.5 s before | timeouts |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        for &m in &self.methods {
            for mode in modes {
                if let Some(c) = self.cell(m, mode, Scope::Paper) {
                    let _ = writeln!(
                        s,
                        "| {} | {mode:?} | {} | {} | {} | {} | {} | {} |",
                        m.label(),
                        c.episodes,
                        c.collision,
                        c.collision_arm2_moving,
                        c.collision_arm1_into_stopped_arm2,
                        c.collision_heard_before,
                        c.timeout
                    );
                }
            }
        }
        let _ = writeln!(s, "\n## Certified share of each cell\n");
        let _ = writeln!(
            s,
            "| mode | arm_1 | scenarios | certified | share | mean T\\* (s) | not certified, why |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|");
        for c in &self.certified {
            let why = if c.behaviour == Behaviour::Adversarial {
                "not certifiable: arm_1 reacts to arm_2".to_string()
            } else {
                c.why_not
                    .iter()
                    .map(|(w, k)| format!("{k}× {w}"))
                    .collect::<Vec<_>>()
                    .join("; ")
            };
            let share = if c.behaviour == Behaviour::Adversarial {
                "—".to_string()
            } else {
                format!(
                    "{:.1}%",
                    100.0 * c.certified as f64 / c.scenarios.max(1) as f64
                )
            };
            let _ = writeln!(
                s,
                "| {:?} | {} | {} | {} | {share} | {} | {why} |",
                c.mode,
                behaviour_name(c.behaviour),
                c.scenarios,
                c.certified,
                num(c.t_star_s, 2)
            );
        }
        if e.behaviours.contains(&Behaviour::Adversarial) {
            let _ = writeln!(s, "\n## Stress: an adversarial arm_1 (not part of the paper's columns)\n\narm_1 chases arm_2 (per seed: its start, re-aim period, aim, speed 0.5–1.0 × arm_2's limit, start delay). No episode can be certified.\n");
            let _ = writeln!(s, "| Method | mode | episodes | SR (%) | collisions | arm_2 moving | arm_1 into a stopped arm_2 | timeouts | T (s) |");
            let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
            for &m in &self.methods {
                for mode in modes {
                    if let Some(c) = self
                        .cell(m, mode, Scope::Behaviour(Behaviour::Adversarial))
                        .filter(|c| c.episodes > 0)
                    {
                        let _ = writeln!(
                            s,
                            "| {} | {mode:?} | {} | {} | {} | {} | {} | {} | {} |",
                            m.label(),
                            c.episodes,
                            sr(Some(c)),
                            c.collision,
                            c.collision_arm2_moving,
                            c.collision_arm1_into_stopped_arm2,
                            c.timeout,
                            num(c.t_total_s, 1)
                        );
                    }
                }
            }
        }
        let _ = writeln!(s, "\n## Control cycles (all behaviours)\n\nWall clock of each control cycle (perception, path checks and repairs, the governor; the simulator's own work excluded), per episode; the target is every cycle ≤ 1 ms. Measured with episodes running in parallel on a shared machine: an upper bound of what one core would see. The CPU columns time the same cycles by their thread's CPU clock: the work of the cycle without the moments the machine gave its core to something else (work a controller hands to another thread, sera's estimate of arm_1, is not in it).\n");
        let _ = writeln!(s, "| Method | mode | episodes | slowest cycle, median episode (µs) | slowest cycle, any episode (µs) | p99 cycle, p99 episode (µs) | cycles over 1 ms | slowest CPU, any episode (µs) | CPU over 1 ms |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
        for &m in &self.methods {
            for mode in modes {
                let eps: Vec<&Episode> = self
                    .episodes
                    .iter()
                    .filter(|x| x.method == m && x.mode == mode)
                    .collect();
                if eps.is_empty() {
                    continue;
                }
                let c = Summary::of(&eps);
                let _ = writeln!(
                    s,
                    "| {} | {mode:?} | {} | {} | {} | {} | {} | {} | {} |",
                    m.label(),
                    c.episodes,
                    num(c.cycle_max_us_p50, 0),
                    num(c.cycle_max_us, 0),
                    num(c.cycle_p99_us_p99, 0),
                    c.cycles_over_1ms
                        .map_or("—".to_string(), |x| format!("{:.3}%", 100.0 * x)),
                    num(c.cycle_cpu_max_us, 0),
                    c.cycles_over_1ms_cpu
                        .map_or("—".to_string(), |x| format!("{:.3}%", 100.0 * x))
                );
            }
        }
        let _ = writeln!(s, "\n## Details by arm_1 behaviour\n");
        let _ = writeln!(s, "| Method | mode | arm_1 | episodes | SR % | collisions | timeouts | T s | compute s | execution s | T/T\\* | replans/episode | replan p50 µs | replan p99 µs |");
        let _ = writeln!(
            s,
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for &m in &self.methods {
            for mode in modes {
                for &b in &e.behaviours {
                    let Some(c) = self
                        .cell(m, mode, Scope::Behaviour(b))
                        .filter(|c| c.episodes > 0)
                    else {
                        continue;
                    };
                    let _ = writeln!(
                        s,
                        "| {} | {mode:?} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {} | {} |",
                        m.label(),
                        behaviour_name(b),
                        c.episodes,
                        pct(c.success_ratio),
                        c.collision,
                        c.timeout,
                        num(c.t_total_s, 1),
                        num(c.compute_s, 3),
                        num(c.execution_s, 2),
                        num(c.t_over_t_star, 2),
                        c.replans_per_episode,
                        num(c.replan_us_p50, 0),
                        num(c.replan_us_p99, 0)
                    );
                }
            }
        }
        s
    }
}

/// A behaviour's name in records and tables.
pub fn behaviour_name(b: Behaviour) -> &'static str {
    match b {
        Behaviour::Scripted => "scripted",
        Behaviour::Random => "random",
        Behaviour::Adversarial => "adversarial",
        Behaviour::Still => "still",
    }
}

/// Every cell of `episodes`.
pub fn cells(exp: &Experiment, episodes: &[Episode]) -> Vec<Cell> {
    let mut out = Vec::new();
    let paper = |b: Behaviour| matches!(b, Behaviour::Scripted | Behaviour::Random);
    for &method in &exp.methods {
        for &mode in &exp.modes {
            let mine: Vec<&Episode> = episodes
                .iter()
                .filter(|e| e.method == method && e.mode == mode)
                .collect();
            let mut push = |scope, pick: &dyn Fn(&Episode) -> bool| {
                let eps: Vec<&Episode> = mine.iter().copied().filter(|e| pick(e)).collect();
                out.push(Cell {
                    method,
                    mode,
                    scope,
                    summary: Summary::of(&eps),
                });
            };
            push(Scope::Paper, &|e| paper(e.behaviour));
            push(Scope::PaperCertified, &|e| {
                paper(e.behaviour) && e.certified == Some(true)
            });
            for &b in &exp.behaviours {
                push(Scope::Behaviour(b), &|e| e.behaviour == b);
            }
        }
    }
    out
}

/// The certified share of every (mode, behaviour), from the records (every method of a
/// scenario carries the scenario's one certificate).
pub fn certified(exp: &Experiment, episodes: &[Episode]) -> Vec<Certified> {
    let mut out = Vec::new();
    for &mode in &exp.modes {
        for &behaviour in &exp.behaviours {
            let mut seeds: Vec<&Episode> = episodes
                .iter()
                .filter(|e| e.mode == mode && e.behaviour == behaviour)
                .collect();
            seeds.sort_by_key(|e| e.seed);
            seeds.dedup_by_key(|e| e.seed);
            let mut why: Vec<(String, usize)> = Vec::new();
            for e in seeds.iter().filter(|e| e.certified == Some(false)) {
                // Group by the reason without its target index and numbers.
                let w = e.uncertified_why.clone().unwrap_or_default();
                let key = w
                    .split_once(": ")
                    .map_or(w.as_str(), |(_, r)| r)
                    .to_string();
                match why.iter_mut().find(|(k, _)| *k == key) {
                    Some((_, n)) => *n += 1,
                    None => why.push((key, 1)),
                }
            }
            let t: Vec<f64> = seeds
                .iter()
                .filter(|e| e.certified == Some(true))
                .filter_map(|e| e.t_star_s)
                .collect();
            out.push(Certified {
                mode,
                behaviour,
                scenarios: seeds.len(),
                certified: seeds.iter().filter(|e| e.certified == Some(true)).count(),
                unknown: seeds.iter().filter(|e| e.certified.is_none()).count(),
                t_star_s: mean(&t),
                why_not: why,
            });
        }
    }
    out
}

/// Writes `bytes` to `path` through a temporary file renamed into place, so a reader never
/// sees half a file.
///
/// # Errors
/// [`BenchError::File`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), BenchError> {
    let file = |e: std::io::Error| BenchError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    std::fs::write(&tmp, bytes).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        file(e)
    })?;
    std::fs::rename(&tmp, path).map_err(file)
}
