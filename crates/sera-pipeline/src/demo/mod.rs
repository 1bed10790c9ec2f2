//! The whole pipeline on the built-in scene, stage by stage, ending in a self-contained
//! `report.html` (`sera demo`).
//!
//! Every stage is the step one of sera's subcommands runs, with that subcommand's command
//! line reported (so each stage can be re-run by hand): dataset generation → sensor
//! placement → the VAE (the shipped model, evaluated on the fresh dataset; trained anew
//! with `from_scratch`) → the latent roadmap (built from the model: it takes seconds) →
//! MPNet (the shipped networks; trained anew with `from_scratch`) → episodes of SERA in
//! modes A and B against every arm_1 behaviour → a small Table 1 (SERA and both baselines)
//! → the report.
//!
//! The shipped models in `assets/demo/` were made by `sera demo --from-scratch` (their
//! `config.json` / `mpnet.json` record the command and seed); `cargo test` rebuilds small
//! ones with the same commands.

mod page;

use std::path::{Path, PathBuf};
use std::time::Instant;

use sera_bench::{Experiment, Method, OmniscientSettings, Shard};
use sera_dataset::io::Format;
use sera_dataset::run::RunOptions;
use sera_dataset::DatasetSpec;
use sera_graph::BuildSettings;
use sera_sensors::placement::PlacementSettings;
use sera_sim::{Behaviour, Mode};
use sera_vae::{TrainConfig, VaeConfig};

use crate::error::{create_dir, write_json, Ctx, PipelineError, Result};
use crate::graph::{BuildRequest, RoadmapKind};
use crate::inputs::InputRequest;
use crate::progress::Progress;

/// What the demo runs.
#[derive(Debug, Clone)]
pub struct DemoSettings {
    /// Where the report and every stage's files go.
    pub out: PathBuf,
    /// The scene (`builtin:dual_manipulator_h` or a TOML file); another than the built-in
    /// needs `from_scratch`.
    pub scene: String,
    /// Re-run every stage (train the VAE and MPNet instead of using the shipped models).
    pub from_scratch: bool,
    /// Dataset rows (the shipped model belongs to the 100,000 rows of seed 0).
    pub samples: u64,
    /// Episodes per mode and arm_1 behaviour for SERA's runs.
    pub episodes: u64,
    /// Episodes per method, mode and behaviour of the small Table 1.
    pub trials: u64,
    /// VAE training epochs with `from_scratch`.
    pub epochs: usize,
    /// MPNet demonstrations with `from_scratch`.
    pub mpnet_demos: u64,
    /// Seed of every stage.
    pub seed: u64,
    /// Worker threads (all cores when `None`).
    pub threads: Option<usize>,
    /// The command line, for the files that record it.
    pub command: Vec<String>,
}

impl Default for DemoSettings {
    fn default() -> Self {
        Self {
            out: "sera-demo".into(),
            scene: BUILTIN.into(),
            from_scratch: false,
            samples: 100_000,
            episodes: 2,
            trials: 1,
            epochs: 12,
            mpnet_demos: 1500,
            seed: 0,
            threads: None,
            command: Vec::new(),
        }
    }
}

/// The scene the shipped models belong to.
pub const BUILTIN: &str = "builtin:dual_manipulator_h";

/// The shipped models, embedded: (directory, file name, bytes).
pub const SHIPPED: [(&str, &str, &[u8]); 10] = [
    (
        "graph-6d",
        "roadmap.safetensors",
        include_bytes!("../../../../assets/demo/graph-6d/roadmap.safetensors"),
    ),
    (
        "graph-6d",
        "graph.json",
        include_bytes!("../../../../assets/demo/graph-6d/graph.json"),
    ),
    (
        "model-6d",
        "model.safetensors",
        include_bytes!("../../../../assets/demo/model-6d/model.safetensors"),
    ),
    (
        "model-6d",
        "config.json",
        include_bytes!("../../../../assets/demo/model-6d/config.json"),
    ),
    (
        "graph",
        "roadmap.safetensors",
        include_bytes!("../../../../assets/demo/graph/roadmap.safetensors"),
    ),
    (
        "graph",
        "graph.json",
        include_bytes!("../../../../assets/demo/graph/graph.json"),
    ),
    (
        "model",
        "model.safetensors",
        include_bytes!("../../../../assets/demo/model/model.safetensors"),
    ),
    (
        "model",
        "config.json",
        include_bytes!("../../../../assets/demo/model/config.json"),
    ),
    (
        "mpnet",
        "mpnet.safetensors",
        include_bytes!("../../../../assets/demo/mpnet/mpnet.safetensors"),
    ),
    (
        "mpnet",
        "mpnet.json",
        include_bytes!("../../../../assets/demo/mpnet/mpnet.json"),
    ),
];

/// The prior samples of sera's 6-D decoded roadmap: as many nodes as the latent roadmap
/// (7,083 against 7,089), so that the two compare at one size.
pub const DECODED_SAMPLES: usize = 8360;

/// Writes the shipped `dir` (`model`, `model-6d`, `graph`, `graph-6d` or `mpnet`) to `to`.
///
/// # Errors
/// The directory or a file cannot be written.
pub fn unpack(dir: &str, to: &Path) -> Result<()> {
    create_dir(to)?;
    for (d, name, bytes) in SHIPPED {
        if d == dir {
            crate::error::write_atomic(&to.join(name), bytes)?;
        }
    }
    Ok(())
}

/// The timed stages.
struct Stages<'p> {
    n: usize,
    total: usize,
    times: Vec<(String, f64)>,
    t0: Instant,
    progress: &'p dyn Progress,
}

impl Stages<'_> {
    /// Runs stage `name` (the command line `sera {line}` does the same), and reports the
    /// lines `f` returns.
    fn run(&mut self, name: &str, line: &str, f: impl FnOnce() -> Result<String>) -> Result<()> {
        self.n += 1;
        let p = self.progress;
        p.note(&format!(
            "\n== stage {}/{}: {name} ==\n   $ sera {line}",
            self.n, self.total
        ));
        let t = Instant::now();
        let said = f().ctx(|| format!("demo stage '{name}'"))?;
        if !said.is_empty() {
            p.note(&said);
        }
        let dt = t.elapsed().as_secs_f64();
        p.note(&format!(
            "   done in {dt:.1} s (total {:.1} s)",
            self.t0.elapsed().as_secs_f64()
        ));
        self.times.push((name.to_string(), dt));
        Ok(())
    }
}

/// What the demo did.
#[derive(Debug)]
pub struct DemoOutcome {
    /// Each stage and its seconds.
    pub stages: Vec<(String, f64)>,
    /// Seconds in all.
    pub total_s: f64,
    /// The report.
    pub report: PathBuf,
}

impl std::fmt::Display for DemoOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "sera demo: {} stages in {:.1} s; open {}",
            self.stages.len(),
            self.total_s,
            self.report.display()
        )
    }
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// The directories of a demo run.
pub(crate) struct Layout {
    pub data: PathBuf,
    pub sensors: PathBuf,
    pub model: PathBuf,
    pub model6: PathBuf,
    pub graph: PathBuf,
    pub graph6: PathBuf,
    pub mpnet: PathBuf,
    pub runs: PathBuf,
    pub table: PathBuf,
}

impl Layout {
    fn of(out: &Path) -> Self {
        Self {
            data: out.join("data"),
            sensors: out.join("sensors/sensors.json"),
            model: out.join("model"),
            model6: out.join("model-6d"),
            graph: out.join("graph"),
            graph6: out.join("graph-6d"),
            mpnet: out.join("mpnet"),
            runs: out.join("runs"),
            table: out.join("table1"),
        }
    }
}

/// Runs the demo.
///
/// # Errors
/// Another dataset than the shipped model's without `from_scratch`, or any stage's error
/// (naming the stage).
pub fn run(a: &DemoSettings, progress: &dyn Progress) -> Result<DemoOutcome> {
    let out = &a.out;
    if a.scene != BUILTIN && !a.from_scratch {
        return Err(PipelineError::Invalid(format!(
            "--scene {}: the shipped models belong to {BUILTIN}; add --from-scratch to build every stage for this scene",
            a.scene
        )));
    }
    // Fail before any stage on a scene that cannot be loaded or is not a two-arm task.
    let scene = sera_scene::Scene::load(&a.scene)
        .map_err(|e| PipelineError::Invalid(format!("--scene {}: {e}", a.scene)))?;
    scene
        .task_region()
        .map_err(|e| PipelineError::Invalid(format!("--scene {}: {e}", a.scene)))?;
    create_dir(out)?;
    let scene_flag = if a.scene == BUILTIN {
        String::new()
    } else {
        format!(" --scene {}", a.scene)
    };
    if !(a.from_scratch || (a.samples == 100_000 && a.seed == 0)) {
        return Err(PipelineError::Invalid(format!(
            "--samples {} --seed {}: the shipped model belongs to 100,000 rows of seed 0; add --from-scratch to train on others",
            a.samples, a.seed
        )));
    }
    let threads = a
        .threads
        .map(|t| format!(" --threads {t}"))
        .unwrap_or_default();
    let mut st = Stages {
        n: 0,
        total: if a.from_scratch { 11 } else { 8 },
        times: Vec::new(),
        t0: Instant::now(),
        progress,
    };
    let l = Layout::of(out);
    if l.data.exists() {
        std::fs::remove_dir_all(&l.data).map_err(|source| PipelineError::Io {
            what: "clearing",
            path: l.data.clone(),
            source,
        })?;
    }
    // 1. Dataset.
    let line = format!(
        "generate{scene_flag} --samples {} --seed {} --out {}{threads}",
        a.samples,
        a.seed,
        s(&l.data)
    );
    st.run("dataset", &line, || {
        let spec = DatasetSpec {
            samples: a.samples,
            seed: a.seed,
            ..DatasetSpec::default()
        };
        let opts = RunOptions {
            out: l.data.clone(),
            format: Format::Parquet,
            shard: None,
            resume: false,
            command: a.command.clone(),
            scene_spec: a.scene.clone(),
        };
        let meta = crate::dataset::generate(&spec, &opts, a.threads, progress)?;
        Ok(crate::dataset::DatasetSummary {
            meta: &meta,
            out: &l.data,
        }
        .to_string())
    })?;
    // 2. Sensor placement.
    let line = format!(
        "place-sensors --data {} --out {}",
        s(&l.data),
        s(&l.sensors)
    );
    st.run("sensor placement", &line, || {
        let req = crate::place::PlaceRequest {
            data: l.data.clone(),
            out: l.sensors.clone(),
            settings: PlacementSettings::default(),
            max_events: 4000,
            plots: true,
        };
        create_dir(out.join("sensors").as_path())?;
        Ok(crate::place::place_sensors(&req, progress)?.to_string())
    })?;
    // 3. The VAE: the paper's 2-D one, then the 6-D one of sera's roadmap.
    if a.from_scratch {
        for (stage, dir, latent) in [
            ("VAE training", &l.model, 2),
            ("6-D VAE training (sera's roadmap)", &l.model6, 6),
        ] {
            let extra = if latent == 2 {
                String::new()
            } else {
                format!(" --latent {latent}")
            };
            let line = format!(
                "train --data {} --out {} --epochs {} --seed {}{extra}{threads}",
                s(&l.data),
                s(dir),
                a.epochs,
                a.seed
            );
            st.run(stage, &line, || {
                let req = crate::vae::TrainRequest {
                    data: l.data.clone(),
                    out: dir.clone(),
                    vae: VaeConfig {
                        latent,
                        ..VaeConfig::default()
                    },
                    train: TrainConfig {
                        epochs: a.epochs,
                        seed: a.seed,
                        ..TrainConfig::default()
                    },
                    max_rows: 0,
                    resume: false,
                    threads: a.threads,
                    command: a.command.clone(),
                };
                Ok(crate::vae::train(&req, progress)?.to_string())
            })?;
        }
    } else {
        unpack("model", &l.model)?;
        unpack("model-6d", &l.model6)?;
    }
    let line = format!("evaluate-vae --model {} --data {}", s(&l.model), s(&l.data));
    st.run("VAE evaluation", &line, || {
        Ok(crate::vae::evaluate(&l.model, &l.data, 200, true)?.to_string())
    })?;
    // 4. The roadmaps: the paper's latent one, and sera's (the 6-D model's prior, decoded,
    // joined in joint space).
    let decoded = RoadmapKind::Decoded {
        samples: DECODED_SAMPLES,
        k: BuildSettings::default().k,
        seed: 0,
    };
    let latent = RoadmapKind::Latent {
        settings: BuildSettings {
            seed: 0,
            latent_box: None,
            ..BuildSettings::default()
        },
        enrich: None,
        joint_nodes: 0,
        joint_space: false,
    };
    for (stage, model, graph, shipped, kind, extra) in [
        (
            "latent roadmap",
            &l.model,
            &l.graph,
            "graph",
            latent,
            String::new(),
        ),
        (
            "sera's roadmap (6-D, decoded)",
            &l.model6,
            &l.graph6,
            "graph-6d",
            decoded,
            format!(" --decoded {DECODED_SAMPLES}"),
        ),
    ] {
        let line = format!("build-graph --model {} --out {}{extra}", s(model), s(graph));
        st.run(stage, &line, || {
            let req = BuildRequest {
                model: model.clone(),
                out: graph.clone(),
                kind,
                plots: true,
            };
            let mut said = crate::graph::build(&req, progress)?.to_string();
            if !a.from_scratch {
                // Built from the shipped model, the roadmap is the shipped one, byte for byte.
                let file = graph.join("roadmap.safetensors");
                let built = std::fs::read(&file).map_err(|source| PipelineError::Io {
                    what: "reading",
                    path: file,
                    source,
                })?;
                let same = SHIPPED.iter().any(|(d, n, b)| {
                    *d == shipped && *n == "roadmap.safetensors" && *b == built.as_slice()
                });
                let verdict = if same {
                    "is identical to"
                } else {
                    "DIFFERS from"
                };
                said.push_str(&format!(
                    "\n   the roadmap {verdict} the shipped assets/demo/{shipped}"
                ));
            }
            Ok(said)
        })?;
    }
    // 5. MPNet.
    if a.from_scratch {
        let line = format!(
            "train-mpnet{scene_flag} --out {} --demos {} --seed {}{threads}",
            s(&l.mpnet),
            a.mpnet_demos,
            a.seed
        );
        st.run("MPNet training", &line, || {
            let req = crate::mpnet::MpnetRequest {
                out: l.mpnet.clone(),
                scene: a.scene.clone(),
                sensors: None,
                demos: a.mpnet_demos,
                epochs: 60,
                seed: a.seed,
                threads: a.threads,
                command: a.command.join(" "),
            };
            let t = crate::mpnet::train(&req, progress)?;
            Ok(serde_json::to_string_pretty(&t.summary(&l.mpnet))?)
        })?;
    } else {
        unpack("mpnet", &l.mpnet)?;
    }
    // 6. Episodes.
    let mut episodes = Vec::new();
    let line = format!(
        "run --model {} --graph {} --mode a|b --behaviour scripted|random|adversarial --episodes {} --no-certify --out {}/MODE-BEHAVIOUR",
        s(&l.model), s(&l.graph), a.episodes, s(&l.runs)
    );
    st.run("closed-loop episodes", &line, || {
        let inputs = InputRequest {
            graph: Some(l.graph.clone()),
            ..InputRequest::new(l.model.clone())
        };
        let loaded = crate::inputs::load(&inputs, &[Method::Sera], a.seed, progress)?;
        let mut said = Vec::new();
        for mode in [Mode::A, Mode::B] {
            for b in [
                Behaviour::Scripted,
                Behaviour::Random,
                Behaviour::Adversarial,
            ] {
                let (m, bn) = (format!("{mode:?}"), format!("{b:?}").to_lowercase());
                let dir = l.runs.join(format!("{}-{bn}", m.to_lowercase()));
                let req = crate::episodes::RunRequest {
                    loaded: &loaded,
                    exp: Experiment {
                        methods: vec![Method::Sera],
                        modes: vec![mode],
                        behaviours: vec![b],
                        first_seed: a.seed,
                        trials: a.episodes,
                        time_limit_s: 20.0,
                        certify: false,
                        omniscient: OmniscientSettings::default(),
                        log_every: 10,
                        faults: sera_sim::SensorFaults::None,
                        shard: Shard::ALL,
                    },
                    out: Some(dir.clone()),
                    plots: 1,
                    threads: a.threads,
                };
                said.push(crate::episodes::run(&req, progress)?.to_string());
                episodes.push((m, bn, dir));
            }
        }
        Ok(said.join("\n"))
    })?;
    // 7. Table 1.
    let line = format!(
        "bench table1 --model {} --graph {} --sera-graph {} --mpnet {} --methods sera,drrt,mpnet,omniscient --trials {} --seed {} --out {}{threads}",
        s(&l.model), s(&l.graph), s(&l.graph6), s(&l.mpnet), a.trials, a.seed, s(&l.table)
    );
    st.run("Table 1 (small)", &line, || {
        let inputs = InputRequest {
            graph: Some(l.graph.clone()),
            sera_graph: Some(l.graph6.clone()),
            mpnet: Some(l.mpnet.clone()),
            ..InputRequest::new(l.model.clone())
        };
        let exp = Experiment {
            methods: vec![
                Method::Sera,
                Method::Drrt,
                Method::Mpnet,
                Method::Omniscient,
            ],
            modes: vec![Mode::A, Mode::B],
            behaviours: vec![
                Behaviour::Scripted,
                Behaviour::Random,
                Behaviour::Adversarial,
            ],
            first_seed: a.seed,
            trials: a.trials,
            time_limit_s: 20.0,
            certify: true,
            omniscient: OmniscientSettings::default(),
            log_every: 10,
            faults: sera_sim::SensorFaults::None,
            shard: Shard::ALL,
        };
        let loaded = crate::inputs::load(&inputs, &exp.methods, a.seed, progress)?;
        let sources = crate::table1::TableSources {
            model: Some(l.model.clone()),
            graph: inputs.graph.clone(),
            sera_graph: inputs.sera_graph.clone(),
            mpnet: inputs.mpnet.clone(),
        };
        let t = crate::table1::run(&loaded, exp, &sources, a.threads, progress)?;
        crate::table1::write(&t, &l.table)?;
        Ok(t.markdown())
    })?;
    // 8. Report: every stage's summaries and figures, then the page, with the stage timings.
    let report = out.join("report.html");
    let mut parts = None;
    st.run("report", &format!("(writes {})", s(&report)), || {
        parts = Some(page::parts(a, &l, &episodes)?);
        Ok(String::new())
    })?;
    let (mut sections, replays) = parts.unwrap_or_default();
    let mut lines = vec!["| stage | s |".to_string(), "|---|---|".to_string()];
    for (n, t) in &st.times {
        lines.push(format!("| {n} | {t:.1} |"));
    }
    if let Some(first) = sections.first_mut() {
        first.tables.push(lines.join("\n"));
    }
    sera_plot::report::write(&report, "sera demo report", &sections, &replays)?;
    let total_s = st.t0.elapsed().as_secs_f64();
    let stages: Vec<serde_json::Value> = st
        .times
        .iter()
        .map(|(n, t)| serde_json::json!({"stage": n, "s": t}))
        .collect();
    write_json(
        &out.join("stages.json"),
        &serde_json::json!({"stages": stages, "total_s": total_s, "from_scratch": a.from_scratch}),
    )?;
    Ok(DemoOutcome {
        stages: st.times,
        total_s,
        report,
    })
}
