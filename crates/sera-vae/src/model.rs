//! The VAE: architecture, normaliser, and batch encode/decode.
//!
//! # Shapes
//! Input row (13 for two 6-DoF arms): the joints, normalised per column (`(q − mean) / std`
//! from the training split), then the flag I_F (1 safe, 0 collided) as 0/1.
//! Encoder: `13 → 450 → 250 → 100 → 2·latent` (ReLU between), split into mean and
//! log-variance. Decoder: `latent → 100 → 250 → 450 → 13`: normalised joints, then the
//! flag's logit.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::net::Dense;

/// Architecture and loss weights; `Default` = the paper's sizes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaeConfig {
    /// Joint columns (12 for two 6-DoF arms); the flag makes one more input and output.
    pub joints: usize,
    /// Encoder hidden sizes (the decoder uses them reversed): the paper's {450, 250, 100}.
    pub hidden: Vec<usize>,
    /// Latent dimension: the paper's R².
    pub latent: usize,
    /// Weight of the KL term (β), default 0.1. β = 1 with `flag_weight` = 1 is the plain
    /// evidence lower bound (unit-variance Gaussian likelihood on normalised joints,
    /// Bernoulli on the flag); on sera's data that bound lets the 12 joint terms drown the
    /// flag and the decoder predicts "safe" everywhere (see the tests). A smaller β and a
    /// heavier flag keep the safe/colliding distinction in the plane, which the roadmap
    /// needs.
    pub beta: f64,
    /// Weight of the flag's Bernoulli log-likelihood, default 10.
    pub flag_weight: f64,
}

impl Default for VaeConfig {
    fn default() -> Self {
        Self {
            joints: 12,
            hidden: vec![450, 250, 100],
            latent: 2,
            beta: 0.1,
            flag_weight: 10.0,
        }
    }
}

impl VaeConfig {
    /// Checks every size is at least 1 and both loss weights are finite and not negative.
    ///
    /// # Errors
    /// [`crate::VaeError::Setting`] naming the field, its value and the allowed range.
    pub fn validate(&self) -> crate::error::Result<()> {
        let bad = |field: &'static str, value: String, allowed: &'static str| {
            Err(crate::VaeError::Setting {
                field,
                value,
                allowed,
            })
        };
        if self.joints == 0 {
            return bad("joints", "0".into(), "at least 1");
        }
        if self.latent == 0 {
            return bad("latent", "0".into(), "at least 1");
        }
        if self.hidden.contains(&0)
            || self.hidden.iter().any(|&h| h > 65_536)
            || self.hidden.len() > 16
        {
            return bad(
                "hidden",
                format!("{:?}", self.hidden),
                "at most 16 layers of 1 to 65,536 units",
            );
        }
        if self.latent > 1_024 || self.joints > 1_024 {
            return bad(
                "latent",
                format!("latent {}, joints {}", self.latent, self.joints),
                "at most 1,024 each",
            );
        }
        for (field, v) in [("beta", self.beta), ("flag_weight", self.flag_weight)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, v.to_string(), "finite and not negative");
            }
        }
        Ok(())
    }

    /// Input (and output) width: joints + flag.
    pub fn width(&self) -> usize {
        self.joints + 1
    }

    /// `(inputs, outputs)` of every encoder layer.
    pub fn encoder_shapes(&self) -> Vec<(usize, usize)> {
        let mut sizes = vec![self.width()];
        sizes.extend(&self.hidden);
        sizes.push(2 * self.latent);
        sizes.windows(2).map(|w| (w[0], w[1])).collect()
    }

    /// `(inputs, outputs)` of every decoder layer.
    pub fn decoder_shapes(&self) -> Vec<(usize, usize)> {
        let mut sizes = vec![self.latent];
        sizes.extend(self.hidden.iter().rev());
        sizes.push(self.width());
        sizes.windows(2).map(|w| (w[0], w[1])).collect()
    }

    /// Multiply–adds of one decoder pass (per point).
    pub fn decoder_macs(&self) -> usize {
        self.decoder_shapes().iter().map(|(i, o)| i * o).sum()
    }
}

/// Per-joint normalisation, saved with the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalizer {
    /// Means of the joint columns.
    pub mean: Vec<f32>,
    /// Standard deviations (never below 1e-6).
    pub std: Vec<f32>,
}

impl Normalizer {
    /// Fits mean and std of every joint column of row-major `rows × width` data (the last
    /// column, the flag, is not normalised).
    pub fn fit(data: &[f32], width: usize) -> Self {
        let joints = width - 1;
        let rows = data.len() / width;
        let mut mean = vec![0f64; joints];
        let mut sq = vec![0f64; joints];
        for r in 0..rows {
            for j in 0..joints {
                let v = data[r * width + j] as f64;
                mean[j] += v;
                sq[j] += v * v;
            }
        }
        let n = rows.max(1) as f64;
        let std = mean
            .iter()
            .zip(&sq)
            .map(|(m, s)| ((s / n - (m / n).powi(2)).max(0.0).sqrt().max(1e-6)) as f32)
            .collect();
        Self {
            mean: mean.iter().map(|m| (m / n) as f32).collect(),
            std,
        }
    }

    /// Identity normalisation for `joints` columns.
    pub fn identity(joints: usize) -> Self {
        Self {
            mean: vec![0.0; joints],
            std: vec![1.0; joints],
        }
    }
}

/// The network and its normaliser.
#[derive(Debug, Clone, PartialEq)]
pub struct Vae {
    /// Architecture.
    pub config: VaeConfig,
    /// Joint normalisation.
    pub normalizer: Normalizer,
    /// Encoder layers (the last outputs mean and log-variance).
    pub encoder: Vec<Dense>,
    /// Decoder layers (the last outputs joints and the flag logit).
    pub decoder: Vec<Dense>,
}

/// Log-variances are clamped into this range for numerical safety.
pub const LOGVAR_RANGE: (f32, f32) = (-12.0, 8.0);

/// Buffers of one inference thread.
#[derive(Debug, Default, Clone)]
struct Buffers {
    a: Vec<f32>,
    b: Vec<f32>,
    x: Vec<f32>,
}

/// Scratch buffers for batch inference, one set per worker thread; reused across calls so
/// nothing is allocated per row (or per call once warm).
#[derive(Debug, Default, Clone)]
pub struct Scratch {
    threads: Vec<Buffers>,
}

/// Rows per inference block: large enough for an efficient matrix product, small enough
/// that the activations stay in cache.
pub const BLOCK_ROWS: usize = 2048;

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl Vae {
    /// A freshly initialised network (PyTorch-style uniform init from `seed`).
    pub fn new(config: VaeConfig, normalizer: Normalizer, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let encoder = config
            .encoder_shapes()
            .into_iter()
            .map(|(i, o)| Dense::new(i, o, &mut rng))
            .collect();
        let decoder = config
            .decoder_shapes()
            .into_iter()
            .map(|(i, o)| Dense::new(i, o, &mut rng))
            .collect();
        Self {
            config,
            normalizer,
            encoder,
            decoder,
        }
    }

    /// Normalises raw rows (`joints…, flag`) into `out`.
    pub fn normalize_into(&self, raw: &[f32], out: &mut [f32]) {
        let w = self.config.width();
        let j = self.config.joints;
        for (src, dst) in raw.chunks_exact(w).zip(out.chunks_exact_mut(w)) {
            for k in 0..j {
                dst[k] = (src[k] - self.normalizer.mean[k]) / self.normalizer.std[k];
            }
            dst[j] = src[j];
        }
    }

    /// Runs `layers` on `rows` rows of `input` (ReLU after all but the last), leaving the
    /// result in `buf.a`.
    fn run(layers: &[Dense], input: &[f32], rows: usize, buf: &mut Buffers) {
        let last = layers.len() - 1;
        let (mut cur, mut nxt) = (std::mem::take(&mut buf.a), std::mem::take(&mut buf.b));
        for (i, l) in layers.iter().enumerate() {
            nxt.resize(rows * l.outputs, 0.0);
            let src: &[f32] = if i == 0 { input } else { &cur };
            l.forward(src, rows, &mut nxt, i != last);
            std::mem::swap(&mut cur, &mut nxt);
        }
        buf.a = cur;
        buf.b = nxt;
    }

    /// Splits `rows` into one contiguous part per rayon thread and runs `part(buffers,
    /// first_row, rows)` on each in parallel; every part works in blocks of [`BLOCK_ROWS`]
    /// with single-threaded matrix products (independent blocks scale better than split
    /// products). Parts start on multiples of [`BLOCK_ROWS`], so the blocks — and every
    /// product's shape — are the same for any thread count.
    fn parallel_parts<F>(rows: usize, scratch: &mut Scratch, part: F)
    where
        F: Fn(&mut Buffers, usize, usize) + Sync,
    {
        let threads = rayon::current_num_threads()
            .max(1)
            .min(rows.div_ceil(BLOCK_ROWS).max(1));
        if scratch.threads.len() < threads {
            scratch.threads.resize(threads, Buffers::default());
        }
        let per = rows.div_ceil(BLOCK_ROWS).div_ceil(threads) * BLOCK_ROWS;
        rayon::scope(|s| {
            for (t, buf) in scratch.threads.iter_mut().take(threads).enumerate() {
                let (start, end) = (t * per, ((t + 1) * per).min(rows));
                if start >= end {
                    continue;
                }
                let part = &part;
                s.spawn(move |_| part(buf, start, end - start));
            }
        });
    }

    /// Encodes raw rows (`rows × width`: joints then flag) into posterior means and
    /// log-variances (`rows × latent` each).
    ///
    /// # Panics
    /// When the slices do not match `rows`.
    pub fn encode_batch(
        &self,
        raw: &[f32],
        mean: &mut [f32],
        logvar: &mut [f32],
        scratch: &mut Scratch,
    ) {
        let (w, l) = (self.config.width(), self.config.latent);
        let rows = raw.len() / w;
        assert!(
            mean.len() >= rows * l && logvar.len() >= rows * l,
            "encode_batch: output length"
        );
        let (mean_p, logvar_p) = (SyncPtr(mean.as_mut_ptr()), SyncPtr(logvar.as_mut_ptr()));
        Self::parallel_parts(rows, scratch, |buf, first, count| {
            for start in (first..first + count).step_by(BLOCK_ROWS) {
                let n = BLOCK_ROWS.min(first + count - start);
                let mut x = std::mem::take(&mut buf.x);
                x.resize(n * w, 0.0);
                self.normalize_into(&raw[start * w..(start + n) * w], &mut x);
                Self::run(&self.encoder, &x, n, buf);
                buf.x = x;
                // SAFETY: parts cover disjoint row ranges of the outputs, checked above.
                let (mean, logvar) = unsafe {
                    (
                        std::slice::from_raw_parts_mut(mean_p.get().add(start * l), n * l),
                        std::slice::from_raw_parts_mut(logvar_p.get().add(start * l), n * l),
                    )
                };
                for r in 0..n {
                    let h = &buf.a[r * 2 * l..(r + 1) * 2 * l];
                    mean[r * l..(r + 1) * l].copy_from_slice(&h[..l]);
                    for k in 0..l {
                        logvar[r * l + k] = h[l + k].clamp(LOGVAR_RANGE.0, LOGVAR_RANGE.1);
                    }
                }
            }
        });
    }

    /// Decodes latent points (`rows × latent`) into raw joint values (`rows × joints`,
    /// de-normalised) and the probability that the state is *safe* (flag = 1).
    ///
    /// # Panics
    /// When the slices do not match `rows`.
    pub fn decode_batch(
        &self,
        z: &[f32],
        joints: &mut [f32],
        safe_prob: &mut [f32],
        scratch: &mut Scratch,
    ) {
        let (w, l, j) = (self.config.width(), self.config.latent, self.config.joints);
        let rows = z.len() / l;
        assert!(
            joints.len() >= rows * j && safe_prob.len() >= rows,
            "decode_batch: output length"
        );
        let (joints_p, prob_p) = (
            SyncPtr(joints.as_mut_ptr()),
            SyncPtr(safe_prob.as_mut_ptr()),
        );
        Self::parallel_parts(rows, scratch, |buf, first, count| {
            for start in (first..first + count).step_by(BLOCK_ROWS) {
                let n = BLOCK_ROWS.min(first + count - start);
                Self::run(&self.decoder, &z[start * l..(start + n) * l], n, buf);
                // SAFETY: parts cover disjoint row ranges of the outputs, checked above.
                let (joints, prob) = unsafe {
                    (
                        std::slice::from_raw_parts_mut(joints_p.get().add(start * j), n * j),
                        std::slice::from_raw_parts_mut(prob_p.get().add(start), n),
                    )
                };
                for r in 0..n {
                    let y = &buf.a[r * w..(r + 1) * w];
                    for k in 0..j {
                        joints[r * j + k] = y[k] * self.normalizer.std[k] + self.normalizer.mean[k];
                    }
                    prob[r] = sigmoid(y[j]);
                }
            }
        });
    }
}

/// A raw pointer that may cross threads: each thread writes its own disjoint rows.
#[derive(Clone, Copy)]
struct SyncPtr(*mut f32);
// SAFETY: used only for disjoint writes inside one `rayon::scope`.
unsafe impl Send for SyncPtr {}
// SAFETY: as above.
unsafe impl Sync for SyncPtr {}
impl SyncPtr {
    fn get(self) -> *mut f32 {
        self.0
    }
}
