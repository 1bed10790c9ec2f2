//! The MPNet baseline: Motion Planning Networks (Qureshi, Miao, Bency & Yip, 2019),
//! rebuilt for arm_2 and its sensors.
//!
//! - [`grid`]: sensed points → occupancy grid (the obstacle encoder's input);
//! - [`net`]: the obstacle encoder and planning network, trained end to end on expert
//!   demonstrations ([`net::train`]);
//! - [`plan`]: bidirectional neural planning, lazy state contraction, replanning of invalid
//!   segments and the classical fallback;
//! - [`classical`]: the validity seam, RRT-Connect (expert and fallback), shortcutting;
//! - [`io`]: `mpnet.safetensors` + `mpnet.json`;
//! - [`controller`]: the demonstrations (what the expert solves, what the sensors show) and
//!   the controller that runs MPNet in the closed loop.
//!
//! ```
//! use rand::SeedableRng;
//! use sera_baselines::mpnet::{Mpnet, MpnetConfig, NeuralPlanner, ObstacleGrid, PlanSettings, Validity};
//!
//! // A 2-joint toy arm in free space (every state and motion valid), an untrained network:
//! // the planner still returns a checked path (neural steps, contraction, fallback).
//! struct Free;
//! impl Validity for Free {
//!     fn state(&mut self, _: &[f64]) -> bool { true }
//!     fn motion(&mut self, _: &[f64], _: &[f64]) -> bool { true }
//! }
//! let grid = ObstacleGrid { lo: [0.0; 3], hi: [1.0; 3], dims: [2, 2, 2] };
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! let net = Mpnet::new(MpnetConfig::new(grid.clone(), 2), &mut rng);
//! let code = net.encode(&grid.encode(&[[0.2, 0.7, 0.5]]));
//! let planner = NeuralPlanner { net: &net, limits: vec![(-3.0, 3.0); 2], settings: PlanSettings::default() };
//! let (path, _) = planner.plan(&code, &[0.0, 0.0], &[1.0, -1.0], &mut Free, &mut rng).unwrap();
//! assert_eq!(path, [vec![0.0, 0.0], vec![1.0, -1.0]]); // free space: one straight motion
//! ```

pub mod classical;
pub mod controller;
pub mod grid;
pub mod io;
pub mod net;
pub mod plan;

pub use classical::{RrtSettings, Validity};
pub use controller::{demonstration, Demonstration, DemonstrationSettings, MpnetController};
pub use grid::ObstacleGrid;
pub use net::{Mpnet, MpnetConfig, Samples, TrainReport, TrainSettings};
pub use plan::{NeuralPlanner, PlanInfo, PlanSettings};
