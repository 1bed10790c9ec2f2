//! The stages run from a program as the command line runs them: a small dataset generated
//! and read back as VAE rows, its sensor placement, and the errors a bad request gets.

use sera_dataset::io::Format;
use sera_dataset::run::RunOptions;
use sera_dataset::DatasetSpec;
use sera_pipeline::{dataset, inputs, place, PipelineError, Silent};

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("sera-pipeline-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn opts(out: &std::path::Path) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        format: Format::Csv,
        shard: None,
        resume: false,
        command: vec!["test".into()],
        scene_spec: "builtin:dual_manipulator_h".into(),
    }
}

#[test]
fn a_generated_dataset_reads_back_as_the_vae_rows_it_holds() {
    let out = tmp("data");
    let spec = DatasetSpec {
        samples: 3000,
        chunk_rows: 1000,
        seed: 7,
        ..DatasetSpec::default()
    };
    let meta = dataset::generate(&spec, &opts(&out), Some(2), &Silent).unwrap();
    assert_eq!(meta.counts.rows, 3000);
    let rows = dataset::vae_rows(&out, 0).unwrap();
    assert_eq!(rows.names.len(), 12);
    assert_eq!(rows.arms, vec![6, 6]);
    assert_eq!(rows.rows.len(), 3000 * 13);
    // The flag column is the dataset's: its share of zeros is the collision ratio.
    let colliding = rows.rows.chunks(13).filter(|r| r[12] == 0.0).count();
    assert_eq!(colliding as u64, meta.counts.colliding);
    // Evenly spaced rows when fewer are asked for.
    assert_eq!(dataset::vae_rows(&out, 500).unwrap().rows.len(), 500 * 13);
    let said = dataset::DatasetSummary {
        meta: &meta,
        out: &out,
    }
    .to_string();
    assert!(said.starts_with("3000 rows in "), "{said}");

    // Placement on it writes a typed sensors file the loader reads back.
    let req = place::PlaceRequest {
        data: out.clone(),
        out: out.join("sensors.json"),
        settings: Default::default(),
        max_events: 400,
        plots: false,
    };
    match place::place_sensors(&req, &Silent) {
        Ok(placed) => {
            let back = sera_sensors::SensorsFile::read(&req.out).unwrap();
            assert_eq!(back.methods.len(), placed.file.methods.len());
            assert!(placed.to_string().contains("sensors:"));
        }
        // 3,000 rows may hold too few collision events; the error says so.
        Err(e) => assert!(e.to_string().contains("too few collision events"), "{e}"),
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn an_incomplete_or_missing_dataset_is_refused_by_name() {
    let out = tmp("missing");
    let e = dataset::vae_rows(&out, 0).unwrap_err();
    assert!(matches!(e, PipelineError::Context { .. }));
    assert!(e.to_string().contains(&out.display().to_string()), "{e}");
}

#[test]
fn an_unknown_feature_is_refused_naming_the_known_ones() {
    let mut s = sera_sim::SeraSettings::default();
    inputs::apply_features(&mut s, &[], &["memory".into()]).unwrap();
    assert!(!s.separation.memory);
    inputs::apply_features(&mut s, &["memory".into()], &[]).unwrap();
    assert!(s.separation.memory);
    let e = inputs::apply_features(&mut s, &["warp".into()], &[]).unwrap_err();
    let m = e.to_string();
    assert!(m.contains("'warp'") && m.contains("prediction"), "{m}");
}

#[test]
fn the_demo_refuses_another_dataset_without_from_scratch() {
    let d = sera_pipeline::demo::DemoSettings {
        out: tmp("demo"),
        samples: 5000,
        ..Default::default()
    };
    let e = sera_pipeline::demo::run(&d, &Silent).unwrap_err();
    assert!(e.to_string().contains("--from-scratch"), "{e}");
    let _ = std::fs::remove_dir_all(&d.out);
}
