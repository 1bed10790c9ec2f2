//! What episodes run with, read from the files the other steps wrote: a model's scene, the
//! roadmaps, MPNet's networks, arm_2's sensors and a settings file — each checked where it
//! is read (a roadmap of another arm, a scene that is not a two-arm scene, an unknown
//! sensor layout are errors naming the file), then held in [`Loaded`], which lends the
//! runner its [`Inputs`].

use std::path::Path;
use std::sync::Arc;

use sera_baselines::mpnet::Mpnet;
use sera_graph::Roadmap;
use sera_scene::{Scene, ADAPTIVE};
use sera_sensors::{face_centre_sites, Sensor, SensorSite, SensorsFile, UltrasonicModel};
use sera_sim::SeraSettings;

use crate::method::{Inputs, Method, Needs};
use crate::BenchError;

fn file(path: &Path, e: impl std::fmt::Display) -> BenchError {
    BenchError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}
use sera_robot::chain;

/// The scene a model (in `dir`, its card `card`) was trained on: a two-arm scene with roles
/// and a task region, which every method needs.
///
/// # Errors
/// [`BenchError::File`] naming `config.json` when the scene cannot be loaded or is not a
/// two-arm scene.
pub fn model_scene(card: &sera_vae::ModelCard, dir: &Path) -> Result<Scene, BenchError> {
    let config = dir.join(sera_vae::io::CONFIG_FILE);
    let spec = card.scene_spec(dir).map_err(|e| file(&config, chain(&e)))?;
    let scene = Scene::load(spec)
        .map_err(|e| file(&config, format!("loading scene {spec}: {}", chain(&e))))?;
    scene
        .task_region()
        .map_err(|e| file(&config, format!("scene {spec}: {e}")))?;
    Ok(scene)
}

/// The roadmap in `dir` (`roadmap.safetensors`), checked to be one of arm_2 of `scene`: a
/// roadmap of another arm or of configurations of another size is refused, naming the
/// directory, instead of planning the wrong arm.
///
/// # Errors
/// [`BenchError::File`]: a file that cannot be read, or a roadmap of another arm.
pub fn roadmap(scene: &Scene, dir: &Path) -> Result<Roadmap, BenchError> {
    let path = dir.join("roadmap.safetensors");
    let map = Roadmap::load(&path)
        .map_err(|e| file(dir, format!("reading the roadmap: {}", chain(&e))))?;
    let adaptive = scene.arms.get(ADAPTIVE);
    if map.arm == ADAPTIVE
        && adaptive.is_some_and(|a| map.nodes.iter().all(|x| x.q.len() == a.robot.dof()))
    {
        Ok(map)
    } else {
        Err(file(
            dir,
            format!("the roadmap is not of arm_2 of scene {}", scene.name),
        ))
    }
}

/// arm_2's sensors: the file `sensors` (from `sera place-sensors`), else the `layout`
/// (`faces`: one per face of arm_2's link boxes; `faces-zones`: a 4 × 4 multi-zone package
/// there, 16 sites each, for `--sensor-model tof-zones`; `grid2` / `grid3`: a 2 × 2 / 3 × 3
/// grid on every face).
///
/// # Errors
/// A sensors file that cannot be read or does not fit the scene, or an unknown layout.
pub fn sites(
    scene: &Scene,
    sensors: Option<&Path>,
    layout: &str,
) -> Result<Vec<SensorSite>, BenchError> {
    match (sensors, layout) {
        // A read error names the file itself; a site that does not fit the scene is named
        // with it.
        (Some(p), _) => SensorsFile::read(p)
            .map_err(|e| BenchError::Invalid(e.to_string()))?
            .sites(scene)
            .map_err(|e| file(p, e)),
        (None, "faces") => Ok(face_centre_sites(scene, ADAPTIVE)),
        (None, "faces-zones") => Ok(sera_sensors::multizone::zone_sites(
            &face_centre_sites(scene, ADAPTIVE),
            4,
        )),
        (None, "grid2" | "grid3") => Ok(sera_sensors::placement::candidates(
            scene,
            ADAPTIVE,
            &sera_sensors::PlacementSettings {
                grid: if layout == "grid2" { 2 } else { 3 },
                tilt_deg: 0.0,
                ..Default::default()
            },
        )),
        (None, other) => Err(BenchError::Invalid(format!(
            "--layout {other}: unknown sensor layout (faces, faces-zones, grid2, grid3)"
        ))),
    }
}

/// MPNet's networks from `dir`.
///
/// # Errors
/// [`BenchError::File`] when they cannot be read.
pub fn mpnet(dir: &Path) -> Result<Mpnet, BenchError> {
    sera_baselines::mpnet::io::load(dir)
        .map(|(net, _)| net)
        .map_err(|e| file(dir, format!("loading MPNet model: {}", chain(&e))))
}

/// A controller settings file: a JSON object with any of [`SeraSettings`]' fields (the
/// others keep their defaults).
///
/// # Errors
/// [`BenchError::File`] when it cannot be read, is not a JSON object, has a field that is
/// not a setting (at any depth) or a value out of range ([`SeraSettings::validate`]).
pub fn settings(path: &Path) -> Result<SeraSettings, BenchError> {
    let text = std::fs::read_to_string(path).map_err(|e| file(path, e))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| file(path, format!("not JSON: {e}")))?;
    // serde would also take a JSON array of the fields in order: a settings file names them.
    if !value.is_object() {
        return Err(file(path, "a controller settings file is a JSON object"));
    }
    let s: SeraSettings = serde_json::from_value(value)
        .map_err(|e| file(path, format!("not a valid controller settings object: {e}")))?;
    s.validate().map_err(|e| file(path, e))?;
    Ok(s)
}

/// What episodes run with, loaded once: the scene, sensors, settings and each method's
/// inputs.
#[derive(Debug)]
pub struct Loaded {
    /// The VAE (for its latent-plane figures).
    pub vae: sera_vae::Vae,
    /// Its card (the scene it names, its latent box).
    pub card: sera_vae::ModelCard,
    /// The scene (from the model's card).
    pub scene: Scene,
    /// arm_2's sensors.
    pub sites: Vec<SensorSite>,
    /// What each of them is.
    pub model: Sensor,
    /// The separation model and SERA's settings.
    pub settings: SeraSettings,
    /// SERA's latent roadmap.
    pub roadmap: Option<Roadmap>,
    /// The roadmap `sera` plans on when it is not the latent one (`--sera-graph`).
    pub sera_roadmap: Option<Roadmap>,
    /// The ablation's joint-space roadmap (as many nodes as the latent one).
    pub joint_roadmap: Option<Roadmap>,
    /// MPNet's networks.
    pub mpnet: Option<Mpnet>,
    /// How `sera` and `sera-joint` learn of arm_1 (the sensors unless told otherwise).
    pub perception: sera_sim::PerceptionKind,
}

/// Where [`Loaded::load`] reads from.
#[derive(Debug, Clone, Copy)]
pub struct Sources<'p> {
    /// The VAE's directory (its card names the scene).
    pub model: &'p Path,
    /// The latent roadmap's directory.
    pub graph: Option<&'p Path>,
    /// MPNet's directory.
    pub mpnet: Option<&'p Path>,
    /// A sensors file (else `layout`).
    pub sensors: Option<&'p Path>,
    /// The sensor layout without a file (see [`sites`]).
    pub layout: &'p str,
}

impl Loaded {
    /// Loads what `methods` need from `from`; for `sera-joint` a joint-space roadmap of the
    /// latent roadmap's size too (seeded by `seed`). The sensors are ultrasonic and the
    /// settings sera's until the caller sets them.
    ///
    /// # Errors
    /// A file that cannot be read, or an input a method needs that is not given.
    pub fn load(from: Sources<'_>, methods: &[Method], seed: u64) -> Result<Self, BenchError> {
        let config = from.model.join(sera_vae::io::CONFIG_FILE);
        let (vae, card) = sera_vae::load(from.model)
            .map_err(|e| file(from.model, format!("loading model: {}", chain(&e))))?;
        let scene = model_scene(&card, from.model)?;
        let needs = |f: fn(Needs) -> bool| methods.iter().any(|m| f(m.needs()));
        let roadmap = match from.graph {
            Some(g) => Some(roadmap(&scene, g)?),
            None if needs(|n| n.roadmap || n.joint_roadmap) => {
                return Err(BenchError::Invalid("--graph DIR is needed by the methods sera, oracle and sera-joint (from `sera build-graph`)".into()));
            }
            None => None,
        };
        let mpnet = from.mpnet.map(mpnet).transpose()?;
        if mpnet.is_none() && needs(|n| n.mpnet) {
            return Err(BenchError::Invalid(
                "method mpnet needs its networks: --mpnet DIR (from `sera train-mpnet`)".into(),
            ));
        }
        let joint_roadmap = match (&roadmap, needs(|n| n.joint_roadmap)) {
            (Some(r), true) => Some(
                sera_graph::roadmap::joint_space_roadmap_of_size(
                    &scene,
                    ADAPTIVE,
                    r.nodes.len(),
                    8,
                    seed,
                )
                .map_err(|e| file(&config, chain(&e)))?,
            ),
            _ => None,
        };
        let sites = sites(&scene, from.sensors, from.layout)?;
        Ok(Self {
            vae,
            card,
            scene,
            sites,
            model: Arc::new(UltrasonicModel::default()),
            settings: SeraSettings::default(),
            roadmap,
            sera_roadmap: None,
            joint_roadmap,
            mpnet,
            perception: sera_sim::PerceptionKind::Sensors,
        })
    }

    /// Makes `sera` (and `oracle`) plan on the roadmap of `graph` instead of the latent one.
    ///
    /// # Errors
    /// A roadmap that cannot be read, or one of another arm or size of configuration.
    pub fn with_sera_graph(&mut self, graph: &Path) -> Result<(), BenchError> {
        self.sera_roadmap = Some(roadmap(&self.scene, graph)?);
        Ok(())
    }

    /// The runner's inputs.
    pub fn inputs(&self) -> Inputs<'_> {
        Inputs {
            scene: &self.scene,
            sites: &self.sites,
            model: &self.model,
            settings: &self.settings,
            roadmap: self.roadmap.as_ref(),
            sera_roadmap: self.sera_roadmap.as_ref(),
            joint_roadmap: self.joint_roadmap.as_ref(),
            mpnet: self.mpnet.as_ref(),
            perception: self.perception,
        }
    }
}
