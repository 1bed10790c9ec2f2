//! The demo's report page: every stage's summaries and figures, read back from the files
//! the stages wrote.

use std::path::{Path, PathBuf};

use sera_plot::report::Section;

use super::{DemoSettings, Layout};
use crate::error::Result;

/// A stage's JSON summary, when it was written.
fn json(path: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// Every stage's summaries and figures (the first section, "What ran", gets the stage
/// table), and the replays of the episodes, for `report.html`.
pub(super) fn parts(
    a: &DemoSettings,
    l: &Layout,
    episodes: &[(String, String, PathBuf)],
) -> Result<(Vec<Section>, Vec<serde_json::Value>)> {
    let out = &a.out;
    let scene = sera_scene::Scene::load(&a.scene)?;
    let mut sections = Vec::new();
    sections.push(Section {
        heading: "What ran".into(),
        paragraphs: vec![format!(
            "sera demo{}{} on {}. Every stage is one of sera's subcommands; their output directories are beside this report in {}.",
            if a.scene == super::BUILTIN { String::new() } else { format!(" --scene {}", a.scene) },
            if a.from_scratch { " --from-scratch" } else { "" },
            if a.scene == super::BUILTIN { "the built-in scene (two ROBOTIS Manipulator-H arms across a shared table)".to_owned() } else { format!("scene '{}' ({})", scene.name, scene.arms.iter().map(|x| format!("{}: {}, {} DoF", x.name, x.robot.name, x.robot.dof())).collect::<Vec<_>>().join("; ")) },
            out.display()
        )],
        tables: Vec::new(),
        figures: Vec::new(),
    });
    // Dataset.
    // The dataset stage wrote it: read it typed, so a missing field is an error, not "null".
    let meta = sera_dataset::run::read_meta(&l.data)?;
    sections.push(Section {
        heading: "Dataset".into(),
        paragraphs: vec![format!(
            "{} rows in {} motions of synchronous stochastic motion of both arms (seed {}); {:.1}% of the rows colliding.",
            meta.counts.rows, meta.counts.motions, meta.spec.seed, 100.0 * meta.collision_ratio
        )],
        ..Section::default()
    });
    // Sensors.
    let plots_dir = crate::place::plots_dir(&l.sensors);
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
            .map(|f| (f.to_string(), l.model.join(f)))
            .filter(|(_, p)| p.exists())
            .collect(),
        ..Section::default()
    });
    // Graph.
    let g = json(&l.graph.join("graph.json")).unwrap_or_default();
    sections.push(Section {
        heading: "Latent roadmap".into(),
        paragraphs: vec![format!(
            "{} nodes, {} edges, {} component(s), built in {} s.",
            g["nodes"], g["edges"], g["components"], g["build_s"]
        )],
        figures: ["graph.png", "path.png"]
            .iter()
            .map(|f| (f.to_string(), l.graph.join(f)))
            .filter(|(_, p)| p.exists())
            .collect(),
        ..Section::default()
    });
    let g6 = json(&l.graph6.join("graph.json")).unwrap_or_default();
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
        if let Some(ep) = json(&dir.join(format!("episode_{seed}.json"))) {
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
    let md = std::fs::read_to_string(l.table.join("table1.md")).unwrap_or_default();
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
            .map(|f| (f.to_string(), l.table.join(f)))
            .filter(|(_, p)| p.exists())
            .collect(),
    });
    Ok((sections, replays))
}
