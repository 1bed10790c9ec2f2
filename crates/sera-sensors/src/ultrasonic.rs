//! The ultrasonic range sensor model (HC-SR04-like defaults from SPEC.md).
//!
//! A reading is the distance from the sensor origin to the nearest surface of another body
//! inside the sensor's cone (full angle `fov_deg` around its +x axis), if that distance is
//! within `[min_range_m, max_range_m]`.
//!
//! # How the nearest surface in the cone is found
//! For every candidate body (after a sphere-vs-cone cull) the body's exact closest point to
//! the sensor origin is computed (parry point projection). If it lies inside the cone it is
//! the exact answer for that body (the nearest point overall is also the nearest in the
//! cone). Otherwise the nearest point in the cone lies where the body enters the cone, and
//! a bundle of rays — the axis plus `rings` rings of `rays_per_ring` rays out to the cone's
//! edge — is cast against the exact shape; the nearest hit is the reading. The bundle's
//! angular spacing bounds the error of that second case; the analytic tests pin both.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::sensor::RangeSensor;

/// Parameters of the sensor model; `Default` = SPEC.md.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UltrasonicModel {
    /// Full cone angle (degrees), default 15.
    pub fov_deg: f64,
    /// Minimum range (m), default 0.02: nearer objects give no valid echo.
    pub min_range_m: f64,
    /// Maximum range (m), default 4.0.
    pub max_range_m: f64,
    /// Gaussian range noise (m), default 0.003.
    pub noise_sigma_m: f64,
    /// Time between readings (s), default 0.05.
    pub period_s: f64,
    /// Rays per ring of the bundle (default 12).
    pub rays_per_ring: usize,
    /// Rings of the bundle, the outermost on the cone's edge (default 3).
    pub rings: usize,
}

impl Default for UltrasonicModel {
    fn default() -> Self {
        Self {
            fov_deg: 15.0,
            min_range_m: 0.02,
            max_range_m: 4.0,
            noise_sigma_m: 0.003,
            period_s: 0.05,
            rays_per_ring: 12,
            rings: 3,
        }
    }
}

impl UltrasonicModel {
    /// Half of the cone angle (rad).
    pub fn half_angle_rad(&self) -> f64 {
        0.5 * self.fov_deg.to_radians()
    }
}

impl RangeSensor for UltrasonicModel {
    fn kind(&self) -> &'static str {
        "ultrasonic"
    }
    fn period_s(&self) -> f64 {
        self.period_s
    }
    fn half_angle_rad(&self) -> f64 {
        UltrasonicModel::half_angle_rad(self)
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
        crate::sensor::cone_bundle(self.half_angle_rad(), self.rings, self.rays_per_ring)
    }
    fn record(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or_default()
    }
}

/// Rotation taking +x to `dir` (helper for building sites from an axis).
pub fn rotation_from_x(dir: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), dir).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}
