//! MPNet's two networks, trained end to end: the obstacle encoder (occupancy grid → code)
//! and the planning network (code, current state, goal → next state), with dropout that
//! stays on when planning — MPNet's source of stochasticity, so a failed attempt is not
//! simply repeated.
//!
//! States are joint angles divided by `scale` (π). Hidden layers use ReLU; the code and the
//! output are linear. The loss is the mean squared error of the predicted next state.
//! Built on `sera_vae::net` (hand-written dense layers on GEMM), like the VAE.

use rand::Rng;
use sera_vae::net::{relu_backward, Dense};
use sera_vae::train::Moments;
use serde::{Deserialize, Serialize};

use super::grid::ObstacleGrid;

/// `(inputs, outputs)` of each layer.
pub type Shapes = Vec<(usize, usize)>;

/// `(weights, bias)` gradients of each layer.
pub type Gradients = Vec<(Vec<f32>, Vec<f32>)>;

/// The architecture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MpnetConfig {
    /// The encoder's input grid.
    pub grid: ObstacleGrid,
    /// Hidden widths of the obstacle encoder.
    pub encoder: Vec<usize>,
    /// Width of the obstacle code.
    pub code: usize,
    /// Hidden widths of the planning network.
    pub planner: Vec<usize>,
    /// Joints of the planning arm.
    pub dof: usize,
    /// Dropout probability of the planning network's hidden layers (training and planning).
    pub dropout: f32,
    /// States are divided by this (rad).
    pub scale: f64,
}

impl MpnetConfig {
    /// sera's default: encoder {128} → 16, planner {256, 128, 64}, dropout 0.2 (MPNet's
    /// planner is deeper and wider for 7-DoF arms with 2,800-point clouds; this scene's
    /// input is a 240-cell grid).
    pub fn new(grid: ObstacleGrid, dof: usize) -> Self {
        Self {
            grid,
            encoder: vec![128],
            code: 16,
            planner: vec![256, 128, 64],
            dof,
            dropout: 0.2,
            scale: std::f64::consts::PI,
        }
    }

    /// `(inputs, outputs)` of the encoder's layers, then of the planner's.
    pub fn shapes(&self) -> (Shapes, Shapes) {
        let chain = |first: usize, hidden: &[usize], last: usize| {
            let mut w = vec![first];
            w.extend_from_slice(hidden);
            w.push(last);
            w.windows(2).map(|p| (p[0], p[1])).collect::<Vec<_>>()
        };
        (
            chain(self.grid.cells(), &self.encoder, self.code),
            chain(self.code + 2 * self.dof, &self.planner, self.dof),
        )
    }
}

/// The two networks.
#[derive(Debug, Clone, PartialEq)]
pub struct Mpnet {
    /// Architecture.
    pub config: MpnetConfig,
    /// Obstacle encoder layers.
    pub encoder: Vec<Dense>,
    /// Planning network layers.
    pub planner: Vec<Dense>,
}

/// Activations of one forward pass (kept for the backward pass).
#[derive(Debug, Default, Clone)]
struct Pass {
    rows: usize,
    grid: Vec<f32>,
    enc: Vec<Vec<f32>>,
    input: Vec<f32>,
    plan: Vec<Vec<f32>>,
    masks: Vec<Vec<f32>>,
}

impl Mpnet {
    /// Fresh weights (PyTorch's default initialisation).
    pub fn new(config: MpnetConfig, rng: &mut impl Rng) -> Self {
        let (e, p) = config.shapes();
        Self {
            encoder: e.iter().map(|&(i, o)| Dense::new(i, o, rng)).collect(),
            planner: p.iter().map(|&(i, o)| Dense::new(i, o, rng)).collect(),
            config,
        }
    }

    /// The obstacle code of one occupancy grid.
    pub fn encode(&self, grid: &[f32]) -> Vec<f32> {
        let mut x = grid.to_vec();
        let last = self.encoder.len().saturating_sub(1);
        for (l, layer) in self.encoder.iter().enumerate() {
            let mut y = vec![0.0; layer.outputs];
            layer.forward(&x, 1, &mut y, l < last);
            x = y;
        }
        x
    }

    /// The next state from `q` toward `goal` under obstacle `code`; with `rng`, dropout is
    /// applied (MPNet plans with dropout on), without it the network is deterministic.
    pub fn step(
        &self,
        code: &[f32],
        q: &[f64],
        goal: &[f64],
        rng: Option<&mut dyn rand::RngCore>,
    ) -> Vec<f64> {
        let s = self.config.scale;
        let mut x: Vec<f32> = code.to_vec();
        x.extend(q.iter().map(|v| (v / s) as f32));
        x.extend(goal.iter().map(|v| (v / s) as f32));
        let last = self.planner.len() - 1;
        let p = self.config.dropout;
        let mut rng = rng;
        for (l, layer) in self.planner.iter().enumerate() {
            let mut y = vec![0.0; layer.outputs];
            layer.forward(&x, 1, &mut y, l < last);
            if l < last && p > 0.0 {
                if let Some(r) = rng.as_deref_mut() {
                    for v in &mut y {
                        *v = if r.random::<f32>() < p {
                            0.0
                        } else {
                            *v / (1.0 - p)
                        };
                    }
                }
            }
            x = y;
        }
        x.iter().map(|&v| f64::from(v) * s).collect()
    }

    /// Forward pass of a batch: `grid` rows × cells, `states` rows × 2·dof (normalised
    /// current and goal), dropout masks drawn from `rng`. Returns the output (rows × dof).
    fn forward(&self, pass: &mut Pass, rng: &mut impl Rng) -> Vec<f32> {
        let rows = pass.rows;
        let mut x = pass.grid.clone();
        pass.enc.clear();
        let last_e = self.encoder.len() - 1;
        for (l, layer) in self.encoder.iter().enumerate() {
            let mut y = vec![0.0; rows * layer.outputs];
            layer.forward(&x, rows, &mut y, l < last_e);
            pass.enc.push(y.clone());
            x = y;
        }
        // Planner input: [code | states].
        let (c, w) = (self.config.code, 2 * self.config.dof);
        let states = std::mem::take(&mut pass.input);
        let mut input = vec![0.0; rows * (c + w)];
        for r in 0..rows {
            input[r * (c + w)..r * (c + w) + c].copy_from_slice(&x[r * c..(r + 1) * c]);
            input[r * (c + w) + c..(r + 1) * (c + w)].copy_from_slice(&states[r * w..(r + 1) * w]);
        }
        pass.input = input;
        pass.plan.clear();
        pass.masks.clear();
        let p = self.config.dropout;
        let last = self.planner.len() - 1;
        let mut x = pass.input.clone();
        for (l, layer) in self.planner.iter().enumerate() {
            let mut y = vec![0.0; rows * layer.outputs];
            layer.forward(&x, rows, &mut y, l < last);
            if l < last {
                let mask: Vec<f32> = (0..y.len())
                    .map(|_| {
                        if p > 0.0 && rng.random::<f32>() < p {
                            0.0
                        } else {
                            1.0 / (1.0 - p)
                        }
                    })
                    .collect();
                for (v, m) in y.iter_mut().zip(&mask) {
                    *v *= m;
                }
                pass.masks.push(mask);
            }
            pass.plan.push(y.clone());
            x = y;
        }
        x
    }
}

/// Training samples: per demonstration an occupancy grid, per sample the demonstration it
/// belongs to, the (unnormalised) current state and goal, and the next state.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Samples {
    /// Grid cells.
    pub cells: usize,
    /// Joints.
    pub dof: usize,
    /// `demos × cells` occupancy values.
    pub grids: Vec<f32>,
    /// The demonstration of each sample.
    pub demo: Vec<u32>,
    /// `samples × 2·dof`: current state, goal (rad).
    pub states: Vec<f64>,
    /// `samples × dof`: the next state (rad).
    pub next: Vec<f64>,
}

impl Samples {
    /// Samples held.
    pub fn len(&self) -> usize {
        self.demo.len()
    }

    /// None held?
    pub fn is_empty(&self) -> bool {
        self.demo.is_empty()
    }

    /// Adds a demonstration: its grid and its path, as (state, goal) → next pairs in both
    /// directions (bidirectional planning runs the network from the goal side too).
    pub fn add_path(&mut self, grid: &[f32], path: &[Vec<f64>]) {
        let d = (self.grids.len() / self.cells.max(1)) as u32;
        self.grids.extend_from_slice(grid);
        for dir in [false, true] {
            let p: Vec<&Vec<f64>> = if dir {
                path.iter().rev().collect()
            } else {
                path.iter().collect()
            };
            let Some(goal) = p.last() else { continue };
            for w in p.windows(2) {
                self.demo.push(d);
                self.states.extend_from_slice(w[0]);
                self.states.extend_from_slice(goal);
                self.next.extend_from_slice(w[1]);
            }
        }
    }
}

/// Training settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainSettings {
    /// Passes over the samples.
    pub epochs: usize,
    /// Rows per Adam step.
    pub batch: usize,
    /// Adam step size.
    pub learning_rate: f64,
    /// Shuffling and dropout seed.
    pub seed: u64,
    /// Share of demonstrations held out for validation.
    pub validation: f64,
}

impl Default for TrainSettings {
    fn default() -> Self {
        Self {
            epochs: 60,
            batch: 128,
            learning_rate: 1e-3,
            seed: 0,
            validation: 0.1,
        }
    }
}

/// Training's record.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Mean training loss per epoch (normalised units, squared).
    pub train_loss: Vec<f64>,
    /// Validation loss per epoch (dropout on, like planning).
    pub validation_loss: Vec<f64>,
    /// Training samples.
    pub train_samples: usize,
    /// Validation samples.
    pub validation_samples: usize,
    /// RMS joint error of a predicted next state on the validation samples (rad).
    pub validation_rms_rad: f64,
    /// The same for "predict the current state again" (a network that learned nothing).
    pub baseline_rms_rad: f64,
}

/// MPNet with its optimiser state.
#[derive(Debug)]
pub struct Trainer {
    /// The networks.
    pub net: Mpnet,
    moments: Vec<Moments>,
    steps: u64,
    rng: rand_chacha::ChaCha8Rng,
}

impl Trainer {
    /// A trainer of `net`; `seed` drives dropout.
    pub fn new(net: Mpnet, seed: u64) -> Self {
        use rand::SeedableRng;
        let moments = net
            .encoder
            .iter()
            .chain(&net.planner)
            .map(Moments::zeros)
            .collect();
        Self {
            net,
            moments,
            steps: 0,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x6d70_6e65),
        }
    }

    fn batch(&self, s: &Samples, idx: &[usize]) -> (Pass, Vec<f32>) {
        let (cells, dof, sc) = (s.cells, s.dof, self.net.config.scale);
        let mut pass = Pass {
            rows: idx.len(),
            ..Pass::default()
        };
        let mut target = Vec::with_capacity(idx.len() * dof);
        for &i in idx {
            let d = s.demo[i] as usize;
            pass.grid
                .extend_from_slice(&s.grids[d * cells..(d + 1) * cells]);
            pass.input.extend(
                s.states[i * 2 * dof..(i + 1) * 2 * dof]
                    .iter()
                    .map(|v| (v / sc) as f32),
            );
            target.extend(
                s.next[i * dof..(i + 1) * dof]
                    .iter()
                    .map(|v| (v / sc) as f32),
            );
        }
        (pass, target)
    }

    /// Mean squared error of `idx` (dropout on), without a step.
    pub fn loss(&mut self, s: &Samples, idx: &[usize]) -> f64 {
        let (mut pass, target) = self.batch(s, idx);
        let out = self.net.forward(&mut pass, &mut self.rng);
        mse(&out, &target)
    }

    /// One Adam step on samples `idx`; returns the batch's loss before the step.
    pub fn step(&mut self, s: &Samples, idx: &[usize], learning_rate: f64) -> f64 {
        let (mut pass, target) = self.batch(s, idx);
        let out = self.net.forward(&mut pass, &mut self.rng);
        let loss = mse(&out, &target);
        let grads = self.backward(&pass, &out, &target);
        self.steps += 1;
        let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8f32);
        let t = self.steps as i32;
        let lr = (learning_rate * (1.0 - b2.powi(t)).sqrt() / (1.0 - b1.powi(t))) as f32;
        let layers = self
            .net
            .encoder
            .iter_mut()
            .chain(self.net.planner.iter_mut());
        for ((layer, mo), (gw, gb)) in layers.zip(&mut self.moments).zip(&grads) {
            mo.adam(layer, gw, gb, lr, b1 as f32, b2 as f32, eps);
        }
        loss
    }

    /// The loss of samples `idx` and its gradients (encoder layers, then planner layers;
    /// `(weights, bias)` each), without a step — for checking them.
    pub fn gradients(&mut self, s: &Samples, idx: &[usize]) -> (f64, Gradients) {
        let (mut pass, target) = self.batch(s, idx);
        let out = self.net.forward(&mut pass, &mut self.rng);
        let loss = mse(&out, &target);
        (loss, self.backward(&pass, &out, &target))
    }

    /// Gradients of the mean squared error, encoder layers then planner layers.
    fn backward(&self, pass: &Pass, out: &[f32], target: &[f32]) -> Gradients {
        let rows = pass.rows;
        let n = out.len() as f32;
        let mut dy: Vec<f32> = out
            .iter()
            .zip(target)
            .map(|(o, t)| 2.0 * (o - t) / n)
            .collect();
        let net = &self.net;
        let mut plan_grads = Vec::new();
        for l in (0..net.planner.len()).rev() {
            let layer = &net.planner[l];
            let input = if l == 0 {
                &pass.input
            } else {
                &pass.plan[l - 1]
            };
            let mut gw = vec![0.0; layer.w.len()];
            let mut gb = vec![0.0; layer.b.len()];
            let mut dx = vec![0.0; rows * layer.inputs];
            layer.backward(input, &dy, rows, &mut gw, &mut gb, Some(&mut dx));
            if l > 0 {
                for (d, m) in dx.iter_mut().zip(&pass.masks[l - 1]) {
                    *d *= m;
                }
                relu_backward(&mut dx, &pass.plan[l - 1]);
            }
            plan_grads.push((gw, gb));
            dy = dx;
        }
        plan_grads.reverse();
        // The code's part of the planner input's gradient.
        let (c, w) = (net.config.code, 2 * net.config.dof);
        let mut dcode = vec![0.0; rows * c];
        for r in 0..rows {
            dcode[r * c..(r + 1) * c].copy_from_slice(&dy[r * (c + w)..r * (c + w) + c]);
        }
        let mut dy = dcode;
        let mut enc_grads = Vec::new();
        for l in (0..net.encoder.len()).rev() {
            let layer = &net.encoder[l];
            let input = if l == 0 { &pass.grid } else { &pass.enc[l - 1] };
            let mut gw = vec![0.0; layer.w.len()];
            let mut gb = vec![0.0; layer.b.len()];
            let mut dx = vec![0.0; rows * layer.inputs];
            let want_dx = l > 0;
            layer.backward(
                input,
                &dy,
                rows,
                &mut gw,
                &mut gb,
                want_dx.then_some(&mut dx[..]),
            );
            if l > 0 {
                relu_backward(&mut dx, &pass.enc[l - 1]);
            }
            enc_grads.push((gw, gb));
            dy = dx;
        }
        enc_grads.reverse();
        enc_grads.extend(plan_grads);
        enc_grads
    }
}

fn mse(out: &[f32], target: &[f32]) -> f64 {
    out.iter()
        .zip(target)
        .map(|(o, t)| f64::from(o - t).powi(2))
        .sum::<f64>()
        / out.len().max(1) as f64
}

/// Trains `net` on `samples` (demonstrations split into training and validation parts),
/// calling `progress(epoch, train_loss, validation_loss)` after each epoch.
pub fn train(
    net: Mpnet,
    samples: &Samples,
    settings: &TrainSettings,
    progress: &mut dyn FnMut(usize, f64, f64),
) -> (Mpnet, TrainReport) {
    use rand::seq::SliceRandom;
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(settings.seed);
    let demos = samples.grids.len() / samples.cells.max(1);
    let mut order: Vec<u32> = (0..demos as u32).collect();
    order.shuffle(&mut rng);
    let held = ((demos as f64) * settings.validation).round() as usize;
    let held_out: std::collections::HashSet<u32> = order[..held].iter().copied().collect();
    let (mut train_idx, val_idx): (Vec<usize>, Vec<usize>) =
        (0..samples.len()).partition(|&i| !held_out.contains(&samples.demo[i]));
    let mut trainer = Trainer::new(net, settings.seed);
    let mut report = TrainReport {
        train_samples: train_idx.len(),
        validation_samples: val_idx.len(),
        ..TrainReport::default()
    };
    let batch = settings.batch.max(1);
    for epoch in 0..settings.epochs {
        train_idx.shuffle(&mut rng);
        let mut sum = 0.0;
        let mut count = 0usize;
        for chunk in train_idx.chunks(batch) {
            sum += trainer.step(samples, chunk, settings.learning_rate) * chunk.len() as f64;
            count += chunk.len();
        }
        let train_loss = sum / count.max(1) as f64;
        let val = if val_idx.is_empty() {
            f64::NAN
        } else {
            val_idx
                .chunks(1024)
                .map(|c| trainer.loss(samples, c) * c.len() as f64)
                .sum::<f64>()
                / val_idx.len() as f64
        };
        report.train_loss.push(train_loss);
        report.validation_loss.push(val);
        progress(epoch, train_loss, val);
    }
    let net = trainer.net;
    // RMS joint error of a prediction (dropout off) vs staying put.
    let (mut err, mut base, mut n) = (0.0, 0.0, 0usize);
    let dof = samples.dof;
    for &i in &val_idx {
        let d = samples.demo[i] as usize;
        let code = net.encode(&samples.grids[d * samples.cells..(d + 1) * samples.cells]);
        let st = &samples.states[i * 2 * dof..(i + 1) * 2 * dof];
        let next = &samples.next[i * dof..(i + 1) * dof];
        let pred = net.step(&code, &st[..dof], &st[dof..], None);
        for k in 0..dof {
            err += (pred[k] - next[k]).powi(2);
            base += (st[k] - next[k]).powi(2);
        }
        n += dof;
    }
    if n > 0 {
        report.validation_rms_rad = (err / n as f64).sqrt();
        report.baseline_rms_rad = (base / n as f64).sqrt();
    }
    (net, report)
}
