//! # sera-baselines: what Table 1 compares SERA with
//!
//! The planner step of sera's data flow, beside SERA's latent roadmap
//! ([`sera_sim::SeraController`]): the two baselines of the paper's Table 1, run in the same
//! simulator, through the same sensors and the same separation model
//! ([`sera_sim::Separation`], [`sera_sim::perception::Perception`]).
//!
//! - [`drrt`]: Dynamic RRT\* — an RRT\* tree rooted at the goal, grown each control cycle,
//!   whose nodes a sensed obstacle invalidates and whose orphans are re-adopted;
//! - [`mpnet`]: Motion Planning Networks (Qureshi, Miao, Bency & Yip, 2019), rebuilt for
//!   arm_2 and its sensors: the networks, their training on expert demonstrations, neural
//!   planning and its closed-loop controller;
//! - [`follower`]: the waypoint follower both drive their paths with (through the
//!   separation governor).

pub mod drrt;
pub mod follower;
pub mod mpnet;

pub use drrt::{DrrtSettings, DynamicRrtStar};
pub use follower::WaypointFollower;
pub use mpnet::{demonstration, Demonstration, DemonstrationSettings, MpnetController};
