//! The methods a benchmark compares, and how each is built for one episode.
//!
//! Every method drives arm_2 through the same [`sera_sim::Controller`] seam, with the same
//! sensors, the same perception and separation governor and the same speed limit; what a
//! method needs beyond that (a roadmap, MPNet's networks, a certificate) is in [`Needs`].

use clap::ValueEnum;
use serde::{Deserialize, Serialize};

use sera_baselines::{DrrtSettings, DynamicRrtStar, MpnetController};
use sera_graph::Roadmap;
use sera_scene::Scene;
use sera_sensors::{Sensor, SensorSite};
use sera_sim::{Controller, PaperController, PerceptionKind, SeraController, SeraSettings};

use crate::omniscient::{Certificate, OmniscientController};
use crate::BenchError;

/// A planner of arm_2.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, ValueEnum, Serialize, Deserialize,
)]
#[serde(rename_all = "kebab-case")]
#[value(rename_all = "kebab-case")]
pub enum Method {
    /// SERA: sera's space-time controller on a learned roadmap ([`sera_sim::SeraController`]),
    /// seeing arm_1 by the run's perception (its sensors unless told otherwise).
    Sera,
    /// The paper's SERA, faithfully: its controller on the latent roadmap, no improvements.
    SeraPaper,
    /// The Dynamic RRT* baseline (Connell & La), same sensors and governor.
    Drrt,
    /// The MPNet baseline (Qureshi et al.), same sensors and governor; needs `--mpnet`.
    Mpnet,
    /// Ablation: SERA's replanning on a joint-space roadmap of the same size, no VAE.
    SeraJoint,
    /// Ablation: SERA told arm_1's true configuration at every step (its exact geometry)
    /// instead of its sensors.
    Oracle,
    /// The omniscient bound: told arm_1's whole motion, it plays the certificate's plan.
    Omniscient,
}

/// What a method needs beyond the scene and the sensors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Needs {
    /// SERA's latent roadmap (`--graph`).
    pub roadmap: bool,
    /// MPNet's networks (`--mpnet`).
    pub mpnet: bool,
    /// A joint-space roadmap of the latent roadmap's size.
    pub joint_roadmap: bool,
    /// The episode's certificate (the omniscient planner's roadmap).
    pub certificate: bool,
}

impl Method {
    /// Every method, in the order tables list them.
    pub const ALL: [Method; 7] = [
        Method::Sera,
        Method::SeraPaper,
        Method::Drrt,
        Method::Mpnet,
        Method::SeraJoint,
        Method::Oracle,
        Method::Omniscient,
    ];

    /// The name on the command line and in records (`sera`, `drrt`, …).
    pub fn name(self) -> &'static str {
        match self {
            Method::Sera => "sera",
            Method::SeraPaper => "sera-paper",
            Method::Drrt => "drrt",
            Method::Mpnet => "mpnet",
            Method::SeraJoint => "sera-joint",
            Method::Oracle => "oracle",
            Method::Omniscient => "omniscient",
        }
    }

    /// The method named `name`.
    ///
    /// # Errors
    /// [`BenchError::Invalid`] naming the known methods.
    pub fn parse(name: &str) -> Result<Self, BenchError> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| {
                BenchError::Invalid(format!(
                    "unknown method '{name}' (one of: {})",
                    Self::ALL.map(Method::name).join(", ")
                ))
            })
    }

    /// Its row label in tables.
    pub fn label(self) -> &'static str {
        match self {
            Method::Sera => "SERA (sera)",
            Method::SeraPaper => "SERA, the paper's controller (sera)",
            Method::Drrt => "Dynamic RRT* (sera)",
            Method::Mpnet => "MPNet (sera)",
            Method::SeraJoint => "ablation: SERA on a joint-space roadmap, no VAE",
            Method::Oracle => "ablation: SERA told arm_1's true geometry (oracle)",
            Method::Omniscient => "omniscient bound (told arm_1's whole motion)",
        }
    }

    /// What it needs.
    pub fn needs(self) -> Needs {
        match self {
            Method::Sera | Method::SeraPaper | Method::Oracle => Needs {
                roadmap: true,
                ..Needs::default()
            },
            Method::Drrt => Needs::default(),
            Method::Mpnet => Needs {
                mpnet: true,
                ..Needs::default()
            },
            Method::SeraJoint => Needs {
                joint_roadmap: true,
                ..Needs::default()
            },
            Method::Omniscient => Needs {
                certificate: true,
                ..Needs::default()
            },
        }
    }

    /// Whether it runs in episodes of `behaviour`: the omniscient bound only where arm_1's
    /// motion can be known in advance.
    pub fn runs_in(self, behaviour: sera_sim::Behaviour) -> bool {
        self != Method::Omniscient || behaviour != sera_sim::Behaviour::Adversarial
    }
}

/// What methods are built from: the scene, the sensors and each method's own inputs.
#[derive(Debug, Clone, Copy)]
pub struct Inputs<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// arm_2's sensors.
    pub sites: &'a [SensorSite],
    /// Their model.
    pub model: &'a Sensor,
    /// The separation model and SERA's settings (shared by every sensed method).
    pub settings: &'a SeraSettings,
    /// The latent roadmap (the paper's; `sera-paper` plans on it, and `sera` and `oracle`
    /// when `sera_roadmap` is not given).
    pub roadmap: Option<&'a Roadmap>,
    /// The roadmap `sera` and `oracle` plan on, when it is not the latent one (Table 1's
    /// sera: the 6-D decoded roadmap, `sera build-graph --decoded`).
    pub sera_roadmap: Option<&'a Roadmap>,
    /// The ablation's joint-space roadmap.
    pub joint_roadmap: Option<&'a Roadmap>,
    /// MPNet's networks.
    pub mpnet: Option<&'a sera_baselines::mpnet::Mpnet>,
    /// How `sera` and `sera-joint` learn of arm_1 (`oracle` is always told the truth).
    pub perception: PerceptionKind,
}

impl<'a> Inputs<'a> {
    /// The controller of `method` for the episode of `seed` (`certificate`: the episode's,
    /// for the omniscient bound).
    ///
    /// # Errors
    /// [`BenchError::Invalid`] when an input the method needs is missing or does not fit
    /// the scene.
    pub fn controller(
        &self,
        method: Method,
        seed: u64,
        certificate: Option<&Certificate>,
    ) -> Result<Box<dyn Controller + 'a>, BenchError> {
        let missing =
            |what: &str| BenchError::Invalid(format!("method {} needs {what}", method.name()));
        let invalid =
            |e: sera_sim::SimError| BenchError::Invalid(format!("method {}: {e}", method.name()));
        Ok(match method {
            Method::SeraPaper => Box::new(
                PaperController::new(
                    self.scene,
                    self.roadmap.ok_or_else(|| missing("a roadmap (--graph)"))?,
                    self.sites.to_vec(),
                    self.model.clone(),
                    self.settings.without_flags(),
                )
                .map_err(invalid)?,
            ),
            Method::Sera | Method::Oracle | Method::SeraJoint => {
                let map = if method == Method::SeraJoint {
                    self.joint_roadmap
                        .ok_or_else(|| missing("a joint-space roadmap"))?
                } else {
                    self.sera_roadmap
                        .or(self.roadmap)
                        .ok_or_else(|| missing("a roadmap (--graph)"))?
                };
                let kind = if method == Method::Oracle {
                    PerceptionKind::Oracle
                } else {
                    self.perception
                };
                Box::new(
                    SeraController::new(
                        self.scene,
                        map,
                        self.sites.to_vec(),
                        self.model.clone(),
                        self.settings.clone(),
                    )
                    .map_err(invalid)?
                    .with_perception(kind),
                )
            }
            Method::Drrt => Box::new(
                DynamicRrtStar::new(
                    self.scene,
                    sera_scene::ADAPTIVE,
                    self.sites.to_vec(),
                    self.model.clone(),
                    self.settings.separation.clone(),
                    DrrtSettings {
                        seed,
                        ..DrrtSettings::default()
                    },
                )
                .map_err(invalid)?,
            ),
            Method::Mpnet => Box::new(
                MpnetController::new(
                    self.scene,
                    self.mpnet.ok_or_else(|| {
                        missing("its networks: --mpnet DIR (from `sera train-mpnet`)")
                    })?,
                    self.sites.to_vec(),
                    self.model.clone(),
                    self.settings.separation.clone(),
                    seed,
                )
                .map_err(invalid)?,
            ),
            Method::Omniscient => Box::new(OmniscientController::new(
                certificate.ok_or_else(|| missing("the episode's certificate"))?,
            )),
        })
    }
}
