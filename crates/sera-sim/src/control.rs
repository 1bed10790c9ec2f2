//! The controller seam: what a planner for arm_2 sees each control step ([`Observation`]),
//! what it answers (a setpoint, through [`Controller`]), and what it reports of itself
//! ([`ControllerStats`], [`Telemetry`]). The simulator drives any controller through it;
//! SERA's ([`crate::SeraController`]) and the baselines implement it.

use sera_sensors::Reading;
use serde::{Deserialize, Serialize};

use crate::track::{JointState, PerceptionKind};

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
    /// arm_1's joint states that arrived this step, oldest first — only for controllers
    /// whose [`Controller::perception`] knows them (`joint-states`, delayed and paced; the
    /// `oracle` ablation, every step with no delay); empty otherwise.
    pub joint_states: &'a [JointState],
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
    /// With the estimate of arm_1 (feature `estimate`): sets of readings it took in.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub estimate_updates: usize,
    /// ... after which it was lost (drawn again; the echoes stood for arm_1).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub estimate_lost: usize,
    /// ... after which it stood for arm_1 (every link pinned down); after the others the
    /// echoes did (the fallback: `estimate_updates − estimate_used`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub estimate_used: usize,
    /// Holds that did not clear while the estimate stood for arm_1, after which its pad
    /// shrank for a while ([`crate::Spacetime::estimate_yield_s`]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub estimate_yields: usize,
    /// Estimates taken that did not stand for arm_1 but guarded arm_2: settled, too spread,
    /// their mean kept clear of beside the echo points ([`crate::Spacetime::estimate_guard`]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub estimate_guarded: usize,
    /// Each update's wall time (ns), made beside the cycle: in real time it keeps up while
    /// every update takes less than the frames between two it takes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub estimate_ns: Vec<u64>,
    /// The work of its control cycles, in the units that bound them (sera's controller).
    #[serde(default, skip_serializing_if = "CycleWork::is_zero")]
    pub work: CycleWork,
}

/// The work of a controller's control cycles in the units that bound them (sera's
/// controller: clearance queries and swept states, `Probe::work`; all 0 for controllers
/// that do not count it). Unlike the cycles' CPU times, which are the machine's, these are the
/// same on every run of a seed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CycleWork {
    /// The most work one cycle did.
    pub max: usize,
    /// The most before the governor (the searches and checks that
    /// `Spacetime::cycle_cap` bounds).
    pub plan_max: usize,
    /// The most the governor did after them in one cycle (never cut: its steps bound it).
    pub govern_max: usize,
    /// Checks a cycle's cap cut short (undecided).
    pub cuts: usize,
}

impl CycleWork {
    /// Nothing counted.
    pub fn is_zero(&self) -> bool {
        *self == Self::default()
    }
}

fn is_zero(n: &usize) -> bool {
    *n == 0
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
    /// What the controller is doing: its state machine's state (`None` for controllers
    /// without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<ControlState>,
    /// What arm_2 believes arm_1's joints are: its estimate's mean, while that stands for
    /// arm_1 (feature `estimate`; `None` otherwise), for the replay to draw beside the truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm1_estimate: Option<Vec<f64>>,
}

/// The state of a controller that has a state machine (SERA's): what a trace logs at every
/// transition and the replay draws.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControlState {
    /// No plan yet: holding while the search runs.
    #[default]
    Planning,
    /// On its timed plan, going straight or along the roadmap.
    Following,
    /// On a plan that goes round what blocks the straight way.
    Detouring,
    /// Holding where it is, until a time the plan says the way will be free.
    Waiting,
    /// Moving out of the way of something that comes at it.
    Evading,
    /// Retreating to a configuration with room, to break a hold that does not clear.
    BackingOff,
    /// In a protective stop (the governor allows no speed).
    Stopped,
}

impl ControlState {
    /// Every state, in a fixed order (for legends and counts).
    pub const ALL: [ControlState; 7] = [
        ControlState::Planning,
        ControlState::Following,
        ControlState::Detouring,
        ControlState::Waiting,
        ControlState::Evading,
        ControlState::BackingOff,
        ControlState::Stopped,
    ];

    /// Its name in traces.
    pub fn name(self) -> &'static str {
        match self {
            ControlState::Planning => "planning",
            ControlState::Following => "following",
            ControlState::Detouring => "detouring",
            ControlState::Waiting => "waiting",
            ControlState::Evading => "evading",
            ControlState::BackingOff => "backing-off",
            ControlState::Stopped => "stopped",
        }
    }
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
    /// How this controller learns of arm_1: its sensors (the default), arm_1's joint
    /// states, or the oracle. The simulator fills [`Observation::joint_states`] for the
    /// latter two.
    fn perception(&self) -> PerceptionKind {
        PerceptionKind::Sensors
    }
    /// How long the last step waited for work done beside the cycle (ns): sera's estimate of
    /// arm_1, updated on a thread of its own and taken a frame late. In real time that work
    /// runs while the frame's cycles do; the simulator runs faster than real time, so it
    /// times the cycle without the wait (and the controller reports the work's own times).
    fn waited_ns(&self) -> u64 {
        0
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
