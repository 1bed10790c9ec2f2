//! `sera demo`: the whole pipeline on the built-in scene (or `--scene FILE`) ([`sera_pipeline::demo`]), stage
//! by stage, ending in a self-contained `report.html`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use sera_pipeline::demo::DemoSettings;
use sera_pipeline::Terminal;

/// `sera demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Where the report and every stage's files go.
    #[arg(long, default_value = "sera-demo")]
    pub out: PathBuf,
    /// The scene: `builtin:dual_manipulator_h` or a TOML scene file with two arms (roles and
    /// task region from the file). Another scene than the built-in needs `--from-scratch`.
    #[arg(long, default_value = "builtin:dual_manipulator_h")]
    pub scene: String,
    /// Re-run every stage (train the VAE and MPNet instead of using the shipped models).
    #[arg(long)]
    pub from_scratch: bool,
    /// Dataset rows. The shipped model was trained on the 100,000 rows of seed 0, so the
    /// default run regenerates exactly that dataset and evaluates the model on its held-out
    /// split; other sizes need `--from-scratch`.
    #[arg(long, default_value_t = 100_000)]
    pub samples: u64,
    /// Episodes per mode and arm_1 behaviour for SERA's runs.
    #[arg(long, default_value_t = 2)]
    pub episodes: u64,
    /// Episodes per method, mode and behaviour of the small Table 1.
    #[arg(long, default_value_t = 1)]
    pub trials: u64,
    /// VAE training epochs with `--from-scratch`.
    #[arg(long, default_value_t = 12)]
    pub epochs: usize,
    /// MPNet demonstrations with `--from-scratch`.
    #[arg(long, default_value_t = 1500)]
    pub mpnet_demos: u64,
    /// Seed of every stage.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Runs the demo.
pub fn run(a: &DemoArgs) -> Result<()> {
    let settings = DemoSettings {
        out: a.out.clone(),
        scene: a.scene.clone(),
        from_scratch: a.from_scratch,
        samples: a.samples,
        episodes: a.episodes,
        trials: a.trials,
        epochs: a.epochs,
        mpnet_demos: a.mpnet_demos,
        seed: a.seed,
        threads: a.threads,
        command: std::env::args().collect(),
    };
    let outcome = sera_pipeline::demo::run(&settings, &Terminal::default())?;
    println!("\n{outcome}");
    Ok(())
}
