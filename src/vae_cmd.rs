//! `sera train` and `sera evaluate-vae`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use sera_dataset::io::read_table;
use sera_dataset::run::{read_meta, DatasetMeta};
use sera_scene::Scene;
use sera_vae::eval::evaluate;
use sera_vae::fit::{gather, split};
use sera_vae::{fit, load, FitEvent, FitRequest, TrainConfig, VaeConfig};

/// A dataset read as VAE rows.
pub struct VaeRows {
    /// Rows `joints…, flag`, row-major.
    pub rows: Vec<f32>,
    /// Joint column names.
    pub names: Vec<String>,
    /// Joint count of each arm.
    pub arms: Vec<usize>,
    /// The dataset's metadata.
    pub meta: DatasetMeta,
}

/// Reads a dataset as VAE rows (`joints…, flag`) with the joint column names and arm sizes.
pub fn dataset_rows(dir: &Path, max_rows: usize) -> Result<VaeRows> {
    let meta = read_meta(dir).with_context(|| format!("reading dataset {}", dir.display()))?;
    if !meta.complete {
        bail!("dataset {} is not complete", dir.display());
    }
    let scene =
        Scene::load(&meta.scene).with_context(|| format!("loading scene {}", meta.scene))?;
    let table = read_table(&dir.join(&meta.file), meta.file_format, &meta.columns)
        .with_context(|| format!("reading {}", dir.join(&meta.file).display()))?;
    let v = sera_dataset::vae_rows(&table, &scene, max_rows)
        .with_context(|| format!("dataset {}", dir.display()))?;
    Ok(VaeRows {
        rows: v.rows,
        names: v.names,
        arms: v.arms,
        meta,
    })
}

/// `sera train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Dataset directory (from `sera generate`).
    #[arg(long)]
    data: PathBuf,
    /// Output model directory.
    #[arg(long)]
    out: PathBuf,
    /// Most epochs.
    #[arg(long, default_value_t = TrainConfig::default().epochs)]
    epochs: usize,
    /// Minibatch size.
    #[arg(long, default_value_t = TrainConfig::default().batch_size)]
    batch_size: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = TrainConfig::default().learning_rate)]
    learning_rate: f64,
    /// Early-stopping patience (epochs).
    #[arg(long, default_value_t = TrainConfig::default().patience)]
    patience: usize,
    /// KL weight β.
    #[arg(long, default_value_t = VaeConfig::default().beta)]
    beta: f64,
    /// Weight of the flag's likelihood.
    #[arg(long, default_value_t = VaeConfig::default().flag_weight)]
    flag_weight: f64,
    /// Hidden sizes of the encoder (the decoder mirrors them).
    #[arg(long, value_delimiter = ',', default_values_t = VaeConfig::default().hidden)]
    hidden: Vec<usize>,
    /// Latent dimension (the paper: 2; the latent roadmap of `sera build-graph` needs 2, its
    /// `--decoded` roadmap takes any).
    #[arg(long, default_value_t = VaeConfig::default().latent)]
    latent: usize,
    /// Seed of initialisation, split and shuffling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Use at most this many rows (evenly spaced); 0 = all.
    #[arg(long, default_value_t = 0)]
    max_rows: usize,
    /// Continue the interrupted run in --out from its last checkpoint.
    #[arg(long)]
    resume: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

/// `sera train`.
pub fn train(a: &TrainArgs) -> Result<()> {
    let VaeRows {
        rows, names, meta, ..
    } = dataset_rows(&a.data, a.max_rows)?;
    let vae = VaeConfig {
        joints: names.len(),
        hidden: a.hidden.clone(),
        latent: a.latent,
        beta: a.beta,
        flag_weight: a.flag_weight,
    };
    let train = TrainConfig {
        learning_rate: a.learning_rate,
        batch_size: a.batch_size,
        epochs: a.epochs,
        patience: a.patience,
        seed: a.seed,
        ..TrainConfig::default()
    };
    let req = FitRequest {
        rows: &rows,
        vae,
        train,
        joint_columns: names,
        provenance: serde_json::json!({
            "data": a.data.display().to_string(),
            "scene": meta.scene,
            "dataset_seed": meta.spec.seed,
            "dataset_rows": meta.counts.rows,
            "collision_ratio": meta.collision_ratio,
            "max_rows": a.max_rows,
            "command": std::env::args().collect::<Vec<_>>(),
        }),
        out: &a.out,
        resume: a.resume,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .start_handler(|_| sera_vae::flush_denormals())
        .build()?;
    let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        let b = ProgressBar::new(0);
        b.set_style(
            ProgressStyle::with_template(
                "epoch {prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} batches {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Some(b)
    } else {
        None
    };
    let rows_n = rows.len() / (req.vae.joints + 1);
    eprintln!(
        "training on {rows_n} rows (10% held out) on {} threads",
        pool.current_num_threads()
    );
    let outcome = pool
        .install(|| {
            sera_vae::flush_denormals();
            fit(&req, &mut |e| match e {
                FitEvent::Batch { epoch, done, total } => {
                    if let Some(b) = &bar {
                        b.set_prefix(epoch.to_string());
                        b.set_length(total as u64);
                        b.set_position(done as u64);
                    }
                }
                FitEvent::Epoch(r) => {
                    let line = format!(
                        "epoch {:>3}: train {:.4} | validation {:.4} (joints {:.4}, flag {:.4}, KL {:.4}) | {:.0} samples/s",
                        r.epoch,
                        r.train.total,
                        r.validation.total,
                        r.validation.reconstruction,
                        r.validation.flag,
                        r.validation.kl,
                        r.samples_per_s
                    );
                    match &bar {
                        Some(b) => b.println(line),
                        None => eprintln!("{line}"),
                    }
                }
            })
        })
        .with_context(|| format!("training into {}", a.out.display()))?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    println!(
        "best epoch {} of {}{}; model: {}",
        outcome.best_epoch,
        outcome.history.len(),
        if outcome.stopped_early {
            " (early stop)"
        } else {
            ""
        },
        a.out.join("model.safetensors").display()
    );
    Ok(())
}

/// `sera evaluate-vae`.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// Model directory (from `sera train`).
    #[arg(long)]
    model: PathBuf,
    /// The dataset it was trained on (its held-out split is evaluated).
    #[arg(long)]
    data: PathBuf,
    /// Grid points per side of the decoded latent map.
    #[arg(long, default_value_t = 200)]
    grid: usize,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

/// `sera evaluate-vae`.
pub fn evaluate_vae(a: &EvaluateArgs) -> Result<()> {
    let (vae, card) =
        load(&a.model).with_context(|| format!("loading model {}", a.model.display()))?;
    let max_rows = card.provenance["dataset"]["max_rows"].as_u64().unwrap_or(0) as usize;
    let VaeRows {
        rows, names, arms, ..
    } = dataset_rows(&a.data, max_rows)?;
    if names != card.joint_columns {
        bail!(
            "the dataset's joint columns {names:?} differ from the model's {:?}",
            card.joint_columns
        );
    }
    let w = names.len() + 1;
    let n = rows.len() / w;
    let trained_rows = card.provenance["rows"].as_u64().unwrap_or(0) as usize;
    if trained_rows != n {
        bail!(
            "the model was trained on {trained_rows} rows, this dataset gives {n}: evaluate on the training dataset so its held-out split is used"
        );
    }
    let (_, val) = split(n, card.train.validation_share, card.train.seed);
    let held_out = gather(&rows, w, &val);
    let (report, data) = evaluate(&vae, &held_out, &arms, a.grid);
    let scene = crate::input::scene_of(&card, &a.model)?;
    let geometry = sera_graph::decoded::grid_check(&vae, &scene, report.latent_box, report.grid);
    let mut json_value = serde_json::to_value(&report)?;
    json_value["decoded_grid_geometry"] = serde_json::to_value(&geometry)?;
    let json = serde_json::to_string_pretty(&json_value)?;
    let path = a.model.join("evaluation.json");
    std::fs::write(&path, json).with_context(|| format!("writing {}", path.display()))?;
    println!(
        "held-out rows: {} ({:.1}% colliding)",
        report.rows,
        100.0 * report.colliding_share
    );
    println!(
        "decoder classification (encode → decode → flag > 0.5): accuracy {:.3} (majority class {:.3}), colliding precision {:.3}, recall {:.3}",
        report.accuracy, report.majority_accuracy, report.colliding_precision, report.colliding_recall
    );
    let rmse: Vec<String> = report
        .rmse_rad_per_arm
        .iter()
        .map(|v| format!("{v:.3}"))
        .collect();
    println!(
        "joint reconstruction RMSE per arm (rad): {}",
        rmse.join(", ")
    );
    println!(
        "latent hulls: safe {:.3}, colliding {:.3}, overlap {:.3} = {:.1}% of safe, {:.1}% of colliding",
        report.hulls.safe_area,
        report.hulls.colliding_area,
        report.hulls.overlap_area,
        100.0 * report.hulls.overlap_share_of_safe,
        100.0 * report.hulls.overlap_share_of_colliding
    );
    println!(
        "decoded {}×{} latent grid: {:.1}% safe",
        report.grid,
        report.grid,
        100.0 * report.grid_safe_share
    );
    println!(
        "decoded grid configurations checked on the exact geometry: {:.1}% of those labelled safe are collision-free, {:.1}% of those labelled colliding collide",
        100.0 * geometry.predicted_safe_truly_free,
        100.0 * geometry.predicted_colliding_truly_colliding
    );
    println!("report: {}", path.display());
    if !a.no_plots {
        sera_plot::latent::latent(&a.model, &report, &data)?;
        println!(
            "plots: {}, {}",
            a.model.join("latent.png").display(),
            a.model.join("latent_grid.png").display()
        );
    }
    Ok(())
}
