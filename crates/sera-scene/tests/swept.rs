//! The swept check's guarantee, tested: a segment reported free has no colliding state at
//! any sampled parameter, a segment with a colliding sample is never reported free, and the
//! per-body motion bound it relies on really bounds how far box corners move.

use nalgebra::Point3;
use proptest::prelude::*;
use sera_scene::{Owner, PairMask, QueryContext, Scene, SweptOutcome, SweptSettings};

/// Inside the ±1.570796327 joint limits of the Manipulator-H.
const LIM: f64 = 1.57;

fn lerp(a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + t * (y - x)).collect()
}

#[test]
fn a_collision_between_free_endpoints_is_found() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let mut ctx = QueryContext::new(&scene);
    // arm_2 reaches forward into the middle; arm_1 sweeps its forearm from one side to the
    // other through it. Both endpoints are free, the middle is not.
    let q2 = [0.0, 0.6, 0.0, 0.0, 0.0, 0.0];
    let a = [-1.5, 0.6, 0.0, 0.0, 0.0, 0.0];
    let b = [1.5, 0.6, 0.0, 0.0, 0.0, 0.0];
    assert!(!ctx.in_collision(&a, &q2));
    assert!(!ctx.in_collision(&b, &q2));
    assert!(ctx.in_collision(&lerp(&a, &b, 0.5), &q2));
    let out = ctx.swept_check(
        &[&a, &q2],
        &[&b, &q2],
        PairMask::ALL,
        &SweptSettings::default(),
    );
    match out {
        SweptOutcome::Collision { t, .. } => assert!(t > 0.0 && t < 0.5, "t = {t}"),
        other => panic!("missed the collision: {other:?}"),
    }
}

#[test]
fn a_free_segment_far_from_contact_needs_few_states() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let mut ctx = QueryContext::new(&scene);
    let q1a = [-1.2, -0.5, 0.3, 0.0, 0.0, 0.0];
    let q1b = [-1.0, -0.4, 0.2, 0.0, 0.3, 0.0];
    let q2 = [1.2, -0.5, 0.3, 0.0, 0.0, 0.0];
    match ctx.swept_check(
        &[&q1a, &q2],
        &[&q1b, &q2],
        PairMask::ALL,
        &SweptSettings::default(),
    ) {
        SweptOutcome::Free { states_checked } => assert!(states_checked < 50, "{states_checked}"),
        other => panic!("{other:?}"),
    }
}

fn segment() -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>)> {
    let q = || proptest::collection::vec(-LIM..LIM, 6);
    (
        q(),
        q(),
        proptest::collection::vec(-0.6..0.6f64, 6),
        proptest::collection::vec(-0.6..0.6f64, 6),
    )
        .prop_map(|(a1, a2, d1, d2)| {
            let b1 = a1
                .iter()
                .zip(&d1)
                .map(|(x, d)| (x + d).clamp(-LIM, LIM))
                .collect();
            let b2 = a2
                .iter()
                .zip(&d2)
                .map(|(x, d)| (x + d).clamp(-LIM, LIM))
                .collect();
            (a1, a2, b1, b2)
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(150))]

    #[test]
    fn free_means_every_sample_is_free_and_a_colliding_sample_means_collision(s in segment()) {
        let (a1, a2, b1, b2) = s;
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let mut ctx = QueryContext::new(&scene);
        let out = ctx.swept_check(&[&a1, &a2], &[&b1, &b2], PairMask::ALL, &SweptSettings::default());
        let n = 400;
        let first_hit = (0..=n).map(|k| k as f64 / n as f64).find(|&t| {
            let (q1, q2) = (lerp(&a1, &b1, t), lerp(&a2, &b2, t));
            ctx.in_collision(&q1, &q2)
        });
        match (&out, first_hit) {
            (SweptOutcome::Free { .. }, Some(t)) => prop_assert!(false, "reported free, but t = {} collides", t),
            (SweptOutcome::Collision { t, .. }, Some(th)) => prop_assert!(*t <= th + 1e-12, "first contact at {} but reported {}", th, t),
            _ => {}
        }
    }

    #[test]
    fn with_a_margin_free_means_every_sample_keeps_the_margin(s in segment(), margin in 0.005..0.05f64) {
        let (a1, a2, b1, b2) = s;
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let mut ctx = QueryContext::new(&scene);
        let settings = SweptSettings { margin_m: margin, ..SweptSettings::default() };
        let out = ctx.swept_check(&[&a1, &a2], &[&b1, &b2], PairMask::ALL, &settings);
        let n = 200;
        let least = (0..=n).map(|k| {
            let t = k as f64 / n as f64;
            ctx.clearance(&lerp(&a1, &b1, t), &lerp(&a2, &b2, t)).distance_m
        }).fold(f64::INFINITY, f64::min);
        if out.is_free() {
            prop_assert!(least > margin - 1e-9, "reported free with a {} margin, but a sample is {} m away", margin, least);
        }
        // Without a margin the same segment is free whenever it is free with one.
        let plain = ctx.swept_check(&[&a1, &a2], &[&b1, &b2], PairMask::ALL, &SweptSettings::default());
        prop_assert!(!out.is_free() || plain.is_free());
    }

    #[test]
    fn the_motion_bound_bounds_box_corner_travel(s in segment(), t0 in 0.0..0.99f64) {
        let (a1, a2, b1, b2) = s;
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let mut ctx = QueryContext::new(&scene);
        let dt = 0.01;
        let corners = |ctx: &mut QueryContext, t: f64| -> Vec<Vec<Point3<f64>>> {
            ctx.set_configuration(&[&lerp(&a1, &b1, t), &lerp(&a2, &b2, t)]);
            scene.bodies.iter().enumerate().map(|(i, b)| {
                let h = b.cuboid.unwrap().half_extents;
                (0..8).map(|k| {
                    let s = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
                    ctx.body_pose(i) * Point3::new(s(1) * h.x, s(2) * h.y, s(4) * h.z)
                }).collect()
            }).collect()
        };
        let p0 = corners(&mut ctx, t0);
        let p1 = corners(&mut ctx, t0 + dt);
        for (i, b) in scene.bodies.iter().enumerate() {
            let bound = match b.owner {
                Owner::Arm { arm, link } => {
                    let (qa, qb) = if arm == 0 { (&a1, &b1) } else { (&a2, &b2) };
                    scene.arms[arm].displacement_bounds[link.0].iter().zip(qa.iter().zip(qb.iter()))
                        .map(|(r, (x, y))| r * (y - x).abs()).sum::<f64>()
                }
                Owner::Static { .. } => 0.0,
            };
            for (c0, c1) in p0[i].iter().zip(&p1[i]) {
                prop_assert!((c1 - c0).norm() <= bound * dt + 1e-12, "body {} moved {} > {}", i, (c1 - c0).norm(), bound * dt);
            }
        }
    }
}
