//! A multi-zone time-of-flight sensor (VL53L8CX-class): one package that ranges a square
//! field in a grid of zones, each zone its own nearest-surface reading. The figures are the
//! datasheet's (ST DS14161): 65° diagonal square field, 4 × 4 or 8 × 8 zones, up to 4 m,
//! frames up to 60 Hz; the range noise is not on the datasheet's first page and is taken
//! as the single-zone time-of-flight model's 5 mm (an assumption, said so in its record).
//!
//! sera models one zone as one cone ([`crate::RangeSensor`] is a cone): a package becomes
//! `zones × zones` sites on the same mount, each turned toward its zone's centre, read by a
//! [`TofModel`] whose cone circumscribes one zone (so that the zones cover the whole field,
//! slightly overlapping at their corners). Everything else in sera — the array, perception,
//! the estimator — reads zones as it reads sensors.

use nalgebra::{UnitQuaternion, Vector3};

use crate::site::SensorSite;
use crate::tof::TofModel;

/// The datasheet's diagonal field of view (degrees).
pub const DIAGONAL_FOV_DEG: f64 = 65.0;
/// Its frame rate at 4 × 4 zones (Hz).
pub const FRAME_HZ: f64 = 60.0;

/// The side of the square field (degrees) whose diagonal is [`DIAGONAL_FOV_DEG`].
pub fn side_fov_deg() -> f64 {
    let half_diag = (0.5 * DIAGONAL_FOV_DEG).to_radians();
    2.0 * (half_diag.tan() / std::f64::consts::SQRT_2)
        .atan()
        .to_degrees()
}

/// The cone model of one zone of a `zones × zones` package: the full angle of the cone
/// around one zone's square (its diagonal), 2 cm to 4 m, the frame rate.
pub fn zone_model(zones: usize) -> TofModel {
    let n = zones.max(1) as f64;
    // The field is a square on a plane in front of the sensor: zones are equal in tan.
    let half_side_tan = (0.5 * side_fov_deg()).to_radians().tan();
    let zone_half_tan = half_side_tan / n;
    let half_diag = (zone_half_tan * std::f64::consts::SQRT_2).atan();
    TofModel {
        fov_deg: 2.0 * half_diag.to_degrees(),
        min_range_m: 0.02,
        max_range_m: 4.0,
        noise_sigma_m: 0.005,
        period_s: 1.0 / FRAME_HZ,
        ..TofModel::default()
    }
}

/// Every site of `sites` as a `zones × zones` package: per site, one site per zone on the
/// same mount, its +x axis toward the zone's centre (named `SITE/zIJ`).
pub fn zone_sites(sites: &[SensorSite], zones: usize) -> Vec<SensorSite> {
    let n = zones.max(1);
    let half_side_tan = (0.5 * side_fov_deg()).to_radians().tan();
    let mut out = Vec::with_capacity(sites.len() * n * n);
    for s in sites {
        for i in 0..n {
            for j in 0..n {
                let ty = half_side_tan * (2.0 * (i as f64 + 0.5) / n as f64 - 1.0);
                let tz = half_side_tan * (2.0 * (j as f64 + 0.5) / n as f64 - 1.0);
                let d = Vector3::new(1.0, ty, tz).normalize();
                let turn = UnitQuaternion::rotation_between(&Vector3::x(), &d)
                    .unwrap_or_else(UnitQuaternion::identity);
                let mut z = s.clone();
                z.name = format!("{}/z{i}{j}", s.name);
                z.link_from_sensor.rotation = s.link_from_sensor.rotation * turn;
                out.push(z);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensor::RangeSensor;
    use nalgebra::{Isometry3, Vector3};
    use sera_robot::LinkId;

    fn site() -> SensorSite {
        SensorSite {
            name: "s".into(),
            arm: 1,
            link: LinkId(0),
            link_from_sensor: Isometry3::identity(),
        }
    }

    #[test]
    fn a_square_field_of_65_degrees_diagonal_is_48_5_degrees_a_side() {
        // tan(24.26°) · √2 = tan(32.5°).
        assert!((side_fov_deg() - 48.52).abs() < 0.05, "{}", side_fov_deg());
    }

    /// The zones' axes lie in the field, symmetric about the sensor's axis, and their
    /// cones together cover the field: every direction of the square is inside some zone's
    /// cone.
    #[test]
    fn the_zones_cover_the_square_field() {
        let n = 4;
        let zones = zone_sites(&[site()], n);
        assert_eq!(zones.len(), 16);
        let axes: Vec<Vector3<f64>> = zones
            .iter()
            .map(|z| z.link_from_sensor.rotation * Vector3::x())
            .collect();
        let mean: Vector3<f64> = axes.iter().sum::<Vector3<f64>>() / 16.0;
        assert!((mean.normalize() - Vector3::x()).norm() < 1e-12);
        let cos_half = zone_model(n).half_angle_rad().cos();
        let half_tan = (0.5 * side_fov_deg()).to_radians().tan();
        for a in 0..=40 {
            for b in 0..=40 {
                let d = Vector3::new(
                    1.0,
                    half_tan * (a as f64 / 20.0 - 1.0),
                    half_tan * (b as f64 / 20.0 - 1.0),
                )
                .normalize();
                assert!(
                    axes.iter().any(|x| x.dot(&d) >= cos_half - 1e-12),
                    "direction {d:?} is in no zone"
                );
            }
        }
        // And no zone reaches far outside the field: its cone is about a zone's diagonal.
        assert!(zone_model(n).fov_deg < 20.0 && zone_model(n).fov_deg > 12.0);
    }
}
