//! Dataset generation: samples are what the docs say they are (checked against the scene's
//! own queries and FK), output bytes do not depend on the thread count, shards merge into
//! the single-run file, and an interrupted run resumes to the same bytes.

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use sera_dataset::io::{read_table, Format, TableWriter};
use sera_dataset::run::{generate, merge, read_meta, RunOptions, Shard};
use sera_dataset::{schema, DatasetSpec, Generator};
use sera_scene::{PairMask, QueryContext, Scene};

fn spec(samples: u64) -> DatasetSpec {
    DatasetSpec {
        samples,
        seed: 7,
        chunk_rows: 500,
        ..DatasetSpec::default()
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sera-dataset-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn opts(out: &Path, format: Format) -> RunOptions {
    RunOptions {
        out: out.to_owned(),
        format,
        shard: None,
        resume: false,
        command: vec!["test".into()],
        scene_spec: "builtin:dual_manipulator_h".into(),
    }
}

fn run_with_threads(threads: usize, out: &Path, spec: &DatasetSpec, format: Format) -> Vec<u8> {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let meta = pool
        .install(|| generate(&scene, spec, &opts(out, format), &|_, _| {}))
        .unwrap();
    std::fs::read(out.join(meta.file)).unwrap()
}

#[test]
fn samples_are_what_the_docs_say() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let s = spec(3000);
    let g = Generator::new(&scene, s.clone()).unwrap();
    let mut t = g.chunk(0);
    t.append(&g.chunk(1));
    assert_eq!(t.rows(), 1000);
    let col = |n: &str| t.f64s(n).unwrap();
    let names: Vec<String> = scene
        .arms
        .iter()
        .flat_map(|a| {
            a.robot
                .dof_names()
                .into_iter()
                .map(move |j| format!("{}_{j}", a.name))
        })
        .collect();
    assert_eq!(names[0], "arm_1_joint1");
    assert_eq!(names[11], "arm_2_joint6");
    let flags = t.i32s("flag").unwrap();
    let motion = t.i64s("motion").unwrap();
    let mut ctx = QueryContext::new(&scene);
    let mut colliding = 0;
    for r in 0..t.rows() {
        let q: Vec<f64> = names.iter().map(|n| col(n)[r]).collect();
        let (q1, q2) = q.split_at(6);
        scene.check_joints(&[q1, q2]).unwrap();
        let hit = ctx.in_collision_with(&[q1, q2], PairMask::ARM_ARM);
        assert_eq!(flags[r] == 0, hit, "row {r}");
        assert_eq!(col("clearance_m")[r] == 0.0, hit);
        colliding += usize::from(hit);
        assert_eq!(
            t.bools("env_contact").unwrap()[r],
            ctx.in_collision_with(&[q1, q2], PairMask::ENVIRONMENT)
        );
        // The arm_2 point in its link frame maps back to the world point through FK.
        let link = scene.arms[1]
            .robot
            .link_id(&t.strs("contact_link").unwrap()[r])
            .unwrap();
        ctx.set_configuration(&[q1, q2]);
        let p = ctx.link_poses(1)[link.0]
            * Point3::new(
                col("contact_link_x")[r],
                col("contact_link_y")[r],
                col("contact_link_z")[r],
            );
        let w = Point3::new(
            col("contact_x")[r],
            col("contact_y")[r],
            col("contact_z")[r],
        );
        assert!((p - w).norm() < 1e-9);
        // Along a motion, no joint moves faster than the speed limit.
        if r > 0 && motion[r] == motion[r - 1] {
            for n in &names {
                assert!(
                    (col(n)[r] - col(n)[r - 1]).abs()
                        <= s.joint_speed_rad_s * s.sample_period_s + 1e-12
                );
            }
        }
    }
    println!("{colliding}/1000 colliding rows");
    assert!(
        colliding > 50,
        "the conflict motions should make the arms meet: {colliding}"
    );
    assert!(colliding < 900);
}

#[test]
fn bytes_do_not_depend_on_the_thread_count() {
    let s = spec(2300);
    let (t1, t2, c1, c2) = (tmp("t1"), tmp("t2"), tmp("c1"), tmp("c2"));
    let a = run_with_threads(1, &t1, &s, Format::Parquet);
    let b = run_with_threads(2, &t2, &s, Format::Parquet);
    assert_eq!(a, b);
    let c = run_with_threads(1, &c1, &s, Format::Csv);
    let d = run_with_threads(2, &c2, &s, Format::Csv);
    assert_eq!(c, d);
    // Parquet and CSV hold the same table.
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let cols = schema(&scene);
    let tp = read_table(&t1.join("samples.parquet"), Format::Parquet, &cols).unwrap();
    let tc = read_table(&c1.join("samples.csv"), Format::Csv, &cols).unwrap();
    assert_eq!(tp, tc);
    assert_eq!(tp.rows(), 2300);
    let meta = read_meta(&t1).unwrap();
    assert_eq!(meta.counts.rows, 2300);
    assert!(meta.complete && meta.collision_ratio > 0.0);
    assert!(!t1.join(".parts").exists());
}

#[test]
fn shards_merge_into_the_single_run_file() {
    let s = spec(2300); // 5 chunks, cut into 3 shards of 1, 2, 2 chunks
    let single = run_with_threads(2, &tmp("single"), &s, Format::Parquet);
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let mut dirs = Vec::new();
    for i in [2, 0, 1] {
        let d = tmp(&format!("shard{i}"));
        let mut o = opts(&d, Format::Parquet);
        o.shard = Some(Shard { index: i, count: 3 });
        generate(&scene, &s, &o, &|_, _| {}).unwrap();
        dirs.push(d);
    }
    let out = tmp("merged");
    let meta = merge(&dirs, &out, vec!["merge".into()]).unwrap();
    assert_eq!(meta.counts.rows, 2300);
    assert_eq!(std::fs::read(out.join("samples.parquet")).unwrap(), single);
    // A missing shard is an error naming the gap.
    let err = merge(&dirs[..2], &tmp("bad-merge"), vec![])
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing") || err.contains("cover"), "{err}");
}

#[test]
fn an_interrupted_run_resumes_to_the_same_bytes() {
    let s = spec(2300);
    let reference = run_with_threads(2, &tmp("ref"), &s, Format::Parquet);
    // Fake an interruption: the spec file, two finished chunks and a half-written third.
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let out = tmp("resume");
    let parts = out.join(".parts");
    std::fs::create_dir_all(&parts).unwrap();
    let g = Generator::new(&scene, s.clone()).unwrap();
    let cols = schema(&scene);
    for k in [0u64, 3] {
        let mut w = TableWriter::create(
            &parts.join(format!("chunk-{k:08}.parquet")),
            Format::Parquet,
            &cols,
        )
        .unwrap();
        w.write(&g.chunk(k)).unwrap();
        w.finish().unwrap();
    }
    std::fs::write(parts.join("chunk-00000001.tmp"), b"half a file").unwrap();
    let spec_json = serde_json::to_string_pretty(&serde_json::json!({
        "spec": &s,
        "shard": Option::<Shard>::None,
        "format": Format::Parquet,
        "scene": scene.fingerprint(),
    }))
    .unwrap();
    std::fs::write(parts.join("spec.json"), spec_json).unwrap();
    // Without --resume: refused, nothing overwritten.
    let err = generate(&scene, &s, &opts(&out, Format::Parquet), &|_, _| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("--resume"), "{err}");
    assert!(!out.join("meta.json").exists() && !out.join("samples.parquet").exists());
    // With --resume: only the missing chunks are generated.
    let generated = std::sync::Mutex::new(Vec::new());
    let mut o = opts(&out, Format::Parquet);
    o.resume = true;
    generate(&scene, &s, &o, &|done, _| {
        generated.lock().unwrap().push(done)
    })
    .unwrap();
    assert_eq!(
        generated.lock().unwrap()[0],
        1000,
        "two chunks of 500 were already done"
    );
    assert_eq!(
        std::fs::read(out.join("samples.parquet")).unwrap(),
        reference
    );
    // Resuming against other settings is refused.
    let out2 = tmp("resume2");
    std::fs::create_dir_all(out2.join(".parts")).unwrap();
    std::fs::write(out2.join(".parts/spec.json"), "{}").unwrap();
    let mut o2 = opts(&out2, Format::Parquet);
    o2.resume = true;
    let err = generate(&scene, &s, &o2, &|_, _| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("resume it with the same settings"), "{err}");
}

/// Issue 15: a resume checks everything that shapes the output and names what differs —
/// another scene (its fingerprint), another seed, another format — whether the run there is
/// unfinished or finished.
#[test]
fn a_resume_names_the_setting_that_differs() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let mut moved = scene.clone();
    moved.arms[1].world_from_base.translation.vector.x += 0.01;
    assert_ne!(scene.fingerprint(), moved.fingerprint());
    assert_eq!(
        scene.fingerprint(),
        Scene::builtin("dual_manipulator_h").unwrap().fingerprint()
    );
    let s = spec(1000);
    let out = tmp("resume-scene");
    generate(&scene, &s, &opts(&out, Format::Csv), &|_, _| {}).unwrap();
    let mut o = opts(&out, Format::Csv);
    o.resume = true;
    // Finished: the same run is returned; another scene or seed is refused by name.
    assert!(generate(&scene, &s, &o, &|_, _| {}).is_ok());
    let err = generate(&moved, &s, &o, &|_, _| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("scene fingerprint"), "{err}");
    let other = DatasetSpec {
        seed: 8,
        ..s.clone()
    };
    let err = generate(&scene, &other, &o, &|_, _| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("spec.seed = 7"), "{err}");
    // Unfinished: the parts directory's record is checked the same way.
    let out2 = tmp("resume-scene2");
    let parts = out2.join(".parts");
    std::fs::create_dir_all(&parts).unwrap();
    let record = serde_json::json!({
        "spec": &s, "shard": Option::<Shard>::None, "format": Format::Parquet, "scene": moved.fingerprint(),
    });
    std::fs::write(parts.join("spec.json"), record.to_string()).unwrap();
    std::fs::write(parts.join("chunk-00000000.tmp"), b"x").unwrap();
    let mut o2 = opts(&out2, Format::Parquet);
    o2.resume = true;
    let err = generate(&scene, &s, &o2, &|_, _| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("scene fingerprint"), "{err}");
    let mut o3 = opts(&out2, Format::Csv);
    o3.resume = true;
    let record = serde_json::json!({
        "spec": &s, "shard": Option::<Shard>::None, "format": Format::Parquet, "scene": scene.fingerprint(),
    });
    std::fs::write(parts.join("spec.json"), record.to_string()).unwrap();
    let err = generate(&scene, &s, &o3, &|_, _| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("format"), "{err}");
}

/// Issue 15: shard numbers near u64::MAX do not overflow into an empty "complete" shard;
/// more shards than chunks are refused.
#[test]
fn shard_arithmetic_does_not_overflow_and_empty_shards_are_refused() {
    let big = Shard::parse("18446744073709551614/18446744073709551615").unwrap();
    assert_eq!(big.range(4), (3, 4));
    assert_eq!(
        Shard::parse("0/18446744073709551615").unwrap().range(4),
        (0, 0)
    );
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let mut o = opts(&tmp("shard-big"), Format::Csv);
    o.shard = Some(big);
    let err = generate(&scene, &spec(1000), &o, &|_, _| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("would leave shards empty"), "{err}");
    assert!(!o.out.exists(), "nothing is written for a refused run");
}

/// The dataset follows roles, not the file's order: the built-in scene with its two arms
/// swapped in the file (roles kept) generates the same rows, arm_1 (role `other`) first.
#[test]
fn a_scene_file_with_its_arms_swapped_generates_the_same_rows() {
    let builtin = Scene::builtin("dual_manipulator_h").unwrap();
    let t = sera_scene::DUAL_MANIPULATOR_H_TOML;
    let a1 = t.find("[[arm]]\nname = \"arm_1\"").unwrap();
    let a2 = t.find("[[arm]]\nname = \"arm_2\"").unwrap();
    let end = t.find("# Table top").unwrap();
    let text = format!("{}{}{}{}", &t[..a1], &t[a2..end], &t[a1..a2], &t[end..]);
    let swapped = Scene::from_toml_str(&text, "swapped.toml", None).unwrap();
    let s = spec(600);
    let a = Generator::new(&builtin, s.clone()).unwrap().chunk(0);
    let b = Generator::new(&swapped, s).unwrap().chunk(0);
    assert_eq!(a.rows(), b.rows());
    for name in [
        "arm_1_joint1",
        "arm_2_joint6",
        "clearance_m",
        "contact_link_x",
    ] {
        assert_eq!(a.f64s(name).unwrap(), b.f64s(name).unwrap(), "{name}");
    }
    assert_eq!(a.i32s("flag").unwrap(), b.i32s("flag").unwrap());
}

/// What the later steps read: the VAE's rows are the joint columns and the flag, row by
/// row (capped rows evenly spaced); collision events start at each motion's first contact,
/// their windows lie `min_lead_s`..`window_s` before it, every fifth motion is held out; a
/// missing column is named.
#[test]
fn vae_rows_and_collision_events_read_the_table_as_documented() {
    use sera_dataset::{collision_events, vae_rows};
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let g = Generator::new(&scene, spec(3000)).unwrap();
    let mut t = g.chunk(0);
    for k in 1..6 {
        t.append(&g.chunk(k));
    }
    let v = vae_rows(&t, &scene, 0).unwrap();
    assert_eq!((v.names.len(), v.arms.clone()), (12, vec![6, 6]));
    assert_eq!(v.rows.len(), t.rows() * 13);
    let (j, flag) = (t.f64s("arm_2_joint3").unwrap(), t.i32s("flag").unwrap());
    for r in [0, 7, t.rows() - 1] {
        assert_eq!(v.rows[r * 13 + 8], j[r] as f32);
        assert_eq!(v.rows[r * 13 + 12], flag[r] as f32);
    }
    let capped = vae_rows(&t, &scene, 10).unwrap();
    assert_eq!(capped.rows.len(), 130);
    let step = t.rows() / 10;
    assert_eq!(capped.rows[13 + 8], j[step] as f32);
    let s = sera_sensors::PlacementSettings::default();
    let ev = collision_events(&scene, &t, &s).unwrap();
    assert!(!ev.train.is_empty() && !ev.test.is_empty());
    let share = ev.test.len() as f64 / (ev.train.len() + ev.test.len()) as f64;
    assert!((0.1..0.35).contains(&share), "held-out share {share}");
    assert!(ev.train_contacts.len() >= ev.train.len());
    let windows: usize = ev.train.iter().map(|e| e.window.len()).sum();
    assert!(
        windows > 0
            && ev
                .train
                .iter()
                .all(|e| e.window.iter().all(|(a, b)| a.len() == 6 && b.len() == 6))
    );
    let e = vae_rows(&sera_dataset::Table::default(), &scene, 0).unwrap_err();
    assert!(e.to_string().contains("arm_1_joint1"), "{e}");
}

/// Issue 15: a Parquet column with nulls (written by another tool) is refused, naming the
/// column and saying what is wrong.
#[test]
fn a_parquet_column_with_nulls_is_named() {
    use parquet::data_type::DoubleType;
    use parquet::file::properties::WriterProperties;
    use parquet::file::writer::SerializedFileWriter;
    use parquet::schema::parser::parse_message_type;
    use std::sync::Arc;
    let dir = tmp("nulls");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("x.parquet");
    let schema = Arc::new(parse_message_type("message m { OPTIONAL DOUBLE x; }").unwrap());
    let file = std::fs::File::create(&path).unwrap();
    let mut w =
        SerializedFileWriter::new(file, schema, Arc::new(WriterProperties::builder().build()))
            .unwrap();
    let mut rg = w.next_row_group().unwrap();
    let mut col = rg.next_column().unwrap().unwrap();
    col.typed::<DoubleType>()
        .write_batch(&[1.0, 3.0], Some(&[1, 0, 1]), None)
        .unwrap();
    col.close().unwrap();
    rg.close().unwrap();
    w.close().unwrap();
    let x = [("x".to_string(), sera_dataset::ColumnType::F64)];
    let e = read_table(&path, Format::Parquet, &x)
        .unwrap_err()
        .to_string();
    assert!(e.contains("column 'x' row 1 is null"), "{e}");
    // Optional without a null (what pandas writes) reads as any other column.
    let file = std::fs::File::create(&path).unwrap();
    let schema = Arc::new(parse_message_type("message m { OPTIONAL DOUBLE x; }").unwrap());
    let mut w =
        SerializedFileWriter::new(file, schema, Arc::new(WriterProperties::builder().build()))
            .unwrap();
    let mut rg = w.next_row_group().unwrap();
    let mut col = rg.next_column().unwrap().unwrap();
    col.typed::<DoubleType>()
        .write_batch(&[1.0, 2.0, 3.0], Some(&[1, 1, 1]), None)
        .unwrap();
    col.close().unwrap();
    rg.close().unwrap();
    w.close().unwrap();
    assert_eq!(
        read_table(&path, Format::Parquet, &x)
            .unwrap()
            .f64s("x")
            .unwrap(),
        &[1.0, 2.0, 3.0]
    );
}

/// Found by fuzzing (`fuzz/regressions/dataset-parquet/`): Parquet files on which the
/// Parquet reader itself panics are an error naming the file.
#[test]
fn parquet_files_the_reader_chokes_on_are_errors() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/regressions/dataset-parquet");
    let meta: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../fuzz/fixtures/data-parquet/meta.json"),
        )
        .unwrap(),
    )
    .unwrap();
    let columns: Vec<(String, sera_dataset::ColumnType)> =
        serde_json::from_value(meta["columns"].clone()).unwrap();
    let mut n = 0;
    for f in std::fs::read_dir(&dir).unwrap() {
        let p = f.unwrap().path();
        if p.extension().is_some_and(|x| x == "txt") {
            continue;
        }
        let e = read_table(&p, Format::Parquet, &columns)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(p.file_name().unwrap().to_str().unwrap()) && e.contains("arquet"),
            "{e}"
        );
        n += 1;
    }
    assert!(n >= 4, "{n} regression files");
}
