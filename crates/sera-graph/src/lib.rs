//! # sera-graph: the latent roadmap and planning on it
//!
//! The sixth step of sera's data flow (Algorithm block 4). [`roadmap::Builder`] turns a
//! trained VAE into a connected graph of safe arm_2 configurations; [`plan`] searches it
//! (Dijkstra or A* over a filtered view, so blocked nodes are skipped without rebuilding)
//! and turns a path into a time-parametrised trajectory within the speed limits.

pub mod plan;
pub mod queue;
pub mod roadmap;
pub mod threat;

pub use plan::{PlanOutcome, Planner, Repair, Trajectory};
pub use roadmap::{BuildReport, BuildSettings, Builder, GraphError, Roadmap};
