//! Which roadmap nodes would bring the arm too close to sensed obstacle points.
//!
//! Every node's link bounding spheres are placed once (FK of the node's configuration);
//! a node is *threatened* by an obstacle point when any sphere comes within the safety
//! distance of it. Searches test nodes lazily — only the nodes A* actually reaches — and
//! remember the answer for the rest of the search.

use std::cell::Cell;

use nalgebra::{Isometry3, Point3, Vector3};
use sera_scene::{Owner, QueryContext, Scene};

use crate::roadmap::Roadmap;

/// Bounding spheres (and, for cuboids, the exact boxes) of every node's links, in the
/// world frame.
#[derive(Debug, Clone)]
pub struct NodeSpheres {
    /// Bodies per node.
    pub per_node: usize,
    /// `(centre, radius)`, `per_node` consecutive entries per node.
    pub spheres: Vec<(Point3<f64>, f64)>,
    /// `box_from_world` and half extents of cuboid bodies (`None` for other shapes, which
    /// use their sphere), same layout.
    pub boxes: Vec<Option<(Isometry3<f64>, Vector3<f64>)>>,
    /// One ball per node around all its link spheres: a point farther than its radius
    /// plus the safety distance threatens none of the links (one test instead of one per
    /// link).
    pub balls: Vec<(Point3<f64>, f64)>,
}

impl NodeSpheres {
    /// Places the spheres of every node of `roadmap` (the planning arm's bodies in `scene`).
    pub fn new(scene: &Scene, roadmap: &Roadmap) -> Self {
        let arm = roadmap.arm;
        let bodies: Vec<usize> = scene
            .bodies
            .iter()
            .enumerate()
            .filter(|(_, b)| matches!(b.owner, Owner::Arm { arm: a, .. } if a == arm))
            .map(|(i, _)| i)
            .collect();
        let mut ctx = QueryContext::new(scene);
        let mut qs: Vec<Vec<f64>> = scene
            .arms
            .iter()
            .map(|a| vec![0.0; a.robot.dof()])
            .collect();
        let mut spheres = Vec::with_capacity(roadmap.nodes.len() * bodies.len());
        let mut boxes = Vec::with_capacity(roadmap.nodes.len() * bodies.len());
        for n in &roadmap.nodes {
            qs[arm].copy_from_slice(&n.q);
            let refs: Vec<&[f64]> = qs.iter().map(|q| q.as_slice()).collect();
            ctx.set_configuration(&refs);
            for &b in &bodies {
                let body = &scene.bodies[b];
                spheres.push((ctx.body_pose(b) * body.sphere_center, body.sphere_radius));
                boxes.push(
                    body.cuboid
                        .map(|c| (ctx.body_pose(b).inverse(), c.half_extents)),
                );
            }
        }
        let per = bodies.len().max(1);
        let balls = spheres
            .chunks(per)
            .map(|ch| {
                let c =
                    ch.iter().fold(Vector3::zeros(), |a, (p, _)| a + p.coords) / ch.len() as f64;
                let c = Point3::from(c);
                let r = ch
                    .iter()
                    .map(|(p, r)| (p - c).norm() + r)
                    .fold(0.0, f64::max);
                (c, r)
            })
            .collect();
        Self {
            per_node: bodies.len(),
            spheres,
            boxes,
            balls,
        }
    }

    /// Does node `i` come within `safety_m` of any of `points`? Exact for cuboid links
    /// (point-to-box distance after a sphere cull), conservative (bounding sphere) otherwise.
    #[inline]
    pub fn threatened(&self, i: usize, points: &[Point3<f64>], safety_m: f64) -> bool {
        points.iter().any(|p| self.within(i, p, safety_m))
    }

    /// Does node `i` come within `radii[k]` of `points[k]` for some `k`? (Each sensed point
    /// carries its own safety distance.)
    #[inline]
    pub fn threatened_each(&self, i: usize, points: &[Point3<f64>], radii: &[f64]) -> bool {
        points.iter().zip(radii).any(|(p, &r)| self.within(i, p, r))
    }

    /// Is some link of node `i` within `safety_m` of `p`?
    #[inline]
    pub fn within(&self, i: usize, p: &Point3<f64>, safety_m: f64) -> bool {
        if let Some((c, r)) = self.balls.get(i) {
            let reach = r + safety_m;
            if (c - p).norm_squared() >= reach * reach {
                return false;
            }
        }
        let range = i * self.per_node..(i + 1) * self.per_node;
        let (s, b) = (&self.spheres[range.clone()], &self.boxes[range]);
        s.iter().zip(b).any(|((c, r), bx)| {
            if (c - p).norm_squared() >= (r + safety_m) * (r + safety_m) {
                return false;
            }
            match bx {
                Some((box_from_world, h)) => {
                    let q = box_from_world * p;
                    let outside = (q.coords.abs() - h).map(|x| x.max(0.0));
                    outside.norm_squared() < safety_m * safety_m
                }
                None => true,
            }
        })
    }

    /// Classifies node `i` against per-point radii `hard[k] ≤ soft[k]`: 2 when some link
    /// comes within `hard[k]` of `points[k]`, 1 when only within `soft[k]`, 0 otherwise — one
    /// pass for both (exact for cuboids, bounding sphere otherwise).
    pub fn classify(&self, i: usize, points: &[Point3<f64>], hard: &[f64], soft: &[f64]) -> u8 {
        let range = i * self.per_node..(i + 1) * self.per_node;
        let (s, b) = (&self.spheres[range.clone()], &self.boxes[range]);
        let ball = self.balls.get(i);
        let mut class = 0u8;
        for ((p, &h), &so) in points.iter().zip(hard).zip(soft) {
            if let Some((c, r)) = ball {
                let reach = r + so;
                if (c - p).norm_squared() >= reach * reach {
                    continue;
                }
            }
            for ((c, r), bx) in s.iter().zip(b) {
                if (c - p).norm_squared() >= (r + so) * (r + so) {
                    continue;
                }
                let d2 = match bx {
                    Some((box_from_world, he)) => {
                        let q = box_from_world * p;
                        (q.coords.abs() - he).map(|x| x.max(0.0)).norm_squared()
                    }
                    None => 0.0,
                };
                if d2 < h * h {
                    return 2;
                }
                if d2 < so * so {
                    class = 1;
                }
            }
        }
        class
    }

    /// The smallest distance from node `i`'s links to any of `points` (exact for cuboids,
    /// the bounding sphere's otherwise); infinity without points.
    pub fn clearance(&self, i: usize, points: &[Point3<f64>]) -> f64 {
        let range = i * self.per_node..(i + 1) * self.per_node;
        let (s, b) = (&self.spheres[range.clone()], &self.boxes[range]);
        let mut best = f64::INFINITY;
        for p in points {
            for ((c, r), bx) in s.iter().zip(b) {
                let d = match bx {
                    Some((box_from_world, h)) => {
                        let q = box_from_world * p;
                        (q.coords.abs() - h).map(|x| x.max(0.0)).norm()
                    }
                    None => ((c - p).norm() - r).max(0.0),
                };
                best = best.min(d);
            }
        }
        best
    }
}

/// A lazily evaluated two-level classification of nodes (see [`NodeSpheres::classify`]):
/// blocked within the hard radii, "cramped" within the soft ones.
#[derive(Debug)]
pub struct LazyClass<'a> {
    spheres: &'a NodeSpheres,
    points: &'a [Point3<f64>],
    hard: Vec<f64>,
    soft: Vec<f64>,
    /// The points' bounding box, grown by the largest soft radius: a link sphere that stays
    /// out of it is threatened by none of the points (one test instead of one per point).
    reach: Option<(Point3<f64>, Point3<f64>)>,
    /// 0 = unknown, else class + 1.
    memo: Vec<Cell<u8>>,
    /// Nodes tested so far.
    pub tested: Cell<usize>,
}

impl<'a> LazyClass<'a> {
    /// Classifies nodes against `points` with radii `hard[k] ≤ soft[k]`, on demand.
    pub fn new(
        spheres: &'a NodeSpheres,
        points: &'a [Point3<f64>],
        hard: Vec<f64>,
        soft: Vec<f64>,
        nodes: usize,
    ) -> Self {
        let grow = soft.iter().copied().fold(0.0, f64::max);
        let reach = points.first().map(|first| {
            let (mut lo, mut hi) = (*first, *first);
            for p in points {
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
            let g = Vector3::repeat(grow);
            (lo - g, hi + g)
        });
        Self {
            spheres,
            points,
            hard,
            soft,
            reach,
            memo: (0..nodes).map(|_| Cell::new(0)).collect(),
            tested: Cell::new(0),
        }
    }

    /// Does every link sphere of node `i` stay out of the points' reach box?
    #[inline]
    fn out_of_reach(&self, i: usize) -> bool {
        let Some((lo, hi)) = &self.reach else {
            return true;
        };
        let per = self.spheres.per_node;
        self.spheres.spheres[i * per..(i + 1) * per]
            .iter()
            .all(|(c, r)| {
                let d = (lo - c).sup(&(c - hi)).sup(&Vector3::zeros());
                d.norm_squared() >= r * r
            })
    }

    /// Node `i`'s class: 0 free, 1 cramped, 2 blocked.
    #[inline]
    pub fn class(&self, i: usize) -> u8 {
        match self.memo[i].get() {
            0 => {
                self.tested.set(self.tested.get() + 1);
                let c =
                    if self.points.is_empty() || (self.points.len() >= 4 && self.out_of_reach(i)) {
                        0
                    } else {
                        self.spheres
                            .classify(i, self.points, &self.hard, &self.soft)
                    };
                self.memo[i].set(c + 1);
                c
            }
            m => m - 1,
        }
    }

    /// Blocks nodes within `safety_m` of any of `points` (one level: nothing is cramped).
    pub fn blocking(
        spheres: &'a NodeSpheres,
        points: &'a [Point3<f64>],
        safety_m: f64,
        nodes: usize,
    ) -> Self {
        let radii = vec![safety_m; points.len()];
        Self::new(spheres, points, radii.clone(), radii, nodes)
    }

    /// Is node `i` blocked?
    #[inline]
    pub fn blocked(&self, i: usize) -> bool {
        self.class(i) == 2
    }

    /// Is node `i` cramped (within the soft radii only)?
    #[inline]
    pub fn cramped(&self, i: usize) -> bool {
        self.class(i) == 1
    }
}
