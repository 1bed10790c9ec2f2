//! The closed loop: arm_1 moves by its behaviour, arm_2's sensors are read at their rate,
//! the controller answers a setpoint, arm_2 moves toward it at the speed limit, and the
//! ground truth is checked exactly between every two steps (swept check of both arms).
//!
//! Outcome (SPEC.md): **success** when arm_2 reaches every target in order (end effector
//! within 10 mm) with no contact; **collision** at any contact of arm_2 with arm_1, the
//! table or itself; **timeout** when a target is not reached within its time limit.
//! **T** = compute time of plans and replans (wall clock) + simulated execution time.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};
use sera_sensors::{Reading, SensorArray, SensorSite, UltrasonicModel};
use serde::{Deserialize, Serialize};

use crate::controller::{Controller, ControllerStats, Observation, Telemetry};
use crate::scenario::{reach, Behaviour, Scenario};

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
    /// Echo readings this row (count).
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
    /// Controller counters.
    pub stats: ControllerStats,
    /// The log (every `log_every` steps).
    pub trace: Vec<TraceRow>,
    /// What touched what, for collisions.
    pub contact: Option<String>,
    /// Every path the controller took up, with the time it did (roadmap nodes; the first
    /// is the initial plan).
    pub paths: Vec<(f64, Vec<u32>)>,
}

/// Runs one episode.
pub fn run_episode(
    scene: &Scene,
    scenario: &Scenario,
    sites: &[SensorSite],
    model: &UltrasonicModel,
    controller: &mut dyn Controller,
    log_every: usize,
) -> EpisodeResult {
    let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed ^ 0xa11);
    let mut sensors = SensorArray::new(sites.to_vec(), model.clone(), scenario.seed);
    let arm2 = &scene.arms[1];
    let solo2 = scene.only_arm(1).ok();
    let mut ctx = QueryContext::new(scene);
    let mut q1 = scenario.q1_start.clone();
    let mut q2 = scenario.q2_start.clone();
    let dt = scenario.dt;
    let v = 1.0; // SPEC.md execution speed (rad/s)
    let mut t = 0.0;
    let mut target = 0usize;
    let mut target_t0 = 0.0;
    let mut arm1_goal_i = 0usize;
    let mut arm1_goal = match scenario.behaviour {
        Behaviour::Still | Behaviour::Adversarial => q1.clone(),
        Behaviour::Scripted => scenario
            .arm1_targets
            .first()
            .cloned()
            .unwrap_or_else(|| q1.clone()),
        Behaviour::Random => scenario
            .arm1_random
            .first()
            .cloned()
            .unwrap_or_else(|| q1.clone()),
    };
    let mut readings: Vec<Reading> = Vec::new();
    let mut lit: Vec<usize> = Vec::new();
    let mut trace = Vec::new();
    let mut min_clear = f64::INFINITY;
    let mut step = 0usize;
    let settings = SweptSettings {
        tolerance_m: 1e-5,
        ..SweptSettings::default()
    };
    let mut paths: Vec<(f64, Vec<u32>)> = Vec::new();
    let (outcome, contact) = loop {
        // arm_1: toward its goal at the speed limit; behaviours pick the next goal.
        let moved = move_toward(&mut q1, &arm1_goal, v * dt);
        if !moved {
            match scenario.behaviour {
                Behaviour::Scripted => {
                    if arm1_goal_i + 1 < scenario.arm1_targets.len() && target > arm1_goal_i {
                        arm1_goal_i += 1;
                        arm1_goal = scenario.arm1_targets[arm1_goal_i].clone();
                    }
                }
                Behaviour::Random => {
                    // Its own targets one after another, on its own schedule; then it stays.
                    if arm1_goal_i + 1 < scenario.arm1_random.len() {
                        arm1_goal_i += 1;
                        arm1_goal = scenario.arm1_random[arm1_goal_i].clone();
                    }
                }
                Behaviour::Adversarial | Behaviour::Still => {}
            }
        }
        let reaim = (scenario.adversary_reaim_s / dt).round().max(1.0) as usize;
        if scenario.behaviour == Behaviour::Adversarial && (step % reaim == 0 || !moved) {
            // Aim at arm_2's end effector: on arrival, and every `adversary_reaim_s`.
            ctx.set_configuration(&[&q1, &q2]);
            let ee = ctx.link_poses(1)[arm2.end_link.0].translation.vector;
            if let Some(q) = reach(scene, 0, &nalgebra::Point3::from(ee), &q1, rng.random()) {
                arm1_goal = q;
            }
        }
        // Sensors at their rate, on the true world.
        ctx.set_configuration(&[&q1, &q2]);
        readings.clear();
        sensors.poll(t, &ctx, &mut readings);
        for r in readings.iter().filter(|r| r.range_m.is_some()) {
            if !lit.contains(&r.sensor) {
                lit.push(r.sensor);
            }
        }
        let (goal_xyz, goal_q) = &scenario.arm2_targets[target];
        let obs = Observation {
            t,
            q: &q2,
            target: goal_q,
            target_index: target,
            readings: &readings,
            other_q: controller.oracle().then_some(q1.as_slice()),
        };
        let setpoint = controller.step(&obs);
        let path = controller.path();
        if paths.last().is_none_or(|(_, p)| *p != path) {
            paths.push((t, path));
        }
        let prev = (q1.clone(), q2.clone());
        move_toward(&mut q2, &setpoint, v * dt);
        for (k, x) in q2.iter_mut().enumerate() {
            let (lo, hi) = (
                arm2.robot.joints[arm2.robot.dof_joints[k].0].limits.lower,
                arm2.robot.joints[arm2.robot.dof_joints[k].0].limits.upper,
            );
            *x = x.clamp(lo, hi);
        }
        t += dt;
        step += 1;
        // Ground truth between the two states: arm–arm, and arm_2 against table/itself.
        let mut contact = None;
        if let sera_scene::SweptOutcome::Collision { a, b, .. } = ctx.swept_check(
            &[&prev.0, &prev.1],
            &[&q1, &q2],
            PairMask::ARM_ARM,
            &settings,
        ) {
            contact = Some(format!("{a} — {b}"));
        } else if let Some(s) = &solo2 {
            let mut c2 = QueryContext::new(s);
            if let sera_scene::SweptOutcome::Collision { a, b, .. } =
                c2.swept_check(&[&prev.1], &[&q2], PairMask::ALL, &settings)
            {
                contact = Some(format!("{a} — {b}"));
            }
        }
        if step % log_every.max(1) == 0 || contact.is_some() {
            let c = ctx
                .clearance_with(&[&q1, &q2], PairMask::ARM_ARM)
                .distance_m;
            min_clear = min_clear.min(c);
            trace.push(TraceRow {
                t,
                q1: q1.clone(),
                q2: q2.clone(),
                clearance_m: c,
                echoes: readings.iter().filter(|r| r.range_m.is_some()).count(),
                lit: std::mem::take(&mut lit),
                obstacles: controller.obstacles().len(),
                replans: controller.stats().replans,
                target,
                telemetry: controller.telemetry(),
            });
        }
        if contact.is_some() {
            min_clear = min_clear.min(0.0);
            break (Outcome::Collision, contact);
        }
        // Target reached?
        ctx.set_configuration(&[&q1, &q2]);
        let ee = ctx.link_poses(1)[arm2.end_link.0].translation.vector;
        if (ee - nalgebra::Vector3::from(*goal_xyz)).norm() <= 0.010 {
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
        min_clearance_m: min_clear,
        stats,
        trace,
        contact,
        paths,
    }
}

/// Moves `q` toward `goal` by at most `step` per joint along the straight line; returns
/// `false` when already there.
pub fn move_toward(q: &mut [f64], goal: &[f64], step: f64) -> bool {
    let d = q
        .iter()
        .zip(goal)
        .map(|(a, b)| (b - a).abs())
        .fold(0.0, f64::max);
    if d <= 1e-12 {
        return false;
    }
    let s = (step / d).min(1.0);
    for (a, b) in q.iter_mut().zip(goal) {
        *a += s * (b - *a);
    }
    true
}
