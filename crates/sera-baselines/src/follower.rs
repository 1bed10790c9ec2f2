//! The waypoint follower both sampling baselines drive their paths with: past the
//! waypoints within 1 mm of the arm, toward the next one (the goal after the last, the
//! arm's own configuration without a path), at the speed the separation governor
//! ([`Perception::govern`]) allows. It owns what following needs — the path, the waypoint
//! ahead, the goal, since when the arm holds in a protective stop, the telemetry — so that
//! a planner only hands it paths.

use sera_graph::roadmap::distance;
use sera_scene::QueryContext;
use sera_sim::perception::Perception;
use sera_sim::{ControllerStats, Observation, Separation, Telemetry};

/// A path and where along it the arm is.
#[derive(Debug, Clone, Default)]
pub struct WaypointFollower {
    /// Waypoints (the first is where the path began).
    pub path: Vec<Vec<f64>>,
    /// The waypoint ahead (advanced past those reached).
    pub next: usize,
    /// Where to go after the last waypoint.
    pub goal: Vec<f64>,
    /// Since when the arm holds in a protective stop.
    pub stopped_since: Option<f64>,
    /// What the governor decided last (for [`sera_sim::Controller::telemetry`]).
    pub telemetry: Telemetry,
}

impl WaypointFollower {
    /// Follows `path` from its waypoint `next` on.
    pub fn set_path(&mut self, path: Vec<Vec<f64>>, next: usize) {
        self.path = path;
        self.next = next;
    }

    /// No path: the arm holds where it is.
    pub fn clear_path(&mut self) {
        self.path.clear();
    }

    /// A new goal, no path yet.
    pub fn reset(&mut self, goal: &[f64]) {
        self.goal = goal.to_vec();
        self.path.clear();
        self.next = 0;
    }

    /// One control step: the setpoint the governor allows toward the waypoint ahead
    /// (`current`: [`Perception::distances`] at the arm's configuration). Counts a new
    /// protective stop in `stats.stops`.
    pub fn step(
        &mut self,
        perception: &Perception,
        s: &Separation,
        obs: &Observation,
        ctx: &mut QueryContext,
        current: &[f64],
        stats: &mut ControllerStats,
    ) -> Vec<f64> {
        let q = obs.q;
        while self.next < self.path.len() && distance(&self.path[self.next], q) < 1e-3 {
            self.next += 1;
        }
        let target = if self.path.is_empty() {
            q.to_vec()
        } else if self.next < self.path.len() {
            self.path[self.next].clone()
        } else {
            self.goal.clone()
        };
        let g = perception.govern(s, ctx, q, &target, current, obs.t);
        if g.stopped && !self.telemetry.stopped {
            stats.stops += 1;
        }
        self.stopped_since = if g.stopped {
            self.stopped_since.or(Some(obs.t))
        } else {
            None
        };
        self.telemetry = Telemetry {
            sensed_distance_m: g.min_distance_m,
            safety_m: g.safety_m,
            speed_scale: g.scale,
            stopped: g.stopped,
            evading: false,
            ..Telemetry::default()
        };
        g.setpoint
    }
}
