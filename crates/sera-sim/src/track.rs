//! arm_1 known by its joint states: the messages a cell whose two controllers share a
//! network would carry (`joint-states` perception), or the simulator's own truth (the
//! `oracle` ablation, the same messages with no delay), and the prediction they allow.
//!
//! arm_1 moves on straight joint-space lines at constant speed between its goals (SPEC.md
//! "Motion and time"), so the last two messages give its joint velocity and the line it is
//! on. [`ArmTrack::predict`] continues that line (held at the joint limits and, past
//! [`ArmTrack::horizon_s`], at where it would be then): what arm_1 does if it goes on as it
//! goes. What it may do instead — stop anywhere on the way, or turn at a goal — is the
//! prediction's uncertainty, which grows with the time ahead ([`ArmTrack::growth`]); the
//! governor covers a stop within the reaction time exactly (see
//! [`crate::spacetime`]'s governor).

use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// One joint-state message of arm_1: its joints at the time they were measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// When the joints were measured (s, simulated time).
    pub stamp: f64,
    /// arm_1's joint values (rad).
    pub q: Vec<f64>,
}

/// How arm_2 learns of arm_1 (SPEC.md "Perception: no global camera").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum PerceptionKind {
    /// Only its proximity sensors (the paper's; the default).
    Sensors,
    /// arm_1's joint states as messages, `delay_s` after they were measured, one every
    /// `period_s`.
    JointStates {
        /// Latency of a message (s).
        delay_s: f64,
        /// Time between two messages (s).
        period_s: f64,
    },
    /// arm_1's true configuration at every step (an ablation, never a method).
    Oracle,
}

impl PerceptionKind {
    /// The `joint-states` default: 10 ms delay, 100 Hz (SPEC.md).
    pub const JOINT_STATES: PerceptionKind = PerceptionKind::JointStates {
        delay_s: 0.010,
        period_s: 0.010,
    };

    /// Its name on the command line and in records.
    pub fn name(&self) -> &'static str {
        match self {
            PerceptionKind::Sensors => "sensors",
            PerceptionKind::JointStates { .. } => "joint-states",
            PerceptionKind::Oracle => "oracle",
        }
    }

    /// Does arm_2 receive arm_1's joints (joint states or the oracle)?
    pub fn knows_joints(&self) -> bool {
        !matches!(self, PerceptionKind::Sensors)
    }

    /// The age of the newest message at worst, when one is used (s): its delay and one
    /// period (0 for the oracle and the sensors, whose age the separation model counts).
    pub fn staleness_s(&self) -> f64 {
        match *self {
            PerceptionKind::JointStates { delay_s, period_s } => delay_s + period_s,
            _ => 0.0,
        }
    }

    /// Checks a joint-states delay and period: finite, delay ≥ 0, period > 0, both ≤ 1 s.
    ///
    /// # Errors
    /// The field out of range, with its value.
    pub fn validate(&self) -> Result<(), String> {
        if let PerceptionKind::JointStates { delay_s, period_s } = *self {
            if !(delay_s.is_finite() && (0.0..=1.0).contains(&delay_s)) {
                return Err(format!(
                    "joint-states delay = {delay_s} s: must be in [0, 1]"
                ));
            }
            if !(period_s.is_finite() && period_s > 0.0 && period_s <= 1.0) {
                return Err(format!(
                    "joint-states period = {period_s} s: must be in (0, 1]"
                ));
            }
        }
        Ok(())
    }
}

/// The channel that carries arm_1's joint states to arm_2's controller in the simulator:
/// a message every period, delivered `delay` after its stamp.
#[derive(Debug, Clone)]
pub struct JointStateChannel {
    kind: PerceptionKind,
    next_publish: f64,
    in_flight: std::collections::VecDeque<JointState>,
}

impl JointStateChannel {
    /// A channel for `kind` (nothing is ever carried for [`PerceptionKind::Sensors`]).
    pub fn new(kind: PerceptionKind) -> Self {
        Self {
            kind,
            next_publish: 0.0,
            in_flight: std::collections::VecDeque::new(),
        }
    }

    /// At time `t` with arm_1 at `q1`: publishes when a message is due and appends to `out`
    /// the messages that arrive by `t`, oldest first.
    pub fn step(&mut self, t: f64, q1: &[f64], out: &mut Vec<JointState>) {
        match self.kind {
            PerceptionKind::Sensors => {}
            PerceptionKind::Oracle => out.push(JointState {
                stamp: t,
                q: q1.to_vec(),
            }),
            PerceptionKind::JointStates { delay_s, period_s } => {
                if t + 1e-9 >= self.next_publish {
                    self.in_flight.push_back(JointState {
                        stamp: t,
                        q: q1.to_vec(),
                    });
                    // On the period's grid, so that a rate of 100 Hz stays 100 Hz.
                    while self.next_publish <= t + 1e-9 {
                        self.next_publish += period_s;
                    }
                }
                while self
                    .in_flight
                    .front()
                    .is_some_and(|m| m.stamp + delay_s <= t + 1e-9)
                {
                    if let Some(m) = self.in_flight.pop_front() {
                        out.push(m);
                    }
                }
            }
        }
    }
}

/// What arm_2 knows of arm_1's configuration from its joint states, and where that says
/// arm_1 will be.
#[derive(Debug, Clone)]
pub struct ArmTrack {
    // (The limits and levers never change: shared, so that a clone — every belief and
    // braking case holds one — copies only the state.)
    lower: Arc<[f64]>,
    upper: Arc<[f64]>,
    /// arm_1's per-link, per-joint displacement bounds (m per rad).
    levers: Arc<[Vec<f64>]>,
    last: Option<JointState>,
    /// Joint velocity from the last two messages (rad/s).
    velocity: Vec<f64>,
    /// How far ahead the line is continued (s); beyond it arm_1 is taken to stay.
    pub horizon_s: f64,
    /// How fast the prediction's uncertainty grows while arm_1 moves (m/s).
    pub growth_m_s: f64,
    /// The most it grows to (m).
    pub growth_max_m: f64,
    /// How much farther than its joints say arm_1 may be at any time (m): 0 for joint
    /// states; for an estimate from the readings ([`Self::set`]), how far it may be off.
    pub pad_m: f64,
    /// Messages taken in.
    pub messages: usize,
}

/// Below this joint speed (rad/s) arm_1 counts as standing.
pub const STANDING_RAD_S: f64 = 1e-3;

impl ArmTrack {
    /// A track of arm `arm` of `scene`.
    pub fn new(scene: &sera_scene::Scene, arm: usize) -> Self {
        let a = &scene.arms[arm];
        let (lower, upper): (Vec<f64>, Vec<f64>) = a.robot.dof_limits().into_iter().unzip();
        Self {
            lower: lower.into(),
            upper: upper.into(),
            levers: a.displacement_bounds.clone().into(),
            last: None,
            velocity: vec![0.0; a.robot.dof()],
            horizon_s: 2.0,
            growth_m_s: 0.05,
            growth_max_m: 0.05,
            pad_m: 0.0,
            messages: 0,
        }
    }

    /// Takes in newly arrived messages (oldest first); out-of-order or malformed ones (wrong
    /// length, not finite) are ignored.
    pub fn update(&mut self, msgs: &[JointState]) {
        for m in msgs {
            if m.q.len() != self.lower.len() || m.q.iter().any(|x| !x.is_finite()) {
                continue;
            }
            match &self.last {
                Some(l) if m.stamp <= l.stamp => continue,
                Some(l) => {
                    let dt = m.stamp - l.stamp;
                    for (v, (a, b)) in self.velocity.iter_mut().zip(m.q.iter().zip(&l.q)) {
                        *v = (a - b) / dt;
                    }
                }
                None => {}
            }
            self.last = Some(m.clone());
            self.messages += 1;
        }
    }

    /// arm_1 at `q` moving at `velocity` at `stamp`, give or take `pad_m` (an estimate,
    /// [`crate::estimate`]): the track's message and velocity replaced. Out-of-order or
    /// malformed ones are ignored, as [`Self::update`] does.
    pub fn set(&mut self, stamp: f64, q: &[f64], velocity: &[f64], pad_m: f64) {
        let ok = q.len() == self.lower.len()
            && velocity.len() == q.len()
            && q.iter().chain(velocity).all(|x| x.is_finite())
            && pad_m.is_finite()
            && self.last.as_ref().is_none_or(|l| stamp > l.stamp);
        if !ok {
            return;
        }
        self.last = Some(JointState {
            stamp,
            q: q.to_vec(),
        });
        self.velocity.clear();
        self.velocity.extend_from_slice(velocity);
        self.pad_m = pad_m.max(0.0);
        self.messages += 1;
    }

    /// Has a message arrived yet?
    pub fn known(&self) -> bool {
        self.last.is_some()
    }

    /// The newest message's stamp (s), if any.
    pub fn stamp(&self) -> Option<f64> {
        self.last.as_ref().map(|m| m.stamp)
    }

    /// The newest message's joints.
    pub fn last_q(&self) -> Option<&[f64]> {
        self.last.as_ref().map(|m| m.q.as_slice())
    }

    /// arm_1's joint velocity (rad/s).
    pub fn velocity(&self) -> &[f64] {
        &self.velocity
    }

    /// Is arm_1 moving (its fastest joint above [`STANDING_RAD_S`])?
    pub fn moving(&self) -> bool {
        self.velocity.iter().any(|v| v.abs() > STANDING_RAD_S)
    }

    /// The largest speed of any point of arm_1 along its velocity (m/s): lever bounds ×
    /// joint rates.
    pub fn point_speed(&self) -> f64 {
        self.levers
            .iter()
            .map(|row| {
                row.iter()
                    .zip(&self.velocity)
                    .map(|(r, v)| r * v.abs())
                    .sum::<f64>()
            })
            .fold(0.0, f64::max)
    }

    /// arm_1's joints at time `t` if it goes on as it goes, into `out`; `now` is when the
    /// prediction is made (the line is continued at most [`Self::horizon_s`] past it).
    /// Before any message: nothing is written and `false` is returned.
    pub fn predict(&self, now: f64, t: f64, out: &mut Vec<f64>) -> bool {
        let Some(l) = &self.last else {
            return false;
        };
        let dt = (t.min(now + self.horizon_s) - l.stamp).max(0.0);
        out.clear();
        out.extend(
            l.q.iter()
                .zip(&self.velocity)
                .zip(self.lower.iter().zip(self.upper.iter()))
                .map(|((q, v), (lo, hi))| (q + v * dt).clamp(*lo, *hi)),
        );
        true
    }

    /// The times in `(t0, t1)` where the prediction made at `now` bends: a joint reaching
    /// its limit, the end of the line ([`Self::horizon_s`]).
    pub fn breaks(&self, now: f64, t0: f64, t1: f64) -> Vec<f64> {
        let Some(l) = &self.last else {
            return Vec::new();
        };
        let mut out = Vec::new();
        let end = now + self.horizon_s;
        if end > t0 && end < t1 {
            out.push(end);
        }
        for ((q, v), (lo, hi)) in
            l.q.iter()
                .zip(&self.velocity)
                .zip(self.lower.iter().zip(self.upper.iter()))
        {
            if v.abs() <= 0.0 {
                continue;
            }
            let lim = if *v > 0.0 { hi } else { lo };
            let t = l.stamp + (lim - q) / v;
            if t > t0 && t < t1 && t < end {
                out.push(t);
            }
        }
        out
    }

    /// arm_1's joints at `t` if it stops `after` seconds past `now` (and goes on as it goes
    /// until then).
    pub fn predict_stopping(&self, now: f64, after: f64, t: f64, out: &mut Vec<f64>) -> bool {
        self.predict(now, t.min(now + after), out)
    }

    /// The same track with arm_1 standing at `q` since `stamp` (what it would be had it
    /// stopped there).
    pub fn standing(&self, q: Vec<f64>, stamp: f64) -> ArmTrack {
        let mut t = self.clone();
        t.velocity.iter_mut().for_each(|v| *v = 0.0);
        t.last = Some(JointState { stamp, q });
        t
    }

    /// How much farther than predicted arm_1 may be at `t` (m), predicted at `now`: the
    /// uncertainty of a moving arm's line, growing with the time ahead up to the end of the
    /// prediction ([`Self::growth_max_m`] there and after), none for an arm that stands
    /// (whatever it does next is seen when it starts) — on top of [`Self::pad_m`].
    pub fn growth(&self, now: f64, t: f64) -> f64 {
        self.pad_m
            + if self.moving() {
                let h = self.horizon_s.max(1e-9);
                self.growth_max_m.min(self.growth_m_s * h) * ((t - now) / h).clamp(0.0, 1.0)
            } else {
                0.0
            }
    }

    /// How fast the predicted, grown obstacle can close in on a point that stands (m/s).
    pub fn approach_m_s(&self) -> f64 {
        if self.moving() {
            self.point_speed()
                + self.growth_max_m.min(self.growth_m_s * self.horizon_s) / self.horizon_s.max(1e-9)
        } else {
            0.0
        }
    }

    /// From when on the prediction made at `now` no longer changes (s): the end of the line
    /// for a moving arm, always for one that stands.
    pub fn static_from(&self, now: f64) -> f64 {
        if self.moving() {
            now + self.horizon_s
        } else {
            f64::NEG_INFINITY
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_channel_delays_and_paces_messages() {
        let mut ch = JointStateChannel::new(PerceptionKind::JOINT_STATES);
        let mut got = Vec::new();
        let mut arrivals = Vec::new();
        for k in 0..20 {
            let t = k as f64 * 0.005;
            got.clear();
            ch.step(t, &[t], &mut got);
            for m in &got {
                arrivals.push((m.stamp, t));
            }
        }
        // A message every 10 ms, each 10 ms after its stamp.
        assert_eq!(arrivals.len(), 9, "{arrivals:?}");
        for (k, (stamp, at)) in arrivals.iter().enumerate() {
            assert!((stamp - 0.01 * k as f64).abs() < 1e-9, "{arrivals:?}");
            assert!((at - stamp - 0.01).abs() < 1e-9, "{arrivals:?}");
        }
        let mut oracle = JointStateChannel::new(PerceptionKind::Oracle);
        got.clear();
        oracle.step(0.3, &[1.0, 2.0], &mut got);
        assert_eq!(
            got,
            vec![JointState {
                stamp: 0.3,
                q: vec![1.0, 2.0]
            }]
        );
    }

    #[test]
    fn a_track_continues_the_line_and_holds_at_the_limits() {
        let scene = sera_scene::Scene::builtin("dual_manipulator_h").unwrap();
        let mut tr = ArmTrack::new(&scene, 0);
        let mut out = Vec::new();
        assert!(!tr.predict(0.0, 1.0, &mut out));
        tr.update(&[
            JointState {
                stamp: 0.0,
                q: vec![0.0, 0.0, 0.0, 0.0, 0.0, 1.5],
            },
            JointState {
                stamp: 0.1,
                q: vec![0.1, -0.05, 0.0, 0.0, 0.0, 1.55],
            },
        ]);
        assert!(tr.moving());
        assert!(tr.predict(0.1, 0.6, &mut out));
        let want = [0.6, -0.3, 0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2];
        for (a, b) in out.iter().zip(want) {
            assert!((a - b).abs() < 1e-9, "{out:?}");
        }
        // Stopping 0.1 s after now: where the line is 0.1 s on.
        tr.predict_stopping(0.1, 0.1, 5.0, &mut out);
        assert!((out[0] - 0.2).abs() < 1e-9, "{out:?}");
        // Past the horizon it stays.
        tr.predict(0.1, 100.0, &mut out);
        assert!((out[0] - (0.1 + tr.horizon_s).min(std::f64::consts::FRAC_PI_2)).abs() < 1e-9);
        // A stale or malformed message changes nothing.
        tr.update(&[
            JointState {
                stamp: 0.05,
                q: vec![9.0; 6],
            },
            JointState {
                stamp: 0.2,
                q: vec![f64::NAN; 6],
            },
            JointState {
                stamp: 0.2,
                q: vec![0.0; 5],
            },
        ]);
        assert_eq!(tr.messages, 2);
        assert!(tr.point_speed() > 0.0 && tr.growth(0.0, 10.0) == tr.growth_max_m);
        assert_eq!(tr.static_from(0.1), 0.1 + tr.horizon_s);
    }
}
