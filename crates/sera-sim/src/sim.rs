//! The closed loop: arm_1 moves by its behaviour, arm_2's sensors are read at their rate,
//! the controller answers a setpoint, arm_2 moves toward it at the speed limit, and the
//! ground truth is checked exactly between every two steps (swept check of both arms).
//!
//! Outcome (SPEC.md): **success** when arm_2 reaches every target in order (end effector
//! within 10 mm) with no contact; **collision** at any contact of arm_2 with arm_1, the
//! table or itself; **timeout** when a target is not reached within its time limit.
//! **T** = compute time of plans and replans (wall clock) + simulated execution time.

use sera_scene::{PairMask, QueryContext, Scene, SweptSettings, ADAPTIVE, OTHER};
use sera_sensors::{Reading, Sensor, SensorArray, SensorSite};
use serde::{Deserialize, Serialize};

pub use crate::arm1::move_toward;
use crate::arm1::{Arm1Motion, JOINT_SPEED};
use crate::control::{ControlState, Controller, ControllerStats, Observation, Telemetry};
use crate::scenario::Scenario;
use crate::track::{JointState, JointStateChannel};

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Every target reached without contact.
    Success,
    /// Contact of arm_2 with arm_1, the table or itself.
    Collision,
    /// A target not reached in time.
    Timeout,
}

/// One logged instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceRow {
    /// Time (s).
    pub t: f64,
    /// arm_1 joints.
    pub q1: Vec<f64>,
    /// arm_2 joints.
    pub q2: Vec<f64>,
    /// True arm–arm clearance (m).
    pub clearance_m: f64,
    /// Echoes in the newest frame of readings at this row (count; a frame of the sensors'
    /// rate, which a logged row seldom falls on).
    pub echoes: usize,
    /// Sensors (indices into the sites) that echoed since the previous row.
    #[serde(default)]
    pub lit: Vec<usize>,
    /// Remembered obstacle points.
    pub obstacles: usize,
    /// Replans so far.
    pub replans: usize,
    /// Target index.
    pub target: usize,
    /// What the controller reported of its state.
    pub telemetry: Telemetry,
}

/// Who was at fault in a collision (SPEC.md "Collisions: who was at fault").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fault {
    /// arm_2 moved (its fastest joint above 1% of the speed limit) in the 50 ms before.
    Arm2Moving,
    /// arm_1 drove into an arm_2 that had stopped.
    Arm1IntoStoppedArm2,
}

/// What the ground-truth monitor found at a contact.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    /// When (s): the step's start plus the swept check's parameter of the contact state.
    pub t_s: f64,
    /// The two bodies that touched.
    pub a: sera_scene::LinkRef,
    /// The other one.
    pub b: sera_scene::LinkRef,
    /// Who was at fault.
    pub fault: Fault,
    /// arm_2's fastest joint rate in the 50 ms before (rad/s).
    pub arm2_joint_speed_rad_s: f64,
    /// Whether any of arm_2's sensors echoed the link of arm_1 that touched in the 0.5 s
    /// before (`None` when arm_1 was not involved: arm_2 against the table or itself).
    pub heard_before: Option<bool>,
}

impl std::fmt::Display for Contact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} — {}", self.a, self.b)
    }
}

/// The share of the speed limit above which arm_2 counts as moving (SPEC.md).
pub const MOVING_SHARE: f64 = 0.01;
/// How far back a contact looks at arm_2's speed (s).
pub const FAULT_WINDOW_S: f64 = 0.05;
/// How far back a contact looks for an echo of the link that touched (s).
pub const HEARD_WINDOW_S: f64 = 0.5;

/// An episode's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Controller name.
    pub controller: String,
    /// Outcome.
    pub outcome: Outcome,
    /// Targets reached.
    pub targets_reached: usize,
    /// Simulated execution time (s).
    pub execution_s: f64,
    /// Compute time of plans and replans (s).
    pub compute_s: f64,
    /// T = compute + execution (s).
    pub total_s: f64,
    /// Smallest true arm–arm clearance seen (m, at logged rows).
    pub min_clearance_m: f64,
    /// When it was seen (s).
    pub min_clearance_t_s: f64,
    /// Controller counters.
    pub stats: ControllerStats,
    /// The log (every `log_every` steps).
    pub trace: Vec<TraceRow>,
    /// What touched what, when and whose fault, for collisions.
    pub contact: Option<Contact>,
    /// Every path the controller took up, with the time it did (roadmap nodes; the first
    /// is the initial plan).
    pub paths: Vec<(f64, Vec<u32>)>,
    /// How long the controller's control cycles took (wall clock).
    pub cycles: CycleTimes,
    /// The controller's state machine: every transition, with its time (the first entry is
    /// the state of the first step; empty for controllers without one).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub states: Vec<(f64, ControlState)>,
}

/// Durations of a controller's control cycles ([`Controller::step`]: perception, path
/// checks and repairs, the governor): what must fit in the control period of a real loop.
/// Measured, never part of T's simulated execution.
///
/// Two clocks: the wall clock (what a loop waits for, and on a shared machine also every
/// moment another process held the core) and the cycle's own thread's CPU time (the work the
/// cycle does, which is what a core given to the controller, as on a robot, would see; work
/// handed to other threads, such as the estimate of arm_1, is not in it).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CycleTimes {
    /// Control cycles.
    pub cycles: usize,
    /// Median (µs).
    pub p50_us: f64,
    /// 99th percentile (µs).
    pub p99_us: f64,
    /// Slowest (µs).
    pub max_us: f64,
    /// Cycles that took longer than 1 ms.
    pub over_1ms: usize,
    /// The thread's CPU time of the 99th-percentile cycle (µs; `None` where the platform has
    /// no thread clock, and in files written before it was measured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu_p99_us: Option<f64>,
    /// The largest CPU time of any cycle (µs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu_max_us: Option<f64>,
    /// Cycles whose CPU time was over 1 ms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu_over_1ms: Option<usize>,
}

/// The calling thread's CPU time so far (ns), or `None` where the platform has no thread
/// clock (`CLOCK_THREAD_CPUTIME_ID` on Unix): a cycle timed by it does not count the moments
/// the scheduler gave its core to another process.
pub fn thread_cpu_ns() -> Option<u64> {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec; the call writes only into it.
        let r = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        if r != 0 {
            return None;
        }
        let s = u64::try_from(ts.tv_sec).ok()?;
        let ns = u64::try_from(ts.tv_nsec).ok()?;
        Some(s.saturating_mul(1_000_000_000).saturating_add(ns))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

impl CycleTimes {
    /// The figures of `ns` (one duration per cycle, in ns; reordered).
    ///
    /// ```
    /// let mut ns = vec![300_000, 100_000, 200_000, 1_500_000];
    /// let c = sera_sim::CycleTimes::of(&mut ns);
    /// assert_eq!((c.cycles, c.over_1ms), (4, 1));
    /// assert_eq!((c.p50_us, c.max_us), (200.0, 1500.0));
    /// ```
    pub fn of(ns: &mut [u64]) -> Self {
        if ns.is_empty() {
            return Self::default();
        }
        ns.sort_unstable();
        let at = |q: f64| ns[((ns.len() - 1) as f64 * q).floor() as usize] as f64 / 1e3;
        Self {
            cycles: ns.len(),
            p50_us: at(0.5),
            p99_us: at(0.99),
            max_us: ns[ns.len() - 1] as f64 / 1e3,
            over_1ms: ns.iter().filter(|&&d| d > 1_000_000).count(),
            ..Self::default()
        }
    }

    /// These figures with the CPU times of the same cycles, `cpu_ns` (ns; reordered; left
    /// as they are when empty).
    ///
    /// ```
    /// let mut wall = vec![300_000, 1_500_000];
    /// let mut cpu = vec![290_000, 400_000];
    /// let c = sera_sim::CycleTimes::of(&mut wall).with_cpu(&mut cpu);
    /// assert_eq!((c.over_1ms, c.cpu_over_1ms), (1, Some(0)));
    /// assert_eq!(c.cpu_max_us, Some(400.0));
    /// ```
    pub fn with_cpu(mut self, cpu_ns: &mut [u64]) -> Self {
        if cpu_ns.is_empty() {
            return self;
        }
        let c = Self::of(cpu_ns);
        self.cpu_p99_us = Some(c.p99_us);
        self.cpu_max_us = Some(c.max_us);
        self.cpu_over_1ms = Some(c.over_1ms);
        self
    }
}

/// Runs one episode.
pub fn run_episode(
    scene: &Scene,
    scenario: &Scenario,
    sites: &[SensorSite],
    model: &Sensor,
    controller: &mut dyn Controller,
    log_every: usize,
) -> EpisodeResult {
    let mut sensors = SensorArray::new(sites.to_vec(), model.clone(), scenario.seed);
    if scenario.sensor_faults.len() == sites.len() {
        sensors.faults = scenario.sensor_faults.clone();
    }
    let arm2 = &scene.arms[ADAPTIVE];
    let solo2 = scene.only_arm(ADAPTIVE).ok();
    let mut ctx = QueryContext::new(scene);
    let mut arm1 = Arm1Motion::new(scene, scenario);
    let mut q1 = scenario.q1_start.clone();
    let mut q2 = scenario.q2_start.clone();
    let dt = scenario.dt;
    let v = JOINT_SPEED;
    let mut t = 0.0;
    let mut target = 0usize;
    let mut target_t0 = 0.0;
    let mut readings: Vec<Reading> = Vec::new();
    let mut lit: Vec<usize> = Vec::new();
    // Echoes of the newest frame of readings (a logged row seldom falls on a frame).
    let mut frame_echoes = 0usize;
    let mut trace = Vec::new();
    let mut min_clear = (f64::INFINITY, 0.0);
    let mut step = 0usize;
    let settings = SweptSettings {
        tolerance_m: 1e-5,
        ..SweptSettings::default()
    };
    let mut paths: Vec<(f64, Vec<u32>)> = Vec::new();
    let mut cycle_ns: Vec<u64> = Vec::new();
    let mut cycle_cpu_ns: Vec<u64> = Vec::new();
    // Ground truth for fault reports: arm_2's fastest joint rate over the last steps, and
    // when a sensor last heard each of arm_1's links.
    let window = (FAULT_WINDOW_S / dt).round().max(1.0) as usize;
    let mut rates: std::collections::VecDeque<f64> = std::collections::VecDeque::new();
    let mut heard_at = vec![f64::NEG_INFINITY; scene.arms[OTHER].robot.links.len()];
    let mut channel = JointStateChannel::new(controller.perception());
    let mut joint_states: Vec<JointState> = Vec::new();
    let mut states: Vec<(f64, ControlState)> = Vec::new();
    let (outcome, contact) = loop {
        // arm_1: toward its goal at the speed limit; behaviours pick the next goal.
        let q1_before = q1.clone();
        arm1.step(&mut q1, step, target, Some((&mut ctx, &q2)));
        // Sensors at their rate, on the true world.
        ctx.set_configuration(&[&q1, &q2]);
        readings.clear();
        sensors.poll(t, &ctx, &mut readings);
        if !readings.is_empty() {
            frame_echoes = readings.iter().filter(|r| r.range_m.is_some()).count();
        }
        for r in &readings {
            if r.range_m.is_some() && !lit.contains(&r.sensor) {
                lit.push(r.sensor);
            }
            if let Some(sera_scene::Owner::Arm { arm: OTHER, link }) =
                sensors.heard_body(r.sensor).map(|b| scene.bodies[b].owner)
            {
                heard_at[link.0] = t;
            }
        }
        let (goal_xyz, goal_q) = &scenario.arm2_targets[target];
        joint_states.clear();
        channel.step(t, &q1, &mut joint_states);
        let obs = Observation {
            t,
            q: &q2,
            target: goal_q,
            target_index: target,
            readings: &readings,
            joint_states: &joint_states,
        };
        let t0 = std::time::Instant::now();
        let c0 = thread_cpu_ns();
        let setpoint = controller.step(&obs);
        // What the cycle waited for work beside it is that work's time, not the cycle's
        // (a thread blocked waiting uses no CPU time).
        let spent = u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
        cycle_ns.push(spent.saturating_sub(controller.waited_ns()));
        if let (Some(a), Some(b)) = (c0, thread_cpu_ns()) {
            cycle_cpu_ns.push(b.saturating_sub(a));
        }
        if let Some(st) = controller.telemetry().state {
            if states.last().is_none_or(|(_, s)| *s != st) {
                states.push((t, st));
            }
        }
        let path = controller.path();
        if paths.last().is_none_or(|(_, p)| *p != path) {
            paths.push((t, path));
        }
        // The step's start: both arms where they were before either moved, so the swept
        // check below covers arm_1's motion of this step as well as arm_2's.
        let prev = (q1_before, q2.clone());
        move_toward(&mut q2, &setpoint, v * dt);
        for (k, x) in q2.iter_mut().enumerate() {
            let (lo, hi) = (
                arm2.robot.joints[arm2.robot.dof_joints[k].0].limits.lower,
                arm2.robot.joints[arm2.robot.dof_joints[k].0].limits.upper,
            );
            *x = x.clamp(lo, hi);
        }
        let rate = prev
            .1
            .iter()
            .zip(&q2)
            .map(|(a, b)| (b - a).abs() / dt)
            .fold(0.0, f64::max);
        rates.push_back(rate);
        if rates.len() > window {
            rates.pop_front();
        }
        let t_step = t;
        t += dt;
        step += 1;
        // Ground truth between the two states: arm–arm, and arm_2 against table/itself.
        let mut hit = None;
        if let sera_scene::SweptOutcome::Collision { a, b, t: s, .. } = ctx.swept_check(
            &[&prev.0, &prev.1],
            &[&q1, &q2],
            PairMask::ARM_ARM,
            &settings,
        ) {
            hit = Some((a, b, s));
        } else if let Some(so) = &solo2 {
            let mut c2 = QueryContext::new(so);
            if let sera_scene::SweptOutcome::Collision { a, b, t: s, .. } =
                c2.swept_check(&[&prev.1], &[&q2], PairMask::ALL, &settings)
            {
                hit = Some((a, b, s));
            }
        }
        let contact = hit.map(|(a, b, s)| {
            let t_s = t_step + s * dt;
            let speed = rates.iter().copied().fold(0.0, f64::max);
            let arm1_name = &scene.arms[OTHER].name;
            let heard_before = [&a, &b]
                .into_iter()
                .find(|r| r.arm.as_deref() == Some(arm1_name.as_str()))
                .map(|r| {
                    scene.arms[OTHER]
                        .robot
                        .link_id(&r.name)
                        .is_ok_and(|l| heard_at[l.0] >= t_s - HEARD_WINDOW_S)
                });
            Contact {
                t_s,
                a,
                b,
                fault: if speed > MOVING_SHARE * v {
                    Fault::Arm2Moving
                } else {
                    Fault::Arm1IntoStoppedArm2
                },
                arm2_joint_speed_rad_s: speed,
                heard_before,
            }
        });
        if step % log_every.max(1) == 0 || contact.is_some() {
            let c = ctx.distance_with(&[&q1, &q2], PairMask::ARM_ARM);
            if c < min_clear.0 {
                min_clear = (c, t);
            }
            trace.push(TraceRow {
                t,
                q1: q1.clone(),
                q2: q2.clone(),
                clearance_m: c,
                echoes: frame_echoes,
                lit: std::mem::take(&mut lit),
                obstacles: controller.obstacles().len(),
                replans: controller.stats().replans,
                target,
                telemetry: controller.telemetry(),
            });
        }
        if let Some(c) = contact {
            min_clear = (0.0, c.t_s);
            break (Outcome::Collision, Some(c));
        }
        // Target reached?
        ctx.set_configuration(&[&q1, &q2]);
        let ee = ctx.link_poses(ADAPTIVE)[arm2.end_link.0].translation.vector;
        if (ee - nalgebra::Vector3::from(*goal_xyz)).norm() <= REACHED_M {
            target += 1;
            target_t0 = t;
            if target == scenario.arm2_targets.len() {
                break (Outcome::Success, None);
            }
        } else if t - target_t0 > scenario.time_limit_per_target_s {
            break (Outcome::Timeout, None);
        }
    };
    let stats = controller.stats();
    let compute = stats.plan_ns as f64 / 1e9;
    EpisodeResult {
        controller: controller.name(),
        outcome,
        targets_reached: target,
        execution_s: t,
        compute_s: compute,
        total_s: t + compute,
        min_clearance_m: min_clear.0,
        min_clearance_t_s: min_clear.1,
        stats,
        trace,
        contact,
        paths,
        cycles: CycleTimes::of(&mut cycle_ns).with_cpu(&mut cycle_cpu_ns),
        states,
    }
}

/// A target counts as reached when arm_2's end effector is this near its position (m).
pub const REACHED_M: f64 = 0.010;
