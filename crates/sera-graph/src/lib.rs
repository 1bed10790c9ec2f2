//! # sera-graph: the latent roadmap and planning on it
//!
//! The sixth step of sera's data flow (Algorithm block 4). [`roadmap::Builder`] turns a
//! trained VAE into a connected graph of safe arm_2 configurations; [`plan`] searches it
//! (Dijkstra or A* over a filtered view, so blocked nodes are skipped without rebuilding)
//! and turns a path into a time-parametrised trajectory within the speed limits.
//!
//! ```
//! use sera_graph::roadmap::Node;
//! use sera_graph::{Planner, Repair, Roadmap};
//!
//! // Five configurations of arm_2 in a row (joint 1 from -0.4 to 0.4 rad), and a detour node.
//! let q = |j1: f64, j2: f64| vec![j1, j2, 0.0, 0.0, 0.0, 0.0];
//! let mut nodes: Vec<Node> = (0..5)
//!     .map(|i| Node { latent: [i as f64, 0.0], q: q(-0.4 + 0.2 * i as f64, 0.0), q_other: vec![0.0; 6], safe_prob: 1.0 })
//!     .collect();
//! nodes.push(Node { latent: [2.0, 1.0], q: q(0.0, 0.2), q_other: vec![0.0; 6], safe_prob: 1.0 });
//! let mut edges: Vec<(u32, u32, f64)> = (0..4).map(|i| (i, i + 1, 0.2)).collect();
//! edges.extend([(1, 5, 0.283), (5, 3, 0.283)]);
//! let map = Roadmap { arm: 1, nodes, edges };
//! let scene = sera_scene::Scene::builtin("dual_manipulator_h")?;
//! let planner = Planner::new(&map, &scene)?;
//! let (_, path) = planner.search(0, 4, &[false; 6], true).unwrap();
//! assert_eq!(path, [0, 1, 2, 3, 4]);
//! // A sensed threat blocks node 2: the repair goes around it through node 5.
//! let field = planner.distance_field(4);
//! let (repaired, _) = planner
//!     .repair(&path, &|i| i == 2, &|_| 0.0, &|i| field[i], Repair::default())
//!     .unwrap();
//! assert_eq!(repaired, [0, 1, 5, 3, 4]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod decoded;
pub mod plan;
pub mod queue;
pub mod roadmap;
pub mod threat;

pub use plan::{PlanOutcome, Planner, Progress, Repair, SearchJob, Trajectory};
pub use roadmap::{BuildReport, BuildSettings, Builder, GraphError, Roadmap};
