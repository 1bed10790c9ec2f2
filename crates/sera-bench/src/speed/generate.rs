//! Labelled samples per second of dataset generation (in memory, all threads).

use std::time::Instant;

use sera_scene::Scene;
use serde::Serialize;

use super::median;
use crate::BenchError;

/// `sera bench generate`: samples, runs, threads.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct GenerateSettings {
    /// Samples per timed run.
    #[arg(long, default_value_t = 200_000)]
    pub samples: u64,
    /// Timed runs; the median is reported.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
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

/// Runs the generation benchmark on `scene` (two arms).
///
/// # Errors
/// [`BenchError::Invalid`] for a scene that is not a two-arm scene or invalid settings.
pub fn run(scene: &Scene, a: &GenerateSettings) -> Result<GenerateReport, BenchError> {
    use super::invalid;
    use rayon::prelude::*;
    use sera_dataset::{Counts, DatasetSpec, Generator};
    if scene.arms.len() != 2 {
        return Err(BenchError::Invalid(
            "bench generate needs a two-arm scene".into(),
        ));
    }
    let spec = DatasetSpec {
        samples: a.samples,
        ..DatasetSpec::default()
    };
    spec.validate().map_err(invalid)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .map_err(invalid)?;
    let generator = Generator::new(scene, spec.clone()).map_err(invalid)?;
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
