//! Episodes: where the arms start, where they go, how arm_1 behaves (SPEC.md).

use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_robot::{IkSettings, IkSolver, IkTarget};
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};
use serde::{Deserialize, Serialize};

/// Mode A: one target per arm; mode B: a sequence of three.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// One target.
    A,
    /// Three targets in sequence.
    B,
}

/// How arm_1 moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Behaviour {
    /// Its own given targets.
    Scripted,
    /// Random targets in the overlap, one after another.
    Random,
    /// Keeps choosing targets at arm_2's current end effector.
    Adversarial,
    /// Does not move.
    Still,
}

/// One episode's definition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// Seed (noise, behaviours).
    pub seed: u64,
    /// Mode.
    pub mode: Mode,
    /// arm_1 behaviour.
    pub behaviour: Behaviour,
    /// Start configurations.
    pub q1_start: Vec<f64>,
    /// Start of arm_2.
    pub q2_start: Vec<f64>,
    /// arm_1's joint targets of the scripted behaviour (parks across arm_2's legs).
    pub arm1_targets: Vec<Vec<f64>>,
    /// arm_1's joint targets of the random behaviour: as many as arm_2 has, random
    /// touch-frame points, the `i`-th leaving [`PARK_CLEARANCE_M`] at arm_2's `i`-th target.
    pub arm1_random: Vec<Vec<f64>>,
    /// arm_2's targets: end-effector positions (world) and the joint goals IK found.
    pub arm2_targets: Vec<([f64; 3], Vec<f64>)>,
    /// Simulator step (s), default 0.005.
    pub dt: f64,
    /// Time limit per arm_2 target (s), default 20.
    pub time_limit_per_target_s: f64,
    /// The adversarial arm_1 re-aims at arm_2's end effector when it arrives and at least
    /// this often (s).
    pub adversary_reaim_s: f64,
}

/// A point of the touch frame (SPEC.md): 0.40 × 0.60 m between the bases, 0.05–0.30 m up.
pub fn touch_point(scene: &Scene, rng: &mut impl Rng) -> Point3<f64> {
    let a = scene.arms[0].world_from_base.translation.vector;
    let b = scene.arms[1].world_from_base.translation.vector;
    let c = (a + b) * 0.5;
    Point3::new(
        c.x + rng.random_range(-0.20..=0.20),
        c.y + rng.random_range(-0.30..=0.30),
        rng.random_range(0.05..=0.30),
    )
}

/// IK for `arm` to a world point, from `start`, free of the table and itself.
pub fn reach(
    scene: &Scene,
    arm: usize,
    p: &Point3<f64>,
    start: &[f64],
    seed: u64,
) -> Option<Vec<f64>> {
    let a = &scene.arms[arm];
    let local = a.world_from_base.inverse_transform_point(p);
    let settings = IkSettings {
        seed,
        max_attempts: 12,
        ..IkSettings::default()
    };
    let q = IkSolver::new(&a.robot, a.end_link)
        .solve(
            &IkTarget::position(local.x, local.y, local.z),
            start,
            &settings,
        )
        .ok()?
        .q;
    let solo = scene.only_arm(arm).ok()?;
    let mut ctx = QueryContext::new(&solo);
    (!ctx.in_collision_with(&[&q], PairMask::ALL)).then_some(q)
}

/// Smallest arm–arm clearance along arm_2's straight joint-space motion `a → b` with
/// arm_1 standing at `q1` (`samples` + 1 evenly spaced states).
fn line_clearance(
    ctx: &mut QueryContext,
    q1: &[f64],
    a: &[f64],
    b: &[f64],
    samples: usize,
    arm: usize,
) -> f64 {
    let mut q = a.to_vec();
    (0..=samples)
        .map(|k| {
            let s = k as f64 / samples as f64;
            for (x, (u, v)) in q.iter_mut().zip(a.iter().zip(b)) {
                *x = u + s * (v - u);
            }
            let qs: [&[f64]; 2] = if arm == 1 { [q1, &q] } else { [&q, q1] };
            ctx.clearance_with(&qs, PairMask::ARM_ARM).distance_m
        })
        .fold(f64::INFINITY, f64::min)
}

/// Where along arm_2's straight motion `a → b` (fraction 0–1) it first touches arm_1
/// standing at `q1`, if it does.
fn first_contact(
    ctx: &mut QueryContext,
    q1: &[f64],
    a: &[f64],
    b: &[f64],
    samples: usize,
) -> Option<f64> {
    let mut q = a.to_vec();
    (0..=samples).map(|k| k as f64 / samples as f64).find(|&s| {
        for (x, (u, v)) in q.iter_mut().zip(a.iter().zip(b)) {
            *x = u + s * (v - u);
        }
        ctx.in_collision_with(&[q1, &q], PairMask::ARM_ARM)
    })
}

/// The largest joint difference (rad): the duration of a straight motion at 1 rad/s.
fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Clearance a scripted park must leave at arm_2's start and goal of the leg (m).
pub const PARK_CLEARANCE_M: f64 = 0.10;

/// A seeded episode: both arms start turned away (joint1 = ∓1.2 rad), arm_2's targets are
/// reachable touch-frame points, each reached from the previous one by a straight
/// joint-space motion free of the table and of arm_2 itself; arm_1's scripted targets park its end effector *across
/// arm_2's way* — where arm_2's end effector passes on its straight joint-space motion from
/// its previous target (a random point between 30% and 70% of the way, ±3 cm) — so that
/// the arms meet unless arm_2 goes around. A park is accepted only when the leg stays
/// solvable and the conflict real: it leaves [`PARK_CLEARANCE_M`] at both ends of arm_2's
/// leg, arm_1's own straight motion to it keeps 5 cm from arm_2 standing at the leg's
/// start, arm_2's straight motion of the leg touches the parked arm_1, and arm_1 (leaving
/// when the leg starts, at 1 rad/s) is parked 0.1 s before arm_2 would get there.
pub fn generate(scene: &Scene, seed: u64, mode: Mode, behaviour: Behaviour) -> Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = match mode {
        Mode::A => 1,
        Mode::B => 3,
    };
    let q1_start = vec![-1.2, -0.3, 0.6, 0.0, 0.3, 0.0];
    let q2_start = vec![1.2, -0.3, 0.6, 0.0, 0.3, 0.0];
    let mut arm2_targets = Vec::new();
    let mut arm1_targets = Vec::new();
    let mut prev = q2_start.clone();
    let mut prev1 = q1_start.clone();
    let mut ctx = QueryContext::new(scene);
    let solo2_scene = scene.only_arm(1).ok();
    let mut solo2 = QueryContext::new(solo2_scene.as_ref().unwrap_or(scene));
    let ee = |q: &[f64]| -> Point3<f64> {
        let poses = scene.arms[1].robot.fk(q).unwrap_or_default();
        let local = poses
            .get(scene.arms[1].end_link.0)
            .map(|p| p.translation.vector)
            .unwrap_or_default();
        scene.arms[1].world_from_base * Point3::from(local)
    };
    let mut tries = 0;
    while arm2_targets.len() < n && tries < 400 {
        tries += 1;
        let p = touch_point(scene, &mut rng);
        let Some(q) = reach(scene, 1, &p, &prev, rng.random()) else {
            continue;
        };
        // arm_2's straight leg itself is free of the table and of itself: only arm_1 is
        // in its way.
        if !solo2
            .swept_check(&[&prev], &[&q], PairMask::ALL, &SweptSettings::default())
            .is_free()
        {
            continue;
        }
        let mut park = None;
        for _ in 0..24 {
            let s = rng.random_range(0.3..0.8);
            let mid_q: Vec<f64> = prev.iter().zip(&q).map(|(a, b)| a + s * (b - a)).collect();
            let m = ee(&mid_q);
            let near = Point3::new(
                m.x + rng.random_range(-0.03..0.03),
                m.y + rng.random_range(-0.03..0.03),
                m.z.max(0.06) + rng.random_range(-0.03..0.03),
            );
            let Some(q1) = reach(scene, 0, &near, &prev1, rng.random()) else {
                continue;
            };
            let at_goal = ctx.clearance_with(&[&q1, &q], PairMask::ARM_ARM).distance_m;
            let at_start = ctx
                .clearance_with(&[&q1, &prev], PairMask::ARM_ARM)
                .distance_m;
            if at_goal < PARK_CLEARANCE_M || at_start < PARK_CLEARANCE_M {
                continue;
            }
            if line_clearance(&mut ctx, &prev, &prev1, &q1, 24, 0) < 0.05 {
                continue;
            }
            // arm_2's straight leg must touch the parked arm_1, and arm_1 must be parked
            // (at 1 rad/s) at least 0.1 s before arm_2 would get there.
            let Some(touch) = first_contact(&mut ctx, &q1, &prev, &q, 48) else {
                continue;
            };
            let leg_s = max_abs_diff(&prev, &q);
            if max_abs_diff(&prev1, &q1) + 0.1 > touch * leg_s {
                continue;
            }
            park = Some(q1);
            break;
        }
        let Some(q1) = park else { continue };
        prev1 = q1.clone();
        arm1_targets.push(q1);
        arm2_targets.push(([p.x, p.y, p.z], q.clone()));
        prev = q;
    }
    // The random behaviour's targets, from their own stream (the rest does not depend on
    // them).
    let mut rng1 = ChaCha8Rng::seed_from_u64(seed ^ 0x05ee_da11);
    let mut arm1_random = Vec::new();
    let mut from1 = q1_start.clone();
    let mut tries = 0;
    while arm1_random.len() < arm2_targets.len() && tries < 400 {
        tries += 1;
        let p = touch_point(scene, &mut rng1);
        let Some(q1) = reach(scene, 0, &p, &from1, rng1.random()) else {
            continue;
        };
        let goal2 = &arm2_targets[arm1_random.len()].1;
        if ctx
            .clearance_with(&[&q1, goal2], PairMask::ARM_ARM)
            .distance_m
            < PARK_CLEARANCE_M
        {
            continue;
        }
        from1 = q1.clone();
        arm1_random.push(q1);
    }
    Scenario {
        seed,
        mode,
        behaviour,
        q1_start,
        q2_start,
        arm1_targets,
        arm1_random,
        arm2_targets,
        dt: 0.005,
        time_limit_per_target_s: 20.0,
        adversary_reaim_s: 1.0,
    }
}
