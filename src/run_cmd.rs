//! `sera run`: closed-loop episodes of SERA's controller against arm_1.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use sera_graph::Roadmap;
use sera_scene::Scene;
use sera_sensors::{face_centre_sites, SensorSite, SiteRecord, UltrasonicModel};
use sera_sim::{generate, run_episode, Behaviour, Mode, Outcome, SeraController, SeraSettings};

/// Mode of operation (SPEC.md).
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ModeArg {
    /// One target per arm.
    A,
    /// Three targets in sequence.
    B,
}

/// arm_1 behaviour.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum BehaviourArg {
    /// Given targets near arm_2's.
    Scripted,
    /// Random targets in the overlap.
    Random,
    /// Chases arm_2's end effector.
    Adversarial,
    /// Does not move.
    Still,
}

/// `sera run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Model directory (for the scene).
    #[arg(long)]
    model: PathBuf,
    /// Graph directory (from `sera build-graph`).
    #[arg(long)]
    graph: PathBuf,
    /// Sensors file (from `sera place-sensors`); default: one sensor at the centre of every
    /// face of arm_2's links.
    #[arg(long)]
    sensors: Option<PathBuf>,
    /// Mode A or B.
    #[arg(long, value_enum, default_value = "a")]
    mode: ModeArg,
    /// arm_1 behaviour.
    #[arg(long, value_enum, default_value = "scripted")]
    behaviour: BehaviourArg,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Episodes (seeds seed, seed+1, …).
    #[arg(long, default_value_t = 1)]
    episodes: u64,
    /// Ignore the sensors (blind ablation).
    #[arg(long)]
    blind: bool,
    /// Write each episode's trace and summary here.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Loads sensor sites: a `sensors.json` or the face-centre default.
pub fn load_sites(scene: &Scene, path: Option<&PathBuf>) -> Result<Vec<SensorSite>> {
    match path {
        Some(p) => {
            let v: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            )
            .with_context(|| format!("parsing {}", p.display()))?;
            let recs: Vec<SiteRecord> = serde_json::from_value(v["sensors"].clone())
                .with_context(|| format!("{}: field 'sensors'", p.display()))?;
            recs.iter()
                .map(|r| SensorSite::from_record(scene, r).map_err(anyhow::Error::msg))
                .collect()
        }
        None => Ok(face_centre_sites(scene, 1)),
    }
}

/// `sera run`.
pub fn run(a: &RunArgs) -> Result<()> {
    let (_, card) =
        sera_vae::load(&a.model).with_context(|| format!("loading model {}", a.model.display()))?;
    let spec = card.provenance["dataset"]["scene"]
        .as_str()
        .unwrap_or("builtin:dual_manipulator_h");
    let scene = Scene::load(spec)?;
    let roadmap = Roadmap::load(&a.graph.join("roadmap.safetensors"))?;
    let sites = load_sites(&scene, a.sensors.as_ref())?;
    let model = UltrasonicModel::default();
    let mode = match a.mode {
        ModeArg::A => Mode::A,
        ModeArg::B => Mode::B,
    };
    let behaviour = match a.behaviour {
        BehaviourArg::Scripted => Behaviour::Scripted,
        BehaviourArg::Random => Behaviour::Random,
        BehaviourArg::Adversarial => Behaviour::Adversarial,
        BehaviourArg::Still => Behaviour::Still,
    };
    let (mut ok, mut coll, mut timeout) = (0, 0, 0);
    for seed in a.seed..a.seed + a.episodes {
        let scenario = generate(&scene, seed, mode, behaviour);
        let settings = SeraSettings {
            blind: a.blind,
            ..SeraSettings::default()
        };
        let mut c = SeraController::new(&scene, &roadmap, sites.clone(), model.clone(), settings)?;
        let r = run_episode(&scene, &scenario, &sites, &model, &mut c, 10);
        match r.outcome {
            Outcome::Success => ok += 1,
            Outcome::Collision => coll += 1,
            Outcome::Timeout => timeout += 1,
        }
        println!(
            "seed {seed}: {:?} ({} of {} targets) T = {:.2} s (compute {:.4} s + execution {:.2} s), replans {}, stops {}, min clearance {:.3} m{}",
            r.outcome,
            r.targets_reached,
            scenario.arm2_targets.len(),
            r.total_s,
            r.compute_s,
            r.execution_s,
            r.stats.replans,
            r.stats.stops,
            r.min_clearance_m,
            r.contact.as_ref().map(|c| format!(", contact {c}")).unwrap_or_default()
        );
        if let Some(dir) = &a.out {
            std::fs::create_dir_all(dir)?;
            let f = dir.join(format!("episode_{seed}.json"));
            std::fs::write(
                &f,
                serde_json::to_string(&serde_json::json!({"scenario": scenario, "result": r}))?,
            )
            .with_context(|| format!("writing {}", f.display()))?;
        }
    }
    println!(
        "{} episodes: {ok} success, {coll} collision, {timeout} timeout",
        a.episodes
    );
    Ok(())
}
