//! The controller seam: what a planner for arm_2 sees and answers each step, and SERA's
//! reactive roadmap controller.
//!
//! # SERA's controller
//! It follows a roadmap path node by node. Every echo of a proximity sensor becomes an
//! obstacle point `p = sensor origin + range · axis` (arm_2 knows its own pose), unless the
//! known geometry explains it (the same sensor, run on a model of arm_2 alone and the table,
//! expects that range within 3σ + 1 cm). Points are remembered for `memory_s`.
//!
//! **Safety distance** (after the speed-and-separation idea of ISO/TS 15066):
//! `S = v_h (T_r + T_s) + v_r T_r + B + Z_d`, with `v_h` the other arm's approach speed
//! (the range rate of the sensor that saw the point, or `other_speed_m_s` without history), `T_r` the reaction time (sensor period + control step), `T_s` arm_2's stopping
//! time (`v_joint / a_joint`), `v_r` arm_2's own largest point speed, `B = v_r T_s / 2` its
//! stopping distance, and `Z_d = 3σ + r tan(half cone angle)` the measurement uncertainty of
//! a point seen at range `r` (the lateral uncertainty of the cone).
//! A remembered point within `S` of a node ahead on the path blocks that node and the path
//! is repaired (local detour, else a full search) from the node the arm is heading to. A
//! point within `Z_d + v_r T_r + margin_m` of the arm's current links is imminent: the arm
//! stops (protective stop) and resumes when the point is gone from memory.

use std::time::Instant;

use nalgebra::{Point3, Vector3};
use sera_graph::threat::{LazyBlocked, NodeSpheres};
use sera_graph::{Planner, Roadmap};
use sera_scene::{Owner, QueryContext, Scene};
use sera_sensors::{Echo, Reading, SensorSite, Status, TargetFilter, UltrasonicModel};
use serde::{Deserialize, Serialize};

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
}

/// Self-measured counters of a controller.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerStats {
    /// Replans (path repairs and full searches) after sensed threats.
    pub replans: usize,
    /// Protective stops started.
    pub stops: usize,
    /// Initial plans (one per target).
    pub plans: usize,
    /// Compute time of plans and replans (ns).
    pub plan_ns: u64,
    /// Replanning latencies (ns).
    pub replan_ns: Vec<u64>,
    /// Nodes blocked at the last replan.
    pub blocked_nodes: usize,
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
}

/// Parameters of SERA's controller; `Default` = sera's values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SeraSettings {
    /// Assumed speed of the other arm's surface `v_h` (m/s), default 0.25.
    pub other_speed_m_s: f64,
    /// arm_2's joint speed and acceleration limits (rad/s, rad/s²).
    pub joint_speed: f64,
    /// Joint acceleration limit (rad/s²).
    pub joint_accel: f64,
    /// Control step (s).
    pub control_dt_s: f64,
    /// How long an obstacle point is remembered (s).
    pub memory_s: f64,
    /// Extra margin of the imminent-threat test (m).
    pub margin_m: f64,
    /// Ignore all sensors (the blind ablation).
    pub blind: bool,
    /// Expansions of the local repair before a full search.
    pub repair_expansions: usize,
}

impl Default for SeraSettings {
    fn default() -> Self {
        Self {
            other_speed_m_s: 0.25,
            joint_speed: 1.0,
            joint_accel: 2.0,
            control_dt_s: 0.005,
            memory_s: 0.3,
            margin_m: 0.02,
            blind: false,
            repair_expansions: 150,
        }
    }
}

impl SeraSettings {
    /// The safety distance `S` for a point seen at range `r` approaching at `v_h`, with
    /// arm_2's largest point speed `v_r` (see the module docs).
    pub fn safety_distance(&self, model: &UltrasonicModel, v_r: f64, r: f64, v_h: f64) -> f64 {
        let t_r = model.period_s + self.control_dt_s;
        let t_s = self.joint_speed / self.joint_accel;
        let z_d = 3.0 * model.noise_sigma_m + r * model.half_angle_rad().tan();
        v_h * (t_r + t_s) + v_r * t_r + v_r * t_s / 2.0 + z_d
    }
}

/// SERA's reactive roadmap controller.
#[derive(Debug)]
pub struct SeraController<'a> {
    planner: Planner<'a>,
    roadmap: &'a Roadmap,
    spheres: NodeSpheres,
    sites: Vec<SensorSite>,
    model: UltrasonicModel,
    settings: SeraSettings,
    /// arm_2 alone with the table: the known geometry.
    known: Scene,
    bundle: Vec<Vector3<f64>>,
    /// Remembered points: position, time seen, range, approach speed estimate (m/s).
    memory: Vec<(Point3<f64>, f64, f64, f64)>,
    /// Last echo per sensor: (time, range).
    last_echo: Vec<Option<(f64, f64)>>,
    path: Vec<u32>,
    next: usize,
    field: Vec<f64>,
    goal: Vec<f64>,
    target_index: usize,
    stats: ControllerStats,
    /// Largest point speed of arm_2 estimated from its last motion (m/s, ≥ `v_floor`).
    v_r: f64,
    /// Lever bounds of arm_2's links (per link, per joint).
    levers: Vec<Vec<f64>>,
    last_q: Option<(f64, Vec<f64>)>,
    stopped: bool,
}

/// The smallest speed assumed for arm_2 itself (m/s): it may start moving any time.
const V_FLOOR: f64 = 0.1;

impl<'a> SeraController<'a> {
    /// A controller for arm_2 on `roadmap` with `sites`.
    ///
    /// # Errors
    /// When the roadmap's arm is not in the scene.
    pub fn new(
        scene: &Scene,
        roadmap: &'a Roadmap,
        sites: Vec<SensorSite>,
        model: UltrasonicModel,
        settings: SeraSettings,
    ) -> Result<Self, sera_graph::GraphError> {
        let planner = Planner::new(roadmap, scene)?;
        let spheres = NodeSpheres::new(scene, roadmap);
        let known = scene
            .only_arm(roadmap.arm)
            .map_err(|e| sera_graph::GraphError::Invalid(e.to_string()))?;
        let levers = scene.arms[roadmap.arm].displacement_bounds.clone();
        let bundle = model.bundle();
        Ok(Self {
            planner,
            roadmap,
            spheres,
            sites,
            model,
            settings,
            known,
            bundle,
            memory: Vec::new(),
            last_echo: Vec::new(),
            path: Vec::new(),
            next: 0,
            field: Vec::new(),
            goal: Vec::new(),
            target_index: usize::MAX,
            stats: ControllerStats::default(),
            v_r: V_FLOOR,
            levers,
            last_q: None,
            stopped: false,
        })
    }

    fn plan_to(&mut self, q: &[f64], goal: &[f64]) {
        let t0 = Instant::now();
        let free = vec![false; self.roadmap.nodes.len()];
        let out = self.planner.plan(q, goal, &free, true);
        self.path = out.nodes;
        self.next = 0;
        self.field = self
            .path
            .last()
            .map(|&g| self.planner.distance_field(g))
            .unwrap_or_default();
        self.goal = goal.to_vec();
        self.stats.plans += 1;
        self.stats.plan_ns += t0.elapsed().as_nanos() as u64;
    }

    /// Turns new readings into remembered obstacle points.
    fn sense(&mut self, obs: &Observation) {
        let t = obs.t;
        self.memory
            .retain(|&(_, seen, _, _)| t - seen <= self.settings.memory_s);
        if self.last_echo.len() < self.sites.len() {
            self.last_echo.resize(self.sites.len(), None);
        }
        if self.settings.blind || obs.readings.is_empty() {
            return;
        }
        let mut ctx = QueryContext::new(&self.known);
        ctx.set_configuration(&[obs.q]);
        for r in obs.readings {
            let (Status::Echo, Some(range)) = (r.status, r.range_m) else {
                continue;
            };
            let Some(site) = self.sites.get(r.sensor) else {
                continue;
            };
            // Does the known geometry (arm_2 itself, the table) explain this echo?
            let known_site = SensorSite {
                arm: 0,
                ..site.clone()
            };
            let explained =
                match self
                    .model
                    .echo(&ctx, &known_site, TargetFilter::ALL, &self.bundle)
                {
                    Echo::Range(e) => (e - range).abs() <= 3.0 * self.model.noise_sigma_m + 0.01,
                    _ => false,
                };
            if explained {
                continue;
            }
            let pose = ctx.link_poses(0)[site.link.0] * site.link_from_sensor;
            let origin = Point3::from(pose.translation.vector);
            let p = origin + (pose.rotation * Vector3::x()) * range;
            // Approach speed from the range rate of this sensor (conservative: it includes
            // arm_2's own approach); the assumed speed when there is no history.
            let approach = match self.last_echo[r.sensor] {
                Some((t0, r0)) if t > t0 && t - t0 < 0.2 => {
                    ((r0 - range) / (t - t0)).clamp(0.0, 1.5)
                }
                _ => self.settings.other_speed_m_s,
            };
            self.last_echo[r.sensor] = Some((t, range));
            self.memory.push((p, t, range, approach));
        }
    }

    /// The smallest distance from arm_2's current link boxes to a remembered point.
    fn current_distance(&self, q: &[f64]) -> f64 {
        let mut ctx = QueryContext::new(&self.known);
        ctx.set_configuration(&[q]);
        let mut best = f64::INFINITY;
        for (p, _, _, _) in &self.memory {
            for (i, b) in self.known.bodies.iter().enumerate() {
                if let (Owner::Arm { .. }, Some(c)) = (b.owner, b.cuboid) {
                    let local = ctx.body_pose(i).inverse_transform_point(p);
                    best = best.min(
                        (local.coords.abs() - c.half_extents)
                            .map(|x| x.max(0.0))
                            .norm(),
                    );
                }
            }
        }
        best
    }

    fn current_threat(&self, q: &[f64]) -> bool {
        // The arm's current links against remembered points (sphere then box).
        let mut ctx = QueryContext::new(&self.known);
        ctx.set_configuration(&[q]);
        let reach =
            self.v_r * (self.model.period_s + self.settings.control_dt_s) + self.settings.margin_m;
        self.memory.iter().any(|(p, _, r, _)| {
            let z = 3.0 * self.model.noise_sigma_m + r * self.model.half_angle_rad().tan() + reach;
            self.known.bodies.iter().enumerate().any(|(i, b)| {
                if !matches!(b.owner, Owner::Arm { .. }) {
                    return false;
                }
                let Some(c) = b.cuboid else { return false };
                let local = ctx.body_pose(i).inverse_transform_point(p);
                let out = (local.coords.abs() - c.half_extents).map(|x| x.max(0.0));
                out.norm() < z
            })
        })
    }
}

impl Controller for SeraController<'_> {
    fn name(&self) -> String {
        if self.settings.blind {
            "sera (blind ablation)".into()
        } else {
            "sera".into()
        }
    }

    fn step(&mut self, obs: &Observation) -> Vec<f64> {
        if obs.target_index != self.target_index {
            self.target_index = obs.target_index;
            self.plan_to(obs.q, obs.target);
        }
        // arm_2's own largest point speed over the last step (lever bounds × joint rates).
        if let Some((t0, q0)) = &self.last_q {
            let dt = (obs.t - t0).max(1e-6);
            let v = self
                .levers
                .iter()
                .map(|row| {
                    row.iter()
                        .zip(obs.q.iter().zip(q0))
                        .map(|(r, (a, b))| r * (a - b).abs())
                        .sum::<f64>()
                        / dt
                })
                .fold(0.0, f64::max);
            self.v_r = v.max(V_FLOOR);
        }
        self.last_q = Some((obs.t, obs.q.to_vec()));
        self.sense(obs);
        // Imminent threat: protective stop.
        if !self.memory.is_empty() && self.current_threat(obs.q) {
            if !self.stopped {
                self.stats.stops += 1;
                self.stopped = true;
            }
            return obs.q.to_vec();
        }
        self.stopped = false;
        // Threats ahead on the path: repair it.
        if !self.memory.is_empty() && self.next < self.path.len() {
            let t0 = Instant::now();
            let points: Vec<Point3<f64>> = self.memory.iter().map(|m| m.0).collect();
            // The largest safety distance over the remembered points, each with its own
            // range and approach speed.
            let s_max = self
                .memory
                .iter()
                .map(|m| {
                    self.settings
                        .safety_distance(&self.model, self.v_r, m.2, m.3)
                })
                .fold(0.0, f64::max);
            // Never plan closer than the arm already is: inside the safety distance, only
            // nodes that would bring it nearer still are blocked, so it can move away.
            let s = s_max.min(self.current_distance(obs.q) - 1e-3).max(0.0);
            let lazy = LazyBlocked::new(&self.spheres, &points, s, self.roadmap.nodes.len());
            let ahead = &self.path[self.next..];
            if ahead.iter().any(|&n| lazy.blocked(n as usize)) {
                let goal_node = *ahead.last().unwrap_or(&0);
                let repaired = if !lazy.blocked(ahead[0] as usize) {
                    self.planner
                        .repair(
                            ahead,
                            &|i| lazy.blocked(i),
                            &self.field,
                            self.settings.repair_expansions,
                        )
                        .map(|(p, _)| p)
                } else {
                    // The node the arm heads for is threatened: re-attach where it is.
                    self.planner
                        .attach_with(obs.q, &|i| lazy.blocked(i))
                        .and_then(|from| {
                            self.planner
                                .search_guided(from, goal_node, &|i| lazy.blocked(i), &|i| {
                                    self.field.get(i).copied().unwrap_or(0.0)
                                })
                                .map(|(_, p)| p)
                        })
                };
                match repaired {
                    Some(new) => {
                        self.path = new;
                        self.next = 0;
                    }
                    None => {
                        // No way around now: hold and try again next step.
                        self.stats.blocked_nodes = lazy.tested.get();
                        return obs.q.to_vec();
                    }
                }
                self.stats.replans += 1;
                let dt = t0.elapsed().as_nanos() as u64;
                self.stats.plan_ns += dt;
                self.stats.replan_ns.push(dt);
                self.stats.blocked_nodes = lazy.tested.get();
            }
        }
        // Follow the path: the next node, then the goal itself.
        while self.next < self.path.len() {
            let nq = &self.roadmap.nodes[self.path[self.next] as usize].q;
            if sera_graph::roadmap::distance(nq, obs.q) < 1e-3 {
                self.next += 1;
            } else {
                return nq.clone();
            }
        }
        self.goal.clone()
    }

    fn stats(&self) -> ControllerStats {
        self.stats.clone()
    }

    fn path(&self) -> Vec<u32> {
        self.path.clone()
    }

    fn obstacles(&self) -> Vec<[f64; 3]> {
        self.memory
            .iter()
            .map(|(p, _, _, _)| [p.x, p.y, p.z])
            .collect()
    }
}
