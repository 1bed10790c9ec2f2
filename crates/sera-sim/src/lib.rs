//! # sera-sim: the closed-loop dual-arm simulator
//!
//! arm_1 moves by its own behaviour, oblivious of arm_2; arm_2 is driven by a
//! [`Controller`] that sees only its own state, the static scene, its sensor readings and
//! its current target; the simulator checks the ground truth exactly between steps.

pub mod arm1;
pub mod control;
pub mod controller;
pub mod error;
pub mod estimate;
pub mod estimate_worker;
pub mod faults;
pub mod paper;
pub mod perception;
pub mod scenario;
pub mod separation;
pub mod settings;
pub mod sim;
pub mod spacetime;
pub mod track;

pub use arm1::Arm1Motion;
pub use control::{ControlState, Controller, ControllerStats, CycleWork, Observation, Telemetry};
pub use controller::SeraController;
pub use error::SimError;
pub use estimate::{Arm1Estimator, EstimatorSettings, EstimatorStats};
pub use faults::SensorFaults;
pub use paper::PaperController;
pub use scenario::{generate, Adversary, Aim, Behaviour, Mode, Scenario};
pub use separation::Separation;
pub use settings::{Features, SeraSettings, Spacetime};
pub use sim::{
    run_episode, thread_cpu_ns, Contact, CycleTimes, EpisodeResult, Fault, Outcome, TraceRow,
};
pub use track::{ArmTrack, JointState, PerceptionKind};
