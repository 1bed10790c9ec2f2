//! How arm_1 moves: its behaviour stepped one simulator step at a time.
//!
//! The simulator and the omniscient planner of `sera-bench` drive arm_1 with the same
//! [`Arm1Motion`], so the motion a certificate was planned against is, step for step and
//! bit for bit, the motion the simulator plays. In the scripted, random and still
//! behaviours arm_1 is oblivious of arm_2: its next state depends only on time and on how
//! many of its targets arm_2 has reached (scripted parks advance with arm_2's sequence),
//! so a clone stepped ahead with a fixed target index predicts a whole leg. The
//! adversarial arm_1 reads arm_2's geometry and cannot be predicted.

use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_scene::{QueryContext, Scene, ADAPTIVE, OTHER};

use crate::scenario::{reach, Aim, Behaviour, Scenario};

/// SPEC.md's execution speed: the fastest joint moves at 1 rad/s.
pub const JOINT_SPEED: f64 = 1.0;

/// arm_1's behaviour state: its current goal and, for the adversary, its RNG.
#[derive(Debug, Clone)]
pub struct Arm1Motion {
    behaviour: Behaviour,
    /// The behaviour's own targets (scripted parks or random targets; empty otherwise).
    targets: Vec<Vec<f64>>,
    goal: Vec<f64>,
    goal_i: usize,
    /// Joint step per simulator step (rad).
    step_rad: f64,
    reaim_steps: usize,
    delay_s: f64,
    aim: Aim,
    /// Link of arm_2 the adversary aims at ([`Aim::Link`]).
    aim_link: Option<usize>,
    /// arm_2's end effector one step ago (the adversary's velocity estimate).
    last_ee: Option<Vector3<f64>>,
    dt: f64,
    rng: ChaCha8Rng,
}

impl Arm1Motion {
    /// arm_1 of `scenario`, at its start.
    pub fn new(scene: &Scene, scenario: &Scenario) -> Self {
        let targets = match scenario.behaviour {
            Behaviour::Scripted => scenario.arm1_targets.clone(),
            Behaviour::Random => scenario.arm1_random.clone(),
            Behaviour::Adversarial | Behaviour::Still => Vec::new(),
        };
        let goal = targets
            .first()
            .cloned()
            .unwrap_or_else(|| scenario.q1_start.clone());
        let adversarial = scenario.behaviour == Behaviour::Adversarial;
        let adv = &scenario.adversary;
        let aim_link = match &adv.aim {
            Aim::Link { link } => scene
                .arms
                .get(1)
                .and_then(|a| a.robot.link_id(link).ok())
                .map(|l| l.0),
            _ => None,
        };
        let speed = if adversarial {
            JOINT_SPEED * adv.speed_factor
        } else {
            JOINT_SPEED
        };
        Self {
            behaviour: scenario.behaviour,
            targets,
            goal,
            goal_i: 0,
            step_rad: speed * scenario.dt,
            reaim_steps: (adv.reaim_s / scenario.dt).round().max(1.0) as usize,
            delay_s: if adversarial { adv.start_delay_s } else { 0.0 },
            aim: adv.aim.clone(),
            aim_link,
            last_ee: None,
            dt: scenario.dt,
            rng: ChaCha8Rng::seed_from_u64(scenario.seed ^ 0xa11),
        }
    }

    /// Where arm_1 is heading.
    pub fn goal(&self) -> &[f64] {
        &self.goal
    }

    /// One simulator step (`step` counts from 0): moves `q1` toward its goal at the speed
    /// limit and lets the behaviour pick the next goal. `target` is the index of the arm_2
    /// target under way; `world` (a context of the scene and arm_2's joints) is read only by
    /// the adversary.
    pub fn step(
        &mut self,
        q1: &mut [f64],
        step: usize,
        target: usize,
        world: Option<(&mut QueryContext, &[f64])>,
    ) {
        let t = step as f64 * self.dt;
        if t + 1e-12 < self.delay_s {
            return; // the adversary's start delay: arm_1 holds its start
        }
        let moved = move_toward(q1, &self.goal, self.step_rad);
        if !moved {
            match self.behaviour {
                Behaviour::Scripted => {
                    // The next park once arm_2 has reached the target this park blocked.
                    if self.goal_i + 1 < self.targets.len() && target > self.goal_i {
                        self.goal_i += 1;
                        self.goal = self.targets[self.goal_i].clone();
                    }
                }
                Behaviour::Random => {
                    // Its own targets one after another, on its own schedule; then it stays.
                    if self.goal_i + 1 < self.targets.len() {
                        self.goal_i += 1;
                        self.goal = self.targets[self.goal_i].clone();
                    }
                }
                Behaviour::Adversarial | Behaviour::Still => {}
            }
        }
        if self.behaviour != Behaviour::Adversarial {
            return;
        }
        let Some((ctx, q2)) = world else {
            return;
        };
        ctx.set_configuration(&[q1, q2]);
        let scene = ctx.scene();
        let arm2 = &scene.arms[ADAPTIVE];
        let ee = ctx.link_poses(ADAPTIVE)[arm2.end_link.0].translation.vector;
        let velocity = self
            .last_ee
            .map_or(Vector3::zeros(), |e| (ee - e) / self.dt);
        self.last_ee = Some(ee);
        if step % self.reaim_steps == 0 || !moved {
            let aim = match &self.aim {
                Aim::EndEffector => ee,
                Aim::Ahead { lead_s } => ee + velocity * *lead_s,
                Aim::Link { .. } => self
                    .aim_link
                    .map_or(ee, |l| ctx.link_poses(ADAPTIVE)[l].translation.vector),
            };
            let p = Point3::new(aim.x, aim.y, aim.z.max(0.03));
            if let Some(q) = reach(scene, OTHER, &p, q1, self.rng.random()) {
                self.goal = q;
            }
        }
    }

    /// Whether arm_1 stands at `q1` for good while arm_2's target index stays `target`:
    /// at its goal with no further goal to take. Always `false` for the adversary.
    pub fn settled(&self, q1: &[f64], target: usize) -> bool {
        let more = match self.behaviour {
            Behaviour::Scripted => self.goal_i + 1 < self.targets.len() && target > self.goal_i,
            Behaviour::Random => self.goal_i + 1 < self.targets.len(),
            Behaviour::Still => false,
            Behaviour::Adversarial => return false,
        };
        // The same "arrived" as `move_toward`'s, which leaves q1 within rounding of its goal.
        !more
            && q1
                .iter()
                .zip(&self.goal)
                .all(|(a, b)| (b - a).abs() <= 1e-12)
    }
}

/// Moves `q` toward `goal` by at most `step` per joint along the straight line (how both
/// arms move in the simulator); returns `false` when already there.
pub fn move_toward(q: &mut [f64], goal: &[f64], step: f64) -> bool {
    let d = sera_graph::roadmap::max_joint_change(q, goal);
    if d <= 1e-12 {
        return false;
    }
    let s = (step / d).min(1.0);
    for (a, b) in q.iter_mut().zip(goal) {
        *a += s * (b - *a);
    }
    true
}
