//! FK, collision, clearance and swept-check throughput on one core.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};
use serde::Serialize;

use super::time_ns;
use crate::BenchError;

/// `sera bench geometry`: the configuration pool and the batches.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct GeometrySettings {
    /// Seed of the random configuration pool.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Configurations in the pool (cycled through).
    #[arg(long, default_value_t = 1024)]
    pub pool: usize,
    /// Timed batches; the median batch is reported.
    #[arg(long, default_value_t = 21)]
    pub batches: usize,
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
    /// The same three figures on a pool of collision-free configurations only (random
    /// draws kept when free; segments start there): where a planner's checks say "free"
    /// and no early exit helps.
    pub free: FreeFigures,
    /// Threads used (1).
    pub threads: usize,
    /// Pool size.
    pub pool: usize,
    /// Seed.
    pub seed: u64,
    /// Batches per figure.
    pub batches: usize,
}

/// Figures on collision-free configurations.
#[derive(Debug, Clone, Serialize)]
pub struct FreeFigures {
    /// Collision-free configurations found (of at most 200 draws per kept one).
    pub pool: usize,
    /// Median ns per `in_collision`.
    pub in_collision_ns_median: f64,
    /// Median ns per `clearance`.
    pub clearance_ns_median: f64,
    /// Median ns per swept check of a 0.05 rad-per-joint segment from a free start.
    pub swept_ns_median: f64,
    /// Share of those segments found free.
    pub swept_free_share: f64,
}

/// A segment of at most 0.05 rad per joint from `q`, inside the robot's limits.
fn nudge(robot: &sera_robot::RobotModel, q: &[f64], rng: &mut ChaCha8Rng) -> Vec<f64> {
    q.iter()
        .zip(robot.dof_limits())
        .map(|(v, (lo, hi))| (v + rng.random_range(-0.05..0.05)).clamp(lo, hi))
        .collect()
}

/// Runs the geometry benchmark on `scene` (two arms).
///
/// # Errors
/// [`BenchError::Invalid`] for a scene that is not a two-arm scene or an empty pool.
pub fn run(scene: &Scene, a: &GeometrySettings) -> Result<GeometryReport, BenchError> {
    if scene.arms.len() != 2 {
        return Err(BenchError::Invalid(
            "bench geometry needs a two-arm scene".into(),
        ));
    }
    if a.pool == 0 {
        return Err(BenchError::Invalid("--pool must be positive".into()));
    }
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
    let mut ctx = QueryContext::new(scene);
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
    let segments_from = |pool: &[(Vec<f64>, Vec<f64>)], rng: &mut ChaCha8Rng| -> Vec<_> {
        pool.iter()
            .map(|(q1, q2)| {
                (
                    q1.clone(),
                    q2.clone(),
                    nudge(arm1, q1, rng),
                    nudge(arm2, q2, rng),
                )
            })
            .collect::<Vec<_>>()
    };
    let segments = segments_from(&pool, &mut rng);
    let settings = SweptSettings::default();
    let swept_ns = time_ns(a.batches.min(7), 500, |i| {
        let (a1, a2, b1, b2) = &segments[i % n];
        std::hint::black_box(ctx.swept_check(&[a1, a2], &[b1, b2], PairMask::ALL, &settings));
    });
    let mut free_pool = Vec::new();
    let mut draws = 0usize;
    while free_pool.len() < a.pool && draws < 200 * a.pool {
        draws += 1;
        let (q1, q2) = (
            arm1.random_configuration(&mut rng),
            arm2.random_configuration(&mut rng),
        );
        if !ctx.in_collision(&q1, &q2) {
            free_pool.push((q1, q2));
        }
    }
    let free = if free_pool.is_empty() {
        FreeFigures {
            pool: 0,
            in_collision_ns_median: f64::NAN,
            clearance_ns_median: f64::NAN,
            swept_ns_median: f64::NAN,
            swept_free_share: f64::NAN,
        }
    } else {
        let m = free_pool.len();
        let segments = segments_from(&free_pool, &mut rng);
        let swept_free = segments
            .iter()
            .filter(|(a1, a2, b1, b2)| {
                ctx.swept_check(&[a1, a2], &[b1, b2], PairMask::ALL, &settings)
                    .is_free()
            })
            .count();
        FreeFigures {
            pool: m,
            in_collision_ns_median: time_ns(a.batches, 10_000, |i| {
                let (q1, q2) = &free_pool[i % m];
                std::hint::black_box(ctx.in_collision(std::hint::black_box(q1), q2));
            }),
            clearance_ns_median: time_ns(a.batches, 4_000, |i| {
                let (q1, q2) = &free_pool[i % m];
                std::hint::black_box(ctx.clearance(std::hint::black_box(q1), q2));
            }),
            swept_ns_median: time_ns(a.batches.min(7), 500, |i| {
                let (a1, a2, b1, b2) = &segments[i % m];
                std::hint::black_box(ctx.swept_check(
                    &[a1, a2],
                    &[b1, b2],
                    PairMask::ALL,
                    &settings,
                ));
            }),
            swept_free_share: swept_free as f64 / m as f64,
        }
    };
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
        free,
        threads: 1,
        pool: n,
        seed: a.seed,
        batches: a.batches,
    })
}
