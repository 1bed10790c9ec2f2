//! Episodes: where the arms start, where they go, how arm_1 behaves (SPEC.md).

use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_graph::roadmap::max_joint_change;
use sera_robot::{IkSettings, IkSolver, IkTarget};
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings, TaskRegion, ADAPTIVE, OTHER};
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

/// How the adversarial arm_1 picks the point it goes for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Aim {
    /// arm_2's end effector.
    EndEffector,
    /// Where arm_2's end effector will be `lead_s` from now at its current velocity: a
    /// point ahead on arm_2's path.
    Ahead {
        /// Look-ahead (s).
        lead_s: f64,
    },
    /// The origin of one of arm_2's links.
    Link {
        /// The link's name.
        link: String,
    },
}

/// The adversarial arm_1 of one episode, drawn per seed (SPEC.md "Adversary variety") so
/// that different seeds are different scenarios.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adversary {
    /// Where it starts (joint values).
    pub start: Vec<f64>,
    /// It re-aims when it arrives and at least this often (s).
    pub reaim_s: f64,
    /// What it aims at.
    pub aim: Aim,
    /// Its joint speed as a share of arm_2's limit (0.5–1.0).
    pub speed_factor: f64,
    /// It holds its start this long before it moves (s).
    pub start_delay_s: f64,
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
    /// Start configurations (arm_1's is the adversary's own start in adversarial episodes).
    pub q1_start: Vec<f64>,
    /// Start of arm_2.
    pub q2_start: Vec<f64>,
    /// arm_1's joint targets of the scripted behaviour (parks across arm_2's legs).
    pub arm1_targets: Vec<Vec<f64>>,
    /// arm_1's joint targets of the random behaviour: as many as arm_2 has, random
    /// touch-frame points, each leaving [`PARK_CLEARANCE_M`] at every arm_2 target.
    pub arm1_random: Vec<Vec<f64>>,
    /// arm_2's targets: end-effector positions (world) and the joint goals IK found.
    pub arm2_targets: Vec<([f64; 3], Vec<f64>)>,
    /// Simulator step (s), default 0.005.
    pub dt: f64,
    /// Time limit per arm_2 target (s), default 20.
    pub time_limit_per_target_s: f64,
    /// The adversarial behaviour's parameters (drawn for every scenario, used by the
    /// adversarial one).
    pub adversary: Adversary,
    /// How many draws of this seed broke a rule of [`Scenario::rests`] and were redrawn.
    pub redraws: u32,
    /// Each of arm_2's sensors' faults in this episode (empty: healthy; see
    /// [`crate::SensorFaults`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sensor_faults: Vec<sera_sensors::Faults>,
}

/// A configuration where arm_1 comes to rest, with the arm_2 targets arm_2 may still be
/// heading to while it rests there (SPEC.md "Scenarios that can be solved").
#[derive(Debug, Clone, PartialEq)]
pub struct Rest<'a> {
    /// arm_1's configuration.
    pub q1: &'a [f64],
    /// What it is (`park 1`, `random target 2`, `start`).
    pub what: String,
    /// Indices of arm_2's targets it must keep [`PARK_CLEARANCE_M`] from.
    pub targets: std::ops::Range<usize>,
}

impl Scenario {
    /// Every place arm_1 rests in this scenario's behaviour and the arm_2 targets it must
    /// clear there. Scripted: park `i` while arm_2 heads to target `i` or (had it been
    /// faster than arm_1) a later one. Random: arm_1 passes its targets on its own clock
    /// and stays at the last, so each of them against every target. Still: its start,
    /// against every target. Adversarial: its start, where it holds during its start delay.
    pub fn rests(&self) -> Vec<Rest<'_>> {
        let n = self.arm2_targets.len();
        match self.behaviour {
            Behaviour::Scripted => self
                .arm1_targets
                .iter()
                .enumerate()
                .map(|(i, q1)| Rest {
                    q1,
                    what: format!("park {i}"),
                    targets: i..n,
                })
                .collect(),
            Behaviour::Random => self
                .arm1_random
                .iter()
                .enumerate()
                .map(|(i, q1)| Rest {
                    q1,
                    what: format!("random target {i}"),
                    targets: 0..n,
                })
                .collect(),
            Behaviour::Still | Behaviour::Adversarial => vec![Rest {
                q1: &self.q1_start,
                what: "start".into(),
                targets: 0..n,
            }],
        }
    }

    /// The number of targets each arm has in this scenario's mode.
    pub fn targets_of(mode: Mode) -> usize {
        match mode {
            Mode::A => 1,
            Mode::B => 3,
        }
    }
}

/// A point of the scene's touch frame ([`Scene::task_region`]; SPEC.md: 0.40 × 0.60 m
/// between the bases, 0.05–0.30 m up).
pub fn touch_point(region: &TaskRegion, rng: &mut impl Rng) -> Point3<f64> {
    let ([cx, cy], [hx, hy], [z0, z1]) = (region.centre, region.half, region.z);
    Point3::new(
        cx + rng.random_range(-hx..=hx),
        cy + rng.random_range(-hy..=hy),
        rng.random_range(z0..=z1),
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
    Reacher::new(scene).reach(arm, p, start, seed)
}

/// [`reach`] for many points: each arm alone with the table, assembled once.
#[derive(Debug, Clone)]
pub struct Reacher<'s> {
    scene: &'s Scene,
    solo: Vec<Option<Scene>>,
}

impl<'s> Reacher<'s> {
    /// For the arms of `scene`.
    pub fn new(scene: &'s Scene) -> Self {
        let solo = (0..scene.arms.len())
            .map(|a| scene.only_arm(a).ok())
            .collect();
        Self { scene, solo }
    }

    /// IK for `arm` to the world point `p`, from `start` (seeded restarts), free of the
    /// table and itself; `None` when no such solution is found.
    pub fn reach(&self, arm: usize, p: &Point3<f64>, start: &[f64], seed: u64) -> Option<Vec<f64>> {
        let a = self.scene.arms.get(arm)?;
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
        let solo = self.solo.get(arm)?.as_ref()?;
        let mut ctx = QueryContext::new(solo);
        (!ctx.in_collision_with(&[&q], PairMask::ALL)).then_some(q)
    }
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
            let qs: [&[f64]; 2] = if arm == ADAPTIVE { [q1, &q] } else { [&q, q1] };
            ctx.distance_with(&qs, PairMask::ARM_ARM)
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

/// Clearance a scripted park must leave at arm_2's start and goal of the leg (m).
pub const PARK_CLEARANCE_M: f64 = 0.10;

/// Draws of one seed that may break a rule of [`Scenario::rests`] before `generate` gives
/// up (and returns a scenario without targets, which callers report).
pub const MAX_DRAWS: u32 = 64;

/// A seeded episode: both arms start at [`Scene::start_configuration`] (by default turned
/// away, joint1 = ∓1.2 rad), arm_2's targets are
/// reachable touch-frame points, each reached from the previous one by a straight
/// joint-space motion free of the table and of arm_2 itself; arm_1's scripted targets park its end effector *across
/// arm_2's way* — where arm_2's end effector passes on its straight joint-space motion from
/// its previous target (a random point between 30% and 70% of the way, ±3 cm) — so that
/// the arms meet unless arm_2 goes around. A park is accepted only when the leg stays
/// solvable and the conflict real: it leaves [`PARK_CLEARANCE_M`] at both ends of arm_2's
/// leg, arm_1's own straight motion to it keeps 5 cm from arm_2 standing at the leg's
/// start, arm_2's straight motion of the leg touches the parked arm_1, and arm_1 (leaving
/// when the leg starts, at 1 rad/s) is parked 0.1 s before arm_2 would get there.
///
/// Every rest of [`Scenario::rests`] keeps [`PARK_CLEARANCE_M`] from the arm_2 targets it
/// lists, for every behaviour: a target too near an earlier park (or, when arm_1 stands
/// still, its start) is drawn again, and a seed whose draw cannot be completed is redrawn from a stream derived
/// from it (`redraws` counts them; the first draw is the seed's own stream). The
/// adversary's parameters come from a stream of their own, so they never change the rest.
///
/// # Panics
/// When the scene is not a two-arm scene (it has no roles and touch frame: callers check
/// [`Scene::task_region`] where the scene is loaded).
pub fn generate(scene: &Scene, seed: u64, mode: Mode, behaviour: Behaviour) -> Scenario {
    for redraw in 0..MAX_DRAWS {
        let (sc, complete) = draw(scene, seed, redraw, mode, behaviour);
        if complete {
            return sc;
        }
    }
    // Nothing met the rules: a scenario without targets, which callers report.
    let (mut sc, _) = draw(scene, seed, 0, mode, behaviour);
    sc.arm2_targets.clear();
    sc
}

/// The RNG of draw `redraw` of `seed` (stream `salt`): the seed's own for the first draw.
fn stream(seed: u64, salt: u64, redraw: u32) -> ChaCha8Rng {
    if redraw == 0 {
        ChaCha8Rng::seed_from_u64(seed ^ salt)
    } else {
        let mut r = ChaCha8Rng::seed_from_u64(seed ^ salt);
        r.set_stream(u64::from(redraw));
        r
    }
}

/// One draw, and whether it met every rule.
fn draw(
    scene: &Scene,
    seed: u64,
    redraw: u32,
    mode: Mode,
    behaviour: Behaviour,
) -> (Scenario, bool) {
    let region = scene
        .task_region()
        .expect("scenarios need a two-arm scene (its task region)");
    let mut rng = stream(seed, 0, redraw);
    let n = Scenario::targets_of(mode);
    let q1_start = scene.start_configuration(OTHER);
    let q2_start = scene.start_configuration(ADAPTIVE);
    let mut arm2_targets = Vec::new();
    let mut arm1_targets: Vec<Vec<f64>> = Vec::new();
    let mut prev = q2_start.clone();
    let mut prev1 = q1_start.clone();
    let mut ctx = QueryContext::new(scene);
    let reacher = Reacher::new(scene);
    let solo2_scene = scene.only_arm(ADAPTIVE).ok();
    let mut solo2 = QueryContext::new(solo2_scene.as_ref().unwrap_or(scene));
    let ee = |q: &[f64]| -> Point3<f64> {
        let poses = scene.arms[ADAPTIVE].robot.fk(q).unwrap_or_default();
        let local = poses
            .get(scene.arms[ADAPTIVE].end_link.0)
            .map(|p| p.translation.vector)
            .unwrap_or_default();
        scene.arms[ADAPTIVE].world_from_base * Point3::from(local)
    };
    let mut tries = 0;
    while arm2_targets.len() < n && tries < 400 {
        tries += 1;
        let p = touch_point(&region, &mut rng);
        let Some(q) = reacher.reach(ADAPTIVE, &p, &prev, rng.random()) else {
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
        // Rest clearance: an earlier park arm_1 may not have left yet, or (when arm_1
        // stands still) its start, must not stand on the new target.
        let still = (behaviour == Behaviour::Still).then_some(&q1_start);
        if still
            .into_iter()
            .chain(&arm1_targets)
            .any(|q1| clearance(&mut ctx, q1, &q) < PARK_CLEARANCE_M)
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
            let Some(q1) = reacher.reach(OTHER, &near, &prev1, rng.random()) else {
                continue;
            };
            let at_goal = clearance(&mut ctx, &q1, &q);
            let at_start = clearance(&mut ctx, &q1, &prev);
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
            let leg_s = max_joint_change(&prev, &q);
            if max_joint_change(&prev1, &q1) + 0.1 > touch * leg_s {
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
    // them). arm_1 passes them on its own clock and stays at the last: each keeps the
    // park clearance from every arm_2 target.
    let mut rng1 = stream(seed, 0x05ee_da11, redraw);
    let mut arm1_random = Vec::new();
    let mut from1 = q1_start.clone();
    let mut tries = 0;
    while arm1_random.len() < arm2_targets.len() && tries < 400 {
        tries += 1;
        let p = touch_point(&region, &mut rng1);
        let Some(q1) = reacher.reach(OTHER, &p, &from1, rng1.random()) else {
            continue;
        };
        if arm2_targets
            .iter()
            .any(|(_, q2)| clearance(&mut ctx, &q1, q2) < PARK_CLEARANCE_M)
        {
            continue;
        }
        from1 = q1.clone();
        arm1_random.push(q1);
    }
    let adversary = adversary(
        scene,
        &mut stream(seed, 0xad7e_25a1, redraw),
        &arm2_targets,
        &q2_start,
        &q1_start,
    );
    let complete = arm2_targets.len() == n && arm1_random.len() == n && adversary.is_some();
    let adversary = adversary.unwrap_or_else(|| Adversary {
        start: q1_start.clone(),
        reaim_s: 1.0,
        aim: Aim::EndEffector,
        speed_factor: 1.0,
        start_delay_s: 0.0,
    });
    let sc = Scenario {
        seed,
        mode,
        behaviour,
        q1_start: if behaviour == Behaviour::Adversarial {
            adversary.start.clone()
        } else {
            q1_start
        },
        q2_start,
        arm1_targets,
        arm1_random,
        arm2_targets,
        dt: 0.005,
        time_limit_per_target_s: 20.0,
        adversary,
        redraws: redraw,
        sensor_faults: Vec::new(),
    };
    // The rules themselves, checked on what was drawn (the checks above draw toward them).
    let clear = complete
        && sc.rests().iter().all(|r| {
            sc.arm2_targets[r.targets.clone()]
                .iter()
                .all(|(_, q2)| clearance(&mut ctx, r.q1, q2) >= PARK_CLEARANCE_M)
        });
    (sc, clear)
}

/// True arm–arm clearance with arm_1 at `q1` and arm_2 at `q2` (m).
fn clearance(ctx: &mut QueryContext, q1: &[f64], q2: &[f64]) -> f64 {
    ctx.distance_with(&[q1, q2], PairMask::ARM_ARM)
}

/// The adversary of one draw: a start on arm_1's side of the table, free of the table and
/// itself, [`PARK_CLEARANCE_M`] from arm_2's start and targets (it holds there during its
/// start delay); its re-aim period, aim, speed and delay. `None` when no start is found.
fn adversary(
    scene: &Scene,
    rng: &mut ChaCha8Rng,
    arm2_targets: &[([f64; 3], Vec<f64>)],
    q2_start: &[f64],
    q1_start: &[f64],
) -> Option<Adversary> {
    let solo1 = scene.only_arm(OTHER).ok()?;
    let mut own = QueryContext::new(&solo1);
    let mut ctx = QueryContext::new(scene);
    let limits: Vec<(f64, f64)> = scene.arms[OTHER]
        .robot
        .dof_joints
        .iter()
        .map(|j| {
            let l = &scene.arms[OTHER].robot.joints[j.0].limits;
            (l.lower, l.upper)
        })
        .collect();
    let mut start = None;
    for _ in 0..100 {
        // Turned to either side by 0.5–1.5 rad, the other joints around the default pose.
        let side = if rng.random::<bool>() { 1.0 } else { -1.0 };
        let spread = [0.0, 0.5, 0.5, 0.6, 0.6, 0.6];
        let q: Vec<f64> = q1_start
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let v = if k == 0 {
                    side * rng.random_range(0.5..1.5)
                } else {
                    let w = spread.get(k).copied().unwrap_or(0.6);
                    x + rng.random_range(-w..=w)
                };
                let (lo, hi) = limits.get(k).copied().unwrap_or((-1.5, 1.5));
                v.clamp(lo, hi)
            })
            .collect();
        if own.in_collision_with(&[&q], PairMask::ALL) {
            continue;
        }
        if std::iter::once(q2_start)
            .chain(arm2_targets.iter().map(|(_, q2)| q2.as_slice()))
            .any(|q2| clearance(&mut ctx, &q, q2) < PARK_CLEARANCE_M)
        {
            continue;
        }
        start = Some(q);
        break;
    }
    let mut links: Vec<String> = ["link3", "link4", "link5", "link6"]
        .iter()
        .filter(|l| scene.arms[ADAPTIVE].robot.link_id(l).is_ok())
        .map(|l| l.to_string())
        .collect();
    if links.is_empty() {
        // Another robot: its links with geometry past the base and the first moving link,
        // up to four, by depth along the chain (the upper arm to the wrist, as
        // link3–link6 of a Manipulator-H).
        let robot = &scene.arms[ADAPTIVE].robot;
        let base = robot.base_links();
        let mut by_depth: Vec<(usize, usize, String)> = robot
            .links
            .iter()
            .enumerate()
            .filter(|(i, l)| !l.collisions.is_empty() && !base.contains(&sera_robot::LinkId(*i)))
            .map(|(i, l)| {
                (
                    robot.chain_to(sera_robot::LinkId(i)).len(),
                    i,
                    l.name.clone(),
                )
            })
            .collect();
        by_depth.sort();
        links = by_depth
            .into_iter()
            .skip(1)
            .take(4)
            .map(|(_, _, n)| n)
            .collect();
    }
    let aim = match rng.random_range(0..3) {
        0 => Aim::EndEffector,
        1 => Aim::Ahead {
            lead_s: rng.random_range(0.2..1.0),
        },
        _ if !links.is_empty() => Aim::Link {
            link: links[rng.random_range(0..links.len())].clone(),
        },
        _ => Aim::EndEffector,
    };
    Some(Adversary {
        start: start?,
        reaim_s: rng.random_range(0.3..1.5),
        aim,
        speed_factor: rng.random_range(0.5..=1.0),
        start_delay_s: rng.random_range(0.0..2.0),
    })
}
