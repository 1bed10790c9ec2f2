//! `sera train-mpnet` as a step: expert demonstrations in the default scenes, then MPNet's
//! networks trained on them (the MPNet baseline's model, as [`crate::vae::train`] makes the
//! VAE's).

use std::path::PathBuf;

use rand::SeedableRng;
use rayon::prelude::*;
use sera_baselines::mpnet::io::MpnetCard;
use sera_baselines::mpnet::{Mpnet, MpnetConfig, ObstacleGrid, Samples, TrainSettings};
use sera_baselines::{Demonstration, DemonstrationSettings};
use sera_scene::Scene;

use crate::error::{Ctx, PipelineError, Result};
use crate::progress::Progress;

/// What to train MPNet on.
#[derive(Debug, Clone)]
pub struct MpnetRequest {
    /// The directory to write (`mpnet.safetensors`, `mpnet.json`).
    pub out: PathBuf,
    /// The scene (`builtin:NAME` or a scene file).
    pub scene: String,
    /// A sensors file; `None`: one sensor per link face.
    pub sensors: Option<PathBuf>,
    /// Demonstrations: scenario seeds `seed … seed + demos - 1` (those the expert cannot
    /// solve are skipped).
    pub demos: u64,
    /// Training epochs.
    pub epochs: usize,
    /// Seed of the demonstrations, the initial weights and training.
    pub seed: u64,
    /// Worker threads for the demonstrations (all cores when `None`).
    pub threads: Option<usize>,
    /// The command line, for `mpnet.json`.
    pub command: String,
}

/// What [`train`] made: the card as saved.
#[derive(Debug)]
pub struct MpnetTrained {
    /// `mpnet.json`.
    pub card: MpnetCard,
    /// Demonstrations solved.
    pub demos: usize,
    /// Training samples.
    pub samples: usize,
    /// Seconds of demonstrations, of training.
    pub seconds: (f64, f64),
}

/// Makes the demonstrations and trains MPNet's networks on them.
///
/// # Errors
/// Fewer than 10 demonstrations, the scene, the sensors, or the output directory.
pub fn train(req: &MpnetRequest, progress: &dyn Progress) -> Result<MpnetTrained> {
    if req.seed.checked_add(req.demos).is_none() || req.demos > 10_000_000 {
        return Err(PipelineError::Invalid(format!(
            "--demos {} from --seed {}: at most 10,000,000 demonstrations, whose seeds fit in a u64",
            req.demos, req.seed
        )));
    }
    if req.epochs == 0 || req.epochs > 1_000_000 {
        return Err(PipelineError::Invalid(format!(
            "--epochs {}: 1 to 1,000,000",
            req.epochs
        )));
    }
    if req.demos < 10 {
        return Err(PipelineError::Invalid(format!(
            "--demos {}: at least 10 are needed",
            req.demos
        )));
    }
    let scene = Scene::load(&req.scene).ctx(|| format!("loading scene {}", req.scene))?;
    if scene.arms.len() != 2 {
        return Err(PipelineError::Invalid(format!(
            "scene {}: MPNet plans arm_2 against arm_1; it has {} arms",
            req.scene,
            scene.arms.len()
        )));
    }
    let sites = sera_bench::load::sites(&scene, req.sensors.as_deref(), "faces")?;
    let model: sera_sensors::Sensor = std::sync::Arc::new(sera_sensors::UltrasonicModel::default());
    let settings = DemonstrationSettings::default();
    let pool = crate::pool(req.threads)?;
    let t0 = std::time::Instant::now();
    let done = std::sync::atomic::AtomicU64::new(0);
    let demos: Vec<Demonstration> = pool.install(|| {
        (req.seed..req.seed + req.demos)
            .into_par_iter()
            .filter_map(|s| {
                let d = sera_baselines::demonstration(&scene, &sites, &model, s, &settings);
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                progress.update("demonstrations", n, req.demos);
                d
            })
            .collect()
    });
    let demo_s = t0.elapsed().as_secs_f64();
    if demos.len() < 10 {
        return Err(PipelineError::Invalid(format!(
            "the expert solved only {} of {} demonstrations",
            demos.len(),
            req.demos
        )));
    }
    let with_points = demos.iter().filter(|d| !d.points.is_empty()).count();
    let states: usize = demos.iter().map(|d| d.path.len()).sum();
    progress.note(&format!(
        "{} demonstrations ({with_points} with sensed points, {states} states) in {demo_s:.1} s",
        demos.len()
    ));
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
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(req.seed);
    let net = Mpnet::new(MpnetConfig::new(grid, dof), &mut rng);
    let training = TrainSettings {
        epochs: req.epochs,
        seed: req.seed,
        ..TrainSettings::default()
    };
    let t1 = std::time::Instant::now();
    let (net, report) =
        sera_baselines::mpnet::net::train(net, &samples, &training, &mut |e, _, _| {
            progress.update("epochs", e as u64 + 1, req.epochs as u64);
        });
    let train_s = t1.elapsed().as_secs_f64();
    let card = MpnetCard {
        config: net.config.clone(),
        training,
        report,
        provenance: serde_json::json!({
            "command": req.command,
            "scene": req.scene,
            "sensors": req.sensors.as_ref().map(|p| p.display().to_string()),
            "sensor_count": sites.len(),
            "seed": req.seed,
            "demos_requested": req.demos,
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
    sera_baselines::mpnet::io::save(&req.out, &net, &card)
        .ctx(|| format!("saving {}", req.out.display()))?;
    Ok(MpnetTrained {
        card,
        demos: demos.len(),
        samples: samples.len(),
        seconds: (demo_s, train_s),
    })
}

impl MpnetTrained {
    /// What `sera train-mpnet` prints.
    pub fn summary(&self, out: &std::path::Path) -> serde_json::Value {
        let r = &self.card.report;
        serde_json::json!({
            "out": out.display().to_string(),
            "demos": self.demos,
            "samples": self.samples,
            "train_loss": r.train_loss.last(),
            "validation_loss": r.validation_loss.last(),
            "validation_rms_rad": r.validation_rms_rad,
            "baseline_rms_rad": r.baseline_rms_rad,
            "demos_s": self.seconds.0,
            "train_s": self.seconds.1,
        })
    }
}
