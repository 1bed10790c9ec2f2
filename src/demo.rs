//! `sera demo`: the whole pipeline on the built-in scene, stage by stage, ending in a
//! self-contained `report.html`.
//!
//! Every stage runs one of sera's own subcommands in-process, with the arguments printed
//! (so each stage can be re-run by hand): dataset generation → sensor placement → the VAE
//! (the shipped model, evaluated on the fresh dataset; trained anew with `--from-scratch`)
//! → the latent roadmap (built from the model: it takes seconds) → MPNet (the shipped
//! networks; trained anew with `--from-scratch`) → episodes of SERA in modes A and B
//! against every arm_1 behaviour → a small Table 1 (SERA and both baselines) → the report.
//!
//! The shipped models in `assets/demo/` were made by `sera demo --from-scratch` (their
//! `config.json` / `mpnet.json` record the command and seed); `cargo test` rebuilds small
//! ones with the same commands.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, FromArgMatches};

/// `sera demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Where the report and every stage's files go.
    #[arg(long, default_value = "sera-demo")]
    pub out: PathBuf,
    /// Re-run every stage (train the VAE and MPNet instead of using the shipped models).
    #[arg(long)]
    pub from_scratch: bool,
    /// Dataset rows. The shipped model was trained on the 100,000 rows of seed 0, so the
    /// default run regenerates exactly that dataset and evaluates the model on its held-out
    /// split; other sizes need `--from-scratch`.
    #[arg(long, default_value_t = 100_000)]
    pub samples: u64,
    /// Episodes per mode and arm_1 behaviour for SERA's runs.
    #[arg(long, default_value_t = 2)]
    pub episodes: u64,
    /// Episodes per method, mode and behaviour of the small Table 1.
    #[arg(long, default_value_t = 1)]
    pub trials: u64,
    /// VAE training epochs with `--from-scratch`.
    #[arg(long, default_value_t = 12)]
    pub epochs: usize,
    /// MPNet demonstrations with `--from-scratch`.
    #[arg(long, default_value_t = 1500)]
    pub mpnet_demos: u64,
    /// Seed of every stage.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// The shipped models, embedded in the binary: (directory, file name, bytes).
const SHIPPED: [(&str, &str, &[u8]); 10] = [
    (
        "graph-6d",
        "roadmap.safetensors",
        include_bytes!("../assets/demo/graph-6d/roadmap.safetensors"),
    ),
    (
        "graph-6d",
        "graph.json",
        include_bytes!("../assets/demo/graph-6d/graph.json"),
    ),
    (
        "model-6d",
        "model.safetensors",
        include_bytes!("../assets/demo/model-6d/model.safetensors"),
    ),
    (
        "model-6d",
        "config.json",
        include_bytes!("../assets/demo/model-6d/config.json"),
    ),
    (
        "graph",
        "roadmap.safetensors",
        include_bytes!("../assets/demo/graph/roadmap.safetensors"),
    ),
    (
        "graph",
        "graph.json",
        include_bytes!("../assets/demo/graph/graph.json"),
    ),
    (
        "model",
        "model.safetensors",
        include_bytes!("../assets/demo/model/model.safetensors"),
    ),
    (
        "model",
        "config.json",
        include_bytes!("../assets/demo/model/config.json"),
    ),
    (
        "mpnet",
        "mpnet.safetensors",
        include_bytes!("../assets/demo/mpnet/mpnet.safetensors"),
    ),
    (
        "mpnet",
        "mpnet.json",
        include_bytes!("../assets/demo/mpnet/mpnet.json"),
    ),
];

/// The prior samples of sera's 6-D decoded roadmap: as many nodes as the latent roadmap
/// (7,083 against 7,089), so that the two compare at one size.
const DECODED_SAMPLES: usize = 8360;

/// Writes the shipped `dir` (`model`, `model-6d` or `mpnet`) to `to`.
fn unpack(dir: &str, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to).with_context(|| format!("creating {}", to.display()))?;
    for (d, name, bytes) in SHIPPED {
        if d == dir {
            std::fs::write(to.join(name), bytes)
                .with_context(|| format!("writing {}", to.join(name).display()))?;
        }
    }
    Ok(())
}

/// Parses `argv` as the arguments of a subcommand `name` (so a stage runs exactly what a
/// user would type) and returns them.
fn parse<A: Args + FromArgMatches>(name: &'static str, argv: &[String]) -> Result<A> {
    let cmd = A::augment_args(clap::Command::new(name));
    let m = cmd
        .try_get_matches_from(std::iter::once(name.to_string()).chain(argv.iter().cloned()))
        .with_context(|| format!("demo stage `sera {name}`: bad arguments"))?;
    Ok(A::from_arg_matches(&m)?)
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// One timed stage.
struct Stages {
    n: usize,
    total: usize,
    times: Vec<(String, f64)>,
    t0: Instant,
}

impl Stages {
    fn run<T>(&mut self, name: &str, line: &str, f: impl FnOnce() -> Result<T>) -> Result<T> {
        self.n += 1;
        eprintln!(
            "\n== stage {}/{}: {name} ==\n   $ sera {line}",
            self.n, self.total
        );
        let t = Instant::now();
        let out = f().with_context(|| format!("demo stage '{name}'"))?;
        let dt = t.elapsed().as_secs_f64();
        eprintln!(
            "   done in {dt:.1} s (total {:.1} s)",
            self.t0.elapsed().as_secs_f64()
        );
        self.times.push((name.to_string(), dt));
        Ok(out)
    }
}

fn json(path: &Path) -> Result<serde_json::Value> {
    serde_json::from_str(
        &std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?,
    )
    .with_context(|| format!("parsing {}", path.display()))
}

/// Runs the demo.
pub fn run(a: &DemoArgs) -> Result<()> {
    let out = &a.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let samples = a.samples;
    anyhow::ensure!(
        a.from_scratch || (samples == 100_000 && a.seed == 0),
        "--samples {samples} --seed {}: the shipped model belongs to 100,000 rows of seed 0; add --from-scratch to train on others",
        a.seed
    );
    let threads: Vec<String> = a
        .threads
        .map(|t| vec!["--threads".into(), t.to_string()])
        .unwrap_or_default();
    let mut st = Stages {
        n: 0,
        total: if a.from_scratch { 11 } else { 8 },
        times: Vec::new(),
        t0: Instant::now(),
    };
    let (model6, graph6) = (out.join("model-6d"), out.join("graph-6d"));
    let (data, sensors, model, graph, mpnet, runs, table) = (
        out.join("data"),
        out.join("sensors/sensors.json"),
        out.join("model"),
        out.join("graph"),
        out.join("mpnet"),
        out.join("runs"),
        out.join("table1"),
    );
    if data.exists() {
        std::fs::remove_dir_all(&data).with_context(|| format!("clearing {}", data.display()))?;
    }
    // 1. Dataset.
    let mut argv: Vec<String> = [
        "--samples",
        &samples.to_string(),
        "--seed",
        &a.seed.to_string(),
        "--out",
        &s(&data),
    ]
    .map(String::from)
    .to_vec();
    argv.extend(threads.clone());
    st.run("dataset", &format!("generate {}", argv.join(" ")), || {
        crate::dataset_cmd::generate(&parse("generate", &argv)?)
    })?;
    // 2. Sensor placement.
    std::fs::create_dir_all(out.join("sensors"))?;
    let argv: Vec<String> = ["--data", &s(&data), "--out", &s(&sensors)]
        .map(String::from)
        .to_vec();
    st.run(
        "sensor placement",
        &format!("place-sensors {}", argv.join(" ")),
        || crate::place_cmd::run(&parse("place-sensors", &argv)?),
    )?;
    // 3. VAE.
    if a.from_scratch {
        // The paper's 2-D VAE, then the 6-D one of sera's roadmap.
        for (stage, out, extra) in [
            ("VAE training", &model, &[][..]),
            (
                "6-D VAE training (sera's roadmap)",
                &model6,
                &["--latent", "6"][..],
            ),
        ] {
            let mut argv: Vec<String> = [
                "--data",
                &s(&data),
                "--out",
                &s(out),
                "--epochs",
                &a.epochs.to_string(),
                "--seed",
                &a.seed.to_string(),
            ]
            .map(String::from)
            .to_vec();
            argv.extend(extra.iter().map(|x| x.to_string()));
            argv.extend(threads.clone());
            st.run(stage, &format!("train {}", argv.join(" ")), || {
                crate::vae_cmd::train(&parse("train", &argv)?)
            })?;
        }
    } else {
        unpack("model", &model)?;
        unpack("model-6d", &model6)?;
    }
    let argv: Vec<String> = ["--model", &s(&model), "--data", &s(&data)]
        .map(String::from)
        .to_vec();
    st.run(
        "VAE evaluation",
        &format!("evaluate-vae {}", argv.join(" ")),
        || crate::vae_cmd::evaluate_vae(&parse("evaluate-vae", &argv)?),
    )?;
    // 4. The roadmaps: the paper's latent one, and sera's (the 6-D model's prior, decoded,
    // joined in joint space).
    let decoded = DECODED_SAMPLES.to_string();
    for (stage, m, g, shipped, extra) in [
        ("latent roadmap", &model, &graph, "graph", &[][..]),
        (
            "sera's roadmap (6-D, decoded)",
            &model6,
            &graph6,
            "graph-6d",
            &["--decoded", decoded.as_str()][..],
        ),
    ] {
        let mut argv: Vec<String> = ["--model", &s(m), "--out", &s(g)]
            .map(String::from)
            .to_vec();
        argv.extend(extra.iter().map(|x| x.to_string()));
        st.run(stage, &format!("build-graph {}", argv.join(" ")), || {
            crate::graph_cmd::build(&parse("build-graph", &argv)?)
        })?;
        if !a.from_scratch {
            // Built from the shipped model, the roadmap is the shipped one, byte for byte.
            let built = std::fs::read(g.join("roadmap.safetensors"))?;
            let same = SHIPPED.iter().any(|(d, n, b)| {
                *d == shipped && *n == "roadmap.safetensors" && *b == built.as_slice()
            });
            eprintln!(
                "   the roadmap {} the shipped assets/demo/{shipped}",
                if same {
                    "is identical to"
                } else {
                    "DIFFERS from"
                }
            );
        }
    }
    // 5. MPNet.
    if a.from_scratch {
        let mut argv: Vec<String> = [
            "--out",
            &s(&mpnet),
            "--demos",
            &a.mpnet_demos.to_string(),
            "--seed",
            &a.seed.to_string(),
        ]
        .map(String::from)
        .to_vec();
        argv.extend(threads.clone());
        st.run(
            "MPNet training",
            &format!("train-mpnet {}", argv.join(" ")),
            || crate::mpnet_cmd::train(&parse("train-mpnet", &argv)?),
        )?;
    } else {
        unpack("mpnet", &mpnet)?;
    }
    // 6. Episodes.
    let mut episodes = Vec::new();
    st.run(
        "closed-loop episodes",
        &format!(
            "run --model {} --graph {} --mode a|b --behaviour scripted|random|adversarial --episodes {} --no-certify --out {}/MODE-BEHAVIOUR",
            s(&model),
            s(&graph),
            a.episodes,
            s(&runs)
        ),
        || {
            for mode in ["a", "b"] {
                for b in ["scripted", "random", "adversarial"] {
                    let dir = runs.join(format!("{mode}-{b}"));
                    let mut argv: Vec<String> = [
                        "--model",
                        &s(&model),
                        "--graph",
                        &s(&graph),
                        "--mode",
                        mode,
                        "--behaviour",
                        b,
                        "--seed",
                        &a.seed.to_string(),
                        "--episodes",
                        &a.episodes.to_string(),
                        "--plots",
                        "1",
                        "--no-certify",
                        "--out",
                        &s(&dir),
                    ]
                    .map(String::from)
                    .to_vec();
                    argv.extend(threads.clone());
                    crate::run_cmd::run(&parse("run", &argv)?)?;
                    episodes.push((mode.to_uppercase(), b.to_string(), dir));
                }
            }
            Ok(())
        },
    )?;
    // 7. Table 1.
    let mut argv: Vec<String> = [
        "--model",
        &s(&model),
        "--graph",
        &s(&graph),
        "--sera-graph",
        &s(&graph6),
        "--mpnet",
        &s(&mpnet),
        "--methods",
        "sera,drrt,mpnet,omniscient",
        "--trials",
        &a.trials.to_string(),
        "--seed",
        &a.seed.to_string(),
        "--out",
        &s(&table),
    ]
    .map(String::from)
    .to_vec();
    argv.extend(threads.clone());
    st.run(
        "Table 1 (small)",
        &format!("bench table1 {}", argv.join(" ")),
        || crate::table1::run(&parse("table1", &argv)?),
    )?;
    // 8. Report: gather every stage's summaries and figures, then write the page once, with
    // the stage timings in it.
    let report = out.join("report.html");
    let (mut sections, replays) = st.run("report", &format!("(writes {})", s(&report)), || {
        report_parts(a, &episodes)
    })?;
    let mut lines = vec!["| stage | s |".to_string(), "|---|---|".to_string()];
    for (n, t) in &st.times {
        lines.push(format!("| {n} | {t:.1} |"));
    }
    sections[0].tables.push(lines.join("\n"));
    sera_plot::report::write(&report, "sera demo report", &sections, &replays)?;
    let total = st.t0.elapsed().as_secs_f64();
    std::fs::write(
        out.join("stages.json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "stages": st.times.iter().map(|(n, t)| serde_json::json!({"stage": n, "s": t})).collect::<Vec<_>>(),
            "total_s": total,
            "from_scratch": a.from_scratch,
        }))?,
    )?;
    println!(
        "\nsera demo: {} stages in {total:.1} s; open {}",
        st.times.len(),
        report.display()
    );
    Ok(())
}

/// Every stage's summaries and figures (the first section, "What ran", gets the stage
/// table), and the replays of the episodes, for `report.html`.
fn report_parts(
    a: &DemoArgs,
    episodes: &[(String, String, PathBuf)],
) -> Result<(Vec<sera_plot::report::Section>, Vec<serde_json::Value>)> {
    use sera_plot::report::Section;
    let out = &a.out;
    let scene = sera_scene::Scene::builtin("dual_manipulator_h")?;
    let mut sections = Vec::new();
    sections.push(Section {
        heading: "What ran".into(),
        paragraphs: vec![format!(
            "sera demo{} on the built-in scene (two ROBOTIS Manipulator-H arms across a shared table). Every stage is one of sera's subcommands; their output directories are beside this report in {}.",
            if a.from_scratch { " --from-scratch" } else { "" },
            out.display()
        )],
        tables: Vec::new(),
        figures: Vec::new(),
    });
    // Dataset.
    let meta = json(&out.join("data/meta.json")).unwrap_or_default();
    sections.push(Section {
        heading: "Dataset".into(),
        paragraphs: vec![format!(
            "{} rows of synchronous stochastic motion of both arms (seed {}), collision share {}.",
            meta["rows"], a.seed, meta["collision_ratio"]
        )],
        ..Section::default()
    });
    // Sensors.
    let plots_dir = out.join("sensors/sensors_plots");
    let mut figs: Vec<(String, PathBuf)> = std::fs::read_dir(&plots_dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "png"))
                .map(|p| {
                    (
                        p.file_stem()
                            .map(|s| s.to_string_lossy().replace('_', " "))
                            .unwrap_or_default(),
                        p,
                    )
                })
                .collect()
        })
        .unwrap_or_default();
    figs.sort();
    sections.push(Section {
        heading: "Sensor placement".into(),
        paragraphs: vec!["Collision points per link face, the paper's E[Px, Py] site per face, and the fewest sensors that cover most collision events (greedy coverage).".into()],
        figures: figs,
        ..Section::default()
    });
    // VAE.
    sections.push(Section {
        heading: "The manifold (VAE)".into(),
        paragraphs: vec!["Safe and colliding samples in the 2-D latent plane, and the decoded safe/colliding map.".into()],
        figures: ["latent.png", "latent_grid.png"]
            .iter()
            .map(|f| (f.to_string(), out.join("model").join(f)))
            .filter(|(_, p)| p.exists())
            .collect(),
        ..Section::default()
    });
    // Graph.
    let g = json(&out.join("graph/graph.json")).unwrap_or_default();
    sections.push(Section {
        heading: "Latent roadmap".into(),
        paragraphs: vec![format!(
            "{} nodes, {} edges, {} component(s), built in {} s.",
            g["nodes"], g["edges"], g["components"], g["build_s"]
        )],
        figures: ["graph.png", "path.png"]
            .iter()
            .map(|f| (f.to_string(), out.join("graph").join(f)))
            .filter(|(_, p)| p.exists())
            .collect(),
        ..Section::default()
    });
    let g6 = json(&out.join("graph-6d/graph.json")).unwrap_or_default();
    sections.push(Section {
        heading: "sera's roadmap (6-D manifold)".into(),
        paragraphs: vec![format!(
            "{} nodes, {} edges: {} samples of the prior of a VAE with a 6-D latent, decoded, the configurations labelled safe joined to their nearest neighbours in joint space. sera plans on it in Table 1; the paper's controller (and the episodes below, with their latent-plane figures) on the 2-D latent roadmap.",
            g6["nodes"], g6["edges"], g6["decoded"]["prior_samples"]
        )],
        ..Section::default()
    });
    // Episodes.
    let sites = sera_sensors::face_centre_sites(&scene, sera_scene::ADAPTIVE);
    let mut replays = Vec::new();
    let mut rows = vec![
        "| mode | arm_1 | success | collision | timeout | T s (successes) | replans/episode |"
            .to_string(),
        "|---|---|---|---|---|---|---|".to_string(),
    ];
    let mut figures = Vec::new();
    for (mode, b, dir) in episodes {
        let sm = json(&dir.join("summary.json")).unwrap_or_default();
        rows.push(format!(
            "| {mode} | {b} | {} | {} | {} | {:.1} | {:.1} |",
            sm["success"],
            sm["collision"],
            sm["timeout"],
            sm["total_s_mean_success"].as_f64().unwrap_or(0.0),
            sm["replans_per_episode"].as_f64().unwrap_or(0.0)
        ));
        let seed = a.seed;
        if let Ok(ep) = json(&dir.join(format!("episode_{seed}.json"))) {
            replays.push(sera_plot::report::replay_data(
                &scene,
                &sites,
                &ep,
                &format!("mode {mode}, arm_1 {b}, seed {seed}"),
            )?);
        }
        for f in ["latent", "clearance"] {
            let p = dir.join(format!("episode_{seed}_{f}.png"));
            if p.exists() {
                figures.push((format!("mode {mode}, arm_1 {b}: {f}"), p));
            }
        }
    }
    sections.push(Section {
        heading: "Closed-loop episodes (SERA)".into(),
        paragraphs: vec![format!("{} episode(s) per mode and arm_1 behaviour; arm_2 sees arm_1 only through its 42 sensors. The replay above plays the first of each.", a.episodes)],
        tables: vec![rows.join("\n")],
        figures,
    });
    // Table 1.
    let md = std::fs::read_to_string(out.join("table1/table1.md")).unwrap_or_default();
    sections.push(Section {
        heading: "Table 1 (small)".into(),
        paragraphs: vec![format!("SERA, Dynamic RRT* and MPNet on the same {} seed(s) per mode and behaviour, beside the omniscient bound (told arm_1's whole motion, it certifies each scripted and random scenario and gives its reference time T*); the paper's published numbers in their own rows. A small run: see `sera bench table1 --trials 100` for one with a few hundred episodes per cell.", a.trials)],
        tables: md
            .split("\n\n")
            .filter(|b| b.trim_start().starts_with('|'))
            .map(String::from)
            .collect(),
        figures: ["sr.png", "t.png", "t_star.png"]
            .iter()
            .map(|f| (f.to_string(), out.join("table1").join(f)))
            .filter(|(_, p)| p.exists())
            .collect(),
    });
    Ok((sections, replays))
}
