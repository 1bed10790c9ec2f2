//! Planning on the roadmap and turning paths into trajectories.
//!
//! Start and goal configurations are attached to their nearest roadmap nodes (in joint
//! space) by edges that pass the swept check; the search runs on a `NodeFiltered` view of
//! the immutable graph, so blocking nodes costs nothing to undo. A* uses the joint-space
//! distance to the goal node as heuristic — admissible, because every edge weighs the
//! joint-space length of its straight segment (triangle inequality) — and finds the same
//! cost as Dijkstra (tested).

use std::time::Instant;

use petgraph::algo::astar;
use petgraph::graph::{NodeIndex, UnGraph};
use petgraph::visit::NodeFiltered;
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};
use serde::{Deserialize, Serialize};

use crate::roadmap::{distance, Roadmap};

/// Why a plan failed, or that it did not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// A path was found.
    Solved,
    /// No unblocked node near the start could be reached by a free straight motion.
    InvalidStart,
    /// The same for the goal.
    InvalidGoal,
    /// Start and goal nodes are not connected through unblocked nodes.
    NoPath,
}

/// A planning result with its own measurements.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanOutcome {
    /// Status.
    pub status: PlanStatus,
    /// Roadmap nodes of the path (start node … goal node).
    pub nodes: Vec<u32>,
    /// Joint waypoints: start, the nodes' configurations, goal.
    pub waypoints: Vec<Vec<f64>>,
    /// Joint-space length of the waypoints.
    pub cost: f64,
    /// Wall-clock planning time (ns).
    pub elapsed_ns: u64,
}

/// How [`Planner::repair`] searches. In a settings file every field is optional (the
/// defaults fill in) and an unknown one is an error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Repair {
    /// Expansions of the local bridge before the full search; 0 (the default) skips it and
    /// replans from where the arm is straight away, guided by the target's distance field.
    /// Measured on the default graph (`sera bench replan`), the bridge succeeded in 32 of
    /// 178 repairs at 150 expansions and made the median slower (~100 µs against ~80 µs),
    /// with the same closed-loop outcomes.
    pub local_expansions: usize,
    /// Heuristic weight (≥ 1): the repaired path costs at most `weight` times the best
    /// one, and with a near-exact heuristic (a distance field) the search expands only a
    /// fraction of the nodes plain A* does. Measured on the default graph (`sera bench
    /// replan`): weight 2 halves the median latency; paths are 5% longer at the median.
    pub weight: f64,
    /// Most expansions of the full search (a time budget: `None` back means "no path found
    /// within it", and a controller holds and tries again with more).
    #[serde(default = "unbounded")]
    pub max_expansions: usize,
}

fn unbounded() -> usize {
    usize::MAX
}

impl Default for Repair {
    fn default() -> Self {
        Self {
            local_expansions: 0,
            weight: 2.0,
            max_expansions: usize::MAX,
        }
    }
}

/// Searches one roadmap; cheap to keep and reuse.
#[derive(Debug)]
pub struct Planner<'a> {
    /// The roadmap.
    pub roadmap: &'a Roadmap,
    graph: UnGraph<(), f64>,
    /// The planning arm alone with the statics.
    arm_scene: Scene,
    /// Nearest nodes tried when attaching start/goal.
    pub attach_candidates: usize,
    /// Adjacency in compressed rows (the search's hot data).
    offsets: Vec<u32>,
    targets: Vec<u32>,
    weights: Vec<f64>,
    buffers: std::cell::RefCell<SearchBuffers>,
}

/// Search state reused across searches: epoch stamps make a reset free.
#[derive(Debug, Default, Clone)]
struct SearchBuffers {
    /// One record per node, so relaxing a neighbour touches one cache line.
    state: Vec<NodeState>,
    epoch: u32,
    heap: crate::queue::QuadHeap,
}

/// A search in progress ([`Planner::start_search`], [`Planner::resume`]): its own queue
/// and node records, so other searches of the planner may run in between.
#[derive(Debug, Clone)]
pub struct SearchJob {
    from: u32,
    to: u32,
    weight: f64,
    buffers: SearchBuffers,
    expansions: usize,
}

impl SearchJob {
    /// Where it searches from.
    pub fn from(&self) -> u32 {
        self.from
    }
    /// Where it searches to.
    pub fn to(&self) -> u32 {
        self.to
    }
    /// Its heuristic weight.
    pub fn weight(&self) -> f64 {
        self.weight
    }
    /// Expansions so far.
    pub fn expansions(&self) -> usize {
        self.expansions
    }
}

/// What a bounded run of a [`SearchJob`] came to.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// A path: its cost and nodes.
    Found(f64, Vec<u32>),
    /// The open set ran empty: no path avoids the blocked nodes.
    NoPath,
    /// The budget ran out first: resume to go on.
    Paused,
}

/// A node's search record: `stamp` is `2·epoch` when it was reached in the current search,
/// `2·epoch + 1` once it is closed; anything else means untouched.
#[derive(Debug, Default, Clone, Copy)]
struct NodeState {
    g: f64,
    parent: u32,
    stamp: u32,
}

/// A heap entry: the key's f32 bits (order-preserving for keys ≥ 0) above the node index,
/// so the search queue compares one integer. Keys are only the queue's order; path costs
/// stay f64. (f32 rounding can reorder keys closer than ~1e-7 relative: ties in effect.)
#[inline]
fn pack(key: f64, node: u32) -> u64 {
    (u64::from((key.max(0.0) as f32).to_bits()) << 32) | u64::from(node)
}

impl<'a> Planner<'a> {
    /// A planner for `roadmap`; `scene` is the full scene (the roadmap's arm is taken out of it).
    ///
    /// # Errors
    /// When the roadmap's arm is not in the scene.
    pub fn new(roadmap: &'a Roadmap, scene: &Scene) -> Result<Self, crate::GraphError> {
        let mut graph = UnGraph::with_capacity(roadmap.nodes.len(), roadmap.edges.len());
        for _ in &roadmap.nodes {
            graph.add_node(());
        }
        for &(a, b, w) in &roadmap.edges {
            graph.add_edge(NodeIndex::new(a as usize), NodeIndex::new(b as usize), w);
        }
        let arm_scene = scene
            .only_arm(roadmap.arm)
            .map_err(|e| crate::GraphError::Invalid(e.to_string()))?;
        let n = roadmap.nodes.len();
        let mut degree = vec![0u32; n + 1];
        for &(a, b, _) in &roadmap.edges {
            degree[a as usize + 1] += 1;
            degree[b as usize + 1] += 1;
        }
        for i in 0..n {
            degree[i + 1] += degree[i];
        }
        let offsets = degree.clone();
        let mut fill = degree;
        let m = roadmap.edges.len() * 2;
        let (mut targets, mut weights) = (vec![0u32; m], vec![0f64; m]);
        for &(a, b, w) in &roadmap.edges {
            for (x, y) in [(a, b), (b, a)] {
                let k = fill[x as usize] as usize;
                targets[k] = y;
                weights[k] = w;
                fill[x as usize] += 1;
            }
        }
        Ok(Self {
            roadmap,
            graph,
            arm_scene,
            attach_candidates: 24,
            offsets,
            targets,
            weights,
            buffers: std::cell::RefCell::new(SearchBuffers::default()),
        })
    }

    /// The nearest unblocked node reachable from `q` by a free straight motion.
    pub fn attach(&self, q: &[f64], blocked: &[bool], ctx: &mut QueryContext) -> Option<u32> {
        let mut order: Vec<(f64, usize)> = self
            .roadmap
            .nodes
            .iter()
            .enumerate()
            .filter(|(i, _)| !blocked.get(*i).copied().unwrap_or(false))
            .map(|(i, n)| (distance(q, &n.q), i))
            .collect();
        let k = self.attach_candidates.min(order.len());
        if k == 0 {
            return None;
        }
        order.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
        order.truncate(k);
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let settings = SweptSettings::default();
        order
            .into_iter()
            .find(|&(_, i)| {
                ctx.swept_check(&[q], &[&self.roadmap.nodes[i].q], PairMask::ALL, &settings)
                    .is_free()
            })
            .map(|(_, i)| i as u32)
    }

    /// The nearest node by joint distance that is not blocked and is at the configuration
    /// itself (distance < 1e-9), else [`Planner::attach`]'s swept-checked nearest node. The
    /// fast path is what replanning from a node of the current path takes.
    pub fn attach_with(&self, q: &[f64], blocked: &dyn Fn(usize) -> bool) -> Option<u32> {
        let mut order: Vec<(f64, usize)> = self
            .roadmap
            .nodes
            .iter()
            .enumerate()
            .map(|(i, n)| (distance(q, &n.q), i))
            .collect();
        // The nearest few first (blocked tested only for those), the rest if they all fail.
        let near = 64.min(order.len());
        if near == 0 {
            return None;
        }
        order.select_nth_unstable_by(near - 1, |a, b| a.0.total_cmp(&b.0));
        let (head, tail) = order.split_at_mut(near);
        head.sort_by(|a, b| a.0.total_cmp(&b.0));
        if head[0].0 < 1e-9 && !blocked(head[0].1) {
            return Some(head[0].1 as u32);
        }
        let mut ctx = QueryContext::new(&self.arm_scene);
        let settings = SweptSettings::default();
        let mut tried = 0;
        let mut try_list = |list: &[(f64, usize)], tried: &mut usize| {
            list.iter()
                .filter(|(_, i)| !blocked(*i))
                .take_while(|_| {
                    *tried += 1;
                    *tried <= self.attach_candidates
                })
                .find(|&&(_, i)| {
                    ctx.swept_check(&[q], &[&self.roadmap.nodes[i].q], PairMask::ALL, &settings)
                        .is_free()
                })
                .map(|&(_, i)| i as u32)
        };
        if let Some(i) = try_list(head, &mut tried) {
            return Some(i);
        }
        if tried >= self.attach_candidates {
            return None;
        }
        tail.sort_by(|a, b| a.0.total_cmp(&b.0));
        try_list(tail, &mut tried)
    }

    /// Plans from `start` to `goal`, skipping `blocked` nodes (indexed like the roadmap);
    /// `heuristic = false` is plain Dijkstra.
    pub fn plan(
        &self,
        start: &[f64],
        goal: &[f64],
        blocked: &[bool],
        heuristic: bool,
    ) -> PlanOutcome {
        let t0 = Instant::now();
        let mut ctx = QueryContext::new(&self.arm_scene);
        let fail = |status, t0: Instant| PlanOutcome {
            status,
            nodes: Vec::new(),
            waypoints: Vec::new(),
            cost: f64::INFINITY,
            elapsed_ns: t0.elapsed().as_nanos() as u64,
        };
        let Some(s) = self.attach(start, blocked, &mut ctx) else {
            return fail(PlanStatus::InvalidStart, t0);
        };
        let Some(g) = self.attach(goal, blocked, &mut ctx) else {
            return fail(PlanStatus::InvalidGoal, t0);
        };
        let Some((_, path)) = self.search(s, g, blocked, heuristic) else {
            return fail(PlanStatus::NoPath, t0);
        };
        let mut waypoints = vec![start.to_vec()];
        waypoints.extend(
            path.iter()
                .map(|&n| self.roadmap.nodes[n as usize].q.clone()),
        );
        waypoints.push(goal.to_vec());
        let cost = waypoints.windows(2).map(|w| distance(&w[0], &w[1])).sum();
        PlanOutcome {
            status: PlanStatus::Solved,
            nodes: path,
            waypoints,
            cost,
            elapsed_ns: t0.elapsed().as_nanos() as u64,
        }
    }

    /// Node-to-node search on the unblocked view: `(cost, nodes)`.
    pub fn search(
        &self,
        from: u32,
        to: u32,
        blocked: &[bool],
        heuristic: bool,
    ) -> Option<(f64, Vec<u32>)> {
        self.search_with(
            from,
            to,
            &|i| blocked.get(i).copied().unwrap_or(false),
            heuristic,
        )
    }

    /// Exact unblocked distance from every node to `goal` (Dijkstra from the goal). Computed
    /// once per target, it is the best possible A* heuristic for later replans: blocking
    /// nodes only lengthens paths, so it stays admissible and consistent, and A* then
    /// expands little more than the detour around the blocked nodes.
    pub fn distance_field(&self, goal: u32) -> Vec<f64> {
        // The search queue's packed keys (f32-rounded order): a node popped a little early
        // and improved later is pushed and relaxed again, so the distances stay exact.
        let n = self.roadmap.nodes.len();
        let mut d = vec![f64::INFINITY; n];
        let mut done = vec![f64::INFINITY; n];
        let mut heap = crate::queue::QuadHeap::new();
        d[goal as usize] = 0.0;
        heap.push(pack(0.0, goal));
        while let Some(entry) = heap.pop() {
            let ui = entry as u32 as usize;
            let du = d[ui];
            if du >= done[ui] {
                continue;
            }
            done[ui] = du;
            for k in self.offsets[ui] as usize..self.offsets[ui + 1] as usize {
                let v = self.targets[k] as usize;
                let nd = du + self.weights[k];
                if nd < d[v] {
                    d[v] = nd;
                    heap.push(pack(nd, v as u32));
                }
            }
        }
        d
    }

    /// [`Planner::search`] with a blocked-node predicate evaluated on demand (e.g. a
    /// [`crate::threat::LazyClass`]): A* (or Dijkstra) on compressed adjacency rows with
    /// epoch-stamped buffers, so a search allocates nothing and touches only the nodes it
    /// reaches.
    pub fn search_with(
        &self,
        from: u32,
        to: u32,
        blocked: &dyn Fn(usize) -> bool,
        heuristic: bool,
    ) -> Option<(f64, Vec<u32>)> {
        let goal_q = self.roadmap.nodes[to as usize].q.clone();
        let h = |i: usize| {
            if heuristic {
                distance(&self.roadmap.nodes[i].q, &goal_q)
            } else {
                0.0
            }
        };
        self.search_guided(from, to, blocked, &h)
    }

    /// A* from `from` to `to` around `blocked` nodes with heuristic `h` (must not
    /// overestimate the remaining cost; e.g. [`Planner::distance_field`] of `to`).
    pub fn search_guided<B, H>(
        &self,
        from: u32,
        to: u32,
        blocked: &B,
        h: &H,
    ) -> Option<(f64, Vec<u32>)>
    where
        B: Fn(usize) -> bool + ?Sized,
        H: Fn(usize) -> f64 + ?Sized,
    {
        self.search_bounded(from, to, blocked, h, usize::MAX)
    }

    /// [`Planner::search_guided`] giving up after `max_expansions` node expansions.
    pub fn search_bounded<B, H>(
        &self,
        from: u32,
        to: u32,
        blocked: &B,
        h: &H,
        max_expansions: usize,
    ) -> Option<(f64, Vec<u32>)>
    where
        B: Fn(usize) -> bool + ?Sized,
        H: Fn(usize) -> f64 + ?Sized,
    {
        self.search_penalised(from, to, blocked, &|_| 0.0, h, max_expansions)
    }

    /// A* where entering node `v` costs `penalty(v) ≥ 0` on top of the edge's length (a soft
    /// preference, e.g. for nodes with room to spare); blocked nodes stay hard. The returned
    /// cost includes the penalties. Penalties only raise costs, so a heuristic admissible
    /// for the plain lengths stays admissible.
    pub fn search_penalised<B, P, H>(
        &self,
        from: u32,
        to: u32,
        blocked: &B,
        penalty: &P,
        h: &H,
        max_expansions: usize,
    ) -> Option<(f64, Vec<u32>)>
    where
        B: Fn(usize) -> bool + ?Sized,
        P: Fn(usize) -> f64 + ?Sized,
        H: Fn(usize) -> f64 + ?Sized,
    {
        self.search_weighted(from, to, blocked, penalty, h, 1.0, max_expansions)
    }

    /// Weighted A* (keys `g + weight·h`, no reopening): with `weight ≥ 1` and a consistent
    /// `h` the path costs at most `weight` times the optimum, and far fewer nodes are
    /// expanded when the heuristic is close to exact (e.g. the distance field of a
    /// blocked path's goal). `weight = 1` is plain A*.
    #[allow(clippy::too_many_arguments)]
    pub fn search_weighted<B, P, H>(
        &self,
        from: u32,
        to: u32,
        blocked: &B,
        penalty: &P,
        h: &H,
        weight: f64,
        max_expansions: usize,
    ) -> Option<(f64, Vec<u32>)>
    where
        B: Fn(usize) -> bool + ?Sized,
        P: Fn(usize) -> f64 + ?Sized,
        H: Fn(usize) -> f64 + ?Sized,
    {
        if blocked(from as usize) || blocked(to as usize) {
            return None;
        }
        let mut guard = self.buffers.borrow_mut();
        let b = &mut *guard;
        self.begin(b, from, weight, h);
        match self
            .expand(b, from, to, blocked, penalty, h, weight, max_expansions)
            .0
        {
            Progress::Found(c, p) => Some((c, p)),
            Progress::NoPath | Progress::Paused => None,
        }
    }

    /// A fresh epoch of `b` (sized to the roadmap) with `from` open.
    fn begin<H>(&self, b: &mut SearchBuffers, from: u32, weight: f64, h: &H)
    where
        H: Fn(usize) -> f64 + ?Sized,
    {
        let n = self.roadmap.nodes.len();
        if b.state.len() != n {
            b.state = vec![NodeState::default(); n];
            b.epoch = 0;
        }
        b.epoch += 1;
        if b.epoch >= u32::MAX / 2 {
            b.state.fill(NodeState::default());
            b.epoch = 1;
        }
        b.heap.clear();
        b.state[from as usize] = NodeState {
            g: 0.0,
            parent: from,
            stamp: 2 * b.epoch,
        };
        b.heap.push(pack(weight * h(from as usize), from));
    }

    /// The weighted A* loop of [`Planner::search_weighted`] on `b`'s open set, for at most
    /// `budget` expansions: the node that would exceed it goes back on the queue, so the
    /// search can go on where it stopped. Returns the outcome and the expansions made.
    #[allow(clippy::too_many_arguments)]
    fn expand<B, P, H>(
        &self,
        b: &mut SearchBuffers,
        from: u32,
        to: u32,
        blocked: &B,
        penalty: &P,
        h: &H,
        weight: f64,
        budget: usize,
    ) -> (Progress, usize)
    where
        B: Fn(usize) -> bool + ?Sized,
        P: Fn(usize) -> f64 + ?Sized,
        H: Fn(usize) -> f64 + ?Sized,
    {
        let (open, closed) = (2 * b.epoch, 2 * b.epoch + 1);
        let SearchBuffers { state, heap, .. } = b;
        let mut expansions = 0usize;
        while let Some(entry) = heap.pop() {
            let u = entry as u32;
            let ui = u as usize;
            if state[ui].stamp == closed {
                continue;
            }
            if expansions >= budget {
                heap.push(entry);
                return (Progress::Paused, expansions);
            }
            state[ui].stamp = closed;
            expansions += 1;
            let gu = state[ui].g;
            if u == to {
                let mut path = vec![to];
                let mut c = to;
                while c != from {
                    c = state[c as usize].parent;
                    path.push(c);
                }
                path.reverse();
                return (Progress::Found(gu, path), expansions);
            }
            let (lo, hi) = (self.offsets[ui] as usize, self.offsets[ui + 1] as usize);
            for (&v, &w) in self.targets[lo..hi].iter().zip(&self.weights[lo..hi]) {
                let v = v as usize;
                let sv = state[v];
                let reached = sv.stamp == open;
                if sv.stamp == closed || (reached && gu + w >= sv.g) || blocked(v) {
                    continue;
                }
                let nd = gu + w + penalty(v);
                if reached && nd >= sv.g {
                    continue;
                }
                state[v] = NodeState {
                    g: nd,
                    parent: u,
                    stamp: open,
                };
                heap.push(pack(nd + weight * h(v), v as u32));
            }
        }
        (Progress::NoPath, expansions)
    }

    /// Starts a [`Planner::search_weighted`] that runs a bounded number of expansions at a
    /// time ([`Planner::resume`]): a search spread over several control cycles, so that no
    /// cycle waits for a whole search. `None` when `from` or `to` is blocked.
    pub fn start_search<B, H>(
        &self,
        from: u32,
        to: u32,
        blocked: &B,
        h: &H,
        weight: f64,
    ) -> Option<SearchJob>
    where
        B: Fn(usize) -> bool + ?Sized,
        H: Fn(usize) -> f64 + ?Sized,
    {
        if blocked(from as usize) || blocked(to as usize) {
            return None;
        }
        let mut job = SearchJob {
            from,
            to,
            weight,
            buffers: SearchBuffers::default(),
            expansions: 0,
        };
        self.begin(&mut job.buffers, from, weight, h);
        Some(job)
    }

    /// Runs `job` on for at most `budget` expansions. `blocked`, `penalty` and `h` may
    /// differ from the previous call's (new sensor readings): nodes already expanded keep
    /// what they were, so a path found this way is to be checked again against the current
    /// threats (as every path is whenever they change).
    pub fn resume<B, P, H>(
        &self,
        job: &mut SearchJob,
        blocked: &B,
        penalty: &P,
        h: &H,
        budget: usize,
    ) -> Progress
    where
        B: Fn(usize) -> bool + ?Sized,
        P: Fn(usize) -> f64 + ?Sized,
        H: Fn(usize) -> f64 + ?Sized,
    {
        let (from, to, weight) = (job.from, job.to, job.weight);
        let (r, n) = self.expand(
            &mut job.buffers,
            from,
            to,
            blocked,
            penalty,
            h,
            weight,
            budget,
        );
        job.expansions += n;
        r
    }

    /// Repairs `path` (roadmap nodes, the arm at `path[0]`) around `blocked` nodes the way
    /// the SERA paper describes: the threatened nodes are dropped and the gap between the
    /// last free node before them and the first free node after them is bridged by a local
    /// search (joint-distance heuristic, at most [`Repair::local_expansions`] expansions).
    /// When that fails — or the threat sits on the last node — a full search to the path's
    /// last node runs, guided by `h` (admissible toward that node, e.g. its distance field).
    /// Both searches add `penalty(v)` for entering `v` and weigh the heuristic by
    /// [`Repair::weight`]. Returns the new path and whether the local repair sufficed, or
    /// `None` when no path exists (or the arm's own node is threatened: a protective stop).
    pub fn repair<B, P, H>(
        &self,
        path: &[u32],
        blocked: &B,
        penalty: &P,
        h: &H,
        settings: Repair,
    ) -> Option<(Vec<u32>, bool)>
    where
        B: Fn(usize) -> bool + ?Sized,
        P: Fn(usize) -> f64 + ?Sized,
        H: Fn(usize) -> f64 + ?Sized,
    {
        let first = path.iter().position(|&n| blocked(n as usize));
        let Some(i) = first else {
            return Some((path.to_vec(), true));
        };
        if i == 0 {
            return None;
        }
        let j = path.iter().rposition(|&n| blocked(n as usize)).unwrap_or(i);
        let goal = *path.last()?;
        if j + 1 < path.len() {
            let (a, b) = (path[i - 1], path[j + 1]);
            let bq = &self.roadmap.nodes[b as usize].q;
            let hb = |n: usize| distance(&self.roadmap.nodes[n].q, bq);
            let local = self.search_weighted(
                a,
                b,
                blocked,
                penalty,
                &hb,
                settings.weight,
                settings.local_expansions,
            );
            if let Some((_, detour)) = local {
                let mut out = path[..i - 1].to_vec();
                out.extend(detour);
                out.extend_from_slice(&path[j + 2..]);
                return Some((out, true));
            }
        }
        self.search_weighted(
            path[0],
            goal,
            blocked,
            penalty,
            h,
            settings.weight,
            settings.max_expansions,
        )
        .map(|(_, p)| (p, false))
    }

    /// The same search with petgraph's A* on a `NodeFiltered` view (a reference
    /// implementation for the tests).
    pub fn search_petgraph(&self, from: u32, to: u32, blocked: &[bool]) -> Option<(f64, Vec<u32>)> {
        let view = NodeFiltered::from_fn(&self.graph, |n: NodeIndex| {
            !blocked.get(n.index()).copied().unwrap_or(false)
        });
        let (cost, path) = astar(
            &view,
            NodeIndex::new(from as usize),
            |n| n.index() == to as usize,
            |e| *e.weight(),
            |_| 0.0,
        )?;
        Some((cost, path.into_iter().map(|n| n.index() as u32).collect()))
    }
}

/// A time-parametrised joint trajectory through waypoints: every segment is a straight
/// joint-space line travelled rest-to-rest with a trapezoidal speed profile, so no joint
/// exceeds `max_speed` or `max_accel` (the joint that moves most sets the timing).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Waypoints.
    pub waypoints: Vec<Vec<f64>>,
    /// Arrival time at each waypoint (s), `times[0] = 0`.
    pub times: Vec<f64>,
    /// Speed limit (rad/s).
    pub max_speed: f64,
    /// Acceleration limit (rad/s²).
    pub max_accel: f64,
}

/// Duration of a rest-to-rest trapezoidal motion of length `d` (the largest joint change)
/// at speed limit `v` and acceleration limit `a`.
pub fn segment_time(d: f64, v: f64, a: f64) -> f64 {
    if d <= 0.0 {
        0.0
    } else if d >= v * v / a {
        v / a + d / v
    } else {
        2.0 * (d / a).sqrt()
    }
}

/// Distance travelled along a rest-to-rest trapezoid of length `d` after `t`.
pub fn segment_progress(d: f64, v: f64, a: f64, t: f64) -> f64 {
    let total = segment_time(d, v, a);
    if t <= 0.0 || d <= 0.0 {
        return 0.0;
    }
    if t >= total {
        return d;
    }
    let (ta, vpk) = if d >= v * v / a {
        (v / a, v)
    } else {
        ((d / a).sqrt(), (d * a).sqrt())
    };
    if t < ta {
        0.5 * a * t * t
    } else if t <= total - ta {
        0.5 * a * ta * ta + vpk * (t - ta)
    } else {
        let r = total - t;
        d - 0.5 * a * r * r
    }
}

impl Trajectory {
    /// Times the waypoints with speed and acceleration limits.
    pub fn new(waypoints: Vec<Vec<f64>>, max_speed: f64, max_accel: f64) -> Self {
        let mut times = vec![0.0];
        for w in waypoints.windows(2) {
            let d = crate::roadmap::max_joint_change(&w[0], &w[1]);
            let last = *times.last().unwrap_or(&0.0);
            times.push(last + segment_time(d, max_speed, max_accel));
        }
        Self {
            waypoints,
            times,
            max_speed,
            max_accel,
        }
    }

    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        *self.times.last().unwrap_or(&0.0)
    }

    /// The configuration at time `t` (clamped to the ends), written into `out`.
    pub fn sample_into(&self, t: f64, out: &mut Vec<f64>) {
        out.clear();
        let Some(first) = self.waypoints.first() else {
            return;
        };
        if self.waypoints.len() == 1 || t <= 0.0 {
            out.extend_from_slice(first);
            return;
        }
        let k = self
            .times
            .partition_point(|&x| x <= t)
            .clamp(1, self.waypoints.len() - 1);
        let (a, b) = (&self.waypoints[k - 1], &self.waypoints[k]);
        let d = crate::roadmap::max_joint_change(a, b);
        let s = if d > 0.0 {
            segment_progress(d, self.max_speed, self.max_accel, t - self.times[k - 1]) / d
        } else {
            1.0
        };
        out.extend(a.iter().zip(b).map(|(x, y)| x + s * (y - x)));
    }

    /// The configuration at time `t`.
    pub fn sample(&self, t: f64) -> Vec<f64> {
        let mut v = Vec::new();
        self.sample_into(t, &mut v);
        v
    }
}
