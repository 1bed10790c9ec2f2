//! Criterion benches of the geometric hot paths on the built-in scene: FK of one arm,
//! dual-arm `in_collision` and `clearance` (both arms' FK included), and a swept check.
//! Inputs: a seeded pool of 1,024 random configurations within the limits, cycled through.
#![allow(missing_docs)] // criterion's macros generate undocumented items

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};

fn pool(scene: &Scene, n: usize) -> Vec<(Vec<f64>, Vec<f64>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let (a, b) = (&scene.arms[0].robot, &scene.arms[1].robot);
    (0..n)
        .map(|_| {
            (
                a.random_configuration(&mut rng),
                b.random_configuration(&mut rng),
            )
        })
        .collect()
}

fn geometry(c: &mut Criterion) {
    let scene = Scene::builtin("dual_manipulator_h").expect("builtin scene");
    let configs = pool(&scene, 1024);
    let robot = &scene.arms[0].robot;
    let mut poses = vec![nalgebra::Isometry3::identity(); robot.links.len()];
    let mut i = 0usize;
    c.bench_function("fk_manipulator_h", |b| {
        b.iter(|| {
            i = (i + 1) % configs.len();
            robot.fk_into(black_box(&configs[i].0), &mut poses);
            black_box(&poses);
        })
    });
    let mut ctx = QueryContext::new(&scene);
    c.bench_function("in_collision_dual", |b| {
        b.iter(|| {
            i = (i + 1) % configs.len();
            let (q1, q2) = &configs[i];
            black_box(ctx.in_collision(black_box(q1), q2))
        })
    });
    c.bench_function("clearance_dual", |b| {
        b.iter(|| {
            i = (i + 1) % configs.len();
            let (q1, q2) = &configs[i];
            black_box(ctx.clearance(black_box(q1), q2))
        })
    });
    let settings = SweptSettings::default();
    c.bench_function("swept_check_0.05rad", |b| {
        b.iter(|| {
            i = (i + 1) % configs.len();
            let (q1, q2) = &configs[i];
            let q1b: Vec<f64> = q1.iter().map(|v| (v + 0.05).min(1.5)).collect();
            black_box(ctx.swept_check(&[q1, q2], &[&q1b, q2], PairMask::ALL, &settings))
        })
    });
}

criterion_group!(benches, geometry);
criterion_main!(benches);
