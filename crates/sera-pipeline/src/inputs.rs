//! What the sensed methods run with — the model, roadmaps, networks, sensors and settings —
//! read the same way by `sera run`, `sera bench table1` and the demo.

use std::path::PathBuf;

use sera_bench::load::{Loaded, Sources};
use sera_bench::Method;
use sera_sim::SeraSettings;

use crate::error::{PipelineError, Result};
use crate::progress::Progress;

/// Where the inputs are, and what to change in them.
#[derive(Debug, Clone)]
pub struct InputRequest {
    /// The model directory (its card names the scene).
    pub model: PathBuf,
    /// SERA's latent roadmap.
    pub graph: Option<PathBuf>,
    /// The roadmap `sera` (and `oracle`) plan on, when not the latent one.
    pub sera_graph: Option<PathBuf>,
    /// MPNet's networks.
    pub mpnet: Option<PathBuf>,
    /// A sensors file; else `layout`.
    pub sensors: Option<PathBuf>,
    /// `faces`, `grid3` or `grid2` (see [`sera_bench::load::sites`]).
    pub layout: String,
    /// What each sensor is.
    pub sensor: sera_sensors::Sensor,
    /// A settings file (JSON object with any of [`SeraSettings`]' fields).
    pub settings: Option<PathBuf>,
    /// Flags of [`SeraSettings::FLAGS`] to turn on, then off.
    pub features: (Vec<String>, Vec<String>),
    /// How `sera` and `sera-joint` learn of arm_1.
    pub perception: sera_sim::PerceptionKind,
}

impl InputRequest {
    /// The model's inputs with sera's defaults: 42 face sensors, ultrasonic, no files.
    pub fn new(model: PathBuf) -> Self {
        Self {
            model,
            graph: None,
            sera_graph: None,
            mpnet: None,
            sensors: None,
            layout: "faces".into(),
            sensor: std::sync::Arc::new(sera_sensors::UltrasonicModel::default()),
            settings: None,
            features: (Vec::new(), Vec::new()),
            perception: sera_sim::PerceptionKind::Sensors,
        }
    }
}

/// Turns on the flags named in `with`, then off those in `without`.
///
/// # Errors
/// A name that is not a flag's, naming the flags.
pub fn apply_features(
    settings: &mut SeraSettings,
    with: &[String],
    without: &[String],
) -> Result<()> {
    for (names, on, arg) in [(with, true, "--with"), (without, false, "--without")] {
        for n in names {
            let flag = settings.flag(n).ok_or_else(|| {
                PipelineError::Invalid(format!(
                    "{arg}: unknown feature '{n}' (one of: {})",
                    SeraSettings::FLAGS.join(", ")
                ))
            })?;
            *flag = on;
        }
    }
    Ok(())
}

/// Loads what `methods` need (see [`Loaded::load`]; `seed` seeds the joint-space
/// ablation's roadmap), with the settings file, the features and the sensor applied.
///
/// # Errors
/// A file that cannot be read, an input a method needs that is not given, or an unknown
/// feature.
pub fn load(
    req: &InputRequest,
    methods: &[Method],
    seed: u64,
    progress: &dyn Progress,
) -> Result<Loaded> {
    let mut loaded = Loaded::load(
        Sources {
            model: &req.model,
            graph: req.graph.as_deref(),
            mpnet: req.mpnet.as_deref(),
            sensors: req.sensors.as_deref(),
            layout: &req.layout,
        },
        methods,
        seed,
    )?;
    if let (Some(map), Some(r)) = (&loaded.joint_roadmap, &loaded.roadmap) {
        progress.note(&format!(
            "ablation roadmap: {} joint-space nodes, {} edges (latent roadmap: {} nodes, {} edges)",
            map.nodes.len(),
            map.edges.len(),
            r.nodes.len(),
            r.edges.len()
        ));
    }
    if let Some(g) = &req.sera_graph {
        loaded.with_sera_graph(g)?;
    }
    if let Some(p) = &req.settings {
        loaded.settings = sera_bench::load::settings(p)?;
    }
    apply_features(&mut loaded.settings, &req.features.0, &req.features.1)?;
    loaded.model = req.sensor.clone();
    req.perception
        .validate()
        .map_err(|e| PipelineError::Invalid(format!("--perception: {e}")))?;
    loaded.perception = req.perception;
    Ok(loaded)
}
