//! `sera train` and `sera evaluate-vae`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use sera_pipeline::vae::{self, TrainRequest};
use sera_pipeline::Terminal;
use sera_vae::{TrainConfig, VaeConfig};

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
    let req = TrainRequest {
        data: a.data.clone(),
        out: a.out.clone(),
        vae: VaeConfig {
            hidden: a.hidden.clone(),
            latent: a.latent,
            beta: a.beta,
            flag_weight: a.flag_weight,
            ..VaeConfig::default()
        },
        train: TrainConfig {
            learning_rate: a.learning_rate,
            batch_size: a.batch_size,
            epochs: a.epochs,
            patience: a.patience,
            seed: a.seed,
            ..TrainConfig::default()
        },
        max_rows: a.max_rows,
        resume: a.resume,
        threads: a.threads,
        command: std::env::args().collect(),
    };
    println!("{}", vae::train(&req, &Terminal::default())?);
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
    println!("{}", vae::evaluate(&a.model, &a.data, a.grid, !a.no_plots)?);
    Ok(())
}
