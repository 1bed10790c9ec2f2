//! `sera bench …`: timings printed as one JSON object (medians over batches; the machine
//! is shared and noisy, so a single timing means little).

use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};
use serde::Serialize;

use crate::input::print_json;

/// `sera bench …`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// FK, collision and clearance throughput on one core.
    Geometry(GeometryArgs),
    /// Ultrasonic readings per second for a full set of sensors on arm_2, one core.
    Sensors(SensorsArgs),
    /// Labelled samples per second of dataset generation (in memory, all threads).
    Generate(GenerateBenchArgs),
    /// VAE batch decoding and training throughput (all threads).
    Vae(VaeBenchArgs),
    /// Replanning latency on a roadmap after a sensed obstacle blocks the path (one core).
    Replan(ReplanArgs),
    /// The paper's Table 1: every method on the same seeded episodes, modes A and B.
    Table1(Box<crate::table1::Table1Args>),
}

/// `sera bench replan`.
#[derive(Debug, Args)]
pub struct ReplanArgs {
    /// Graph directory (from `sera build-graph`).
    #[arg(long)]
    pub graph: std::path::PathBuf,
    /// The model the graph was built from (for the scene).
    #[arg(long)]
    pub model: std::path::PathBuf,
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
    /// Print JSON (the output is JSON either way).
    #[arg(long)]
    pub json: bool,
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
        self.cycles_ns.push(t0.elapsed().as_nanos() as u64);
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

/// Runs the replanning benchmark.
pub fn replan(a: &ReplanArgs) -> Result<ReplanReport> {
    use sera_graph::threat::{LazyClass, NodeSpheres};
    use sera_graph::{Planner, Roadmap, Trajectory};
    let (_, card) = sera_vae::load(&a.model)?;
    let scene = crate::input::scene_of(&card, &a.model)?;
    let roadmap = Roadmap::load(&a.graph.join("roadmap.safetensors"))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    pool.install(|| {
        let planner = Planner::new(&roadmap, &scene)?;
        let spheres = NodeSpheres::new(&scene, &roadmap);
        let n = roadmap.nodes.len();
        anyhow::ensure!(n >= 10, "the roadmap has only {n} nodes");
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
                anyhow::ensure!(
                    path.iter().all(|&i| !exact(i as usize)),
                    "replanned path crosses the threat"
                );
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
        let pct = |v: &[f64], q: f64| -> f64 {
            let mut v = v.to_vec();
            v.sort_by(f64::total_cmp);
            if v.is_empty() {
                0.0
            } else {
                v[((v.len() - 1) as f64 * q).round() as usize]
            }
        };
        // The closed loop, every control cycle timed.
        let sites = sera_sensors::face_centre_sites(&scene, sera_scene::ADAPTIVE);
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
            let sc = sera_sim::generate(&scene, a.seed + k, sera_sim::Mode::A, behaviour);
            if sc.arm2_targets.is_empty() {
                continue;
            }
            let mut c = Timed {
                inner: sera_sim::SeraController::new(
                    &scene,
                    &roadmap,
                    sites.clone(),
                    model.clone(),
                    sera_sim::SeraSettings::default(),
                )?,
                cycles_ns: Vec::new(),
                first_of_target: Vec::new(),
                target: None,
            };
            let r = sera_sim::run_episode(&scene, &sc, &sites, &model, &mut c, 1);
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

/// `sera bench vae`.
#[derive(Debug, Args)]
pub struct VaeBenchArgs {
    /// Latent points per decode batch.
    #[arg(long, default_value_t = 100_000)]
    pub decode_batch: usize,
    /// Training rows per timed epoch.
    #[arg(long, default_value_t = 100_000)]
    pub train_rows: usize,
    /// Timed repetitions; the median is reported.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print JSON (the output is JSON either way).
    #[arg(long)]
    pub json: bool,
}

/// The figures of `sera bench vae`.
#[derive(Debug, Clone, Serialize)]
pub struct VaeReport {
    /// Latent points decoded per second (batch `decode_batch`).
    pub decode_points_per_s: f64,
    /// Rows encoded per second (same batch size).
    pub encode_points_per_s: f64,
    /// Training samples per second (batch 256, Adam, the paper's architecture).
    pub train_samples_per_s: f64,
    /// Decoder multiply–adds per point.
    pub decoder_macs_per_point: usize,
    /// Effective decode GFLOP/s.
    pub decode_gflops: f64,
    /// Worker threads.
    pub threads: usize,
    /// Decode batch.
    pub decode_batch: usize,
    /// Training rows per timed epoch.
    pub train_rows: usize,
    /// Training batch size.
    pub batch_size: usize,
}

/// Runs the VAE benchmark on random data (the speed does not depend on the values).
pub fn vae(a: &VaeBenchArgs) -> Result<VaeReport> {
    use sera_vae::{Normalizer, Scratch, TrainConfig, Trainer, Vae, VaeConfig};
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .start_handler(|_| sera_vae::flush_denormals())
        .build()?;
    let config = VaeConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let vae = Vae::new(config.clone(), Normalizer::identity(config.joints), 0);
    let z: Vec<f32> = (0..a.decode_batch * config.latent)
        .map(|_| rng.random_range(-3.0..3.0))
        .collect();
    let rows: Vec<f32> = (0..a.decode_batch.max(a.train_rows) * config.width())
        .map(|i| {
            if i % config.width() == config.joints {
                (i % 2) as f32
            } else {
                rng.random_range(-1.5..1.5)
            }
        })
        .collect();
    let (decode_s, encode_s, train_s) = pool.install(|| {
        sera_vae::flush_denormals();
        let mut scratch = Scratch::default();
        let mut joints = vec![0f32; a.decode_batch * config.joints];
        let mut prob = vec![0f32; a.decode_batch];
        let (mut mu, mut lv) = (
            vec![0f32; a.decode_batch * config.latent],
            vec![0f32; a.decode_batch * config.latent],
        );
        let mut dec = Vec::new();
        let mut enc = Vec::new();
        vae.decode_batch(&z, &mut joints, &mut prob, &mut scratch); // warm-up
        for _ in 0..a.runs.max(1) {
            let t = Instant::now();
            vae.decode_batch(&z, &mut joints, &mut prob, &mut scratch);
            dec.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            vae.encode_batch(
                &rows[..a.decode_batch * config.width()],
                &mut mu,
                &mut lv,
                &mut scratch,
            );
            enc.push(t.elapsed().as_secs_f64());
        }
        let mut trainer = Trainer::new(vae.clone(), TrainConfig::default());
        let x = &rows[..a.train_rows * config.width()];
        let mut tr = Vec::new();
        for e in 0..a.runs.clamp(1, 3) {
            let t = Instant::now();
            trainer.epoch(x, e as u64, &mut |_, _| {});
            tr.push(t.elapsed().as_secs_f64());
        }
        (median(dec), median(enc), median(tr))
    });
    let macs = config.decoder_macs();
    Ok(VaeReport {
        decode_points_per_s: a.decode_batch as f64 / decode_s,
        encode_points_per_s: a.decode_batch as f64 / encode_s,
        train_samples_per_s: a.train_rows as f64 / train_s,
        decoder_macs_per_point: macs,
        decode_gflops: 2.0 * macs as f64 * a.decode_batch as f64 / decode_s / 1e9,
        threads: pool.current_num_threads(),
        decode_batch: a.decode_batch,
        train_rows: a.train_rows,
        batch_size: TrainConfig::default().batch_size,
    })
}

/// `sera bench generate`.
#[derive(Debug, Args)]
pub struct GenerateBenchArgs {
    /// Scene.
    #[arg(long, default_value = "builtin:dual_manipulator_h")]
    pub scene: String,
    /// Samples per timed run.
    #[arg(long, default_value_t = 200_000)]
    pub samples: u64,
    /// Timed runs; the median is reported.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print JSON (the output is JSON either way).
    #[arg(long)]
    pub json: bool,
}

/// The figures of `sera bench generate`.
#[derive(Debug, Clone, Serialize)]
pub struct GenerateReport {
    /// Scene name.
    pub scene: String,
    /// Median labelled samples per second (generation + labelling + contact points; no file I/O).
    pub samples_per_s: f64,
    /// The same per minute.
    pub samples_per_min: f64,
    /// Worker threads.
    pub threads: usize,
    /// Samples per run.
    pub samples: u64,
    /// Share of colliding samples.
    pub collision_ratio: f64,
}

/// Runs the generation benchmark.
pub fn generate(a: &GenerateBenchArgs) -> Result<GenerateReport> {
    use rayon::prelude::*;
    use sera_dataset::{Counts, DatasetSpec, Generator};
    let scene = Scene::load(&a.scene)?;
    anyhow::ensure!(
        scene.arms.len() == 2,
        "bench generate needs a two-arm scene"
    );
    let spec = DatasetSpec {
        samples: a.samples,
        ..DatasetSpec::default()
    };
    spec.validate()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()?;
    let generator = Generator::new(&scene, spec.clone())?;
    let mut rates = Vec::new();
    let mut counts = Counts::default();
    for _ in 0..a.runs.max(1) {
        let t = Instant::now();
        let c: Vec<Counts> = pool.install(|| {
            (0..spec.chunks())
                .into_par_iter()
                .map(|k| Counts::of(&generator.chunk(k)))
                .collect()
        });
        rates.push(a.samples as f64 / t.elapsed().as_secs_f64());
        counts = Counts::default();
        c.iter().for_each(|x| counts.add(x));
    }
    let rate = median(rates);
    Ok(GenerateReport {
        scene: scene.name.clone(),
        samples_per_s: rate,
        samples_per_min: 60.0 * rate,
        threads: pool.current_num_threads(),
        samples: a.samples,
        collision_ratio: counts.collision_ratio(),
    })
}

/// `sera bench sensors`.
#[derive(Debug, Args)]
pub struct SensorsArgs {
    /// Scene.
    #[arg(long, default_value = "builtin:dual_manipulator_h")]
    pub scene: String,
    /// Seed of the random configuration pool.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Timed batches; the median batch is reported.
    #[arg(long, default_value_t = 11)]
    pub batches: usize,
    /// Print JSON (the output is JSON either way).
    #[arg(long)]
    pub json: bool,
}

/// The figures of `sera bench sensors`.
#[derive(Debug, Clone, Serialize)]
pub struct SensorsReport {
    /// Scene name.
    pub scene: String,
    /// Sensors in the set: one at the centre of every face of arm_2's link cuboids.
    pub sensors: usize,
    /// Readings per second (every sensor hears every other body, bundle of rays included).
    pub readings_per_s: f64,
    /// Median ns per reading.
    pub reading_ns_median: f64,
    /// Full-set scans per second (one configuration update + every sensor read once).
    pub full_scans_per_s: f64,
    /// Share of readings with an echo.
    pub echo_share: f64,
    /// Threads used (1).
    pub threads: usize,
}

/// Runs the sensors benchmark.
pub fn sensors(a: &SensorsArgs) -> Result<SensorsReport> {
    use sera_sensors::{face_centre_sites, SensorArray, SensorSite, Status, UltrasonicModel};
    let scene = Scene::load(&a.scene)?;
    anyhow::ensure!(scene.arms.len() == 2, "bench sensors needs a two-arm scene");
    let sites: Vec<SensorSite> = face_centre_sites(&scene, sera_scene::ADAPTIVE);
    let n_sensors = sites.len();
    let mut array = SensorArray::new(
        sites,
        std::sync::Arc::new(UltrasonicModel::default()),
        a.seed,
    );
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let (arm1, arm2) = (
        &scene.arms[sera_scene::OTHER].robot,
        &scene.arms[sera_scene::ADAPTIVE].robot,
    );
    let pool: Vec<(Vec<f64>, Vec<f64>)> = (0..256)
        .map(|_| {
            (
                arm1.random_configuration(&mut rng),
                arm2.random_configuration(&mut rng),
            )
        })
        .collect();
    let mut ctx = QueryContext::new(&scene);
    let mut out = Vec::with_capacity(n_sensors);
    let mut echoes = 0usize;
    let mut total = 0usize;
    let scan_ns = time_ns(a.batches, 200, |i| {
        let (q1, q2) = &pool[i % pool.len()];
        ctx.set_configuration(&[q1, q2]);
        out.clear();
        array.read_all(0.0, &ctx, &mut out);
        echoes += out.iter().filter(|r| r.status == Status::Echo).count();
        total += out.len();
    });
    Ok(SensorsReport {
        scene: scene.name.clone(),
        sensors: n_sensors,
        readings_per_s: 1e9 * n_sensors as f64 / scan_ns,
        reading_ns_median: scan_ns / n_sensors as f64,
        full_scans_per_s: 1e9 / scan_ns,
        echo_share: echoes as f64 / total.max(1) as f64,
        threads: 1,
    })
}

/// `sera bench geometry`.
#[derive(Debug, Args)]
pub struct GeometryArgs {
    /// Scene.
    #[arg(long, default_value = "builtin:dual_manipulator_h")]
    pub scene: String,
    /// Seed of the random configuration pool.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Configurations in the pool (cycled through).
    #[arg(long, default_value_t = 1024)]
    pub pool: usize,
    /// Timed batches; the median batch is reported.
    #[arg(long, default_value_t = 21)]
    pub batches: usize,
    /// Print JSON (the default is also JSON; the flag is accepted for scripts).
    #[arg(long)]
    pub json: bool,
}

/// The figures of `sera bench geometry`.
#[derive(Debug, Clone, Serialize)]
pub struct GeometryReport {
    /// Scene name.
    pub scene: String,
    /// Single-arm FK calls per second (all links).
    pub fk_per_s: f64,
    /// Median ns per single-arm FK.
    pub fk_ns_median: f64,
    /// Dual-arm `in_collision` checks per second (both arms' FK included).
    pub collision_checks_per_s: f64,
    /// Median ns per `in_collision`.
    pub in_collision_ns_median: f64,
    /// Full `clearance` queries per second (both arms' FK included).
    pub clearance_queries_per_s: f64,
    /// Median ns per `clearance`.
    pub clearance_ns_median: f64,
    /// Swept checks of random 0.05 rad-per-joint segments per second.
    pub swept_checks_per_s: f64,
    /// Share of pool configurations in collision (any pair).
    pub pool_collision_share: f64,
    /// Threads used (1).
    pub threads: usize,
    /// Pool size.
    pub pool: usize,
    /// Seed.
    pub seed: u64,
    /// Batches per figure.
    pub batches: usize,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Times `f` over `calls` calls per batch; returns the median ns per call.
fn time_ns(batches: usize, calls: usize, mut f: impl FnMut(usize)) -> f64 {
    f(0); // warm-up
    let per_batch: Vec<f64> = (0..batches.max(1))
        .map(|_| {
            let t = Instant::now();
            for i in 0..calls {
                f(i);
            }
            t.elapsed().as_nanos() as f64 / calls as f64
        })
        .collect();
    median(per_batch)
}

/// Runs the geometry benchmark.
pub fn geometry(a: &GeometryArgs) -> Result<GeometryReport> {
    let scene = Scene::load(&a.scene)?;
    anyhow::ensure!(
        scene.arms.len() == 2,
        "bench geometry needs a two-arm scene"
    );
    anyhow::ensure!(a.pool > 0, "--pool must be positive");
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let (arm1, arm2) = (
        &scene.arms[sera_scene::OTHER].robot,
        &scene.arms[sera_scene::ADAPTIVE].robot,
    );
    let pool: Vec<(Vec<f64>, Vec<f64>)> = (0..a.pool)
        .map(|_| {
            (
                arm1.random_configuration(&mut rng),
                arm2.random_configuration(&mut rng),
            )
        })
        .collect();
    let robot = &scene.arms[sera_scene::OTHER].robot;
    let mut poses = vec![nalgebra::Isometry3::identity(); robot.links.len()];
    let n = pool.len();
    let fk_ns = time_ns(a.batches, 20_000, |i| {
        robot.fk_into(std::hint::black_box(&pool[i % n].0), &mut poses);
        std::hint::black_box(&poses);
    });
    let mut ctx = QueryContext::new(&scene);
    let mut hits = 0usize;
    for (q1, q2) in &pool {
        hits += usize::from(ctx.in_collision(q1, q2));
    }
    let coll_ns = time_ns(a.batches, 10_000, |i| {
        let (q1, q2) = &pool[i % n];
        std::hint::black_box(ctx.in_collision(std::hint::black_box(q1), q2));
    });
    let clear_ns = time_ns(a.batches, 4_000, |i| {
        let (q1, q2) = &pool[i % n];
        std::hint::black_box(ctx.clearance(std::hint::black_box(q1), q2));
    });
    let segments: Vec<_> = pool
        .iter()
        .map(|(q1, q2)| {
            let step = |q: &Vec<f64>, rng: &mut ChaCha8Rng| -> Vec<f64> {
                q.iter()
                    .map(|v| (v + rng.random_range(-0.05..0.05)).clamp(-1.5, 1.5))
                    .collect()
            };
            (
                q1.clone(),
                q2.clone(),
                step(q1, &mut rng),
                step(q2, &mut rng),
            )
        })
        .collect();
    let settings = SweptSettings::default();
    let swept_ns = time_ns(a.batches.min(7), 500, |i| {
        let (a1, a2, b1, b2) = &segments[i % n];
        std::hint::black_box(ctx.swept_check(&[a1, a2], &[b1, b2], PairMask::ALL, &settings));
    });
    Ok(GeometryReport {
        scene: scene.name.clone(),
        fk_per_s: 1e9 / fk_ns,
        fk_ns_median: fk_ns,
        collision_checks_per_s: 1e9 / coll_ns,
        in_collision_ns_median: coll_ns,
        clearance_queries_per_s: 1e9 / clear_ns,
        clearance_ns_median: clear_ns,
        swept_checks_per_s: 1e9 / swept_ns,
        pool_collision_share: hits as f64 / n as f64,
        threads: 1,
        pool: n,
        seed: a.seed,
        batches: a.batches,
    })
}

/// Dispatches `sera bench …`.
pub fn run(c: &BenchCommand) -> Result<()> {
    match c {
        BenchCommand::Geometry(a) => print_json(&geometry(a)?),
        BenchCommand::Sensors(a) => print_json(&sensors(a)?),
        BenchCommand::Generate(a) => print_json(&generate(a)?),
        BenchCommand::Vae(a) => print_json(&vae(a)?),
        BenchCommand::Replan(a) => print_json(&replan(a)?),
        BenchCommand::Table1(a) => crate::table1::run(a),
    }
}
