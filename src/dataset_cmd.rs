//! `sera generate` and `sera dataset merge`.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use sera_dataset::io::Format;
use sera_dataset::run::{RunOptions, Shard};
use sera_dataset::DatasetSpec;
use sera_pipeline::{dataset, Terminal};

/// `sera generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// `builtin:dual_manipulator_h` or a TOML scene with two arms.
    #[arg(long, default_value = "builtin:dual_manipulator_h")]
    scene: String,
    /// Samples (rows) in the whole dataset.
    #[arg(long, default_value_t = 100_000)]
    samples: u64,
    /// Seed (same seed, same bytes).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Write CSV instead of Parquet.
    #[arg(long)]
    csv: bool,
    /// Generate only slice i of n (0-based), e.g. `--shard 3/8`; join with `sera dataset merge`.
    #[arg(long)]
    shard: Option<String>,
    /// Continue an interrupted run in --out.
    #[arg(long)]
    resume: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Share of motions aimed at a common point of the touch frame (steers the collision ratio).
    #[arg(long, default_value_t = DatasetSpec::default().conflict_probability)]
    conflict_probability: f64,
    /// Time between samples along a motion (s).
    #[arg(long, default_value_t = DatasetSpec::default().sample_period_s)]
    sample_period: f64,
    /// Joint speed of both arms (rad/s).
    #[arg(long, default_value_t = DatasetSpec::default().joint_speed_rad_s)]
    joint_speed: f64,
    /// Rows per chunk (unit of parallel work, shards and Parquet row groups).
    #[arg(long, default_value_t = DatasetSpec::default().chunk_rows)]
    chunk_rows: u64,
}

/// `sera generate`.
pub fn generate(a: &GenerateArgs) -> Result<()> {
    let spec = DatasetSpec {
        samples: a.samples,
        seed: a.seed,
        sample_period_s: a.sample_period,
        joint_speed_rad_s: a.joint_speed,
        conflict_probability: a.conflict_probability,
        chunk_rows: a.chunk_rows,
        ..DatasetSpec::default()
    };
    let opts = RunOptions {
        out: a.out.clone(),
        format: if a.csv { Format::Csv } else { Format::Parquet },
        shard: a.shard.as_deref().map(Shard::parse).transpose()?,
        resume: a.resume,
        command: std::env::args().collect(),
        scene_spec: a.scene.clone(),
    };
    let meta = dataset::generate(&spec, &opts, a.threads, &Terminal::default())?;
    println!(
        "{}",
        dataset::DatasetSummary {
            meta: &meta,
            out: &a.out
        }
    );
    Ok(())
}

/// `sera dataset …`.
#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Join shard directories into the dataset a single run would have written.
    Merge(MergeArgs),
}

/// `sera dataset merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Shard directories (any order).
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

/// Dispatches `sera dataset …`.
pub fn run(c: &DatasetCommand) -> Result<()> {
    match c {
        DatasetCommand::Merge(a) => {
            let meta = dataset::merge(&a.shards, &a.out, std::env::args().collect())?;
            println!(
                "{}",
                dataset::DatasetSummary {
                    meta: &meta,
                    out: &a.out
                }
            );
            Ok(())
        }
    }
}
