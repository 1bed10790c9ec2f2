//! How fast each step runs: `sera bench geometry | sensors | generate | vae | replan`, each
//! a settings struct (the command's arguments) and a `run` returning a report that prints
//! as JSON. Medians over batches: these machines are shared and noisy, so a single timing
//! means little; nothing here is asserted by a test.

use std::time::Instant;

pub mod generate;
pub mod geometry;
pub mod replan;
pub mod sensors;
pub mod vae;

/// The median of the timings ([`crate::stats::quantile`] at 0.5; NaN for none).
pub(crate) fn median(v: Vec<f64>) -> f64 {
    crate::stats::quantile(&v, 0.5).unwrap_or(f64::NAN)
}

/// Times `f` over `calls` calls per batch; returns the median ns per call.
pub(crate) fn time_ns(batches: usize, calls: usize, mut f: impl FnMut(usize)) -> f64 {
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

/// Any error as [`crate::BenchError::Invalid`] (the benchmarks' inputs are the user's).
pub(crate) fn invalid(e: impl std::fmt::Display) -> crate::BenchError {
    crate::BenchError::Invalid(e.to_string())
}
