//! `sera-fuzz`: `list`, `seed` (writes the fixtures and seed corpora from sera's own files),
//! `run TARGET [SECONDS] [SEED]` (prints a JSON report; exit 1 when it found a panic), and
//! `replay` (every seed of every target, unmutated).

use std::path::Path;

use sera_dataset::io::Format;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let code = match args.first().map(String::as_str) {
        Some("list") => {
            for t in sera_fuzz::TARGETS {
                println!("{:<16} {}", t.name, t.what);
            }
            0
        }
        Some("seed") => match seed() {
            Ok(()) => 0,
            Err(e) => {
                eprintln!("sera-fuzz seed: {e}");
                2
            }
        },
        Some("run") => {
            let Some(t) = args.get(1).and_then(|n| sera_fuzz::target(n)) else {
                eprintln!(
                    "sera-fuzz run TARGET [SECONDS] [SEED]: TARGET is one of `sera-fuzz list`"
                );
                std::process::exit(2);
            };
            let seconds = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(60.0);
            let seed = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0);
            let r = sera_fuzz::fuzz(t, seconds, u64::MAX, seed);
            println!(
                "{}",
                serde_json::to_string(&serde_json::json!({
                    "target": r.target, "seconds": r.seconds, "execs": r.execs,
                    "execs_per_s": r.execs as f64 / r.seconds.max(1e-9), "seeds": r.seeds,
                    "crashes": r.crashes, "slowest_ms": r.slowest_ms,
                }))
                .unwrap_or_default()
            );
            i32::from(!r.crashes.is_empty())
        }
        Some("replay") => {
            let mut bad = 0;
            for t in sera_fuzz::TARGETS {
                for (p, m) in sera_fuzz::replay(t) {
                    eprintln!("{}: {}: {m}", t.name, p.display());
                    bad += 1;
                }
            }
            i32::from(bad > 0)
        }
        _ => {
            eprintln!("usage: sera-fuzz list | seed | run TARGET [SECONDS] [SEED] | replay");
            2
        }
    };
    std::process::exit(code);
}

type R = Result<(), Box<dyn std::error::Error>>;

fn put(path: &Path, bytes: &[u8]) -> R {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)?;
    }
    std::fs::write(path, bytes)?;
    Ok(())
}

/// A cube of side 0.1 m centred on its frame, as ASCII STL.
fn cube_stl() -> String {
    let h = 0.05;
    let c = |i: u32| if i == 0 { -h } else { h };
    let mut s = String::from("solid cube\n");
    // Two triangles per face: axis a fixed at side v.
    for a in 0..3 {
        for v in 0..2u32 {
            let p = |u: u32, w: u32| {
                let mut x = [0.0; 3];
                x[a] = c(v);
                x[(a + 1) % 3] = c(u);
                x[(a + 2) % 3] = c(w);
                format!("vertex {} {} {}\n", x[0], x[1], x[2])
            };
            for tri in [[(0, 0), (1, 0), (1, 1)], [(0, 0), (1, 1), (0, 1)]] {
                s.push_str("facet normal 0 0 0\nouter loop\n");
                for (u, w) in tri {
                    s.push_str(&p(u, w));
                }
                s.push_str("endloop\nendfacet\n");
            }
        }
    }
    s.push_str("endsolid cube\n");
    s
}

const MESH_ARM: &str = r#"<robot name="mesh_arm">
  <link name="base"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="upper"><collision><origin xyz="0 0 0.15"/><geometry><mesh filename="part.stl" scale="1 1 2"/></geometry></collision></link>
  <link name="tip"><collision><geometry><cylinder radius="0.03" length="0.1"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.05"/><axis xyz="0 0 1"/><limit lower="-1.5" upper="1.5" velocity="2" effort="10"/></joint>
  <joint name="j2" type="prismatic"><parent link="upper"/><child link="tip"/><origin xyz="0 0 0.3"/><axis xyz="1 0 0"/><limit lower="0" upper="0.1" velocity="0.5" effort="10"/></joint>
</robot>
"#;

const MESH_SCENE: &str = r#"name = "fuzz_pair"

[[arm]]
name = "arm_1"
urdf = "mesh_arm.urdf"
xyz = [0.0, 0.0, 0.0]
rpy = [0.0, 0.0, 0.0]
end_link = "tip"
role = "other"

[[arm]]
name = "arm_2"
urdf = "mesh_arm.urdf"
xyz = [0.4, 0.0, 0.0]
rpy = [0.0, 0.0, 3.141592653589793]
end_link = "tip"
role = "adaptive"

[[box]]
name = "table"
size = [1.0, 0.6, 0.05]
xyz = [0.2, 0.0, -0.025]

[task]
region_half = [0.1, 0.1]
region_z = [0.05, 0.2]

[collision]
mesh_mode = "tri_mesh"
"#;

/// Writes `fuzz/fixtures/` and `fuzz/corpus/` from sera's own files and generators.
fn seed() -> R {
    let fuzz = sera_fuzz::targets::fuzz_dir();
    let (fx, corpus) = (fuzz.join("fixtures"), fuzz.join("corpus"));
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let stl = cube_stl();
    put(&fx.join("cube.stl"), stl.as_bytes())?;
    put(&fx.join("mesh_arm.urdf"), MESH_ARM.as_bytes())?;
    put(&fx.join("mesh_scene.toml"), MESH_SCENE.as_bytes())?;
    put(
        &corpus.join("urdf/mesh_arm.urdf"),
        MESH_ARM.replace("part.stl", "cube.stl").as_bytes(),
    )?;
    let own = root.join("assets/robots/manipulator_h");
    for e in std::fs::read_dir(&own)? {
        let p = e?.path();
        if p.extension().is_some_and(|x| x == "urdf") {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            put(&corpus.join("urdf").join(name), &std::fs::read(&p)?)?;
        }
    }
    put(&corpus.join("mesh/cube.stl"), stl.as_bytes())?;
    put(&corpus.join("scene/mesh_scene.toml"), MESH_SCENE.as_bytes())?;
    put(
        &corpus.join("scene/dual_manipulator_h.toml"),
        &std::fs::read(root.join("assets/scenes/dual_manipulator_h.toml"))?,
    )?;
    let settings = sera_sim_default_settings()?;
    put(&corpus.join("settings/default.json"), settings.as_bytes())?;
    put(&corpus.join("settings/partial.json"), br#"{"joint_speed": 0.8, "repair": {"local_expansions": 200}, "features": {"straight": false}}"#)?;
    // A small model (untrained weights: the reader does not care) and its card.
    let vae = sera_vae::Vae::new(
        sera_vae::VaeConfig {
            hidden: vec![8, 4],
            ..sera_vae::VaeConfig::default()
        },
        sera_vae::Normalizer {
            mean: vec![0.0; 12],
            std: vec![1.0; 12],
        },
        0,
    );
    let card = sera_vae::ModelCard {
        format_version: "sera-vae/1".into(),
        software: "sera-fuzz".into(),
        vae: vae.config.clone(),
        normalizer: vae.normalizer.clone(),
        train: sera_vae::TrainConfig::default(),
        joint_columns: (1..=2)
            .flat_map(|a| (1..=6).map(move |j| format!("arm_{a}_joint{j}")))
            .collect(),
        provenance: serde_json::json!({"dataset": {"scene": "builtin:dual_manipulator_h"}}),
        metrics: serde_json::Value::Null,
        tensors: Default::default(),
        latent_box: Some([-3.0, 3.0, -3.0, 3.0]),
    };
    sera_vae::save(&fx.join("model"), &vae, &card)?;
    put(
        &corpus.join("model/model.safetensors"),
        &std::fs::read(fx.join("model/model.safetensors"))?,
    )?;
    put(
        &corpus.join("model-card/config.json"),
        &std::fs::read(fx.join("model/config.json"))?,
    )?;
    // A small joint-space roadmap of the built-in scene.
    let scene = sera_scene::Scene::builtin("dual_manipulator_h")?;
    let map =
        sera_graph::roadmap::joint_space_roadmap_of_size(&scene, sera_scene::ADAPTIVE, 24, 4, 0)?;
    std::fs::create_dir_all(corpus.join("roadmap"))?;
    map.save(&corpus.join("roadmap/roadmap.safetensors"))?;
    // Small datasets in both formats.
    for (format, dir) in [(Format::Csv, "data-csv"), (Format::Parquet, "data-parquet")] {
        let out = std::env::temp_dir().join(format!("sera-fuzz-seed-{dir}"));
        let _ = std::fs::remove_dir_all(&out);
        let spec = sera_dataset::DatasetSpec {
            samples: 60,
            chunk_rows: 60,
            ..Default::default()
        };
        let opts = sera_dataset::run::RunOptions {
            out: out.clone(),
            format,
            shard: None,
            resume: false,
            command: vec!["sera-fuzz".into(), "seed".into()],
            scene_spec: "builtin:dual_manipulator_h".into(),
        };
        let meta = sera_dataset::run::generate(&scene, &spec, &opts, &|_, _| {})?;
        for f in ["meta.json", meta.file.as_str()] {
            put(&fx.join(dir).join(f), &std::fs::read(out.join(f))?)?;
        }
        let target = if format == Format::Csv {
            "dataset-csv"
        } else {
            "dataset-parquet"
        };
        put(
            &corpus.join(target).join(&meta.file),
            &std::fs::read(out.join(&meta.file))?,
        )?;
        if format == Format::Csv {
            put(
                &corpus.join("dataset-meta/meta.json"),
                &std::fs::read(out.join("meta.json"))?,
            )?;
        }
        let _ = std::fs::remove_dir_all(&out);
    }
    println!("fixtures and corpora written under {}", fuzz.display());
    Ok(())
}

fn sera_sim_default_settings() -> Result<String, serde_json::Error> {
    serde_json::to_string_pretty(&sera_sim::SeraSettings::default())
}
