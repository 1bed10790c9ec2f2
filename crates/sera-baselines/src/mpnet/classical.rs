//! The classical side of MPNet: the validity seam, RRT-Connect (the expert that makes the
//! demonstrations, and the fallback when neural planning fails), path shortcutting and
//! MPNet's lazy state contraction.

use rand::Rng;

/// What a planner may ask about configurations. The expert answers with the true scene;
/// at run time the answers come from what the arm knows (the statics and its sensed points).
pub trait Validity {
    /// Is the configuration free?
    fn state(&mut self, q: &[f64]) -> bool;
    /// Is the straight joint motion `a → b` free (both ends included)?
    fn motion(&mut self, a: &[f64], b: &[f64]) -> bool;
}

/// Joint-space Euclidean distance: the roadmap's metric, so that every planner measures
/// joint motion the same way.
pub use sera_graph::roadmap::distance;

/// Settings of [`rrt_connect`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RrtSettings {
    /// Steering step (rad).
    pub step_rad: f64,
    /// Most iterations (one sample, an extend and a connect each).
    pub max_iterations: usize,
}

impl Default for RrtSettings {
    fn default() -> Self {
        Self {
            step_rad: 0.3,
            max_iterations: 2000,
        }
    }
}

struct Tree {
    q: Vec<Vec<f64>>,
    parent: Vec<usize>,
}

impl Tree {
    fn new(root: &[f64]) -> Self {
        Self {
            q: vec![root.to_vec()],
            parent: vec![0],
        }
    }

    fn nearest(&self, q: &[f64]) -> usize {
        let mut best = (f64::INFINITY, 0);
        for (i, n) in self.q.iter().enumerate() {
            let d = distance(n, q);
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    fn branch(&self, mut i: usize) -> Vec<Vec<f64>> {
        let mut out = vec![self.q[i].clone()];
        while i != 0 {
            i = self.parent[i];
            out.push(self.q[i].clone());
        }
        out
    }
}

enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

fn steer(from: &[f64], to: &[f64], step: f64) -> (Vec<f64>, bool) {
    let d = distance(from, to);
    if d <= step {
        return (to.to_vec(), true);
    }
    let s = step / d;
    (
        from.iter().zip(to).map(|(a, b)| a + s * (b - a)).collect(),
        false,
    )
}

fn extend(tree: &mut Tree, target: &[f64], step: f64, v: &mut dyn Validity) -> Extend {
    let near = tree.nearest(target);
    let (q, reached) = steer(&tree.q[near], target, step);
    if !v.motion(&tree.q[near], &q) {
        return Extend::Trapped;
    }
    tree.q.push(q);
    tree.parent.push(near);
    let i = tree.q.len() - 1;
    if reached {
        Extend::Reached(i)
    } else {
        Extend::Advanced(i)
    }
}

/// RRT-Connect (Kuffner & LaValle 2000) from `start` to `goal` within joint `limits`:
/// two trees, one extended toward a random sample, the other connected greedily toward the
/// new node, roles swapped every iteration. Returns waypoints `start … goal`.
pub fn rrt_connect(
    start: &[f64],
    goal: &[f64],
    limits: &[(f64, f64)],
    v: &mut dyn Validity,
    s: &RrtSettings,
    rng: &mut impl Rng,
) -> Option<Vec<Vec<f64>>> {
    if !v.state(start) || !v.state(goal) {
        return None;
    }
    if v.motion(start, goal) {
        return Some(vec![start.to_vec(), goal.to_vec()]);
    }
    let (mut a, mut b) = (Tree::new(start), Tree::new(goal));
    let mut a_is_start = true;
    for _ in 0..s.max_iterations {
        let sample: Vec<f64> = limits
            .iter()
            .map(|&(lo, hi)| rng.random_range(lo..=hi))
            .collect();
        let new = match extend(&mut a, &sample, s.step_rad, v) {
            Extend::Trapped => None,
            Extend::Advanced(i) | Extend::Reached(i) => Some(i),
        };
        if let Some(i) = new {
            let target = a.q[i].clone();
            loop {
                match extend(&mut b, &target, s.step_rad, v) {
                    Extend::Advanced(_) => continue,
                    Extend::Trapped => break,
                    Extend::Reached(j) => {
                        let (from_a, from_b) = (a.branch(i), b.branch(j));
                        let (s_side, g_side) = if a_is_start {
                            (from_a, from_b)
                        } else {
                            (from_b, from_a)
                        };
                        let mut path: Vec<Vec<f64>> = s_side.into_iter().rev().collect();
                        path.extend(g_side.into_iter().skip(1));
                        return Some(path);
                    }
                }
            }
        }
        std::mem::swap(&mut a, &mut b);
        a_is_start = !a_is_start;
    }
    None
}

/// MPNet's lazy state contraction: from each kept state, jump to the farthest later state
/// a free straight motion reaches (states in between are redundant). Keeps both ends.
pub fn contract(path: &[Vec<f64>], v: &mut dyn Validity) -> Vec<Vec<f64>> {
    if path.len() <= 2 {
        return path.to_vec();
    }
    let mut out = vec![path[0].clone()];
    let mut i = 0;
    while i + 1 < path.len() {
        let mut j = path.len() - 1;
        while j > i + 1 && !v.motion(&path[i], &path[j]) {
            j -= 1;
        }
        out.push(path[j].clone());
        i = j;
    }
    out
}

/// Random shortcutting: `tries` times, joins two random points of the path (on its
/// segments) when the straight motion between them is free.
pub fn shortcut(
    path: &[Vec<f64>],
    v: &mut dyn Validity,
    tries: usize,
    rng: &mut impl Rng,
) -> Vec<Vec<f64>> {
    let mut p = path.to_vec();
    for _ in 0..tries {
        if p.len() < 3 {
            break;
        }
        let i = rng.random_range(0..p.len() - 2);
        let j = rng.random_range(i + 2..p.len());
        if v.motion(&p[i], &p[j]) {
            p.drain(i + 1..j);
        }
    }
    p
}

/// Inserts states so that no segment is longer than `step` rad (what the planning network
/// learns to predict: the next state a step away).
pub fn resample(path: &[Vec<f64>], step: f64) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for w in path.windows(2) {
        let n = (distance(&w[0], &w[1]) / step).ceil().max(1.0) as usize;
        for k in 0..n {
            let s = k as f64 / n as f64;
            out.push(
                w[0].iter()
                    .zip(&w[1])
                    .map(|(a, b)| a + s * (b - a))
                    .collect(),
            );
        }
    }
    if let Some(last) = path.last() {
        out.push(last.clone());
    }
    out
}

/// Is every state and every segment of `path` free?
pub fn feasible(path: &[Vec<f64>], v: &mut dyn Validity) -> bool {
    !path.is_empty()
        && path.iter().all(|q| v.state(q))
        && path.windows(2).all(|w| v.motion(&w[0], &w[1]))
}
