use rand::{Rng, SeedableRng};
use sera_vae::*;
fn main() {
    let vae = Vae::new(VaeConfig::default(), Normalizer::identity(12), 0);
    let mut t = Trainer::new(vae, TrainConfig::default());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let rows = 100_000;
    let x: Vec<f32> = (0..rows * 13).map(|i| if i % 13 == 12 { (i % 2) as f32 } else { rng.random_range(-1.7..1.7) }).collect();
    for e in 0..2 {
        let s = std::time::Instant::now();
        let l = t.epoch(&x, e, &mut |_, _| {});
        println!("epoch {e}: {:.0} samples/s, loss {:?}", rows as f64 / s.elapsed().as_secs_f64(), l);
    }
    let z: Vec<f32> = (0..200_000).map(|_| rng.random_range(-2.0..2.0)).collect();
    let mut j = vec![0f32; 100_000 * 12];
    let mut p = vec![0f32; 100_000];
    let mut sc = Scratch::default();
    for _ in 0..3 {
        let s = std::time::Instant::now();
        t.vae.decode_batch(&z, &mut j, &mut p, &mut sc);
        println!("decode {:.0} points/s", 100_000.0 / s.elapsed().as_secs_f64());
    }
}
