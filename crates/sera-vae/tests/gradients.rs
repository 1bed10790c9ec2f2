//! The hand-written backward pass against central finite differences of the loss.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_vae::{Normalizer, TrainConfig, Trainer, Vae, VaeConfig};

#[test]
fn gradients_match_finite_differences() {
    // A small network (same code path) so the check is quick and f64-free.
    let config = VaeConfig {
        joints: 4,
        hidden: vec![7, 6, 5],
        latent: 2,
        beta: 0.7,
        flag_weight: 1.3,
    };
    let vae = Vae::new(config.clone(), Normalizer::identity(4), 3);
    let mut t = Trainer::new(vae, TrainConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let rows = 9;
    let x: Vec<f32> = (0..rows * 5)
        .map(|i| {
            if i % 5 == 4 {
                (i % 2) as f32
            } else {
                rng.random_range(-1.5..1.5)
            }
        })
        .collect();
    let eps: Vec<f32> = (0..rows * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
    let (_, analytic) = t.gradients(&x, &eps);
    // Perturb every parameter in turn.
    let mut k = 0;
    let (mut worst, mut checked, mut big) = (0f64, 0, 0);
    let n_layers = t.vae.encoder.len() + t.vae.decoder.len();
    for li in 0..n_layers {
        for which in 0..2 {
            let len = {
                let l = if li < t.vae.encoder.len() {
                    &t.vae.encoder[li]
                } else {
                    &t.vae.decoder[li - t.vae.encoder.len()]
                };
                if which == 0 {
                    l.w.len()
                } else {
                    l.b.len()
                }
            };
            for p in 0..len {
                let h = 1e-3f32;
                let set = |t: &mut Trainer, delta: f32| {
                    let ne = t.vae.encoder.len();
                    let l = if li < ne {
                        &mut t.vae.encoder[li]
                    } else {
                        &mut t.vae.decoder[li - ne]
                    };
                    if which == 0 {
                        l.w[p] += delta
                    } else {
                        l.b[p] += delta
                    }
                };
                set(&mut t, h);
                let up = t.loss_with(&x, &eps).total;
                set(&mut t, -2.0 * h);
                let down = t.loss_with(&x, &eps).total;
                set(&mut t, h);
                let numeric = (up - down) / (2.0 * h as f64);
                let a = analytic[k] as f64;
                // f32 central differences resolve about 1e-4 absolute at this loss scale.
                let err = (a - numeric).abs() / (2e-2 + a.abs().max(numeric.abs()));
                worst = worst.max(err);
                big += usize::from(a.abs() > 0.05);
                checked += 1;
                k += 1;
            }
        }
    }
    assert_eq!(k, analytic.len());
    println!(
        "{checked} parameters ({big} with |g| > 0.05), worst relative gradient error {worst:.2e}"
    );
    assert!(worst < 1e-2, "worst relative error {worst}");
    assert!(
        big > 20,
        "the check must see real gradients, not only tiny ones"
    );
}

#[test]
fn data_parallel_gradients_equal_single_threaded_ones() {
    let vae = Vae::new(VaeConfig::default(), Normalizer::identity(12), 5);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let rows = 256;
    let x: Vec<f32> = (0..rows * 13)
        .map(|i| {
            if i % 13 == 12 {
                (i % 3 == 0) as u8 as f32
            } else {
                rng.random_range(-1.7..1.7)
            }
        })
        .collect();
    let eps: Vec<f32> = (0..rows * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
    let grads = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut t = Trainer::new(vae.clone(), TrainConfig::default());
        pool.install(|| t.gradients(&x, &eps))
    };
    let ((l1, g1), (l2, g2)) = (grads(1), grads(2));
    assert!((l1.total - l2.total).abs() < 1e-9 * l1.total.abs().max(1.0));
    let scale = g1.iter().fold(0f32, |m, v| m.max(v.abs()));
    let diff = g1
        .iter()
        .zip(&g2)
        .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        diff <= 1e-5 * scale,
        "max difference {diff} (scale {scale})"
    );
}
