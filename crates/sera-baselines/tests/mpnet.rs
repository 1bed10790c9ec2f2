//! MPNet's parts against independent truth: finite-difference gradients, a mapping the
//! network must learn, a planning problem with a wall, and the model files' round trip.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sera_baselines::mpnet::classical::{
    contract, distance, feasible, resample, rrt_connect, shortcut,
};
use sera_baselines::mpnet::net::{train, Trainer};
use sera_baselines::mpnet::{
    Mpnet, MpnetConfig, NeuralPlanner, ObstacleGrid, PlanSettings, RrtSettings, Samples,
    TrainSettings, Validity,
};

fn grid() -> ObstacleGrid {
    ObstacleGrid {
        lo: [0.0; 3],
        hi: [1.0; 3],
        dims: [2, 2, 2],
    }
}

fn small(dof: usize, dropout: f32) -> Mpnet {
    let mut c = MpnetConfig::new(grid(), dof);
    c.encoder = vec![6];
    c.code = 3;
    c.planner = vec![10, 8];
    c.dropout = dropout;
    Mpnet::new(c, &mut ChaCha8Rng::seed_from_u64(3))
}

/// Straight-line demonstrations in 2-D: steps of 0.2 toward the goal; the grid marks one
/// cell per demonstration (so the encoder's gradient is not trivially zero).
fn line_samples(n: usize, seed: u64) -> Samples {
    use rand::Rng;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = Samples {
        cells: 8,
        dof: 2,
        ..Samples::default()
    };
    for _ in 0..n {
        let a: Vec<f64> = (0..2).map(|_| rng.random_range(-2.0..2.0)).collect();
        let b: Vec<f64> = (0..2).map(|_| rng.random_range(-2.0..2.0)).collect();
        let mut g = vec![0.0f32; 8];
        g[rng.random_range(0..8)] = 1.0;
        s.add_path(&g, &resample(&[a, b], 0.2));
    }
    s
}

#[test]
fn gradients_match_finite_differences() {
    let samples = line_samples(6, 1);
    let idx: Vec<usize> = (0..samples.len().min(20)).collect();
    let mut t = Trainer::new(small(2, 0.0), 0);
    let (_, grads) = t.gradients(&samples, &idx);
    let h = 1e-2f32;
    let mut checked = 0;
    let layers = t.net.encoder.len() + t.net.planner.len();
    for (l, (gw, _)) in grads.iter().enumerate() {
        for k in [0usize, 3, 7] {
            fn get(t: &mut Trainer, l: usize, k: usize) -> &mut f32 {
                let e = t.net.encoder.len();
                if l < e {
                    &mut t.net.encoder[l].w[k]
                } else {
                    &mut t.net.planner[l - e].w[k]
                }
            }
            let w0 = *get(&mut t, l, k);
            *get(&mut t, l, k) = w0 + h;
            let up = t.gradients(&samples, &idx).0;
            *get(&mut t, l, k) = w0 - h;
            let down = t.gradients(&samples, &idx).0;
            *get(&mut t, l, k) = w0;
            let numeric = (up - down) / (2.0 * f64::from(h));
            let analytic = f64::from(gw[k]);
            assert!(
                (numeric - analytic).abs() <= 1e-3 + 0.05 * numeric.abs().max(analytic.abs()),
                "layer {l} weight {k}: numeric {numeric} analytic {analytic}"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 3 * layers);
}

#[test]
fn the_planner_network_learns_to_step_toward_the_goal() {
    let samples = line_samples(400, 2);
    let settings = TrainSettings {
        epochs: 40,
        batch: 64,
        learning_rate: 3e-3,
        seed: 0,
        validation: 0.2,
    };
    let mut net = small(2, 0.0);
    let mut c = net.config.clone();
    c.planner = vec![64, 64];
    net = Mpnet::new(c, &mut ChaCha8Rng::seed_from_u64(4));
    let (_, report) = train(net, &samples, &settings, &mut |_, _, _| {});
    assert!(report.validation_samples > 0);
    let first = report.train_loss[0];
    let last = *report.train_loss.last().unwrap();
    assert!(last < 0.2 * first, "loss {first} → {last}");
    // Staying put errs by the step (~0.2/√2 per joint); the network must do much better.
    assert!(
        report.validation_rms_rad < 0.5 * report.baseline_rms_rad,
        "{report:?}"
    );
}

/// A 2-D plane with a wall at x ∈ [-0.2, 0.2] for y < 1.5, and bounds ±3.
struct Wall {
    checks: usize,
}

impl Validity for Wall {
    fn state(&mut self, q: &[f64]) -> bool {
        self.checks += 1;
        !(q[0].abs() < 0.2 && q[1] < 1.5) && q.iter().all(|v| v.abs() <= 3.0)
    }
    fn motion(&mut self, a: &[f64], b: &[f64]) -> bool {
        let n = (distance(a, b) / 0.01).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let s = k as f64 / n as f64;
            let q = [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])];
            self.state(&q)
        })
    }
}

#[test]
fn rrt_connect_goes_around_the_wall_and_contraction_keeps_it_free() {
    let limits = vec![(-3.0, 3.0); 2];
    let (start, goal) = ([-1.0, 0.0], [1.0, 0.0]);
    let mut v = Wall { checks: 0 };
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let path = rrt_connect(
        &start,
        &goal,
        &limits,
        &mut v,
        &RrtSettings::default(),
        &mut rng,
    )
    .expect("a path exists");
    assert_eq!(path.first().unwrap().as_slice(), start);
    assert_eq!(path.last().unwrap().as_slice(), goal);
    assert!(feasible(&path, &mut v));
    // It must pass above the wall's end.
    assert!(path.iter().any(|q| q[1] >= 1.5 - 1e-9));
    let length = |p: &[Vec<f64>]| p.windows(2).map(|w| distance(&w[0], &w[1])).sum::<f64>();
    let c = contract(&path, &mut v);
    assert!(feasible(&c, &mut v));
    assert!(length(&c) <= length(&path) + 1e-9);
    let s = shortcut(&c, &mut v, 50, &mut rng);
    assert!(feasible(&s, &mut v));
    // The shortest way: over (±0.2, 1.5), length 2·√(0.8² + 1.5²) ≈ 3.40.
    assert!(length(&s) <= length(&c) + 1e-9);
    assert!(length(&s) < 2.0 * 3.40, "{}", length(&s));
    // No way through a closed wall.
    struct Closed;
    impl Validity for Closed {
        fn state(&mut self, q: &[f64]) -> bool {
            q[0].abs() >= 0.2
        }
        fn motion(&mut self, a: &[f64], b: &[f64]) -> bool {
            (a[0] < 0.0) == (b[0] < 0.0) && self.state(a) && self.state(b)
        }
    }
    let s = RrtSettings {
        max_iterations: 200,
        ..RrtSettings::default()
    };
    assert!(rrt_connect(&start, &goal, &limits, &mut Closed, &s, &mut rng).is_none());
}

#[test]
fn the_neural_planner_returns_only_checked_paths() {
    // An untrained network: whatever it predicts, the result is feasible (replanning and
    // the fallback repair it) or there is none.
    let net = small(2, 0.2);
    let planner = NeuralPlanner {
        net: &net,
        limits: vec![(-3.0, 3.0); 2],
        settings: PlanSettings::default(),
    };
    let code = net.encode(&[0.0; 8]);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for k in 0..5 {
        let start = [-1.0 - 0.1 * k as f64, 0.2 * k as f64];
        let goal = [1.0, -0.3 * k as f64];
        let mut v = Wall { checks: 0 };
        let (path, info) = planner
            .plan(&code, &start, &goal, &mut v, &mut rng)
            .expect("solvable");
        assert!(feasible(&path, &mut v));
        assert_eq!(path.first().unwrap().as_slice(), start);
        assert_eq!(path.last().unwrap().as_slice(), goal);
        assert!(info.network_steps > 0);
    }
    // An invalid start has no plan.
    let mut v = Wall { checks: 0 };
    assert!(planner
        .plan(&code, &[0.0, 0.0], &[1.0, 0.0], &mut v, &mut rng)
        .is_none());
}

#[test]
fn model_files_round_trip_and_name_a_wrong_tensor() {
    let net = small(2, 0.1);
    let dir = std::env::temp_dir().join(format!("sera-mpnet-io-{}", std::process::id()));
    let card = sera_baselines::mpnet::io::MpnetCard {
        config: net.config.clone(),
        training: TrainSettings::default(),
        report: Default::default(),
        provenance: serde_json::json!({"test": true}),
    };
    sera_baselines::mpnet::io::save(&dir, &net, &card).unwrap();
    let (back, card_back) = sera_baselines::mpnet::io::load(&dir).unwrap();
    assert_eq!(back, net);
    assert_eq!(card_back.provenance, card.provenance);
    let code = net.encode(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    assert_eq!(
        net.step(&code, &[0.1, 0.2], &[0.3, 0.4], None),
        back.step(&code, &[0.1, 0.2], &[0.3, 0.4], None)
    );
    // A card that claims another width: the error names the tensor.
    let mut wrong = card.clone();
    wrong.config.planner = vec![12, 8];
    let text = serde_json::to_string(&wrong).unwrap();
    std::fs::write(dir.join(sera_baselines::mpnet::io::CARD_FILE), text).unwrap();
    let err = sera_baselines::mpnet::io::load(&dir)
        .unwrap_err()
        .to_string();
    assert!(err.contains("planner.0.weight"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
