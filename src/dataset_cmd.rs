//! `sera generate` and `sera dataset merge`.

use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use sera_dataset::io::Format;
use sera_dataset::run::{generate as run_generate, merge, DatasetMeta, RunOptions, Shard};
use sera_dataset::DatasetSpec;
use sera_scene::Scene;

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

/// A progress display: a bar with rate and ETA on a terminal, a plain line every 10% otherwise.
pub struct Progress {
    bar: Option<ProgressBar>,
    plain: Mutex<(u64, Instant)>,
    what: &'static str,
}

impl Progress {
    /// A display for `what` (e.g. "samples").
    pub fn new(what: &'static str) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = ProgressBar::new(0);
            b.set_style(
                ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {wide_bar} {human_pos}/{human_len} {msg} ({rate}, ETA {eta})",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .with_key("rate", |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                    let _ = write!(w, "{:.0}/s", s.per_sec());
                }),
            );
            b.set_message(what);
            b
        });
        Self {
            bar,
            plain: Mutex::new((0, Instant::now())),
            what,
        }
    }

    /// Reports `done` of `total`.
    pub fn update(&self, done: u64, total: u64) {
        match &self.bar {
            Some(b) => {
                b.set_length(total);
                b.set_position(done);
            }
            None => {
                if let Ok(mut g) = self.plain.lock() {
                    let step = (total / 10).max(1);
                    if done >= g.0 + step || done == total && g.0 != total {
                        let secs = g.1.elapsed().as_secs_f64().max(1e-9);
                        eprintln!("{done}/{total} {} ({:.0}/s)", self.what, done as f64 / secs);
                        g.0 = done;
                    }
                }
            }
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

fn report(meta: &DatasetMeta, out: &std::path::Path) {
    let c = &meta.counts;
    println!(
        "{} rows in {} motions -> {}",
        c.rows,
        c.motions,
        out.join(&meta.file).display()
    );
    println!(
        "colliding rows (flag = 0): {} = {:.1}% | rows touching table/self: {} = {:.1}%",
        c.colliding,
        100.0 * meta.collision_ratio,
        c.env_contact,
        100.0 * c.env_contact as f64 / c.rows.max(1) as f64
    );
    println!(
        "{:.1} s, {:.0} samples/s on {} threads; metadata: {}",
        meta.elapsed_s,
        c.rows as f64 / meta.elapsed_s.max(1e-9),
        meta.threads,
        out.join("meta.json").display()
    );
}

/// `sera generate`.
pub fn generate(a: &GenerateArgs) -> Result<()> {
    let scene = Scene::load(&a.scene).with_context(|| format!("loading scene {}", a.scene))?;
    let spec = DatasetSpec {
        samples: a.samples,
        seed: a.seed,
        sample_period_s: a.sample_period,
        joint_speed_rad_s: a.joint_speed,
        conflict_probability: a.conflict_probability,
        chunk_rows: a.chunk_rows,
        ..DatasetSpec::default()
    };
    let shard = a.shard.as_deref().map(Shard::parse).transpose()?;
    let opts = RunOptions {
        out: a.out.clone(),
        format: if a.csv { Format::Csv } else { Format::Parquet },
        shard,
        resume: a.resume,
        command: std::env::args().collect(),
        scene_spec: a.scene.clone(),
    };
    let progress = Progress::new("samples");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .context("starting worker threads")?;
    let meta = pool
        .install(|| run_generate(&scene, &spec, &opts, &|d, t| progress.update(d, t)))
        .with_context(|| format!("generating into {}", a.out.display()))?;
    progress.finish();
    report(&meta, &a.out);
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
            let meta = merge(&a.shards, &a.out, std::env::args().collect())
                .with_context(|| format!("merging into {}", a.out.display()))?;
            report(&meta, &a.out);
            Ok(())
        }
    }
}
