//! MPNet's planning algorithm (Qureshi et al., "Motion Planning Networks", 2019):
//!
//! 1. **Bidirectional neural planning**: two state lists grow from the start and from the
//!    goal; each step the network predicts the next state of one list toward the other
//!    list's end, and the lists swap roles, until a free straight motion joins their ends.
//! 2. **Lazy state contraction** drops the states a straight motion can skip.
//! 3. **Feasibility check**; for every invalid segment (or state) the neighbouring valid
//!    states are **re-planned** neurally (dropout makes each attempt different).
//! 4. **Fallback**: when neural replanning of a segment fails, RRT-Connect solves that
//!    segment (MPNet's hybrid variant); when nothing neural works, RRT-Connect solves the
//!    whole problem.
//!
//! Predicted states are clamped to the joint limits.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::classical::{contract, feasible, rrt_connect, RrtSettings, Validity};
use super::net::Mpnet;

/// Settings of the neural planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanSettings {
    /// Most network steps of one bidirectional planning call.
    pub max_steps: usize,
    /// Neural attempts per invalid segment before the classical fallback.
    pub replan_attempts: usize,
    /// Rounds of "check, replan invalid segments".
    pub rounds: usize,
    /// The classical fallback.
    pub fallback: RrtSettings,
}

impl Default for PlanSettings {
    fn default() -> Self {
        Self {
            max_steps: 40,
            replan_attempts: 4,
            rounds: 3,
            fallback: RrtSettings::default(),
        }
    }
}

/// How a plan came about.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlanInfo {
    /// Network forward passes.
    pub network_steps: usize,
    /// Segments re-planned neurally.
    pub neural_replans: usize,
    /// Segments (or whole problems) solved by RRT-Connect.
    pub fallbacks: usize,
    /// The neural planner alone solved it (no fallback).
    pub neural: bool,
}

/// The MPNet planner of one arm.
#[derive(Debug, Clone)]
pub struct NeuralPlanner<'a> {
    /// The networks.
    pub net: &'a Mpnet,
    /// Joint limits of the arm.
    pub limits: Vec<(f64, f64)>,
    /// Settings.
    pub settings: PlanSettings,
}

impl NeuralPlanner<'_> {
    fn clamp(&self, q: &mut [f64]) {
        for (v, &(lo, hi)) in q.iter_mut().zip(&self.limits) {
            *v = v.clamp(lo, hi);
        }
    }

    /// Bidirectional neural planning from `start` to `goal` under obstacle `code`.
    fn bidirectional(
        &self,
        code: &[f32],
        start: &[f64],
        goal: &[f64],
        v: &mut dyn Validity,
        rng: &mut dyn rand::RngCore,
        info: &mut PlanInfo,
    ) -> Option<Vec<Vec<f64>>> {
        let mut a = vec![start.to_vec()];
        let mut b = vec![goal.to_vec()];
        let mut a_is_start = true;
        for _ in 0..self.settings.max_steps {
            if v.motion(a.last()?, b.last()?) {
                let (s, g) = if a_is_start { (a, b) } else { (b, a) };
                let mut path = s;
                path.extend(g.into_iter().rev());
                return Some(path);
            }
            let mut next = self.net.step(code, a.last()?, b.last()?, Some(&mut *rng));
            info.network_steps += 1;
            self.clamp(&mut next);
            a.push(next);
            std::mem::swap(&mut a, &mut b);
            a_is_start = !a_is_start;
        }
        None
    }

    /// Plans from `start` to `goal` with the obstacle `code` of what the arm senses and
    /// validity `v`; a collision-checked path (`start … goal`) or `None`.
    pub fn plan(
        &self,
        code: &[f32],
        start: &[f64],
        goal: &[f64],
        v: &mut dyn Validity,
        rng: &mut impl Rng,
    ) -> Option<(Vec<Vec<f64>>, PlanInfo)> {
        let mut info = PlanInfo::default();
        if !v.state(start) || !v.state(goal) {
            return None;
        }
        let mut path = self.bidirectional(code, start, goal, v, rng, &mut info);
        for _ in 0..self.settings.rounds {
            let Some(p) = path.take() else { break };
            let p = contract(&p, v);
            if feasible(&p, v) {
                info.neural = info.fallbacks == 0;
                return Some((p, info));
            }
            path = self.replan_segments(code, &p, v, rng, &mut info);
        }
        if let Some(p) = path {
            let p = contract(&p, v);
            if feasible(&p, v) {
                info.neural = info.fallbacks == 0;
                return Some((p, info));
            }
        }
        // Nothing neural worked: the classical planner on the whole problem.
        info.fallbacks += 1;
        let p = rrt_connect(start, goal, &self.limits, v, &self.settings.fallback, rng)?;
        Some((contract(&p, v), info))
    }

    /// Keeps the valid states of `path` and re-plans between consecutive valid states whose
    /// straight motion is not free: neurally first, then by RRT-Connect.
    fn replan_segments(
        &self,
        code: &[f32],
        path: &[Vec<f64>],
        v: &mut dyn Validity,
        rng: &mut impl Rng,
        info: &mut PlanInfo,
    ) -> Option<Vec<Vec<f64>>> {
        let valid: Vec<&Vec<f64>> = path.iter().filter(|q| v.state(q)).collect();
        if valid.len() < 2 {
            return None;
        }
        let mut out = vec![valid[0].clone()];
        for w in valid.windows(2) {
            if v.motion(w[0], w[1]) {
                out.push(w[1].clone());
                continue;
            }
            info.neural_replans += 1;
            let mut piece = None;
            for _ in 0..self.settings.replan_attempts {
                if let Some(p) = self.bidirectional(code, w[0], w[1], v, rng, info) {
                    piece = Some(p);
                    break;
                }
            }
            let piece = match piece {
                Some(p) => p,
                None => {
                    info.fallbacks += 1;
                    rrt_connect(w[0], w[1], &self.limits, v, &self.settings.fallback, rng)?
                }
            };
            out.extend(piece.into_iter().skip(1));
        }
        Some(out)
    }
}
