//! Training: Adam on minibatches of the negative evidence lower bound.
//!
//! Per sample (normalised joints `x`, flag `f`, decoder output `y`, posterior `μ, log σ²`):
//! `loss = ½ Σ_j (y_j − x_j)²  +  w_f · BCE(y_flag, f)  +  β · ½ Σ_k (σ_k² + μ_k² − 1 − log σ_k²)`,
//! averaged over the batch: a unit-variance Gaussian likelihood for the joints, a Bernoulli
//! likelihood for the flag, and the KL divergence to N(0, I). Validation uses the same loss
//! with `z = μ` (no sampling), so it is deterministic.

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::model::{Vae, LOGVAR_RANGE};
use crate::net::{relu_backward, Dense};

/// Optimiser and schedule; `Default` = sera's values (the paper gives none).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Adam learning rate (default 1e-3).
    pub learning_rate: f64,
    /// Minibatch size (default 256).
    pub batch_size: usize,
    /// Most epochs (default 30).
    pub epochs: usize,
    /// Stop after this many epochs without a better validation loss (default 4).
    pub patience: usize,
    /// Share of rows held out for validation (default 0.1).
    pub validation_share: f64,
    /// Seed of initialisation, split, shuffling and sampling (default 0).
    pub seed: u64,
    /// Adam β₁ (0.9), β₂ (0.999), ε (1e-8).
    pub adam: [f64; 3],
    /// Data-parallel parts of a batch (default 2, at least 64 rows each): each part's
    /// gradient is computed on its own and the parts are summed in order, so the weights
    /// depend on this number and never on how many threads run the parts.
    pub parts: usize,
}

impl TrainConfig {
    /// Checks the optimiser's settings: a finite positive learning rate, batches and epochs
    /// of at least 1, a validation share strictly between 0 and 1, Adam's β in \[0, 1) and
    /// a positive ε.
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
        let lr = self.learning_rate;
        if !(lr.is_finite() && lr > 0.0 && lr <= 1.0) {
            return bad("learning_rate", lr.to_string(), "finite, in (0, 1]");
        }
        if self.batch_size == 0 || self.batch_size > 1_000_000 {
            return bad("batch_size", self.batch_size.to_string(), "1 to 1,000,000");
        }
        if !(1..=64).contains(&self.parts) {
            return bad("parts", self.parts.to_string(), "1 to 64");
        }
        if self.epochs == 0 || self.epochs > 1_000_000 {
            return bad("epochs", self.epochs.to_string(), "1 to 1,000,000");
        }
        let v = self.validation_share;
        if !(v > 0.0 && v < 1.0) {
            return bad(
                "validation_share",
                v.to_string(),
                "strictly between 0 and 1",
            );
        }
        let [b1, b2, eps] = self.adam;
        if !([b1, b2].iter().all(|b| (0.0..1.0).contains(b)) && eps.is_finite() && eps > 0.0) {
            return bad(
                "adam",
                format!("{:?}", self.adam),
                "β₁, β₂ in [0, 1), ε finite and > 0",
            );
        }
        Ok(())
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            learning_rate: 1e-3,
            batch_size: 256,
            epochs: 30,
            patience: 4,
            validation_share: 0.1,
            seed: 0,
            adam: [0.9, 0.999, 1e-8],
            parts: 2,
        }
    }
}

/// Loss terms, averaged per sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Losses {
    /// The objective.
    pub total: f64,
    /// `½ Σ (y − x)²` over the normalised joints.
    pub reconstruction: f64,
    /// Flag binary cross-entropy.
    pub flag: f64,
    /// KL divergence to the prior.
    pub kl: f64,
}

/// Adam moments of one layer.
#[derive(Debug, Clone, PartialEq)]
pub struct Moments {
    /// First moments (weights, bias).
    pub m: (Vec<f32>, Vec<f32>),
    /// Second moments (weights, bias).
    pub v: (Vec<f32>, Vec<f32>),
}

impl Moments {
    /// Zero moments for `l`.
    pub fn zeros(l: &Dense) -> Self {
        Self {
            m: (vec![0.0; l.w.len()], vec![0.0; l.b.len()]),
            v: (vec![0.0; l.w.len()], vec![0.0; l.b.len()]),
        }
    }

    /// One Adam update of `layer` from its gradients `(gw, gb)`, with the bias-corrected
    /// step size `lr` and decay rates `b1`, `b2`.
    #[allow(clippy::too_many_arguments)]
    pub fn adam(
        &mut self,
        layer: &mut Dense,
        gw: &[f32],
        gb: &[f32],
        lr: f32,
        b1: f32,
        b2: f32,
        eps: f32,
    ) {
        let update = |p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]| {
            for (p, (g, (m, v))) in p
                .iter_mut()
                .zip(g.iter().zip(m.iter_mut().zip(v.iter_mut())))
            {
                *m = b1 * *m + (1.0 - b1) * g;
                *v = b2 * *v + (1.0 - b2) * g * g;
                *p -= lr * *m / (v.sqrt() + eps);
            }
        };
        update(&mut layer.w, gw, &mut self.m.0, &mut self.v.0);
        update(&mut layer.b, gb, &mut self.m.1, &mut self.v.1);
    }
}

/// Per-step buffers (allocated once per batch size).
#[derive(Debug, Default, Clone)]
struct Workspace {
    rows: usize,
    enc: Vec<Vec<f32>>,
    dec: Vec<Vec<f32>>,
    z: Vec<f32>,
    eps: Vec<f32>,
    d1: Vec<f32>,
    d2: Vec<f32>,
    grads: Vec<(Vec<f32>, Vec<f32>)>,
}

/// The model under training with its optimiser state.
#[derive(Debug, Clone)]
pub struct Trainer {
    /// The model.
    pub vae: Vae,
    /// Settings.
    pub config: TrainConfig,
    /// Adam moments, encoder layers then decoder layers.
    pub moments: Vec<Moments>,
    /// Adam steps taken.
    pub steps: u64,
    /// One workspace per data-parallel part of a batch.
    parts: Vec<Workspace>,
}

fn bce_with_logit(l: f32, f: f32) -> f32 {
    l.max(0.0) - l * f + (-l.abs()).exp().ln_1p()
}

fn prepare(v: &Vae, ws: &mut Workspace, rows: usize) {
    if ws.rows == rows {
        return;
    }
    let l = v.config.latent;
    let widest = v
        .encoder
        .iter()
        .chain(&v.decoder)
        .map(|d| d.outputs.max(d.inputs))
        .max()
        .unwrap_or(1);
    *ws = Workspace {
        rows,
        enc: v
            .encoder
            .iter()
            .map(|d| vec![0.0; rows * d.outputs])
            .collect(),
        dec: v
            .decoder
            .iter()
            .map(|d| vec![0.0; rows * d.outputs])
            .collect(),
        z: vec![0.0; rows * l],
        eps: vec![0.0; rows * l],
        d1: vec![0.0; rows * widest],
        d2: vec![0.0; rows * widest],
        grads: v
            .encoder
            .iter()
            .chain(&v.decoder)
            .map(|d| (vec![0.0; d.w.len()], vec![0.0; d.b.len()]))
            .collect(),
    };
}

/// Forward pass on normalised rows `x` (`rows × width`); `eps` = `None` uses `z = μ`.
fn forward(vae: &Vae, ws: &mut Workspace, x: &[f32], rows: usize, eps: Option<&[f32]>) {
    prepare(vae, ws, rows);
    let l = vae.config.latent;
    let ne = vae.encoder.len();
    for (i, layer) in vae.encoder.iter().enumerate() {
        let (before, after) = ws.enc.split_at_mut(i);
        let input: &[f32] = if i == 0 { x } else { &before[i - 1] };
        layer.forward(input, rows, &mut after[0], i + 1 != ne);
    }
    let head = &mut ws.enc[ne - 1];
    for r in 0..rows {
        for k in 0..l {
            let lv = &mut head[r * 2 * l + l + k];
            *lv = lv.clamp(LOGVAR_RANGE.0, LOGVAR_RANGE.1);
            let mu = head[r * 2 * l + k];
            let e = eps.map_or(0.0, |e| e[r * l + k]);
            ws.eps[r * l + k] = e;
            ws.z[r * l + k] = mu + (0.5 * head[r * 2 * l + l + k]).exp() * e;
        }
    }
    let nd = vae.decoder.len();
    for (i, layer) in vae.decoder.iter().enumerate() {
        let (before, after) = ws.dec.split_at_mut(i);
        let input: &[f32] = if i == 0 { &ws.z } else { &before[i - 1] };
        layer.forward(input, rows, &mut after[0], i + 1 != nd);
    }
}

/// Loss (summed terms ÷ `total_rows`) of the last forward pass against `x`; when `grad` is set, leaves `dL/dy` in
/// `ws.d1`.
fn loss(
    vae: &Vae,
    ws: &mut Workspace,
    x: &[f32],
    rows: usize,
    total_rows: usize,
    grad: bool,
) -> Losses {
    let (w, j, l) = (vae.config.width(), vae.config.joints, vae.config.latent);
    let (beta, fw) = (vae.config.beta, vae.config.flag_weight as f32);
    let y = ws.dec.last().map(Vec::as_slice).unwrap_or(&[]);
    let head = ws.enc.last().map(Vec::as_slice).unwrap_or(&[]);
    let inv = 1.0 / total_rows as f32;
    let (mut rec, mut bce, mut kl) = (0f64, 0f64, 0f64);
    for r in 0..rows {
        for k in 0..j {
            let d = y[r * w + k] - x[r * w + k];
            rec += 0.5 * (d * d) as f64;
            if grad {
                ws.d1[r * w + k] = d * inv;
            }
        }
        let (logit, f) = (y[r * w + j], x[r * w + j]);
        bce += bce_with_logit(logit, f) as f64;
        if grad {
            ws.d1[r * w + j] = fw * (1.0 / (1.0 + (-logit).exp()) - f) * inv;
        }
        for k in 0..l {
            let (mu, lv) = (head[r * 2 * l + k] as f64, head[r * 2 * l + l + k] as f64);
            kl += 0.5 * (lv.exp() + mu * mu - 1.0 - lv);
        }
    }
    let n = total_rows as f64;
    let (rec, bce, kl) = (rec / n, bce / n, kl / n);
    Losses {
        total: rec + vae.config.flag_weight * bce + beta * kl,
        reconstruction: rec,
        flag: bce,
        kl,
    }
}

/// Gradients of the last forward/loss pass into `ws.grads`.
fn backward(vae: &Vae, ws: &mut Workspace, x: &[f32], rows: usize, total_rows: usize) {
    let l = vae.config.latent;
    let beta = vae.config.beta as f32;
    let (ne, nd) = (vae.encoder.len(), vae.decoder.len());
    let inv = 1.0 / total_rows as f32;
    // Decoder, from dL/dy in d1 down to dL/dz.
    for i in (0..nd).rev() {
        let layer = &vae.decoder[i];
        let input: &[f32] = if i == 0 { &ws.z } else { &ws.dec[i - 1] };
        let (gw, gb) = &mut ws.grads[ne + i];
        let dy = &ws.d1[..rows * layer.outputs];
        let dx = &mut ws.d2[..rows * layer.inputs];
        layer.backward(input, dy, rows, gw, gb, Some(dx));
        if i > 0 {
            relu_backward(dx, &ws.dec[i - 1]);
        }
        std::mem::swap(&mut ws.d1, &mut ws.d2);
    }
    // Through the reparameterisation and the KL term into the encoder head (d2).
    let head = &ws.enc[ne - 1];
    for r in 0..rows {
        for k in 0..l {
            let dz = ws.d1[r * l + k];
            let (mu, lv) = (head[r * 2 * l + k], head[r * 2 * l + l + k]);
            let s = (0.5 * lv).exp();
            ws.d2[r * 2 * l + k] = dz + beta * mu * inv;
            ws.d2[r * 2 * l + l + k] =
                dz * ws.eps[r * l + k] * 0.5 * s + beta * 0.5 * (lv.exp() - 1.0) * inv;
        }
    }
    std::mem::swap(&mut ws.d1, &mut ws.d2);
    for i in (0..ne).rev() {
        let layer = &vae.encoder[i];
        let input: &[f32] = if i == 0 { x } else { &ws.enc[i - 1] };
        let (gw, gb) = &mut ws.grads[i];
        let dy = &ws.d1[..rows * layer.outputs];
        if i > 0 {
            let dx = &mut ws.d2[..rows * layer.inputs];
            layer.backward(input, dy, rows, gw, gb, Some(dx));
            relu_backward(dx, &ws.enc[i - 1]);
            std::mem::swap(&mut ws.d1, &mut ws.d2);
        } else {
            layer.backward(input, dy, rows, gw, gb, None);
        }
    }
}

impl Trainer {
    /// A trainer for `vae`.
    pub fn new(vae: Vae, config: TrainConfig) -> Self {
        let moments = vae
            .encoder
            .iter()
            .chain(&vae.decoder)
            .map(Moments::zeros)
            .collect();
        Self {
            vae,
            config,
            moments,
            steps: 0,
            parts: Vec::new(),
        }
    }

    fn adam(&mut self) {
        self.steps += 1;
        let [b1, b2, eps] = self.config.adam;
        let t = self.steps as i32;
        let lr =
            (self.config.learning_rate * (1.0 - b2.powi(t)).sqrt() / (1.0 - b1.powi(t))) as f32;
        let (b1, b2, eps) = (b1 as f32, b2 as f32, eps as f32);
        let layers = self
            .vae
            .encoder
            .iter_mut()
            .chain(self.vae.decoder.iter_mut());
        for ((layer, mo), (gw, gb)) in layers.zip(&mut self.moments).zip(&self.parts[0].grads) {
            mo.adam(layer, gw, gb, lr, b1, b2, eps);
        }
    }

    /// Forward, loss and (when `grad`) backward of normalised rows `x` split into
    /// data-parallel parts, gradients summed into part 0. Returns the batch's losses.
    fn pass(&mut self, x: &[f32], eps: Option<&[f32]>, grad: bool) -> Losses {
        let w = self.vae.config.width();
        let l = self.vae.config.latent;
        let rows = x.len() / w;
        // A fixed number of parts (of at least 64 rows), whatever the thread count: each
        // runs its products on one thread, and the sum below goes in part order.
        let n_parts = self.config.parts.clamp(1, (rows / 64).max(1));
        if self.parts.len() < n_parts {
            self.parts.resize(n_parts, Workspace::default());
        }
        let per = rows.div_ceil(n_parts);
        let vae = &self.vae;
        let mut results = vec![Losses::default(); n_parts];
        rayon::scope(|s| {
            for ((p, ws), out) in self
                .parts
                .iter_mut()
                .take(n_parts)
                .enumerate()
                .zip(results.iter_mut())
            {
                let (start, end) = (p * per, ((p + 1) * per).min(rows));
                if start >= end {
                    ws.grads.iter_mut().for_each(|(a, b)| {
                        a.fill(0.0);
                        b.fill(0.0)
                    });
                    continue;
                }
                let xs = &x[start * w..end * w];
                let es = eps.map(|e| &e[start * l..end * l]);
                s.spawn(move |_| {
                    forward(vae, ws, xs, end - start, es);
                    *out = loss(vae, ws, xs, end - start, rows, grad);
                    if grad {
                        backward(vae, ws, xs, end - start, rows);
                    }
                });
            }
        });
        if grad && n_parts > 1 {
            let (first, rest) = self.parts.split_at_mut(1);
            for other in rest.iter().take(n_parts - 1) {
                for ((gw, gb), (ow, ob)) in first[0].grads.iter_mut().zip(&other.grads) {
                    gw.iter_mut().zip(ow).for_each(|(a, b)| *a += b);
                    gb.iter_mut().zip(ob).for_each(|(a, b)| *a += b);
                }
            }
        }
        results.iter().fold(Losses::default(), |a, b| Losses {
            total: a.total + b.total,
            reconstruction: a.reconstruction + b.reconstruction,
            flag: a.flag + b.flag,
            kl: a.kl + b.kl,
        })
    }

    /// One Adam step on normalised rows `x` with reparameterisation noise `eps`
    /// (`rows × latent`); returns the batch's losses before the step.
    pub fn step(&mut self, x: &[f32], eps: &[f32]) -> Losses {
        let losses = self.pass(x, Some(eps), true);
        self.adam();
        losses
    }

    /// Gradients of the loss on `x` with noise `eps`, flattened in layer order (weights then
    /// bias per layer, encoder first) — for gradient checks.
    pub fn gradients(&mut self, x: &[f32], eps: &[f32]) -> (Losses, Vec<f32>) {
        let losses = self.pass(x, Some(eps), true);
        let g = self.parts[0]
            .grads
            .iter()
            .flat_map(|(w, b)| w.iter().chain(b.iter()).copied())
            .collect();
        (losses, g)
    }

    /// Loss on `x` with noise `eps` (no gradients).
    pub fn loss_with(&mut self, x: &[f32], eps: &[f32]) -> Losses {
        self.pass(x, Some(eps), false)
    }

    /// Deterministic loss (`z = μ`) of normalised rows, in blocks.
    pub fn evaluate(&mut self, x: &[f32]) -> Losses {
        let w = self.vae.config.width();
        let rows = x.len() / w;
        let block = 4096;
        let mut sum = Losses::default();
        for start in (0..rows).step_by(block) {
            let n = block.min(rows - start);
            let l = self.pass(&x[start * w..(start + n) * w], None, false);
            let f = n as f64 / rows as f64;
            sum.total += l.total * f;
            sum.reconstruction += l.reconstruction * f;
            sum.flag += l.flag * f;
            sum.kl += l.kl * f;
        }
        sum
    }

    /// One epoch over normalised rows `x`: shuffled by `(seed, epoch)`, noise from the same
    /// stream; `batch_done(batches_done, batches)` after every batch. Returns the mean
    /// training losses.
    pub fn epoch(
        &mut self,
        x: &[f32],
        epoch: u64,
        batch_done: &mut dyn FnMut(usize, usize),
    ) -> Losses {
        let w = self.vae.config.width();
        let l = self.vae.config.latent;
        let rows = x.len() / w;
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed ^ 0x5e7a);
        rng.set_stream(epoch);
        let mut order: Vec<usize> = (0..rows).collect();
        order.shuffle(&mut rng);
        let bs = self.config.batch_size.max(1);
        let batches = rows.div_ceil(bs);
        let mut batch = vec![0f32; bs * w];
        let mut eps = vec![0f32; bs * l];
        let mut sum = Losses::default();
        for (bi, idx) in order.chunks(bs).enumerate() {
            let n = idx.len();
            for (r, &i) in idx.iter().enumerate() {
                batch[r * w..(r + 1) * w].copy_from_slice(&x[i * w..(i + 1) * w]);
            }
            for e in &mut eps[..n * l] {
                *e = StandardNormal.sample(&mut rng);
            }
            let ls = self.step(&batch[..n * w], &eps[..n * l]);
            let f = n as f64 / rows as f64;
            sum.total += ls.total * f;
            sum.reconstruction += ls.reconstruction * f;
            sum.flag += ls.flag * f;
            sum.kl += ls.kl * f;
            batch_done(bi + 1, batches);
        }
        sum
    }
}
