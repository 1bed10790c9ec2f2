//! The statistics of reports: Wilson score intervals for success ratios, nearest-rank
//! quantiles, means that say when there is nothing to average.

/// Wilson score interval (95%) of `k` successes in `n` trials; `(0, 1)` for `n = 0`.
///
/// ```
/// let (lo, hi) = sera_bench::stats::wilson(50, 100);
/// assert!((lo - 0.4038).abs() < 1e-3 && (hi - 0.5962).abs() < 1e-3);
/// ```
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, n, p) = (1.96f64, n as f64, k as f64 / n as f64);
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * ((p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt()) / d;
    ((c - h).max(0.0), (c + h).min(1.0))
}

/// The `p`-quantile of `v` (nearest rank on the sorted values); `None` when empty.
///
/// ```
/// assert_eq!(sera_bench::stats::quantile(&[3.0, 1.0, 2.0], 0.5), Some(2.0));
/// assert_eq!(sera_bench::stats::quantile(&[], 0.5), None);
/// ```
pub fn quantile(v: &[f64], p: f64) -> Option<f64> {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let last = v.len().checked_sub(1)?;
    Some(v[((last as f64) * p.clamp(0.0, 1.0)).round() as usize])
}

/// The mean of `v`; `None` when empty.
pub fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}
