//! The Dynamic RRT* baseline (after Connell & La, "Dynamic path planning and replanning for
//! mobile robots using RRT*", 2017), for arm_2's joint space, through the same
//! [`Controller`] seam, the same [`Perception`] and the same speed-and-separation governor
//! as SERA.
//!
//! The tree is rooted at the **goal** and grows toward the arm: RRT* with a steering step,
//! a bias toward the arm's own configuration, the cheapest free parent among the `k`
//! nearest nodes and rewiring of those neighbours through the new node. A node or edge is
//! free when the arm there (sampled every 0.05 rad along an edge) is free of the table and
//! of itself (swept check) and keeps each remembered obstacle point's radius (the same
//! radii SERA's roadmap nodes keep). The path is the arm's configuration → the node it
//! connects to → parents → the goal.
//!
//! When new sensed points invalidate the path, the tree is **repaired, not rebuilt**: the
//! threatened nodes are removed, the subtrees below them and below cut edges become orphans
//! (infinite cost), and growth resumes — new nodes re-adopt orphans by rewiring, and the
//! arm reconnects to the repaired tree. Growth runs in slices of `iterations_per_step`
//! per control step while the arm holds, so compute time is spent (and counted in T) the
//! way a real controller would.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_graph::roadmap::distance;
use sera_scene::{QueryContext, Scene};
use sera_sensors::{Sensor, SensorSite};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;

use sera_sim::perception::Perception;
use sera_sim::{Controller, ControllerStats, Observation, Separation, SimError, Telemetry};

use crate::follower::WaypointFollower;

/// Parameters of the Dynamic RRT* baseline; `Default` = sera's values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DrrtSettings {
    /// Steering step (rad, joint-space Euclidean).
    pub step_rad: f64,
    /// Neighbours considered for the parent choice and rewiring.
    pub neighbours: usize,
    /// Probability of sampling the arm's own configuration (the tree grows toward it).
    pub robot_bias: f64,
    /// Most nodes in the tree.
    pub max_nodes: usize,
    /// Iterations after the first connection, to improve the path by rewiring.
    pub extra_iterations: usize,
    /// Most iterations of the first plan before the arm starts holding and growing in slices.
    pub initial_iterations: usize,
    /// Growth iterations per control step while no valid path exists.
    pub iterations_per_step: usize,
    /// Seed of the sampler (mixed with the target index).
    pub seed: u64,
}

impl Default for DrrtSettings {
    fn default() -> Self {
        Self {
            step_rad: 0.3,
            neighbours: 10,
            robot_bias: 0.1,
            max_nodes: 4000,
            extra_iterations: 300,
            initial_iterations: 4000,
            iterations_per_step: 60,
            seed: 0,
        }
    }
}

/// How long a protective stop may last before the node ahead counts as blocked (s).
const STUCK_S: f64 = 0.5;

#[derive(Debug, Clone)]
struct TreeNode {
    q: Vec<f64>,
    parent: Option<u32>,
    children: Vec<u32>,
    /// Cost to the root (infinite for orphans).
    cost: f64,
    dead: bool,
}

/// The Dynamic RRT* controller.
#[derive(Debug)]
pub struct DynamicRrtStar {
    perception: Perception,
    settings: Separation,
    rrt: DrrtSettings,
    limits: Vec<(f64, f64)>,
    known: Arc<Scene>,
    nodes: Vec<TreeNode>,
    rng: ChaCha8Rng,
    target_index: usize,
    /// The node the arm connects to, and the connection's total cost.
    attach: Option<(u32, f64)>,
    /// The tree node of each path waypoint after the first (the arm's configuration).
    path_ids: Vec<u32>,
    /// Iterations since the first connection.
    since_connect: usize,
    stats: ControllerStats,
    /// The path being followed.
    follow: WaypointFollower,
    now: f64,
    repairing: Option<Instant>,
    /// Removed nodes.
    dead: usize,
}

impl DynamicRrtStar {
    /// A Dynamic RRT* controller of `arm` with `sites`.
    ///
    /// # Errors
    /// When the arm is not in the scene.
    pub fn new(
        scene: &Scene,
        arm: usize,
        sites: Vec<SensorSite>,
        model: Sensor,
        settings: Separation,
        rrt: DrrtSettings,
    ) -> Result<Self, SimError> {
        let a = scene.arms.get(arm).ok_or(SimError::NoArm {
            arm,
            arms: scene.arms.len(),
        })?;
        let limits = a.robot.dof_limits();
        let perception = Perception::new(scene, arm, sites, model)?;
        let known = perception.known();
        let rng = ChaCha8Rng::seed_from_u64(rrt.seed);
        Ok(Self {
            perception,
            settings,
            rrt,
            limits,
            known,
            nodes: Vec::new(),
            rng,
            target_index: usize::MAX,
            attach: None,
            path_ids: Vec::new(),
            since_connect: 0,
            stats: ControllerStats::default(),
            follow: WaypointFollower::default(),
            now: 0.0,
            repairing: None,
            dead: 0,
        })
    }

    /// Nodes in the tree that are alive (for tests and reports).
    pub fn tree_size(&self) -> usize {
        self.nodes.iter().filter(|n| !n.dead).count()
    }

    /// The radii an edge to node `i` keeps: none for edges into the root (the goal), whose
    /// last approach only the governor watches — as SERA's final segment from its last
    /// roadmap node to the goal.
    fn edge_radii(i: usize, radii: &[f64]) -> &[f64] {
        if i == 0 {
            &[]
        } else {
            radii
        }
    }

    fn state_ok(&self, ctx: &mut QueryContext, q: &[f64], radii: &[f64]) -> bool {
        self.perception.config_free(ctx, q, radii)
    }

    fn edge_ok(&self, ctx: &mut QueryContext, a: &[f64], b: &[f64], radii: &[f64]) -> bool {
        self.perception.motion_free(ctx, a, b, radii)
    }

    fn reset(&mut self, goal: &[f64], index: usize) {
        self.follow.goal = goal.to_vec();
        self.nodes = vec![TreeNode {
            q: goal.to_vec(),
            parent: None,
            children: Vec::new(),
            cost: 0.0,
            dead: false,
        }];
        self.rng = ChaCha8Rng::seed_from_u64(self.rrt.seed ^ (index as u64).wrapping_mul(0x9e37));
        self.attach = None;
        self.follow.path.clear();
        self.path_ids.clear();
        self.follow.next = 0;
        self.since_connect = 0;
        self.dead = 0;
    }

    /// Sets the cost of `i`'s subtree from its parent's (infinite below an orphan).
    fn propagate(&mut self, i: u32) {
        let mut stack = vec![i];
        while let Some(n) = stack.pop() {
            let cost = match self.nodes[n as usize].parent {
                Some(p) => {
                    self.nodes[p as usize].cost
                        + distance(&self.nodes[p as usize].q, &self.nodes[n as usize].q)
                }
                None if n == 0 => 0.0,
                None => f64::INFINITY,
            };
            self.nodes[n as usize].cost = cost;
            stack.extend(self.nodes[n as usize].children.iter().copied());
        }
    }

    fn set_parent(&mut self, child: u32, parent: Option<u32>) {
        if let Some(old) = self.nodes[child as usize].parent {
            self.nodes[old as usize].children.retain(|&c| c != child);
        }
        self.nodes[child as usize].parent = parent;
        if let Some(p) = parent {
            self.nodes[p as usize].children.push(child);
        }
        self.propagate(child);
    }

    /// One RRT* iteration toward the arm at `q_arm`.
    fn grow(&mut self, ctx: &mut QueryContext, q_arm: &[f64], radii: &[f64]) {
        // Repairs may grow past the cap by half (the arm must reconnect).
        let cap = if self.attach.is_none() {
            self.rrt.max_nodes + self.rrt.max_nodes / 2
        } else {
            self.rrt.max_nodes
        };
        if self.nodes.len() - self.dead >= cap {
            return;
        }
        let sample: Vec<f64> = if self.rng.random::<f64>() < self.rrt.robot_bias {
            q_arm.to_vec()
        } else {
            self.limits
                .iter()
                .map(|&(lo, hi)| self.rng.random_range(lo..=hi))
                .collect()
        };
        // Nearest live, rooted node.
        let Some((near, d)) = self
            .nodes
            .iter()
            .enumerate()
            .filter(|(_, n)| !n.dead && n.cost.is_finite())
            .map(|(i, n)| (i, distance(&n.q, &sample)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
        else {
            return;
        };
        let s = (self.rrt.step_rad / d.max(1e-12)).min(1.0);
        let q_new: Vec<f64> = self.nodes[near]
            .q
            .iter()
            .zip(&sample)
            .map(|(a, b)| a + s * (b - a))
            .collect();
        if !self.state_ok(ctx, &q_new, radii) {
            return;
        }
        // The k nearest live nodes (rooted or orphaned).
        let mut nb: Vec<(f64, usize)> = self
            .nodes
            .iter()
            .enumerate()
            .filter(|(_, n)| !n.dead)
            .map(|(i, n)| (distance(&n.q, &q_new), i))
            .filter(|&(d, _)| d <= 2.0 * self.rrt.step_rad)
            .collect();
        nb.sort_by(|a, b| a.0.total_cmp(&b.0));
        nb.truncate(self.rrt.neighbours);
        // The cheapest free parent among the rooted ones.
        let mut parents: Vec<(f64, usize)> = nb
            .iter()
            .filter(|&&(_, i)| self.nodes[i].cost.is_finite())
            .map(|&(d, i)| (self.nodes[i].cost + d, i))
            .collect();
        parents.sort_by(|a, b| a.0.total_cmp(&b.0));
        let Some(&(_, parent)) = parents.iter().find(|&&(_, i)| {
            let qi = self.nodes[i].q.clone();
            self.edge_ok(ctx, &qi, &q_new, Self::edge_radii(i, radii))
        }) else {
            return;
        };
        let id = self.nodes.len() as u32;
        self.nodes.push(TreeNode {
            q: q_new.clone(),
            parent: None,
            children: Vec::new(),
            cost: f64::INFINITY,
            dead: false,
        });
        self.set_parent(id, Some(parent as u32));
        // Rewire: neighbours (orphans too) that are cheaper through the new node.
        let c_new = self.nodes[id as usize].cost;
        for &(d, i) in &nb {
            if i == parent || c_new + d >= self.nodes[i].cost {
                continue;
            }
            // Never below one's own subtree.
            let mut a = Some(id);
            let mut cycle = false;
            while let Some(x) = a {
                if x as usize == i {
                    cycle = true;
                    break;
                }
                a = self.nodes[x as usize].parent;
            }
            if cycle {
                continue;
            }
            let qi = self.nodes[i].q.clone();
            if self.state_ok(ctx, &qi, radii)
                && self.edge_ok(ctx, &q_new, &qi, Self::edge_radii(i, radii))
            {
                self.set_parent(i as u32, Some(id));
            }
        }
        // Can the arm connect here?
        let d_arm = distance(&q_new, q_arm);
        if d_arm <= self.rrt.step_rad {
            let total = self.nodes[id as usize].cost + d_arm;
            if self.attach.is_none_or(|(_, c)| total < c) && self.edge_ok(ctx, q_arm, &q_new, radii)
            {
                self.attach = Some((id, total));
            }
        }
    }

    /// Removes node `i`; its children become orphans.
    fn kill(&mut self, i: u32) {
        if self.nodes[i as usize].dead {
            return;
        }
        self.dead += 1;
        self.nodes[i as usize].dead = true;
        let children = std::mem::take(&mut self.nodes[i as usize].children);
        for c in children {
            self.nodes[c as usize].parent = None;
            self.propagate(c);
        }
        if let Some(p) = self.nodes[i as usize].parent.take() {
            self.nodes[p as usize].children.retain(|&c| c != i);
        }
    }

    /// Re-adopts orphans: up to `budget` of them (nearest to the arm first) try to join a
    /// rooted neighbour by a free edge; each success re-roots its whole subtree.
    fn readopt(&mut self, ctx: &mut QueryContext, q_arm: &[f64], radii: &[f64], budget: usize) {
        let mut orphans: Vec<(f64, usize)> = self
            .nodes
            .iter()
            .enumerate()
            .filter(|(_, n)| !n.dead && !n.cost.is_finite())
            .map(|(i, n)| (distance(&n.q, q_arm), i))
            .collect();
        orphans.sort_by(|a, b| a.0.total_cmp(&b.0));
        for &(_, o) in orphans.iter().take(budget) {
            if self.nodes[o].cost.is_finite() {
                continue; // re-rooted with an ancestor meanwhile
            }
            let qo = self.nodes[o].q.clone();
            let mut nb: Vec<(f64, usize)> = self
                .nodes
                .iter()
                .enumerate()
                .filter(|(_, n)| !n.dead && n.cost.is_finite())
                .map(|(i, n)| (distance(&n.q, &qo), i))
                .filter(|&(d, _)| d <= 2.0 * self.rrt.step_rad)
                .map(|(d, i)| (d + self.nodes[i].cost, i))
                .collect();
            nb.sort_by(|a, b| a.0.total_cmp(&b.0));
            if !self.state_ok(ctx, &qo, radii) {
                continue;
            }
            for &(_, p) in nb.iter().take(self.rrt.neighbours) {
                let qp = self.nodes[p].q.clone();
                if self.edge_ok(ctx, &qp, &qo, Self::edge_radii(p, radii)) {
                    self.set_parent(o as u32, Some(p as u32));
                    break;
                }
            }
        }
    }

    /// Reconnects the arm to the tree as it is: the cheapest of the rooted nodes within
    /// `3 × step` reachable by a free straight motion.
    fn reconnect(&mut self, ctx: &mut QueryContext, q_arm: &[f64], radii: &[f64]) {
        let mut c: Vec<(f64, f64, usize)> = self
            .nodes
            .iter()
            .enumerate()
            .filter(|(_, n)| !n.dead && n.cost.is_finite())
            .map(|(i, n)| (distance(&n.q, q_arm), n.cost, i))
            .filter(|&(d, _, _)| d <= 3.0 * self.rrt.step_rad)
            .collect();
        c.sort_by(|a, b| (a.0 + a.1).total_cmp(&(b.0 + b.1)));
        for &(d, cost, i) in c.iter().take(2 * self.rrt.neighbours) {
            let qi = self.nodes[i].q.clone();
            if self.edge_ok(ctx, q_arm, &qi, Self::edge_radii(i, radii)) {
                self.attach = Some((i as u32, cost + d));
                return;
            }
        }
    }

    /// The path from the attached node to the root, if it is rooted.
    fn extract(&self, q_arm: &[f64]) -> Option<(Vec<Vec<f64>>, Vec<u32>)> {
        let (a, _) = self.attach?;
        let mut out = vec![q_arm.to_vec()];
        let mut ids = Vec::new();
        let mut n = Some(a);
        let mut guard = 0;
        while let Some(i) = n {
            let node = &self.nodes[i as usize];
            if node.dead || !node.cost.is_finite() {
                return None;
            }
            out.push(node.q.clone());
            ids.push(i);
            n = node.parent;
            guard += 1;
            if guard > self.nodes.len() {
                return None;
            }
        }
        Some((out, ids))
    }

    /// Checks the path (nodes from `next` on, and the edges between) against the memory;
    /// removes threatened nodes and cuts blocked edges. `true` when the path is intact.
    fn validate(
        &mut self,
        ctx: &mut QueryContext,
        q_arm: &[f64],
        chain: &[u32],
        radii: &[f64],
    ) -> bool {
        let mut prev = q_arm.to_vec();
        let mut intact = true;
        for (k, &i) in chain.iter().enumerate() {
            let qi = self.nodes[i as usize].q.clone();
            if i != 0 && !self.state_ok(ctx, &qi, radii) {
                // A threatened node: removed, its subtree orphaned.
                self.kill(i);
                intact = false;
                break;
            }
            if !self.edge_ok(ctx, &prev, &qi, Self::edge_radii(i as usize, radii)) {
                // A blocked edge: cut it (the part below becomes an orphan).
                if k > 0 && self.nodes[chain[k - 1] as usize].parent == Some(i) {
                    self.set_parent(chain[k - 1], None);
                }
                intact = false;
                break;
            }
            prev = qi;
        }
        if !intact {
            self.attach = None;
        }
        intact
    }
}

impl Controller for DynamicRrtStar {
    fn name(&self) -> String {
        "dynamic rrt*".into()
    }

    fn step(&mut self, obs: &Observation) -> Vec<f64> {
        self.now = obs.t;
        self.perception.sense(obs, &self.settings);
        let known = self.known.clone();
        let mut ctx = QueryContext::new(&known);
        let current = self.perception.distances(&mut ctx, obs.q);
        let radii = self.perception.radii(&self.settings, &current, 0.0, obs.t);
        let t0 = Instant::now();
        let mut grew = false;
        if obs.target_index != self.target_index {
            self.target_index = obs.target_index;
            self.reset(obs.target, obs.target_index);
            self.stats.plans += 1;
            let mut it = 0;
            while it < self.rrt.initial_iterations
                && (self.attach.is_none() || self.since_connect < self.rrt.extra_iterations)
                && self.nodes.len() - self.dead < self.rrt.max_nodes
            {
                self.grow(&mut ctx, obs.q, &radii);
                if self.attach.is_some() {
                    self.since_connect += 1;
                }
                it += 1;
            }
            grew = true;
            self.perception.dirty = false;
        } else if self.perception.dirty && self.attach.is_some() {
            self.perception.dirty = false;
            // New obstacle information: is the rest of the path still free?
            let q_from = obs.q.to_vec();
            let rest: Vec<u32> = self
                .path_ids
                .get(self.follow.next.saturating_sub(1)..)
                .unwrap_or_default()
                .to_vec();
            if !rest.is_empty() && !self.validate(&mut ctx, &q_from, &rest, &radii) {
                self.repairing = Some(t0);
                self.follow.path.clear();
                self.path_ids.clear();
            }
            grew = true;
        }
        // Held still in front of what it senses for 0.5 s: the node it heads for is
        // blocked in effect (it keeps the current distance but allows no progress).
        if self
            .follow
            .stopped_since
            .is_some_and(|t| obs.t - t >= STUCK_S)
        {
            self.follow.stopped_since = None;
            if let Some(&i) = self.path_ids.get(self.follow.next.saturating_sub(1)) {
                if i != 0 {
                    self.kill(i);
                }
            }
            self.attach = None;
            self.follow.path.clear();
            self.path_ids.clear();
            self.repairing = Some(t0);
        }
        if self.attach.is_none() {
            // Repair: reconnect to the tree as it is, else grow in slices.
            if self.repairing.is_some() {
                let q_from = obs.q.to_vec();
                self.readopt(&mut ctx, &q_from, &radii, self.rrt.iterations_per_step);
                self.reconnect(&mut ctx, &q_from, &radii);
            }
            for _ in 0..self.rrt.iterations_per_step {
                if self.attach.is_some() {
                    break;
                }
                self.grow(&mut ctx, obs.q, &radii);
            }
            grew = true;
        }
        if self.follow.path.is_empty() {
            if let Some((p, ids)) = self.extract(obs.q) {
                // The new path must be free now (its older nodes were checked earlier).
                let q_from = obs.q.to_vec();
                if self.validate(&mut ctx, &q_from, &ids, &radii) {
                    self.follow.path = p;
                    self.path_ids = ids;
                    self.follow.next = 1;
                    if let Some(t) = self.repairing.take() {
                        self.stats.replans += 1;
                        self.stats.replan_ns.push(t.elapsed().as_nanos() as u64);
                    }
                }
            }
        }
        if grew {
            self.stats.plan_ns += t0.elapsed().as_nanos() as u64;
        }
        // Follow the path through the governor.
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
        let mut s = self.stats.clone();
        s.blocked_nodes = self.nodes.iter().filter(|n| n.dead).count();
        s
    }

    fn obstacles(&self) -> Vec<[f64; 3]> {
        self.perception.points_xyz()
    }

    fn telemetry(&self) -> Telemetry {
        self.follow.telemetry.clone()
    }
}
