//! # sera: reactive whole-body obstacle avoidance between collaborating robot arms
//!
//! One arm (the *adaptive* one, arm_2) keeps working while the *other* arm (arm_1, or a
//! person) moves through its space; it sees the other only through range sensors on its
//! links and plans on a roadmap learnt from the pair's configuration space (the SERA paper,
//! and past it). This crate is the library's front door: every step of the data flow is one
//! crate, re-exported here under the name of its step, and [`prelude`] holds what a program
//! usually needs.
//!
//! | step | module | what it owns |
//! |---|---|---|
//! | robot model | [`robot`] | URDF, forward / inverse kinematics |
//! | scene & collision | [`scene`] | two arms on a table, roles, the task region, exact distance queries |
//! | sensors | [`sensors`] | the [`sensors::RangeSensor`] seam (ultrasonic, time of flight), the array, placement |
//! | dataset | [`dataset`] | stochastic synchronous motion → samples, the VAE's rows, collision events |
//! | manifold | [`vae`] | the VAE (hand-written layers over `gemm`), safetensors files |
//! | latent graph | [`graph`] | the roadmap, its A\*/Dijkstra, repair |
//! | planner & simulator | [`sim`] | the separation model, perception, SERA's controller, the closed loop |
//! | baselines | [`baselines`] | Dynamic RRT\*, MPNet |
//! | benchmark | [`bench`](mod@bench) | certified scenarios, the omniscient bound, Table 1 |
//! | figures | [`plot`] | every PNG, through one chart helper |
//! | stages | [`pipeline`] | each subcommand's step, files in and files out; the demo |
//!
//! ## From a scene to an episode
//!
//! Scene → dataset → model → roadmap → controller → episode, small enough to run in a few
//! seconds (the shipped models in `assets/demo` are the full-size ones; `sera demo` runs the
//! whole pipeline):
//!
//! ```
//! use std::sync::Arc;
//! use sera::prelude::*;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // The built-in scene: two Manipulator-H arms across a table; arm_2 adapts.
//! let scene = Scene::builtin("dual_manipulator_h")?;
//!
//! // Data: both arms in stochastic synchronous motion, each sample flagged safe or not.
//! let spec = DatasetSpec { samples: 4000, chunk_rows: 2000, ..DatasetSpec::default() };
//! let generator = Generator::new(&scene, spec)?;
//! let mut table = generator.chunk(0);
//! table.append(&generator.chunk(1));
//! let rows = vae_rows(&table, &scene, 0)?;
//!
//! // The manifold: a small VAE (the paper's is {450, 250, 100}, `sera train`).
//! let out = std::env::temp_dir().join(format!("sera-facade-{}", std::process::id()));
//! let fit = fit(
//!     &FitRequest {
//!         rows: &rows.rows,
//!         vae: VaeConfig { hidden: vec![64, 32, 16], latent: 2, ..VaeConfig::default() },
//!         train: TrainConfig { epochs: 2, ..TrainConfig::default() },
//!         joint_columns: rows.names.clone(),
//!         provenance: serde_json::Value::Null,
//!         out: &out,
//!         resume: false,
//!     },
//!     &mut |_| {},
//! )?;
//!
//! // The roadmap of the adaptive arm: decoded safe configurations, joined by checked edges.
//! let roadmap = Builder::new(&fit.vae, &scene, ADAPTIVE)?.decoded(600, 8, 0)?;
//! assert!(roadmap.nodes.len() > 100);
//!
//! // SERA's controller, seeing arm_1 only through 42 ultrasonic sensors on arm_2's faces.
//! let sensor: Sensor = Arc::new(UltrasonicModel::default());
//! let sites = face_centre_sites(&scene, ADAPTIVE);
//! let mut controller =
//!     SeraController::new(&scene, &roadmap, sites.clone(), sensor.clone(), SeraSettings::default())?;
//!
//! // One closed-loop episode: arm_1 parks across arm_2's way (seed 3, mode A).
//! let scenario = generate(&scene, 3, Mode::A, Behaviour::Scripted);
//! let result = run_episode(&scene, &scenario, &sites, &sensor, &mut controller, 10);
//! println!("{:?} after {:.1} s, {} replans", result.outcome, result.total_s, result.stats.replans);
//! assert!(!result.trace.is_empty());
//! # let _ = std::fs::remove_dir_all(&out);
//! # Ok(())
//! # }
//! ```

pub use sera_baselines as baselines;
pub use sera_bench as bench;
pub use sera_dataset as dataset;
pub use sera_graph as graph;
pub use sera_pipeline as pipeline;
pub use sera_plot as plot;
pub use sera_robot as robot;
pub use sera_scene as scene;
pub use sera_sensors as sensors;
pub use sera_sim as sim;
pub use sera_vae as vae;

/// What a program driving sera usually needs, one `use` away.
pub mod prelude {
    pub use sera_baselines::{DrrtSettings, DynamicRrtStar, MpnetController};
    pub use sera_dataset::{collision_events, vae_rows, DatasetSpec, Generator, Table};
    pub use sera_graph::{BuildSettings, Builder, Planner, Roadmap};
    pub use sera_robot::RobotModel;
    pub use sera_scene::{QueryContext, Scene, ADAPTIVE, OTHER};
    pub use sera_sensors::{
        face_centre_sites, RangeSensor, Sensor, SensorArray, SensorSite, SensorsFile, TofModel,
        UltrasonicModel,
    };
    pub use sera_sim::{
        generate, run_episode, Behaviour, Controller, EpisodeResult, Mode, Outcome, Separation,
        SeraController, SeraSettings,
    };
    pub use sera_vae::{fit, FitRequest, TrainConfig, Vae, VaeConfig};
}
