//! The training run: split, normalise, epochs with early stopping, a checkpoint after
//! every epoch (so `resume` continues an interrupted run to the same weights), and the
//! final `model.safetensors` + `config.json` of the best epoch.

use std::path::Path;
use std::time::Instant;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::io::{
    self, load_checkpoint, save, save_checkpoint, CheckpointState, ModelCard, Result, VaeError,
};
use crate::model::{Normalizer, Vae, VaeConfig};
use crate::train::{Losses, TrainConfig, Trainer};

/// What to train on and where to write.
#[derive(Debug, Clone)]
pub struct FitRequest<'a> {
    /// Raw rows, `rows × (joints + 1)`: joint values then the flag (1 safe, 0 collided).
    pub rows: &'a [f32],
    /// Architecture.
    pub vae: VaeConfig,
    /// Optimiser settings.
    pub train: TrainConfig,
    /// Joint column names (for `config.json`).
    pub joint_columns: Vec<String>,
    /// Provenance for `config.json` (dataset metadata, command).
    pub provenance: serde_json::Value,
    /// Output directory.
    pub out: &'a Path,
    /// Continue from the checkpoint in `out`.
    pub resume: bool,
}

/// One epoch's figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// 1-based epoch.
    pub epoch: usize,
    /// Mean training losses.
    pub train: Losses,
    /// Validation losses (`z = μ`).
    pub validation: Losses,
    /// Wall-clock seconds of the epoch's training.
    pub seconds: f64,
    /// Training samples per second.
    pub samples_per_s: f64,
}

/// Progress events.
#[derive(Debug, Clone, Copy)]
pub enum FitEvent {
    /// A batch finished.
    Batch {
        /// 1-based epoch.
        epoch: usize,
        /// Batches done in this epoch.
        done: usize,
        /// Batches per epoch.
        total: usize,
    },
    /// An epoch finished.
    Epoch(EpochRecord),
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct FitOutcome {
    /// The best model (lowest validation loss).
    pub vae: Vae,
    /// Its `config.json`.
    pub card: ModelCard,
    /// All epochs.
    pub history: Vec<EpochRecord>,
    /// The best epoch (1-based).
    pub best_epoch: usize,
    /// `true` when early stopping ended the run.
    pub stopped_early: bool,
}

/// The deterministic train/validation split of `rows` rows: `(train, validation)` indices.
pub fn split(rows: usize, validation_share: f64, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let mut idx: Vec<usize> = (0..rows).collect();
    idx.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ 0x5b1d));
    let n_val =
        ((rows as f64 * validation_share).round() as usize).clamp(1, rows.saturating_sub(1).max(1));
    let val = idx.split_off(rows - n_val);
    (idx, val)
}

/// Gathers rows `idx` of `data` (`width` columns).
pub fn gather(data: &[f32], width: usize, idx: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(idx.len() * width);
    for &i in idx {
        out.extend_from_slice(&data[i * width..(i + 1) * width]);
    }
    out
}

/// Trains (or resumes) and saves the best model.
///
/// # Errors
/// [`VaeError::Setting`] for an architecture or training setting out of range,
/// [`VaeError::Data`] for malformed rows (length, NaN, a flag other than 0/1, too few rows),
/// a checkpoint of another run, I/O errors.
pub fn fit(req: &FitRequest, progress: &mut dyn FnMut(FitEvent)) -> Result<FitOutcome> {
    req.vae.validate()?;
    req.train.validate()?;
    let w = req.vae.width();
    if req.rows.len() % w != 0 {
        return Err(VaeError::Data(format!(
            "{} values is not a whole number of {w}-column rows",
            req.rows.len()
        )));
    }
    let rows = req.rows.len() / w;
    if rows < 10 {
        return Err(VaeError::Data(format!("{rows} rows: need at least 10")));
    }
    if let Some(i) = req.rows.iter().position(|v| !v.is_finite()) {
        return Err(VaeError::Data(format!(
            "row {}, column {}: {} is not finite",
            i / w,
            i % w,
            req.rows[i]
        )));
    }
    if let Some(r) = (0..rows).find(|r| !matches!(req.rows[r * w + w - 1], 0.0 | 1.0)) {
        return Err(VaeError::Data(format!(
            "row {r}: flag {} is not 0 or 1",
            req.rows[r * w + w - 1]
        )));
    }
    let (train_idx, val_idx) = split(rows, req.train.validation_share, req.train.seed);
    let raw_train = gather(req.rows, w, &train_idx);
    let raw_val = gather(req.rows, w, &val_idx);
    let normalizer = Normalizer::fit(&raw_train, w);

    let ckpt = req.out.join(io::CHECKPOINT_FILE);
    let (mut trainer, mut best, mut state) = if ckpt.exists() {
        if !req.resume {
            return Err(VaeError::Data(format!(
                "{} holds an unfinished run; add --resume to continue it or choose another --out",
                req.out.display()
            )));
        }
        let (current, moments, best, state) = load_checkpoint(req.out)?;
        if state.card.train != req.train
            || state.card.vae != req.vae
            || state.card.normalizer != normalizer
        {
            return Err(VaeError::Data(format!(
                "the checkpoint in {} was made with other settings or data",
                req.out.display()
            )));
        }
        let mut t = Trainer::new(current, req.train.clone());
        t.moments = moments;
        t.steps = state.steps;
        (t, best, state)
    } else {
        let vae = Vae::new(req.vae.clone(), normalizer.clone(), req.train.seed);
        let card = ModelCard {
            format_version: "sera-vae/1".into(),
            software: format!("sera {}", env!("CARGO_PKG_VERSION")),
            vae: req.vae.clone(),
            normalizer: normalizer.clone(),
            train: req.train.clone(),
            joint_columns: req.joint_columns.clone(),
            provenance: serde_json::json!({
                "dataset": req.provenance,
                "rows": rows,
                "train_rows": train_idx.len(),
                "validation_rows": val_idx.len(),
            }),
            metrics: serde_json::Value::Null,
            tensors: Default::default(),
            latent_box: None,
        };
        let state = CheckpointState {
            epochs_done: 0,
            steps: 0,
            best: (f64::INFINITY, 0),
            since_best: 0,
            history: Vec::new(),
            card,
        };
        (Trainer::new(vae.clone(), req.train.clone()), vae, state)
    };
    let mut x_train = vec![0f32; raw_train.len()];
    trainer.vae.normalize_into(&raw_train, &mut x_train);
    let mut x_val = vec![0f32; raw_val.len()];
    trainer.vae.normalize_into(&raw_val, &mut x_val);

    let mut history: Vec<EpochRecord> = state
        .history
        .iter()
        .filter_map(|v| serde_json::from_value(v.clone()).ok())
        .collect();
    let mut stopped_early = false;
    for epoch in state.epochs_done + 1..=req.train.epochs {
        if state.since_best >= req.train.patience && state.best.1 > 0 {
            stopped_early = true;
            break;
        }
        let t0 = Instant::now();
        let train = trainer.epoch(&x_train, epoch as u64, &mut |done, total| {
            progress(FitEvent::Batch { epoch, done, total })
        });
        let seconds = t0.elapsed().as_secs_f64();
        let validation = trainer.evaluate(&x_val);
        let record = EpochRecord {
            epoch,
            train,
            validation,
            seconds,
            samples_per_s: train_idx.len() as f64 / seconds.max(1e-9),
        };
        if validation.total < state.best.0 {
            state.best = (validation.total, epoch);
            state.since_best = 0;
            best = trainer.vae.clone();
        } else {
            state.since_best += 1;
        }
        history.push(record);
        state.history = history
            .iter()
            .map(|r| serde_json::to_value(r).unwrap_or_default())
            .collect();
        state.epochs_done = epoch;
        state.steps = trainer.steps;
        save_checkpoint(req.out, &trainer.vae, &trainer.moments, &best, &state)?;
        progress(FitEvent::Epoch(record));
    }
    if !stopped_early
        && state.since_best >= req.train.patience
        && state.epochs_done < req.train.epochs
    {
        stopped_early = true;
    }
    let mut card = state.card.clone();
    let best_record = history.iter().find(|r| r.epoch == state.best.1).copied();
    card.metrics = serde_json::json!({
        "best_epoch": state.best.1,
        "epochs_run": state.epochs_done,
        "stopped_early": stopped_early,
        "best_validation": best_record.map(|r| r.validation),
        "history": history,
    });
    card.latent_box = latent_box(&best, &raw_train);
    // The model first, the checkpoint last: killed in between, the directory still holds
    // the checkpoint, and `resume` (no epoch left to run) writes the same model again.
    save(req.out, &best, &card)?;
    std::fs::remove_file(&ckpt).map_err(|source| VaeError::Io { path: ckpt, source })?;
    let (vae, card) = io::load(req.out)?;
    Ok(FitOutcome {
        vae,
        card,
        history,
        best_epoch: state.best.1,
        stopped_early,
    })
}

/// The 0.5%–99.5% quantile box of the latent means of `raw` rows (2-D latents only).
pub fn latent_box(vae: &Vae, raw: &[f32]) -> Option<[f64; 4]> {
    let (w, l) = (vae.config.width(), vae.config.latent);
    if l != 2 {
        return None;
    }
    let rows = raw.len() / w;
    let take = rows.min(50_000);
    let idx: Vec<usize> = (0..take).map(|i| i * rows / take.max(1)).collect();
    let sample = gather(raw, w, &idx);
    let (mut mu, mut lv) = (vec![0f32; take * l], vec![0f32; take * l]);
    vae.encode_batch(&sample, &mut mu, &mut lv, &mut crate::Scratch::default());
    let quantiles = |axis: usize| -> (f64, f64) {
        let mut v: Vec<f32> = (0..take).map(|r| mu[r * l + axis]).collect();
        v.sort_by(f32::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize] as f64;
        (at(0.005), at(0.995))
    };
    if take == 0 {
        return None;
    }
    let ((x0, x1), (y0, y1)) = (quantiles(0), quantiles(1));
    Some([x0, x1, y0, y1])
}
