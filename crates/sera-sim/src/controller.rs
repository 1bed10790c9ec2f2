//! SERA's controller: a timed plan in space and time, kept live (the seam it plugs into is
//! [`crate::control`], its settings [`crate::settings::Spacetime`] and
//! [`crate::settings::Features`], the machinery [`crate::spacetime`]).
//!
//! Each control cycle it
//! 1. **perceives**: arm_1's joint states into its [`ArmTrack`] (the `joint-states`
//!    perception and the oracle) or the sensors' echoes into the obstacle memory of
//!    [`Perception`] (the default), the points of the last [`RECALL_S`] recalled; with
//!    feature `estimate` the readings also go to an [`Arm1Estimator`] updated on a thread of
//!    its own ([`EstimateWorker`], its result taken a frame late), whose mean goes into the
//!    track while it pins every link of arm_1 down (then arm_1 is a known arm, as with joint
//!    states, grown by the estimate's spread; else the points stand for it);
//! 2. **checks its plan** against what it believes now: its motions of the next
//!    [`CHECK_WINDOW_S`] must keep the plan margin at the times the plan makes them (the plan
//!    re-timed first when the governor slowed the arm); a plan that fails is dropped;
//! 3. **searches** — anytime, within `cycle_work` units of work, every check of a cycle's
//!    planning stopping undecided at `cycle_cap` (the search checks such a motion again at
//!    the next cycle) — from where the arm is: on
//!    a new target, when the plan is dropped, after a way out, and every `improve_every_s` to
//!    improve on the plan (taken when it arrives sooner). The search ([`Search`]) compares
//!    waiting, going round and backing off by their arrival times; a motion out of the start
//!    must be one the governor allows; when the goal is blocked it gives the best partial
//!    plan;
//! 4. **shortcuts** (feature `shortcut`): every tenth cycle, the straight motion to the goal,
//!    when it is free (with the sensors: also of the recalled points) and arrives sooner;
//! 5. **gets out of the way**: with no plan, or on its way out, when standing here would be
//!    reached within half a second, it takes the nearby node (or the clearance's slope)
//!    that keeps the most room over the next 0.6 s; with no plan and no way at all (with
//!    `shortcut`), it **approaches**: straight toward the goal as far as the plan margin
//!    allows (a far echo's uncertainty, the cone's width at its range, can cover a goal
//!    that a nearer look clears);
//! 6. **executes**: holds at a waypoint until its departure time, else heads for the next
//!    waypoint at full speed;
//! 7. **governs** the step: the speed the separation allows (ISO/TS 15066 with directed
//!    speeds: [`govern_track`] against a known arm_1, [`Perception::govern`] against sensed
//!    points), which nothing of the plan can override.
//!
//! Its state ([`ControlState`]: planning, following, detouring, waiting, evading, backing
//! off, stopped) is reported every cycle and logged by the simulator at each transition.
//!
//! **Never stuck** (feature `unstick`). A hold that does not clear — no progress toward the
//! goal for `stuck_s` outside a wait the plan chose (standing at the end of a partial plan
//! or an approach is no such wait) — is broken by backing off: the arm goes
//! where it keeps the most room over the next second (a nearby node or the clearance's
//! slope, a motion the governor allows, free of the table and itself) and plans on from
//! there with 3 cm more margin for two seconds — or, when nowhere keeps more room than here,
//! plans for two seconds with only the governor's margin (`separation.margin_m`): a wider
//! margin would close the narrow way it has.

use std::sync::Arc;
use std::time::Instant;

use sera_graph::roadmap::max_joint_change;
use sera_graph::Roadmap;
use sera_scene::{Scene, ADAPTIVE};
use sera_sensors::{Sensor, SensorSite};

use crate::control::{ControlState, Controller, ControllerStats, Observation, Telemetry};
use crate::estimate::{Arm1Estimator, EstimatorSettings};
use crate::estimate_worker::EstimateWorker;
use crate::perception::Perception;
use crate::settings::SeraSettings;
use crate::spacetime::{
    govern_track, Belief, FieldJob, Found, Graph, Limits, PointObs, Probe, Search, SearchInputs,
    TimedPlan, Waypoint,
};
use crate::track::{ArmTrack, PerceptionKind};

/// Where a new target's preparation stands (spread over control cycles, within their
/// work).
#[derive(Debug, Clone)]
enum Prep {
    /// The roadmap nodes that reach the goal straight: the candidates (nearest the goal
    /// first), how many are checked, how many of the entries found are clear of arm_1, and
    /// how many clear ones to look for (0: take the candidates as they are; see
    /// [`SeraController::widen_entries`]).
    GoalEntries(Vec<(f64, u32)>, usize, usize, usize),
    /// The static time-to-goal field.
    Field(FieldJob),
    /// Ready to search.
    Ready,
}

/// Goal entries clear of arm_1 that widening them looks for (see
/// [`SeraController::widen_entries`]).
const CLEAR_ENTRIES: usize = 4;

/// The most roadmap nodes nearest the goal looked at for entries clear of arm_1.
const MAX_ENTRY_CANDIDATES: usize = 1024;

/// How many candidate entries to look at after `have` of a roadmap of `nodes`: four times
/// as many, up to [`MAX_ENTRY_CANDIDATES`].
fn wider(have: usize, nodes: usize) -> usize {
    (4 * have).min(MAX_ENTRY_CANDIDATES).min(nodes)
}

/// Is an entry into the goal at `q` clear of what arm_1 is believed to occupy at `at` (the
/// time its belief stops changing), by `margin`?
fn entry_clear(probe: &mut Probe, belief: &Belief, q: &[f64], at: f64, margin: f64) -> bool {
    belief.is_empty() || probe.clearance(belief, q, at) >= margin
}

/// Nodes a field's Dijkstra settles per control cycle (about 0.2 ms on the shipped 6-D
/// roadmap).
const FIELD_POPS: usize = 1500;

/// Why a search runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Why {
    /// The first plan of a target.
    First,
    /// The plan was dropped (blocked, behind schedule, a hold).
    Replan,
    /// To improve on a plan that still holds.
    Improve,
}

/// SERA's space-time controller (see the module docs).
#[derive(Debug)]
pub struct SeraController<'a> {
    roadmap: &'a Roadmap,
    graph: Graph,
    full: Arc<Scene>,
    solo: Arc<Scene>,
    arm: usize,
    perception: Perception,
    kind: PerceptionKind,
    track: ArmTrack,
    settings: SeraSettings,
    // The target.
    target_index: usize,
    goal: Vec<f64>,
    prep: Prep,
    /// Roadmap nodes nearest the goal checked for a straight motion into it so far.
    entries_checked: usize,
    /// The goal's entries were widened once for this target.
    widened: bool,
    goal_in: Vec<(u32, f64)>,
    field: Vec<f64>,
    // The plan and the search.
    plan: Option<TimedPlan>,
    /// The waypoint the arm is at or has left.
    at: usize,
    search: Option<(Search, Why, u64)>,
    /// A search's plan whose adoption the cycle's cap cut short: taken up at the next cycle
    /// (with its search's reason and time).
    found: Option<(Found, Why, u64)>,
    /// No search before this time (retries after none was found, improvements).
    next_search: f64,
    /// Extra margin after a hold was broken, until this time.
    wide_until: f64,
    /// Only the governor's margin after a hold nothing got out of, until this time.
    narrow_until: f64,
    state: ControlState,
    /// The plan is a way out (evading, backing off), not a way to the goal.
    escape: Option<ControlState>,
    stats: ControllerStats,
    telemetry: Telemetry,
    /// The belief the plan was last checked against, and when.
    checked: Option<(Belief, f64)>,
    /// How far the plan was re-timed since it was last checked (s).
    late: f64,
    /// Sensed points of the last [`RECALL_S`], standing where they were seen: what a
    /// straight motion off the roadmap must also keep clear of (sensors only).
    recalled: Vec<PointObs>,
    /// The estimate of arm_1 from the readings (feature `estimate`, sensors only), updated
    /// beside the cycle and taken a frame late ([`EstimateWorker`]).
    estimator: Option<EstimateWorker>,
    /// Frames of readings so far, and every how many of them the estimate takes one
    /// ([`crate::Spacetime::estimate_period_s`]).
    frames: (u64, u64),
    /// How long this cycle waited for the estimate's worker (ns; see
    /// [`Controller::waited_ns`]).
    waited_ns: u64,
    /// The estimate stands for arm_1 now (in [`Self::track`]); else the echoes do.
    estimated: bool,
    /// Until when the estimate's pad is its inflation alone (s; see
    /// [`crate::Spacetime::estimate_yield_s`]).
    yield_until: f64,
    /// The estimate's mean while the estimate is settled but too spread to stand for arm_1
    /// (grown by its inflation; [`crate::Spacetime::estimate_guard`]): kept clear of beside
    /// the echo points.
    guard: Option<ArmTrack>,
    /// The guard with no pad: what governs after a hold ([`crate::Spacetime::estimate_guard_thin`];
    /// `None` without it).
    guard_thin: Option<ArmTrack>,
    /// Progress: the best distance to the goal so far (rad) and when it was reached.
    best: (f64, f64),
    cycle: u64,
}

/// The plan the arm follows reaches its last waypoint within this (rad).
const AT_RAD: f64 = 1e-9;

/// A plan checked against a belief that still agrees with what is believed now is checked
/// again after this long anyway (s): its motions come nearer in time.
pub const RECHECK_S: f64 = 0.05;

/// How far ahead a plan's motions are checked every cycle (s).
pub const CHECK_WINDOW_S: f64 = 0.4;

/// The shortest approach toward a goal no search reaches (rad; see
/// [`SeraController::approach`]).
const APPROACH_MIN_RAD: f64 = 0.05;

/// How long a sensed point is recalled for straight motions off the roadmap (s): the
/// sensors see arm_1 piece by piece, and where a piece was seen a moment ago, the rest of
/// it may still be (the roadmap's own nodes keep away from where arm_1 usually is; a
/// straight motion has no such prior).
pub const RECALL_S: f64 = 3.0;

impl<'a> SeraController<'a> {
    /// A controller for arm_2 on `roadmap` with `sites` (its perception: the sensors; see
    /// [`Self::with_perception`]).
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
        let estimator = if settings.features.estimate && roadmap.arm == ADAPTIVE {
            let e = Arm1Estimator::new(
                Arc::new(scene.clone()),
                sites.clone(),
                model.clone(),
                EstimatorSettings {
                    particles: settings.spacetime.estimate_particles,
                    ..EstimatorSettings::default()
                },
            );
            Some(EstimateWorker::spawn(e)?)
        } else {
            None
        };
        let estimate_every = (settings.spacetime.estimate_period_s / model.period_s() - 1e-9)
            .ceil()
            .max(1.0) as u64;
        let perception = Perception::new(scene, roadmap.arm, sites, model)?;
        let solo = perception.known();
        let other = usize::from(roadmap.arm == 0);
        let mut track = ArmTrack::new(scene, other);
        let st = &settings.spacetime;
        track.horizon_s = if settings.features.prediction {
            st.horizon_s
        } else {
            0.0
        };
        track.growth_m_s = st.growth_m_s;
        track.growth_max_m = st.growth_max_m;
        let kind = PerceptionKind::Sensors;
        Ok(Self {
            roadmap,
            graph: Graph::new(roadmap),
            full: Arc::new(scene.clone()),
            solo,
            arm: roadmap.arm,
            perception,
            kind,
            track,
            settings,
            target_index: usize::MAX,
            goal: Vec::new(),
            prep: Prep::Ready,
            entries_checked: 0,
            widened: false,
            goal_in: Vec::new(),
            field: Vec::new(),
            plan: None,
            at: 0,
            search: None,
            found: None,
            next_search: 0.0,
            wide_until: f64::NEG_INFINITY,
            narrow_until: f64::NEG_INFINITY,
            state: ControlState::Planning,
            escape: None,
            stats: ControllerStats::default(),
            telemetry: Telemetry::default(),
            best: (f64::INFINITY, 0.0),
            checked: None,
            late: 0.0,
            recalled: Vec::new(),
            estimator,
            frames: (0, estimate_every),
            waited_ns: 0,
            estimated: false,
            yield_until: f64::NEG_INFINITY,
            guard: None,
            guard_thin: None,
            cycle: 0,
        })
    }

    /// The same controller learning of arm_1 by `kind` (joint states, the oracle, or the
    /// sensors).
    pub fn with_perception(mut self, kind: PerceptionKind) -> Self {
        self.kind = kind;
        self
    }

    /// Is arm_1 known as an arm now — by its joint states, the oracle, or (feature
    /// `estimate`) an estimate that pins every link down — rather than by sensed points?
    fn arm_known(&self) -> bool {
        self.kind.knows_joints() || self.estimated
    }

    /// Its state now.
    pub fn state(&self) -> ControlState {
        self.state
    }

    /// The plan it follows.
    pub fn plan(&self) -> Option<&TimedPlan> {
        self.plan.as_ref()
    }

    /// What it believes of arm_1 at `now`.
    fn belief(&self, now: f64) -> Belief {
        if self.arm_known() {
            if !self.track.known() {
                return Belief::Nothing;
            }
            return Belief::Arm {
                track: self.track.clone(),
                now,
            };
        }
        let s = &self.settings.separation;
        if s.blind {
            return Belief::Nothing;
        }
        let model = self.perception.model();
        // A point closes in for `memory_s` from when it was seen (the separation model's
        // growth); what comes on after that is seen again, as a point of its own.
        let points: Vec<PointObs> = self
            .perception
            .memory()
            .iter()
            .map(|o| PointObs {
                p: o.p,
                // What a point stands for beyond the margin: its uncertainty, and the
                // parts no sensor saw (with `unseen`).
                r0: s.uncertainty(&**model, o.range) + Perception::unseen(o, s),
                v_h: if self.settings.features.prediction {
                    o.v_h
                } else {
                    0.0
                },
                seen: o.seen,
                until: o.seen + s.memory_s,
            })
            .collect();
        let planned = self
            .guarding(now)
            .filter(|_| self.settings.spacetime.estimate_guard_plans);
        match planned {
            Some(track) => Belief::Guarded {
                points,
                track: track.clone(),
                now,
            },
            None if points.is_empty() => Belief::Nothing,
            None => Belief::Points { points },
        }
    }

    /// The estimate's guard; after a hold that did not clear, for
    /// [`crate::Spacetime::estimate_yield_s`], the same mean without its pad
    /// ([`crate::Spacetime::estimate_guard_thin`]) or nothing.
    fn guarding(&self, now: f64) -> Option<&ArmTrack> {
        if now >= self.yield_until {
            self.guard.as_ref()
        } else {
            self.guard_thin.as_ref()
        }
    }

    /// The margin plans keep now.
    fn margin(&self, now: f64) -> f64 {
        let m = self.settings.spacetime.plan_margin_m;
        if now < self.narrow_until {
            m.min(self.settings.separation.margin_m)
        } else if now < self.wide_until {
            m + 0.03
        } else {
            m
        }
    }

    fn limits(&self) -> Limits {
        let s = &self.settings.separation;
        Limits {
            speed: s.joint_speed,
            accel: s.joint_accel,
            dt: s.control_dt_s,
            margin: s.margin_m,
            // An estimate comes a frame it takes after its readings and is the newest until
            // the next: two of its frames old at worst.
            staleness: if self.estimated {
                2.0 * self.frames.1 as f64 * self.perception.model().period_s()
            } else {
                self.kind.staleness_s()
            },
        }
    }

    /// A new target: its goal, and the preparation from the next cycle on.
    fn new_target(&mut self, obs: &Observation) {
        self.target_index = obs.target_index;
        self.escape = None;
        self.goal = obs.target.to_vec();
        self.entries_checked = self
            .settings
            .spacetime
            .goal_entries
            .min(self.roadmap.nodes.len());
        self.prep = Prep::GoalEntries(
            self.graph.nearest_to(
                self.roadmap,
                &self.goal,
                self.settings.spacetime.goal_entries,
            ),
            0,
            0,
            0,
        );
        self.widened = false;
        self.goal_in.clear();
        self.field.clear();
        self.plan = None;
        self.search = None;
        self.found = None;
        self.next_search = obs.t;
        self.best = (max_joint_change(obs.q, &self.goal), obs.t);
    }

    /// With nothing to follow, once a target: are all the goal's entries (none at all
    /// counts) where arm_1 is believed to stand once its belief stops changing? A search
    /// toward them finds no way at all, after all its work: then the entries are widened
    /// ([`Self::widen_entries`]) and `true` returned.
    fn widen_if_blocked(&mut self, probe: &mut Probe, belief: &Belief, now: f64) -> bool {
        if self.plan.is_some() || self.widened || belief.is_empty() {
            return false;
        }
        let (at, margin) = (now.max(belief.static_from()), self.margin(now));
        let roadmap = self.roadmap;
        let blocked = self
            .goal_in
            .iter()
            .all(|&(i, _)| !entry_clear(probe, belief, &roadmap.nodes[i as usize].q, at, margin));
        if blocked {
            self.widen_entries();
        }
        blocked
    }

    /// More entries into the goal: the nodes nearest it are looked at further (four times as
    /// many at a time, up to [`MAX_ENTRY_CANDIDATES`]) until [`CLEAR_ENTRIES`] of those that
    /// reach it straight are clear of arm_1, and the field from all of them is made again,
    /// over the next cycles. Blocked entries are kept: arm_1 may leave.
    fn widen_entries(&mut self) {
        let k = wider(self.entries_checked.max(1), self.roadmap.nodes.len());
        let cands = self.graph.nearest_to(self.roadmap, &self.goal, k);
        let from = self.entries_checked.min(cands.len());
        self.entries_checked = k;
        self.widened = true;
        self.prep = Prep::GoalEntries(cands, from, 0, CLEAR_ENTRIES);
    }

    /// A target's preparation, as far as this cycle's work goes: the nodes that reach the
    /// goal straight, then the static time-to-goal field (see [`Prep::GoalEntries`]).
    fn prepare(&mut self, probe: &mut Probe, belief: &Belief, now: f64) {
        let speed = self.settings.separation.joint_speed;
        let budget = self.settings.spacetime.cycle_work;
        let at = now.max(belief.static_from());
        let margin = self.margin(now);
        loop {
            match &mut self.prep {
                Prep::GoalEntries(cands, k, clear, want) => {
                    while *k < cands.len() && probe.work < budget {
                        let (d, i) = cands[*k];
                        let q = &self.roadmap.nodes[i as usize].q;
                        let room = probe.room();
                        probe.cut = false;
                        let free = probe.static_free(q, &self.goal);
                        if probe.cut && room < budget {
                            return; // undecided: checked again, whole, at the next cycle
                        }
                        // (Cut with a whole budget's room: not an entry, as one not free.)
                        *k += 1;
                        if free {
                            self.goal_in.push((i, d / speed));
                            if *want > 0 && entry_clear(probe, belief, q, at, margin) {
                                *clear += 1;
                            }
                        }
                    }
                    if *k < cands.len() {
                        return;
                    }
                    let n = self.roadmap.nodes.len();
                    let more = wider(cands.len(), n);
                    if *clear < *want && more > cands.len() {
                        *cands = self.graph.nearest_to(self.roadmap, &self.goal, more);
                        self.entries_checked = more;
                        continue;
                    }
                    self.prep = Prep::Field(FieldJob::new(n, &self.goal_in));
                }
                Prep::Field(job) => {
                    if !job.run(&self.graph, speed, FIELD_POPS) {
                        return;
                    }
                    self.field = std::mem::take(&mut job.field);
                    self.prep = Prep::Ready;
                    return;
                }
                Prep::Ready => return,
            }
        }
    }

    /// Is the plan still good at `now` with the arm at `q`: on schedule, and its motions of
    /// the next [`CHECK_WINDOW_S`] free of what arm_1 may occupy at the times it makes them?
    /// (Later motions are checked as they come into the window.)
    fn plan_holds(&self, probe: &mut Probe, belief: &Belief, q: &[f64], now: f64) -> bool {
        let Some(plan) = &self.plan else {
            return false;
        };
        let speed = self.settings.separation.joint_speed;
        let i = self.at;
        // Checked a moment ago against what is believed now: nothing new to check.
        if self
            .checked
            .as_ref()
            .is_some_and(|(b, t)| now - t < RECHECK_S && b.agrees(belief, now))
        {
            return true;
        }
        // Never more than the room the arm has now: an arm already near may move on (the
        // governor keeps the separation).
        let here = probe.clearance(belief, q, now);
        let margin = self
            .margin(now)
            .min(self.settings.spacetime.plan_margin_m)
            .min(0.9 * here);
        let end = now + CHECK_WINDOW_S;
        let (mut pos, mut t, mut k) = (q.to_vec(), now, i);
        loop {
            let Some(next) = plan.wps.get(k + 1) else {
                // At the goal: standing there.
                return probe.timed_free(belief, &pos, &pos, t, end.max(t), margin);
            };
            let dep = plan.wps[k].depart.max(t);
            if dep > t + 1e-9 && !probe.timed_free(belief, &pos, &pos, t, dep.min(end), margin) {
                return false;
            }
            if dep >= end {
                return true;
            }
            let arrive = dep + max_joint_change(&pos, &next.q) / speed;
            let into_goal =
                k + 2 == plan.wps.len() && max_joint_change(&next.q, &self.goal) <= AT_RAD;
            let margin = if into_goal {
                margin.min(self.settings.separation.margin_m)
            } else {
                margin
            };
            if arrive > end {
                let s = (end - dep) / (arrive - dep);
                let part: Vec<f64> = pos
                    .iter()
                    .zip(&next.q)
                    .map(|(a, b)| a + s * (b - a))
                    .collect();
                return probe.timed_free(belief, &pos, &part, dep, end, margin);
            }
            if !probe.timed_free(belief, &pos, &next.q, dep, arrive, margin) {
                return false;
            }
            pos.clone_from(&next.q);
            t = arrive;
            k += 1;
        }
    }

    /// [`Self::plan_holds`], remembering what it checked against when it does. A plan the
    /// arm has fallen behind (the governor slowed it) is re-timed first: the rest of it that
    /// much later, and checked again at its new times once the delay passes
    /// [`Spacetime::lag_s`].
    fn check_plan(&mut self, probe: &mut Probe, belief: &Belief, q: &[f64], now: f64) -> bool {
        let speed = self.settings.separation.joint_speed;
        let i = self.at;
        if let Some(plan) = &mut self.plan {
            if let Some(next) = plan.wps.get(i + 1) {
                let dep = plan.wps[i].depart.max(now);
                let late = dep + max_joint_change(q, &next.q) / speed - next.arrive;
                if late > 1e-9 {
                    for w in plan.wps.iter_mut().skip(i + 1) {
                        w.arrive += late;
                        w.depart += late;
                    }
                    self.late += late;
                    if self.late > self.settings.spacetime.lag_s {
                        self.late = 0.0;
                        self.checked = None;
                    }
                }
            }
        }
        let fresh = self
            .checked
            .as_ref()
            .is_some_and(|(b, t)| now - t < RECHECK_S && b.agrees(belief, now));
        let ok = self.plan_holds(probe, belief, q, now);
        if ok && !fresh {
            self.checked = Some((belief.clone(), now));
        }
        ok
    }

    /// Adopts a plan found from `(start, t0)`; when the arm has moved since, its first
    /// motion starts from where the arm is now (checked again). Returns whether it did.
    fn adopt(&mut self, probe: &mut Probe, mut plan: TimedPlan, q: &[f64], now: f64) -> bool {
        let speed = self.settings.separation.joint_speed;
        if plan.wps.is_empty() {
            return false;
        }
        if max_joint_change(&plan.wps[0].q, q) > 1e-9 {
            // Re-time from here to the plan's second waypoint.
            if plan.wps.len() < 2 {
                return false;
            }
            let belief =
                self.belief(now)
                    .capped(probe, q, now, self.settings.spacetime.plan_margin_m);
            let next = plan.wps[1].q.clone();
            let dur = max_joint_change(q, &next) / speed;
            let dep = plan.wps[0].depart.max(now);
            let stand = self.margin(now).min(0.9 * probe.clearance(&belief, q, now));
            if !(probe.static_free(q, &next)
                && probe.timed_free(&belief, q, q, now, dep, stand)
                && probe.timed_free(&belief, q, &next, dep, dep + dur, self.margin(now)))
            {
                return false;
            }
            plan.wps[0] = Waypoint {
                q: q.to_vec(),
                arrive: now,
                depart: dep,
                node: None,
            };
            plan.wps[1].arrive = dep + dur;
            plan.wps[1].depart = plan.wps[1].depart.max(plan.wps[1].arrive);
        } else if plan.wps[0].depart < now {
            // The search took cycles while the arm held: the plan starts that much later
            // (its first motions are checked again at their new times every cycle).
            let late = now - plan.wps[0].depart;
            for w in plan.wps.iter_mut().skip(1) {
                w.arrive += late;
                w.depart += late;
            }
            plan.wps[0].depart = now;
        }
        self.plan = Some(plan);
        self.at = 0;
        self.escape = None;
        self.checked = None;
        true
    }

    /// Keeps [`Self::recalled`]: this cycle's points added (one per 2 cm), those older than
    /// [`RECALL_S`] dropped.
    fn recall(&mut self, now: f64) {
        if self.kind.knows_joints() {
            return;
        }
        let s = &self.settings.separation;
        let model = self.perception.model().clone();
        self.recalled.retain(|o| now - o.seen <= RECALL_S);
        for o in self.perception.memory() {
            match self
                .recalled
                .iter_mut()
                .find(|r| (r.p - o.p).norm() <= 0.02)
            {
                Some(r) => r.seen = r.seen.max(o.seen),
                None => self.recalled.push(PointObs {
                    p: o.p,
                    r0: s.uncertainty(&*model, o.range),
                    v_h: 0.0,
                    seen: o.seen,
                    until: o.seen,
                }),
            }
        }
    }

    /// What a straight motion off the roadmap must keep clear of: the belief, and with the
    /// sensors the points recalled too.
    fn straight_belief(&self, belief: &Belief) -> Belief {
        match belief {
            Belief::Arm { .. } => belief.clone(),
            Belief::Points { points } => Belief::Points {
                points: points.iter().chain(&self.recalled).copied().collect(),
            },
            Belief::Guarded { points, track, now } => Belief::Guarded {
                points: points.iter().chain(&self.recalled).copied().collect(),
                track: track.clone(),
                now: *now,
            },
            Belief::Nothing if self.recalled.is_empty() => Belief::Nothing,
            Belief::Nothing => Belief::Points {
                points: self.recalled.clone(),
            },
        }
    }

    /// The straight motion from `q` to the goal, when it is free and sooner than the plan;
    /// else (a plan without waits) the straight motion to the furthest of its waypoints it
    /// reaches sooner, the rest of the plan moved earlier by what that saves (its motions are
    /// checked at their new times as they come into the check's window). A roadmap's path
    /// zig-zags between nodes; what is straight through free space need not.
    fn shortcut(&mut self, probe: &mut Probe, belief: &Belief, q: &[f64], now: f64) {
        let speed = self.settings.separation.joint_speed;
        if self
            .plan
            .as_ref()
            .is_some_and(|p| p.wps.len() <= 2 && p.waiting_s() <= 0.0)
        {
            return; // already straight
        }
        let margin = self.margin(now);
        let belief = self.straight_belief(belief);
        let budget = self.settings.spacetime.cycle_work;
        // The goal first, then the plan's waypoints from the furthest back.
        let mut tries: Vec<(Vec<f64>, f64, Option<usize>)> = Vec::new();
        let arrival = self.plan.as_ref().map_or(f64::INFINITY, TimedPlan::arrival);
        tries.push((self.goal.clone(), arrival, None));
        if let Some(plan) = self
            .plan
            .as_ref()
            .filter(|p| p.waiting_s() <= 0.0 && self.escape.is_none())
        {
            let n = plan.wps.len();
            for j in (self.at + 2..n.saturating_sub(1)).rev() {
                tries.push((plan.wps[j].q.clone(), plan.wps[j].arrive, Some(j)));
            }
        }
        for (to, was, j) in tries {
            if probe.work + 20 >= budget {
                return;
            }
            let dur = max_joint_change(q, &to) / speed;
            if now + dur + 1e-3 >= was {
                continue;
            }
            let left = budget.saturating_sub(probe.work);
            if !(probe.timed_free(&belief, q, &to, now, now + dur, margin)
                && probe.static_free_within(q, &to, left) == Some(true))
            {
                continue;
            }
            let plan = match (j, self.plan.as_ref()) {
                (Some(j), Some(plan)) => {
                    let shift = now + dur - plan.wps[j].arrive;
                    TimedPlan {
                        wps: std::iter::once(Waypoint::passing(q.to_vec(), now, None))
                            .chain(plan.wps[j..].iter().map(|w| Waypoint {
                                arrive: w.arrive + shift,
                                depart: w.depart + shift,
                                ..w.clone()
                            }))
                            .collect(),
                    }
                }
                _ => TimedPlan::straight(q, to, now, dur, None),
            };
            self.plan = Some(plan);
            self.at = 0;
            self.checked = None;
            return;
        }
    }

    /// No way to the goal from here and nothing to follow: the straight motion toward the
    /// goal as far as it keeps the plan margin (all of it, into the goal with the goal's
    /// margin; else the furthest of three quarters, half or a quarter of the way, at least
    /// [`APPROACH_MIN_RAD`]), and room to stand there for a second. Taken as a detour (the
    /// search goes on). A sensed point's uncertainty grows with its range (the cone's width):
    /// a goal that a far echo's uncertainty covers is looked at again from nearer, where
    /// nothing else would change what the arm believes while both arms stand.
    fn approach(&mut self, probe: &mut Probe, belief: &Belief, q: &[f64], now: f64) -> bool {
        let speed = self.settings.separation.joint_speed;
        let d = max_joint_change(q, &self.goal);
        if d < APPROACH_MIN_RAD {
            return false;
        }
        let belief = self.straight_belief(belief);
        let budget = self.settings.spacetime.cycle_work;
        for s in [1.0, 0.75, 0.5, 0.25] {
            if s * d < APPROACH_MIN_RAD || probe.work + 20 >= budget {
                return false;
            }
            let margin = if s == 1.0 {
                self.margin(now).min(self.settings.separation.margin_m)
            } else {
                self.margin(now)
            };
            let to: Vec<f64> = q
                .iter()
                .zip(&self.goal)
                .map(|(a, b)| a + s * (b - a))
                .collect();
            let dur = s * d / speed;
            let left = budget.saturating_sub(probe.work);
            if probe.timed_free(&belief, q, &to, now, now + dur, margin)
                && probe.timed_free(&belief, &to, &to, now + dur, now + dur + 1.0, margin)
                && probe.static_free_within(q, &to, left) == Some(true)
            {
                let plan = TimedPlan::straight(q, to, now, dur, None);
                self.take_way_out(plan, ControlState::Detouring);
                return true;
            }
        }
        false
    }

    /// A way out: the nearby node that keeps the most room over the next `horizon` seconds
    /// (going there at full speed, straight, free of the table and itself), when it keeps
    /// more than standing here — to get out of the way of what comes, or to back off from a
    /// hold.
    ///
    /// Getting out of the way, every way's room counts the clearance where the arm stands
    /// now: a way beats standing only when what comes would close in on it. Backing off
    /// (`back_off`), the arm stands where nothing comes nearer — beside a parked arm_1 —
    /// and that shared start would cap every way at standing still: each way's room is
    /// counted from its first sample after `q`.
    fn way_out(
        &self,
        probe: &mut Probe,
        belief: &Belief,
        q: &[f64],
        now: f64,
        horizon: f64,
        back_off: bool,
    ) -> Option<TimedPlan> {
        let speed = self.settings.separation.joint_speed;
        // Each way's room at full speed, sampled every 0.1 s ([`Probe::room_along`]).
        let here = probe.room_along(
            belief,
            q,
            q,
            now,
            speed,
            horizon,
            0.1,
            f64::NEG_INFINITY,
            false,
        );
        let mut best: Option<(f64, Vec<f64>, Option<u32>)> = None;
        // Its own share of a cycle's work, whatever the search took.
        let until = probe.work + self.settings.spacetime.cycle_work / 2;
        // The nearby nodes, and straight up the clearance's slope (where no node leads away).
        let mut cands: Vec<(Vec<f64>, Option<u32>)> = self
            .away_from(probe, belief, q, now)
            .map(|a| (a, None))
            .into_iter()
            .collect();
        cands.extend(
            self.graph
                .nearest_to(self.roadmap, q, 12)
                .into_iter()
                .filter(|&(d, _)| d <= self.settings.evade_radius_rad && d > 1e-6)
                .map(|(_, i)| (self.roadmap.nodes[i as usize].q.clone(), Some(i))),
        );
        for (nq, node) in cands {
            if probe.work >= until {
                break;
            }
            let beat = best.as_ref().map_or(here + 0.005, |b| b.0);
            let room = probe.room_along(belief, q, &nq, now, speed, horizon, 0.1, beat, back_off);
            // A way the governor lets the arm take (near sensed points, only away from
            // them), free of the table and itself.
            if room > beat && self.govern(probe, q, &nq, now).0 > 1e-3 && probe.static_free(q, &nq)
            {
                best = Some((room, nq, node));
            }
        }
        best.map(|(_, nq, node)| {
            let dur = max_joint_change(q, &nq) / speed;
            TimedPlan::straight(q, nq, now, dur, node)
        })
    }

    /// Follows way out `p` (evading or backing off) from its start.
    fn take_way_out(&mut self, p: TimedPlan, state: ControlState) {
        self.plan = Some(p);
        self.at = 0;
        self.checked = None;
        self.escape = Some(state);
    }

    /// 0.2 rad up the slope of the clearance at `q` (central differences, 0.01 rad): the
    /// joint motion that gains room fastest, within the joint limits; `None` on a flat spot.
    fn away_from(
        &self,
        probe: &mut Probe,
        belief: &Belief,
        q: &[f64],
        now: f64,
    ) -> Option<Vec<f64>> {
        const H: f64 = 0.01;
        if belief.is_empty() {
            return None;
        }
        let mut x = q.to_vec();
        let mut grad = vec![0.0; q.len()];
        for j in 0..q.len() {
            x[j] = q[j] + H;
            let up = probe.clearance(belief, &x, now);
            x[j] = q[j] - H;
            let down = probe.clearance(belief, &x, now);
            x[j] = q[j];
            grad[j] = (up - down) / (2.0 * H);
        }
        let m = grad.iter().fold(0.0f64, |a, g| a.max(g.abs()));
        if !(m.is_finite() && m > 1e-6) {
            return None;
        }
        let limits = self.full.arms[self.arm].robot.dof_limits();
        Some(
            q.iter()
                .zip(&grad)
                .zip(&limits)
                .map(|((a, g), &(lo, hi))| (a + 0.2 * g / m).clamp(lo, hi))
                .collect(),
        )
    }

    /// The governor: the speed scale the separation allows a step from `q` toward `target`
    /// ([`govern_track`] against a known arm_1, [`Perception::govern`] against sensed
    /// points), and the distance it sees to arm_1.
    fn govern(&self, probe: &mut Probe, q: &[f64], target: &[f64], now: f64) -> (f64, f64) {
        if self.arm_known() {
            let g = govern_track(probe, &self.track, now, q, target, &self.limits());
            (g.scale, g.clearance)
        } else {
            // The estimate's guard governs beside the points: the slower of the two.
            let (guard_scale, guard_m) = self.guarding(now).map_or((1.0, f64::INFINITY), |t| {
                let g = govern_track(probe, t, now, q, target, &self.limits());
                (g.scale, g.clearance)
            });
            // (`solo` is the perception's known geometry: arm_2 alone with the statics.)
            let ctx = &mut probe.solo;
            let current = self.perception.distances(ctx, q);
            let g =
                self.perception
                    .govern(&self.settings.separation, ctx, q, target, &current, now);
            // One unit, though it takes about six (counting it so bounds every cycle but
            // costs liveness: docs/results/cycles_stop48.md).
            probe.work += probe.weight;
            (g.scale.min(guard_scale), g.min_distance_m.min(guard_m))
        }
    }

    /// Where the plan says to head now, and the state that is.
    fn heading(&mut self, q: &[f64], now: f64) -> (Vec<f64>, ControlState) {
        let speed = self.settings.separation.joint_speed;
        let step = speed * self.settings.separation.control_dt_s;
        let Some(plan) = &self.plan else {
            return (q.to_vec(), ControlState::Planning);
        };
        // Waypoints already reached.
        while self.at + 1 < plan.wps.len()
            && max_joint_change(q, &plan.wps[self.at + 1].q) <= AT_RAD
        {
            self.at += 1;
        }
        let i = self.at;
        if i + 1 >= plan.wps.len() {
            let last = &plan.wps[i].q;
            return if max_joint_change(last, &self.goal) <= AT_RAD {
                (self.goal.clone(), ControlState::Following)
            } else {
                (last.clone(), ControlState::Waiting)
            };
        }
        if now + 1e-9 < plan.wps[i].depart {
            return (q.to_vec(), ControlState::Waiting);
        }
        let mut k = i + 1;
        // Within a step of a waypoint it leaves at once: on to the next (no step lost), the
        // one skipped counted as passed.
        while k + 1 < plan.wps.len()
            && max_joint_change(q, &plan.wps[k].q) < step
            && plan.wps[k].depart <= plan.wps[k].arrive + 1e-9
        {
            k += 1;
            self.at = k - 1;
        }
        let direct = max_joint_change(&plan.wps[0].q, &self.goal) / speed;
        let state =
            if plan.wps.len() > 2 && plan.arrival() - plan.wps[0].arrive > 1.15 * direct + 0.05 {
                ControlState::Detouring
            } else {
                ControlState::Following
            };
        (plan.wps[k].q.clone(), state)
    }
}

impl Controller for SeraController<'_> {
    fn name(&self) -> String {
        match self.kind {
            PerceptionKind::Oracle => "sera (oracle: true arm_1 geometry)".into(),
            PerceptionKind::JointStates { .. } => "sera (joint states)".into(),
            PerceptionKind::Sensors if self.settings.separation.blind => {
                "sera (blind ablation)".into()
            }
            PerceptionKind::Sensors => "sera".into(),
        }
    }

    fn perception(&self) -> PerceptionKind {
        self.kind
    }

    fn step(&mut self, obs: &Observation) -> Vec<f64> {
        let now = obs.t;
        self.cycle += 1;
        self.waited_ns = 0;
        let mut hand = false;
        if self.kind.knows_joints() {
            self.track.update(obs.joint_states);
        } else {
            self.perception.sense(obs, &self.settings.separation);
            let (frame, every) = self.frames;
            let take = !obs.readings.is_empty() && frame % every == 0;
            if !obs.readings.is_empty() {
                self.frames.0 += 1;
            }
            hand = take;
            if let Some(w) = self.estimator.as_mut().filter(|_| take) {
                // The estimate of the frame before comes back (the one the cycle plans
                // against until the next frame); this frame's readings go to the worker at
                // the end of the cycle.
                let got = w.take();
                self.waited_ns = w.waited_ns();
                if let Some((e, ns)) = got {
                    self.stats.estimate_ns.push(ns);
                    self.stats.estimate_updates = e.stats.updates;
                    self.stats.estimate_lost = e.stats.lost;
                    self.estimated = e.stands_in;
                    self.guard = (!e.stands_in
                        && e.settled
                        && self.settings.spacetime.estimate_guard)
                        .then(|| {
                            let mut g = self.track.clone();
                            g.set(e.stamp, &e.mean, &e.velocity, e.inflate_m);
                            g
                        });
                    self.guard_thin = self
                        .guard
                        .as_ref()
                        .filter(|_| self.settings.spacetime.estimate_guard_thin)
                        .map(|g| {
                            let mut t = g.clone();
                            t.pad_m = 0.0;
                            t
                        });
                    if self.guard.is_some() {
                        self.stats.estimate_guarded += 1;
                    }
                    if e.stands_in {
                        let pad = if now < self.yield_until {
                            e.pad_m.min(e.inflate_m)
                        } else {
                            e.pad_m
                        };
                        self.track.set(e.stamp, &e.mean, &e.velocity, pad);
                        self.stats.estimate_used += 1;
                    }
                } else if w.is_dead() {
                    self.estimated = false;
                    self.guard = None;
                    self.guard_thin = None;
                }
            }
        }
        if obs.target_index != self.target_index {
            self.new_target(obs);
        }
        self.recall(now);
        let full = self.full.clone();
        let solo = self.solo.clone();
        let mut probe = Probe::new(&full, &solo, self.arm);
        let t0 = Instant::now();
        let mut planning_ns = 0u64;
        let belief = self.belief(now).capped(
            &mut probe,
            obs.q,
            now,
            self.settings.spacetime.plan_margin_m,
        );
        let st = self.settings.spacetime.clone();
        // What this cycle plans is bounded (the checks stop undecided at the cap).
        probe.limit = probe.work.saturating_add(st.cycle_cap);
        if !matches!(self.prep, Prep::Ready) {
            self.prepare(&mut probe, &belief, now);
            planning_ns += t0.elapsed().as_nanos() as u64;
        } else {
            // 2. The plan against what is believed now.
            let way_out = matches!(
                self.escape,
                Some(ControlState::Evading | ControlState::BackingOff)
            );
            if self.plan.is_some() && !way_out && !self.check_plan(&mut probe, &belief, obs.q, now)
            {
                self.plan = None;
                self.search = self.search.take().filter(|s| s.1 != Why::Improve);
                self.found = self.found.take().filter(|f| f.1 != Why::Improve);
            }
            // Never stuck: a hold that does not clear.
            let d_goal = max_joint_change(obs.q, &self.goal);
            if d_goal < self.best.0 - 0.01 {
                self.best = (d_goal, now);
            }
            // (A wait the plan chose ends; standing at the end of a partial plan or an
            // approach need not.)
            if self.settings.features.unstick
                && (self.state != ControlState::Waiting || self.escape.is_some())
                && now - self.best.1 > st.stuck_s
            {
                self.best = (d_goal, now);
                if (self.estimated || self.guard.is_some()) && st.estimate_yield_s > 0.0 {
                    // The grown estimate may be what closes the way: the mean arm for a
                    // while, from the next estimate on; the guard (a mean too spread to
                    // stand for arm_1) loses its pad as long, or is set aside without
                    // `estimate_guard_thin`.
                    self.yield_until = now + st.estimate_yield_s;
                    self.stats.estimate_yields += 1;
                }
                let belief = self.belief(now).capped(
                    &mut probe,
                    obs.q,
                    now,
                    self.settings.separation.margin_m,
                );
                if let Some(p) = self.way_out(&mut probe, &belief, obs.q, now, 1.0, true) {
                    self.take_way_out(p, ControlState::BackingOff);
                    self.stats.evasions += 1;
                    self.next_search = now + 0.2;
                    self.wide_until = now + 2.0;
                } else {
                    // Nowhere with more room: plans keep only the governor's margin for a
                    // while (a wider one would close the way it has).
                    self.plan = None;
                    self.escape = None;
                    self.next_search = now;
                    self.narrow_until = now + 2.0;
                }
                self.stats.waits += 1;
            }
            // Nothing to follow, or on the way out, and standing here is not safe: out of
            // the way (looked at again every fourth cycle while it lasts).
            let look = self.plan.is_none()
                || (self.escape == Some(ControlState::Evading) && self.cycle % 4 == 0);
            if look
                && !belief.is_empty()
                && !probe.timed_free(
                    &belief,
                    obs.q,
                    obs.q,
                    now,
                    now + 0.5,
                    self.settings.separation.margin_m,
                )
            {
                if let Some(p) = self.way_out(&mut probe, &belief, obs.q, now, 0.6, false) {
                    if self.escape != Some(ControlState::Evading) {
                        self.stats.evasions += 1;
                    }
                    self.take_way_out(p, ControlState::Evading);
                }
            }
            // Nothing to follow while a search goes on (on a winding roadmap a search can
            // take seconds): the straight way, every tenth cycle, before the search's work.
            if self.settings.features.shortcut && self.plan.is_none() && self.cycle % 10 == 0 {
                self.shortcut(&mut probe, &belief, obs.q, now);
            }
            // 3. Searches, with the cycle's work that is left.
            // A straight plan without waits has nothing to improve on; a way out is no way
            // to the goal.
            let straight = self
                .plan
                .as_ref()
                .is_some_and(|p| p.wps.len() <= 2 && p.waiting_s() <= 0.0);
            let want =
                if self.search.is_some() || self.found.is_some() || now + 1e-9 < self.next_search {
                    None
                } else if self.plan.is_none() || self.escape.is_some() {
                    Some(if self.stats.plans == 0 {
                        Why::First
                    } else {
                        Why::Replan
                    })
                } else if !straight {
                    Some(Why::Improve)
                } else {
                    None
                };
            // Every entry into the goal where arm_1 stands (a parked arm_1 beside the
            // target): a search toward them would find no way at all, after all its work.
            // Entries further out first, once a target; the search waits for their field.
            let want = if want.is_some() && self.widen_if_blocked(&mut probe, &belief, now) {
                None
            } else {
                want
            };
            if let Some(why) = want {
                let clear = probe.clearance(&belief, obs.q, now);
                let mut s = Search::new(
                    belief.clone(),
                    obs.q,
                    now,
                    &self.goal,
                    self.margin(now),
                    clear,
                    self.roadmap.nodes.len(),
                )
                .goal_margin(self.settings.separation.margin_m);
                s.decide_room = st.cycle_work;
                if why == Why::Improve {
                    s.max_expansions = 2000;
                } else {
                    s.max_expansions = st.search_expansions;
                }
                self.search = Some((s, why, 0));
            }
            let budget = st.cycle_work.saturating_sub(probe.work);
            // A plan found last cycle whose adoption was cut goes first (once more).
            let result = if let Some((r, why, ns)) = self.found.take() {
                Some((r, why, ns, true))
            } else if let Some((mut s, why, ns)) = self.search.take() {
                let t1 = Instant::now();
                let q_now = obs.q.to_vec();
                let allow = |probe: &mut Probe, from: &[f64], to: &[f64]| {
                    max_joint_change(from, &q_now) > 1e-9
                        || self.govern(probe, from, to, now).0 > 1e-3
                };
                let inputs = SearchInputs {
                    roadmap: self.roadmap,
                    graph: &self.graph,
                    field: &self.field,
                    goal_in: &self.goal_in,
                    speed: self.settings.separation.joint_speed,
                    // Straight to the goal only where the belief is the whole of arm_1 (the
                    // sensors' straight motions go by `shortcut`, clear of recalled points).
                    direct: self.settings.features.shortcut && self.arm_known(),
                    first_step: Some(&allow),
                };
                let r = s.resume(&mut probe, &inputs, budget);
                let ns = ns + t1.elapsed().as_nanos() as u64;
                if matches!(r, Found::Paused) {
                    self.search = Some((s, why, ns));
                    None
                } else {
                    Some((r, why, ns, false))
                }
            } else {
                None
            };
            if let Some((r, why, ns, retried)) = result {
                // An adoption the cap cut short waits for the next cycle, once.
                probe.cut = false;
                let adopt = |this: &mut Self, probe: &mut Probe, p: &TimedPlan, r: &Found| {
                    let ok = this.adopt(probe, p.clone(), obs.q, now);
                    if probe.cut && !retried {
                        this.found = Some((r.clone(), why, ns));
                    }
                    ok
                };
                match &r {
                    Found::Paused => {}
                    Found::Plan(p) => {
                        let better = self.escape.is_some()
                            || self
                                .plan
                                .as_ref()
                                .is_none_or(|cur| p.arrival() + 0.02 < cur.arrival());
                        if better && adopt(self, &mut probe, p, &r) {
                            self.stats.plans += 1;
                            if why != Why::First {
                                self.stats.replans += 1;
                                self.stats.replan_ns.push(ns);
                            }
                        }
                        self.next_search = now + st.improve_every_s;
                    }
                    Found::Partial(p) => {
                        // Toward a goal that cannot be reached from here now: only when there
                        // is nothing better to do, and the full search again soon.
                        if (self.plan.is_none() || self.escape.is_some())
                            && adopt(self, &mut probe, p, &r)
                        {
                            self.stats.plans += 1;
                            self.escape = Some(ControlState::Detouring);
                        }
                        self.next_search = now + self.perception.model().period_s().min(0.05);
                    }
                    Found::NoWay => {
                        self.next_search = now + self.perception.model().period_s().min(0.05);
                        // No way at all, every entry into the goal where arm_1 stands (a
                        // parked arm_1 beside the target): entries further out, once a target.
                        if !self.widen_if_blocked(&mut probe, &belief, now)
                            && self.plan.is_none()
                            && self.settings.features.shortcut
                        {
                            self.approach(&mut probe, &belief, obs.q, now);
                        }
                    }
                }
            }
            // 4. The straight way, every tenth cycle, with work left.
            if self.settings.features.shortcut
                && self.search.is_none()
                && self.cycle % 10 == 0
                && self.plan.is_some()
                && probe.work + 20 < st.cycle_work
            {
                self.shortcut(&mut probe, &belief, obs.q, now);
            }
            planning_ns += t0.elapsed().as_nanos() as u64;
        }
        self.stats.plan_ns += planning_ns;
        self.stats.work.plan_max = self.stats.work.plan_max.max(probe.work);
        let planned = probe.work;
        self.stats.work.cuts += probe.cuts;
        // The governor is never cut: what it allows is what keeps the arm safe.
        probe.limit = usize::MAX;
        // 5. Where to head.
        let (target, mut state) = self.heading(obs.q, now);
        // 6. The governor.
        let s = &self.settings.separation;
        let dir: Vec<f64> = target.iter().zip(obs.q).map(|(a, b)| a - b).collect();
        let m = dir.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let (scale, sensed) = self.govern(&mut probe, obs.q, &target, now);
        self.stats.work.max = self.stats.work.max.max(probe.work);
        self.stats.work.govern_max = self.stats.work.govern_max.max(probe.work - planned);
        let stopped = m > 1e-12 && scale <= 1e-3;
        let setpoint: Vec<f64> = if m <= 1e-12 {
            target.clone()
        } else if stopped {
            obs.q.to_vec()
        } else {
            let h = (scale * s.joint_speed * s.control_dt_s).min(m);
            obs.q.iter().zip(&dir).map(|(q, d)| q + d * h / m).collect()
        };
        if stopped {
            if !self.telemetry.stopped {
                self.stats.stops += 1;
            }
            state = ControlState::Stopped;
        }
        if let Some(e) = self.escape.filter(|_| state != ControlState::Stopped) {
            state = e;
        }
        self.state = state;
        self.telemetry = Telemetry {
            sensed_distance_m: sensed,
            safety_m: 0.0,
            speed_scale: if stopped { 0.0 } else { scale },
            stopped,
            evading: matches!(state, ControlState::Evading | ControlState::BackingOff),
            state: Some(state),
            arm1_estimate: if self.estimated {
                self.track.last_q().map(<[f64]>::to_vec)
            } else {
                None
            },
        };
        // The setpoint is out: this frame's readings to the estimate's worker.
        if let Some(w) = self.estimator.as_mut().filter(|_| hand) {
            w.hand(now, obs.q, obs.readings);
        }
        setpoint
    }

    fn stats(&self) -> ControllerStats {
        self.stats.clone()
    }

    fn path(&self) -> Vec<u32> {
        self.plan.as_ref().map(TimedPlan::nodes).unwrap_or_default()
    }

    fn obstacles(&self) -> Vec<[f64; 3]> {
        self.perception.points_xyz()
    }

    fn telemetry(&self) -> Telemetry {
        self.telemetry.clone()
    }

    fn waited_ns(&self) -> u64 {
        self.waited_ns
    }
}
