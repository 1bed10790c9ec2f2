//! A time-of-flight (infrared laser) range sensor: a wider field than the ultrasonic one,
//! faster and less noisy, with a longer blind zone. The defaults are a VL53L1X-class
//! sensor's datasheet figures: 25° field of view (27° full, 25° usable), 4 cm to 4 m,
//! 30 Hz, σ 5 mm. It reports the nearest surface in its field, like the ultrasonic model —
//! one file, the [`RangeSensor`] seam is all the rest of sera needs.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::sensor::{cone_bundle, RangeSensor};

/// Parameters of the time-of-flight sensor; `Default` = the datasheet's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TofModel {
    /// Full field of view (degrees), default 25.
    pub fov_deg: f64,
    /// Minimum range (m), default 0.04.
    pub min_range_m: f64,
    /// Maximum range (m), default 4.0.
    pub max_range_m: f64,
    /// Gaussian range noise (m), default 0.005.
    pub noise_sigma_m: f64,
    /// Time between readings (s), default 1/30.
    pub period_s: f64,
    /// Rays per ring of the sampling bundle (default 12).
    pub rays_per_ring: usize,
    /// Rings of the bundle, the outermost on the field's edge (default 4: the field is
    /// wider than the ultrasonic cone, so one ring more keeps the spacing).
    pub rings: usize,
}

impl Default for TofModel {
    fn default() -> Self {
        Self {
            fov_deg: 25.0,
            min_range_m: 0.04,
            max_range_m: 4.0,
            noise_sigma_m: 0.005,
            period_s: 1.0 / 30.0,
            rays_per_ring: 12,
            rings: 4,
        }
    }
}

impl RangeSensor for TofModel {
    fn kind(&self) -> &'static str {
        "tof"
    }
    fn period_s(&self) -> f64 {
        self.period_s
    }
    fn half_angle_rad(&self) -> f64 {
        0.5 * self.fov_deg.to_radians()
    }
    fn min_range_m(&self) -> f64 {
        self.min_range_m
    }
    fn max_range_m(&self) -> f64 {
        self.max_range_m
    }
    fn noise_sigma_m(&self) -> f64 {
        self.noise_sigma_m
    }
    fn bundle(&self) -> Vec<Vector3<f64>> {
        cone_bundle(self.half_angle_rad(), self.rings, self.rays_per_ring)
    }
    fn record(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(self).unwrap_or_default();
        if let Some(o) = v.as_object_mut() {
            o.insert("kind".into(), self.kind().into());
        }
        v
    }
}
