//! The MPNet baseline in the closed loop: its expert demonstrations and its controller.
//!
//! **Demonstrations** are made in the same scenes the table runs: a seeded scenario places
//! arm_1 on its way to where it parks across arm_2's leg (or to a random target) and arm_2
//! somewhere along its straight leg; the sensors are read there, through the same
//! [`Perception`], and the obstacle points they yield are what the network gets. The expert
//! knows the truth: RRT-Connect against the true scene (arm_1 included), shortcut and
//! contracted, resampled into steps of `step_rad`.
//!
//! **The controller** plans with [`NeuralPlanner`] from the arm's configuration to the
//! target under the code of the sensed points, checked against what the arm knows (the
//! statics, itself, each remembered point's radius — the same test as Dynamic RRT*); it
//! follows the path through the shared speed-and-separation governor, re-checks the rest of
//! the path whenever the memory changes and replans from where the arm is when it is
//! blocked (or held in a protective stop for 0.5 s).

use std::sync::Arc;
use std::time::Instant;

use super::classical::{contract, resample, rrt_connect, shortcut, RrtSettings, Validity};
use super::net::Mpnet;
use super::plan::{NeuralPlanner, PlanSettings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_graph::roadmap::distance;
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings, ADAPTIVE};
use sera_sensors::{Sensor, SensorArray, SensorSite};
use serde::{Deserialize, Serialize};

use sera_sim::perception::Perception;
use sera_sim::{
    generate, Behaviour, Controller, ControllerStats, Mode, Observation, Separation, SimError,
    Telemetry,
};

use crate::follower::WaypointFollower;

/// How demonstrations are made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DemonstrationSettings {
    /// Step between consecutive states of a demonstration (rad).
    pub step_rad: f64,
    /// Shortcut attempts on the expert's path.
    pub shortcut_tries: usize,
    /// The expert.
    pub expert: RrtSettings,
}

impl Default for DemonstrationSettings {
    fn default() -> Self {
        Self {
            step_rad: 0.3,
            shortcut_tries: 100,
            expert: RrtSettings {
                step_rad: 0.2,
                max_iterations: 3000,
            },
        }
    }
}

/// One demonstration: what arm_2 sensed, and the expert's path from there to its target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Demonstration {
    /// Scenario seed.
    pub seed: u64,
    /// Remembered obstacle points (world).
    pub points: Vec<[f64; 3]>,
    /// arm_1's configuration (the expert's obstacle).
    pub q_other: Vec<f64>,
    /// The path, `step_rad` apart.
    pub path: Vec<Vec<f64>>,
}

/// The true scene with arm_1 held at a configuration: the expert's validity.
struct Truth<'s> {
    ctx: QueryContext<'s>,
    q1: Vec<f64>,
}

impl Validity for Truth<'_> {
    fn state(&mut self, q: &[f64]) -> bool {
        !self.ctx.in_collision_with(&[&self.q1, q], PairMask::ALL)
    }
    fn motion(&mut self, a: &[f64], b: &[f64]) -> bool {
        self.ctx
            .swept_check(
                &[&self.q1, a],
                &[&self.q1, b],
                PairMask::ALL,
                &SweptSettings::default(),
            )
            .is_free()
    }
}

/// What arm_2 knows: the statics, itself and the remembered points with their radii. States
/// away from the arm keep the full radii; the arm's own configuration and motions out of
/// it keep the radii capped at the current distances (so the arm may always move away);
/// the target itself and motions into it keep none, like the other methods' final approach.
struct Known<'p, 's> {
    perception: &'p Perception,
    ctx: QueryContext<'s>,
    /// Capped at the arm's current distances.
    capped: &'p [f64],
    /// Not capped.
    full: &'p [f64],
    start: &'p [f64],
    goal: &'p [f64],
}

impl<'p, 's> Known<'p, 's> {
    /// What the arm knows (`known` is [`Perception::known`]) for a plan or check from the
    /// arm at `start` to `goal`.
    fn new(
        perception: &'p Perception,
        known: &'s Scene,
        start: &'p [f64],
        goal: &'p [f64],
        capped: &'p [f64],
        full: &'p [f64],
    ) -> Self {
        Self {
            perception,
            ctx: QueryContext::new(known),
            capped,
            full,
            start,
            goal,
        }
    }

    fn is(q: &[f64], r: &[f64]) -> bool {
        distance(q, r) < 1e-9
    }
}

impl Validity for Known<'_, '_> {
    fn state(&mut self, q: &[f64]) -> bool {
        let r = if Self::is(q, self.goal) {
            &[]
        } else if Self::is(q, self.start) {
            self.capped
        } else {
            self.full
        };
        self.perception.config_free(&mut self.ctx, q, r)
    }
    fn motion(&mut self, a: &[f64], b: &[f64]) -> bool {
        if Self::is(a, self.goal) || Self::is(b, self.goal) {
            // Into the target: the radii hold up to its last 0.1 rad.
            let (far, goal) = if Self::is(b, self.goal) {
                (a, b)
            } else {
                (b, a)
            };
            let d = distance(far, goal);
            if d > GOAL_FREE_RAD {
                let u = 1.0 - GOAL_FREE_RAD / d;
                let near: Vec<f64> = far.iter().zip(goal).map(|(x, y)| x + u * (y - x)).collect();
                let r = if Self::is(far, self.start) {
                    self.capped
                } else {
                    self.full
                };
                if !self.perception.motion_free(&mut self.ctx, far, &near, r) {
                    return false;
                }
            }
            return self.perception.motion_free(&mut self.ctx, a, b, &[]);
        }
        if Self::is(a, self.start) || Self::is(b, self.start) {
            // Leaving the arm's configuration: capped along the way, full at the far end.
            let far = if Self::is(a, self.start) { b } else { a };
            return self
                .perception
                .motion_free(&mut self.ctx, a, b, self.capped)
                && (Self::is(far, self.start) || self.state(far));
        }
        self.perception.motion_free(&mut self.ctx, a, b, self.full)
    }
}

/// Demonstration `seed` in `scene` seen through `sites`; `None` when the scenario has no
/// target or the expert finds no path.
pub fn demonstration(
    scene: &Scene,
    sites: &[SensorSite],
    model: &Sensor,
    seed: u64,
    s: &DemonstrationSettings,
) -> Option<Demonstration> {
    let behaviour = if seed % 2 == 0 {
        Behaviour::Scripted
    } else {
        Behaviour::Random
    };
    let sc = generate(scene, seed, Mode::A, behaviour);
    let (_, goal) = sc.arm2_targets.first()?.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xde40);
    let lerp = |a: &[f64], b: &[f64], u: f64| -> Vec<f64> {
        a.iter().zip(b).map(|(x, y)| x + u * (y - x)).collect()
    };
    let park = match behaviour {
        Behaviour::Scripted => sc.arm1_targets.first(),
        _ => sc.arm1_random.first(),
    }
    .cloned()
    .unwrap_or_else(|| sc.q1_start.clone());
    let q1 = lerp(&sc.q1_start, &park, rng.random_range(0.3..=1.0));
    let mut ctx = QueryContext::new(scene);
    // arm_2 somewhere on its straight leg, free of the truth.
    let mut truth = Truth {
        ctx: QueryContext::new(scene),
        q1: q1.clone(),
    };
    let start = (0..8)
        .map(|_| lerp(&sc.q2_start, &goal, rng.random_range(0.0..0.6)))
        .find(|q| truth.state(q))?;
    if !truth.state(&goal) {
        return None;
    }
    // What the sensors show from there (two reads, so the approach rates start).
    let mut perception = Perception::new(scene, ADAPTIVE, sites.to_vec(), model.clone()).ok()?;
    let mut array = SensorArray::new(sites.to_vec(), model.clone(), seed);
    ctx.set_configuration(&[&q1, &start]);
    let mut readings = Vec::new();
    let settings = Separation::default();
    for k in 0..2 {
        let t = k as f64 * model.period_s();
        readings.clear();
        array.read_all(t, &ctx, &mut readings);
        let obs = Observation {
            t,
            q: &start,
            target: &goal,
            target_index: 0,
            readings: &readings,
            joint_states: &[],
        };
        perception.sense(&obs, &settings);
    }
    let points = perception.points_xyz();
    let limits = scene.arms[ADAPTIVE].robot.dof_limits();
    let raw = rrt_connect(&start, &goal, &limits, &mut truth, &s.expert, &mut rng)?;
    let short = shortcut(&raw, &mut truth, s.shortcut_tries, &mut rng);
    let path = resample(&contract(&short, &mut truth), s.step_rad);
    Some(Demonstration {
        seed,
        points,
        q_other: q1,
        path,
    })
}

/// The MPNet controller of arm_2.
#[derive(Debug)]
pub struct MpnetController<'a> {
    net: &'a Mpnet,
    plan_settings: PlanSettings,
    perception: Perception,
    settings: Separation,
    known: Arc<Scene>,
    limits: Vec<(f64, f64)>,
    rng: ChaCha8Rng,
    seed: u64,
    target_index: usize,
    retry_at: Option<f64>,
    stats: ControllerStats,
    /// The path being followed.
    follow: WaypointFollower,
}

/// The last stretch into the target that keeps no radii (rad): as SERA's final segment from
/// its last roadmap node, only the governor watches it.
const GOAL_FREE_RAD: f64 = 0.1;

/// RRT-Connect iterations of a replan's fallback (a target's first plan uses the default).
const REPLAN_FALLBACK_ITERATIONS: usize = 300;

/// After a failed replan, the next try waits this long (s).
const RETRY_S: f64 = 0.25;

/// How long a protective stop may last before the controller replans (s), as Dynamic RRT*.
const STUCK_S: f64 = 0.5;

impl<'a> MpnetController<'a> {
    /// An MPNet controller of the scene's adaptive arm (arm_2, [`ADAPTIVE`]) with `net`, seeded by `seed`.
    ///
    /// # Errors
    /// When the scene has no arm_2.
    pub fn new(
        scene: &Scene,
        net: &'a Mpnet,
        sites: Vec<SensorSite>,
        model: Sensor,
        settings: Separation,
        seed: u64,
    ) -> Result<Self, SimError> {
        let arm = scene.arms.get(ADAPTIVE).ok_or(SimError::NoArm {
            arm: ADAPTIVE,
            arms: scene.arms.len(),
        })?;
        let perception = Perception::new(scene, ADAPTIVE, sites, model)?;
        Ok(Self {
            net,
            plan_settings: PlanSettings::default(),
            known: perception.known(),
            limits: arm.robot.dof_limits(),
            perception,
            settings,
            rng: ChaCha8Rng::seed_from_u64(seed),
            seed,
            target_index: usize::MAX,
            retry_at: None,
            stats: ControllerStats::default(),
            follow: WaypointFollower::default(),
        })
    }

    /// Plans from `q` to the goal; `true` when a path was found.
    fn plan_from(&mut self, q: &[f64], capped: &[f64], full: &[f64], first: bool) -> bool {
        let points = self.perception.points_xyz();
        let code = self.net.encode(&self.net.config.grid.encode(&points));
        // A target's first plan may search long; replans (the arm waiting) get a smaller
        // classical fallback, so one control cycle stays short.
        let mut settings = self.plan_settings.clone();
        if !first {
            settings.fallback.max_iterations = REPLAN_FALLBACK_ITERATIONS;
        }
        let planner = NeuralPlanner {
            net: self.net,
            limits: self.limits.clone(),
            settings,
        };
        let known = self.known.clone();
        let mut v = Known::new(&self.perception, &known, q, &self.follow.goal, capped, full);
        let found = planner.plan(&code, q, &self.follow.goal, &mut v, &mut self.rng);
        match found {
            Some((p, _)) => {
                self.follow.path = p;
                self.follow.next = 1;
                true
            }
            None => {
                self.follow.path.clear();
                false
            }
        }
    }

    /// Is the rest of the path (from the arm at `q`) free of what the arm knows now?
    fn path_free(&self, q: &[f64], capped: &[f64], full: &[f64]) -> bool {
        let known = self.known.clone();
        let mut v = Known::new(&self.perception, &known, q, &self.follow.goal, capped, full);
        let mut prev = q.to_vec();
        for w in &self.follow.path[self.follow.next.min(self.follow.path.len())..] {
            if !v.state(w) || !v.motion(&prev, w) {
                return false;
            }
            prev.clone_from(w);
        }
        true
    }
}

impl Controller for MpnetController<'_> {
    fn name(&self) -> String {
        "mpnet".into()
    }

    fn step(&mut self, obs: &Observation) -> Vec<f64> {
        self.perception.sense(obs, &self.settings);
        let known = self.known.clone();
        let mut ctx = QueryContext::new(&known);
        let current = self.perception.distances(&mut ctx, obs.q);
        let radii = self.perception.radii(&self.settings, &current, 0.0, obs.t);
        let far = vec![f64::INFINITY; current.len()];
        let full = self.perception.radii(&self.settings, &far, 0.0, obs.t);
        let t0 = Instant::now();
        let mut planned = false;
        if obs.target_index != self.target_index {
            self.target_index = obs.target_index;
            self.follow.goal = obs.target.to_vec();
            self.rng = ChaCha8Rng::seed_from_u64(self.seed ^ (obs.target_index as u64) << 20);
            self.stats.plans += 1;
            self.retry_at = (!self.plan_from(obs.q, &radii, &full, true)).then_some(obs.t + 0.1);
            self.perception.dirty = false;
            planned = true;
        } else {
            let stuck = self
                .follow
                .stopped_since
                .is_some_and(|t| obs.t - t >= STUCK_S);
            let blocked = self.perception.dirty
                && !self.follow.path.is_empty()
                && !self.path_free(obs.q, &radii, &full);
            self.perception.dirty = false;
            let retry = self.retry_at.is_some_and(|t| obs.t + 1e-9 >= t);
            if blocked || stuck || retry {
                self.follow.stopped_since = None;
                let ok = self.plan_from(obs.q, &radii, &full, false);
                self.stats.plans += 1;
                if ok {
                    self.stats.replans += 1;
                    self.stats.replan_ns.push(t0.elapsed().as_nanos() as u64);
                    self.retry_at = None;
                } else {
                    self.retry_at = Some(obs.t + RETRY_S);
                }
                planned = true;
            }
        }
        if planned {
            self.stats.plan_ns += t0.elapsed().as_nanos() as u64;
        }
        self.follow.step(
            &self.perception,
            &self.settings,
            obs,
            &mut ctx,
            &current,
            &mut self.stats,
        )
    }

    fn stats(&self) -> ControllerStats {
        self.stats.clone()
    }

    fn obstacles(&self) -> Vec<[f64; 3]> {
        self.perception.points_xyz()
    }

    fn telemetry(&self) -> Telemetry {
        self.follow.telemetry.clone()
    }
}
