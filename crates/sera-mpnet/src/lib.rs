//! # sera-mpnet: the MPNet baseline
//!
//! A planner step of sera's data flow, beside SERA's latent roadmap: Motion Planning
//! Networks (Qureshi, Miao, Bency & Yip, 2019), rebuilt for arm_2 and its sensors.
//!
//! - [`grid`]: sensed points → occupancy grid (the obstacle encoder's input);
//! - [`net`]: the obstacle encoder and planning network, trained end to end on expert
//!   demonstrations ([`net::train`]);
//! - [`plan`]: bidirectional neural planning, lazy state contraction, replanning of invalid
//!   segments and the classical fallback;
//! - [`classical`]: the validity seam, RRT-Connect (expert and fallback), shortcutting;
//! - [`io`]: `mpnet.safetensors` + `mpnet.json`.
//!
//! The demonstrations (what the expert solves, what the sensors show) and the controller
//! that runs MPNet in the closed loop live in `sera-sim`, which owns scenes and sensors.

pub mod classical;
pub mod grid;
pub mod io;
pub mod net;
pub mod plan;

pub use classical::{RrtSettings, Validity};
pub use grid::ObstacleGrid;
pub use net::{Mpnet, MpnetConfig, Samples, TrainReport, TrainSettings};
pub use plan::{NeuralPlanner, PlanInfo, PlanSettings};
