//! Fast geometry for mesh links: an outer capsule per hull, and a hill-climbing support map.
//!
//! A mesh link's exact shape is the convex hull of its vertices (often 100–500 of them).
//! parry's GJK asks a [`ConvexPolyhedron`] for its support point by scanning every vertex,
//! which is most of a mesh scene's query time. Two things make those queries cheap without
//! changing any answer:
//!
//! * [`BoundCapsule`]: a capsule fitted to the hull's vertices along their principal axis,
//!   with a radius and segment chosen so that **every vertex is inside** (checked when it is
//!   built); a capsule is convex, so it contains the whole hull. Two capsules apart (a
//!   segment–segment distance) prove the hulls apart, and their gap is a lower bound of the
//!   hulls' distance: the broad phase and the order in which clearance visits pairs.
//! * [`HullMap`]: the same hull with its vertex adjacency, whose support point climbs from
//!   a precomputed extreme vertex of a nearby direction (a cube map of 1,536 directions)
//!   to the vertex no neighbour beats. On a
//!   convex polytope a vertex that beats all its neighbours along a direction is a global
//!   maximum, so the support value is the scan's own; only a handful of vertices are read.

use nalgebra::{Point3, Vector3};
use parry3d_f64::shape::{ConvexPolyhedron, SupportMap};

/// A capsule (segment `a`–`b`, radius) containing a set of points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundCapsule {
    /// One end of the axis segment (shape frame).
    pub a: Point3<f64>,
    /// The other end.
    pub b: Point3<f64>,
    /// Radius.
    pub radius: f64,
}

impl BoundCapsule {
    /// The capsule along the points' principal axis (largest spread) whose radius is the
    /// largest distance of a point from that axis, with the shortest segment that still
    /// covers every point; `None` for no points.
    pub fn fit(points: &[Point3<f64>]) -> Option<Self> {
        let (_, cov) = moments(points)?;
        let eig = cov.symmetric_eigen();
        let (k, _) =
            eig.eigenvalues
                .iter()
                .enumerate()
                .fold((0, f64::NEG_INFINITY), |best, (i, &v)| {
                    if v > best.1 {
                        (i, v)
                    } else {
                        best
                    }
                });
        let axis = eig.eigenvectors.column(k).normalize();
        let axis = if axis.iter().all(|v| v.is_finite()) {
            axis
        } else {
            Vector3::z()
        };
        Self::fit_along(points, &axis)
    }

    /// The capsule along the unit `axis` through the points' mean, as in [`Self::fit`].
    pub fn fit_along(points: &[Point3<f64>], axis: &Vector3<f64>) -> Option<Self> {
        if points.is_empty() {
            return None;
        }
        let axis = *axis;
        let centre = centroid(points)?;
        let (mut radius, mut axial) = (0.0f64, Vec::with_capacity(points.len()));
        for p in points {
            let d = p - centre;
            let t = d.dot(&axis);
            let r = (d - axis * t).norm();
            radius = radius.max(r);
            axial.push((t, r));
        }
        // Round the radius up so that the coverage test below holds in floating point.
        let radius = radius * (1.0 + 1e-9) + 1e-12;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(t, r) in &axial {
            let s = (radius * radius - r * r).max(0.0).sqrt();
            hi = hi.max(t - s);
            lo = lo.min(t + s);
        }
        let (lo, hi) = (lo.min(hi), lo.max(hi));
        let cap = Self {
            a: centre + axis * lo,
            b: centre + axis * hi,
            radius,
        };
        // Proof by construction, checked: every point inside.
        let covered = points
            .iter()
            .all(|p| cap.point_distance(p) <= radius * 1e-9 + 1e-12);
        if covered {
            Some(cap)
        } else {
            // Not reached for finite input; a sphere around the points is always valid.
            let r = points
                .iter()
                .map(|p| (p - centre).norm())
                .fold(0.0, f64::max);
            Some(Self {
                a: centre,
                b: centre,
                radius: r * (1.0 + 1e-9) + 1e-12,
            })
        }
    }

    /// Up to `max_pieces` capsules whose union contains the hull: the hull is cut into slabs
    /// across its principal axis, and each slab's piece (a convex polytope whose vertices
    /// are the hull's vertices inside the slab and the points where hull edges cross its
    /// planes) gets the capsule of [`BoundCapsule::fit`]. More pieces are kept only while
    /// they shrink the cover (each radius² times its slab's length) by a fifth each.
    pub fn fit_pieces(hull: &HullMap, max_pieces: usize) -> Vec<Self> {
        let Some(one) = Self::fit(hull.points()) else {
            return Vec::new();
        };
        let axis = {
            let d = one.b - one.a;
            if d.norm() > 1e-12 {
                d.normalize()
            } else {
                return vec![one];
            }
        };
        let t: Vec<f64> = hull.points().iter().map(|p| p.coords.dot(&axis)).collect();
        let (t0, t1) = t
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        // The cost of a cover: each capsule's cross-section over the slab it covers (the
        // caps beyond a slab overlap the neighbours, so the plain volume sum would punish
        // any split).
        let mut best = vec![one];
        let mut best_volume = one.radius * one.radius * (t1 - t0);
        for k in 2..=max_pieces.max(1) {
            let cuts: Vec<f64> = (0..=k)
                .map(|i| t0 + (t1 - t0) * i as f64 / k as f64)
                .collect();
            let mut pieces = Vec::with_capacity(k);
            for w in cuts.windows(2) {
                let (lo, hi) = (w[0], w[1]);
                let mut pts: Vec<Point3<f64>> = hull
                    .points()
                    .iter()
                    .zip(&t)
                    .filter(|(_, &ti)| ti >= lo && ti <= hi)
                    .map(|(p, _)| *p)
                    .collect();
                for (u, v) in hull.edges() {
                    let (pu, pv, tu, tv) = (
                        hull.points()[u as usize],
                        hull.points()[v as usize],
                        t[u as usize],
                        t[v as usize],
                    );
                    for c in [lo, hi] {
                        if (tu - c) * (tv - c) < 0.0 {
                            let s = (c - tu) / (tv - tu);
                            pts.push(pu + (pv - pu) * s);
                        }
                    }
                }
                match Self::fit_along(&pts, &axis) {
                    Some(c) => pieces.push(c),
                    None => break,
                }
            }
            if pieces.len() != k {
                break;
            }
            let volume: f64 = pieces
                .iter()
                .map(|c| c.radius * c.radius * (t1 - t0) / k as f64)
                .sum();
            if volume < 0.8 * best_volume {
                best = pieces;
                best_volume = volume;
            } else {
                break;
            }
        }
        best
    }

    /// Signed distance of a point to the capsule surface (negative inside).
    pub fn point_distance(&self, p: &Point3<f64>) -> f64 {
        let ab = self.b - self.a;
        let l2 = ab.norm_squared();
        let t = if l2 > 0.0 {
            ((p - self.a).dot(&ab) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p - (self.a + ab * t)).norm() - self.radius
    }

    /// Volume (m³).
    pub fn volume(&self) -> f64 {
        let r = self.radius;
        std::f64::consts::PI * r * r * ((self.b - self.a).norm() + 4.0 / 3.0 * r)
    }
}

/// The mean of `points` and their scatter matrix (the principal axes are its
/// eigenvectors); `None` for no points.
fn moments(points: &[Point3<f64>]) -> Option<(Vector3<f64>, nalgebra::Matrix3<f64>)> {
    let mean = centroid(points)?.coords;
    let mut cov = nalgebra::Matrix3::zeros();
    for p in points {
        let d = p.coords - mean;
        cov += d * d.transpose();
    }
    Some((mean, cov))
}

/// The mean of `points` (inside their convex hull); `None` for no points.
fn centroid(points: &[Point3<f64>]) -> Option<Point3<f64>> {
    if points.is_empty() {
        return None;
    }
    let sum = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords);
    Some(Point3::from(sum / points.len() as f64))
}

/// An oriented box containing `points`: the smaller (by volume) of the box along their
/// principal axes and the box along the frame's own axes. Returns the box centre's pose
/// and half extents; `None` for no points.
pub fn fit_obb(points: &[Point3<f64>]) -> Option<(nalgebra::Isometry3<f64>, Vector3<f64>)> {
    let (_, cov) = moments(points)?;
    let mut axes = cov.symmetric_eigen().eigenvectors;
    if axes.determinant() < 0.0 {
        let flipped = -axes.column(2);
        axes.set_column(2, &flipped);
    }
    let pca = nalgebra::Rotation3::from_matrix_unchecked(axes);
    let pca = if pca.matrix().iter().all(|v| v.is_finite()) {
        nalgebra::UnitQuaternion::from_rotation_matrix(&pca)
    } else {
        nalgebra::UnitQuaternion::identity()
    };
    let mut best: Option<(f64, nalgebra::Isometry3<f64>, Vector3<f64>)> = None;
    for rot in [pca, nalgebra::UnitQuaternion::identity()] {
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for p in points {
            let l = rot.inverse_transform_vector(&p.coords);
            lo = lo.inf(&l);
            hi = hi.sup(&l);
        }
        // Half extents rounded up so that every point stays inside in floating point, and
        // never zero (a flat mesh still gets a box).
        let half = ((hi - lo) * 0.5).map(|h| h * (1.0 + 1e-9) + 1e-9);
        let centre = rot * ((lo + hi) * 0.5);
        let volume = half.x * half.y * half.z;
        if best.as_ref().is_none_or(|b| volume < b.0) {
            best = Some((
                volume,
                nalgebra::Isometry3::from_parts(centre.into(), rot),
                half,
            ));
        }
    }
    best.map(|(_, pose, half)| (pose, half))
}

/// The distance between two segments `p0–p1` and `q0–q1`.
#[inline]
pub fn segment_distance(
    p0: &Point3<f64>,
    p1: &Point3<f64>,
    q0: &Point3<f64>,
    q1: &Point3<f64>,
) -> f64 {
    let (a, b) = segment_closest(p0, p1, q0, q1);
    (a - b).norm()
}

/// A sphere containing every point: of the candidate centres, the one whose farthest point
/// is nearest, with that distance (rounded up) as the radius. For a hull's vertices it
/// contains the hull, and it is much tighter than the sphere around the hull's bounding box
/// (whose corners lie outside a rounded link).
pub fn bounding_sphere(points: &[Point3<f64>], centres: &[Point3<f64>]) -> (Point3<f64>, f64) {
    let mean = centroid(points).unwrap_or_else(Point3::origin);
    let mut best = (mean, f64::INFINITY);
    for c in centres.iter().chain(std::iter::once(&mean)) {
        let r = points.iter().map(|p| (p - c).norm()).fold(0.0f64, f64::max);
        if r < best.1 {
            best = (*c, r);
        }
    }
    (best.0, best.1 * (1.0 + 1e-9) + 1e-12)
}

/// The closest points of two segments `p0–p1` and `q0–q1` (one on each).
pub fn segment_closest(
    p0: &Point3<f64>,
    p1: &Point3<f64>,
    q0: &Point3<f64>,
    q1: &Point3<f64>,
) -> (Point3<f64>, Point3<f64>) {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let eps = 1e-18;
    let (s, t);
    if a <= eps && e <= eps {
        return (*p0, *q0);
    }
    if a <= eps {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(&r);
        if e <= eps {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s0 = if denom > eps * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t0 = 0.0;
                s0 = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t0 = 1.0;
                s0 = ((b - c) / a).clamp(0.0, 1.0);
            }
            s = s0;
            t = t0;
        }
    }
    (p0 + d1 * s, q0 + d2 * t)
}

/// A convex hull with vertex adjacency, for support points by hill climbing.
#[derive(Debug, Clone)]
pub struct HullMap {
    points: Vec<Point3<f64>>,
    /// CSR adjacency: neighbours of vertex `i` are `adj[start[i]..start[i + 1]]`.
    start: Vec<u32>,
    adj: Vec<u32>,
    /// Extreme vertices along 26 directions (the cube's faces, edges and corners), with
    /// the unit directions: the climb starts from the one best aligned with the query
    /// when the hull has no [`Self::cells`] table.
    seeds: Vec<(Vector3<f64>, u32)>,
    /// A cube map of directions: per face of the unit cube (`±x, ±y, ±z`) a `CELLS ×
    /// CELLS` grid, each cell holding the extreme vertex along its centre's direction.
    /// A query direction finds its cell with a few comparisons and one division, and the
    /// climb from there is a step or two: the table only chooses where the climb starts,
    /// so it never changes an answer. Empty for hulls of more than `u16::MAX` vertices.
    cells: Vec<u16>,
}

/// Cells per cube-face side of [`HullMap`]'s direction table (6 × 16² cells, 3 KiB a hull).
const CELLS: usize = 16;

/// The cube-map cell of a direction: the face of its largest component, then the two
/// other components over that one, each in `[-1, 1]`, on a `CELLS`-wide grid. `None` for
/// a zero or non-finite direction.
#[inline]
fn cell_of(d: &Vector3<f64>) -> Option<usize> {
    let (ax, ay, az) = (d.x.abs(), d.y.abs(), d.z.abs());
    let (face, m, u, v) = if ax >= ay && ax >= az {
        (usize::from(d.x < 0.0), ax, d.y, d.z)
    } else if ay >= az {
        (2 + usize::from(d.y < 0.0), ay, d.x, d.z)
    } else {
        (4 + usize::from(d.z < 0.0), az, d.x, d.y)
    };
    if !(m > 0.0 && m.is_finite()) {
        return None;
    }
    let h = 0.5 * CELLS as f64 / m;
    // `u / m` lies in [-1, 1]; NaN components land on cell 0 (`as` saturates).
    let cu = ((u * h + 0.5 * CELLS as f64) as usize).min(CELLS - 1);
    let cv = ((v * h + 0.5 * CELLS as f64) as usize).min(CELLS - 1);
    Some((face * CELLS + cu) * CELLS + cv)
}

/// The direction through the centre of cube-map cell `c` (the inverse of [`cell_of`]).
fn cell_direction(c: usize) -> Vector3<f64> {
    let (face, rest) = (c / (CELLS * CELLS), c % (CELLS * CELLS));
    let centre = |i: usize| (i as f64 + 0.5) / CELLS as f64 * 2.0 - 1.0;
    let (u, v) = (centre(rest / CELLS), centre(rest % CELLS));
    let s = if face % 2 == 0 { 1.0 } else { -1.0 };
    match face / 2 {
        0 => Vector3::new(s, u, v),
        1 => Vector3::new(u, s, v),
        _ => Vector3::new(u, v, s),
    }
}

impl HullMap {
    /// From parry's polyhedron (its vertices and the polygon edges of its faces).
    pub fn new(hull: &ConvexPolyhedron) -> Self {
        let points = hull.points().to_vec();
        let n = points.len();
        let mut nb: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut link = |u: u32, v: u32| {
            if (u as usize) < n && (v as usize) < n && u != v {
                nb[u as usize].push(v);
                nb[v as usize].push(u);
            }
        };
        let ring = hull.vertices_adj_to_face();
        for f in hull.faces() {
            let (s, m) = (
                f.first_vertex_or_edge as usize,
                f.num_vertices_or_edges as usize,
            );
            for k in 0..m {
                link(ring[s + k], ring[s + (k + 1) % m]);
            }
        }
        // parry merges nearly coplanar triangles into one face: a vertex raised by a few
        // nanometres inside such a face is on no face's ring, and the climb would never
        // reach it (measured on the UR5's forearm: a support 1.5e-8 m short). The edges of
        // the hull's own triangles join every vertex; extra edges never stop a climb at a
        // wrong vertex (beating every neighbour still beats the polygon neighbours).
        let index: std::collections::HashMap<[u64; 3], u32> = points
            .iter()
            .enumerate()
            .map(|(i, p)| ([p.x.to_bits(), p.y.to_bits(), p.z.to_bits()], i as u32))
            .collect();
        let (tri_points, triangles) = parry3d_f64::transformation::convex_hull(&points);
        let id = |i: u32| {
            let p = tri_points[i as usize];
            index
                .get(&[p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
                .copied()
        };
        for t in &triangles {
            let [a, b, c] = t.map(id);
            if let (Some(a), Some(b), Some(c)) = (a, b, c) {
                link(a, b);
                link(b, c);
                link(c, a);
            }
        }
        let mut start = Vec::with_capacity(n + 1);
        let mut adj = Vec::new();
        for list in &mut nb {
            list.sort_unstable();
            list.dedup();
            start.push(adj.len() as u32);
            adj.extend_from_slice(list);
        }
        start.push(adj.len() as u32);
        let mut seeds = Vec::new();
        for x in -1i32..=1 {
            for y in -1i32..=1 {
                for z in -1i32..=1 {
                    if x == 0 && y == 0 && z == 0 {
                        continue;
                    }
                    let d = Vector3::new(f64::from(x), f64::from(y), f64::from(z)).normalize();
                    seeds.push((d, scan(&points, &d)));
                }
            }
        }
        let cells = if n <= usize::from(u16::MAX) {
            (0..6 * CELLS * CELLS)
                .map(|c| scan(&points, &cell_direction(c)) as u16)
                .collect()
        } else {
            Vec::new()
        };
        Self {
            points,
            start,
            adj,
            seeds,
            cells,
        }
    }

    /// The hull's vertices.
    pub fn points(&self) -> &[Point3<f64>] {
        &self.points
    }

    /// The hull's edges, each once (`u < v`).
    pub fn edges(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        (0..self.points.len() as u32).flat_map(move |u| {
            let (s, e) = (
                self.start[u as usize] as usize,
                self.start[u as usize + 1] as usize,
            );
            self.adj[s..e]
                .iter()
                .filter(move |&&v| v > u)
                .map(move |&v| (u, v))
        })
    }

    /// Index of a vertex maximising `dir · v`.
    #[inline]
    pub fn support_index(&self, dir: &Vector3<f64>) -> u32 {
        if !self.cells.is_empty() {
            if let Some(c) = cell_of(dir) {
                return self.climb(u32::from(self.cells[c]), dir);
            }
        }
        self.support_index_from_seeds(dir)
    }

    /// [`Self::support_index`] climbing from the best-aligned of the 26 seeds (the path of
    /// hulls without a cell table).
    #[inline]
    fn support_index_from_seeds(&self, dir: &Vector3<f64>) -> u32 {
        let mut best = self.seeds[0].1;
        let mut best_align = f64::NEG_INFINITY;
        for (d, i) in &self.seeds {
            let a = d.dot(dir);
            if a > best_align {
                best_align = a;
                best = *i;
            }
        }
        self.climb(best, dir)
    }

    /// From vertex `from`, the neighbour-beating vertex along `dir` (a global maximum).
    #[inline]
    pub fn climb(&self, from: u32, dir: &Vector3<f64>) -> u32 {
        let mut best = from;
        let mut value = self.points[best as usize].coords.dot(dir);
        loop {
            let (s, e) = (
                self.start[best as usize] as usize,
                self.start[best as usize + 1] as usize,
            );
            let mut moved = false;
            for &j in &self.adj[s..e] {
                let v = self.points[j as usize].coords.dot(dir);
                if v > value {
                    value = v;
                    best = j;
                    moved = true;
                }
            }
            if !moved {
                return best;
            }
        }
    }
}

/// Linear scan (the reference the climb must equal).
fn scan(points: &[Point3<f64>], dir: &Vector3<f64>) -> u32 {
    let mut best = 0u32;
    let mut value = f64::NEG_INFINITY;
    for (i, p) in points.iter().enumerate() {
        let v = p.coords.dot(dir);
        if v > value {
            value = v;
            best = i as u32;
        }
    }
    best
}

impl SupportMap for HullMap {
    #[inline]
    fn local_support_point(&self, dir: &Vector3<f64>) -> Point3<f64> {
        self.points[self.support_index(dir) as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distance_analytic() {
        let o = Point3::origin();
        let x = Point3::new(1.0, 0.0, 0.0);
        // Parallel segments one apart.
        let d = segment_distance(
            &o,
            &x,
            &Point3::new(0.0, 1.0, 0.0),
            &Point3::new(1.0, 1.0, 0.0),
        );
        assert!((d - 1.0).abs() < 1e-15);
        // Crossing at right angles, 0.5 apart in z.
        let d = segment_distance(
            &Point3::new(-1.0, 0.0, 0.0),
            &x,
            &Point3::new(0.0, -1.0, 0.5),
            &Point3::new(0.0, 1.0, 0.5),
        );
        assert!((d - 0.5).abs() < 1e-15);
        // End to end along a line.
        let d = segment_distance(
            &o,
            &x,
            &Point3::new(3.0, 0.0, 0.0),
            &Point3::new(4.0, 0.0, 0.0),
        );
        assert!((d - 2.0).abs() < 1e-15);
    }

    #[test]
    fn every_cell_centre_falls_in_its_own_cell() {
        for c in 0..6 * CELLS * CELLS {
            let d = cell_direction(c);
            assert_eq!(cell_of(&d), Some(c), "cell {c}");
            // Scaling a direction keeps its cell.
            assert_eq!(cell_of(&(d * 1e-3)), Some(c));
        }
        assert_eq!(cell_of(&Vector3::zeros()), None);
        assert_eq!(cell_of(&Vector3::new(f64::NAN, 0.0, 0.0)), None);
    }

    #[test]
    fn both_starts_of_the_climb_reach_the_scan_maximum() {
        // A sphere-like hull: a fine ring of latitudes (many vertices of near-equal value).
        let mut pts = Vec::new();
        for i in 0..12 {
            let lat = -1.4 + 2.8 * f64::from(i) / 11.0;
            for j in 0..24 {
                let lon = std::f64::consts::TAU * f64::from(j) / 24.0;
                pts.push(Point3::new(
                    lat.cos() * lon.cos(),
                    0.5 * lat.cos() * lon.sin(),
                    0.3 * lat.sin(),
                ));
            }
        }
        let hull = ConvexPolyhedron::from_convex_hull(&pts).expect("hull");
        let map = HullMap::new(&hull);
        assert!(!map.cells.is_empty());
        let mut k = 0u32;
        for _ in 0..2000 {
            // A deterministic spread of directions (an LCG), including tiny components.
            let mut next = || {
                k = k.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                f64::from(k) / f64::from(u32::MAX) * 2.0 - 1.0
            };
            let d = Vector3::new(next(), next() * 1e-3, next());
            let best = map.points()[scan(map.points(), &d) as usize].coords.dot(&d);
            for i in [map.support_index(&d), map.support_index_from_seeds(&d)] {
                let v = map.points()[i as usize].coords.dot(&d);
                assert!((best - v).abs() <= 1e-12, "{d:?}: scan {best} climb {v}");
            }
        }
    }
}
