//! # sera-sim: the closed-loop dual-arm simulator
//!
//! arm_1 moves by its own behaviour, oblivious of arm_2; arm_2 is driven by a
//! [`Controller`] that sees only its own state, the static scene, its sensor readings and
//! its current target; the simulator checks the ground truth exactly between steps.

pub mod arm1;
pub mod controller;
pub mod drrt;
pub mod mpnet;
pub mod perception;
pub mod scenario;
pub mod sim;

pub use arm1::Arm1Motion;
pub use controller::{
    Controller, ControllerStats, Features, Observation, SeraController, SeraSettings, Telemetry,
};
pub use drrt::{DrrtSettings, DynamicRrtStar};
pub use mpnet::{demonstration, Demo, DemoSettings, MpnetController};
pub use scenario::{generate, Adversary, Aim, Behaviour, Mode, Scenario};
pub use sim::{run_episode, Contact, CycleTimes, EpisodeResult, Fault, Outcome, TraceRow};
