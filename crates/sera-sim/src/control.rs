//! The controller seam: what a planner for arm_2 sees each control step ([`Observation`]),
//! what it answers (a setpoint, through [`Controller`]), and what it reports of itself
//! ([`ControllerStats`], [`Telemetry`]). The simulator drives any controller through it;
//! SERA's ([`crate::SeraController`]) and the baselines implement it.

use sera_sensors::Reading;
use serde::{Deserialize, Serialize};

/// What a controller sees each step.
#[derive(Debug)]
pub struct Observation<'a> {
    /// Simulated time (s).
    pub t: f64,
    /// arm_2's joint values.
    pub q: &'a [f64],
    /// The current target (joint goal).
    pub target: &'a [f64],
    /// Index of the current target.
    pub target_index: usize,
    /// Readings that arrived this step.
    pub readings: &'a [Reading],
    /// arm_1's true configuration — given only to controllers whose
    /// [`Controller::oracle`] is true (the labelled oracle ablation), `None` otherwise.
    pub other_q: Option<&'a [f64]>,
}

/// Self-measured counters of a controller.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerStats {
    /// Replans (path repairs and full searches) after sensed threats.
    pub replans: usize,
    /// Protective stops started.
    pub stops: usize,
    /// Evasive motions started.
    pub evasions: usize,
    /// Waits for a blocked way to clear (feature `wait`).
    #[serde(default)]
    pub waits: usize,
    /// Initial plans (one per target, plus retries after a failed one).
    pub plans: usize,
    /// Compute time of plans and replans (ns).
    pub plan_ns: u64,
    /// Replanning latencies (ns).
    pub replan_ns: Vec<u64>,
    /// Nodes tested for threats at the last replan.
    pub blocked_nodes: usize,
}

/// What the controller is doing at this instant (for traces and plots).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// Smallest distance from arm_2's links to a remembered point (m; infinite if none).
    pub sensed_distance_m: f64,
    /// The safety distance `S` of the constraining point at the speed chosen (m).
    pub safety_m: f64,
    /// Speed scale applied to the step (0 = stopped, 1 = full speed).
    pub speed_scale: f64,
    /// In a protective stop.
    pub stopped: bool,
    /// Moving to an evasive node.
    pub evading: bool,
}

/// A controller of arm_2.
pub trait Controller {
    /// A short name for reports.
    fn name(&self) -> String;
    /// The next setpoint of arm_2 (the simulator moves toward it at the speed limit).
    fn step(&mut self, obs: &Observation) -> Vec<f64>;
    /// Counters.
    fn stats(&self) -> ControllerStats;
    /// Latest path in roadmap nodes (for traces and plots; empty if none).
    fn path(&self) -> Vec<u32> {
        Vec::new()
    }
    /// Remembered obstacle points (for traces).
    fn obstacles(&self) -> Vec<[f64; 3]> {
        Vec::new()
    }
    /// Does this controller read arm_1's true geometry (an upper bound for ablations, never
    /// a method)? The simulator then fills [`Observation::other_q`].
    fn oracle(&self) -> bool {
        false
    }
    /// The controller's state now.
    fn telemetry(&self) -> Telemetry {
        Telemetry {
            sensed_distance_m: f64::INFINITY,
            speed_scale: 1.0,
            ..Telemetry::default()
        }
    }
}
