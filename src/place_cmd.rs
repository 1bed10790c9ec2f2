//! `sera place-sensors`: sensor sites from a dataset, by the paper's method and by greedy
//! coverage, compared on held-out collision events.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use sera_dataset::io::read_table;
use sera_dataset::run::read_meta;
use sera_scene::Scene;
use sera_sensors::placement::{FaceContacts, PlacementSettings};
use sera_sensors::SensorSite;

use sera_sensors::SensorsFile;

/// `sera place-sensors`.
#[derive(Debug, Args)]
pub struct PlaceArgs {
    /// Dataset directory (from `sera generate`).
    #[arg(long)]
    data: PathBuf,
    /// Output sensors file (JSON); the report and plots go beside it.
    #[arg(long, default_value = "sensors.json")]
    out: PathBuf,
    /// Share of the training events the chosen sensors must detect.
    #[arg(long, default_value_t = PlacementSettings::default().target_share)]
    target_share: f64,
    /// Most sensors to choose.
    #[arg(long, default_value_t = PlacementSettings::default().max_sensors)]
    max_sensors: usize,
    /// Detection range for an arm_1 echo (m).
    #[arg(long, default_value_t = PlacementSettings::default().detection_range_m)]
    detection_range: f64,
    /// Candidate sites per face edge.
    #[arg(long, default_value_t = PlacementSettings::default().grid)]
    grid: usize,
    /// Use at most this many collision events (spread evenly over the dataset); 0 = all.
    #[arg(long, default_value_t = 4000)]
    max_events: usize,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

fn thin<T: Clone>(v: &[T], max: usize) -> Vec<T> {
    if max == 0 || v.len() <= max {
        return v.to_vec();
    }
    (0..max).map(|i| v[i * v.len() / max].clone()).collect()
}

/// Runs the placement and writes the outputs.
pub fn run(a: &PlaceArgs) -> Result<()> {
    let meta =
        read_meta(&a.data).with_context(|| format!("reading dataset {}", a.data.display()))?;
    if !meta.complete {
        bail!("dataset {} is not complete", a.data.display());
    }
    let scene =
        Scene::load(&meta.scene).with_context(|| format!("loading scene {}", meta.scene))?;
    let table = read_table(&a.data.join(&meta.file), meta.file_format, &meta.columns)
        .with_context(|| format!("reading {}", a.data.join(&meta.file).display()))?;
    let settings = PlacementSettings {
        target_share: a.target_share,
        max_sensors: a.max_sensors,
        detection_range_m: a.detection_range,
        grid: a.grid,
        ..PlacementSettings::default()
    };
    let ev = sera_dataset::collision_events(&scene, &table, &settings)
        .with_context(|| format!("dataset {}", a.data.display()))?;
    let (train, test) = (
        thin(&ev.train, a.max_events),
        thin(&ev.test, a.max_events / 4),
    );
    if train.is_empty() || test.is_empty() {
        bail!("the dataset has too few collision events ({} training, {} held-out): generate more samples", train.len(), test.len());
    }
    eprintln!(
        "{} training and {} held-out collision events, {} training contacts",
        train.len(),
        test.len(),
        ev.train_contacts.len()
    );
    eprintln!("scoring candidate sites and the paper's sites …");
    let progress = crate::dataset_cmd::Progress::new("events scored");
    let mut placed = sera_sensors::place(
        &scene,
        sera_scene::ADAPTIVE,
        &ev.train_contacts,
        &train,
        &test,
        &settings,
        &|d, t| progress.update(d as u64, t as u64),
    );
    progress.finish();
    placed.file.data = a.data.display().to_string();
    let report = placed.file.clone();
    write_outputs(
        &scene,
        a,
        &report,
        &placed.tagged,
        &placed.paper,
        &placed.chosen,
    )?;
    print_summary(&report);
    Ok(())
}

fn print_summary(r: &SensorsFile) {
    println!(
        "collision events: {} training, {} held-out",
        r.events[0], r.events[1]
    );
    for m in &r.methods {
        let last = |v: &[f64]| v.last().copied().unwrap_or(0.0) * 100.0;
        println!(
            "{:<48} {:>2} sensors: detects {:5.1}% of training, {:5.1}% of held-out events",
            m.method,
            m.sensors.len(),
            last(&m.train_curve),
            last(&m.test_curve)
        );
        let curve: Vec<String> = m
            .test_curve
            .iter()
            .map(|v| format!("{:.0}", v * 100.0))
            .collect();
        println!(
            "  held-out coverage after 1..n sensors (%): {}",
            curve.join(" ")
        );
    }
}

fn write_outputs(
    scene: &Scene,
    a: &PlaceArgs,
    report: &SensorsFile,
    tagged: &[FaceContacts],
    paper: &[SensorSite],
    chosen: &[SensorSite],
) -> Result<()> {
    report.write(&a.out)?;
    println!("sensors: {}", a.out.display());
    if a.no_plots {
        return Ok(());
    }
    let dir = plots_dir(&a.out);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let files = sera_plot::placement::placement(scene, &dir, report, tagged, paper, chosen)?;
    println!("plots: {} files in {}", files, dir.display());
    Ok(())
}

/// `sensors.json` → `sensors_plots/`.
pub fn plots_dir(out: &Path) -> PathBuf {
    let stem = out
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("sensors");
    out.with_file_name(format!("{stem}_plots"))
}
