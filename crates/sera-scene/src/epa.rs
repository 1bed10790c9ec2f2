//! Penetration depth of two overlapping convex shapes: the expanding polytope algorithm
//! (EPA) over their Minkowski difference, started from GJK's final simplex.
//!
//! parry's EPA serves any shape; on the convex hulls of mesh links it was about half of a
//! clearance query among colliding configurations (measured on the UR5 pair): it allocates
//! its polytope per call, tests where the origin projects on every new face and expands
//! until the face and support distances agree to 2e-14 m. This one keeps its buffers in the
//! query context, ranks faces by plane distance alone (for a convex polytope holding the
//! origin the nearest face plane *is* the nearest boundary point, so no projection test is
//! needed) and stops at [`TOLERANCE_M`], far below what any caller resolves. Anything
//! unusual (a flat start simplex, a face that degenerates, a broken horizon, no convergence
//! within [`MAX_ITERATIONS`]) returns `None` and the caller falls back on parry.

use nalgebra::{Point3, Unit, Vector3};
use parry3d_f64::query::gjk::{CSOPoint, VoronoiSimplex};
use parry3d_f64::shape::SupportMap;

/// Stop when the support distance along the nearest face's normal exceeds the face's own
/// distance by no more than this (the depth is then known to within it), metres.
pub const TOLERANCE_M: f64 = 1e-10;

/// A new vertex this close to a face's plane (or beyond it) removes the face: keeping it
/// would leave a flat sliver between it and the new vertex (boxes' Minkowski differences
/// have many coplanar points), metres.
const COPLANAR_M: f64 = 1e-12;

/// Expansion steps before giving up (parry's EPA allows 100).
pub const MAX_ITERATIONS: usize = 128;

/// A triangle of the polytope, counter-clockwise seen from outside. `adj[i]` is the face
/// across the edge `v[i] → v[(i + 1) % 3]`; `n` the outward unit normal. Its plane's
/// distance from the origin is kept apart, in [`Epa::dist`].
#[derive(Debug, Clone, Copy)]
struct Face {
    v: [u32; 3],
    adj: [u32; 3],
    n: Vector3<f64>,
}

/// The penetration of two shapes: depth, the deepest points and the direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Penetration {
    /// How far the second shape must move along `normal` to only touch the first, ≥ 0.
    pub depth: f64,
    /// The first shape's point, in its own frame.
    pub point_a: Point3<f64>,
    /// The second shape's point, in the first shape's frame.
    pub point_b: Point3<f64>,
    /// Unit direction from the first shape toward the second, in the first shape's frame
    /// (`point_a - point_b = depth · normal`).
    pub normal: Vector3<f64>,
}

/// What [`Epa::penetration_beyond`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Depth {
    /// The penetration (deeper than asked).
    Found(Penetration),
    /// The depth is at most the one asked for.
    NoDeeper,
}

/// The polytope's buffers, kept between calls so a query does not allocate.
#[derive(Debug, Clone, Default)]
pub struct Epa {
    /// The polytope's vertices: Minkowski-difference points with the two shape points
    /// they came from (both in the first shape's frame).
    vertices: Vec<CSOPoint>,
    faces: Vec<Face>,
    /// Per face, its plane's distance from the origin; `inf` once removed. The nearest face
    /// is found by scanning this (a few dozen faces: cheaper than a heap with stale
    /// entries).
    dist: Vec<f64>,
    /// Horizon edges found by the last expansion: (face kept, its edge index).
    horizon: Vec<(u32, u8)>,
    /// Faces still to visit while carving: (face, edge it was entered by).
    stack: Vec<(u32, u8)>,
}

impl Epa {
    /// An empty polytope.
    pub fn new() -> Self {
        Self::default()
    }

    /// The penetration of `ma` and `mb` (`pos12`: `mb`'s pose in `ma`'s frame), starting
    /// from the simplex with which GJK found them intersecting. `None` when the simplex is
    /// not a tetrahedron around the origin or the expansion runs into numerical trouble.
    pub fn penetration(
        &mut self,
        pos12: &nalgebra::Isometry3<f64>,
        ma: &dyn SupportMap,
        mb: &dyn SupportMap,
        simplex: &VoronoiSimplex,
    ) -> Option<Penetration> {
        match self.penetration_beyond(pos12, ma, mb, simplex, f64::NEG_INFINITY)? {
            Depth::Found(p) => Some(p),
            Depth::NoDeeper => None,
        }
    }

    /// [`Epa::penetration`] when only a depth greater than `deeper_than` matters: the
    /// expansion stops with [`Depth::NoDeeper`] as soon as a support distance proves the
    /// depth is at most that (a search for the deepest of several pairs skips the rest of
    /// a pair that cannot be it). `None` as for [`Epa::penetration`]: ask another algorithm.
    pub fn penetration_beyond(
        &mut self,
        pos12: &nalgebra::Isometry3<f64>,
        ma: &dyn SupportMap,
        mb: &dyn SupportMap,
        simplex: &VoronoiSimplex,
        deeper_than: f64,
    ) -> Option<Depth> {
        if simplex.dimension() != 3 {
            return None;
        }
        self.vertices.clear();
        self.faces.clear();
        self.dist.clear();
        self.vertices.extend((0..4).map(|i| *simplex.point(i)));
        // Orient so that face (0, 1, 2) looks away from vertex 3.
        let v = &self.vertices;
        if (v[1].point - v[0].point)
            .cross(&(v[2].point - v[0].point))
            .dot(&(v[3].point - v[0].point))
            > 0.0
        {
            self.vertices.swap(1, 2);
        }
        // The tetrahedron's faces and, across each edge, its neighbour.
        const TETRA: [([u32; 3], [u32; 3]); 4] = [
            ([0, 1, 2], [1, 3, 2]),
            ([0, 3, 1], [2, 3, 0]),
            ([0, 2, 3], [0, 3, 1]),
            ([1, 3, 2], [1, 2, 0]),
        ];
        for (v, adj) in TETRA {
            if !self.add_face(v, adj, 0.0) {
                return None;
            }
        }
        let mut upper = f64::INFINITY;
        for _ in 0..MAX_ITERATIONS {
            let (top, d) = self.nearest()?;
            let face = self.faces[top];
            let w = CSOPoint::from_shapes(pos12, ma, mb, &Unit::new_unchecked(face.n));
            let h = w.point.coords.dot(&face.n);
            upper = upper.min(h);
            if upper <= deeper_than {
                return Some(Depth::NoDeeper);
            }
            if upper - d <= TOLERANCE_M {
                return Some(Depth::Found(self.result(&face, d)));
            }
            let wi = self.vertices.len() as u32;
            self.vertices.push(w);
            self.carve(top as u32, &w.point.coords)?;
            self.stitch(wi, d)?;
        }
        None
    }

    /// The face nearest the origin that is still there, with its distance.
    #[inline]
    fn nearest(&self) -> Option<(usize, f64)> {
        let mut best = (usize::MAX, f64::INFINITY);
        for (i, &d) in self.dist.iter().enumerate() {
            if d < best.1 {
                best = (i, d);
            }
        }
        (best.0 != usize::MAX).then_some(best)
    }

    /// Appends the face on vertices `v` with neighbours `adj`; `false` (nothing appended)
    /// when it is a sliver, whose normal is mostly rounding, or nearer the origin than
    /// `at_least` (the polytope would no longer be convex: numerical trouble).
    #[inline]
    fn add_face(&mut self, v: [u32; 3], adj: [u32; 3], at_least: f64) -> bool {
        let (p0, p1, p2) = (
            self.vertices[v[0] as usize].point.coords,
            self.vertices[v[1] as usize].point.coords,
            self.vertices[v[2] as usize].point.coords,
        );
        let (e1, e2) = (p1 - p0, p2 - p0);
        let n = e1.cross(&e2);
        let len = n.norm();
        let scale = e1.norm_squared() + e2.norm_squared();
        if len.is_nan() || len <= 1e-12 * scale || !len.is_finite() {
            return false;
        }
        let n = n / len;
        let d = n.dot(&p0);
        if d < at_least - TOLERANCE_M {
            return false;
        }
        self.faces.push(Face { v, adj, n });
        self.dist.push(d);
        true
    }

    /// Removes every face `w` sees, starting from `first` (which it sees), and records the
    /// horizon: the kept faces across the removed region's boundary, in order around it.
    fn carve(&mut self, first: u32, w: &Vector3<f64>) -> Option<()> {
        self.horizon.clear();
        self.stack.clear();
        self.dist[first as usize] = f64::INFINITY;
        // Visit the three edges of the first face in reverse so that the stack pops them in
        // order 0, 1, 2.
        for e in (0..3u8).rev() {
            self.stack.push((first, e));
        }
        while let Some((f, e)) = self.stack.pop() {
            let g = self.faces[f as usize].adj[e as usize];
            if self.dist[g as usize] == f64::INFINITY {
                continue;
            }
            let gf = self.faces[g as usize];
            // The shared edge, as `g` indexes it: `g`'s edge from `f`'s edge end to start.
            let start = self.faces[f as usize].v[e as usize];
            let ge = (0..3u8).find(|&k| gf.v[((k + 1) % 3) as usize] == start)?;
            let seen =
                gf.n.dot(&(w - self.vertices[gf.v[0] as usize].point.coords)) > -COPLANAR_M;
            if seen {
                self.dist[g as usize] = f64::INFINITY;
                // Continue around `g`: its two other edges, in order.
                self.stack.push((g, (ge + 2) % 3));
                self.stack.push((g, (ge + 1) % 3));
            } else {
                self.horizon.push((g, ge));
            }
        }
        (self.horizon.len() >= 3).then_some(())
    }

    /// New faces from every horizon edge to vertex `wi`, linked to their neighbours (none
    /// may come nearer the origin than `popped_d`, the face they replace).
    fn stitch(&mut self, wi: u32, popped_d: f64) -> Option<()> {
        let first = self.faces.len() as u32;
        let n = self.horizon.len() as u32;
        for i in 0..self.horizon.len() {
            let (g, ge) = self.horizon[i];
            let gf = self.faces[g as usize];
            let (s, t) = (gf.v[ge as usize], gf.v[((ge + 1) % 3) as usize]);
            // Opposite orientation to `g`'s edge, which it shares; the other two neighbours
            // are linked below.
            if !self.add_face([t, s, wi], [g, u32::MAX, u32::MAX], popped_d) {
                return None;
            }
            self.faces[g as usize].adj[ge as usize] = first + i as u32;
        }
        // Link the new faces around the horizon, which must close into one loop: a face
        // `[t, s, w]` shares its edge `s → w` with the face whose `t` is this `s`.
        for i in first..first + n {
            let s = self.faces[i as usize].v[1];
            let j = (first..first + n).find(|&j| self.faces[j as usize].v[0] == s)?;
            if self.faces[j as usize].adj[2] != u32::MAX {
                return None;
            }
            self.faces[i as usize].adj[1] = j;
            self.faces[j as usize].adj[2] = i;
        }
        Some(())
    }

    /// The penetration given by `face`: the origin's projection on its plane, in
    /// barycentric coordinates, carried to the two shapes' points.
    fn result(&self, face: &Face, d: f64) -> Penetration {
        let [a, b, c] = face.v.map(|i| self.vertices[i as usize]);
        let p = face.n * d;
        let area = |u: &Vector3<f64>, v: &Vector3<f64>, w: &Vector3<f64>| {
            (v - u).cross(&(w - u)).dot(&face.n)
        };
        let (pa, pb, pc) = (a.point.coords, b.point.coords, c.point.coords);
        let total = area(&pa, &pb, &pc);
        let (la, lb) = (area(&p, &pb, &pc) / total, area(&pa, &p, &pc) / total);
        let lc = 1.0 - la - lb;
        let mix = |x: Point3<f64>, y: Point3<f64>, z: Point3<f64>| {
            Point3::from(x.coords * la + y.coords * lb + z.coords * lc)
        };
        Penetration {
            depth: d,
            point_a: mix(a.orig1, b.orig1, c.orig1),
            point_b: mix(a.orig2, b.orig2, c.orig2),
            normal: face.n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, UnitQuaternion};
    use parry3d_f64::query::gjk::{self, CSOPoint, GJKResult};
    use parry3d_f64::shape::Cuboid;

    /// GJK's simplex for two overlapping shapes, then our EPA from it.
    fn run(pos12: &Isometry3<f64>, a: &Cuboid, b: &Cuboid) -> Option<Penetration> {
        let mut simplex = VoronoiSimplex::new();
        simplex.reset(CSOPoint::from_shapes(pos12, a, b, &Vector3::x_axis()));
        let r = gjk::closest_points(pos12, a, b, f64::MAX, true, &mut simplex);
        assert!(matches!(r, GJKResult::Intersection));
        Epa::new().penetration(pos12, a, b, &simplex)
    }

    #[test]
    fn two_overlapping_cubes_part_along_their_shallowest_axis() {
        let cube = Cuboid::new(Vector3::new(1.0, 1.0, 1.0));
        let pos12 = Isometry3::translation(0.8, 0.1, -0.05);
        let p = run(&pos12, &cube, &cube).expect("converges");
        // Overlaps 1.2, 1.9 and 1.95 along x, y, z.
        assert!((p.depth - 1.2).abs() < 1e-12, "{p:?}");
        assert!((p.normal - Vector3::x()).norm() < 1e-12);
        assert!((p.point_a - p.point_b - p.normal * p.depth).norm() < 1e-12);
        // `a`'s point on its +x face, `b`'s on its own -x face (x = 0.8 - 1).
        assert!((p.point_a.x - 1.0).abs() < 1e-12 && (p.point_b.x + 0.2).abs() < 1e-12);
    }

    #[test]
    fn a_depth_limit_stops_only_shallower_pairs() {
        let cube = Cuboid::new(Vector3::new(1.0, 1.0, 1.0));
        let pos12 = Isometry3::translation(0.8, 0.1, -0.05);
        let mut simplex = VoronoiSimplex::new();
        simplex.reset(CSOPoint::from_shapes(
            &pos12,
            &cube,
            &cube,
            &Vector3::x_axis(),
        ));
        gjk::closest_points(&pos12, &cube, &cube, f64::MAX, true, &mut simplex);
        let mut epa = Epa::new();
        // The depth is 1.2: a limit above it stops, one below it finds it.
        let got = epa.penetration_beyond(&pos12, &cube, &cube, &simplex, 1.3);
        assert_eq!(got, Some(Depth::NoDeeper));
        match epa.penetration_beyond(&pos12, &cube, &cube, &simplex, 1.1) {
            Some(Depth::Found(p)) => assert!((p.depth - 1.2).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn rotated_boxes_agree_with_parry() {
        let a = Cuboid::new(Vector3::new(0.3, 0.1, 0.2));
        let b = Cuboid::new(Vector3::new(0.05, 0.4, 0.15));
        let (mut checked, mut declined) = (0, 0);
        for k in 0..200 {
            let t = f64::from(k);
            let pos12 = Isometry3::from_parts(
                Vector3::new(
                    0.2 * (0.7 * t).sin(),
                    0.1 * (1.3 * t).cos(),
                    0.15 * (0.4 * t).sin(),
                )
                .into(),
                UnitQuaternion::from_euler_angles(0.3 * t, 0.7 * t, 1.1 * t),
            );
            let reference =
                parry3d_f64::query::details::contact_support_map_support_map(&pos12, &a, &b, 0.0)
                    .expect("overlapping");
            if reference.dist >= -1e-9 {
                continue;
            }
            // `None` sends the caller to parry (here: GJK ending on a flat simplex when a
            // box face holds the origin, at k = 0).
            let Some(p) = run(&pos12, &a, &b) else {
                declined += 1;
                continue;
            };
            assert!(
                (p.depth + reference.dist).abs() < 1e-9,
                "{k}: {p:?} vs {reference:?}"
            );
            checked += 1;
        }
        assert!(
            checked > 100 && declined <= 2,
            "{checked} agreed, {declined} declined"
        );
    }
}
