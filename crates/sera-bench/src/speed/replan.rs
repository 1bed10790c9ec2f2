//! Replanning latency on a roadmap after a sensed obstacle blocks the path, and every
//! control cycle of closed-loop episodes timed (one core).

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_scene::Scene;
use serde::Serialize;

use crate::BenchError;

/// `sera bench replan`: the trials, the threat, the repair and the closed-loop episodes.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct ReplanSettings {
    /// Trials (random start/goal pairs).
    #[arg(long, default_value_t = 500)]
    pub trials: usize,
    /// Safety distance around a sensed point (m).
    #[arg(long, default_value_t = 0.10)]
    pub safety: f64,
    /// Seed of the trials.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Heuristic weight of the repair searches (1 = exact A*; SERA's default is 2).
    #[arg(long, default_value_t = sera_graph::Repair::default().weight)]
    pub weight: f64,
    /// Expansions of the local bridge before the full search (0: full search only).
    #[arg(long, default_value_t = sera_graph::Repair::default().local_expansions)]
    pub local_expansions: usize,
    /// Closed-loop episodes (mode A, scripted and random arm_1) whose every control cycle
    /// is timed.
    #[arg(long, default_value_t = 6)]
    pub cycle_episodes: u64,
}

/// A controller wrapper that times every control cycle.
struct Timed<'a> {
    inner: sera_sim::SeraController<'a>,
    cycles_ns: Vec<u64>,
    /// Cycles in which a new target arrived (its first plan, distance field included).
    first_of_target: Vec<bool>,
    target: Option<usize>,
}

impl sera_sim::Controller for Timed<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn step(&mut self, obs: &sera_sim::Observation) -> Vec<f64> {
        let t0 = Instant::now();
        let out = self.inner.step(obs);
        let spent = u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.cycles_ns
            .push(spent.saturating_sub(self.inner.waited_ns()));
        self.first_of_target
            .push(self.target != Some(obs.target_index));
        self.target = Some(obs.target_index);
        out
    }
    fn stats(&self) -> sera_sim::ControllerStats {
        self.inner.stats()
    }
    fn path(&self) -> Vec<u32> {
        self.inner.path()
    }
    fn telemetry(&self) -> sera_sim::Telemetry {
        self.inner.telemetry()
    }
    fn waited_ns(&self) -> u64 {
        self.inner.waited_ns()
    }
}

/// The figures of `sera bench replan`.
#[derive(Debug, Clone, Serialize)]
pub struct ReplanReport {
    /// Roadmap nodes.
    pub nodes: usize,
    /// Roadmap edges.
    pub edges: usize,
    /// Trials whose path was blocked and replanned.
    pub replans: usize,
    /// Of those, a new valid path was found.
    pub solved: usize,
    /// Trials skipped because the sensed point threatened the start or goal node itself.
    pub skipped_threat_at_start_or_goal: usize,
    /// Replans solved by the local detour (the rest needed the full search).
    pub local_repairs: usize,
    /// Heuristic weight of the repair searches.
    pub weight: f64,
    /// Median latency from the blocking reading to a new timed trajectory (µs), over the
    /// replans that found one.
    pub latency_us_p50: f64,
    /// 99th percentile (µs), same replans.
    pub latency_us_p99: f64,
    /// Replans where no path avoided the threat (the arm holds: a protective stop).
    pub no_path: usize,
    /// Median time to conclude that no path exists (µs): the search exhausts the start's
    /// side of the roadmap.
    pub no_path_us_p50: f64,
    /// Its 99th percentile (µs).
    pub no_path_us_p99: f64,
    /// Median and largest cost of the repaired path over the best path around the same
    /// threat (exact A*, measured outside the timing): the price of the weight.
    pub cost_ratio_p50: f64,
    /// Largest ratio.
    pub cost_ratio_max: f64,
    /// Median nodes tested for threats per replan (lazy checks).
    pub threat_checks_p50: f64,
    /// Median initial plan time (µs), attach included.
    pub initial_plan_us_p50: f64,
    /// Closed loop: timed control cycles (sensor readings → obstacle memory → decision →
    /// setpoint) over `cycle_episodes` episodes.
    pub control_cycles: usize,
    /// Median control cycle (µs).
    pub control_cycle_us_p50: f64,
    /// 99th percentile control cycle (µs).
    pub control_cycle_us_p99: f64,
    /// Slowest control cycle (µs).
    pub control_cycle_us_max: f64,
    /// Slowest cycle other than a target's first (the first plans the whole way and computes
    /// the target's distance field; every later cycle is reactive) (µs).
    pub control_cycle_us_max_reactive: f64,
    /// Median of the cycles in which readings arrived (µs).
    pub control_cycle_with_readings_us_p50: f64,
    /// Replans inside those episodes (path repairs / searches after a sensed threat).
    pub closed_loop_replans: usize,
    /// Their median latency (µs).
    pub closed_loop_replan_us_p50: f64,
    /// Their 99th percentile (µs).
    pub closed_loop_replan_us_p99: f64,
    /// Threads (1).
    pub threads: usize,
}

/// Runs the replanning benchmark on `roadmap` (of the adaptive arm of `scene`).
///
/// # Errors
/// [`BenchError::Invalid`] for a roadmap that does not fit the scene or has fewer than 10
/// nodes, or a repaired path that crosses its threat (a bug, reported).
pub fn run(
    scene: &Scene,
    roadmap: &sera_graph::Roadmap,
    a: &ReplanSettings,
) -> Result<ReplanReport, BenchError> {
    use super::invalid;
    use sera_graph::threat::{LazyClass, NodeSpheres};
    use sera_graph::{Planner, Trajectory};
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(invalid)?;
    pool.install(|| {
        let planner = Planner::new(roadmap, scene).map_err(invalid)?;
        let spheres = NodeSpheres::new(scene, roadmap);
        let n = roadmap.nodes.len();
        if n < 10 {
            return Err(BenchError::Invalid(format!(
                "the roadmap has only {n} nodes"
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
        let free = vec![false; n];
        let (mut lat, mut checks, mut initial) = (Vec::new(), Vec::new(), Vec::new());
        let (mut to_trajectory, mut no_path, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
        let repair = sera_graph::Repair {
            weight: a.weight,
            local_expansions: a.local_expansions,
            ..sera_graph::Repair::default()
        };
        let (mut solved, mut skipped) = (0, 0);
        let mut local_repairs = 0usize;
        for _ in 0..a.trials {
            let (s, g) = (rng.random_range(0..n), rng.random_range(0..n));
            let (start, goal) = (roadmap.nodes[s].q.clone(), roadmap.nodes[g].q.clone());
            let first = planner.plan(&start, &goal, &free, true);
            initial.push(first.elapsed_ns as f64 / 1e3);
            // Per target, once: the exact distance-to-goal field (the replan heuristic).
            let field = first
                .nodes
                .last()
                .map(|&gn| planner.distance_field(gn))
                .unwrap_or_default();
            if first.nodes.len() < 5 {
                continue;
            }
            // A sensed point where the arm's last link would pass at the path's middle node.
            let mid = first.nodes[first.nodes.len() / 2] as usize;
            let per = spheres.per_node;
            let point = spheres.spheres[mid * per + per - 1].0;
            let points = [point];
            // A threat at the arm's own start or goal is a protective stop, not a replan.
            if spheres.threatened(s, &points, a.safety) || spheres.threatened(g, &points, a.safety)
            {
                skipped += 1;
                continue;
            }
            let t0 = Instant::now();
            let lazy = LazyClass::blocking(&spheres, &points, a.safety, n);
            let blocked = |i: usize| lazy.blocked(i);
            // The arm is at the path's first node: repair the path around the threat the
            // way SERA's controller does (local bridge, else a weighted search guided by
            // the target's distance field).
            let result = planner
                .repair(&first.nodes, &blocked, &|_| 0.0, &|i| field[i], repair)
                .map(|(p, local)| {
                    local_repairs += usize::from(local);
                    (0.0, p)
                });
            let ok = result.as_ref().map(|(_, path)| {
                let mut wps = vec![start.clone()];
                wps.extend(path.iter().map(|&i| roadmap.nodes[i as usize].q.clone()));
                wps.push(goal.clone());
                Trajectory::new(wps, 1.0, 2.0)
            });
            let us = t0.elapsed().as_nanos() as f64 / 1e3;
            lat.push(us);
            if ok.is_none() {
                no_path.push(us);
            } else {
                to_trajectory.push(us);
            }
            checks.push(lazy.tested.get() as f64);
            if let (Some((_, path)), Some(_)) = (&result, ok) {
                let exact = |i: usize| spheres.threatened(i, &points, a.safety);
                if !path.iter().all(|&i| !exact(i as usize)) {
                    return Err(BenchError::Invalid(
                        "replanned path crosses the threat".into(),
                    ));
                }
                solved += 1;
                let length = |p: &[u32]| -> f64 {
                    p.windows(2)
                        .map(|w| {
                            sera_graph::roadmap::distance(
                                &roadmap.nodes[w[0] as usize].q,
                                &roadmap.nodes[w[1] as usize].q,
                            )
                        })
                        .sum()
                };
                let (from, to) = (first.nodes[0], first.nodes[first.nodes.len() - 1]);
                if let Some((_, best)) = planner.search_guided(from, to, &exact, &|i| field[i]) {
                    let b = length(&best);
                    if b > 0.0 {
                        ratios.push(length(path) / b);
                    }
                }
            }
        }
        // 0 for an empty set (no replan of that kind happened).
        let pct = |v: &[f64], q: f64| crate::stats::quantile(v, q).unwrap_or(0.0);
        // The closed loop, every control cycle timed.
        let sites = sera_sensors::face_centre_sites(scene, sera_scene::ADAPTIVE);
        let model: sera_sensors::Sensor =
            std::sync::Arc::new(sera_sensors::UltrasonicModel::default());
        let (mut cycles, mut with_readings, mut loop_replans) =
            (Vec::new(), Vec::new(), Vec::new());
        let mut reactive_max = 0.0f64;
        for k in 0..a.cycle_episodes {
            let behaviour = if k % 2 == 0 {
                sera_sim::Behaviour::Scripted
            } else {
                sera_sim::Behaviour::Random
            };
            let sc = sera_sim::generate(scene, a.seed + k, sera_sim::Mode::A, behaviour);
            if sc.arm2_targets.is_empty() {
                continue;
            }
            let mut c = Timed {
                inner: sera_sim::SeraController::new(
                    scene,
                    roadmap,
                    sites.clone(),
                    model.clone(),
                    sera_sim::SeraSettings::default(),
                )
                .map_err(invalid)?,
                cycles_ns: Vec::new(),
                first_of_target: Vec::new(),
                target: None,
            };
            let r = sera_sim::run_episode(scene, &sc, &sites, &model, &mut c, 1);
            // Readings arrive every sensor period (every 10th 5 ms step).
            for (i, &ns) in c.cycles_ns.iter().enumerate() {
                cycles.push(ns as f64 / 1e3);
                if !c.first_of_target[i] {
                    reactive_max = reactive_max.max(ns as f64 / 1e3);
                }
                if i % 10 == 0 {
                    with_readings.push(ns as f64 / 1e3);
                }
            }
            loop_replans.extend(r.stats.replan_ns.iter().map(|&ns| ns as f64 / 1e3));
        }
        Ok(ReplanReport {
            control_cycles: cycles.len(),
            control_cycle_us_p50: pct(&cycles, 0.5),
            control_cycle_us_p99: pct(&cycles, 0.99),
            control_cycle_us_max: cycles.iter().copied().fold(0.0, f64::max),
            control_cycle_us_max_reactive: reactive_max,
            control_cycle_with_readings_us_p50: pct(&with_readings, 0.5),
            closed_loop_replans: loop_replans.len(),
            closed_loop_replan_us_p50: pct(&loop_replans, 0.5),
            closed_loop_replan_us_p99: pct(&loop_replans, 0.99),
            nodes: n,
            edges: roadmap.edges.len(),
            replans: lat.len(),
            solved,
            skipped_threat_at_start_or_goal: skipped,
            local_repairs,
            weight: a.weight,
            latency_us_p50: pct(&to_trajectory, 0.5),
            latency_us_p99: pct(&to_trajectory, 0.99),
            no_path: no_path.len(),
            no_path_us_p50: pct(&no_path, 0.5),
            no_path_us_p99: pct(&no_path, 0.99),
            cost_ratio_p50: pct(&ratios, 0.5),
            cost_ratio_max: ratios.iter().copied().fold(0.0, f64::max),
            threat_checks_p50: pct(&checks, 0.5),
            initial_plan_us_p50: pct(&initial, 0.5),
            threads: 1,
        })
    })
}
