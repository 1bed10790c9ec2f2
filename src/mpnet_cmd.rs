//! `sera train-mpnet`: expert demonstrations in the default scenes, then MPNet's networks
//! trained on them — the MPNet baseline's model, as `sera train` makes the VAE's.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use sera_pipeline::mpnet::MpnetRequest;
use sera_pipeline::Terminal;

/// `sera train-mpnet`.
#[derive(Debug, Args)]
pub struct TrainMpnetArgs {
    /// Output directory (`mpnet.safetensors`, `mpnet.json`).
    #[arg(long)]
    pub out: PathBuf,
    /// Scene (`builtin:NAME` or a scene file).
    #[arg(long, default_value = "builtin:dual_manipulator_h")]
    pub scene: String,
    /// Sensors file (from `sera place-sensors`); default: one sensor per link face.
    #[arg(long)]
    pub sensors: Option<PathBuf>,
    /// Demonstrations (scenario seeds `seed…seed+demos-1`; those the expert cannot solve
    /// are skipped).
    #[arg(long, default_value_t = 1500)]
    pub demos: u64,
    /// Training epochs.
    #[arg(long, default_value_t = 60)]
    pub epochs: usize,
    /// Seed of the demonstrations, the initial weights and training.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads for the demonstrations (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Runs `sera train-mpnet`.
pub fn train(a: &TrainMpnetArgs) -> Result<()> {
    let req = MpnetRequest {
        out: a.out.clone(),
        scene: a.scene.clone(),
        sensors: a.sensors.clone(),
        demos: a.demos,
        epochs: a.epochs,
        seed: a.seed,
        threads: a.threads,
        command: std::env::args().collect::<Vec<_>>().join(" "),
    };
    let trained = sera_pipeline::mpnet::train(&req, &Terminal::default())?;
    crate::input::print_json(&trained.summary(&a.out))
}
