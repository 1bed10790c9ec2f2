//! `sera train-mpnet`: expert demonstrations in the default scenes, then MPNet's networks
//! trained on them — the MPNet baseline's model, as `sera train` makes the VAE's.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use sera_baselines::mpnet::{Mpnet, MpnetConfig, ObstacleGrid, Samples, TrainSettings};
use sera_baselines::DemonstrationSettings;
use sera_scene::Scene;
use sera_sensors::UltrasonicModel;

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

fn bar(len: u64, template: &str) -> Option<ProgressBar> {
    std::io::IsTerminal::is_terminal(&std::io::stderr()).then(|| {
        let b = ProgressBar::new(len);
        b.set_style(
            ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    })
}

/// Runs `sera train-mpnet`.
pub fn train(a: &TrainMpnetArgs) -> Result<()> {
    use rand::SeedableRng;
    use rayon::prelude::*;
    anyhow::ensure!(a.demos >= 10, "--demos {}: at least 10 are needed", a.demos);
    let scene = Scene::load(&a.scene).with_context(|| format!("loading scene {}", a.scene))?;
    anyhow::ensure!(
        scene.arms.len() == 2,
        "scene {}: MPNet plans arm_2 against arm_1; it has {} arms",
        a.scene,
        scene.arms.len()
    );
    let sites = sera_bench::load::sites(&scene, a.sensors.as_deref(), "faces")?;
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let settings = DemonstrationSettings::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()?;
    let t0 = std::time::Instant::now();
    let pb = bar(
        a.demos,
        "demos [{elapsed_precise}] {wide_bar} {pos}/{len} ({eta})",
    );
    let demos: Vec<sera_baselines::Demonstration> = pool.install(|| {
        (a.seed..a.seed + a.demos)
            .into_par_iter()
            .filter_map(|s| {
                let d = sera_baselines::demonstration(&scene, &sites, &model, s, &settings);
                if let Some(b) = &pb {
                    b.inc(1);
                }
                d
            })
            .collect()
    });
    if let Some(b) = pb {
        b.finish_and_clear();
    }
    let demo_s = t0.elapsed().as_secs_f64();
    anyhow::ensure!(
        demos.len() >= 10,
        "the expert solved only {} of {} demonstrations",
        demos.len(),
        a.demos
    );
    let with_points = demos.iter().filter(|d| !d.points.is_empty()).count();
    let states: usize = demos.iter().map(|d| d.path.len()).sum();
    eprintln!(
        "{} demonstrations ({} with sensed points, {states} states) in {demo_s:.1} s",
        demos.len(),
        with_points
    );
    let grid = ObstacleGrid::over_statics(&scene, 1.0, [8, 6, 5]);
    let dof = scene.arms[sera_scene::ADAPTIVE].robot.dof();
    let mut samples = Samples {
        cells: grid.cells(),
        dof,
        ..Samples::default()
    };
    for d in &demos {
        samples.add_path(&grid.encode(&d.points), &d.path);
    }
    let config = MpnetConfig::new(grid, dof);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(a.seed);
    let net = Mpnet::new(config, &mut rng);
    let training = TrainSettings {
        epochs: a.epochs,
        seed: a.seed,
        ..TrainSettings::default()
    };
    let t1 = std::time::Instant::now();
    let pb = bar(
        a.epochs as u64,
        "epochs [{elapsed_precise}] {wide_bar} {pos}/{len} {msg}",
    );
    let (net, report) =
        sera_baselines::mpnet::net::train(net, &samples, &training, &mut |e, tl, vl| {
            if let Some(b) = &pb {
                b.set_position(e as u64 + 1);
                b.set_message(format!("loss {tl:.5} / validation {vl:.5}"));
            }
        });
    if let Some(b) = pb {
        b.finish_and_clear();
    }
    let train_s = t1.elapsed().as_secs_f64();
    let card = sera_baselines::mpnet::io::MpnetCard {
        config: net.config.clone(),
        training,
        report: report.clone(),
        provenance: serde_json::json!({
            "command": std::env::args().collect::<Vec<_>>().join(" "),
            "scene": a.scene,
            "sensors": a.sensors.as_ref().map(|p| p.display().to_string()),
            "sensor_count": sites.len(),
            "seed": a.seed,
            "demos_requested": a.demos,
            "demos": demos.len(),
            "demos_with_sensed_points": with_points,
            "states": states,
            "samples": samples.len(),
            "demo_settings": settings,
            "expert": "RRT-Connect on the true scene (arm_1 held where the scenario puts it), shortcut, contracted, resampled",
            "demos_s": demo_s,
            "train_s": train_s,
        }),
    };
    sera_baselines::mpnet::io::save(&a.out, &net, &card)
        .with_context(|| format!("saving {}", a.out.display()))?;
    println!(
        "{}",
        serde_json::to_string_pretty(&serde_json::json!({
            "out": a.out.display().to_string(),
            "demos": demos.len(),
            "samples": samples.len(),
            "train_loss": report.train_loss.last(),
            "validation_loss": report.validation_loss.last(),
            "validation_rms_rad": report.validation_rms_rad,
            "baseline_rms_rad": report.baseline_rms_rad,
            "demos_s": demo_s,
            "train_s": train_s,
        }))?
    );
    Ok(())
}
