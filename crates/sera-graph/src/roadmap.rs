//! The latent roadmap (Algorithm block 4): safe latent points connected by k-nearest
//! neighbours, densified until connected.
//!
//! # Building
//! 1. Sample `samples` points uniformly over the latent box and decode them in one batch.
//! 2. Keep a point as a node when the decoder labels it safe, its decoded arm_2
//!    configuration lies within the joint limits, and that configuration is free of the
//!    table and of arm_2 itself (the label alone is not trusted: see `sera evaluate-vae`).
//! 3. Connect every node to its `k` nearest neighbours in the latent plane; an edge's
//!    weight is the arm_2 joint-space distance, and it is kept only when arm_2's straight
//!    joint-space motion along it passes the swept check against the table and itself.
//! 4. While there is more than one component: for each smaller component, sample new points
//!    along and around the latent segment to its nearest node of the largest component,
//!    decode, add the valid ones and connect them (a densification round). After
//!    `max_rounds` the components still apart are dropped (reported), so the roadmap is one
//!    connected graph.

use std::path::Path;

use kiddo::{KdTree, SquaredEuclidean};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};
use sera_vae::{Scratch, Vae};
use serde::{Deserialize, Serialize};

/// Errors of roadmaps.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GraphError {
    /// File-system error.
    #[error("{path}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A malformed roadmap file.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Settings or inputs that cannot work.
    #[error("{0}")]
    Invalid(String),
}

/// `Result` with [`GraphError`].
pub type Result<T> = std::result::Result<T, GraphError>;

/// Build settings; `Default` = sera's values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BuildSettings {
    /// Uniform latent samples of the first round (the paper: 10k manifold points).
    pub samples: usize,
    /// Neighbours per node (in the latent plane).
    pub k: usize,
    /// Extra neighbours per node in arm joint space (0 = the paper's latent k-NN only).
    /// Nodes far apart on the latent plane can be near in joint space; these edges are
    /// the short ways around a blocked band that the 2-D surface alone lacks.
    pub joint_k: usize,
    /// Densification rounds at most.
    pub max_rounds: usize,
    /// New samples per gap per round.
    pub samples_per_gap: usize,
    /// Seed of the samples.
    pub seed: u64,
    /// Latent box `[x_min, x_max, y_min, y_max]`; `None` = the model's training box.
    pub latent_box: Option<[f64; 4]>,
}

/// The most latent samples a build may start from.
pub const MAX_SAMPLES: usize = 10_000_000;
/// The most neighbours per node.
pub const MAX_NEIGHBOURS: usize = 1_000;

impl BuildSettings {
    /// Checks the settings and the latent box `b` a build samples: at least one sample and
    /// one neighbour (with no neighbour every node is its own component and densification
    /// would multiply samples without end), and a box whose bounds and extent are finite
    /// with `min < max` on both axes.
    ///
    /// # Errors
    /// [`GraphError::Invalid`] naming the setting and its value.
    pub fn validate(&self, b: [f64; 4]) -> Result<()> {
        if self.samples == 0 || self.k == 0 {
            return Err(GraphError::Invalid(format!(
                "samples = {} and k = {}: both must be at least 1",
                self.samples, self.k
            )));
        }
        // Upper bounds keep every allocation (nodes × neighbours × dof) in memory: a roadmap
        // past them is out of reach of one machine, and asking for one is an error, not an
        // abort on a failed allocation.
        for (field, v, max) in [
            ("samples", self.samples, MAX_SAMPLES),
            ("k", self.k, MAX_NEIGHBOURS),
            ("joint_k", self.joint_k, MAX_NEIGHBOURS),
            ("max_rounds", self.max_rounds, 64),
            ("samples_per_gap", self.samples_per_gap, 100_000),
        ] {
            if v > max {
                return Err(GraphError::Invalid(format!("{field} = {v}: at most {max}")));
            }
        }
        let [x0, x1, y0, y1] = b;
        let ok =
            |lo: f64, hi: f64| lo.is_finite() && hi.is_finite() && lo < hi && (hi - lo).is_finite();
        if !(ok(x0, x1) && ok(y0, y1)) {
            return Err(GraphError::Invalid(format!(
                "latent box {b:?}: expected [x_min, x_max, y_min, y_max], finite, min < max, with a finite extent"
            )));
        }
        Ok(())
    }
}

impl Default for BuildSettings {
    fn default() -> Self {
        Self {
            samples: 10_000,
            k: 8,
            joint_k: 0,
            max_rounds: 8,
            samples_per_gap: 60,
            seed: 0,
            latent_box: None,
        }
    }
}

/// A roadmap node.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// Latent point.
    pub latent: [f64; 2],
    /// Decoded configuration of the planning arm.
    pub q: Vec<f64>,
    /// Decoded configuration of the other arm (what the sample says it was doing).
    pub q_other: Vec<f64>,
    /// Decoder's probability that the sample is safe.
    pub safe_prob: f64,
}

/// An undirected edge `(a, b, arm-joint-space length)`.
pub type Edge = (u32, u32, f64);

/// Build report (`graph.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BuildReport {
    /// Latent points decoded in all rounds.
    pub decoded: usize,
    /// Of those, labelled safe by the decoder.
    pub labelled_safe: usize,
    /// Of those, also within limits and free of table/self: candidate nodes.
    pub valid: usize,
    /// Candidate edges (k-NN pairs) tested.
    pub edges_tested: usize,
    /// Edges kept (swept check passed).
    pub edges: usize,
    /// Nodes in the final connected graph.
    pub nodes: usize,
    /// Components after the first round.
    pub initial_components: usize,
    /// Densification rounds run.
    pub rounds: usize,
    /// Components left apart and dropped (0 when densification joined them all).
    pub dropped_components: usize,
    /// Nodes dropped with them.
    pub dropped_nodes: usize,
    /// Latent box used.
    pub latent_box: [f64; 4],
    /// Wall-clock build time (s).
    pub build_s: f64,
    /// Settings.
    pub settings: BuildSettings,
}

/// The roadmap of one arm.
#[derive(Debug, Clone, PartialEq)]
pub struct Roadmap {
    /// Which arm of the scene plans on it.
    pub arm: usize,
    /// Nodes.
    pub nodes: Vec<Node>,
    /// Edges.
    pub edges: Vec<Edge>,
}

fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// Component label of every node (union–find), labels `0..count`, largest first.
pub fn components(n: usize, edges: &[Edge]) -> (Vec<usize>, usize) {
    let mut parent: Vec<usize> = (0..n).collect();
    for &(a, b, _) in edges {
        let (ra, rb) = (find(&mut parent, a as usize), find(&mut parent, b as usize));
        if ra != rb {
            parent[ra] = rb;
        }
    }
    let roots: Vec<usize> = (0..n).map(|i| find(&mut parent, i)).collect();
    let mut sizes = std::collections::HashMap::new();
    for &r in &roots {
        *sizes.entry(r).or_insert(0usize) += 1;
    }
    let mut order: Vec<(usize, usize)> = sizes.into_iter().collect();
    order.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let label: std::collections::HashMap<usize, usize> = order
        .iter()
        .enumerate()
        .map(|(i, (r, _))| (*r, i))
        .collect();
    (roots.iter().map(|r| label[r]).collect(), order.len())
}

/// The largest component's nodes and edges (renumbered), and how many components there were.
fn largest_component(nodes: Vec<Node>, edges: &[Edge]) -> (Vec<Node>, Vec<Edge>, usize) {
    let (label, count) = components(nodes.len(), edges);
    let mut new_index = vec![u32::MAX; nodes.len()];
    let mut kept = Vec::new();
    for (i, n) in nodes.into_iter().enumerate() {
        if label[i] == 0 {
            new_index[i] = kept.len() as u32;
            kept.push(n);
        }
    }
    let kept_edges = edges
        .iter()
        .filter(|(a, _, _)| label[*a as usize] == 0)
        .map(|&(a, b, w)| (new_index[a as usize], new_index[b as usize], w))
        .collect();
    (kept, kept_edges, count)
}

/// Builds roadmaps from a VAE on a scene.
pub struct Builder<'a> {
    vae: &'a Vae,
    scene: &'a Scene,
    arm: usize,
    /// The planning arm alone with the statics (table/self checks).
    arm_scene: Scene,
    /// Where the arm's joints sit in a decoded row.
    offset: usize,
    /// Told `(edges checked, edges to check)` while edges are swept-checked.
    progress: Option<&'a EdgeProgress<'a>>,
}

impl std::fmt::Debug for Builder<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Builder")
            .field("arm", &self.arm)
            .field("offset", &self.offset)
            .field("scene", &self.scene.name)
            .field("progress", &self.progress.is_some())
            .finish_non_exhaustive()
    }
}

/// A progress callback for the edge checks: `(checked, total)` of the current batch.
pub type EdgeProgress<'p> = dyn Fn(u64, u64) + Sync + 'p;

impl<'a> Builder<'a> {
    /// A builder for `arm` of `scene` (the VAE's joint columns are the scene's arms in order).
    ///
    /// # Errors
    /// [`GraphError::Invalid`] when the VAE's joint count does not match the scene.
    pub fn new(vae: &'a Vae, scene: &'a Scene, arm: usize) -> Result<Self> {
        let total: usize = scene.arms.iter().map(|a| a.robot.dof()).sum();
        if total != vae.config.joints {
            return Err(GraphError::Invalid(format!(
                "the model has {} joint columns, the scene's arms have {total}",
                vae.config.joints
            )));
        }
        let arm_scene = scene
            .only_arm(arm)
            .map_err(|e| GraphError::Invalid(e.to_string()))?;
        let offset = scene.arms[..arm].iter().map(|a| a.robot.dof()).sum();
        Ok(Self {
            vae,
            scene,
            arm,
            arm_scene,
            offset,
            progress: None,
        })
    }

    /// Reports the swept checks of candidate edges (the long part of a build) to `f`.
    pub fn with_progress(mut self, f: &'a EdgeProgress<'a>) -> Self {
        self.progress = Some(f);
        self
    }

    /// The latent roadmap needs a 2-D latent.
    fn planar(&self) -> Result<()> {
        if self.vae.config.latent != 2 {
            return Err(GraphError::Invalid(format!(
                "the latent roadmap needs a 2-D latent, the model has {} (the decoded roadmap takes any)",
                self.vae.config.latent
            )));
        }
        Ok(())
    }

    /// Decodes latent points and returns the valid nodes (and how many were labelled safe).
    fn decode(&self, points: &[[f64; 2]]) -> (Vec<Node>, usize) {
        let z: Vec<f32> = points
            .iter()
            .flat_map(|p| [p[0] as f32, p[1] as f32])
            .collect();
        self.decode_rows(&z, |i| points[i])
    }

    /// Decodes `z` (rows of the model's latent dimension) and returns the valid nodes (and
    /// how many were labelled safe); `latent(i)` is what node `i` records as its latent.
    fn decode_rows(
        &self,
        z: &[f32],
        latent: impl Fn(usize) -> [f64; 2] + Sync,
    ) -> (Vec<Node>, usize) {
        let j = self.vae.config.joints;
        let rows = z.len() / self.vae.config.latent.max(1);
        let (mut joints, mut prob) = (vec![0f32; rows * j], vec![0f32; rows]);
        self.vae
            .decode_batch(z, &mut joints, &mut prob, &mut Scratch::default());
        let dof = self.scene.arms[self.arm].robot.dof();
        let robot = &self.scene.arms[self.arm].robot;
        let labelled = prob.iter().filter(|&&p| p > 0.5).count();
        let nodes: Vec<Node> = (0..rows)
            .into_par_iter()
            .map_init(
                || QueryContext::new(&self.arm_scene),
                |ctx, i| {
                    if prob[i] <= 0.5 {
                        return None;
                    }
                    let row = &joints[i * j..(i + 1) * j];
                    let q: Vec<f64> = row[self.offset..self.offset + dof]
                        .iter()
                        .map(|&v| v as f64)
                        .collect();
                    if robot.check_joints(&q).is_err()
                        || ctx.in_collision_with(&[&q], PairMask::ALL)
                    {
                        return None;
                    }
                    let q_other = row
                        .iter()
                        .enumerate()
                        .filter(|(c, _)| *c < self.offset || *c >= self.offset + dof)
                        .map(|(_, &v)| v as f64)
                        .collect();
                    Some(Node {
                        latent: latent(i),
                        q,
                        q_other,
                        safe_prob: prob[i] as f64,
                    })
                },
            )
            .flatten()
            .collect();
        (nodes, labelled)
    }

    /// k-NN candidate edges of nodes `new` against all nodes, swept-checked in parallel.
    fn connect(
        &self,
        nodes: &[Node],
        new: std::ops::Range<usize>,
        k: usize,
        existing: &mut Vec<Edge>,
    ) -> usize {
        let mut tree: KdTree<f64, 2> = KdTree::new();
        for (i, n) in nodes.iter().enumerate() {
            tree.add(&n.latent, i as u64);
        }
        let mut seen: std::collections::HashSet<(u32, u32)> =
            existing.iter().map(|&(a, b, _)| (a, b)).collect();
        let mut candidates = Vec::new();
        for i in new {
            for nb in tree.nearest_n::<SquaredEuclidean>(&nodes[i].latent, k + 1) {
                let jdx = nb.item as usize;
                if jdx == i {
                    continue;
                }
                let key = (i.min(jdx) as u32, i.max(jdx) as u32);
                if seen.insert(key) {
                    candidates.push(key);
                }
            }
        }
        let tested = candidates.len();
        existing.extend(self.checked_edges(nodes, &candidates));
        tested
    }

    /// The candidate pairs whose straight joint-space motion passes the swept check against
    /// the table and the arm itself, weighted by joint-space length (checked in parallel).
    fn checked_edges(&self, nodes: &[Node], candidates: &[(u32, u32)]) -> Vec<Edge> {
        checked_edges(&self.arm_scene, nodes, candidates, self.progress)
    }

    /// A roadmap of what the decoder makes of its prior, in any latent dimension: `samples`
    /// latent points drawn from N(0, I) (seeded), decoded in one batch, the configurations
    /// labelled safe and valid (joint limits, no contact with the table or the arm itself)
    /// joined to their `k` nearest neighbours in joint space by swept-checked edges, the
    /// largest component kept. The latent dimension study: the nodes are the manifold's, the
    /// edges the joint-space ablation's, so only where the nodes lie differs. Node latents are
    /// the sample for a 2-D model, NaN otherwise.
    ///
    /// # Errors
    /// [`GraphError::Invalid`] when no decoded configuration is valid.
    pub fn decoded(&self, samples: usize, k: usize, seed: u64) -> Result<Roadmap> {
        let l = self.vae.config.latent;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Box–Muller: two uniforms, one standard normal.
        let mut normal = || {
            let u: f64 = rng.random_range(f64::EPSILON..1.0);
            let v: f64 = rng.random_range(0.0..1.0);
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let z: Vec<f32> = (0..samples * l).map(|_| normal() as f32).collect();
        let (nodes, _) = self.decode_rows(&z, |i| {
            if l == 2 {
                [z[2 * i] as f64, z[2 * i + 1] as f64]
            } else {
                [f64::NAN, f64::NAN]
            }
        });
        let mut map = Roadmap {
            arm: self.arm,
            nodes: Vec::new(),
            edges: Vec::new(),
        };
        let robot = &self.scene.arms[self.arm].robot;
        join_with(&self.arm_scene, robot, &mut map, &nodes, k, self.progress);
        if map.nodes.is_empty() {
            return Err(GraphError::Invalid(format!(
                "none of {samples} decoded prior samples is a valid safe configuration"
            )));
        }
        Ok(map)
    }

    /// Builds the roadmap.
    ///
    /// # Errors
    /// [`GraphError::Invalid`] for settings or a latent box [`BuildSettings::validate`]
    /// refuses, or when no valid node is found.
    pub fn build(&self, s: &BuildSettings, latent_box: [f64; 4]) -> Result<(Roadmap, BuildReport)> {
        self.planar()?;
        s.validate(latent_box)?;
        let t0 = std::time::Instant::now();
        let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
        let [x0, x1, y0, y1] = latent_box;
        let points: Vec<[f64; 2]> = (0..s.samples)
            .map(|_| [rng.random_range(x0..=x1), rng.random_range(y0..=y1)])
            .collect();
        let (mut nodes, mut labelled) = self.decode(&points);
        let mut decoded = points.len();
        if nodes.is_empty() {
            return Err(GraphError::Invalid(format!(
                "none of {decoded} latent samples decoded to a valid safe configuration (labelled safe: {labelled})"
            )));
        }
        let mut edges = Vec::new();
        let mut tested = self.connect(&nodes, 0..nodes.len(), s.k, &mut edges);
        let (_, initial_components) = components(nodes.len(), &edges);
        let mut rounds = 0;
        loop {
            let (label, count) = components(nodes.len(), &edges);
            if count <= 1 || rounds >= s.max_rounds {
                break;
            }
            rounds += 1;
            // For every smaller component: its node nearest to the largest component.
            let mut main_tree: KdTree<f64, 2> = KdTree::new();
            for (i, n) in nodes.iter().enumerate().filter(|(i, _)| label[*i] == 0) {
                main_tree.add(&n.latent, i as u64);
            }
            let mut gaps: Vec<([f64; 2], [f64; 2], f64)> = Vec::new();
            // Nodes grouped by component once (in index order, as a filter per component
            // would visit them): with thousands of components a scan per component was
            // quadratic — minutes on a 10,000-node mesh-robot roadmap.
            let mut members: Vec<Vec<usize>> = vec![Vec::new(); count];
            for (i, &c) in label.iter().enumerate() {
                members[c].push(i);
            }
            // At most `samples` new points a round: the gaps of the largest components first
            // (labels are by size). A roadmap that falls apart into thousands of pieces (a
            // poorly trained model of a large robot) otherwise decoded components × 60
            // points a round and ran out of memory.
            let most = (s.samples / s.samples_per_gap.max(1)).max(1);
            for group in members.iter().skip(1).take(most) {
                let best = group
                    .iter()
                    .map(|&i| &nodes[i])
                    .map(|n| {
                        let nb = main_tree.nearest_one::<SquaredEuclidean>(&n.latent);
                        (n.latent, nodes[nb.item as usize].latent, nb.distance)
                    })
                    .min_by(|a, b| a.2.total_cmp(&b.2));
                if let Some(g) = best {
                    gaps.push(g);
                }
            }
            let mut extra = Vec::new();
            for (a, b, d2) in &gaps {
                let spread = 0.25 * d2.sqrt() + 1e-3;
                for _ in 0..s.samples_per_gap {
                    let t: f64 = rng.random_range(0.0..=1.0);
                    extra.push([
                        a[0] + t * (b[0] - a[0]) + rng.random_range(-spread..=spread),
                        a[1] + t * (b[1] - a[1]) + rng.random_range(-spread..=spread),
                    ]);
                }
            }
            decoded += extra.len();
            let (new_nodes, l) = self.decode(&extra);
            labelled += l;
            let start = nodes.len();
            nodes.extend(new_nodes);
            if nodes.len() > start {
                tested += self.connect(&nodes, start..nodes.len(), s.k, &mut edges);
            }
        }
        if s.joint_k > 0 {
            let mut candidates: Vec<(u32, u32)> = (0..nodes.len())
                .into_par_iter()
                .flat_map_iter(|i| {
                    nearest_in_joint_space(&nodes, i, 0..nodes.len(), s.joint_k)
                        .into_iter()
                        .map(move |j| (i.min(j) as u32, i.max(j) as u32))
                })
                .collect();
            candidates.sort_unstable();
            candidates.dedup();
            let mut have: Vec<(u32, u32)> = edges
                .iter()
                .map(|&(a, b, _)| (a.min(b), a.max(b)))
                .collect();
            have.sort_unstable();
            candidates.retain(|c| have.binary_search(c).is_err());
            tested += candidates.len();
            edges.extend(self.checked_edges(&nodes, &candidates));
        }
        let valid = nodes.len();
        let (kept_nodes, kept_edges, count) = largest_component(nodes, &edges);
        let (kept_nodes, kept_edges) = locality_order(kept_nodes, kept_edges, latent_box);
        let report = BuildReport {
            decoded,
            labelled_safe: labelled,
            valid,
            edges_tested: tested,
            edges: kept_edges.len(),
            nodes: kept_nodes.len(),
            initial_components,
            rounds,
            dropped_components: count - 1,
            dropped_nodes: valid - kept_nodes.len(),
            latent_box,
            build_s: t0.elapsed().as_secs_f64(),
            settings: s.clone(),
        };
        Ok((
            Roadmap {
                arm: self.arm,
                nodes: kept_nodes,
                edges: kept_edges,
            },
            report,
        ))
    }
}

/// Interleaves the bits of two 16-bit integers (a Z-order / Morton code).
fn morton(x: u32, y: u32) -> u64 {
    let spread = |mut v: u64| {
        v &= 0xffff;
        v = (v | (v << 8)) & 0x00ff_00ff;
        v = (v | (v << 4)) & 0x0f0f_0f0f;
        v = (v | (v << 2)) & 0x3333_3333;
        (v | (v << 1)) & 0x5555_5555
    };
    spread(x as u64) | (spread(y as u64) << 1)
}

/// Renumbers nodes along a Z-order curve of the latent plane (edges sorted too), so that
/// neighbours sit close together in memory: searches then hit the cache instead of
/// memory (replanning touched ~1,000 scattered nodes in ~300 µs before this).
fn locality_order(nodes: Vec<Node>, edges: Vec<Edge>, bx: [f64; 4]) -> (Vec<Node>, Vec<Edge>) {
    let key = |n: &Node| {
        let fx = ((n.latent[0] - bx[0]) / (bx[1] - bx[0]).max(1e-12)).clamp(0.0, 1.0);
        let fy = ((n.latent[1] - bx[2]) / (bx[3] - bx[2]).max(1e-12)).clamp(0.0, 1.0);
        morton((fx * 65535.0) as u32, (fy * 65535.0) as u32)
    };
    let mut order: Vec<usize> = (0..nodes.len()).collect();
    order.sort_by_key(|&i| (key(&nodes[i]), i));
    let mut new_index = vec![0u32; nodes.len()];
    for (new, &old) in order.iter().enumerate() {
        new_index[old] = new as u32;
    }
    let mut slots: Vec<Option<Node>> = nodes.into_iter().map(Some).collect();
    let nodes: Vec<Node> = order.iter().filter_map(|&old| slots[old].take()).collect();
    let mut edges: Vec<Edge> = edges
        .into_iter()
        .map(|(a, b, w)| {
            let (x, y) = (new_index[a as usize], new_index[b as usize]);
            (x.min(y), x.max(y), w)
        })
        .collect();
    edges.sort_by_key(|e| (e.0, e.1));
    (nodes, edges)
}

impl Builder<'_> {
    /// Adds `extra` configurations of the planning arm (e.g. states of the dataset) as nodes
    /// beyond the decoder's surface: each valid one (inside the limits, free of the table and
    /// itself) is joined to its `k` nearest nodes **in joint space** by swept-checked edges.
    /// Why: the decoded configurations form a 2-D surface in the arm's joint space, which a
    /// band of blocked nodes can cut; joint-space nodes give the search ways around it.
    /// Returns how many nodes and edges were added; the largest component is kept.
    pub fn enrich(&self, map: &mut Roadmap, extra: &[Node], k: usize) -> (usize, usize) {
        let robot = &self.scene.arms[self.arm].robot;
        join_with(&self.arm_scene, robot, map, extra, k, self.progress)
    }
}

/// The candidate edges whose straight joint-space motion passes the swept check against the
/// table and the arm itself (`arm_scene` = the arm alone with the statics), weighted by
/// joint distance.
fn checked_edges(
    arm_scene: &Scene,
    nodes: &[Node],
    candidates: &[(u32, u32)],
    progress: Option<&EdgeProgress<'_>>,
) -> Vec<Edge> {
    let settings = SweptSettings::default();
    let total = candidates.len() as u64;
    let step = (total / 100).max(1);
    let done = std::sync::atomic::AtomicU64::new(0);
    let edges = candidates
        .par_iter()
        .map_init(
            || QueryContext::new(arm_scene),
            |ctx, &(a, b)| {
                let (qa, qb) = (&nodes[a as usize].q, &nodes[b as usize].q);
                let edge = ctx
                    .swept_check(&[qa], &[qb], PairMask::ALL, &settings)
                    .is_free()
                    .then(|| (a, b, distance(qa, qb)));
                if let Some(f) = progress {
                    let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    if n % step == 0 {
                        f(n, total);
                    }
                }
                edge
            },
        )
        .flatten()
        .collect();
    if let Some(f) = progress {
        f(total, total);
    }
    edges
}

/// Nodes of the planning arm from labelled rows (`joints…, flag`, `width` numbers each, the
/// VAE's rows): at most `n` of the safe rows (flag 1), evenly spaced, each encoded by the
/// VAE for its latent position (the mean), its planning-arm joints from columns
/// `offset..offset + dof`, the other arm's from the rest. What `sera build-graph
/// --enrich-data` adds to the latent roadmap with [`Builder::enrich`].
pub fn nodes_from_rows(
    vae: &Vae,
    rows: &[f32],
    width: usize,
    offset: usize,
    dof: usize,
    n: usize,
) -> Vec<Node> {
    let count = rows.len() / width.max(1);
    let safe: Vec<usize> = (0..count)
        .filter(|&r| rows[r * width + width - 1] == 1.0)
        .collect();
    let take = n.min(safe.len());
    let pick: Vec<usize> = (0..take)
        .map(|i| safe[i * safe.len() / take.max(1)])
        .collect();
    let raw: Vec<f32> = pick
        .iter()
        .flat_map(|&r| rows[r * width..(r + 1) * width].to_vec())
        .collect();
    let (mut mu, mut lv) = (vec![0f32; pick.len() * 2], vec![0f32; pick.len() * 2]);
    vae.encode_batch(&raw, &mut mu, &mut lv, &mut Scratch::default());
    pick.iter()
        .enumerate()
        .map(|(k, &r)| {
            let row = &rows[r * width..(r + 1) * width - 1];
            Node {
                latent: [mu[2 * k] as f64, mu[2 * k + 1] as f64],
                q: row[offset..offset + dof]
                    .iter()
                    .map(|&v| v as f64)
                    .collect(),
                q_other: row
                    .iter()
                    .enumerate()
                    .filter(|(c, _)| *c < offset || *c >= offset + dof)
                    .map(|(_, &v)| v as f64)
                    .collect(),
                safe_prob: 1.0,
            }
        })
        .collect()
}

/// `n` random configurations of `arm` as joint-space nodes (no latent position), seeded:
/// what `sera build-graph --joint-nodes` adds with [`join_in_joint_space`].
pub fn random_joint_nodes(scene: &Scene, arm: usize, n: usize, seed: u64) -> Vec<Node> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let other: usize =
        scene.arms.iter().map(|x| x.robot.dof()).sum::<usize>() - scene.arms[arm].robot.dof();
    (0..n)
        .map(|_| Node {
            latent: [f64::NAN, f64::NAN],
            q: scene.arms[arm].robot.random_configuration(&mut rng),
            q_other: vec![0.0; other],
            safe_prob: 1.0,
        })
        .collect()
}

/// Adds `extra` configurations to `map` as joint-space nodes: the valid ones (inside the
/// limits, free of the table and the arm itself) are joined to their `k` nearest nodes in
/// joint space by swept-checked edges, and the largest component is kept. Returns the nodes
/// and edges added.
///
/// # Errors
/// [`GraphError::Invalid`] when the map's arm is not in the scene.
pub fn join_in_joint_space(
    scene: &Scene,
    map: &mut Roadmap,
    extra: &[Node],
    k: usize,
) -> Result<(usize, usize)> {
    let arm_scene = scene
        .only_arm(map.arm)
        .map_err(|e| GraphError::Invalid(e.to_string()))?;
    let robot = &scene.arms[map.arm].robot;
    Ok(join_with(&arm_scene, robot, map, extra, k, None))
}

fn join_with(
    arm_scene: &Scene,
    robot: &sera_robot::RobotModel,
    map: &mut Roadmap,
    extra: &[Node],
    k: usize,
    progress: Option<&EdgeProgress<'_>>,
) -> (usize, usize) {
    let valid: Vec<Node> = extra
        .par_iter()
        .map_init(
            || QueryContext::new(arm_scene),
            |ctx, n| {
                (robot.check_joints(&n.q).is_ok() && !ctx.in_collision_with(&[&n.q], PairMask::ALL))
                    .then(|| n.clone())
            },
        )
        .flatten()
        .collect();
    let start = map.nodes.len();
    map.nodes.extend(valid);
    let nodes = &map.nodes;
    let mut candidates: Vec<(u32, u32)> = (start..nodes.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            // Its k nearest among all nodes, and among the map's earlier nodes: new nodes
            // that lie close together (a trajectory, a line) still join the map.
            let nearest = |range: std::ops::Range<usize>| {
                nearest_in_joint_space(nodes, i, range, k)
                    .into_iter()
                    .map(|j| (0.0, j))
                    .collect::<Vec<(f64, usize)>>()
            };
            let mut d = nearest(0..nodes.len());
            if start > 0 {
                d.extend(nearest(0..start));
            }
            d.into_iter()
                .map(move |(_, j)| (i.min(j) as u32, i.max(j) as u32))
        })
        .collect();
    candidates.sort_unstable();
    candidates.dedup();
    let added = checked_edges(arm_scene, nodes, &candidates, progress);
    let n_added = (map.nodes.len() - start, added.len());
    map.edges.extend(added);
    let (nodes, edges, _) = largest_component(std::mem::take(&mut map.nodes), &map.edges);
    (map.nodes, map.edges) = (nodes, edges);
    n_added
}

/// A roadmap without the VAE: `samples` uniformly random configurations of `arm` (seeded),
/// the valid ones joined to their `k` nearest neighbours in joint space by swept-checked
/// edges, largest component kept. The ablation baseline of the latent roadmap (same node
/// count, same checks), and a quick roadmap for tests. Node latents are NaN.
///
/// # Errors
/// [`GraphError::Invalid`] when `arm` is not in the scene or no node is valid.
pub fn joint_space_roadmap(
    scene: &Scene,
    arm: usize,
    samples: usize,
    k: usize,
    seed: u64,
) -> Result<Roadmap> {
    let a = scene
        .arms
        .get(arm)
        .ok_or_else(|| GraphError::Invalid(format!("the scene has no arm {arm}")))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let other = scene.arms.get(1 - arm.min(1)).map_or(0, |o| o.robot.dof());
    let extra: Vec<Node> = (0..samples)
        .map(|_| Node {
            latent: [f64::NAN, f64::NAN],
            q: a.robot.random_configuration(&mut rng),
            q_other: vec![0.0; other],
            safe_prob: 1.0,
        })
        .collect();
    let mut map = Roadmap {
        arm,
        nodes: Vec::new(),
        edges: Vec::new(),
    };
    join_in_joint_space(scene, &mut map, &extra, k)?;
    if map.nodes.is_empty() {
        return Err(GraphError::Invalid(format!(
            "none of {samples} random configurations of arm {arm} is valid"
        )));
    }
    Ok(map)
}

/// [`joint_space_roadmap`] with about `nodes` nodes (within 3%, at most four builds): the
/// share of random samples that are valid is what it is, so the sample count is scaled by
/// the share each build finds. The ablation of the latent roadmap at the same size.
///
/// # Errors
/// As [`joint_space_roadmap`].
pub fn joint_space_roadmap_of_size(
    scene: &Scene,
    arm: usize,
    nodes: usize,
    k: usize,
    seed: u64,
) -> Result<Roadmap> {
    let mut samples = nodes + nodes / 2;
    let mut tries = 0;
    loop {
        let m = joint_space_roadmap(scene, arm, samples, k, seed)?;
        tries += 1;
        let n = m.nodes.len().max(1);
        if n.abs_diff(nodes) * 100 <= 3 * nodes || tries >= 4 {
            return Ok(m);
        }
        samples = (samples as f64 * nodes as f64 / n as f64).round() as usize;
    }
}

/// The `k` nodes of `range` (other than `i`) nearest to node `i` in joint space.
fn nearest_in_joint_space(
    nodes: &[Node],
    i: usize,
    range: std::ops::Range<usize>,
    k: usize,
) -> Vec<usize> {
    let mut d: Vec<(f64, usize)> = range
        .filter(|&j| j != i)
        .map(|j| (distance(&nodes[i].q, &nodes[j].q), j))
        .collect();
    let kk = k.min(d.len());
    if kk > 0 {
        d.select_nth_unstable_by(kk - 1, |a, b| a.0.total_cmp(&b.0));
    }
    d.truncate(kk);
    d.into_iter().map(|(_, j)| j).collect()
}

/// The largest joint change from `a` to `b` (rad): what sets the duration of a straight
/// joint-space motion when every joint has the same speed limit.
///
/// ```
/// assert_eq!(sera_graph::roadmap::max_joint_change(&[0.0, 1.0], &[0.5, -1.0]), 2.0);
/// ```
pub fn max_joint_change(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (y - x).abs())
        .fold(0.0, f64::max)
}

/// Euclidean joint-space distance.
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

impl Roadmap {
    /// Saves as safetensors (documented in the crate README): `latent [N, 2]`, `q [N, dof]`,
    /// `q_other [N, other]`, `safe_prob [N]` (F64), `edges [E, 2]` (U32), `weights [E]` (F64),
    /// metadata `arm`.
    ///
    /// # Errors
    /// I/O errors.
    pub fn save(&self, path: &Path) -> Result<()> {
        let n = self.nodes.len();
        let dof = self.nodes.first().map_or(0, |x| x.q.len());
        let other = self.nodes.first().map_or(0, |x| x.q_other.len());
        let f64s = |v: Vec<f64>| -> Vec<u8> { v.iter().flat_map(|x| x.to_le_bytes()).collect() };
        let latent = f64s(self.nodes.iter().flat_map(|x| x.latent).collect());
        let q = f64s(self.nodes.iter().flat_map(|x| x.q.clone()).collect());
        let qo = f64s(self.nodes.iter().flat_map(|x| x.q_other.clone()).collect());
        let sp = f64s(self.nodes.iter().map(|x| x.safe_prob).collect());
        let e: Vec<u8> = self
            .edges
            .iter()
            .flat_map(|&(a, b, _)| [a, b])
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let w = f64s(self.edges.iter().map(|e| e.2).collect());
        let fmt = |m: String| GraphError::Format {
            path: path.to_owned(),
            message: m,
        };
        let views = vec![
            ("latent", TensorView::new(Dtype::F64, vec![n, 2], &latent)),
            ("q", TensorView::new(Dtype::F64, vec![n, dof], &q)),
            ("q_other", TensorView::new(Dtype::F64, vec![n, other], &qo)),
            ("safe_prob", TensorView::new(Dtype::F64, vec![n], &sp)),
            (
                "edges",
                TensorView::new(Dtype::U32, vec![self.edges.len(), 2], &e),
            ),
            (
                "weights",
                TensorView::new(Dtype::F64, vec![self.edges.len()], &w),
            ),
        ];
        let views: Vec<(&str, TensorView)> = views
            .into_iter()
            .map(|(k, v)| v.map(|v| (k, v)).map_err(|e| fmt(e.to_string())))
            .collect::<Result<_>>()?;
        let meta = std::collections::HashMap::from([("arm".to_owned(), self.arm.to_string())]);
        let buf = safetensors::serialize(views, Some(meta)).map_err(|e| fmt(e.to_string()))?;
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, buf).map_err(|source| GraphError::Io {
            path: tmp.clone(),
            source,
        })?;
        std::fs::rename(&tmp, path).map_err(|source| GraphError::Io {
            path: path.to_owned(),
            source,
        })
    }

    /// Loads a roadmap saved by [`Roadmap::save`].
    ///
    /// # Errors
    /// I/O errors and [`GraphError::Format`] naming the tensor that is missing or malformed.
    pub fn load(path: &Path) -> Result<Self> {
        let buf = std::fs::read(path).map_err(|source| GraphError::Io {
            path: path.to_owned(),
            source,
        })?;
        let fmt = |m: String| GraphError::Format {
            path: path.to_owned(),
            message: m,
        };
        let (_, header) = SafeTensors::read_metadata(&buf).map_err(|e| fmt(e.to_string()))?;
        let arm: usize = header
            .metadata()
            .as_ref()
            .and_then(|m| m.get("arm"))
            .and_then(|a| a.parse().ok())
            .ok_or_else(|| fmt("metadata 'arm' missing".into()))?;
        let st = SafeTensors::deserialize(&buf).map_err(|e| fmt(e.to_string()))?;
        let get =
            |name: &str, dtype: Dtype, cols: Option<usize>| -> Result<(Vec<usize>, Vec<u8>)> {
                let t = st
                    .tensor(name)
                    .map_err(|_| fmt(format!("tensor '{name}' missing")))?;
                if t.dtype() != dtype || cols.is_some_and(|c| t.shape().get(1) != Some(&c)) {
                    return Err(fmt(format!(
                        "tensor '{name}': dtype {:?} shape {:?}",
                        t.dtype(),
                        t.shape()
                    )));
                }
                Ok((t.shape().to_vec(), t.data().to_vec()))
            };
        let f64s = |b: &[u8]| -> Vec<f64> {
            b.chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
                .collect()
        };
        let (ls, latent) = get("latent", Dtype::F64, Some(2))?;
        let n = ls[0];
        let (qs, q) = get("q", Dtype::F64, None)?;
        let (os, qo) = get("q_other", Dtype::F64, None)?;
        let (_, sp) = get("safe_prob", Dtype::F64, None)?;
        let (es, e) = get("edges", Dtype::U32, Some(2))?;
        let (_, w) = get("weights", Dtype::F64, None)?;
        let (latent, q, qo, sp, w) = (f64s(&latent), f64s(&q), f64s(&qo), f64s(&sp), f64s(&w));
        let (dof, other) = (
            qs.get(1).copied().unwrap_or(0),
            os.get(1).copied().unwrap_or(0),
        );
        if qs[0] != n || os[0] != n || sp.len() != n || w.len() != es[0] {
            return Err(fmt("tensor lengths disagree".into()));
        }
        let e: Vec<u32> = e
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap_or([0; 4])))
            .collect();
        if e.iter().any(|&i| i as usize >= n) {
            return Err(fmt("an edge names a node that does not exist".into()));
        }
        // What planning relies on: nodes to plan through, finite configurations (latents
        // may be NaN: decoded and joint-space roadmaps have none), probabilities, and
        // positive finite edge lengths.
        if n == 0 {
            return Err(fmt("the roadmap holds no node".into()));
        }
        if let Some(i) = q.iter().chain(&qo).position(|x| !x.is_finite()) {
            let (t, i) = if i < q.len() {
                ("q", i)
            } else {
                ("q_other", i - q.len())
            };
            let d = if t == "q" { dof } else { other };
            return Err(fmt(format!(
                "tensor '{t}': node {} joint {} is not finite",
                i / d.max(1),
                i % d.max(1)
            )));
        }
        if let Some(i) = sp.iter().position(|p| !(0.0..=1.0).contains(p)) {
            return Err(fmt(format!(
                "tensor 'safe_prob': node {i} has {}, not a probability",
                sp[i]
            )));
        }
        if let Some(k) = w.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(fmt(format!(
                "tensor 'weights': edge {k} has length {}, not a finite length >= 0",
                w[k]
            )));
        }
        Ok(Self {
            arm,
            nodes: (0..n)
                .map(|i| Node {
                    latent: [latent[2 * i], latent[2 * i + 1]],
                    q: q[i * dof..(i + 1) * dof].to_vec(),
                    q_other: qo[i * other..(i + 1) * other].to_vec(),
                    safe_prob: sp[i],
                })
                .collect(),
            edges: (0..es[0]).map(|k| (e[2 * k], e[2 * k + 1], w[k])).collect(),
        })
    }
}
