//! The space-time layer of SERA's controller: where arm_1 will be, and *when* arm_2 may go.
//!
//! - [`Belief`]: what arm_2 believes arm_1 may occupy at a time — arm_1's own geometry
//!   along the line its joint states say it is on ([`ArmTrack`], for the `joint-states`
//!   perception and the oracle), or sensed points whose radii grow at their approach
//!   speeds (the sensors). Both answer one question: the distance from arm_2 at `q` to what
//!   arm_1 may occupy at `t`, the prediction's uncertainty at `t` taken off
//!   ([`Probe::clearance`]).
//! - [`Probe::timed_free`]: a straight motion of arm_2 at a known time keeps a margin from
//!   that, checked by conservative advancement *in time* (the omniscient planner's check,
//!   driven by the prediction instead of the told motion): at a time `τ` the clearance is
//!   `c`, and neither arm_2's links nor what arm_1 may occupy move faster than the bound
//!   `B`, so nothing comes within the margin before `τ + (c − margin) / B`.
//! - [`Search`]: an anytime A\* on the roadmap in space and time. A state is a node reached
//!   at a time; moving along an edge takes its max-norm time at full speed; waiting is a
//!   move (when the way ahead is predicted to clear, the search finds the departure
//!   [`WAITS_S`] later that makes it free), so waiting, going round and backing off are
//!   compared by one figure, the arrival time. Its heuristic is the roadmap's exact static
//!   time to the goal (a Dijkstra per target), so an unblocked search expands about the
//!   path's own nodes.
//! - [`govern_track`]: the speed a known arm_1 allows (ISO/TS 15066 speed and separation
//!   monitoring with directed speeds): arm_2's braking motion — on for the reaction time,
//!   then braking to rest — must keep the margin from arm_1 both if arm_1 goes on as it
//!   goes and if it stops at any moment arm_2 cannot yet have seen.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use nalgebra::Point3;
use sera_graph::roadmap::max_joint_change;
use sera_graph::Roadmap;
use sera_scene::{Owner, PairMask, QueryContext, Scene, SweptSettings};

use crate::track::ArmTrack;

/// Clearance within this of the margin counts as breaking it (m), so that conservative
/// advancement never crawls toward the margin.
pub const TOLERANCE_M: f64 = 1e-4;

/// A timed check's tolerance (m): a motion that comes within this of its margin is not
/// free, so that its conservative advancement takes a bounded number of steps (at most
/// `CHECK_STATES`, else it is not free either) instead of crawling toward the margin.
pub const CHECK_TOLERANCE_M: f64 = 0.003;

/// The most states a timed check takes (one that needs more is not free).
pub const CHECK_STATES: usize = 64;

/// The most states a static check (the table, arm_2 itself) takes before it counts as not
/// free.
pub const STATIC_STATES: usize = 400;

/// The governor's tolerance (m): a braking motion that comes within this of the margin
/// does not pass, so that its conservative advancement takes at most a few dozen steps
/// (within `GOVERN_STEPS`) instead of crawling toward the margin.
pub const GOVERN_TOLERANCE_M: f64 = 0.003;

/// The most steps of conservative advancement the governor takes for one braking motion;
/// one that needs more is not allowed.
pub const GOVERN_STEPS: usize = 64;

/// Expansions a search spends when its goal is blocked for good, looking for the best
/// partial plan.
pub const BLOCKED_GOAL_EXPANSIONS: usize = 400;

/// The departures a blocked move may wait for, after the earliest (s).
pub const WAITS_S: [f64; 7] = [0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2];

/// A sensed point of arm_1 as the space-time layer sees it: its radius at time `t` is
/// `r0 + v_h · (clamp(t, seen, until) − seen)`, closing in at its approach speed from when it
/// was seen until `until`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointObs {
    /// Where (world).
    pub p: Point3<f64>,
    /// Radius when seen (m): what the point stands for beyond the margin.
    pub r0: f64,
    /// Approach speed (m/s).
    pub v_h: f64,
    /// When seen (s).
    pub seen: f64,
    /// Until when it keeps closing in (s).
    pub until: f64,
}

impl PointObs {
    /// Its radius at `t` (m).
    pub fn radius(&self, t: f64) -> f64 {
        self.r0 + self.v_h * (t.clamp(self.seen, self.until.max(self.seen)) - self.seen)
    }
}

/// What arm_2 believes arm_1 may occupy, now and ahead (a snapshot: searches keep the one
/// they started with, so that their checks agree with each other).
#[derive(Debug, Clone)]
pub enum Belief {
    /// Nothing known (free space).
    Nothing,
    /// arm_1 known by its joints, predicted at `now`.
    Arm {
        /// The track.
        track: ArmTrack,
        /// When the prediction is made (s).
        now: f64,
    },
    /// Sensed points.
    Points {
        /// The points (their radii capped, see [`Belief::capped`]).
        points: Vec<PointObs>,
    },
    /// Sensed points, and beside them an estimated arm_1 that is not trusted to stand for
    /// arm_1 but is kept clear of as well (the estimate's guard,
    /// [`crate::Spacetime::estimate_guard`]): what may be occupied is the union of both.
    Guarded {
        /// The points (their radii capped, see [`Belief::capped`]).
        points: Vec<PointObs>,
        /// The estimated arm_1.
        track: ArmTrack,
        /// When its prediction is made (s).
        now: f64,
    },
}

impl Belief {
    /// Sensed points whose radius reaches nearer than `margin` to arm_2 at `q` now have it
    /// cut back to that, so that where the arm is, and anywhere no nearer any point, stays
    /// allowed: an arm already too near can always move away (the paper's controller caps
    /// its node radii the same way; the governor keeps the separation). A known arm_1 is
    /// kept as it is.
    pub fn capped(self, probe: &mut Probe, q: &[f64], now: f64, margin: f64) -> Belief {
        let cap = |probe: &mut Probe, points: &mut [PointObs]| {
            probe.solo.set_configuration(&[q]);
            for o in points {
                let d = probe.point_distance(&o.p);
                let r = o.radius(now);
                let allowed = (d - margin - 1e-3).max(0.0);
                if r > allowed {
                    // The radius now is `allowed`; growth on top of it as before.
                    o.r0 -= r - allowed;
                }
            }
        };
        match self {
            Belief::Points { mut points } => {
                cap(probe, &mut points);
                Belief::Points { points }
            }
            Belief::Guarded {
                mut points,
                track,
                now: at,
            } => {
                cap(probe, &mut points);
                Belief::Guarded {
                    points,
                    track,
                    now: at,
                }
            }
            b => b,
        }
    }

    fn points_approach(points: &[PointObs]) -> f64 {
        points.iter().map(|p| p.v_h).fold(0.0, f64::max)
    }

    fn points_static_from(points: &[PointObs]) -> f64 {
        points
            .iter()
            .filter(|p| p.v_h > 0.0)
            .map(|p| p.until)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// How fast what arm_1 may occupy can close in on a point that stands (m/s).
    pub fn approach_m_s(&self) -> f64 {
        match self {
            Belief::Nothing => 0.0,
            Belief::Arm { track, .. } => track.approach_m_s(),
            Belief::Points { points, .. } => Self::points_approach(points),
            Belief::Guarded { points, track, .. } => {
                Self::points_approach(points).max(track.approach_m_s())
            }
        }
    }

    /// Does anything move (is a check's answer time-dependent)?
    pub fn moving(&self) -> bool {
        self.approach_m_s() > 0.0
    }

    /// Does `other` (a later belief, at `now`) say what this one says, from `now` on? A
    /// known arm_1 predicted where it was predicted (now and at the end of the line, within
    /// a millimetre-sized joint tolerance), or the same sensed points.
    pub fn agrees(&self, other: &Belief, now: f64) -> bool {
        const TOL_RAD: f64 = 2e-3;
        // Both lines the same from now to where this one's prediction ends (beyond, this one
        // has arm_1 stop there: a plan checked against it is checked again within
        // [`RECHECK_S`](crate::controller::RECHECK_S) anyway).
        let same_line = |a: &ArmTrack, na: f64, b: &ArmTrack, nb: f64| {
            let (mut qa, mut qb) = (Vec::new(), Vec::new());
            [now, (na + a.horizon_s).max(now)].iter().all(|&t| {
                a.predict(na, t, &mut qa)
                    && b.predict(nb, t, &mut qb)
                    && max_joint_change(&qa, &qb) <= TOL_RAD
            })
        };
        match (self, other) {
            (Belief::Nothing, Belief::Nothing) => true,
            (Belief::Arm { track: a, now: na }, Belief::Arm { track: b, now: nb }) => {
                same_line(a, *na, b, *nb)
            }
            (Belief::Points { points: a, .. }, Belief::Points { points: b, .. }) => a == b,
            (
                Belief::Guarded {
                    points: pa,
                    track: a,
                    now: na,
                },
                Belief::Guarded {
                    points: pb,
                    track: b,
                    now: nb,
                },
            ) => pa == pb && same_line(a, *na, b, *nb),
            _ => false,
        }
    }

    /// From when on nothing it says changes any more (s): past it, a configuration's
    /// clearance is one number.
    pub fn static_from(&self) -> f64 {
        match self {
            Belief::Nothing => f64::NEG_INFINITY,
            Belief::Arm { track, now } => track.static_from(*now),
            Belief::Points { points } => Self::points_static_from(points),
            Belief::Guarded { points, track, now } => {
                Self::points_static_from(points).max(track.static_from(*now))
            }
        }
    }

    /// Is there anything at all?
    pub fn is_empty(&self) -> bool {
        match self {
            Belief::Nothing => true,
            Belief::Arm { track, .. } => !track.known(),
            Belief::Points { points, .. } => points.is_empty(),
            Belief::Guarded { points, track, .. } => points.is_empty() && !track.known(),
        }
    }
}

/// One straight motion of a timed plan's end: arm_2 at `q` from `arrive` to `depart`.
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoint {
    /// Configuration.
    pub q: Vec<f64>,
    /// When the arm arrives there (s).
    pub arrive: f64,
    /// When it leaves (s; `arrive` when it does not wait).
    pub depart: f64,
    /// The roadmap node, when it is one.
    pub node: Option<u32>,
}

impl Waypoint {
    /// A waypoint at `q` passed at `t` without waiting.
    pub fn passing(q: Vec<f64>, t: f64, node: Option<u32>) -> Self {
        Self {
            q,
            arrive: t,
            depart: t,
            node,
        }
    }
}

/// arm_2's timed plan: straight motions at full speed between waypoints, waiting at them
/// between `arrive` and `depart`. The first waypoint is where the plan starts.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TimedPlan {
    /// The waypoints, in order.
    pub wps: Vec<Waypoint>,
}

impl TimedPlan {
    /// One straight motion from `from` at `t0` to `to` (roadmap node `node`, if it is one),
    /// taking `dur`: a shortcut, an approach, a way out.
    pub fn straight(from: &[f64], to: Vec<f64>, t0: f64, dur: f64, node: Option<u32>) -> Self {
        Self {
            wps: vec![
                Waypoint::passing(from.to_vec(), t0, None),
                Waypoint::passing(to, t0 + dur, node),
            ],
        }
    }

    /// When the plan arrives at its last waypoint (s).
    pub fn arrival(&self) -> f64 {
        self.wps.last().map_or(f64::INFINITY, |w| w.arrive)
    }

    /// The roadmap nodes it passes.
    pub fn nodes(&self) -> Vec<u32> {
        self.wps.iter().filter_map(|w| w.node).collect()
    }

    /// Total time spent waiting (s).
    pub fn waiting_s(&self) -> f64 {
        self.wps.iter().map(|w| w.depart - w.arrive).sum()
    }
}

/// The largest point speed of an arm (per-link, per-joint lever bounds) moving by `dq` in
/// `dt` (m/s).
pub fn point_speed(levers: &[Vec<f64>], dq: &[f64], dt: f64) -> f64 {
    if dt <= 0.0 {
        return if dq.iter().all(|x| *x == 0.0) {
            0.0
        } else {
            f64::INFINITY
        };
    }
    levers
        .iter()
        .map(|row| row.iter().zip(dq).map(|(r, d)| r * d.abs()).sum::<f64>())
        .fold(0.0, f64::max)
        / dt
}

/// Sensed points one unit of a probe's work stands for beyond the first: a query of 32
/// points against arm_2's links takes about what one of a few points does twice (measured
/// in searches on the 42 ultrasonic sensors: 0.9 µs a unit with fewer than 10 points,
/// 2.4 µs with 30–39, 7–9 µs in the cycles whose CPU time passed 1 ms).
pub const POINTS_PER_UNIT: usize = 32;

/// Queries of the space-time layer: the whole scene (arm_1 predicted beside arm_2) and
/// arm_2 alone with the statics (sensed points, the static checks), with their buffers and
/// a count of the work done (each clearance query or swept state counts one), which bounds
/// a control cycle.
#[derive(Debug)]
pub struct Probe<'s> {
    /// The whole scene.
    pub full: QueryContext<'s>,
    /// arm_2 alone with the statics.
    pub solo: QueryContext<'s>,
    /// arm_1's index in the whole scene.
    other: usize,
    /// arm_2's lever bounds.
    levers: Vec<Vec<f64>>,
    q1: Vec<f64>,
    q: Vec<f64>,
    /// Clearance queries and swept states so far (each weighted by [`Probe::weight`]).
    pub work: usize,
    /// The most work the checks may reach ([`Probe::work`]; unlimited by default): a timed
    /// or static check, a way out's room or a braking check that would pass it stops
    /// undecided, answers "not free" and sets [`Probe::cut`]. A control cycle sets it so
    /// that what it plans is bounded whatever its phases meet
    /// ([`crate::Spacetime::cycle_cap`]).
    pub limit: usize,
    /// A check stopped at [`Probe::limit`] since this was last cleared.
    pub cut: bool,
    /// Checks stopped at [`Probe::limit`], in all.
    pub cuts: usize,
    /// What one query counts for: 1 on a scene whose arms are cuboids, 2 when they have
    /// hulls or meshes (whose queries take about twice as long: the geometry benchmark's
    /// ratio), so that a cycle's work stands for about the same time on every scene.
    pub weight: usize,
    /// What one state of a two-arm swept check counts for: [`Probe::weight`] times the
    /// scene's arm–arm pairs over [`REFERENCE_PAIRS`], rounded up. Each state bounds every
    /// pair's motion, where a clearance query refines only the few pairs that may be
    /// nearest: on a pair of 11-link arms a state costs 2.5 times what it does between two
    /// 7-link arms (measured: 6.6 against 2.4 µs a unit at the same weight).
    pub swept_weight: usize,
}

/// The arm–arm pairs of the scenes a unit of work was measured on (two arms of 7 links).
pub const REFERENCE_PAIRS: usize = 49;

impl<'s> Probe<'s> {
    /// Queries of arm `arm` of `full`, whose alone-with-statics scene is `solo`.
    pub fn new(full: &'s Scene, solo: &'s Scene, arm: usize) -> Self {
        let weight = if full
            .bodies
            .iter()
            .all(|b| matches!(b.owner, Owner::Static { .. }) || b.cuboid.is_some())
        {
            1
        } else {
            2
        };
        let links = |a: usize| {
            full.bodies
                .iter()
                .filter(|b| matches!(b.owner, Owner::Arm { arm, .. } if arm == a))
                .count()
        };
        Self {
            full: QueryContext::new(full),
            solo: QueryContext::new(solo),
            other: usize::from(arm == 0),
            levers: full.arms[arm].displacement_bounds.clone(),
            q1: Vec::new(),
            q: Vec::new(),
            work: 0,
            limit: usize::MAX,
            cut: false,
            cuts: 0,
            weight,
            swept_weight: (weight * links(0) * links(1))
                .div_ceil(REFERENCE_PAIRS)
                .max(weight),
        }
    }

    fn mark_cut(&mut self) {
        self.cut = true;
        self.cuts += 1;
    }

    /// Work left before [`Probe::limit`].
    pub fn room(&self) -> usize {
        self.limit.saturating_sub(self.work)
    }

    /// arm_2's largest point speed moving by `dq` in `dt` (m/s).
    pub fn arm_speed(&self, dq: &[f64], dt: f64) -> f64 {
        point_speed(&self.levers, dq, dt)
    }

    /// arm_2's largest point speed per rad/s of its fastest joint along `dir`.
    pub fn lever(&self, dir: &[f64]) -> f64 {
        let m = dir.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if m <= 0.0 {
            0.0
        } else {
            point_speed(&self.levers, dir, m)
        }
    }

    /// Distance from arm_2's links (at `solo`'s configuration) to `p`: exact for cuboids
    /// and any other shape (parry's point query).
    pub fn point_distance(&self, p: &Point3<f64>) -> f64 {
        self.solo.arm_point_distance(p, f64::INFINITY)
    }

    /// The distance from arm_2 at `q2` to what `belief` says arm_1 may occupy at `t`, its
    /// uncertainty at `t` taken off (m; infinite when nothing is known).
    pub fn clearance(&mut self, belief: &Belief, q2: &[f64], t: f64) -> f64 {
        self.work += self.weight;
        match belief {
            Belief::Nothing => f64::INFINITY,
            Belief::Guarded { points, track, now } => {
                // Two queries.
                self.work += self.weight;
                let a = self.track_clearance(track, *now, q2, t);
                a.min(self.points_clearance(points, q2, t))
            }
            Belief::Arm { track, now } => self.track_clearance(track, *now, q2, t),
            Belief::Points { points } => self.points_clearance(points, q2, t),
        }
    }

    /// [`Self::clearance`] to a known arm_1 (one query).
    fn track_clearance(&mut self, track: &ArmTrack, now: f64, q2: &[f64], t: f64) -> f64 {
        let mut q1 = std::mem::take(&mut self.q1);
        if !track.predict(now, t, &mut q1) {
            self.q1 = q1;
            return f64::INFINITY;
        }
        let c = {
            let qs: [&[f64]; 2] = if self.other == 0 {
                [&q1, q2]
            } else {
                [q2, &q1]
            };
            self.full.distance_with(&qs, PairMask::ARM_ARM)
        };
        self.q1 = q1;
        c - track.growth(now, t)
    }

    /// [`Self::clearance`] to sensed points (one query, and one more for every
    /// [`POINTS_PER_UNIT`] points: its cost grows with them).
    fn points_clearance(&mut self, points: &[PointObs], q2: &[f64], t: f64) -> f64 {
        if points.is_empty() {
            return f64::INFINITY;
        }
        self.work += self.weight * (points.len() / POINTS_PER_UNIT);
        self.solo.set_configuration(&[q2]);
        // Each point's distance is needed only where it beats the best so far (the bound
        // skips the links far from it; the minimum is the same).
        let mut best = f64::INFINITY;
        for o in points {
            let r = o.radius(t);
            best = best.min(self.solo.arm_point_distance(&o.p, best + r) - r);
        }
        best
    }

    /// Does arm_2 moving straight from `a` (at `t0`) to `b` (at `t1`) at constant speed keep
    /// `margin` from what arm_1 may occupy at every instant? (`a == b`: standing there.)
    pub fn timed_free(
        &mut self,
        belief: &Belief,
        a: &[f64],
        b: &[f64],
        t0: f64,
        t1: f64,
        margin: f64,
    ) -> bool {
        match belief {
            Belief::Nothing => true,
            Belief::Arm { track, now } => self.track_free(track, *now, a, b, t0, t1, margin),
            // (The estimated arm's approach bounds how fast it closes in, as a point's does.)
            Belief::Points { .. } | Belief::Guarded { .. } => {
                self.advance_free(belief, a, b, t0, t1, margin)
            }
        }
    }

    /// [`Self::timed_free`] against a known arm_1: its predicted motion is piecewise
    /// straight in joint space (pieces end where a joint reaches its limit and where the
    /// prediction stops), so each piece beside arm_2's is one two-arm swept check (the
    /// scene's conservative advancement with per-pair speed bounds), its margin grown by
    /// the prediction's uncertainty at the piece's end.
    #[allow(clippy::too_many_arguments)]
    fn track_free(
        &mut self,
        track: &ArmTrack,
        now: f64,
        a: &[f64],
        b: &[f64],
        t0: f64,
        t1: f64,
        margin: f64,
    ) -> bool {
        if !track.known() {
            return true;
        }
        let dur = (t1 - t0).max(0.0);
        // Breakpoints: joints reaching their limits, the end of the prediction, and no piece
        // longer than 0.25 s (the uncertainty grows along it).
        let mut cuts = vec![t0, t1];
        cuts.extend(track.breaks(now, t0, t1));
        if track.moving() {
            let mut t = t0 + 0.25;
            while t < t1 {
                cuts.push(t);
                t += 0.25;
            }
        }
        cuts.sort_by(f64::total_cmp);
        cuts.dedup_by(|x, y| (*x - *y).abs() < 1e-9);
        let (mut q1a, mut q1b) = (Vec::new(), Vec::new());
        let lerp = |t: f64| -> Vec<f64> {
            let s = if dur > 0.0 {
                ((t - t0) / dur).clamp(0.0, 1.0)
            } else {
                1.0
            };
            a.iter().zip(b).map(|(x, y)| x + s * (y - x)).collect()
        };
        if cuts.len() == 1 || !track.moving() && a == b {
            // One state: nothing moves.
            return self.clearance(
                &Belief::Arm {
                    track: track.clone(),
                    now,
                },
                a,
                t0,
            ) >= margin + TOLERANCE_M;
        }
        for w in cuts.windows(2) {
            let (ta, tb) = (w[0], w[1]);
            track.predict(now, ta, &mut q1a);
            track.predict(now, tb, &mut q1b);
            let (q2a, q2b) = (lerp(ta), lerp(tb));
            let m = margin + track.growth(now, tb);
            // Within the limit: the states left, at most the check's own.
            let states = (self.room() / self.swept_weight).min(CHECK_STATES);
            if states == 0 {
                self.mark_cut();
                return false;
            }
            let (qa, qb): ([&[f64]; 2], [&[f64]; 2]) = if self.other == 0 {
                ([&q1a, &q2a], [&q1b, &q2b])
            } else {
                ([&q2a, &q1a], [&q2b, &q1b])
            };
            let r = self.full.swept_check(
                &qa,
                &qb,
                PairMask::ARM_ARM,
                &SweptSettings {
                    margin_m: m,
                    tolerance_m: CHECK_TOLERANCE_M,
                    max_states: states,
                },
            );
            match r {
                sera_scene::SweptOutcome::Free { states_checked } => {
                    self.work += states_checked * self.swept_weight;
                }
                sera_scene::SweptOutcome::Collision {
                    states_checked, a, ..
                } => {
                    self.work += states_checked * self.swept_weight;
                    // Stopped by the limit before the check's own count of states.
                    if states < CHECK_STATES && stopped_at_max(&a) {
                        self.mark_cut();
                    }
                    return false;
                }
            }
        }
        true
    }

    /// [`Self::timed_free`] by conservative advancement in time on [`Self::clearance`] with
    /// one bound for the whole motion (the sensed points' way).
    fn advance_free(
        &mut self,
        belief: &Belief,
        a: &[f64],
        b: &[f64],
        t0: f64,
        t1: f64,
        margin: f64,
    ) -> bool {
        if belief.is_empty() {
            return true;
        }
        let dur = (t1 - t0).max(0.0);
        let dq: Vec<f64> = b.iter().zip(a).map(|(x, y)| x - y).collect();
        let bound = belief.approach_m_s()
            + if dur > 0.0 {
                self.arm_speed(&dq, dur)
            } else {
                0.0
            };
        let mut q = std::mem::take(&mut self.q);
        let mut tau = t0;
        let mut ok = false;
        for _ in 0..CHECK_STATES {
            if self.work >= self.limit {
                self.mark_cut();
                break;
            }
            let s = if dur > 0.0 { (tau - t0) / dur } else { 1.0 };
            q.clear();
            q.extend(a.iter().zip(&dq).map(|(x, d)| x + s * d));
            let c = self.clearance(belief, &q, tau);
            if c < margin + CHECK_TOLERANCE_M {
                break;
            }
            if tau >= t1 || bound <= 0.0 {
                ok = true;
                break;
            }
            tau = (tau + (c - margin) / bound).min(t1);
        }
        self.q = q;
        ok
    }

    /// The smallest clearance arm_2 keeps over the next `horizon` seconds moving from `q`
    /// straight to `to` at `speed` (rad/s, fastest joint) and staying there, sampled every
    /// `step` seconds (to compare ways out); stopping early once it is no more than `beat`;
    /// from the first sample after `q` when `leaving` (every way out starts where the arm
    /// stands, so the clearance there is shared by all of them).
    #[allow(clippy::too_many_arguments)]
    pub fn room_along(
        &mut self,
        belief: &Belief,
        q: &[f64],
        to: &[f64],
        now: f64,
        speed: f64,
        horizon: f64,
        step: f64,
        beat: f64,
        leaving: bool,
    ) -> f64 {
        let dur = max_joint_change(q, to) / speed;
        let n = (horizon / step).ceil().max(1.0) as usize;
        let mut x = Vec::with_capacity(q.len());
        let mut room = f64::INFINITY;
        for k in usize::from(leaving && dur > 0.0)..=n {
            if self.work >= self.limit {
                // Not measured to the end: no room is claimed.
                self.mark_cut();
                return f64::NEG_INFINITY;
            }
            let tau = horizon * k as f64 / n as f64;
            let s = if dur > 0.0 { (tau / dur).min(1.0) } else { 1.0 };
            x.clear();
            x.extend(q.iter().zip(to).map(|(a, b)| a + s * (b - a)));
            room = room.min(self.clearance(belief, &x, now + tau));
            if room <= beat {
                break;
            }
        }
        room
    }

    /// The straight motion `a → b` free of the table and arm_2 itself (swept check).
    pub fn static_free(&mut self, a: &[f64], b: &[f64]) -> bool {
        self.static_free_within(a, b, STATIC_STATES * self.weight) == Some(true)
    }

    /// [`Self::static_free`] within `work` units: `None` when the check would take more
    /// (undecided: it is stopped there).
    pub fn static_free_within(&mut self, a: &[f64], b: &[f64], work: usize) -> Option<bool> {
        let limited = work > self.room();
        let work = work.min(self.room());
        if work < self.weight {
            if limited {
                self.mark_cut();
            }
            return None;
        }
        let settings = SweptSettings {
            max_states: work / self.weight,
            ..SweptSettings::default()
        };
        match self.solo.swept_check(&[a], &[b], PairMask::ALL, &settings) {
            sera_scene::SweptOutcome::Free { states_checked } => {
                self.work += states_checked * self.weight;
                Some(true)
            }
            sera_scene::SweptOutcome::Collision {
                states_checked, a, ..
            } => {
                self.work += states_checked * self.weight;
                let stopped = stopped_at_max(&a);
                if stopped && limited {
                    self.mark_cut();
                }
                (!stopped).then_some(false)
            }
        }
    }
}

/// The swept check stops at its `max_states` by reporting a collision of no link.
fn stopped_at_max(a: &sera_scene::LinkRef) -> bool {
    a.arm.is_none() && a.name == "max_states reached"
}

/// The roadmap as the space-time search reads it: adjacency rows and, per target, the
/// nodes that reach the goal straight and the static time to the goal from every node.
#[derive(Debug, Clone)]
pub struct Graph {
    offsets: Vec<u32>,
    targets: Vec<u32>,
    /// Each edge's time at full speed per rad/s (its largest joint change), beside `targets`.
    times: Vec<f64>,
    /// Every node's joints, one row of `dof` after another (for [`Graph::nearest_to`]).
    flat: Vec<f64>,
    dof: usize,
}

impl Graph {
    /// The adjacency of `roadmap`.
    pub fn new(roadmap: &Roadmap) -> Self {
        let n = roadmap.nodes.len();
        let mut degree = vec![0u32; n + 1];
        for &(a, b, _) in &roadmap.edges {
            degree[a as usize + 1] += 1;
            degree[b as usize + 1] += 1;
        }
        for i in 0..n {
            degree[i + 1] += degree[i];
        }
        let mut fill = degree.clone();
        let mut targets = vec![0u32; roadmap.edges.len() * 2];
        for &(a, b, _) in &roadmap.edges {
            for (x, y) in [(a, b), (b, a)] {
                targets[fill[x as usize] as usize] = y;
                fill[x as usize] += 1;
            }
        }
        let times = (0..n)
            .flat_map(|i| {
                let (a, b) = (degree[i] as usize, degree[i + 1] as usize);
                let qi = &roadmap.nodes[i].q;
                targets[a..b]
                    .iter()
                    .map(move |&j| max_joint_change(qi, &roadmap.nodes[j as usize].q))
            })
            .collect();
        let dof = roadmap.nodes.first().map_or(0, |n| n.q.len());
        let flat = if roadmap.nodes.iter().all(|n| n.q.len() == dof) {
            roadmap
                .nodes
                .iter()
                .flat_map(|n| n.q.iter().copied())
                .collect()
        } else {
            Vec::new()
        };
        Self {
            offsets: degree,
            targets,
            times,
            flat,
            dof,
        }
    }

    /// The neighbours of node `i`.
    pub fn neighbours(&self, i: u32) -> &[u32] {
        let (a, b) = (
            self.offsets[i as usize] as usize,
            self.offsets[i as usize + 1] as usize,
        );
        &self.targets[a..b]
    }

    /// The `k` nodes nearest `q` (max-norm), nearest first.
    pub fn nearest(roadmap: &Roadmap, q: &[f64], k: usize) -> Vec<(f64, u32)> {
        let d: Vec<(f64, u32)> = roadmap
            .nodes
            .iter()
            .enumerate()
            .map(|(i, n)| (max_joint_change(&n.q, q), i as u32))
            .collect();
        nearest_first(d, k)
    }

    /// [`Graph::nearest`] for the roadmap this graph was made from: the same answer, bit
    /// for bit and in the same order, from the joints laid out in one array (a scan of
    /// the roadmap's nodes follows a pointer per node).
    pub fn nearest_to(&self, roadmap: &Roadmap, q: &[f64], k: usize) -> Vec<(f64, u32)> {
        let n = roadmap.nodes.len();
        if self.dof == 0 || self.flat.len() != n * self.dof {
            return Self::nearest(roadmap, q, k);
        }
        let d: Vec<(f64, u32)> = self
            .flat
            .chunks_exact(self.dof)
            .enumerate()
            .map(|(i, row)| (max_joint_change(row, q), i as u32))
            .collect();
        nearest_first(d, k)
    }

    /// The static time to the goal from every node (s at `speed`), at once (see
    /// [`FieldJob`]).
    pub fn time_field(&self, entries: &[(u32, f64)], speed: f64) -> Vec<f64> {
        let mut job = FieldJob::new(self.offsets.len() - 1, entries);
        while !job.run(self, speed, usize::MAX) {}
        job.field
    }
}

/// The `k` smallest of `(distance, node)`, smallest first.
fn nearest_first(mut d: Vec<(f64, u32)>, k: usize) -> Vec<(f64, u32)> {
    let k = k.min(d.len());
    if k == 0 {
        return Vec::new();
    }
    d.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
    d.truncate(k);
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    d
}

/// The static time to the goal from every node (s at `speed`), a Dijkstra from the goal's
/// entries `(node, time of its straight motion to the goal)` over edges timed by their
/// largest joint change, run a bounded number of steps at a time. Infinite where the goal
/// cannot be reached.
#[derive(Debug, Clone)]
pub struct FieldJob {
    /// The field so far (final once [`FieldJob::run`] says so).
    pub field: Vec<f64>,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
}

impl FieldJob {
    /// A field over `n` nodes from `entries`.
    pub fn new(n: usize, entries: &[(u32, f64)]) -> Self {
        let mut field = vec![f64::INFINITY; n];
        let mut heap = BinaryHeap::new();
        for &(i, t) in entries {
            if t < field[i as usize] {
                field[i as usize] = t;
                heap.push(Reverse((t.to_bits(), i)));
            }
        }
        Self { field, heap }
    }

    /// Settles at most `pops` nodes; `true` once the field is complete.
    pub fn run(&mut self, graph: &Graph, speed: f64, pops: usize) -> bool {
        for _ in 0..pops {
            let Some(Reverse((k, i))) = self.heap.pop() else {
                return true;
            };
            let g = f64::from_bits(k);
            if g > self.field[i as usize] {
                continue;
            }
            let (a, b) = (
                graph.offsets[i as usize] as usize,
                graph.offsets[i as usize + 1] as usize,
            );
            for (&j, &w) in graph.targets[a..b].iter().zip(&graph.times[a..b]) {
                let gj = g + w / speed;
                if gj < self.field[j as usize] {
                    self.field[j as usize] = gj;
                    self.heap.push(Reverse((gj.to_bits(), j)));
                }
            }
        }
        self.heap.is_empty()
    }
}

/// What one bounded run of a [`Search`] came to.
#[derive(Debug, Clone, PartialEq)]
pub enum Found {
    /// A timed plan to the goal.
    Plan(TimedPlan),
    /// No way to the goal, but one to the node nearest it (by the static time to the goal)
    /// of all those reached, nearer than the start: progress toward a goal that is blocked
    /// now (or seen too coarsely from here).
    Partial(TimedPlan),
    /// No way found (the open set ran empty, or the search's cap was reached).
    NoWay,
    /// The cycle's budget ran out: resume to go on.
    Paused,
}

/// A settled search record: a node reached at `arrive`, left from its parent at
/// `depart_parent`.
#[derive(Debug, Clone, Copy)]
struct Rec {
    node: u32,
    arrive: f64,
    depart_parent: f64,
    parent: u32,
}

/// A motion not checked yet (lazy A\*: a motion is checked only when it is the best in the
/// queue): from settled record `parent`, leaving at `depart` for `node`; standing at the
/// parent is known free until `stood`; `waits` later departures were tried before.
#[derive(Debug, Clone, Copy)]
struct Pending {
    node: u32,
    parent: u32,
    depart: f64,
    stood: f64,
    waits: u8,
}

/// Whether the governor lets the arm take a motion `from → to` now (its first step).
pub type FirstStep<'a> = &'a dyn Fn(&mut Probe, &[f64], &[f64]) -> bool;

/// Everything a [`Search`] reads besides its own state.
#[derive(Clone, Copy)]
pub struct SearchInputs<'a> {
    /// The roadmap.
    pub roadmap: &'a Roadmap,
    /// Its adjacency.
    pub graph: &'a Graph,
    /// Static time to the goal per node (s).
    pub field: &'a [f64],
    /// The nodes that reach the goal straight, with that motion's time (s).
    pub goal_in: &'a [(u32, f64)],
    /// arm_2's speed (rad/s of the fastest joint).
    pub speed: f64,
    /// Whether the start may go straight to the goal (off the roadmap).
    pub direct: bool,
    /// The governor's word on a motion out of the start (none: every motion is allowed):
    /// a plan whose first step the governor forbids would hold the arm where it is.
    pub first_step: Option<FirstStep<'a>>,
}

impl std::fmt::Debug for SearchInputs<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SearchInputs")
            .field("nodes", &self.roadmap.nodes.len())
            .field("goal_in", &self.goal_in.len())
            .field("speed", &self.speed)
            .field("direct", &self.direct)
            .field("first_step", &self.first_step.is_some())
            .finish()
    }
}

/// An anytime space-time A\* from a configuration at a time to a goal (see the module
/// docs), lazy: a motion is checked when it comes out of the queue, so each step of the
/// search costs at most one timed check (and a static one for motions off the roadmap).
/// Run it with [`Search::resume`] until it is no longer [`Found::Paused`].
#[derive(Debug, Clone)]
pub struct Search {
    belief: Belief,
    start: Vec<f64>,
    t0: f64,
    goal: Vec<f64>,
    margin: f64,
    /// The margin of motions that leave the start (never more than the clearance there, so
    /// that an arm already too near can move away).
    start_margin: f64,
    /// The margin of the motion into the goal (the governor's own, by default: a target
    /// may lie nearer arm_1 than a plan would otherwise keep; see [`Search::goal_margin`]).
    goal_margin: f64,
    recs: Vec<Rec>,
    pending: Vec<Pending>,
    open: BinaryHeap<Reverse<(u64, u32)>>,
    /// Per node: the arrival of its settled record (infinite while it has none).
    settled: Vec<f64>,
    /// Motions taken out of the queue so far.
    pub expansions: usize,
    /// Nodes the start is joined to (nearest first).
    attach: usize,
    /// The most expansions before giving up.
    pub max_expansions: usize,
    /// Latest arrival searched for (s).
    pub deadline: f64,
    /// Weight of the heuristic (1: A\*).
    pub weight: f64,
    /// A call's first motion whose check the probe's limit cut with at least this much
    /// room left is given up (it does not fit a cycle's work); one cut with less, or any
    /// later motion of a call (checked within the call's budget), waits for the next call.
    pub decide_room: usize,
    /// When the belief stops changing, and past it each node's clearance (NaN: not yet).
    static_from: f64,
    memo: Vec<f64>,
    /// The settled record nearest the goal (static time to it, record).
    nearest: (f64, u32),
}

impl Search {
    /// A search from `start` at `t0` to `goal` against `belief`, keeping `margin` (`clear`:
    /// the clearance at the start now); `nodes`: the roadmap's size.
    pub fn new(
        belief: Belief,
        start: &[f64],
        t0: f64,
        goal: &[f64],
        margin: f64,
        clear: f64,
        nodes: usize,
    ) -> Self {
        let mut s = Self {
            belief,
            start: start.to_vec(),
            t0,
            goal: goal.to_vec(),
            margin,
            start_margin: margin.min(0.9 * clear),
            goal_margin: margin,
            recs: Vec::new(),
            pending: Vec::new(),
            open: BinaryHeap::new(),
            settled: vec![f64::INFINITY; nodes + 2],
            expansions: 0,
            attach: 24,
            max_expansions: 20_000,
            deadline: t0 + 30.0,
            weight: 2.0,
            decide_room: 0,
            static_from: 0.0,
            memo: vec![f64::NAN; nodes + 2],
            nearest: (f64::INFINITY, 0),
        };
        s.static_from = s.belief.static_from();
        s.recs.push(Rec {
            node: nodes as u32,
            arrive: t0,
            depart_parent: t0,
            parent: u32::MAX,
        });
        s.settled[nodes] = t0;
        s
    }

    /// The margin the motion into the goal keeps (at most the plan's): a target lies where
    /// the task puts it, maybe nearer arm_1 than a plan keeps elsewhere (a target 10 cm from a
    /// parked arm_1, sensed points whose radii carry the sensors' uncertainty).
    pub fn goal_margin(mut self, m: f64) -> Self {
        self.goal_margin = m.min(self.margin);
        self
    }

    /// Nodes settled so far.
    pub fn settled_count(&self) -> usize {
        self.recs.len()
    }

    /// The belief it plans against.
    pub fn belief(&self) -> &Belief {
        &self.belief
    }

    /// When it starts (s).
    pub fn t0(&self) -> f64 {
        self.t0
    }

    fn q<'a>(&'a self, inp: &SearchInputs<'a>, id: u32) -> &'a [f64] {
        let n = inp.roadmap.nodes.len() as u32;
        if id == n {
            &self.start
        } else if id == n + 1 {
            &self.goal
        } else {
            &inp.roadmap.nodes[id as usize].q
        }
    }

    /// The clearance of node `id` at `t` (once per node past the belief's changes).
    fn node_clear(&mut self, probe: &mut Probe, inp: &SearchInputs, id: u32, t: f64) -> f64 {
        let known = t >= self.static_from;
        if known && !self.memo[id as usize].is_nan() {
            return self.memo[id as usize];
        }
        let q = self.q(inp, id).to_vec();
        let c = probe.clearance(&self.belief, &q, t);
        if known {
            self.memo[id as usize] = c;
        }
        c
    }

    /// Does the motion from node `a` (leaving at `t0`) to node `b` (arriving at `t1`; the
    /// same node: standing) keep `margin`? From the two ends' clearances first: what moves
    /// at most `B` apart cannot close a gap of `(c_a − m) + (c_b − m) ≥ B·(t1 − t0)` in
    /// between; the exact timed check only when that does not decide it.
    #[allow(clippy::too_many_arguments)]
    fn motion_free(
        &mut self,
        probe: &mut Probe,
        inp: &SearchInputs,
        a: u32,
        b: u32,
        t0: f64,
        t1: f64,
        margin: f64,
    ) -> bool {
        let ca = self.node_clear(probe, inp, a, t0);
        if ca < margin + TOLERANCE_M {
            return false;
        }
        let cb = self.node_clear(probe, inp, b, t1);
        if cb < margin + TOLERANCE_M {
            return false;
        }
        let (qa, qb) = (self.q(inp, a).to_vec(), self.q(inp, b).to_vec());
        let dur = (t1 - t0).max(0.0);
        let dq: Vec<f64> = qb.iter().zip(&qa).map(|(x, y)| x - y).collect();
        let other = if t0 < self.static_from {
            self.belief.approach_m_s()
        } else {
            0.0
        };
        let bound = other * dur
            + if dur > 0.0 {
                probe.arm_speed(&dq, dur) * dur
            } else {
                0.0
            };
        if (ca - margin) + (cb - margin) >= bound + TOLERANCE_M {
            return true;
        }
        probe.timed_free(&self.belief, &qa, &qb, t0, t1, margin)
    }

    fn h(&self, inp: &SearchInputs, id: u32) -> f64 {
        let n = inp.roadmap.nodes.len() as u32;
        if id == n + 1 {
            0.0
        } else if id == n {
            max_joint_change(&self.start, &self.goal) / inp.speed
        } else {
            inp.field[id as usize]
        }
    }

    /// The queue key of pending motion `pi`.
    fn key_of(&self, inp: &SearchInputs, pi: u32) -> f64 {
        let p = self.pending[pi as usize];
        let dur = self.motion_rad(inp, &p) / inp.speed;
        p.depart + dur + self.weight * self.h(inp, p.node)
    }

    /// How far pending motion `p` goes (rad, its largest joint change).
    fn motion_rad(&self, inp: &SearchInputs, p: &Pending) -> f64 {
        max_joint_change(
            self.q(inp, self.recs[p.parent as usize].node),
            self.q(inp, p.node),
        )
    }

    fn push(&mut self, inp: &SearchInputs, p: Pending) {
        let dur = self.motion_rad(inp, &p) / inp.speed;
        let arrive = p.depart + dur;
        let h = self.h(inp, p.node);
        if !h.is_finite() || arrive > self.deadline || arrive >= self.settled[p.node as usize] {
            return;
        }
        let key = arrive + self.weight * h;
        self.pending.push(p);
        self.open
            .push(Reverse((key.to_bits(), (self.pending.len() - 1) as u32)));
    }

    /// Queues every motion out of settled record `ri`.
    fn expand(&mut self, inp: &SearchInputs, ri: u32) {
        let n = inp.roadmap.nodes.len() as u32;
        let (start_id, goal_id) = (n, n + 1);
        let r = self.recs[ri as usize];
        let mut next: Vec<u32> = if r.node == start_id {
            let mut v: Vec<u32> = inp
                .graph
                .nearest_to(inp.roadmap, &self.start, self.attach)
                .into_iter()
                .map(|(_, i)| i)
                .collect();
            if inp.direct {
                v.push(goal_id);
            }
            v
        } else {
            inp.graph.neighbours(r.node).to_vec()
        };
        if r.node != start_id && inp.goal_in.iter().any(|&(i, _)| i == r.node) {
            next.push(goal_id);
        }
        for v in next {
            self.push(
                inp,
                Pending {
                    node: v,
                    parent: ri,
                    depart: r.arrive,
                    stood: r.arrive,
                    waits: 0,
                },
            );
        }
    }

    /// Goes on until a plan is found, none can be, or `budget` units of work (the probe's
    /// count) are spent.
    pub fn resume(&mut self, probe: &mut Probe, inp: &SearchInputs, budget: usize) -> Found {
        let n = inp.roadmap.nodes.len() as u32;
        let (start_id, goal_id) = (n, n + 1);
        if self.recs.len() == 1 && self.open.is_empty() && self.expansions == 0 {
            probe.work += 8; // the start's nearest nodes
                             // A goal blocked for good (what blocks it stays past the belief's changes)
                             // cannot be reached: a short search for the best partial plan.
                             // (A moving arm_1's place at the end of its prediction is a guess: a longer one.)
            let at = self.static_from.max(self.t0);
            if self.node_clear(probe, inp, n + 1, at) < self.goal_margin + TOLERANCE_M {
                let cap = if self.belief.moving() {
                    5 * BLOCKED_GOAL_EXPANSIONS
                } else {
                    BLOCKED_GOAL_EXPANSIONS
                };
                self.max_expansions = self.max_expansions.min(cap);
            }
            self.expand(inp, 0);
        }
        let (begin, until) = (probe.work, probe.work.saturating_add(budget));
        while let Some(Reverse((_, pi))) = self.open.pop() {
            let p = self.pending[pi as usize];
            // The first motion of this call goes ahead whatever is left of the call's
            // budget (one larger than the budget would otherwise wait for ever); every
            // motion's check stops at the probe's limit.
            let first = probe.work == begin;
            // The search's own bookkeeping (the queue, the neighbours queued) counts too.
            probe.work += 1;
            // A motion off the roadmap is checked whole (static and timed): about a unit per
            // 0.05 rad each. One that would not fit what is left of this call's work waits
            // for the next call, unless it is the first of this one.
            let parent = self.recs[p.parent as usize];
            let rad = self.motion_rad(inp, &p);
            let cost = if p.node == goal_id || parent.node == start_id {
                2 * probe.weight * (rad / 0.05).ceil() as usize
            } else {
                0
            };
            if !first && (probe.work >= until || probe.work + cost > until) {
                return self.pause(inp, pi);
            }
            let from = self.q(inp, parent.node).to_vec();
            let to = self.q(inp, p.node).to_vec();
            let dur = rad / inp.speed;
            let arrive = p.depart + dur;
            if arrive >= self.settled[p.node as usize] {
                continue;
            }
            self.expansions += 1;
            if self.expansions > self.max_expansions {
                return self.no_way(inp);
            }
            let margin = match (parent.node == start_id, p.node == goal_id) {
                (true, true) => self.start_margin.min(self.goal_margin),
                (true, false) => self.start_margin,
                (false, true) => self.goal_margin,
                (false, false) => self.margin,
            };
            // Standing at the parent until the departure, then the motion; motions that
            // leave the roadmap against the table and arm_2 itself too (roadmap edges were
            // checked when it was built).
            probe.cut = false;
            let room = probe.room();
            let stands = p.depart <= p.stood + 1e-12
                || self.motion_free(
                    probe,
                    inp,
                    parent.node,
                    parent.node,
                    p.stood,
                    p.depart,
                    margin,
                );
            let ok = stands
                && self.motion_free(probe, inp, parent.node, p.node, p.depart, arrive, margin)
                && (!(parent.node == start_id || p.node == goal_id)
                    || probe.static_free(&from, &to))
                && (parent.node != start_id
                    || inp.first_step.is_none_or(|allow| allow(probe, &from, &to)));
            if probe.cut {
                probe.cut = false;
                if !first || room < self.decide_room {
                    // Undecided: checked again, whole, at the next call.
                    self.expansions -= 1;
                    return self.pause(inp, pi);
                }
                continue; // given up, as a motion that is not free
            }
            if !stands {
                continue; // no later departure from there either
            }
            if ok {
                self.settled[p.node as usize] = arrive;
                self.recs.push(Rec {
                    node: p.node,
                    arrive,
                    depart_parent: p.depart,
                    parent: p.parent,
                });
                let ri = (self.recs.len() - 1) as u32;
                if p.node == goal_id {
                    return Found::Plan(self.plan(inp, ri));
                }
                // Queueing a node's neighbours (and, for the start, finding its nearest).
                probe.work += if p.node == start_id { 8 } else { 2 };
                let h = self.h(inp, p.node);
                if h < self.nearest.0 {
                    self.nearest = (h, ri);
                }
                self.expand(inp, ri);
            } else if self.belief.moving()
                && (p.waits as usize) < WAITS_S.len()
                && p.depart < self.static_from
            {
                // Waiting is a move: the same motion, later.
                self.push(
                    inp,
                    Pending {
                        depart: parent.arrive + WAITS_S[p.waits as usize],
                        stood: p.depart,
                        waits: p.waits + 1,
                        ..p
                    },
                );
            }
        }
        self.no_way(inp)
    }

    /// Pending motion `pi` back on the queue for the next call.
    fn pause(&mut self, inp: &SearchInputs, pi: u32) -> Found {
        let key = self.key_of(inp, pi);
        self.open.push(Reverse((key.to_bits(), pi)));
        Found::Paused
    }

    /// No way to the goal: the partial plan to the reached node nearest it, if any is
    /// nearer than the start by a tenth of a second.
    fn no_way(&self, inp: &SearchInputs) -> Found {
        let (h, ri) = self.nearest;
        let h0 = self.h(inp, inp.roadmap.nodes.len() as u32);
        if ri != 0 && h + 0.1 < h0 {
            Found::Partial(self.plan(inp, ri))
        } else {
            Found::NoWay
        }
    }

    fn plan(&self, inp: &SearchInputs, mut i: u32) -> TimedPlan {
        let n = inp.roadmap.nodes.len() as u32;
        let mut wps = Vec::new();
        let mut depart = self.recs[i as usize].arrive;
        loop {
            let r = self.recs[i as usize];
            wps.push(Waypoint {
                q: self.q(inp, r.node).to_vec(),
                arrive: r.arrive,
                depart,
                node: (r.node < n).then_some(r.node),
            });
            depart = r.depart_parent;
            if r.parent == u32::MAX {
                break;
            }
            i = r.parent;
        }
        wps.reverse();
        TimedPlan { wps }
    }
}

/// What the governor needs to know of arm_2 and its loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Joint speed limit (rad/s).
    pub speed: f64,
    /// Joint acceleration limit, for the braking motion (rad/s²).
    pub accel: f64,
    /// Control step (s).
    pub dt: f64,
    /// Clearance every instant of the braking motion keeps (m).
    pub margin: f64,
    /// How old the newest news of arm_1 may be (s): the joint-states delay and period.
    pub staleness: f64,
}

/// What [`govern_track`] decided.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackGoverned {
    /// The speed scale (0 = stopped).
    pub scale: f64,
    /// Moving on only to get out of the way of what would reach the arm standing (the
    /// margin may then not hold; the contact is avoided).
    pub escaping: bool,
    /// The clearance to arm_1 now (m).
    pub clearance: f64,
}

/// arm_2 at `q` moving along `u` (fastest joint 1) at `omega`: on for the reaction time, then
/// braking to rest. Its joints at `tau` after now, into `out`.
fn braking_at(
    q: &[f64],
    u: &[f64],
    omega: f64,
    t_r: f64,
    accel: f64,
    tau: f64,
    out: &mut Vec<f64>,
) {
    let theta = if tau <= t_r {
        omega * tau
    } else {
        let x = (tau - t_r).min(omega / accel);
        omega * t_r + omega * x - 0.5 * accel * x * x
    };
    out.clear();
    out.extend(q.iter().zip(u).map(|(a, d)| a + d * theta));
}

/// Does the braking motion at `omega` keep the margin from arm_1 — if it goes on as it
/// goes, and if it stops at any moment arm_2 cannot have seen yet? Returns the smallest
/// clearance less margin found (negative: it does not).
#[allow(clippy::too_many_arguments)]
fn braking_room(
    probe: &mut Probe,
    track: &ArmTrack,
    now: f64,
    q: &[f64],
    u: &[f64],
    omega: f64,
    lever: f64,
    lim: &Limits,
    at_rest: &mut [Option<f64>; 2],
) -> f64 {
    let t_r = lim.dt + lim.staleness;
    // Over the braking time at full speed whatever the speed: a slower arm rests at the
    // end for the rest of it (what comes meanwhile counts).
    let t_h = t_r + lim.speed / lim.accel;
    let b2 = lever * omega;
    let stamp = track.stamp().unwrap_or(now);
    // arm_1 stopping at any moment from its last message to the next control step: within
    // half its travel of that stretch's middle.
    let stop_span = (now + lim.dt - stamp).max(0.0);
    let extra = 0.5 * track.point_speed() * stop_span;
    let stop_at = 0.5 * (stamp + now + lim.dt);
    let mut q1 = Vec::new();
    let stopped = if track.predict(now, stop_at, &mut q1) {
        track.standing(q1, stop_at)
    } else {
        track.clone()
    };
    let cases = [
        (
            Belief::Arm {
                track: track.clone(),
                now,
            },
            track.approach_m_s(),
            0.0,
        ),
        (
            Belief::Arm {
                track: stopped,
                now,
            },
            0.0,
            extra,
        ),
    ];
    let mut worst = f64::INFINITY;
    let mut qs = Vec::new();
    // A standing arm_1 has nothing to stop: one case.
    let n = if track.moving() { 2 } else { 1 };
    for (case, (belief, b_other, extra)) in cases[..n].iter().enumerate() {
        let margin = lim.margin + extra;
        let bound = b_other + b2;
        let mut tau = 0.0;
        let mut done = false;
        for _ in 0..GOVERN_STEPS {
            if probe.work >= probe.limit {
                // A plan's check of a first step, out of the cycle's work: not allowed.
                probe.mark_cut();
                return -TOLERANCE_M;
            }
            braking_at(q, u, omega, t_r, lim.accel, tau, &mut qs);
            // Every speed's motion starts where the arm stands, now: that clearance is
            // measured once per case (and counted as the work it was each time).
            let c = match (tau == 0.0, at_rest[case]) {
                (true, Some(c)) => {
                    probe.work += probe.weight;
                    c
                }
                (true, None) => {
                    let c = probe.clearance(belief, &qs, now);
                    at_rest[case] = Some(c);
                    c
                }
                (false, _) => probe.clearance(belief, &qs, now + tau),
            } - margin;
            worst = worst.min(c);
            if c < GOVERN_TOLERANCE_M {
                return c.min(-TOLERANCE_M);
            }
            if tau >= t_h || bound <= 0.0 {
                done = true;
                break;
            }
            tau = (tau + c / bound).min(t_h);
        }
        if !done {
            // Not proven within the steps a control cycle affords: not allowed.
            return -TOLERANCE_M;
        }
    }
    worst
}

/// The speed scale arm_1, known by its track, allows a step from `q` toward `target`: full
/// speed when the braking motion from it keeps the margin (both cases of
/// the braking room), else the fastest of halved speeds that does, else 0 — unless even
/// standing does not (arm_1 would reach a standing arm_2 within the braking time), when
/// moving on goes if it keeps more room and avoids the contact (moving out of the way is
/// never held; a contact that cannot be avoided finds the arm stopped).
pub fn govern_track(
    probe: &mut Probe,
    track: &ArmTrack,
    now: f64,
    q: &[f64],
    target: &[f64],
    lim: &Limits,
) -> TrackGoverned {
    let belief = Belief::Arm {
        track: track.clone(),
        now,
    };
    let clearance = probe.clearance(&belief, q, now);
    let dir: Vec<f64> = target.iter().zip(q).map(|(a, b)| a - b).collect();
    let m = dir.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    if m <= 1e-12 || !track.known() {
        return TrackGoverned {
            scale: 1.0,
            escaping: false,
            clearance,
        };
    }
    let u: Vec<f64> = dir.iter().map(|d| d / m).collect();
    let lever = probe.lever(&u);
    // Far enough that no braking motion can come near: no check.
    let t_h = lim.dt + lim.staleness + lim.speed / lim.accel;
    let reach = (lever * lim.speed + track.approach_m_s()) * t_h
        + 0.5 * track.point_speed() * (lim.dt + lim.staleness);
    if clearance - lim.margin > reach + 0.01 {
        return TrackGoverned {
            scale: 1.0,
            escaping: false,
            clearance,
        };
    }
    // (The clearance where the arm stands, now, to arm_1 going on as it goes: just measured.)
    let mut at_rest = [Some(clearance), None];
    let mut room = |probe: &mut Probe, s: f64| {
        braking_room(
            probe,
            track,
            now,
            q,
            &u,
            s * lim.speed,
            lever,
            lim,
            &mut at_rest,
        )
    };
    let full = room(probe, 1.0);
    if full >= TOLERANCE_M {
        return TrackGoverned {
            scale: 1.0,
            escaping: false,
            clearance,
        };
    }
    let rest = room(probe, 0.0);
    if rest < TOLERANCE_M {
        // Standing is no safer (what comes reaches it within the braking time): on toward
        // the target at full speed if that keeps more room than standing, arm_1 going on as
        // it goes, and avoids the contact (moving out of the way is never held; a contact
        // that cannot be avoided finds the arm stopped, as speed and separation monitoring
        // asks).
        let horizon = t_h.max(0.5);
        let room_along = |probe: &mut Probe, to: &[f64], leaving: bool| {
            let no_beat = f64::NEG_INFINITY;
            probe.room_along(
                &belief, q, to, now, lim.speed, horizon, 0.05, no_beat, leaving,
            )
        };
        let go = if clearance < 0.0 {
            // Inside what arm_1 is believed to occupy (a grown estimate over where arm_2
            // stands, untouched): no way keeps positive room (each starts at `clearance`).
            // Out is the way: one that gains room from its first step on.
            room_along(probe, target, true) > clearance + TOLERANCE_M
        } else {
            let escape = room_along(probe, target, false);
            escape > TOLERANCE_M && escape > room_along(probe, q, false)
        };
        return TrackGoverned {
            scale: if go { 1.0 } else { 0.0 },
            escaping: go,
            clearance,
        };
    }
    for s in [0.5, 0.25] {
        if room(probe, s) >= TOLERANCE_M {
            return TrackGoverned {
                scale: s,
                escaping: false,
                clearance,
            };
        }
    }
    TrackGoverned {
        scale: 0.0,
        escaping: false,
        clearance,
    }
}
