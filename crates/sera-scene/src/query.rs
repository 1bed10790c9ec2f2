//! Collision and clearance queries on a [`Scene`] at given joint values.
//!
//! A [`QueryContext`] owns the scratch buffers (link poses, body poses, bounding spheres),
//! so queries never allocate. Every query runs the same three steps:
//!
//! 1. forward kinematics of every arm, straight into world frame;
//! 2. a broad phase on bounding spheres (one per collision body, centre cached in the link
//!    frame) that rejects most pairs with a dot product, then, for hull links, on their
//!    bounding capsules and a separating axis along the capsules' closest direction;
//! 3. the exact narrow phase of `parry3d-f64` on the survivors: SAT for cuboid pairs in
//!    [`QueryContext::in_collision`] (which visits pairs by collision rate per unit of
//!    test cost, see [`Scene::collision_order`]), GJK (and EPA for penetration depth) in
//!    [`QueryContext::clearance`], a best-first search in which a pair's lower bound is
//!    tightened stage by stage only while it can still be the nearest.

use nalgebra::{Isometry3, Point3, Unit, Vector3};
use parry3d_f64::query::gjk::{GJKResult, VoronoiSimplex};
use parry3d_f64::query::{self, details, ClosestPoints};
use parry3d_f64::shape::Shape;
use serde::Serialize;

use crate::body::{Owner, Support};
use crate::epa::Depth;
use crate::scene::{LinkRef, Pair, PairKind, PairMask, Scene};

/// The closest (or deepest-penetrating) pair of a clearance query.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClosestPair {
    /// The pair's kind.
    pub kind: PairKind,
    /// First link (or box).
    pub a: LinkRef,
    /// Second link (or box).
    pub b: LinkRef,
    /// Signed distance: positive = gap, negative = penetration depth (m).
    pub signed_distance_m: f64,
    /// Closest (contact) point on `a`, world frame.
    pub a_in_world: [f64; 3],
    /// Closest (contact) point on `b`, world frame.
    pub b_in_world: [f64; 3],
    /// The same point on `a` in `a`'s own link frame (paper eq. 1), or box frame.
    pub a_in_link: [f64; 3],
    /// The same point on `b` in `b`'s own link frame, or box frame.
    pub b_in_link: [f64; 3],
}

/// Result of a clearance query.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Clearance {
    /// Minimum distance over the considered pairs, ≥ 0; 0 exactly when in collision.
    pub distance_m: f64,
    /// `true` when some pair touches or overlaps.
    pub in_collision: bool,
    /// The pair that attains the minimum (`None` for a scene without pairs).
    pub closest: Option<ClosestPair>,
}

/// Scratch buffers for queries on one scene; create one per thread.
#[derive(Debug, Clone)]
pub struct QueryContext<'s> {
    pub(crate) scene: &'s Scene,
    link_poses: Vec<Vec<Isometry3<f64>>>,
    body_world: Vec<Isometry3<f64>>,
    pub(crate) sphere_world: Vec<Point3<f64>>,
    center_in_link: Vec<Point3<f64>>,
    /// The pairs in the order `in_collision` visits them ([`Scene::collision_order`], or
    /// the pairs' own order when that is not a permutation of them).
    collision_order: Vec<u32>,
    /// Per [`mask_index`]: the pairs of that mask, in the scene's order.
    mask_pairs: [Vec<u32>; 8],
    /// The pair [`Self::closest`] found last (it goes first at the next query).
    last_closest: Option<u32>,
    /// [`Self::closest`]'s pairs left after the first, with their sphere gaps (kept to reuse
    /// the allocation).
    left: Vec<(f64, u32)>,
    /// Per pair: squared sum of the bounding-sphere radii (`NaN` for pairs with a static
    /// box, which use the sphere-vs-box test).
    pair_r2: Vec<f64>,
    /// `pose_stamp[i] == stamp` when `body_world[i]` is up to date.
    pose_stamp: Vec<u64>,
    stamp: u64,
    /// Bounding capsules of every body, flattened: body `i` owns
    /// `cap_start[i]..cap_start[i + 1]`; segment ends in the link frame (statics: world) with
    /// the radius, and the ends in the world at the last configuration.
    cap_start: Vec<u32>,
    cap_in_link: Vec<(Point3<f64>, Point3<f64>, f64)>,
    cap_world: Vec<(Point3<f64>, Point3<f64>)>,
    /// Per pair: 1 when both bodies have capsules, 2 for a capsule against a static cuboid.
    pair_cap: Vec<u8>,
    /// The penetration-depth polytope's buffers (a cell: distance queries take `&self`).
    epa: std::cell::RefCell<crate::epa::Epa>,
    /// Per arm, the joint values its link poses were last computed for (bit patterns):
    /// an arm set to the same values again keeps its poses (a parked arm beside one that
    /// moves, a configuration queried twice), so its forward kinematics is not redone.
    fk_of: Vec<Vec<u64>>,
    /// The arms' bodies, in the scene's order (for [`Self::arm_point_distance`]).
    arm_bodies: Vec<u32>,
}

impl<'s> QueryContext<'s> {
    /// A context for `scene`.
    pub fn new(scene: &'s Scene) -> Self {
        let link_poses = scene
            .arms
            .iter()
            .map(|a| vec![Isometry3::identity(); a.robot.links.len()])
            .collect();
        let body_world: Vec<Isometry3<f64>> =
            scene.bodies.iter().map(|b| b.frame_from_shape).collect();
        let center_in_link: Vec<Point3<f64>> = scene
            .bodies
            .iter()
            .map(|b| b.frame_from_shape * b.sphere_center)
            .collect();
        let sphere_world = center_in_link.clone();
        let mut cap_start = vec![0u32];
        let mut cap_in_link = Vec::new();
        for b in &scene.bodies {
            for c in &b.capsules {
                cap_in_link.push((b.frame_from_shape * c.a, b.frame_from_shape * c.b, c.radius));
            }
            cap_start.push(cap_in_link.len() as u32);
        }
        Self {
            scene,
            link_poses,
            body_world,
            sphere_world,
            center_in_link,
            collision_order: if is_permutation(&scene.collision_order, scene.pairs.len()) {
                scene.collision_order.clone()
            } else {
                (0..scene.pairs.len() as u32).collect()
            },
            mask_pairs: std::array::from_fn(|m| {
                let mask = PairMask {
                    arm_arm: m & 1 != 0,
                    arm_static: m & 2 != 0,
                    self_collision: m & 4 != 0,
                };
                (0..scene.pairs.len() as u32)
                    .filter(|&k| mask.contains(scene.pairs[k as usize].kind))
                    .collect()
            }),
            last_closest: None,
            left: Vec::with_capacity(scene.pairs.len()),
            pair_r2: scene
                .pairs
                .iter()
                .map(|p| {
                    let (a, b) = (&scene.bodies[p.a], &scene.bodies[p.b]);
                    match b.owner {
                        Owner::Static { .. } => f64::NAN,
                        Owner::Arm { .. } => (a.sphere_radius + b.sphere_radius).powi(2),
                    }
                })
                .collect(),
            pose_stamp: vec![0; scene.bodies.len()],
            stamp: 0,
            cap_start,
            cap_world: cap_in_link.iter().map(|c| (c.0, c.1)).collect(),
            cap_in_link,
            pair_cap: scene
                .pairs
                .iter()
                .map(|p| {
                    let (a, b) = (&scene.bodies[p.a], &scene.bodies[p.b]);
                    match (!a.capsules.is_empty(), !b.capsules.is_empty(), b.owner) {
                        (true, true, _) => 1,
                        (true, false, Owner::Static { .. }) if b.cuboid.is_some() => 2,
                        _ => 0,
                    }
                })
                .collect(),
            epa: Default::default(),
            fk_of: vec![Vec::new(); scene.arms.len()],
            arm_bodies: (0..scene.bodies.len() as u32)
                .filter(|&i| matches!(scene.bodies[i as usize].owner, Owner::Arm { .. }))
                .collect(),
        }
    }

    /// The scene.
    pub fn scene(&self) -> &'s Scene {
        self.scene
    }

    /// `world_from_link` of every link of `arm` at the last configuration set.
    pub fn link_poses(&self, arm: usize) -> &[Isometry3<f64>] {
        &self.link_poses[arm]
    }

    /// World pose of body `i` at the last configuration set.
    pub fn body_pose(&self, i: usize) -> &Isometry3<f64> {
        &self.body_world[i]
    }

    /// Distance from body `i` (at the last configuration set) to the world point `p`; 0
    /// inside.
    pub fn body_point_distance(&self, i: usize, p: &Point3<f64>) -> f64 {
        let body = &self.scene.bodies[i];
        if let Support::Hull(h) = body.support_map() {
            // parry's own projection (GJK toward the point), on the hull's climbing support
            // map instead of the polyhedron's scan of every vertex: the same vertices, found
            // in a step or two (the same distance up to rounding where two vertices tie).
            let local = self.body_world[i].inverse_transform_point(p);
            let proj = query::point::local_point_projection_on_support_map(
                h,
                &mut VoronoiSimplex::new(),
                &local,
                true,
            );
            return nalgebra::distance(&local, &proj.point);
        }
        body.shape.distance_to_point(&self.body_world[i], p, true)
    }

    /// Distance from the arms' bodies (at the configuration last set with
    /// [`Self::set_configuration`]) to the world point `p` (0 inside) when it is at most
    /// `below`; `f64::INFINITY` when it is more. A body whose bounding sphere lies farther
    /// than `below` is skipped, so a bound makes the query cheap far from the arm; the
    /// distance returned is the same, bit for bit, as without one.
    ///
    /// # Example
    /// ```
    /// use nalgebra::Point3;
    /// let scene = sera_scene::Scene::builtin("dual_manipulator_h").unwrap();
    /// let solo = scene.only_arm(1).unwrap();
    /// let mut ctx = sera_scene::QueryContext::new(&solo);
    /// ctx.set_configuration(&[&[0.0; 6]]);
    /// let p = Point3::new(0.0, 0.0, 2.0);
    /// let d = ctx.arm_point_distance(&p, f64::INFINITY);
    /// assert!(d > 0.0 && d.is_finite());
    /// assert_eq!(ctx.arm_point_distance(&p, d), d);
    /// assert_eq!(ctx.arm_point_distance(&p, 0.5 * d), f64::INFINITY);
    /// ```
    pub fn arm_point_distance(&self, p: &Point3<f64>, below: f64) -> f64 {
        // Slack for rounding: a body is skipped only when its sphere is clearly beyond
        // `below`, and a distance is exact whenever it is returned.
        const SLACK_M: f64 = 1e-9;
        let mut best = f64::INFINITY;
        for &i in &self.arm_bodies {
            let i = i as usize;
            let body = &self.scene.bodies[i];
            let reach = below + SLACK_M + body.sphere_radius;
            if reach < 0.0 || (p - self.sphere_world[i]).norm_squared() > reach * reach {
                continue;
            }
            let d = match &body.cuboid {
                Some(c) => box_point_distance(
                    &self.body_world[i].inverse_transform_point(p),
                    &c.half_extents,
                ),
                None => self.body_point_distance(i, p),
            };
            best = best.min(d);
        }
        if best > below + SLACK_M {
            f64::INFINITY
        } else {
            best
        }
    }

    /// Sets the joint values (one DoF vector per arm) and updates every pose.
    ///
    /// Unchecked, for hot loops: validate user input with [`Scene::check_joints`].
    ///
    /// # Panics
    /// When the number of vectors or their lengths do not match the scene (programming
    /// errors).
    #[inline]
    pub fn set_configuration(&mut self, qs: &[&[f64]]) {
        self.set_configuration_lazy(qs);
        for i in 0..self.body_world.len() {
            self.ensure_pose(i);
        }
    }

    /// FK and bounding spheres only; body poses are filled in by [`Self::ensure_pose`].
    #[inline]
    fn set_configuration_lazy(&mut self, qs: &[&[f64]]) {
        assert_eq!(qs.len(), self.scene.arms.len(), "one joint vector per arm");
        // Bit `ai` set when arm `ai`'s poses change (arms past the 64th always count as moved).
        let mut moved = 0u64;
        for (ai, arm) in self.scene.arms.iter().enumerate() {
            let same = self.fk_of[ai].len() == qs[ai].len()
                && self.fk_of[ai]
                    .iter()
                    .zip(qs[ai])
                    .all(|(a, b)| *a == b.to_bits());
            if same {
                continue;
            }
            arm.robot
                .fk_into_with_base(&arm.world_from_base, qs[ai], &mut self.link_poses[ai]);
            self.fk_of[ai].clear();
            self.fk_of[ai].extend(qs[ai].iter().map(|x| x.to_bits()));
            if ai < 64 {
                moved |= 1 << ai;
            }
        }
        let fresh = |arm: usize| arm >= 64 || moved & (1 << arm) != 0;
        self.stamp += 1;
        for (i, body) in self.scene.bodies.iter().enumerate() {
            if let Owner::Arm { arm, link } = body.owner {
                if !fresh(arm) {
                    continue;
                }
                let pose = &self.link_poses[arm][link.0];
                self.sphere_world[i] = pose * self.center_in_link[i];
                for c in self.cap_start[i] as usize..self.cap_start[i + 1] as usize {
                    let (a, b, _) = &self.cap_in_link[c];
                    self.cap_world[c] = (pose * a, pose * b);
                }
            }
        }
    }

    /// The capsules of body `i` (indices into `cap_in_link` / `cap_world`).
    #[inline]
    fn caps(&self, i: usize) -> std::ops::Range<usize> {
        self.cap_start[i] as usize..self.cap_start[i + 1] as usize
    }

    /// A lower bound of pair `k`'s distance from the bodies' capsules (`-inf` when the pair
    /// has none), with a direction (world, first body toward the second) likely to
    /// separate the pair: for two bodies the smallest segment–segment distance less both
    /// radii over their capsules, along that closest pair; against a static cuboid, per
    /// capsule the largest gap along one of the box's axes less the radius, the smallest
    /// over the capsules, along that axis.
    #[inline]
    fn capsule_bound(&self, k: usize, p: &Pair) -> (f64, Option<Vector3<f64>>) {
        match self.pair_cap[k] {
            1 => {
                let mut best = (f64::INFINITY, None);
                for i in self.caps(p.a) {
                    let (a0, a1) = &self.cap_world[i];
                    let ra = self.cap_in_link[i].2;
                    for j in self.caps(p.b) {
                        let (b0, b1) = &self.cap_world[j];
                        let (x, y) = crate::bound::segment_closest(a0, a1, b0, b1);
                        let gap = (y - x).norm() - ra - self.cap_in_link[j].2;
                        if gap < best.0 {
                            best = (gap, Some((x, y)));
                        }
                    }
                }
                let dir = best
                    .1
                    .and_then(|(x, y)| Unit::try_new(y - x, 1e-12).map(Unit::into_inner));
                let pieces = self.caps(p.a).len().max(self.caps(p.b).len());
                (union_bound(best.0, pieces), dir)
            }
            2 => {
                let b = &self.scene.bodies[p.b];
                let Some(cb) = &b.cuboid else {
                    return (f64::NEG_INFINITY, None);
                };
                let mut worst = (f64::INFINITY, Vector3::zeros());
                for i in self.caps(p.a) {
                    let (a0, a1) = &self.cap_world[i];
                    let (u, v) = (
                        b.frame_from_shape.inverse_transform_point(a0),
                        b.frame_from_shape.inverse_transform_point(a1),
                    );
                    let (mut gap, mut axis) = (f64::NEG_INFINITY, Vector3::zeros());
                    for ax in 0..3 {
                        let (lo, hi) = (u[ax].min(v[ax]), u[ax].max(v[ax]));
                        let h = cb.half_extents[ax];
                        // Capsule beyond the box's +e face: the box lies toward -e from it.
                        if lo - h > gap {
                            gap = lo - h;
                            axis = Vector3::zeros();
                            axis[ax] = -1.0;
                        }
                        if -h - hi > gap {
                            gap = -h - hi;
                            axis = Vector3::zeros();
                            axis[ax] = 1.0;
                        }
                    }
                    let gap = gap - self.cap_in_link[i].2;
                    if gap < worst.0 {
                        worst = (gap, axis);
                    }
                }
                let pieces = self.caps(p.a).len();
                (
                    union_bound(worst.0, pieces),
                    Some(b.frame_from_shape.rotation * worst.1),
                )
            }
            _ => (f64::NEG_INFINITY, None),
        }
    }

    /// The separating-axis gap of pair `k` along `dir` (a direction of
    /// [`Self::capsule_bound`]; poses must be current): a lower bound of its distance, `-inf`
    /// for pairs without capsules or a direction.
    #[inline]
    pub(crate) fn pair_axis_gap(&self, k: usize, p: &Pair, dir: Option<Vector3<f64>>) -> f64 {
        if self.pair_cap[k] == 0 {
            return f64::NEG_INFINITY;
        }
        let (a, b) = (&self.scene.bodies[p.a], &self.scene.bodies[p.b]);
        let (sa, sb) = (a.support_map(), b.support_map());
        match (sa.get(), sb.get()) {
            (Some(ma), Some(mb)) => {
                axis_gap(dir, &self.body_world[p.a], ma, &self.body_world[p.b], mb)
            }
            _ => f64::NEG_INFINITY,
        }
    }

    /// The lower bound of pair `k`'s distance that queries order and prune by: the larger
    /// of the sphere and capsule bounds, with the capsules' candidate separating direction
    /// (for [`Self::pair_axis_gap`]).
    #[inline]
    pub(crate) fn lower_bound(&self, k: usize, p: &Pair) -> (f64, Option<Vector3<f64>>) {
        let s = self.sphere_gap(p);
        if self.pair_cap[k] == 0 {
            (s, None)
        } else {
            let (c, dir) = self.capsule_bound(k, p);
            (s.max(c), dir)
        }
    }

    #[inline]
    fn ensure_pose(&mut self, i: usize) {
        if self.pose_stamp[i] != self.stamp {
            let body = &self.scene.bodies[i];
            if let Owner::Arm { arm, link } = body.owner {
                self.body_world[i] = self.link_poses[arm][link.0] * body.frame_from_shape;
            }
            self.pose_stamp[i] = self.stamp;
        }
    }

    /// Sphere lower bound on the distance of a pair (may be negative). Against a static
    /// box the sphere is compared with the box itself, which is much tighter than the
    /// box's own bounding sphere (the table's is 0.86 m).
    #[inline]
    pub(crate) fn sphere_gap(&self, p: &Pair) -> f64 {
        let (a, b) = (&self.scene.bodies[p.a], &self.scene.bodies[p.b]);
        if let (Owner::Static { .. }, Some(cb)) = (b.owner, &b.cuboid) {
            let c = b
                .frame_from_shape
                .inverse_transform_point(&self.sphere_world[p.a]);
            return box_point_distance(&c, &cb.half_extents) - a.sphere_radius;
        }
        (self.sphere_world[p.a] - self.sphere_world[p.b]).norm() - a.sphere_radius - b.sphere_radius
    }

    /// The broad phase of pair `k`: `false` when its bounding volumes are apart.
    #[inline(always)]
    fn spheres_meet(&self, k: usize, p: &Pair) -> bool {
        let r2 = self.pair_r2[k];
        if r2.is_nan() {
            self.sphere_gap(p) <= 0.0
        } else {
            (self.sphere_world[p.a] - self.sphere_world[p.b]).norm_squared() <= r2
        }
    }

    /// Sphere test, capsule test, then the exact test (body poses computed on demand).
    #[inline]
    fn pair_intersects(&mut self, k: usize, p: &Pair) -> bool {
        self.spheres_meet(k, p) && self.capsules_then_narrow(k, p)
    }

    /// The capsule test (skipped without capsules), then the exact test, which starts from
    /// the capsules' separating direction: the capsule bound is computed once.
    #[inline(always)]
    fn capsules_then_narrow(&mut self, k: usize, p: &Pair) -> bool {
        if self.pair_cap[k] == 0 {
            return self.narrow_intersects(p, None);
        }
        let (gap, dir) = self.capsule_bound(k, p);
        gap <= 0.0 && self.narrow_intersects(p, dir)
    }

    /// The exact test of a pair whose bounding volumes meet (`dir`: a direction likely to
    /// separate it, tried first on hulls).
    #[inline(never)]
    fn narrow_intersects(&mut self, p: &Pair, dir: Option<Vector3<f64>>) -> bool {
        let (a, b) = (&self.scene.bodies[p.a], &self.scene.bodies[p.b]);
        self.ensure_pose(p.a);
        self.ensure_pose(p.b);
        let (pa, pb) = (&self.body_world[p.a], &self.body_world[p.b]);
        match (&a.cuboid, &b.cuboid) {
            (Some(ca), Some(cb)) => {
                crate::obb::cuboids_overlap(pa, &ca.half_extents, pb, &cb.half_extents)
            }
            _ => match (a.support_map().get(), b.support_map().get()) {
                (Some(ma), Some(mb)) if a.hull.is_some() || b.hull.is_some() => {
                    // Separating-axis proof along the bounding capsules' own axis: an exact
                    // "apart" from two support points, no GJK.
                    let (gap, deepest) = axis_gap_and_point(dir, pa, ma, pb, mb);
                    if gap > 0.0 {
                        return false;
                    }
                    // Against a box, the first body's point deepest toward it (the support
                    // point along the same axis) inside the box proves the contact.
                    if let (Some(cb), Some(x)) = (&b.cuboid, deepest) {
                        let c = pb.inverse_transform_point(&x);
                        if (c.coords.abs() - cb.half_extents).iter().all(|&v| v <= 0.0) {
                            return true;
                        }
                    }
                    details::intersection_test_support_map_support_map_with_params(
                        &pa.inv_mul(pb),
                        ma,
                        mb,
                        &mut VoronoiSimplex::new(),
                        local_direction(pa, dir).map(Unit::new_unchecked),
                    )
                    .0
                }
                (Some(ma), Some(mb)) => {
                    details::intersection_test_support_map_support_map(&pa.inv_mul(pb), ma, mb)
                }
                _ => query::intersection_test(pa, &*a.shape, pb, &*b.shape).unwrap_or(true),
            },
        }
    }

    /// [`Self::pair_intersects`] of pair `k` (poses current), with the cost of the stages
    /// it went through in rough nanoseconds — sphere 3, capsules 50, separating axis 70,
    /// GJK 700 — a fixed model rather than a clock, so that the order built on it is the
    /// same on every run.
    fn pair_test_cost(&mut self, k: usize, p: &Pair) -> (bool, usize) {
        if !self.spheres_meet(k, p) {
            return (false, 3);
        }
        if self.pair_cap[k] == 0 {
            return (self.narrow_intersects(p, None), 3 + 700);
        }
        let (gap, dir) = self.capsule_bound(k, p);
        if gap > 0.0 {
            return (false, 53);
        }
        if self.pair_axis_gap(k, p, dir) > 0.0 {
            return (false, 123);
        }
        (self.narrow_intersects(p, dir), 823)
    }

    /// Whether pair `k` of [`Scene::pairs`] touches or overlaps at the configuration last set.
    pub(crate) fn pair_in_collision(&mut self, k: usize) -> bool {
        let p = self.scene.pairs[k];
        self.pair_intersects(k, &p)
    }

    /// `true` when any pair selected by `mask` touches or overlaps (early exit).
    pub fn in_collision_with(&mut self, qs: &[&[f64]], mask: PairMask) -> bool {
        self.set_configuration_lazy(qs);
        self.in_collision_current(mask)
    }

    /// [`QueryContext::in_collision_with`] at the configuration last set with
    /// [`QueryContext::set_configuration`].
    pub fn in_collision_current(&mut self, mask: PairMask) -> bool {
        let scene = self.scene;
        let order = std::mem::take(&mut self.collision_order);
        let hit = order.iter().any(|&k| {
            let k = k as usize;
            let p = &scene.pairs[k];
            mask.contains(p.kind) && self.spheres_meet(k, p) && self.capsules_then_narrow(k, p)
        });
        self.collision_order = order;
        hit
    }

    /// Fast path of a two-arm scene: is anything (arm–arm, arm–table, self) in collision?
    ///
    /// # Example
    /// ```
    /// let scene = sera_scene::Scene::builtin("dual_manipulator_h").unwrap();
    /// let mut ctx = sera_scene::QueryContext::new(&scene);
    /// assert!(ctx.in_collision(&[0.0; 6], &[0.0; 6])); // forearms overlap mid-table
    /// assert!(!ctx.in_collision(&[1.2, 0.0, 0.0, 0.0, 0.0, 0.0], &[1.2, 0.0, 0.0, 0.0, 0.0, 0.0]));
    /// ```
    #[inline]
    pub fn in_collision(&mut self, q1: &[f64], q2: &[f64]) -> bool {
        self.in_collision_with(&[q1, q2], PairMask::ALL)
    }

    /// Every colliding pair selected by `mask` (diagnostic form of `in_collision`).
    pub fn colliding_pairs(
        &mut self,
        qs: &[&[f64]],
        mask: PairMask,
    ) -> Vec<(LinkRef, LinkRef, PairKind)> {
        self.set_configuration(qs);
        let scene = self.scene;
        let mut out = Vec::new();
        for (k, p) in scene
            .pairs
            .iter()
            .enumerate()
            .filter(|(_, p)| mask.contains(p.kind))
        {
            if self.pair_intersects(k, p) {
                out.push((
                    scene.owner_ref(scene.bodies[p.a].owner),
                    scene.owner_ref(scene.bodies[p.b].owner),
                    p.kind,
                ));
            }
        }
        out
    }

    /// Exact distance of one pair (0 when overlapping), no points: the swept check's query.
    #[inline]
    pub(crate) fn pair_distance(&self, p: &Pair, dir: Option<Vector3<f64>>) -> f64 {
        let (a, b) = (&self.scene.bodies[p.a], &self.scene.bodies[p.b]);
        let (pa, pb) = (&self.body_world[p.a], &self.body_world[p.b]);
        let (sa, sb) = (a.support_map(), b.support_map());
        match (sa.get(), sb.get()) {
            (Some(ma), Some(mb)) => {
                let pos12 = pa.inv_mul(pb);
                let mut simplex = VoronoiSimplex::new();
                match gjk_closest(pa, &pos12, ma, mb, dir, f64::MAX, &mut simplex) {
                    GJKResult::ClosestPoints(p1, p2, _) => (p1 - p2).norm(),
                    _ => 0.0,
                }
            }
            _ => query::distance(pa, &*a.shape, pb, &*b.shape).unwrap_or(0.0),
        }
    }

    /// For two cuboids, the largest gap along a face normal of either box (a lower bound
    /// on their distance, tighter than the spheres'); `-inf` for other shapes.
    #[inline]
    fn face_gap(&self, p: &Pair) -> f64 {
        let (a, b) = (&self.scene.bodies[p.a], &self.scene.bodies[p.b]);
        match (&a.cuboid, &b.cuboid) {
            (Some(ca), Some(cb)) => crate::obb::cuboids_face_gap(
                &self.body_world[p.a],
                &ca.half_extents,
                &self.body_world[p.b],
                &cb.half_extents,
            ),
            _ => f64::NEG_INFINITY,
        }
    }

    /// Signed distance and the two points in each shape's own frame.
    ///
    /// `None` when the pair is proven farther apart than `beyond` (GJK stops as soon as its
    /// lower bound passes it; a pair it does not stop on gets the same answer, bit for bit,
    /// as without the limit).
    fn pair_points(
        &self,
        p: &Pair,
        dir: Option<Vector3<f64>>,
        beyond: f64,
    ) -> Option<(f64, Point3<f64>, Point3<f64>)> {
        let (a, b) = (&self.scene.bodies[p.a], &self.scene.bodies[p.b]);
        let (pa, pb) = (&self.body_world[p.a], &self.body_world[p.b]);
        let pos12 = pa.inv_mul(pb);
        let (sa, sb) = (a.support_map(), b.support_map());
        let hull = matches!(sa, Support::Hull(_)) || matches!(sb, Support::Hull(_));
        if let (Some(ma), Some(mb)) = (sa.get(), sb.get()) {
            let mut simplex = VoronoiSimplex::new();
            let limit = if beyond.is_finite() { beyond } else { f64::MAX };
            match gjk_closest(pa, &pos12, ma, mb, dir, limit, &mut simplex) {
                // GJK's second point is in the first shape's frame (the distance is
                // computed as parry's own closest-points query leads to, bit for bit).
                GJKResult::ClosestPoints(p1, p2, _) => {
                    let p2 = pos12.inverse_transform_point(&p2);
                    return Some(((p1 - pos12 * p2).norm(), p1, p2));
                }
                // Stopped on the limit: its direction separates the shapes by more than
                // `beyond` (checked again here, since GJK also gives up this way after 100
                // iterations).
                GJKResult::NoIntersection(n)
                    if limit < f64::MAX
                        && axis_gap(Some(pa * n.into_inner()), pa, ma, pb, mb) > beyond =>
                {
                    return None;
                }
                _ => {
                    // Overlapping: the penetration depth. Hulls take our own EPA from
                    // GJK's simplex (parry's, started afresh, when it gives up); cuboids
                    // keep parry's contact query.
                    if hull {
                        // Only deeper than `-beyond` can beat the best so far.
                        let got = self
                            .epa
                            .borrow_mut()
                            .penetration_beyond(&pos12, ma, mb, &simplex, -beyond);
                        match got {
                            Some(Depth::Found(c)) => {
                                return Some((
                                    -c.depth,
                                    c.point_a,
                                    pos12.inverse_transform_point(&c.point_b),
                                ))
                            }
                            Some(Depth::NoDeeper) => return None,
                            None => {}
                        }
                    }
                    if let Some(c) = details::contact_support_map_support_map(&pos12, ma, mb, 0.0) {
                        return Some((c.dist.min(0.0), c.point1, c.point2));
                    }
                }
            }
        }
        Some(generic_points(pa, &*a.shape, pb, &*b.shape))
    }

    /// Minimum distance, the pair attaining it and its closest points in world and link
    /// frames, over the pairs selected by `mask`.
    pub fn clearance_with(&mut self, qs: &[&[f64]], mask: PairMask) -> Clearance {
        self.set_configuration(qs);
        self.clearance_current(mask)
    }

    /// [`QueryContext::clearance_with`] at the configuration last set with
    /// [`QueryContext::set_configuration`] (saves the FK when several queries share it).
    pub fn clearance_current(&mut self, mask: PairMask) -> Clearance {
        match self.closest(mask) {
            None => Clearance {
                distance_m: f64::INFINITY,
                in_collision: false,
                closest: None,
            },
            Some(c) => Clearance {
                distance_m: c.distance_m(),
                in_collision: c.touching,
                closest: Some(self.closest_pair(&c.pair, c.d, c.pa, c.pb)),
            },
        }
    }

    /// [`Self::clearance_with`]'s distance alone (the same value, bit for bit), without
    /// naming the closest pair: what hot loops need (no link names are copied).
    ///
    /// # Example
    /// ```
    /// let scene = sera_scene::Scene::builtin("dual_manipulator_h").unwrap();
    /// let mut ctx = sera_scene::QueryContext::new(&scene);
    /// let (a, b) = ([1.2, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0; 6]);
    /// let mask = sera_scene::PairMask::ARM_ARM;
    /// let d = ctx.distance_with(&[&a, &b], mask);
    /// assert_eq!(d, ctx.clearance_with(&[&a, &b], mask).distance_m);
    /// ```
    pub fn distance_with(&mut self, qs: &[&[f64]], mask: PairMask) -> f64 {
        self.set_configuration(qs);
        self.closest(mask).map_or(f64::INFINITY, |c| c.distance_m())
    }

    /// The smallest distance over the pairs of `mask`: its pair, the closest points in each
    /// shape's frame, and whether the pair touches.
    fn closest(&mut self, mask: PairMask) -> Option<Closest> {
        // Lower bounds that tighten in stages, each paid for only while the pair can still
        // be the closest: the bounding spheres, then the capsules and a separating axis (or
        // the boxes' face gap), then the exact distance. The pair closest at the last query
        // goes first (an arm moves little between queries, and a context's queries follow
        // one another in space): its distance prunes the others, most of them on their
        // spheres; those left go nearest sphere first. The minimum does not depend on the
        // order: a pair's exact distance is the same whatever bound GJK is given, and a
        // pair is skipped only when a lower bound of its distance is no smaller than one
        // found.
        let mut best: Option<(f64, usize, Point3<f64>, Point3<f64>)> = None;
        let warm = self
            .last_closest
            .filter(|&k| mask.contains(self.scene.pairs[k as usize].kind));
        if let Some(k) = warm {
            let k = k as usize;
            let g = self.sphere_gap(&self.scene.pairs[k]);
            self.refine(k, g, &mut best);
        }
        let d = best.as_ref().map_or(f64::INFINITY, |b| b.0);
        let mut left = std::mem::take(&mut self.left);
        left.clear();
        for &k in &self.mask_pairs[mask_index(mask)] {
            if Some(k) == warm {
                continue;
            }
            let g = self.sphere_gap(&self.scene.pairs[k as usize]);
            if g < d {
                left.push((g, k));
            }
        }
        left.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(g, k) in &left {
            if g >= best.as_ref().map_or(f64::INFINITY, |b| b.0) {
                break;
            }
            self.refine(k as usize, g, &mut best);
        }
        self.left = left;
        if let Some(b) = &best {
            self.last_closest = Some(b.1 as u32);
        }
        let mut best = best.map(|(d, i, pa, pb)| (d, self.scene.pairs[i], Some(i), pa, pb));
        // The pairs that can never touch: only those whose bound is below the distance found.
        for &(far, bound) in &self.scene.far_pairs {
            let d = best.as_ref().map_or(f64::INFINITY, |b| b.0);
            if !mask.contains(far.kind) || bound >= d || self.sphere_gap(&far) >= d {
                continue;
            }
            if let Some((d_pair, pa, pb)) = self.pair_points(&far, None, d) {
                if d_pair < d {
                    best = Some((d_pair, far, None, pa, pb));
                }
            }
        }
        let (d, pair, index, pa, pb) = best?;
        // `in_collision`'s own test (SAT for cuboids, GJK's intersection test for hulls)
        // decides touching contact; keep both answers consistent. Beyond `CONTACT_DOUBT_M`
        // no test can call the pair touching.
        let in_collision = d <= 0.0
            || (d < CONTACT_DOUBT_M && index.is_some_and(|i| self.pair_intersects(i, &pair)));
        Some(Closest {
            d,
            pair,
            pa,
            pb,
            touching: in_collision,
        })
    }

    /// [`Self::closest`]'s stages for pair `k` (sphere gap `g`): its exact distance into
    /// `best` when no bound proves it no nearer than `best` already is.
    #[inline]
    fn refine(&self, k: usize, g: f64, best: &mut Option<(f64, usize, Point3<f64>, Point3<f64>)>) {
        let d = best.as_ref().map_or(f64::INFINITY, |b| b.0);
        if g >= d {
            return;
        }
        let pair = &self.scene.pairs[k];
        let (bound, dir) = if self.pair_cap[k] != 0 {
            let (c, dir) = self.capsule_bound(k, pair);
            let bound = g.max(c);
            if bound >= d {
                return;
            }
            (bound.max(self.pair_axis_gap(k, pair, dir)), dir)
        } else {
            (g.max(self.face_gap(pair)), None)
        };
        if bound >= d {
            return;
        }
        if let Some((d_pair, pa, pb)) = self.pair_points(pair, dir, d) {
            if d_pair < d {
                *best = Some((d_pair, k, pa, pb));
            }
        }
    }

    /// Clearance over every pair of a two-arm scene.
    ///
    /// # Example
    /// ```
    /// let scene = sera_scene::Scene::builtin("dual_manipulator_h").unwrap();
    /// let mut ctx = sera_scene::QueryContext::new(&scene);
    /// let turned = [1.2, 0.0, 0.0, 0.0, 0.0, 0.0];
    /// let c = ctx.clearance(&turned, &turned);
    /// assert!(c.distance_m > 0.0 && !c.in_collision);
    /// let pair = c.closest.unwrap();
    /// assert!(pair.signed_distance_m > 0.0);
    /// ```
    pub fn clearance(&mut self, q1: &[f64], q2: &[f64]) -> Clearance {
        self.clearance_with(&[q1, q2], PairMask::ALL)
    }

    fn closest_pair(&self, pair: &Pair, d: f64, pa: Point3<f64>, pb: Point3<f64>) -> ClosestPair {
        let scene = self.scene;
        let frame = |i: usize, p: Point3<f64>| -> ([f64; 3], [f64; 3]) {
            let body = &scene.bodies[i];
            let world = self.body_world[i] * p;
            let in_link = match body.owner {
                Owner::Arm { .. } => body.frame_from_shape * p,
                Owner::Static { .. } => p,
            };
            (
                [world.x, world.y, world.z],
                [in_link.x, in_link.y, in_link.z],
            )
        };
        let (aw, al) = frame(pair.a, pa);
        let (bw, bl) = frame(pair.b, pb);
        ClosestPair {
            kind: pair.kind,
            a: scene.owner_ref(scene.bodies[pair.a].owner),
            b: scene.owner_ref(scene.bodies[pair.b].owner),
            signed_distance_m: d,
            a_in_world: aw,
            b_in_world: bw,
            a_in_link: al,
            b_in_link: bl,
        }
    }
}

/// A capsule bound over `pieces` capsules per body (the most of either): the smallest
/// piece-to-piece bound when it is a gap. An overlap of pieces says nothing of the depth:
/// parting a union takes one translation for all its pieces, which can be longer than any
/// piece's own, so no negative bound survives there (`-inf`); one capsule's stands.
#[inline]
fn union_bound(bound: f64, pieces: usize) -> f64 {
    if bound < 0.0 && pieces > 1 {
        f64::NEG_INFINITY
    } else {
        bound
    }
}

/// A distance below which clearance asks `in_collision`'s own test whether the nearest
/// pair touches (the exact tests agree to about 1e-9 m; a micrometre leaves a wide margin).
const CONTACT_DOUBT_M: f64 = 1e-6;

/// Whether `order` lists each of `0..n` once.
fn is_permutation(order: &[u32], n: usize) -> bool {
    let mut seen = vec![false; n];
    order.len() == n
        && order
            .iter()
            .all(|&k| (k as usize) < n && !std::mem::replace(&mut seen[k as usize], true))
}

/// The pairs of `scene` (indices), by decreasing collision rate per unit of test cost on
/// `samples` random configurations within the limits (a fixed seed: the same scene gives
/// the same order); ties keep the pairs' own order.
pub(crate) fn collision_order(scene: &Scene, samples: usize) -> Vec<u32> {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut ctx = QueryContext::new(scene);
    let mut hits = vec![0usize; scene.pairs.len()];
    let mut cost = vec![0usize; scene.pairs.len()];
    let mut qs: Vec<Vec<f64>> = Vec::new();
    for _ in 0..samples {
        qs.clear();
        qs.extend(
            scene
                .arms
                .iter()
                .map(|a| a.robot.random_configuration(&mut rng)),
        );
        let refs: Vec<&[f64]> = qs.iter().map(Vec::as_slice).collect();
        ctx.set_configuration(&refs);
        for (k, p) in scene.pairs.iter().enumerate() {
            let (hit, c) = ctx.pair_test_cost(k, p);
            hits[k] += usize::from(hit);
            cost[k] += c;
        }
    }
    // Testing pairs one by one until the first hit costs least in expectation when they
    // go by decreasing hit rate per unit of cost (for independent tests).
    let mut order: Vec<u32> = (0..scene.pairs.len() as u32).collect();
    let rate = |k: u32| hits[k as usize] as f64 / cost[k as usize].max(1) as f64;
    order.sort_by(|&x, &y| rate(y).total_cmp(&rate(x)));
    order
}

/// The index of `mask` into [`QueryContext`]'s per-mask pair lists.
#[inline]
fn mask_index(mask: PairMask) -> usize {
    usize::from(mask.arm_arm)
        | usize::from(mask.arm_static) << 1
        | usize::from(mask.self_collision) << 2
}

/// GJK's closest points of two support-mapped shapes (`pos12`: the second's pose in the
/// first's frame `pa`; both points come back in that frame), started along `dir` (world,
/// first toward second) when there is one. GJK gives up with `NoIntersection` once its
/// lower bound passes `max_dist` (`f64::MAX`: never).
#[inline]
fn gjk_closest(
    pa: &Isometry3<f64>,
    pos12: &Isometry3<f64>,
    ma: &dyn parry3d_f64::shape::SupportMap,
    mb: &dyn parry3d_f64::shape::SupportMap,
    dir: Option<Vector3<f64>>,
    max_dist: f64,
    simplex: &mut VoronoiSimplex,
) -> GJKResult {
    details::closest_points_support_map_support_map_with_params(
        pos12,
        ma,
        mb,
        max_dist,
        simplex,
        local_direction(pa, dir),
    )
}

/// A world direction from a pair's first body toward its second, in the first body's frame
/// (where GJK starts its search: toward the closest points of two separated shapes).
#[inline]
fn local_direction(pa: &Isometry3<f64>, dir: Option<Vector3<f64>>) -> Option<Vector3<f64>> {
    dir.map(|n| pa.rotation.inverse_transform_vector(&n))
}

/// The gap between two support-mapped shapes along the unit direction `n` (world, from
/// the first toward the second): a lower bound of their distance, positive only when `n`
/// separates them; `-inf` without a direction.
#[inline]
fn axis_gap(
    n: Option<Vector3<f64>>,
    pa: &Isometry3<f64>,
    ma: &dyn parry3d_f64::shape::SupportMap,
    pb: &Isometry3<f64>,
    mb: &dyn parry3d_f64::shape::SupportMap,
) -> f64 {
    axis_gap_and_point(n, pa, ma, pb, mb).0
}

/// [`axis_gap`], with the first shape's support point along `n` (world): its point
/// farthest toward the second.
#[inline]
fn axis_gap_and_point(
    n: Option<Vector3<f64>>,
    pa: &Isometry3<f64>,
    ma: &dyn parry3d_f64::shape::SupportMap,
    pb: &Isometry3<f64>,
    mb: &dyn parry3d_f64::shape::SupportMap,
) -> (f64, Option<Point3<f64>>) {
    let Some(n) = n else {
        return (f64::NEG_INFINITY, None);
    };
    let (na, nb) = (
        pa.rotation.inverse_transform_vector(&n),
        pb.rotation.inverse_transform_vector(&-n),
    );
    let top = pa * ma.local_support_point(&na);
    let bottom_b = (pb * mb.local_support_point(&nb)).coords.dot(&n);
    (bottom_b - top.coords.dot(&n), Some(top))
}

/// Points for shapes without support maps (triangle meshes), through parry's dispatcher.
fn generic_points(
    pa: &Isometry3<f64>,
    sa: &dyn Shape,
    pb: &Isometry3<f64>,
    sb: &dyn Shape,
) -> (f64, Point3<f64>, Point3<f64>) {
    if let Ok(Some(c)) = query::contact(pa, sa, pb, sb, 0.0) {
        if c.dist <= 0.0 {
            // parry's dispatched queries answer in world space.
            return (
                c.dist,
                pa.inverse_transform_point(&c.point1),
                pb.inverse_transform_point(&c.point2),
            );
        }
    }
    match query::closest_points(pa, sa, pb, sb, f64::MAX) {
        Ok(ClosestPoints::WithinMargin(p1, p2)) => (
            (p1 - p2).norm(),
            pa.inverse_transform_point(&p1),
            pb.inverse_transform_point(&p2),
        ),
        _ => (0.0, Point3::origin(), Point3::origin()),
    }
}

/// The closest pair a clearance search found (points in each shape's own frame).
struct Closest {
    d: f64,
    pair: Pair,
    pa: Point3<f64>,
    pb: Point3<f64>,
    /// `in_collision`'s own test calls the pair touching.
    touching: bool,
}

impl Closest {
    /// The distance a clearance reports: 0 when the pair touches.
    fn distance_m(&self) -> f64 {
        if self.touching {
            0.0
        } else {
            self.d
        }
    }
}

/// Distance from a point in a box's own frame to the box of half extents `half` (0 inside).
#[inline]
fn box_point_distance(local: &Point3<f64>, half: &Vector3<f64>) -> f64 {
    (local.coords.abs() - half).map(|x| x.max(0.0)).norm()
}
