//! Training end to end on small data with a known structure; save/load; determinism;
//! resume; clear errors for mismatched files and bad data.

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_vae::eval::{convex_hull, convex_intersection, evaluate, polygon_area};
use sera_vae::{fit, load, FitRequest, Scratch, TrainConfig, VaeConfig, VaeError};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sera-vae-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// 12 joints uniform in ±1.5; "colliding" (flag 0) when arm_1's joint1 + arm_2's joint1 > 1.
fn data(rows: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut v = Vec::with_capacity(rows * 13);
    for _ in 0..rows {
        let q: Vec<f32> = (0..12).map(|_| rng.random_range(-1.5..1.5)).collect();
        let flag = if q[0] + q[6] > 1.0 { 0.0 } else { 1.0 };
        v.extend(q);
        v.push(flag);
    }
    v
}

fn small() -> (VaeConfig, TrainConfig) {
    (
        VaeConfig {
            hidden: vec![64, 32, 16],
            ..VaeConfig::default()
        },
        TrainConfig {
            epochs: 6,
            batch_size: 128,
            learning_rate: 3e-3,
            ..TrainConfig::default()
        },
    )
}

fn request<'a>(
    rows: &'a [f32],
    out: &'a std::path::Path,
    v: VaeConfig,
    t: TrainConfig,
) -> FitRequest<'a> {
    FitRequest {
        rows,
        vae: v,
        train: t,
        joint_columns: (0..12).map(|i| format!("q{i}")).collect(),
        provenance: serde_json::json!({"test": true}),
        out,
        resume: false,
    }
}

#[test]
fn a_known_structure_trains_to_better_than_chance() {
    let rows = data(6000, 1);
    let out = tmp("known");
    let (v, t) = small();
    let o = fit(&request(&rows, &out, v, t), &mut |_| {}).unwrap();
    assert!(o.history.len() >= 3);
    let first = o.history[0].validation.total;
    let best = o
        .history
        .iter()
        .map(|r| r.validation.total)
        .fold(f64::INFINITY, f64::min);
    assert!(
        best < first,
        "validation loss must improve: {first} -> {best}"
    );
    let held_out = data(2000, 99);
    let (r, _) = evaluate(&o.vae, &held_out, &[6, 6], 50);
    println!(
        "accuracy {:.3} (majority {:.3}), hull overlap {:.2}",
        r.accuracy, r.majority_accuracy, r.hulls.overlap_share_of_safe
    );
    assert!(
        r.accuracy > r.majority_accuracy + 0.05 && r.accuracy > 0.9,
        "{r:?}"
    );
    assert!(r.colliding_recall > 0.7);
    // The files are complete, the checkpoint is gone.
    assert!(out.join("model.safetensors").exists() && out.join("config.json").exists());
    assert!(!out.join("checkpoint.safetensors").exists());
}

#[test]
fn save_then_load_gives_bit_identical_outputs_and_seeds_give_identical_weights() {
    let rows = data(1500, 2);
    let (v, mut t) = small();
    t.epochs = 2;
    let (a, b) = (tmp("seed-a"), tmp("seed-b"));
    let oa = fit(&request(&rows, &a, v.clone(), t.clone()), &mut |_| {}).unwrap();
    let ob = fit(&request(&rows, &b, v, t), &mut |_| {}).unwrap();
    assert_eq!(oa.vae, ob.vae, "same seed, same weights");
    assert_eq!(
        std::fs::read(a.join("model.safetensors")).unwrap(),
        std::fs::read(b.join("model.safetensors")).unwrap()
    );
    let (loaded, card) = load(&a).unwrap();
    assert_eq!(card.train.seed, 0);
    let z: Vec<f32> = (0..400).map(|i| (i as f32 * 0.37).sin() * 3.0).collect();
    let mut s = Scratch::default();
    let (mut j1, mut p1, mut j2, mut p2) = (
        vec![0.0; 200 * 12],
        vec![0.0; 200],
        vec![0.0; 200 * 12],
        vec![0.0; 200],
    );
    oa.vae.decode_batch(&z, &mut j1, &mut p1, &mut s);
    loaded.decode_batch(&z, &mut j2, &mut p2, &mut s);
    assert_eq!((j1, p1), (j2, p2));
}

#[test]
fn an_interrupted_run_resumes_to_the_same_weights() {
    let rows = data(1500, 3);
    let (v, mut t) = small();
    t.epochs = 3;
    t.patience = 10;
    let full = tmp("full");
    let reference = fit(&request(&rows, &full, v.clone(), t.clone()), &mut |_| {}).unwrap();
    // Interrupt the same run after its second epoch (a panic stands in for a kill): the
    // checkpoint of epoch 2 is what it leaves behind.
    let interrupted = tmp("interrupted");
    let mut epochs_seen = 0;
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        fit(
            &request(&rows, &interrupted, v.clone(), t.clone()),
            &mut |e| {
                if let sera_vae::FitEvent::Epoch(_) = e {
                    epochs_seen += 1;
                    if epochs_seen == 2 {
                        panic!("interrupt after epoch 2");
                    }
                }
            },
        )
    }));
    assert!(result.is_err());
    assert!(interrupted.join("checkpoint.safetensors").exists());
    // Without --resume: refused.
    let err = fit(
        &request(&rows, &interrupted, v.clone(), t.clone()),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("--resume"), "{err}");
    let mut req = request(&rows, &interrupted, v, t);
    req.resume = true;
    let resumed = fit(&req, &mut |_| {}).unwrap();
    assert_eq!(resumed.history.len(), 3);
    assert_eq!(resumed.vae, reference.vae);
}

/// Issue 15 (a torn checkpoint, a finished model nobody accepts): the checkpoint is one
/// file, and a kill after the model is written but before the checkpoint is removed leaves
/// a directory that `resume` finishes to the same model.
#[test]
fn a_kill_after_the_last_epoch_resumes_to_the_same_model() {
    let rows = data(1500, 5);
    let (v, mut t) = small();
    t.epochs = 2;
    t.patience = 10;
    let full = tmp("last-full");
    let reference = fit(&request(&rows, &full, v.clone(), t.clone()), &mut |_| {}).unwrap();
    let dir = tmp("last-killed");
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        fit(&request(&rows, &dir, v.clone(), t.clone()), &mut |e| {
            if let sera_vae::FitEvent::Epoch(r) = e {
                if r.epoch == 2 {
                    panic!("killed after the last checkpoint");
                }
            }
        })
    }));
    assert!(result.is_err());
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        vec!["checkpoint.safetensors".to_string()],
        "one file per checkpoint"
    );
    // As if the model had been written and the kill came before the checkpoint's removal.
    for f in ["model.safetensors", "config.json"] {
        std::fs::copy(full.join(f), dir.join(f)).unwrap();
    }
    let err = fit(&request(&rows, &dir, v.clone(), t.clone()), &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("--resume"), "{err}");
    let mut req = request(&rows, &dir, v, t);
    req.resume = true;
    let resumed = fit(&req, &mut |_| {}).unwrap();
    assert_eq!(resumed.vae, reference.vae);
    assert_eq!(
        std::fs::read(dir.join("model.safetensors")).unwrap(),
        std::fs::read(full.join("model.safetensors")).unwrap()
    );
    assert!(!dir.join("checkpoint.safetensors").exists());
    // A checkpoint without the training state in its header is named, not trusted.
    sera_vae::io::write_tensors(&dir.join("checkpoint.safetensors"), &[]).unwrap();
    let mut req = request(&rows, &dir, small().0, small().1);
    req.resume = true;
    let err = fit(&req, &mut |_| {}).unwrap_err().to_string();
    assert!(
        err.contains("checkpoint.safetensors") && err.contains("training state"),
        "{err}"
    );
}

#[test]
fn mismatched_files_and_bad_data_are_clear_errors() {
    let rows = data(500, 4);
    let (v, mut t) = small();
    t.epochs = 1;
    let out = tmp("mismatch");
    fit(&request(&rows, &out, v, t.clone()), &mut |_| {}).unwrap();
    // Change the architecture in config.json: the weights no longer fit.
    let cfg = out.join("config.json");
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replacen("64", "65", 1);
    std::fs::write(&cfg, text).unwrap();
    let err = load(&out).unwrap_err();
    assert!(matches!(err, VaeError::Mismatch { .. }), "{err}");
    assert!(
        err.to_string().contains("encoder.0.weight") && err.to_string().contains("shape"),
        "{err}"
    );
    // Restore the architecture but change the normaliser in config.json.
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replacen("65", "64", 1);
    let mut card: serde_json::Value = serde_json::from_str(&text).unwrap();
    card["normalizer"]["mean"][0] = serde_json::json!(0.123);
    std::fs::write(&cfg, serde_json::to_string(&card).unwrap()).unwrap();
    let err = load(&out).unwrap_err().to_string();
    assert!(
        err.contains("normalizer") && err.contains("differs"),
        "{err}"
    );
    // Bad data.
    let mut bad = rows.clone();
    bad[13 * 3 + 12] = 0.5;
    let e = fit(
        &request(&bad, &tmp("bad1"), small().0, t.clone()),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("row 3: flag 0.5"), "{e}");
    bad[13 * 3 + 12] = 1.0;
    bad[13 * 5 + 2] = f32::NAN;
    let e = fit(
        &request(&bad, &tmp("bad2"), small().0, t.clone()),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("row 5, column 2"), "{e}");
    let e = fit(
        &request(&rows[..13 * 4 + 1], &tmp("bad3"), small().0, t),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("whole number"), "{e}");
}

/// Settings out of range are refused before anything is trained, naming the field and the
/// value (a zero-width layer used to panic, a NaN learning rate to train and write `null`).
#[test]
fn out_of_range_settings_are_named_before_training() {
    let rows = data(200, 5);
    let (v, t) = small();
    let cases: Vec<(VaeConfig, TrainConfig, &str)> = vec![
        (
            VaeConfig {
                hidden: vec![64, 0, 16],
                ..v.clone()
            },
            t.clone(),
            "hidden",
        ),
        (
            VaeConfig {
                latent: 0,
                ..v.clone()
            },
            t.clone(),
            "latent",
        ),
        // Sizes past what fits in memory: an error, not an allocation abort.
        (
            VaeConfig {
                hidden: vec![64, 100_000_000, 16],
                ..v.clone()
            },
            t.clone(),
            "hidden",
        ),
        (
            VaeConfig {
                latent: 1 << 40,
                ..v.clone()
            },
            t.clone(),
            "latent",
        ),
        (
            v.clone(),
            TrainConfig {
                batch_size: usize::MAX,
                ..t.clone()
            },
            "batch_size",
        ),
        (
            VaeConfig {
                beta: f64::INFINITY,
                ..v.clone()
            },
            t.clone(),
            "beta",
        ),
        (
            VaeConfig {
                flag_weight: -1.0,
                ..v.clone()
            },
            t.clone(),
            "flag_weight",
        ),
        (
            v.clone(),
            TrainConfig {
                learning_rate: f64::NAN,
                ..t.clone()
            },
            "learning_rate",
        ),
        (
            v.clone(),
            TrainConfig {
                learning_rate: 1e308,
                ..t.clone()
            },
            "learning_rate",
        ),
        (
            v.clone(),
            TrainConfig {
                batch_size: 0,
                ..t.clone()
            },
            "batch_size",
        ),
        (
            v.clone(),
            TrainConfig {
                epochs: 0,
                ..t.clone()
            },
            "epochs",
        ),
        (
            v.clone(),
            TrainConfig {
                validation_share: 1.0,
                ..t.clone()
            },
            "validation_share",
        ),
    ];
    for (k, (vae, train, field)) in cases.into_iter().enumerate() {
        let out = tmp(&format!("setting-{k}"));
        let e = fit(&request(&rows, &out, vae, train), &mut |_| {}).unwrap_err();
        assert!(matches!(e, VaeError::Setting { .. }), "{field}: {e}");
        assert!(e.to_string().contains(field), "{field}: {e}");
        assert!(
            !out.join("config.json").exists(),
            "{field}: a model was written"
        );
    }
}

#[test]
fn hull_area_and_overlap_are_exact_on_squares() {
    let square = |x: f64, y: f64, s: f64| {
        vec![
            [x, y],
            [x + s, y],
            [x + s, y + s],
            [x, y + s],
            [x + s / 2.0, y + s / 2.0],
        ]
    };
    let a = convex_hull(&square(0.0, 0.0, 2.0));
    assert_eq!(a.len(), 4);
    assert!((polygon_area(&a) - 4.0).abs() < 1e-12);
    let b = convex_hull(&square(1.0, 1.0, 2.0));
    assert!((polygon_area(&convex_intersection(&a, &b)) - 1.0).abs() < 1e-12);
    let c = convex_hull(&square(5.0, 5.0, 1.0));
    assert_eq!(polygon_area(&convex_intersection(&a, &c)), 0.0);
}

#[test]
fn the_plain_elbo_loses_the_flag_which_is_why_the_defaults_weigh_it() {
    let rows = data(6000, 1);
    let (mut v, t) = small();
    v.beta = 1.0;
    v.flag_weight = 1.0;
    let o = fit(&request(&rows, &tmp("elbo"), v, t), &mut |_| {}).unwrap();
    let (r, _) = evaluate(&o.vae, &data(2000, 99), &[6, 6], 20);
    assert!(r.colliding_recall < 0.5, "{}", r.colliding_recall);
}

/// Issue 15: the same run gives the same bytes on 1, 2 and 3 threads (the batch's parts are
/// fixed and summed in order; inference blocks start at the same rows for any thread count).
#[test]
fn training_does_not_depend_on_the_thread_count() {
    let rows = data(3000, 6);
    let (v, mut t) = small();
    t.epochs = 2;
    let weights = |threads: usize| {
        let out = tmp(&format!("threads-{threads}"));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let o = pool
            .install(|| fit(&request(&rows, &out, v.clone(), t.clone()), &mut |_| {}))
            .unwrap();
        // Inference over more rows than one block, on the same pool.
        let raw = data(5000, 7);
        let (mut mean, mut logvar) = (vec![0f32; 5000 * 2], vec![0f32; 5000 * 2]);
        let mut s = Scratch::default();
        pool.install(|| o.vae.encode_batch(&raw, &mut mean, &mut logvar, &mut s));
        (
            std::fs::read(out.join("model.safetensors")).unwrap(),
            mean,
            logvar,
        )
    };
    let one = weights(1);
    assert!(one == weights(2), "1 and 2 threads differ");
    assert!(one == weights(3), "1 and 3 threads differ");
}

/// Issue 15: a NaN weight in the model file is named where it is read (it once built a
/// "300 nodes" roadmap of one repeated configuration).
#[test]
fn a_non_finite_weight_is_refused_where_the_model_is_read() {
    let rows = data(600, 8);
    let (v, mut t) = small();
    t.epochs = 1;
    let out = tmp("nan-weight");
    let o = fit(&request(&rows, &out, v, t), &mut |_| {}).unwrap();
    let mut vae = o.vae.clone();
    vae.decoder[1].w[7] = f32::NAN;
    sera_vae::save(&out, &vae, &o.card).unwrap();
    let e = load(&out).unwrap_err().to_string();
    assert!(
        e.contains("decoder.1.weight") && e.contains("value 7 is NaN"),
        "{e}"
    );
}
