//! `sera place-sensors`: sensor sites from a dataset, by the paper's method and by greedy
//! coverage, compared on held-out collision events.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use sera_pipeline::place::{place_sensors, PlaceRequest};
use sera_pipeline::Terminal;
use sera_sensors::placement::PlacementSettings;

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

/// Runs the placement and writes the outputs.
pub fn run(a: &PlaceArgs) -> Result<()> {
    let req = PlaceRequest {
        data: a.data.clone(),
        out: a.out.clone(),
        settings: PlacementSettings {
            target_share: a.target_share,
            max_sensors: a.max_sensors,
            detection_range_m: a.detection_range,
            grid: a.grid,
            ..PlacementSettings::default()
        },
        max_events: a.max_events,
        plots: !a.no_plots,
    };
    println!("{}", place_sensors(&req, &Terminal::default())?);
    Ok(())
}
