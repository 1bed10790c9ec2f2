//! The omniscient bound: a planner told arm_1's whole motion, which certifies that an
//! episode can be solved and says how fast (SPEC.md "Scenarios that can be solved").
//!
//! In scripted, random and still episodes arm_1 is oblivious of arm_2: its next state
//! depends only on time and on how many targets arm_2 has reached. So the planner can step a
//! copy of the simulator's own [`Arm1Motion`] ahead and know arm_1's true configuration at
//! every simulator step of a leg before arm_2 moves. It then plans arm_2 through space *and
//! time*, leg by leg:
//!
//! - **Where**: a dense joint-space roadmap of arm_2 ([`SpaceTimeMap`]: random valid
//!   configurations, k-nearest edges swept free of the table and arm_2 itself), plus the
//!   start and the targets, plus from every node reached a straight motion to the leg's
//!   goal when the table and arm_2 itself allow it.
//! - **When**: safe-interval path planning (SIPP, Phillips & Likhachev 2011). Each node has
//!   the intervals of time during which arm_2 standing there keeps the margin from arm_1;
//!   a search state is a node and one of its intervals, reached at the earliest time. Waiting
//!   is free within an interval; an edge is taken rest to rest (trapezoid at the speed and
//!   acceleration limits), departing at the earliest time (on a grid of
//!   [`OmniscientSettings::depart_every_steps`]) at which the whole timed motion keeps the
//!   margin from arm_1's timed motion. Weighted A* on arrival time, with the straight-line
//!   travel time to the goal as heuristic.
//! - **Checked**: every timed motion is checked by conservative advancement *in time*: at a
//!   time `τ` both arms' true configurations give a clearance `c`, and no point of either
//!   arm moves faster than the lever-arm bound `B`, so nothing can come within the margin
//!   before `τ + (c - margin) / B`. Both arms are piecewise linear between simulator steps,
//!   exactly as the simulator's own ground truth sweeps them.
//! - **Shortened**: the path found is shortcut greedily: a straight timed motion from an
//!   earlier waypoint to a later one replaces what lies between when it arrives in time
//!   (and straight to the goal when it arrives sooner).
//!
//! A leg ends when the plan brings the end effector within [`REACHED_M`] of the target: that
//! is the step at which the simulator moves arm_2's target on, and scripted arm_1 with it;
//! the next leg is predicted from there, and the rest of the previous motion (the last
//! millimetres into the goal) is checked against it too. If every leg is found within the
//! time limit, the episode is **certified** and the time at which the simulator would
//! register the last target is **T\***. Played back in the simulator
//! ([`OmniscientController`]) the plan succeeds: a test runs every certified episode.
//!
//! The adversary reads arm_2's geometry, so adversarial episodes are never certified.

use std::collections::{BinaryHeap, HashMap};
use std::time::Instant;

use rayon::prelude::*;
use sera_graph::plan::{segment_progress, segment_time};
use sera_graph::roadmap::max_joint_change;
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings, ADAPTIVE};
use sera_sim::sim::REACHED_M;
use sera_sim::{Arm1Motion, Behaviour, Controller, ControllerStats, Observation, Scenario};
use serde::{Deserialize, Serialize};

use crate::BenchError;

/// Clearance within this of the margin counts as breaking it (m): the swept checks'
/// default tolerance.
const TOLERANCE_M: f64 = 1e-4;

/// Settings of the omniscient planner; `Default` = sera's values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OmniscientSettings {
    /// Random configurations drawn for the roadmap (the valid ones become nodes).
    pub samples: usize,
    /// Nearest neighbours each node is joined to.
    pub k: usize,
    /// Seed of the roadmap.
    pub seed: u64,
    /// True arm–arm clearance every timed motion keeps (m).
    pub margin_m: f64,
    /// arm_2's speed limit (rad/s): just under the simulator's 1 rad/s, so that every 5 ms
    /// step of the plan is within the step the simulator allows and is played exactly.
    pub speed_rad_s: f64,
    /// arm_2's acceleration limit (rad/s²).
    pub accel_rad_s2: f64,
    /// Departure times tried while arm_1 moves, every this many simulator steps.
    pub depart_every_steps: u32,
    /// Search states expanded per leg before the planner gives up (the episode is then not
    /// certified).
    pub max_expansions: usize,
    /// A straight motion to the goal is tried from every node within this joint distance
    /// of it (rad, largest joint).
    pub direct_radius_rad: f64,
    /// Weight of the heuristic (1 = A*, optimal arrival on the roadmap's departure grid).
    pub heuristic_weight: f64,
}

impl Default for OmniscientSettings {
    fn default() -> Self {
        Self {
            samples: 6000,
            k: 12,
            seed: 0x0e5c_1e47,
            margin_m: 0.01,
            speed_rad_s: 0.999,
            accel_rad_s2: 2.0,
            depart_every_steps: 10,
            max_expansions: 20_000,
            direct_radius_rad: 1.6,
            heuristic_weight: 1.0,
        }
    }
}

/// arm_2's roadmap of the omniscient planner: valid configurations and their neighbours.
#[derive(Debug, Clone)]
pub struct SpaceTimeMap {
    /// Node configurations.
    pub nodes: Vec<Vec<f64>>,
    /// Neighbours of every node (edges swept free of the table and arm_2 itself).
    pub adjacency: Vec<Vec<u32>>,
}

impl SpaceTimeMap {
    /// Builds the roadmap of arm_2 (arm 1) of `scene`.
    ///
    /// # Errors
    /// [`BenchError::Invalid`] when the scene has no arm_2 or no valid configuration.
    pub fn build(scene: &Scene, s: &OmniscientSettings) -> Result<Self, BenchError> {
        let map = sera_graph::roadmap::joint_space_roadmap(scene, ADAPTIVE, s.samples, s.k, s.seed)
            .map_err(|e| BenchError::Invalid(format!("omniscient roadmap: {e}")))?;
        let nodes: Vec<Vec<f64>> = map.nodes.into_iter().map(|n| n.q).collect();
        let mut adjacency = vec![Vec::new(); nodes.len()];
        for &(a, b, _) in &map.edges {
            adjacency[a as usize].push(b);
            adjacency[b as usize].push(a);
        }
        Ok(Self { nodes, adjacency })
    }

    /// Edges (each counted once).
    pub fn edges(&self) -> usize {
        self.adjacency.iter().map(Vec::len).sum::<usize>() / 2
    }
}

/// One rest-to-rest straight motion of a timed plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Where it starts.
    pub from: Vec<f64>,
    /// Where it ends.
    pub to: Vec<f64>,
    /// The simulator step it leaves at.
    pub depart: u32,
    /// Its duration in simulator steps (it arrives at `depart + steps`).
    pub steps: u32,
}

/// arm_2's timed plan: rest-to-rest segments, waiting between them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimedPlan {
    /// Where arm_2 starts.
    pub start: Vec<f64>,
    /// The motions, in time order.
    pub segments: Vec<Segment>,
    /// Simulator step (s).
    pub dt: f64,
    /// Speed limit the segments were timed with (rad/s).
    pub speed_rad_s: f64,
    /// Acceleration limit (rad/s²).
    pub accel_rad_s2: f64,
}

impl TimedPlan {
    /// arm_2's configuration at (fractional) simulator step `k`: the trapezoid sampled at
    /// whole steps, linear between them — the motion the simulator plays.
    pub fn at(&self, k: f64, out: &mut Vec<f64>) {
        let i = self.segments.partition_point(|s| f64::from(s.depart) <= k);
        out.clear();
        if i == 0 {
            out.extend_from_slice(&self.start);
            return;
        }
        let s = &self.segments[i - 1];
        sample_segment(s, k - f64::from(s.depart), self, out);
    }

    /// The step after which arm_2 no longer moves.
    pub fn end(&self) -> u32 {
        self.segments.last().map_or(0, |s| s.depart + s.steps)
    }
}

/// Samples `s` at fractional step `m` after its departure (clamped to its ends).
fn sample_segment(s: &Segment, m: f64, p: &TimedPlan, out: &mut Vec<f64>) {
    let d = max_joint_change(&s.from, &s.to);
    let frac = |j: f64| -> f64 {
        if d <= 0.0 || j >= f64::from(s.steps) {
            1.0
        } else if j <= 0.0 {
            0.0
        } else {
            segment_progress(d, p.speed_rad_s, p.accel_rad_s2, j * p.dt) / d
        }
    };
    let m = m.clamp(0.0, f64::from(s.steps));
    let (lo, hi) = (m.floor(), m.ceil());
    let (a, b) = (frac(lo), frac(hi));
    let w = if hi > lo { (m - lo) / (hi - lo) } else { 0.0 };
    let f = a + w * (b - a);
    out.clear();
    out.extend(s.from.iter().zip(&s.to).map(|(x, y)| x + f * (y - x)));
}

/// What the omniscient planner found for one episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Certificate {
    /// `Some(true)`: a timed trajectory through every target within the time limit, keeping
    /// the margin from arm_1's true motion; `Some(false)`: none was found; `None`: the
    /// episode cannot be certified (an adversarial arm_1 reacts to arm_2).
    pub certified: Option<bool>,
    /// The trajectory's execution time (s): when the simulator registers the last target.
    pub t_star_s: Option<f64>,
    /// The plan (for an uncertified episode: as far as it got).
    pub plan: TimedPlan,
    /// Legs planned (targets reached by the plan).
    pub legs: usize,
    /// Search states expanded, all legs.
    pub expansions: usize,
    /// Wall-clock time of the planning (s).
    pub compute_s: f64,
    /// Why the episode is not certified.
    pub why: Option<String>,
}

/// The planner's state for one episode.
struct Planner<'a> {
    s: &'a OmniscientSettings,
    dt: f64,
    nodes: Vec<Vec<f64>>,
    adjacency: Vec<Vec<u32>>,
    ctx: QueryContext<'a>,
    /// Per arm, per joint: the largest lever-arm displacement bound over its links.
    levers: [Vec<Vec<f64>>; 2],
    expansions: usize,
}

/// arm_1 over one leg: its true configuration at every step from `k0` until it stops.
struct Leg {
    k0: u32,
    q1: Vec<Vec<f64>>,
    /// From this step on arm_1 stands at `q1.last()`.
    settle: u32,
    /// Bound on how fast any point of arm_1 moves while it moves (m/s).
    b1: f64,
    /// Latest arrival at the goal (step).
    deadline: u32,
    goal: u32,
    /// Lazily: each node's safe intervals `[a, e]` (steps, `e = u32::MAX` for ever).
    intervals: HashMap<u32, Vec<(u32, u32)>>,
    /// Lazily: edges (lower id, higher id) free of arm_1 at rest, with the margin.
    rest_free: HashMap<(u32, u32), bool>,
    /// Lazily: nodes whose straight motion to the goal is free of the table and itself.
    direct: HashMap<u32, bool>,
}

impl Leg {
    fn q1_at(&self, tau: f64, out: &mut Vec<f64>) {
        let rel = (tau - f64::from(self.k0)).max(0.0);
        let last = self.q1.len() - 1;
        let i = (rel.floor() as usize).min(last);
        let j = (i + 1).min(last);
        let w = (rel - i as f64).clamp(0.0, 1.0);
        out.clear();
        out.extend(
            self.q1[i]
                .iter()
                .zip(&self.q1[j])
                .map(|(a, b)| a + w * (b - a)),
        );
    }

    fn rest(&self) -> &[f64] {
        self.q1.last().map_or(&[], |q| q.as_slice())
    }
}

/// The point-speed bound of an arm moving along `dq` with its fastest joint at `speed`.
fn point_speed(levers: &[Vec<f64>], dq: &[f64], speed: f64) -> f64 {
    let m = dq.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    if m <= 0.0 {
        return 0.0;
    }
    levers
        .iter()
        .map(|l| {
            l.iter()
                .zip(dq)
                .map(|(r, d)| r * d.abs() / m * speed)
                .sum::<f64>()
        })
        .fold(0.0, f64::max)
}

/// One search state: a node reached at `arrive`, standing safe until `until`.
#[derive(Debug, Clone, Copy)]
struct Rec {
    node: u32,
    arrive: u32,
    until: u32,
    /// When it left the parent, and the parent's record.
    depart_parent: u32,
    parent: u32,
}

impl<'a> Planner<'a> {
    fn new(scene: &'a Scene, map: &SpaceTimeMap, s: &'a OmniscientSettings, dt: f64) -> Self {
        let levers = [0, 1].map(|a| scene.arms[a].displacement_bounds.clone());
        Self {
            s,
            dt,
            nodes: map.nodes.clone(),
            adjacency: map.adjacency.clone(),
            ctx: QueryContext::new(scene),
            levers,
            expansions: 0,
        }
    }

    fn steps_of(&self, a: &[f64], b: &[f64]) -> u32 {
        let t = segment_time(
            max_joint_change(a, b),
            self.s.speed_rad_s,
            self.s.accel_rad_s2,
        );
        ((t / self.dt - 1e-9).ceil() as u32).max(1)
    }

    /// Adds `q` as a node joined to its nearest nodes (and to `also`) by motions free of the
    /// table and arm_2 itself; returns its index.
    fn add_node(&mut self, solo: &Scene, q: &[f64], also: &[u32]) -> u32 {
        let id = self.nodes.len() as u32;
        let mut near: Vec<(f64, u32)> = self
            .nodes
            .iter()
            .enumerate()
            .map(|(i, n)| (sera_graph::roadmap::distance(n, q), i as u32))
            .collect();
        let k = (2 * self.s.k).min(near.len());
        if k > 0 {
            near.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
        }
        near.truncate(k);
        let mut cands: Vec<u32> = near.into_iter().map(|(_, i)| i).collect();
        for &a in also {
            if !cands.contains(&a) {
                cands.push(a);
            }
        }
        let nodes = &self.nodes;
        let free: Vec<u32> = cands
            .par_iter()
            .filter(|&&j| {
                let mut c = QueryContext::new(solo);
                c.swept_check(
                    &[q],
                    &[&nodes[j as usize]],
                    PairMask::ALL,
                    &SweptSettings::default(),
                )
                .is_free()
            })
            .copied()
            .collect();
        self.nodes.push(q.to_vec());
        self.adjacency.push(free.clone());
        for j in free {
            self.adjacency[j as usize].push(id);
        }
        id
    }

    /// arm_1 from step `k0` on, arm_2's target index staying `target`, predicted until it
    /// stops or until `horizon`; arm_2 must reach `goal` by step `deadline`.
    #[allow(clippy::too_many_arguments)]
    fn predict(
        &self,
        motion: &Arm1Motion,
        q1: &[f64],
        k0: u32,
        target: usize,
        goal: u32,
        horizon: u32,
        deadline: u32,
    ) -> Leg {
        let mut m = motion.clone();
        let mut q = q1.to_vec();
        let mut traj = vec![q.clone()];
        let mut k = k0;
        let mut b1 = 0.0f64;
        while !m.settled(&q, target) && k < horizon {
            let before = q.clone();
            m.step(&mut q, k as usize, target, None);
            let dq: Vec<f64> = q.iter().zip(&before).map(|(a, b)| a - b).collect();
            let rate = max_joint_change(&q, &before) / self.dt;
            b1 = b1.max(point_speed(&self.levers[0], &dq, rate));
            traj.push(q.clone());
            k += 1;
        }
        Leg {
            k0,
            q1: traj,
            settle: k,
            b1,
            deadline,
            goal,
            intervals: HashMap::new(),
            rest_free: HashMap::new(),
            direct: HashMap::new(),
        }
    }

    fn clearance(&mut self, q1: &[f64], q2: &[f64]) -> f64 {
        self.ctx.distance_with(&[q1, q2], PairMask::ARM_ARM)
    }

    /// The safe intervals of arm_2 standing at node `v` during `leg`.
    fn intervals(&mut self, leg: &mut Leg, v: u32) -> Vec<(u32, u32)> {
        if let Some(iv) = leg.intervals.get(&v) {
            return iv.clone();
        }
        let q2 = self.nodes[v as usize].clone();
        let margin = self.s.margin_m;
        let per_step = (leg.b1 * self.dt).max(1e-12);
        let mut out = Vec::new();
        let mut open: Option<u32> = None;
        let mut q1 = Vec::new();
        let mut k = leg.k0;
        while k < leg.settle {
            leg.q1_at(f64::from(k), &mut q1);
            let c = self.clearance(&q1, &q2);
            let ahead = ((c - margin) / per_step).floor();
            if ahead >= 1.0 {
                open.get_or_insert(k);
                k = k.saturating_add(ahead.min(1e6) as u32).min(leg.settle);
                continue;
            }
            if c >= margin {
                leg.q1_at(f64::from(k + 1), &mut q1);
                let c1 = self.clearance(&q1, &q2);
                if 0.5 * (c + c1 - per_step) >= margin {
                    open.get_or_insert(k);
                    k += 1;
                    continue;
                }
            }
            if let Some(a) = open.take() {
                out.push((a, k));
            }
            k += 1;
        }
        let rest = leg.rest().to_vec();
        if self.clearance(&rest, &q2) >= margin {
            out.push((open.unwrap_or(leg.settle), u32::MAX));
        } else if let Some(a) = open {
            out.push((a, leg.settle));
        }
        leg.intervals.insert(v, out.clone());
        out
    }

    /// Whether arm_2 following `q2_at` over steps `[t0, t1]` keeps the margin from arm_1;
    /// `b2` bounds arm_2's point speed (m/s).
    fn timed_free(
        &mut self,
        leg: &Leg,
        t0: f64,
        t1: f64,
        b2: f64,
        q2_at: &dyn Fn(f64, &mut Vec<f64>),
    ) -> bool {
        let margin = self.s.margin_m;
        let per_step = ((leg.b1 + b2) * self.dt).max(1e-12);
        let (mut q1, mut q2) = (Vec::new(), Vec::new());
        let mut tau = t0;
        for _ in 0..20_000 {
            leg.q1_at(tau, &mut q1);
            q2_at(tau, &mut q2);
            let c = self.clearance(&q1, &q2);
            // Within a tenth of a millimetre of the margin counts as breaking it, so the
            // advancement never crawls toward the margin.
            if c < margin + TOLERANCE_M {
                return false;
            }
            if tau >= t1 {
                return true;
            }
            tau = (tau + (c - margin) / per_step).min(t1);
        }
        false
    }

    /// Whether the rest-to-rest motion `u → v` leaving at step `depart` keeps the margin.
    fn edge_free(&mut self, leg: &mut Leg, u: u32, v: u32, depart: u32, steps: u32) -> bool {
        let (a, b) = (
            self.nodes[u as usize].clone(),
            self.nodes[v as usize].clone(),
        );
        if depart >= leg.settle {
            let key = (u.min(v), u.max(v));
            if let Some(&f) = leg.rest_free.get(&key) {
                return f;
            }
            let rest = leg.rest().to_vec();
            let free = self
                .ctx
                .swept_check(
                    &[&rest, &a],
                    &[&rest, &b],
                    PairMask::ARM_ARM,
                    &SweptSettings {
                        margin_m: self.s.margin_m,
                        ..SweptSettings::default()
                    },
                )
                .is_free();
            leg.rest_free.insert(key, free);
            return free;
        }
        let seg = Segment {
            from: a.clone(),
            to: b.clone(),
            depart,
            steps,
        };
        let plan = self.plan_shell(Vec::new());
        let dq: Vec<f64> = b.iter().zip(&a).map(|(x, y)| x - y).collect();
        let b2 = point_speed(&self.levers[1], &dq, self.s.speed_rad_s);
        self.timed_free(
            leg,
            f64::from(depart),
            f64::from(depart + steps),
            b2,
            &|tau, out| sample_segment(&seg, tau - f64::from(seg.depart), &plan, out),
        )
    }

    fn plan_shell(&self, start: Vec<f64>) -> TimedPlan {
        TimedPlan {
            start,
            segments: Vec::new(),
            dt: self.dt,
            speed_rad_s: self.s.speed_rad_s,
            accel_rad_s2: self.s.accel_rad_s2,
        }
    }

    /// Whether the straight motion from node `u` to the leg's goal is free of the table and
    /// arm_2 itself (what roadmap edges are checked for when they are built).
    fn direct_ok(&mut self, leg: &mut Leg, solo: &mut QueryContext, u: u32) -> bool {
        if let Some(&d) = leg.direct.get(&u) {
            return d;
        }
        let (a, g) = (&self.nodes[u as usize], &self.nodes[leg.goal as usize]);
        let ok = max_joint_change(a, g) <= self.s.direct_radius_rad
            && solo
                .swept_check(&[a], &[g], PairMask::ALL, &SweptSettings::default())
                .is_free();
        leg.direct.insert(u, ok);
        ok
    }

    /// The earliest departure from `u` (reached at `arrive`, safe until `until`) to `v`:
    /// the arrival time and the interval of `v` it lands in.
    fn earliest(
        &mut self,
        leg: &mut Leg,
        u: u32,
        arrive: u32,
        until: u32,
        v: u32,
    ) -> Option<(u32, u32, u32)> {
        let steps = self.steps_of(&self.nodes[u as usize], &self.nodes[v as usize]);
        let every = self.s.depart_every_steps.max(1);
        for (a, e) in self.intervals(leg, v) {
            if e != u32::MAX && e < arrive.saturating_add(steps) {
                continue;
            }
            if a > until.saturating_add(steps) {
                break;
            }
            let Some(by_deadline) = leg.deadline.checked_sub(steps) else {
                return None; // the motion alone takes longer than the time left
            };
            let mut t = arrive.max(a.saturating_sub(steps));
            let latest = until.min(e.saturating_sub(steps)).min(by_deadline);
            while t <= latest {
                if self.edge_free(leg, u, v, t, steps) {
                    return Some((t, t + steps, e));
                }
                if t >= leg.settle {
                    return None; // arm_1 stands still: no later departure is freer
                }
                t = if t + every > leg.settle && t < leg.settle {
                    leg.settle
                } else {
                    t + every
                };
            }
        }
        None
    }

    /// The leg's search: from node `start` reached at step `arrive`. Returns the timed
    /// waypoints `(node, arrive, depart)`, the last one the goal.
    fn search(
        &mut self,
        leg: &mut Leg,
        solo: &mut QueryContext,
        start: u32,
        arrive: u32,
    ) -> Result<Vec<(u32, u32, u32)>, String> {
        let until = self
            .intervals(leg, start)
            .into_iter()
            .find(|&(a, e)| a <= arrive && arrive <= e)
            .map(|(_, e)| e)
            .ok_or_else(|| format!("arm_2 cannot stay at its start of the leg at step {arrive}"))?;
        let goal_q = self.nodes[leg.goal as usize].clone();
        let h = |p: &Self, n: u32| -> f64 {
            let d = max_joint_change(&p.nodes[n as usize], &goal_q);
            segment_time(d, p.s.speed_rad_s, p.s.accel_rad_s2) / p.dt
        };
        let mut recs = vec![Rec {
            node: start,
            arrive,
            until,
            depart_parent: arrive,
            parent: u32::MAX,
        }];
        let mut best: HashMap<(u32, u32), u32> = HashMap::new();
        best.insert((start, until), arrive);
        let mut open = BinaryHeap::new();
        let key = |g: u32, h: f64| -> std::cmp::Reverse<u64> {
            std::cmp::Reverse((f64::from(g) + self.s.heuristic_weight * h).round() as u64)
        };
        open.push((key(arrive, h(self, start)), 0u32));
        let mut expanded = 0usize;
        while let Some((_, i)) = open.pop() {
            let r = recs[i as usize];
            if best.get(&(r.node, r.until)).is_some_and(|&b| b < r.arrive) {
                continue;
            }
            if r.node == leg.goal {
                let mut out = Vec::new();
                let mut j = i;
                let mut depart = r.arrive;
                loop {
                    let x = recs[j as usize];
                    out.push((x.node, x.arrive, depart));
                    depart = x.depart_parent;
                    if x.parent == u32::MAX {
                        break;
                    }
                    j = x.parent;
                }
                out.reverse();
                self.expansions += expanded;
                return Ok(out);
            }
            expanded += 1;
            if expanded > self.s.max_expansions {
                self.expansions += expanded;
                return Err(format!(
                    "no way found within {} expansions",
                    self.s.max_expansions
                ));
            }
            let mut next = self.adjacency[r.node as usize].clone();
            if !next.contains(&leg.goal) && self.direct_ok(leg, solo, r.node) {
                next.push(leg.goal);
            }
            for v in next {
                let Some((dep, arr, e)) = self.earliest(leg, r.node, r.arrive, r.until, v) else {
                    continue;
                };
                if best.get(&(v, e)).is_some_and(|&b| b <= arr) {
                    continue;
                }
                best.insert((v, e), arr);
                recs.push(Rec {
                    node: v,
                    arrive: arr,
                    until: e,
                    depart_parent: dep,
                    parent: i,
                });
                let hv = h(self, v);
                open.push((key(arr, hv), (recs.len() - 1) as u32));
            }
        }
        self.expansions += expanded;
        Err("no way within the time limit".into())
    }

    /// Greedy shortcuts of a leg's waypoints `(node, arrive, depart)`: from each waypoint,
    /// the latest later one a straight timed motion reaches in time to keep the rest of the
    /// schedule (any time for the goal), departing as early as it can.
    fn shortcut(
        &mut self,
        leg: &mut Leg,
        solo: &mut QueryContext,
        path: &[(u32, u32, u32)],
    ) -> Vec<(u32, u32, u32)> {
        let mut out = vec![path[0]];
        let mut i = 0;
        let every = self.s.depart_every_steps.max(1);
        while i + 1 < path.len() {
            let (u, arrive_u, _) = *out.last().unwrap_or(&path[i]);
            let until_u = self
                .intervals(leg, u)
                .into_iter()
                .find(|&(a, e)| a <= arrive_u && arrive_u <= e)
                .map_or(arrive_u, |(_, e)| e);
            let mut taken = None;
            for j in (i + 1..path.len()).rev() {
                let (v, _, depart_v) = path[j];
                let last = j + 1 == path.len();
                if j > i + 1 {
                    let free_static = solo
                        .swept_check(
                            &[&self.nodes[u as usize]],
                            &[&self.nodes[v as usize]],
                            PairMask::ALL,
                            &SweptSettings::default(),
                        )
                        .is_free();
                    if !free_static {
                        continue;
                    }
                }
                let steps = self.steps_of(&self.nodes[u as usize], &self.nodes[v as usize]);
                let ivs = self.intervals(leg, v);
                // Arrive by `depart_v` inside the interval it departs from (so the rest of
                // the schedule stands), or at any time for the goal.
                let Some(&(a, e)) = ivs.iter().find(|&&(a, e)| a <= depart_v && depart_v <= e)
                else {
                    continue;
                };
                // Never later than the search's own arrival at the goal.
                let by = if last { e.min(depart_v) } else { depart_v };
                let Some(latest) = by.checked_sub(steps).map(|l| l.min(until_u)) else {
                    continue;
                };
                let mut t = arrive_u.max(a.saturating_sub(steps));
                while t <= latest {
                    if self.edge_free(leg, u, v, t, steps) {
                        taken = Some((j, t, t + steps));
                        break;
                    }
                    if t >= leg.settle {
                        break;
                    }
                    t += every;
                }
                if taken.is_some() {
                    break;
                }
            }
            let Some((j, dep, arr)) = taken else {
                // Keep the original hop (always feasible).
                let (v, arr, _) = path[i + 1];
                if let Some(l) = out.last_mut() {
                    l.2 = path[i].2;
                }
                out.push((v, arr, path[i + 1].2));
                i += 1;
                continue;
            };
            if let Some(l) = out.last_mut() {
                l.2 = dep;
            }
            let (v, _, depart_v) = path[j];
            out.push((v, arr, if j + 1 == path.len() { arr } else { depart_v }));
            i = j;
        }
        out
    }
}

/// Certifies `scenario` (SPEC.md): plans arm_2 leg by leg against arm_1's true motion on
/// `map`. Adversarial episodes are not certifiable (`certified: None`).
pub fn certify(
    scene: &Scene,
    map: &SpaceTimeMap,
    scenario: &Scenario,
    s: &OmniscientSettings,
) -> Certificate {
    let t_start = Instant::now();
    let dt = scenario.dt;
    let mut planner = Planner::new(scene, map, s, dt);
    let mut plan = planner.plan_shell(scenario.q2_start.clone());
    let done = |plan: TimedPlan, legs, certified, t_star, why: Option<String>, exp| Certificate {
        certified,
        t_star_s: t_star,
        plan,
        legs,
        expansions: exp,
        compute_s: t_start.elapsed().as_secs_f64(),
        why,
    };
    if scenario.behaviour == Behaviour::Adversarial {
        return done(plan, 0, None, None, Some("arm_1 reacts to arm_2".into()), 0);
    }
    let Ok(solo_scene) = scene.only_arm(ADAPTIVE) else {
        return done(
            plan,
            0,
            Some(false),
            None,
            Some("the scene has no arm_2".into()),
            0,
        );
    };
    let mut solo = QueryContext::new(&solo_scene);
    // The start and every target become nodes, each also joined to the next directly.
    let start = planner.add_node(&solo_scene, &scenario.q2_start, &[]);
    let mut goals = Vec::new();
    let mut prev = start;
    for (_, q) in &scenario.arm2_targets {
        let g = planner.add_node(&solo_scene, q, &[prev]);
        goals.push(g);
        prev = g;
    }
    let mut motion = Arm1Motion::new(scene, scenario);
    let mut q1 = scenario.q1_start.clone();
    let mut k0 = 0u32; // the first step with the current target
    let mut at = (start, 0u32); // arm_2's node and when it arrives there
    let limit_steps = ((scenario.time_limit_per_target_s - 0.01) / dt)
        .floor()
        .max(1.0) as u32;
    let mut ee_ctx = QueryContext::new(scene);
    let mut q2 = Vec::new();
    for (i, &goal) in goals.iter().enumerate() {
        let deadline = k0 + limit_steps;
        let mut leg = planner.predict(&motion, &q1, k0, i, goal, deadline.max(at.1) + 1, deadline);
        // The last millimetres of the previous leg, against this leg's arm_1.
        if at.1 > k0 {
            let tail = plan.clone();
            let b2 = tail
                .segments
                .iter()
                .filter(|sg| sg.depart + sg.steps > k0)
                .map(|sg| {
                    let dq: Vec<f64> = sg.to.iter().zip(&sg.from).map(|(a, b)| a - b).collect();
                    point_speed(&planner.levers[1], &dq, s.speed_rad_s)
                })
                .fold(0.0, f64::max);
            if !planner.timed_free(&leg, f64::from(k0), f64::from(at.1), b2, &|tau, out| {
                tail.at(tau, out)
            }) {
                let e = planner.expansions;
                return done(
                    plan,
                    i,
                    Some(false),
                    None,
                    Some(format!(
                        "target {i}: arm_1's next move meets arm_2 arriving at target {}",
                        i.saturating_sub(1)
                    )),
                    e,
                );
            }
        }
        let path = match planner.search(&mut leg, &mut solo, at.0, at.1) {
            Ok(p) => p,
            Err(why) => {
                let e = planner.expansions;
                return done(
                    plan,
                    i,
                    Some(false),
                    None,
                    Some(format!("target {i}: {why}")),
                    e,
                );
            }
        };
        let path = planner.shortcut(&mut leg, &mut solo, &path);
        for w in path.windows(2) {
            let (u, _, dep) = w[0];
            let (v, arr, _) = w[1];
            plan.segments.push(Segment {
                from: planner.nodes[u as usize].clone(),
                to: planner.nodes[v as usize].clone(),
                depart: dep,
                steps: arr - dep,
            });
        }
        let arrive = path.last().map_or(at.1, |w| w.1);
        // The step at which the simulator registers the target: the first iteration from
        // k0 whose arm_2 state after the move is within REACHED_M of it.
        let goal_xyz = nalgebra::Vector3::from(scenario.arm2_targets[i].0);
        let mut reached = None;
        for k in k0..=arrive {
            plan.at(f64::from(k + 1), &mut q2);
            ee_ctx.set_configuration(&[&q1, &q2]);
            let ee = ee_ctx.link_poses(ADAPTIVE)[scene.arms[ADAPTIVE].end_link.0]
                .translation
                .vector;
            if (ee - goal_xyz).norm() <= REACHED_M {
                reached = Some(k);
                break;
            }
        }
        let Some(kr) = reached else {
            let e = planner.expansions;
            return done(
                plan,
                i,
                Some(false),
                None,
                Some(format!("target {i}: the plan does not reach it")),
                e,
            );
        };
        // arm_1 moves on with arm_2's sequence: advance it to the next leg's first step.
        for k in k0..=kr {
            motion.step(&mut q1, k as usize, i, None);
        }
        k0 = kr + 1;
        at = (goal, arrive);
    }
    let e = planner.expansions;
    let legs = goals.len();
    done(plan, legs, Some(true), Some(f64::from(k0) * dt), None, e)
}

/// Plays a certificate's plan in the simulator: the omniscient bound as a method.
#[derive(Debug)]
pub struct OmniscientController {
    plan: TimedPlan,
    stats: ControllerStats,
    buf: Vec<f64>,
}

impl OmniscientController {
    /// The controller of `certificate` (its compute time counts as planning time).
    pub fn new(certificate: &Certificate) -> Self {
        Self {
            plan: certificate.plan.clone(),
            stats: ControllerStats {
                plans: certificate.legs,
                plan_ns: (certificate.compute_s * 1e9) as u64,
                ..ControllerStats::default()
            },
            buf: Vec::new(),
        }
    }
}

impl Controller for OmniscientController {
    fn name(&self) -> String {
        "omniscient".into()
    }

    fn step(&mut self, obs: &Observation) -> Vec<f64> {
        let k = (obs.t / self.plan.dt).round();
        self.plan.at(k + 1.0, &mut self.buf);
        self.buf.clone()
    }

    fn stats(&self) -> ControllerStats {
        self.stats.clone()
    }
}
