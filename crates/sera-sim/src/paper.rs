//! The paper's SERA controller, faithfully (method `sera-paper`): the reactive roadmap
//! controller sera's own ([`crate::controller`]) grew out of. The seam it plugs into is
//! [`crate::control`], its settings [`crate::settings`] (it runs with none of sera's flags).
//!
//! # The paper's controller
//! It follows a roadmap path node by node. Every echo of a proximity sensor becomes an
//! obstacle point `p = sensor origin + range · axis` (arm_2 knows its own pose), unless the
//! known geometry explains it (the same sensor, run on a model of arm_2 alone and the table,
//! expects that range within 3σ + 1 cm). Points are remembered for `memory_s`, each with the
//! approach speed `v_h` of what it belongs to: the least-squares rate at which the last
//! echoes of that sensor came nearer, less the speed at which the sensor itself moved along
//! its axis (at least three echoes within 0.25 s; `other_speed_m_s` before that).
//!
//! **Safety distance** (speed and separation monitoring after ISO/TS 15066):
//!
//! `S = v_h (T_r + T_s) + v_r T_r + v_r T_s / 2 + Z_d + C`
//!
//! with `T_r` the reaction time (sensor period + control step), `T_s` arm_2's stopping time
//! from the speed it moves at (its fastest joint's rate / `joint_accel`, so a slow arm
//! stops sooner), `v_r` arm_2's largest point speed (lever-arm bound of its links × joint
//! rates), `v_r T_s / 2` its stopping distance under constant deceleration,
//! `Z_d = 3σ + r tan(half cone angle)` the uncertainty of a point seen at range `r` (range
//! noise and the cone's lateral spread) and `C = margin_m`.
//!
//! It is enforced in two places:
//! - **speed**: each step the controller picks the largest `v_r` for which every
//!   remembered point keeps `S` from arm_2's current links, and scales the step toward the
//!   next node to it (motions that increase the distance to the constraining points are not
//!   slowed). When no `v_r > 0` satisfies it the arm stops (a protective stop);
//! - **path**: a node ahead is *threatened* when it would come within `S(v_r = 0)` of a
//!   point (where the arm could still be standing when the other arrives). Threatened
//!   nodes are skipped: the path is repaired locally, else searched again from where the
//!   arm is, first with `prefer_m` of extra room, then without. Never closer than now: a
//!   point already nearer than its `S` only blocks nodes nearer still, so the arm can
//!   always move away.
//! - **evasion**: stopped while something approaches, the arm moves to the nearby roadmap
//!   node (joint distance ≤ `evade_radius_rad`, straight motion free of table and itself)
//!   that is farthest from the sensed points, then replans from there.

use std::time::Instant;

use nalgebra::Point3;
use sera_graph::roadmap::distance;
use sera_graph::threat::{LazyClass, NodeSpheres};
use sera_graph::{Planner, Repair, Roadmap};
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};

use crate::control::{Controller, ControllerStats, Observation, Telemetry};
use crate::perception::Perception;
use crate::settings::SeraSettings;
use sera_sensors::{Sensor, SensorSite};

/// An admissible, consistent A* heuristic toward node `g` from the exact distance field of
/// a landmark node (the target's first goal node): by the triangle inequality the distance
/// from `i` to `g` is at least `|field[i] − field[g]|`, and at least their joint-space
/// distance (edges weigh joint-space lengths). Blocking nodes only lengthens paths, so
/// both bounds stay valid while threats come and go — and a re-attached goal node needs no
/// new field.
fn landmark_heuristic<'f>(
    field: &'f [f64],
    roadmap: &'f Roadmap,
    g: u32,
) -> impl Fn(usize) -> f64 + 'f {
    let fg = field.get(g as usize).copied().unwrap_or(0.0);
    let qg = &roadmap.nodes[g as usize].q;
    move |i: usize| {
        let lm = field.get(i).map_or(0.0, |f| (f - fg).abs());
        let lm = if lm.is_finite() { lm } else { 0.0 };
        lm.max(distance(&roadmap.nodes[i].q, qg))
    }
}

/// The paper's reactive roadmap controller.
#[derive(Debug)]
pub struct PaperController<'a> {
    planner: Planner<'a>,
    roadmap: &'a Roadmap,
    spheres: NodeSpheres,
    perception: Perception,
    settings: SeraSettings,
    path: Vec<u32>,
    next: usize,
    /// The exact distance field of the target's first goal node (the landmark of
    /// [`landmark_heuristic`]).
    field: Vec<f64>,
    goal: Vec<f64>,
    goal_node: Option<u32>,
    target_index: usize,
    stats: ControllerStats,
    telemetry: Telemetry,
    /// No usable path: retry at this time.
    retry_at: Option<f64>,
    evading: bool,
    /// The path came from a weighted (bounded-suboptimal) search: improve it with an exact
    /// one in the next quiet control cycle.
    refine: bool,
    /// Expansions the next reactive search may spend (see [`SeraSettings::search_budget`]).
    budget: usize,
    /// Time of the current step.
    now: f64,
}

/// What a plan came to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Planned {
    /// A path.
    Found,
    /// None avoids the threats now.
    NoPath,
}

impl<'a> PaperController<'a> {
    /// A controller for arm_2 on `roadmap` with `sites`.
    ///
    /// # Errors
    /// When the roadmap's arm is not in the scene.
    pub fn new(
        scene: &Scene,
        roadmap: &'a Roadmap,
        sites: Vec<SensorSite>,
        model: Sensor,
        settings: SeraSettings,
    ) -> Result<Self, crate::SimError> {
        let planner = Planner::new(roadmap, scene)?;
        let spheres = NodeSpheres::new(scene, roadmap);
        let perception = Perception::new(scene, roadmap.arm, sites, model)?;
        let budget = settings.search_budget;
        Ok(Self {
            planner,
            roadmap,
            spheres,
            perception,
            settings,
            path: Vec::new(),
            next: 0,
            field: Vec::new(),
            goal: Vec::new(),
            goal_node: None,
            target_index: usize::MAX,
            stats: ControllerStats::default(),
            telemetry: Telemetry::default(),
            retry_at: None,
            evading: false,
            refine: false,
            budget,
            now: 0.0,
        })
    }

    /// The roadmap's nodes classified lazily against `points`: hard within `S` (radii capped
    /// at the arm's `current` distances), soft within `S + prefer_m`.
    fn threats<'p>(&'p self, points: &'p [Point3<f64>], current: &[f64]) -> LazyClass<'p> {
        LazyClass::new(
            &self.spheres,
            points,
            self.radii(current, 0.0),
            self.radii(current, self.settings.prefer_m),
            self.roadmap.nodes.len(),
        )
    }

    /// Per-point node radii (see [`Perception::radii`]).
    fn radii(&self, current: &[f64], extra: f64) -> Vec<f64> {
        self.perception
            .radii(&self.settings.separation, current, extra, self.now)
    }

    /// Plans from `q` to the current goal around the remembered points: the goal's node
    /// (kept while it is free; re-attached otherwise, with a new distance-to-goal field),
    /// the node nearest to `q` reachable by a free straight motion, and A* between them
    /// guided by the field, every node tested lazily — first with `prefer_m` of extra room.
    /// A target's first plan is exact (`weight` 1); retries use the repair's weight.
    fn plan_from(&mut self, q: &[f64], current: &[f64], weight: f64) -> Planned {
        let t0 = Instant::now();
        let points: Vec<Point3<f64>> = self.perception.points();
        let n = self.roadmap.nodes.len();
        let mut found = None;
        // Hard: within S. Soft: within S + prefer_m, a penalty per node.
        // (Not `self.threats`: the goal's fields are borrowed mutably below.)
        let class = LazyClass::new(
            &self.spheres,
            &points,
            self.radii(current, 0.0),
            self.radii(current, self.settings.prefer_m),
            n,
        );
        let blocked = |i: usize| class.blocked(i);
        let cramped = |i: usize| class.cramped(i);
        if let Some(g) = Self::goal_with(
            &self.planner,
            &self.goal,
            &mut self.goal_node,
            &mut self.field,
            &blocked,
        ) {
            if let Some(from) = self.start_node(q, &blocked) {
                let h = landmark_heuristic(&self.field, self.roadmap, g);
                let penalty = self.settings.prefer_penalty_rad;
                let cost = |i: usize| if cramped(i) { penalty } else { 0.0 };
                found = self
                    .planner
                    .search_weighted(
                        from,
                        g,
                        &blocked,
                        &cost,
                        &h,
                        weight,
                        if weight > 1.0 {
                            self.budget
                        } else {
                            usize::MAX
                        },
                    )
                    .map(|(_, p)| p);
            }
        }
        self.stats.plans += 1;
        self.planned(found, weight, t0)
    }

    /// Takes up a search's path (or none), counting its compute time from `t0`.
    fn planned(&mut self, found: Option<Vec<u32>>, weight: f64, t0: Instant) -> Planned {
        let ok = found.is_some();
        if let Some(p) = found {
            self.path = p;
            self.next = 0;
            self.refine = weight > 1.0;
        }
        if weight > 1.0 {
            self.spent(ok);
        }
        let dt = t0.elapsed().as_nanos() as u64;
        self.stats.plan_ns += dt;
        if ok && self.stats.plans > self.target_index + 1 {
            // Not the first plan of this target: a replan from where the arm is.
            self.stats.replans += 1;
            self.stats.replan_ns.push(dt);
        }
        if ok {
            Planned::Found
        } else {
            Planned::NoPath
        }
    }

    /// The goal's node: the one attached before while it is free, else the nearest free one
    /// a straight motion reaches; and the target's distance field, from the first goal node
    /// (a landmark: a re-attached goal needs none, see [`landmark_heuristic`]).
    /// (Fields passed one by one: the caller's `blocked` borrows the spheres.)
    fn goal_with(
        planner: &Planner,
        goal: &[f64],
        goal_node: &mut Option<u32>,
        field: &mut Vec<f64>,
        blocked: &dyn Fn(usize) -> bool,
    ) -> Option<u32> {
        let g = match *goal_node {
            Some(g) if !blocked(g as usize) => g,
            _ => planner.attach_with(goal, blocked)?,
        };
        if field.is_empty() {
            *field = planner.distance_field(g);
        }
        *goal_node = Some(g);
        Some(g)
    }

    /// [`Self::plan_from`], and when it finds no path, a retry one sensor period after `t`.
    fn plan_or_retry(&mut self, q: &[f64], current: &[f64], weight: f64, t: f64) {
        let r = self.plan_from(q, current, weight);
        self.after_plan(r, t);
    }

    /// Where a plan leaves the retry time: none when it found a path, a sensor period on
    /// when no path exists.
    fn after_plan(&mut self, r: Planned, t: f64) {
        self.retry_at = match r {
            Planned::Found => None,
            Planned::NoPath => Some(t + self.perception.model().period_s()),
        };
    }

    /// Where a search from the arm at `q` starts: the node it last passed when that is free
    /// (no new check needed), else the nearest free node a straight motion reaches.
    fn start_node(&self, q: &[f64], blocked: &dyn Fn(usize) -> bool) -> Option<u32> {
        match self.anchor() {
            Some(a) if !blocked(a as usize) => Some(a),
            _ => self.planner.attach_with(q, blocked),
        }
    }

    /// The node the arm last passed on its path, while it is on the (checked) edge from it
    /// to the next: moving back to it needs no new check.
    fn anchor(&self) -> Option<u32> {
        (self.next > 0 && !self.evading)
            .then(|| self.path.get(self.next - 1).copied())
            .flatten()
    }

    /// Checks the path ahead against the memory and repairs or replans it. `false` when
    /// no path avoids the threats now.
    fn check_path(&mut self, q: &[f64], current: &[f64]) -> bool {
        if self.next >= self.path.len() || self.perception.memory().is_empty() {
            return true;
        }
        let points: Vec<Point3<f64>> = self.perception.points();
        let t0 = Instant::now();
        let must = self.threats(&points, current);
        let ahead = self.path[self.next..].to_vec();
        let blocked = |i: usize| must.blocked(i);
        if !ahead.iter().any(|&i| blocked(i as usize)) {
            return true;
        }
        let goal_node = *ahead.last().unwrap_or(&0);
        let penalty = self.settings.prefer_penalty_rad;
        let cost = |i: usize| if must.cramped(i) { penalty } else { 0.0 };
        let h = landmark_heuristic(&self.field, self.roadmap, goal_node);
        // The paper's repair (drop the threatened nodes, bridge the gap locally), else a
        // full search from the node the arm heads for …
        let repair = Repair {
            max_expansions: self.budget,
            ..self.settings.repair
        };
        let mut found = self
            .planner
            .repair(&ahead, &blocked, &cost, &h, repair)
            .map(|(p, _)| p);
        if found.is_none() && blocked(ahead[0] as usize) {
            // … or, when that node is threatened itself, from where the arm is.
            found = self.start_node(q, &blocked).and_then(|from| {
                self.planner
                    .search_weighted(
                        from,
                        goal_node,
                        &blocked,
                        &cost,
                        &h,
                        self.settings.repair.weight,
                        self.budget,
                    )
                    .map(|(_, p)| p)
            });
        }
        self.stats.blocked_nodes = must.tested.get();
        drop(h);
        self.spent(found.is_some());
        let dt = t0.elapsed().as_nanos() as u64;
        self.stats.plan_ns += dt;
        match found {
            Some(p) => {
                self.path = p;
                self.next = 0;
                self.refine = self.settings.repair.weight > 1.0;
                self.stats.replans += 1;
                self.stats.replan_ns.push(dt);
                true
            }
            None => false,
        }
    }

    /// Updates the reactive search budget after a search: reset on success, doubled on
    /// failure (unbounded from 64× the base on).
    fn spent(&mut self, found: bool) {
        let base = self.settings.search_budget;
        self.budget = if found || base == 0 {
            base
        } else if self.budget >= base.saturating_mul(64) {
            usize::MAX
        } else {
            self.budget.saturating_mul(2)
        };
    }

    /// Replaces the rest of a weighted replan's path by the best path from the node the arm
    /// heads for (exact A*, same hard and soft classes), when that is cheaper. Run a control
    /// cycle after the replan, so the arm is already moving on the first valid path: the
    /// replan's latency is the weighted search's, the path's quality the exact one's.
    fn refine_path(&mut self, current: &[f64]) {
        self.refine = false;
        // From the node the arm left (it is on the checked edge from it), so the exact path
        // may also change the first step.
        let k = self.next.saturating_sub(1);
        let (Some(&from), Some(&goal)) = (self.path.get(k), self.path.last()) else {
            return;
        };
        let t0 = Instant::now();
        let points: Vec<Point3<f64>> = self.perception.points();
        let class = self.threats(&points, current);
        let penalty = self.settings.prefer_penalty_rad;
        let cost = |i: usize| if class.cramped(i) { penalty } else { 0.0 };
        let blocked = |i: usize| class.blocked(i);
        let h = landmark_heuristic(&self.field, self.roadmap, goal);
        let now_cost: f64 = self.path[k..]
            .windows(2)
            .map(|w| {
                let (a, b) = (w[0] as usize, w[1] as usize);
                distance(&self.roadmap.nodes[a].q, &self.roadmap.nodes[b].q) + cost(b)
            })
            .sum();
        if let Some((c, p)) = self.planner.search_weighted(
            from,
            goal,
            &blocked,
            &cost,
            &h,
            1.0,
            4 * self.settings.search_budget,
        ) {
            if c + 1e-9 < now_cost {
                let ahead = self.path.get(self.next).copied();
                self.path.truncate(k);
                self.path.extend(p);
                // Keep heading on when the new path goes the same way, else turn back to
                // the node left (a few millimetres behind).
                self.next = if self.next > k && self.path.get(k + 1).copied() == ahead {
                    k + 1
                } else {
                    k
                };
            }
        }
        self.stats.plan_ns += t0.elapsed().as_nanos() as u64;
    }

    /// Starts an evasive motion to node `e` (a one-node path, no retry or search pending);
    /// returns its configuration, the setpoint.
    fn evade_to(&mut self, e: u32) -> Vec<f64> {
        self.stats.evasions += 1;
        self.path = vec![e];
        self.next = 0;
        self.evading = true;
        self.retry_at = None;
        self.roadmap.nodes[e as usize].q.clone()
    }

    /// A nearby node farther from the sensed points, reachable by a free straight motion.
    fn evasive_node(&self, q: &[f64], now: f64) -> Option<u32> {
        let points: Vec<Point3<f64>> = self.perception.points();
        let mut cands: Vec<(f64, usize)> = self
            .roadmap
            .nodes
            .iter()
            .enumerate()
            .filter(|(_, nd)| distance(&nd.q, q) <= self.settings.evade_radius_rad)
            .map(|(i, _)| (self.spheres.clearance(i, &points), i))
            .filter(|&(c, _)| c > now + 0.05)
            .collect();
        cands.sort_by(|a, b| b.0.total_cmp(&a.0));
        let known = self.perception.known();
        let mut ctx = QueryContext::new(&known);
        let settings = SweptSettings::default();
        cands
            .into_iter()
            .take(8)
            .find(|&(_, i)| {
                ctx.swept_check(&[q], &[&self.roadmap.nodes[i].q], PairMask::ALL, &settings)
                    .is_free()
            })
            .map(|(_, i)| i as u32)
    }
}

impl Controller for PaperController<'_> {
    fn name(&self) -> String {
        if self.settings.separation.blind {
            "sera-paper (blind ablation)".into()
        } else {
            "sera-paper".into()
        }
    }

    fn step(&mut self, obs: &Observation) -> Vec<f64> {
        self.now = obs.t;
        self.perception.sense(obs, &self.settings.separation);
        let known = self.perception.known();
        let mut ctx = QueryContext::new(&known);
        let current = self.perception.distances(&mut ctx, obs.q);
        if obs.target_index != self.target_index {
            self.target_index = obs.target_index;
            self.goal = obs.target.to_vec();
            self.goal_node = None;
            self.field.clear();
            self.path.clear();
            self.evading = false;
            self.plan_or_retry(obs.q, &current, 1.0, obs.t);
            self.perception.dirty = false;
        } else if let Some(t) = self.retry_at {
            if obs.t + 1e-9 >= t {
                self.plan_or_retry(obs.q, &current, self.settings.repair.weight, obs.t);
                self.perception.dirty = false;
            }
        }
        // Threats ahead on the path: repair it (only when the memory changed).
        if self.retry_at.is_none() && self.perception.dirty && !self.evading {
            self.perception.dirty = false;
            if !self.check_path(obs.q, &current) {
                self.retry_at = Some(obs.t + self.perception.model().period_s());
            }
        } else if self.refine && self.retry_at.is_none() && !self.evading {
            // A cycle after the weighted search, not in the same one.
            self.refine_path(&current);
        }
        // Where to head: the evasive node, the next node, or the goal.
        let mut target = None;
        while self.next < self.path.len() {
            let nq = &self.roadmap.nodes[self.path[self.next] as usize].q;
            if distance(nq, obs.q) < 1e-3 {
                self.next += 1;
                if self.evading {
                    // Arrived where it evaded to: plan on from here.
                    self.evading = false;
                    self.retry_at = Some(obs.t);
                }
            } else {
                target = Some(nq.clone());
                break;
            }
        }
        let target = match (target, self.retry_at) {
            (Some(t), _) => t,
            (None, None) => self.goal.clone(),
            (None, Some(_)) => obs.q.to_vec(),
        };
        // Speed and separation: the largest point speed every remembered point allows.
        let g = self.perception.govern(
            &self.settings.separation,
            &mut ctx,
            obs.q,
            &target,
            &current,
            obs.t,
        );
        let (stopped, approached, min_d) = (g.stopped, g.approached, g.min_distance_m);
        if stopped && !self.telemetry.stopped {
            self.stats.stops += 1;
        }
        let mut setpoint = g.setpoint;
        if stopped && approached && self.settings.evade && !self.evading {
            if let Some(e) = self.evasive_node(obs.q, min_d) {
                setpoint = self.evade_to(e);
            }
        }
        self.telemetry = Telemetry {
            sensed_distance_m: min_d,
            safety_m: g.safety_m,
            speed_scale: g.scale,
            stopped,
            evading: self.evading,
            ..Telemetry::default()
        };
        setpoint
    }

    fn stats(&self) -> ControllerStats {
        self.stats.clone()
    }

    fn path(&self) -> Vec<u32> {
        self.path.clone()
    }

    fn obstacles(&self) -> Vec<[f64; 3]> {
        self.perception
            .memory()
            .iter()
            .map(|o| [o.p.x, o.p.y, o.p.z])
            .collect()
    }

    fn telemetry(&self) -> Telemetry {
        self.telemetry.clone()
    }
}
