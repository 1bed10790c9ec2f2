//! The readers under test. Each target takes one input's bytes, feeds them to a reader the
//! way the command line does (a file in a scratch directory where the reader takes a path),
//! and, when the reader accepts the input, uses what it returned (FK, collision queries,
//! decoding, planning) — so that a value a reader lets through and a later step chokes on
//! is found too. A target must never panic or hang; errors are the expected outcome.

use std::path::{Path, PathBuf};

use sera_scene::{QueryContext, Scene};

/// A target: its name, the corpus file extension, and the function.
pub struct Target {
    /// Name (`sera-fuzz run NAME`; corpus in `fuzz/corpus/NAME/`).
    pub name: &'static str,
    /// What it reads.
    pub what: &'static str,
    /// Runs one input in the scratch directory `dir`.
    pub run: fn(&[u8], &Path),
}

impl std::fmt::Debug for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

/// Every target.
pub const TARGETS: &[Target] = &[
    Target {
        name: "urdf",
        what: "URDF text (meshes beside it)",
        run: urdf,
    },
    Target {
        name: "mesh",
        what: "an STL mesh of a tri_mesh scene",
        run: mesh,
    },
    Target {
        name: "scene",
        what: "scene TOML",
        run: scene,
    },
    Target {
        name: "settings",
        what: "controller settings JSON",
        run: settings,
    },
    Target {
        name: "model",
        what: "VAE weights (model.safetensors)",
        run: model,
    },
    Target {
        name: "model-card",
        what: "VAE card (config.json)",
        run: model_card,
    },
    Target {
        name: "roadmap",
        what: "roadmap.safetensors",
        run: roadmap,
    },
    Target {
        name: "dataset-csv",
        what: "a dataset's samples.csv",
        run: dataset_csv,
    },
    Target {
        name: "dataset-parquet",
        what: "a dataset's samples.parquet",
        run: dataset_parquet,
    },
    Target {
        name: "dataset-meta",
        what: "a dataset's meta.json",
        run: dataset_meta,
    },
];

/// The target called `name`.
pub fn target(name: &str) -> Option<&'static Target> {
    TARGETS.iter().find(|t| t.name == name)
}

/// `fuzz/` at the repository root.
pub fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

/// The fixed files a target's input goes beside (`fuzz/fixtures/`).
fn fixture(name: &str) -> PathBuf {
    fuzz_dir().join("fixtures").join(name)
}

fn write(path: &Path, bytes: &[u8]) {
    // A scratch file that cannot be written is the harness's failure, not the target's.
    if let Err(e) = std::fs::write(path, bytes) {
        eprintln!("sera-fuzz: cannot write {}: {e}", path.display());
        std::process::exit(3);
    }
}

fn copy_fixture(name: &str, to: &Path) {
    match std::fs::read(fixture(name)) {
        Ok(b) => write(to, &b),
        Err(e) => {
            eprintln!("sera-fuzz: fixture {name}: {e} (run `sera-fuzz seed`)");
            std::process::exit(3);
        }
    }
}

/// FK and self-collision of a robot at zero and at its limits' midpoints.
fn exercise_robot(m: &sera_robot::RobotModel) {
    let zero = vec![0.0; m.dof()];
    let _ = m.fk(&zero);
    let mid: Vec<f64> = m
        .dof_joints
        .iter()
        .map(|&j| {
            let l = &m.joints[j.0].limits;
            if l.lower.is_finite() && l.upper.is_finite() {
                0.5 * (l.lower + l.upper)
            } else {
                0.0
            }
        })
        .collect();
    let _ = m.fk(&mid);
}

/// Collision and clearance of every arm at zero.
fn exercise_scene(s: &Scene) {
    let zeros: Vec<Vec<f64>> = s.arms.iter().map(|a| vec![0.0; a.robot.dof()]).collect();
    let qs: Vec<&[f64]> = zeros.iter().map(Vec::as_slice).collect();
    let mut ctx = QueryContext::new(s);
    let _ = ctx.in_collision_with(&qs, sera_scene::PairMask::ALL);
    let _ = ctx.clearance_with(&qs, sera_scene::PairMask::ALL);
    let _ = s.fingerprint();
}

fn urdf(data: &[u8], dir: &Path) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    copy_fixture("cube.stl", &dir.join("cube.stl"));
    let opts = sera_robot::LoadOptions::default();
    if let Ok(m) = sera_robot::parse_urdf(text, "fuzz.urdf", Some(dir), &opts) {
        exercise_robot(&m);
    }
}

fn mesh(data: &[u8], dir: &Path) {
    write(&dir.join("part.stl"), data);
    copy_fixture("mesh_arm.urdf", &dir.join("mesh_arm.urdf"));
    copy_fixture("mesh_scene.toml", &dir.join("scene.toml"));
    if let Ok(s) = Scene::load(&dir.join("scene.toml").display().to_string()) {
        exercise_scene(&s);
    }
}

fn scene(data: &[u8], dir: &Path) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    copy_fixture("cube.stl", &dir.join("cube.stl"));
    copy_fixture("mesh_arm.urdf", &dir.join("mesh_arm.urdf"));
    copy_fixture("cube.stl", &dir.join("part.stl"));
    if let Ok(s) = Scene::from_toml_str(text, "fuzz.toml", Some(dir)) {
        exercise_scene(&s);
        let _ = s.task_region();
    }
}

fn settings(data: &[u8], dir: &Path) {
    let p = dir.join("settings.json");
    write(&p, data);
    let _ = sera_bench::load::settings(&p);
}

fn load_model(dir: &Path) {
    if let Ok((vae, _)) = sera_vae::load(dir) {
        let l = vae.config.latent;
        let z = vec![0.5f32; 8 * l];
        let mut joints = vec![0f32; 8 * vae.config.joints];
        let mut flag = vec![0f32; 8];
        vae.decode_batch(
            &z,
            &mut joints,
            &mut flag,
            &mut sera_vae::Scratch::default(),
        );
    }
}

fn model(data: &[u8], dir: &Path) {
    copy_fixture("model/config.json", &dir.join("config.json"));
    write(&dir.join("model.safetensors"), data);
    load_model(dir);
}

fn model_card(data: &[u8], dir: &Path) {
    copy_fixture("model/model.safetensors", &dir.join("model.safetensors"));
    write(&dir.join("config.json"), data);
    load_model(dir);
}

fn roadmap(data: &[u8], dir: &Path) {
    let p = dir.join("roadmap.safetensors");
    write(&p, data);
    let Ok(scene) = Scene::builtin("dual_manipulator_h") else {
        return;
    };
    if let Ok(r) = sera_bench::load::roadmap(&scene, dir) {
        if let Ok(planner) = sera_graph::Planner::new(&r, &scene) {
            let n = r.nodes.len();
            let blocked = vec![false; n];
            let _ = planner.search(0, (n - 1) as u32, &blocked, true);
            let (a, b) = (r.nodes[0].q.clone(), r.nodes[n - 1].q.clone());
            let _ = planner.plan(&a, &b, &blocked, true);
        }
    }
}

fn read_dataset(dir: &Path) {
    if let Ok(d) = sera_pipeline::dataset::read(dir) {
        let _ = sera_dataset::vae_rows(&d.table, &d.scene, 0);
        let _ = sera_dataset::collision_events(&d.scene, &d.table, &Default::default());
    }
}

fn dataset_csv(data: &[u8], dir: &Path) {
    copy_fixture("data-csv/meta.json", &dir.join("meta.json"));
    write(&dir.join("samples.csv"), data);
    read_dataset(dir);
}

fn dataset_parquet(data: &[u8], dir: &Path) {
    copy_fixture("data-parquet/meta.json", &dir.join("meta.json"));
    write(&dir.join("samples.parquet"), data);
    read_dataset(dir);
}

fn dataset_meta(data: &[u8], dir: &Path) {
    copy_fixture("data-csv/samples.csv", &dir.join("samples.csv"));
    write(&dir.join("meta.json"), data);
    read_dataset(dir);
}
