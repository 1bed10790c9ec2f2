//! VAE batch decoding, encoding and training throughput (all threads).

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::median;
use crate::BenchError;

/// `sera bench vae`: batch sizes, runs, threads.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct VaeSettings {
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

/// Runs the VAE benchmark on random data (the speed does not depend on the values), with
/// the paper's architecture.
///
/// # Errors
/// [`BenchError::Invalid`] when the thread pool cannot be built.
pub fn run(a: &VaeSettings) -> Result<VaeReport, BenchError> {
    use sera_vae::{Normalizer, Scratch, TrainConfig, Trainer, Vae, VaeConfig};
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .start_handler(|_| sera_vae::flush_denormals())
        .build()
        .map_err(super::invalid)?;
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
