//! `sensors.json`, the file `sera place-sensors` writes: what `place_cmd` fills in and
//! `plots` draws (its own module, so that neither imports the other).

use sera_sensors::placement::PlacementSettings;
use sera_sensors::{SiteRecord, UltrasonicModel};
use serde::Serialize;

/// One method's result in the report.
#[derive(Debug, Serialize)]
pub struct MethodReport {
    /// Method name.
    pub method: String,
    /// Sensors, in the order they were chosen.
    pub sensors: Vec<SiteRecord>,
    /// Share of training events detected after 1, 2, … sensors.
    pub train_curve: Vec<f64>,
    /// Share of held-out events detected after 1, 2, … sensors.
    pub test_curve: Vec<f64>,
}

/// `sensors.json`.
#[derive(Debug, Serialize)]
pub struct PlacementReport {
    /// The dataset used.
    pub data: String,
    /// Sensor model parameters.
    pub model: UltrasonicModel,
    /// Placement settings.
    pub settings: PlacementSettings,
    /// Training / held-out event counts.
    pub events: [usize; 2],
    /// Contacts used for the paper's distributions.
    pub contacts: usize,
    /// The chosen sensors (greedy coverage): what the planner mounts.
    pub sensors: Vec<SiteRecord>,
    /// Greedy coverage, then the paper's method.
    pub methods: Vec<MethodReport>,
    /// Contacts per face (name, count, mean u, mean v).
    pub faces: Vec<(String, usize, f64, f64)>,
}
