//! `sensors.json`, the file `sera place-sensors` writes and every sensed command reads:
//! the chosen sensors (what arm_2 mounts), the sensor model, the placement settings and
//! the coverage each method reached — one typed reader and writer.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::SensorError;
use crate::placement::PlacementSettings;
use crate::site::{SensorSite, SiteRecord};
use crate::ultrasonic::UltrasonicModel;
use sera_scene::Scene;

/// One placement method's result.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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

/// `sensors.json`. Only `sensors` is needed to read one (a hand-written file may hold
/// nothing else); the rest records how the placement was made.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorsFile {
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

impl SensorsFile {
    /// Reads `path`.
    ///
    /// # Errors
    /// [`SensorError::Io`], [`SensorError::Json`] (with line and column), or
    /// [`SensorError::NoSensors`].
    pub fn read(path: &Path) -> Result<Self, SensorError> {
        let text = std::fs::read_to_string(path).map_err(|source| SensorError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let file: Self = serde_json::from_str(&text).map_err(|source| SensorError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        if file.sensors.is_empty() {
            return Err(SensorError::NoSensors {
                path: path.to_path_buf(),
            });
        }
        Ok(file)
    }

    /// Writes `path` (pretty JSON) through a temporary file beside it, renamed into place:
    /// an interrupted write never leaves a partial `sensors.json`.
    ///
    /// # Errors
    /// [`SensorError::Io`].
    pub fn write(&self, path: &Path) -> Result<(), SensorError> {
        let io = |source| SensorError::Io {
            path: path.to_path_buf(),
            source,
        };
        let text = serde_json::to_string_pretty(self).map_err(|e| io(std::io::Error::other(e)))?;
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, text).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// The chosen sensors as sites of `scene`.
    ///
    /// # Errors
    /// A sensor whose arm or link is not in the scene, or whose pose is not finite.
    pub fn sites(&self, scene: &Scene) -> Result<Vec<SensorSite>, SensorError> {
        self.sensors
            .iter()
            .map(|r| SensorSite::from_record(scene, r))
            .collect()
    }
}
