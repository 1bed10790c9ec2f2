//! `sera train` and `sera evaluate-vae` as steps: a dataset in, a model directory out; a
//! model and its dataset in, `evaluation.json` and the latent figures out.

use std::path::{Path, PathBuf};

use sera_vae::eval::EvalReport;
use sera_vae::fit::{gather, split};
use sera_vae::{FitEvent, FitOutcome, FitRequest, TrainConfig, VaeConfig};

use crate::error::{write_json, Ctx, PipelineError, Result};
use crate::progress::Progress;

/// What to train on and how.
#[derive(Debug, Clone)]
pub struct TrainRequest {
    /// The dataset directory.
    pub data: PathBuf,
    /// The model directory to write.
    pub out: PathBuf,
    /// The architecture (its `joints` is the dataset's).
    pub vae: VaeConfig,
    /// The optimiser.
    pub train: TrainConfig,
    /// At most this many rows (evenly spaced); 0 = all.
    pub max_rows: usize,
    /// Continue the interrupted run in `out` from its last checkpoint.
    pub resume: bool,
    /// Worker threads (all cores when `None`).
    pub threads: Option<usize>,
    /// The command line, for the model card.
    pub command: Vec<String>,
}

/// A finished training run.
#[derive(Debug)]
pub struct Trained {
    /// The best model, its card and the history.
    pub fit: FitOutcome,
    /// Where `model.safetensors` is.
    pub model: PathBuf,
}

impl std::fmt::Display for Trained {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "best epoch {} of {}{}; model: {}",
            self.fit.best_epoch,
            self.fit.history.len(),
            if self.fit.stopped_early {
                " (early stop)"
            } else {
                ""
            },
            self.model.display()
        )
    }
}

/// Trains the VAE of `req` (denormals flushed on every worker: they cost 10× in the
/// small-weight tails).
///
/// # Errors
/// The dataset, settings out of range, or the output directory.
pub fn train(req: &TrainRequest, progress: &dyn Progress) -> Result<Trained> {
    let rows = crate::dataset::vae_rows(&req.data, req.max_rows)?;
    let meta = &rows.meta;
    let fit_req = FitRequest {
        rows: &rows.rows,
        vae: VaeConfig {
            joints: rows.names.len(),
            ..req.vae.clone()
        },
        train: req.train.clone(),
        joint_columns: rows.names.clone(),
        provenance: serde_json::json!({
            "data": req.data.display().to_string(),
            "scene": meta.scene,
            "dataset_seed": meta.spec.seed,
            "dataset_rows": meta.counts.rows,
            "collision_ratio": meta.collision_ratio,
            "max_rows": req.max_rows,
            "command": req.command,
        }),
        out: &req.out,
        resume: req.resume,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(req.threads.unwrap_or(0))
        .start_handler(|_| sera_vae::flush_denormals())
        .build()?;
    progress.note(&format!(
        "training on {} rows (10% held out) on {} threads",
        rows.rows.len() / (fit_req.vae.joints + 1),
        pool.current_num_threads()
    ));
    let epochs = req.train.epochs as u64;
    let fit = pool
        .install(|| {
            sera_vae::flush_denormals();
            sera_vae::fit(&fit_req, &mut |e| match e {
                FitEvent::Batch { epoch, done, total } => {
                    let (e, d, t) = (epoch as u64, done as u64, total as u64);
                    progress.update("batches", (e - 1) * t + d, epochs * t);
                }
                FitEvent::Epoch(r) => progress.note(&format!(
                    "epoch {:>3}: train {:.4} | validation {:.4} (joints {:.4}, flag {:.4}, KL {:.4}) | {:.0} samples/s",
                    r.epoch,
                    r.train.total,
                    r.validation.total,
                    r.validation.reconstruction,
                    r.validation.flag,
                    r.validation.kl,
                    r.samples_per_s
                )),
            })
        })
        .ctx(|| format!("training into {}", req.out.display()))?;
    Ok(Trained {
        fit,
        model: req.out.join("model.safetensors"),
    })
}

/// A model's held-out evaluation, as written to `evaluation.json`.
#[derive(Debug)]
pub struct Evaluation {
    /// Classification, reconstruction, hulls, the decoded grid.
    pub report: EvalReport,
    /// The decoded grid's labels checked on the exact geometry.
    pub geometry: sera_graph::decoded::GeometryCheck,
    /// `evaluation.json`.
    pub path: PathBuf,
    /// The figures, when drawn.
    pub plots: Vec<PathBuf>,
}

/// Evaluates the model in `model` on the held-out split of `data` (the dataset it was
/// trained on) with a `grid × grid` decoded latent map; writes `evaluation.json` (and, with
/// `plots`, `latent.png` and `latent_grid.png`) into the model directory.
///
/// # Errors
/// The model, a dataset it was not trained on, or the outputs.
pub fn evaluate(model: &Path, data: &Path, grid: usize, plots: bool) -> Result<Evaluation> {
    if !(1..=4096).contains(&grid) {
        return Err(PipelineError::Invalid(format!(
            "--grid {grid}: 1 to 4096 points per side of the latent map"
        )));
    }
    let (vae, card) = sera_vae::load(model).ctx(|| format!("loading model {}", model.display()))?;
    let max_rows = card.provenance["dataset"]["max_rows"].as_u64().unwrap_or(0) as usize;
    let rows = crate::dataset::vae_rows(data, max_rows)?;
    if rows.names != card.joint_columns {
        return Err(PipelineError::Invalid(format!(
            "the dataset's joint columns {:?} differ from the model's {:?}",
            rows.names, card.joint_columns
        )));
    }
    let w = rows.names.len() + 1;
    let n = rows.rows.len() / w;
    let trained_rows = card.provenance["rows"].as_u64().unwrap_or(0) as usize;
    if trained_rows != n {
        return Err(PipelineError::Invalid(format!(
            "the model was trained on {trained_rows} rows, this dataset gives {n}: evaluate on the training dataset so its held-out split is used"
        )));
    }
    let (_, val) = split(n, card.train.validation_share, card.train.seed);
    let held_out = gather(&rows.rows, w, &val);
    let (report, data) = sera_vae::eval::evaluate(&vae, &held_out, &rows.arms, grid);
    let scene = sera_bench::load::model_scene(&card, model)?;
    let geometry = sera_graph::decoded::grid_check(&vae, &scene, report.latent_box, report.grid);
    let mut value = serde_json::to_value(&report)?;
    value["decoded_grid_geometry"] = serde_json::to_value(&geometry)?;
    let path = model.join("evaluation.json");
    write_json(&path, &value)?;
    let mut figures = Vec::new();
    if plots {
        sera_plot::latent::latent(model, &report, &data)?;
        figures = vec![model.join("latent.png"), model.join("latent_grid.png")];
    }
    Ok(Evaluation {
        report,
        geometry,
        path,
        plots: figures,
    })
}

impl std::fmt::Display for Evaluation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (r, g) = (&self.report, &self.geometry);
        let rmse: Vec<String> = r
            .rmse_rad_per_arm
            .iter()
            .map(|v| format!("{v:.3}"))
            .collect();
        writeln!(
            f,
            "held-out rows: {} ({:.1}% colliding)",
            r.rows,
            100.0 * r.colliding_share
        )?;
        writeln!(
            f,
            "decoder classification (encode → decode → flag > 0.5): accuracy {:.3} (majority class {:.3}), colliding precision {:.3}, recall {:.3}",
            r.accuracy, r.majority_accuracy, r.colliding_precision, r.colliding_recall
        )?;
        writeln!(
            f,
            "joint reconstruction RMSE per arm (rad): {}",
            rmse.join(", ")
        )?;
        writeln!(
            f,
            "latent hulls: safe {:.3}, colliding {:.3}, overlap {:.3} = {:.1}% of safe, {:.1}% of colliding",
            r.hulls.safe_area,
            r.hulls.colliding_area,
            r.hulls.overlap_area,
            100.0 * r.hulls.overlap_share_of_safe,
            100.0 * r.hulls.overlap_share_of_colliding
        )?;
        writeln!(
            f,
            "decoded {}×{} latent grid: {:.1}% safe",
            r.grid,
            r.grid,
            100.0 * r.grid_safe_share
        )?;
        writeln!(
            f,
            "decoded grid configurations checked on the exact geometry: {:.1}% of those labelled safe are collision-free, {:.1}% of those labelled colliding collide",
            100.0 * g.predicted_safe_truly_free,
            100.0 * g.predicted_colliding_truly_colliding
        )?;
        write!(f, "report: {}", self.path.display())?;
        if !self.plots.is_empty() {
            let p: Vec<String> = self.plots.iter().map(|p| p.display().to_string()).collect();
            write!(f, "\nplots: {}", p.join(", "))?;
        }
        Ok(())
    }
}
