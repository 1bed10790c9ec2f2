//! Properties of the queries on the built-in scene (proptest): distance ≥ 0, zero exactly
//! when colliding, symmetric in the two arms, unchanged by a rigid motion of the whole
//! world; closest points consistent between world and link frames; our cuboid SAT agrees
//! with parry's.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::Cuboid;
use proptest::prelude::*;
use sera_scene::{obb, PairMask, QueryContext, Scene, DUAL_MANIPULATOR_H_TOML};

/// Inside the ±1.570796327 joint limits of the Manipulator-H.
const LIM: f64 = 1.57;

fn q6() -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(-LIM..LIM, 6)
}

fn swapped_scene() -> Scene {
    // The same scene with arm_1 and arm_2 listed the other way round.
    let text = DUAL_MANIPULATOR_H_TOML;
    let first = text.find("[[arm]]").unwrap();
    let second = text[first + 1..].find("[[arm]]").unwrap() + first + 1;
    let boxes = text.find("[[box]]").unwrap();
    let swapped = format!(
        "{}{}{}{}",
        &text[..first],
        &text[second..boxes],
        &text[first..second],
        &text[boxes..]
    );
    Scene::from_toml_str(&swapped, "swapped", None).unwrap()
}

fn moved_scene(world: &Isometry3<f64>) -> Scene {
    let mut scene = Scene::builtin("dual_manipulator_h").unwrap();
    for arm in &mut scene.arms {
        arm.world_from_base = world * arm.world_from_base;
    }
    let mut file: sera_scene::SceneFile = toml::from_str(DUAL_MANIPULATOR_H_TOML).unwrap();
    for (entry, arm) in file.arms.iter_mut().zip(&scene.arms) {
        let t = arm.world_from_base.translation.vector;
        let (r, p, y) = arm.world_from_base.rotation.euler_angles();
        entry.xyz = [t.x, t.y, t.z];
        entry.rpy = [r, p, y];
    }
    for b in &mut file.boxes {
        let pose = world * Translation3::new(b.xyz[0], b.xyz[1], b.xyz[2]);
        let t = pose.translation.vector;
        let (r, p, y) = pose.rotation.euler_angles();
        b.xyz = [t.x, t.y, t.z];
        b.rpy = [r, p, y];
    }
    Scene::from_file(&file, "moved", None).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn distance_is_nonnegative_and_zero_iff_colliding(q1 in q6(), q2 in q6()) {
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let mut ctx = QueryContext::new(&scene);
        let c = ctx.clearance(&q1, &q2);
        let hit = ctx.in_collision(&q1, &q2);
        prop_assert!(c.distance_m >= 0.0);
        prop_assert_eq!(c.in_collision, hit);
        prop_assert_eq!(c.distance_m == 0.0, hit);
        prop_assert_eq!(hit, !ctx.colliding_pairs(&[&q1, &q2], PairMask::ALL).is_empty());
        let p = c.closest.unwrap();
        prop_assert!((p.signed_distance_m.max(0.0) - c.distance_m).abs() < 1e-12);
        if !hit {
            // The reported points are that far apart.
            let d = (Vector3::from(p.a_in_world) - Vector3::from(p.b_in_world)).norm();
            prop_assert!((d - c.distance_m).abs() < 1e-7, "{} vs {}", d, c.distance_m);
        }
    }

    #[test]
    fn clearance_is_symmetric_in_the_two_arms(q1 in q6(), q2 in q6()) {
        let a = Scene::builtin("dual_manipulator_h").unwrap();
        let b = swapped_scene();
        let ca = QueryContext::new(&a).clearance(&q1, &q2);
        let cb = QueryContext::new(&b).clearance(&q2, &q1);
        prop_assert_eq!(ca.in_collision, cb.in_collision);
        prop_assert!((ca.distance_m - cb.distance_m).abs() < 1e-9, "{} vs {}", ca.distance_m, cb.distance_m);
    }

    #[test]
    fn clearance_is_invariant_under_a_rigid_motion_of_the_world(
        q1 in q6(), q2 in q6(),
        t in proptest::collection::vec(-2.0..2.0f64, 3),
        r in proptest::collection::vec(-3.0..3.0f64, 3),
    ) {
        let world = Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
        );
        let a = Scene::builtin("dual_manipulator_h").unwrap();
        let b = moved_scene(&world);
        let ca = QueryContext::new(&a).clearance(&q1, &q2);
        let cb = QueryContext::new(&b).clearance(&q1, &q2);
        prop_assert_eq!(ca.in_collision, cb.in_collision);
        prop_assert!((ca.distance_m - cb.distance_m).abs() < 1e-9);
        if let (Some(pa), Some(pb)) = (ca.closest, cb.closest) {
            if !ca.in_collision {
                // Link-frame points do not depend on where the world is.
                for k in 0..3 {
                    prop_assert!((pa.a_in_link[k] - pb.a_in_link[k]).abs() < 1e-6);
                }
            }
        }
    }

    #[test]
    fn link_frame_points_map_back_to_world_points(q1 in q6(), q2 in q6()) {
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let mut ctx = QueryContext::new(&scene);
        let c = ctx.clearance(&q1, &q2);
        let p = c.closest.unwrap();
        for (r, link_pt, world_pt) in [(&p.a, p.a_in_link, p.a_in_world), (&p.b, p.b_in_link, p.b_in_world)] {
            let world_from_frame = match &r.arm {
                Some(arm) => {
                    let ai = scene.arms.iter().position(|a| &a.name == arm).unwrap();
                    let li = scene.arms[ai].robot.link_id(&r.name).unwrap();
                    ctx.link_poses(ai)[li.0]
                }
                None => scene.statics.iter().find(|s| s.name == r.name).unwrap().world_from_box,
            };
            let back = world_from_frame * Point3::from(link_pt);
            prop_assert!((back.coords - Vector3::from(world_pt)).norm() < 1e-9);
        }
    }

    #[test]
    fn our_cuboid_sat_agrees_with_parry(
        ha in proptest::collection::vec(0.01..0.3f64, 3),
        hb in proptest::collection::vec(0.01..0.3f64, 3),
        t in proptest::collection::vec(-0.6..0.6f64, 3),
        r in proptest::collection::vec(-3.2..3.2f64, 6),
    ) {
        let pa = Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_euler_angles(r[0], r[1], r[2]));
        let pb = Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), UnitQuaternion::from_euler_angles(r[3], r[4], r[5]));
        let (ha, hb) = (Vector3::new(ha[0], ha[1], ha[2]), Vector3::new(hb[0], hb[1], hb[2]));
        let ours = obb::cuboids_overlap(&pa, &ha, &pb, &hb);
        let theirs = parry3d_f64::query::details::intersection_test_cuboid_cuboid(&pa.inv_mul(&pb), &Cuboid::new(ha), &Cuboid::new(hb));
        let dist = parry3d_f64::query::details::distance_support_map_support_map(&pa.inv_mul(&pb), &Cuboid::new(ha), &Cuboid::new(hb));
        // Only a grazing contact (distance within 1e-9) may be decided either way.
        if dist > 1e-9 || dist == 0.0 && theirs {
            prop_assert_eq!(ours, theirs, "distance {}", dist);
        }
        prop_assert!(obb::cuboids_face_gap(&pa, &ha, &pb, &hb) <= dist + 1e-9);
    }
}

/// Pairs dropped as `out_of_reach` at load time must really never meet: check their exact
/// distance directly with parry at random configurations (and at the limits' corners).
#[test]
fn pairs_dropped_as_out_of_reach_never_meet() {
    use rand::{Rng, SeedableRng};
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let body_of = |r: &sera_scene::LinkRef| {
        scene
            .bodies
            .iter()
            .position(|b| &scene.owner_ref(b.owner) == r)
            .unwrap()
    };
    let dropped: Vec<(usize, usize)> = scene
        .excluded
        .iter()
        .filter(|e| e.2 == "out_of_reach")
        .map(|e| (body_of(&e.0), body_of(&e.1)))
        .collect();
    assert!(!dropped.is_empty());
    let mut ctx = QueryContext::new(&scene);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut min_gap = f64::INFINITY;
    for k in 0..3000 {
        let mut draw = || -> Vec<f64> {
            (0..6)
                .map(|_| {
                    if k % 3 == 0 {
                        [-LIM, LIM][rng.random_range(0..2)]
                    } else {
                        rng.random_range(-LIM..LIM)
                    }
                })
                .collect()
        };
        let (q1, q2) = (draw(), draw());
        ctx.set_configuration(&[&q1, &q2]);
        for &(a, b) in &dropped {
            let d = parry3d_f64::query::distance(
                ctx.body_pose(a),
                &*scene.bodies[a].shape,
                ctx.body_pose(b),
                &*scene.bodies[b].shape,
            )
            .unwrap();
            min_gap = min_gap.min(d);
        }
    }
    println!(
        "{} dropped pairs, smallest distance seen {min_gap:.4} m",
        dropped.len()
    );
    assert!(min_gap > 0.0);
}

/// The distance of a point to a box (half extents `h`, pose `pose`): exact (clamp).
fn point_box(p: &Point3<f64>, pose: &Isometry3<f64>, h: &Vector3<f64>) -> f64 {
    let l = pose.inverse_transform_point(p);
    Vector3::new(
        (l.x.abs() - h.x).max(0.0),
        (l.y.abs() - h.y).max(0.0),
        (l.z.abs() - h.z).max(0.0),
    )
    .norm()
}

/// The distance of two segments (closed form, clamped).
fn segment_segment(p1: Point3<f64>, q1: Point3<f64>, p2: Point3<f64>, q2: Point3<f64>) -> f64 {
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.dot(&d1), d2.dot(&d2), d2.dot(&r));
    let (c, b) = (d1.dot(&r), d1.dot(&d2));
    let denom = a * e - b * b;
    let mut s = if denom > 1e-15 {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    ((p1 + d1 * s) - (p2 + d2 * t)).norm()
}

/// The exact distance of two boxes apart: the nearest points of two convex polytopes are a
/// vertex and the other's surface, or a point on an edge of each — every vertex against the
/// other box and every edge against every edge (0 when they overlap).
fn box_box(pa: &Isometry3<f64>, ha: &Vector3<f64>, pb: &Isometry3<f64>, hb: &Vector3<f64>) -> f64 {
    let corners = |pose: &Isometry3<f64>, h: &Vector3<f64>| -> Vec<Point3<f64>> {
        (0..8)
            .map(|k| {
                let s = |bit: usize| if k & (1 << bit) == 0 { -1.0 } else { 1.0 };
                pose * Point3::new(s(0) * h.x, s(1) * h.y, s(2) * h.z)
            })
            .collect()
    };
    let edges = |c: &[Point3<f64>]| -> Vec<(Point3<f64>, Point3<f64>)> {
        let mut v = Vec::new();
        for i in 0..8 {
            for bit in 0..3 {
                if i & (1 << bit) == 0 {
                    v.push((c[i], c[i | (1 << bit)]));
                }
            }
        }
        v
    };
    let (ca, cb) = (corners(pa, ha), corners(pb, hb));
    let mut d = f64::INFINITY;
    for p in &ca {
        d = d.min(point_box(p, pb, hb));
    }
    for p in &cb {
        d = d.min(point_box(p, pa, ha));
    }
    for (a0, a1) in edges(&ca) {
        for (b0, b1) in edges(&cb) {
            d = d.min(segment_segment(a0, a1, b0, b1));
        }
    }
    // Overlap without a vertex inside or crossing edges (an edge through a face): parry says.
    let overlap =
        parry3d_f64::query::intersection_test(pa, &Cuboid::new(*ha), pb, &Cuboid::new(*hb));
    if d > 0.0 && overlap.unwrap_or(false) {
        return 0.0;
    }
    d
}

/// The arm–arm distance by brute force: every body of arm_1 against every body of arm_2
/// (the built-in scene's bodies are boxes), exact, no pair dropped and no bound used.
fn brute_arm_arm(scene: &Scene, qs: [&[f64]; 2]) -> f64 {
    use sera_scene::Owner;
    let poses: Vec<Vec<Isometry3<f64>>> = scene
        .arms
        .iter()
        .zip(qs)
        .map(|(a, q)| {
            a.robot
                .fk(q)
                .unwrap()
                .into_iter()
                .map(|p| a.world_from_base * p)
                .collect()
        })
        .collect();
    let world = |b: &sera_scene::Body| match (b.owner, &b.cuboid) {
        (Owner::Arm { arm, link }, Some(c)) => {
            Some((arm, poses[arm][link.0] * b.frame_from_shape, c.half_extents))
        }
        (Owner::Arm { .. }, None) => {
            panic!("the built-in scene's bodies are boxes: {}", b.description)
        }
        (Owner::Static { .. }, _) => None,
    };
    let mut best = f64::INFINITY;
    for a in &scene.bodies {
        for b in &scene.bodies {
            if let (Some((0, pa, ha)), Some((1, pb, hb))) = (world(a), world(b)) {
                best = best.min(box_box(&pa, &ha, &pb, &hb));
            }
        }
    }
    best
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Issue 15: the clearance once skipped the pairs that can never touch, and read 0.5706 m
    /// where the true minimum was 0.5677 m; it is exact now, far apart or near.
    #[test]
    fn the_arm_arm_clearance_is_the_brute_force_minimum(q1 in q6(), q2 in q6()) {
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let mut ctx = QueryContext::new(&scene);
        let c = ctx.clearance_with(&[&q1, &q2], PairMask::ARM_ARM);
        let truth = brute_arm_arm(&scene, [&q1, &q2]);
        prop_assert!((c.distance_m - truth).abs() < 1e-9, "clearance {} vs brute force {}", c.distance_m, truth);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// `arm_point_distance` against parry's own point query on every arm body: exact
    /// without a bound; with one, the same value bit for bit when within it, and infinite
    /// when clearly beyond.
    #[test]
    fn a_bounded_point_distance_is_the_exact_one_or_says_farther(
        q in q6(),
        p in proptest::array::uniform3(-0.8f64..0.8),
        below in 0.0f64..0.6,
    ) {
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let solo = scene.only_arm(1).unwrap();
        let mut ctx = QueryContext::new(&solo);
        ctx.set_configuration(&[&q]);
        let base = solo.arms[0].world_from_base.translation.vector;
        let p = Point3::from(base + Vector3::new(p[0], p[1], p[2] + 0.4));
        let truth = solo
            .bodies
            .iter()
            .enumerate()
            .filter(|(_, b)| matches!(b.owner, sera_scene::Owner::Arm { .. }))
            .map(|(i, b)| b.shape.distance_to_point(ctx.body_pose(i), &p, true))
            .fold(f64::INFINITY, f64::min);
        let exact = ctx.arm_point_distance(&p, f64::INFINITY);
        prop_assert!((exact - truth).abs() < 1e-12, "{} vs {}", exact, truth);
        let bounded = ctx.arm_point_distance(&p, below);
        if exact <= below {
            prop_assert_eq!(bounded.to_bits(), exact.to_bits());
        } else if exact > below + 1e-6 {
            prop_assert_eq!(bounded, f64::INFINITY);
        }
    }

    /// The clearance search starts from the pair the last query found closest: after any
    /// walk of earlier queries (near ones and far ones, other masks) a context answers as
    /// a fresh one does, bit for bit, and the arm-arm distance is the brute-force minimum.
    #[test]
    fn the_clearance_after_a_walk_of_queries_is_a_fresh_contexts(
        q1 in q6(), q2 in q6(),
        walk in proptest::collection::vec((q6(), 0.0f64..1.0, 0usize..3), 1..6),
    ) {
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let masks = [PairMask::ARM_ARM, PairMask::ALL, PairMask::ENVIRONMENT];
        let mut walked = QueryContext::new(&scene);
        for (other, near, m) in &walk {
            // Between `(q1, q2)` and somewhere else.
            let q: Vec<f64> = q1.iter().zip(other).map(|(a, b)| a + near * (b - a)).collect();
            let _ = walked.distance_with(&[&q, &q2], masks[*m]);
        }
        for mask in masks {
            let got = walked.clearance_with(&[&q1, &q2], mask);
            let fresh = QueryContext::new(&scene).clearance_with(&[&q1, &q2], mask);
            prop_assert_eq!(got.distance_m.to_bits(), fresh.distance_m.to_bits());
            prop_assert_eq!(got.in_collision, fresh.in_collision);
        }
        let d = walked.distance_with(&[&q1, &q2], PairMask::ARM_ARM);
        let truth = brute_arm_arm(&scene, [&q1, &q2]);
        prop_assert!((d - truth).abs() < 1e-9, "clearance {} vs brute force {}", d, truth);
    }

    /// An arm set to the same joint values again keeps its poses (its forward kinematics
    /// is skipped): every query answers as a fresh context does, bit for bit.
    #[test]
    fn queries_after_setting_an_arm_again_match_a_fresh_context(
        q1 in q6(), q2 in q6(), other in q6(),
    ) {
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let mut reused = QueryContext::new(&scene);
        let _ = reused.clearance(&q1, &q2);
        let _ = reused.clearance(&other, &q2);
        let _ = reused.in_collision(&other, &q1);
        let again = reused.clearance(&q1, &q2);
        let fresh = QueryContext::new(&scene).clearance(&q1, &q2);
        prop_assert_eq!(again.distance_m.to_bits(), fresh.distance_m.to_bits());
        prop_assert_eq!(again.in_collision, fresh.in_collision);
        prop_assert_eq!(
            reused.in_collision(&q1, &q2),
            QueryContext::new(&scene).in_collision(&q1, &q2)
        );
        let mut fresh = QueryContext::new(&scene);
        fresh.set_configuration(&[&q1, &q2]);
        for arm in 0..2 {
            prop_assert_eq!(reused.link_poses(arm), fresh.link_poses(arm));
        }
    }
}
