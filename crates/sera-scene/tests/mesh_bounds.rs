//! The fast geometry of mesh links (`sera_scene::bound`) against plain parry queries.
//!
//! * Every hull point lies inside its bounding capsule (and inside one of the pieces), and
//!   every vertex inside its bounding sphere.
//! * The hill-climbing support point reaches the maximum of a linear scan.
//! * On the shipped UR5 and Panda scenes: `in_collision` equals parry's own intersection
//!   test over the scene's pairs (never a false "free"), `clearance` equals the minimum of
//!   parry's distance over every pair, and a swept segment called free has no colliding
//!   state among 64 evenly spaced ones.

use std::path::PathBuf;

use nalgebra::{Point3, Vector3};
use parry3d_f64::query;
use parry3d_f64::shape::ConvexPolyhedron;
use proptest::prelude::*;
use rand::SeedableRng;
use sera_scene::bound::{BoundCapsule, HullMap};
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};

fn cloud() -> impl Strategy<Value = Vec<Point3<f64>>> {
    (
        proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64), 5..80),
        (0.01..0.5f64, 0.01..0.5f64, 0.01..0.5f64),
    )
        .prop_map(|(pts, (sx, sy, sz))| {
            pts.into_iter()
                .map(|(x, y, z)| Point3::new(x * sx + 0.3 * y, y * sy, z * sz - 0.2 * x))
                .collect()
        })
}

/// The cloud a CI run drew where the bounding sphere and the box's sphere are the same
/// radius (a vertex on a corner of the box): the check must hold there too.
#[test]
fn a_vertex_on_the_box_corner_keeps_the_sphere_within_the_boxs() {
    let pts = [
        [0.0, 0.0, -0.058147171792971915],
        [0.0, 0.0, -0.05264445799443309],
        [
            0.15244290402863386,
            0.15558071351467787,
            -0.026612334728048158,
        ],
        [0.0351052091024259, 0.0, -0.18097274945142905],
        [
            -0.16535070794106482,
            -0.1924179473258559,
            -0.13970981901222695,
        ],
    ]
    .map(|[x, y, z]| Point3::new(x, y, z));
    let hull = ConvexPolyhedron::from_convex_hull(&pts).unwrap();
    let v = hull.points();
    let aabb = parry3d_f64::bounding_volume::details::local_point_cloud_aabb_ref(v);
    let (c, r) = sera_scene::bound::bounding_sphere(v, &[aabb.center()]);
    assert!(v.iter().all(|p| (p - c).norm() <= r));
    assert!(r <= aabb.half_extents().norm() * (1.0 + 1e-9) * (1.0 + 1e-12) + 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn capsules_contain_the_hull(pts in cloud(), w in proptest::collection::vec(0.0..1.0f64, 80)) {
        let Some(hull) = ConvexPolyhedron::from_convex_hull(&pts) else { return Ok(()); };
        let map = HullMap::new(&hull);
        let one = BoundCapsule::fit(hull.points()).unwrap();
        for p in hull.points() {
            prop_assert!(one.point_distance(p) <= 1e-9, "vertex {p:?} outside by {}", one.point_distance(p));
        }
        let pieces = BoundCapsule::fit_pieces(&map, 3);
        prop_assert!(!pieces.is_empty() && pieces.len() <= 3);
        // Points of the hull (convex combinations of its vertices) are inside some piece.
        let v = hull.points();
        for k in 0..40 {
            let (i, j, l) = (k % v.len(), (k * 7 + 3) % v.len(), (k * 13 + 5) % v.len());
            let (a, b) = (w[k], w[k + 40]);
            let p = v[i] + (v[j] - v[i]) * a + (v[l] - v[i]) * ((1.0 - a) * b);
            let inside = pieces.iter().map(|c| c.point_distance(&p)).fold(f64::INFINITY, f64::min);
            prop_assert!(inside <= 1e-9, "hull point {p:?} outside every piece by {inside}");
        }
    }

    #[test]
    fn the_bounding_sphere_contains_every_vertex(pts in cloud()) {
        let Some(hull) = ConvexPolyhedron::from_convex_hull(&pts) else { return Ok(()); };
        let v = hull.points();
        let aabb = parry3d_f64::bounding_volume::details::local_point_cloud_aabb_ref(v);
        let (c, r) = sera_scene::bound::bounding_sphere(v, &[aabb.center()]);
        for p in v {
            prop_assert!((p - c).norm() <= r, "vertex {p:?} outside ({} > {r})", (p - c).norm());
        }
        // Never looser than the sphere around the box (up to rounding: with a vertex on a
        // corner of the box the two radii are one number computed two ways, which can differ
        // in the last bit — a CI run drew such a cloud — and both are then rounded up alike).
        prop_assert!(r <= aabb.half_extents().norm() * (1.0 + 1e-9) * (1.0 + 1e-12) + 1e-12);
    }

    #[test]
    fn climbing_support_equals_the_scan(pts in cloud(), dirs in proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64), 20)) {
        let Some(hull) = ConvexPolyhedron::from_convex_hull(&pts) else { return Ok(()); };
        let map = HullMap::new(&hull);
        for (x, y, z) in dirs {
            let d = Vector3::new(x, y, z);
            let scan = hull.points().iter().map(|p| p.coords.dot(&d)).fold(f64::NEG_INFINITY, f64::max);
            let climbed = map.points()[map.support_index(&d) as usize].coords.dot(&d);
            prop_assert!((scan - climbed).abs() <= 1e-12 * (1.0 + scan.abs()), "scan {scan} climb {climbed}");
        }
    }
}

fn shipped(name: &str) -> Scene {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/scenes")
        .join(name);
    Scene::load(path.to_str().unwrap()).unwrap()
}

/// parry's own answers over the scene's checked pairs (`far_pairs` too for distances).
fn reference(ctx: &QueryContext<'_>, scene: &Scene) -> (bool, f64) {
    let mut hit = false;
    let mut best = f64::INFINITY;
    let pairs = scene
        .pairs
        .iter()
        .copied()
        .chain(scene.far_pairs.iter().map(|f| f.0));
    for (n, p) in pairs.enumerate() {
        let (a, b) = (&scene.bodies[p.a], &scene.bodies[p.b]);
        let (pa, pb) = (ctx.body_pose(p.a), ctx.body_pose(p.b));
        let d = query::distance(pa, &*a.shape, pb, &*b.shape).unwrap();
        if n < scene.pairs.len() && query::intersection_test(pa, &*a.shape, pb, &*b.shape).unwrap()
        {
            hit = true;
        }
        best = best.min(d);
    }
    (hit, if hit { 0.0 } else { best })
}

/// A convex body in world frame: vertices, face normals and edge directions (the candidate
/// axes of the separating-axis theorem).
struct Polytope {
    points: Vec<Vector3<f64>>,
    normals: Vec<Vector3<f64>>,
    edges: Vec<Vector3<f64>>,
}

fn polytope(shape: &dyn parry3d_f64::shape::Shape, pose: &nalgebra::Isometry3<f64>) -> Polytope {
    if let Some(h) = shape.as_convex_polyhedron() {
        // Every triangle of the hull, not the polyhedron's merged faces: a merged face
        // keeps one normal and drops the edges inside it, which are Minkowski facets too.
        let (points, triangles) = parry3d_f64::transformation::convex_hull(h.points());
        let points: Vec<Vector3<f64>> = points.iter().map(|p| (pose * p).coords).collect();
        let mut normals = Vec::new();
        let mut edges = Vec::new();
        for t in &triangles {
            let [a, b, c] = t.map(|i| points[i as usize]);
            normals.push((b - a).cross(&(c - a)));
            // Each edge once (its two triangles list it in opposite directions).
            for k in 0..3 {
                let (u, v) = (t[k], t[(k + 1) % 3]);
                if u < v {
                    edges.push(points[v as usize] - points[u as usize]);
                }
            }
        }
        Polytope {
            points,
            normals,
            edges,
        }
    } else if let Some(c) = shape.as_cuboid() {
        let e = c.half_extents;
        let axes: Vec<Vector3<f64>> = (0..3).map(|i| pose * Vector3::ith(i, 1.0)).collect();
        let points = (0..8)
            .map(|k| {
                let s = |b: usize| if k >> b & 1 == 1 { 1.0 } else { -1.0 };
                (pose * Point3::new(s(0) * e.x, s(1) * e.y, s(2) * e.z)).coords
            })
            .collect();
        Polytope {
            points,
            normals: axes.clone(),
            edges: axes,
        }
    } else {
        panic!("not a polytope")
    }
}

/// The exact penetration depth of two overlapping convex polytopes: the smallest overlap
/// of their projections over every candidate axis (face normals of either, cross products
/// of an edge of each), the facet normals of their Minkowski difference.
fn sat_depth(a: &Polytope, b: &Polytope) -> f64 {
    sat_depth_over(a, b, true)
}

/// The smallest overlap over the face normals alone (and the edge pairs when `edges`): an
/// upper bound of the depth, the depth itself with the edges.
fn sat_depth_over(a: &Polytope, b: &Polytope, edges: bool) -> f64 {
    let overlap = |u: &Vector3<f64>| {
        let top = a.points.iter().map(|p| p.dot(u)).fold(f64::MIN, f64::max);
        let bottom = b.points.iter().map(|p| p.dot(u)).fold(f64::MAX, f64::min);
        top - bottom
    };
    let mut depth = f64::INFINITY;
    let mut consider = |u: Vector3<f64>| {
        if let Some(u) = u.try_normalize(1e-9) {
            depth = depth.min(overlap(&u)).min(overlap(&-u));
        }
    };
    for n in a.normals.iter().chain(&b.normals) {
        consider(*n);
    }
    if edges {
        for ea in &a.edges {
            for eb in &b.edges {
                consider(ea.cross(eb));
            }
        }
    }
    depth
}

/// On colliding configurations, clearance's deepest pair against the exact depth of every
/// overlapping pair (brute-force separating axes).
fn penetration_is_exact(name: &str, wanted: usize) {
    let scene = shipped(name);
    let mut ctx = QueryContext::new(&scene);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(29);
    let mut seen = 0;
    while seen < wanted {
        let q1 = scene.arms[0].robot.random_configuration(&mut rng);
        let q2 = scene.arms[1].robot.random_configuration(&mut rng);
        let c = ctx.clearance(&q1, &q2);
        if !c.in_collision {
            continue;
        }
        seen += 1;
        let got = c.closest.unwrap();
        let reported = -got.signed_distance_m;
        for p in &scene.pairs {
            let (a, b) = (&scene.bodies[p.a], &scene.bodies[p.b]);
            let (pa, pb) = (ctx.body_pose(p.a), ctx.body_pose(p.b));
            if !query::intersection_test(pa, &*a.shape, pb, &*b.shape).unwrap() {
                continue;
            }
            let (x, y) = (polytope(&*a.shape, pa), polytope(&*b.shape, pb));
            let is_reported =
                scene.owner_ref(a.owner) == got.a && scene.owner_ref(b.owner) == got.b;
            if is_reported {
                let exact = sat_depth(&x, &y);
                assert!(
                    (exact - reported).abs() <= 1e-9,
                    "{name}: penetration {reported} vs exact {exact} at {q1:?} {q2:?}"
                );
            } else if sat_depth_over(&x, &y, false) > reported + 1e-9 {
                // Not settled by the face normals' bound: no other pair may be deeper.
                let exact = sat_depth(&x, &y);
                assert!(
                    exact <= reported + 1e-9,
                    "{name}: {:?}-{:?} is {exact} deep, deeper than the reported {reported} at {q1:?} {q2:?}",
                    a.owner,
                    b.owner
                );
            }
        }
        // The points are the penetration's: `a`'s lies `depth` beyond `b`'s.
        let (pa, pb) = (Vector3::from(got.a_in_world), Vector3::from(got.b_in_world));
        assert!(((pa - pb).norm() + got.signed_distance_m).abs() <= 1e-9);
    }
}

/// Every hull of the shipped scenes: the support point (cell table, then the climb) reaches
/// the scan's maximum exactly, along 2,000 random directions and along every triangle
/// normal of the hull (where nearly coplanar vertices compete for the maximum).
#[test]
fn shipped_hull_supports_equal_the_scan() {
    use parry3d_f64::shape::SupportMap;
    use rand::Rng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
    for name in ["dual_ur5.toml", "dual_panda.toml"] {
        let scene = shipped(name);
        for (i, h) in scene
            .bodies
            .iter()
            .filter_map(|b| b.hull.as_ref())
            .enumerate()
        {
            let (pts, triangles) = parry3d_f64::transformation::convex_hull(h.points());
            let normals = triangles.iter().map(|t| {
                let [a, b, c] = t.map(|k| pts[k as usize]);
                (b - a).cross(&(c - a))
            });
            let random: Vec<Vector3<f64>> = (0..2000)
                .map(|_| {
                    Vector3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    )
                })
                .collect();
            for d in normals.chain(random) {
                let got = h.local_support_point(&d).coords.dot(&d);
                let scan = h
                    .points()
                    .iter()
                    .map(|p| p.coords.dot(&d))
                    .fold(f64::MIN, f64::max);
                assert_eq!(got, scan, "{name}: hull {i} along {d:?}");
            }
        }
    }
}

#[test]
fn ur5_pair_penetration_depths_are_exact() {
    penetration_is_exact("dual_ur5.toml", 12);
}

#[test]
fn panda_pair_penetration_depths_are_exact() {
    penetration_is_exact("dual_panda.toml", 12);
}

fn agree_with_parry(name: &str, configs: usize) {
    let scene = shipped(name);
    let mut ctx = QueryContext::new(&scene);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let (mut hits, mut free) = (0, 0);
    for _ in 0..configs {
        let q1 = scene.arms[0].robot.random_configuration(&mut rng);
        let q2 = scene.arms[1].robot.random_configuration(&mut rng);
        let fast = ctx.in_collision(&q1, &q2);
        let c = ctx.clearance(&q1, &q2);
        ctx.set_configuration(&[&q1, &q2]);
        let (hit, d) = reference(&ctx, &scene);
        assert_eq!(
            fast, hit,
            "{name}: in_collision {fast}, parry {hit} (distance {d}) at {q1:?} {q2:?}"
        );
        assert_eq!(c.in_collision, hit, "{name}: clearance flag");
        assert!(
            (c.distance_m - d).abs() <= 1e-9,
            "{name}: clearance {} vs parry {d} at {q1:?} {q2:?}",
            c.distance_m
        );
        if hit {
            hits += 1;
        } else {
            free += 1;
        }
    }
    // Both answers were exercised.
    assert!(
        hits > configs / 20 && free > configs / 20,
        "{name}: {hits} hits, {free} free"
    );
}

#[test]
fn ur5_pair_queries_equal_parry() {
    agree_with_parry("dual_ur5.toml", 600);
}

#[test]
fn panda_pair_queries_equal_parry() {
    agree_with_parry("dual_panda.toml", 600);
}

#[test]
fn the_collision_order_is_a_permutation_and_an_edited_pair_list_is_still_checked_whole() {
    let scene = shipped("dual_ur5.toml");
    let mut order = scene.collision_order.clone();
    order.sort_unstable();
    assert_eq!(order, (0..scene.pairs.len() as u32).collect::<Vec<_>>());
    // Dropping pairs leaves a stale order: every remaining pair must still be checked.
    let mut edited = scene.clone();
    edited
        .pairs
        .retain(|p| p.kind != sera_scene::PairKind::SelfCollision);
    assert!(edited.pairs.len() < scene.pairs.len());
    let mut ctx = QueryContext::new(&edited);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut hits = 0;
    for _ in 0..300 {
        let q1 = edited.arms[0].robot.random_configuration(&mut rng);
        let q2 = edited.arms[1].robot.random_configuration(&mut rng);
        let fast = ctx.in_collision(&q1, &q2);
        ctx.set_configuration(&[&q1, &q2]);
        let truth = edited.pairs.iter().any(|p| {
            let (a, b) = (&edited.bodies[p.a], &edited.bodies[p.b]);
            query::intersection_test(ctx.body_pose(p.a), &*a.shape, ctx.body_pose(p.b), &*b.shape)
                .unwrap()
        });
        assert_eq!(fast, truth, "at {q1:?} {q2:?}");
        hits += usize::from(truth);
    }
    assert!(hits > 10 && hits < 290, "{hits} of 300 collide");
}

#[test]
fn swept_free_segments_have_no_colliding_state() {
    for name in ["dual_ur5.toml", "dual_panda.toml"] {
        let scene = shipped(name);
        let mut ctx = QueryContext::new(&scene);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut checked, mut called_free) = (0, 0);
        while checked < 150 {
            let a1 = scene.arms[0].robot.random_configuration(&mut rng);
            let a2 = scene.arms[1].robot.random_configuration(&mut rng);
            if ctx.in_collision(&a1, &a2) {
                continue;
            }
            let nudge =
                |q: &[f64], r: &mut rand_chacha::ChaCha8Rng, robot: &sera_robot::RobotModel| {
                    use rand::Rng;
                    q.iter()
                        .zip(robot.dof_limits())
                        .map(|(v, (lo, hi))| (v + r.random_range(-0.3..0.3)).clamp(lo, hi))
                        .collect::<Vec<f64>>()
                };
            let b1 = nudge(&a1, &mut rng, &scene.arms[0].robot);
            let b2 = nudge(&a2, &mut rng, &scene.arms[1].robot);
            checked += 1;
            let out = ctx.swept_check(
                &[&a1, &a2],
                &[&b1, &b2],
                PairMask::ALL,
                &SweptSettings::default(),
            );
            if !out.is_free() {
                continue;
            }
            called_free += 1;
            for s in 0..=64 {
                let t = f64::from(s) / 64.0;
                let q1: Vec<f64> = a1.iter().zip(&b1).map(|(x, y)| x + t * (y - x)).collect();
                let q2: Vec<f64> = a2.iter().zip(&b2).map(|(x, y)| x + t * (y - x)).collect();
                ctx.set_configuration(&[&q1, &q2]);
                let (hit, _) = reference(&ctx, &scene);
                if hit {
                    let pairs = ctx.colliding_pairs(&[&q1, &q2], PairMask::ALL);
                    panic!("{name}: swept free but parry finds contact at t = {t}: {pairs:?} a {a1:?} {a2:?} b {b1:?} {b2:?}");
                }
            }
        }
        assert!(
            called_free > 30,
            "{name}: only {called_free} of 150 segments free"
        );
    }
}
