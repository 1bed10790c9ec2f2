//! `sera replay`: an episode written by `sera run --out` as a self-contained HTML page with
//! its 3-D replay (the same page `sera demo` writes, for any run).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

/// `sera replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// Episode files (`episode_SEED.json` from `sera run --out DIR`).
    #[arg(long, required = true, num_args = 1..)]
    pub episode: Vec<PathBuf>,
    /// The page to write.
    #[arg(long, default_value = "replay.html")]
    pub out: PathBuf,
    /// Scene the episodes ran in.
    #[arg(long, default_value = "builtin:dual_manipulator_h")]
    pub scene: String,
    /// Sensors file the episodes used (default: one sensor per link face).
    #[arg(long)]
    pub sensors: Option<PathBuf>,
    /// Also write the (first) episode as a Rerun recording (needs the cargo feature `rerun`).
    #[arg(long)]
    pub rrd: Option<PathBuf>,
}

#[cfg(feature = "rerun")]
fn write_rrd(
    scene: &sera_scene::Scene,
    sites: &[sera_sensors::SensorSite],
    v: &serde_json::Value,
    rrd: &std::path::Path,
) -> Result<()> {
    crate::rerun_log::write_rrd(scene, sites, v, rrd)?;
    println!("Rerun recording -> {}", rrd.display());
    Ok(())
}

#[cfg(not(feature = "rerun"))]
fn write_rrd(
    _: &sera_scene::Scene,
    _: &[sera_sensors::SensorSite],
    _: &serde_json::Value,
    rrd: &std::path::Path,
) -> Result<()> {
    anyhow::bail!(
        "--rrd {}: this sera was built without Rerun support; rebuild with `cargo build --release --features rerun`",
        rrd.display()
    )
}

/// Runs `sera replay`.
pub fn run(a: &ReplayArgs) -> Result<()> {
    let scene =
        sera_scene::Scene::load(&a.scene).with_context(|| format!("loading scene {}", a.scene))?;
    let sites = sera_bench::load::sites(&scene, a.sensors.as_deref(), "faces")?;
    let mut replays = Vec::new();
    let mut rows = vec![
        "| episode | controller | outcome | T s | replans | min clearance m |".to_string(),
        "|---|---|---|---|---|---|".to_string(),
    ];
    for f in &a.episode {
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(f).with_context(|| format!("reading {}", f.display()))?,
        )
        .with_context(|| format!("parsing {}", f.display()))?;
        let name = f
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let r = &v["result"];
        // T has a wall-clock part (compute), kept beside the episode in its timing file.
        let timing: serde_json::Value = std::fs::read_to_string(f.with_extension("timing.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default();
        let total = &timing["result"]["total_s"];
        rows.push(format!(
            "| {name} | {} | {} | {} | {} | {} |",
            r["controller"].as_str().unwrap_or("?"),
            r["outcome"].as_str().unwrap_or("?"),
            if total.is_null() {
                "—".to_string()
            } else {
                total.to_string()
            },
            r["stats"]["replans"],
            r["min_clearance_m"]
        ));
        let title = format!(
            "{name}: mode {} arm_1 {}",
            v["scenario"]["mode"].as_str().unwrap_or("?"),
            v["scenario"]["behaviour"].as_str().unwrap_or("?")
        );
        replays.push(
            sera_plot::report::replay_data(&scene, &sites, &v, &title)
                .with_context(|| format!("{}", f.display()))?,
        );
        if let (Some(rrd), true) = (&a.rrd, replays.len() == 1) {
            write_rrd(&scene, &sites, &v, rrd)?;
        }
    }
    let section = sera_plot::report::Section {
        heading: "Episodes".into(),
        tables: vec![rows.join("\n")],
        ..Default::default()
    };
    sera_plot::report::write(&a.out, "sera replay", &[section], &replays)?;
    println!("{} episode(s) -> {}", replays.len(), a.out.display());
    Ok(())
}
