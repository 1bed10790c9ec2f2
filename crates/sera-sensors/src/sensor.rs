//! The seam between a range sensor and everything that reads one: [`RangeSensor`] says
//! what a sensor measures (the nearest surface in its field of view, within its range
//! limits), how often, and how uncertain a reading is; the separation model, perception,
//! the sensor array and sensor placement see sensors only through it. The ultrasonic model
//! ([`crate::UltrasonicModel`], the paper's) and a time-of-flight model
//! ([`crate::TofModel`]) implement it; a new sensor is one more implementation.
//!
//! Both shipped sensors measure a cone; [`nearest_in_cone`] is that measurement on the exact
//! geometry, shared by them (see [`crate::ultrasonic`] for how it is found).

use std::sync::Arc;

use nalgebra::{Point3, Unit, Vector3};
use parry3d_f64::query::Ray;
use sera_scene::{Owner, QueryContext};

use serde::{Deserialize, Serialize};

use crate::site::SensorSite;

/// Which bodies a sensor can hear.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TargetFilter {
    /// Links of the arm carrying the sensor (its own link is never a target).
    pub own_arm: bool,
    /// Links of other arms.
    pub other_arms: bool,
    /// Static boxes (the table).
    pub statics: bool,
}

impl TargetFilter {
    /// Everything but the sensor's own link: what a real sensor hears.
    pub const ALL: Self = Self {
        own_arm: true,
        other_arms: true,
        statics: true,
    };
    /// Only the other arms: "does the sensor see arm_1?".
    pub const OTHER_ARMS: Self = Self {
        own_arm: false,
        other_arms: true,
        statics: false,
    };
}

/// The noise-free geometric answer of a sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Echo {
    /// Nearest surface in the cone at this range (m).
    Range(f64),
    /// Nothing within `max_range_m` in the cone.
    NoEcho,
    /// Something is nearer than `min_range_m` (inside the blind zone).
    BelowMinRange,
}

/// A range sensor: what it measures and with what timing and uncertainty. Faults
/// (dropouts, stuck readings, noise bursts) are the [`crate::SensorArray`]'s, the same for
/// every kind of sensor.
pub trait RangeSensor: std::fmt::Debug + Send + Sync {
    /// The kind of sensor (`"ultrasonic"`, `"tof"`), for records.
    fn kind(&self) -> &'static str;
    /// Time between readings (s).
    fn period_s(&self) -> f64;
    /// Half of the field of view (rad): the cone around the sensor's +x axis.
    fn half_angle_rad(&self) -> f64;
    /// Nearer surfaces give no valid range (m).
    fn min_range_m(&self) -> f64;
    /// Farther surfaces give no echo (m).
    fn max_range_m(&self) -> f64;
    /// Standard deviation of the range noise (m).
    fn noise_sigma_m(&self) -> f64;
    /// `Z_d`, the position uncertainty of a point read at range `r` (m): three sigmas of
    /// range noise and the cone's half width there (the echo may come from anywhere in the
    /// field).
    fn uncertainty_m(&self, r: f64) -> f64 {
        3.0 * self.noise_sigma_m() + r * self.half_angle_rad().tan()
    }
    /// Directions (sensor frame, unit, +x first) the field is sampled with where the exact
    /// nearest point lies outside it; computed once by a caller and passed to
    /// [`RangeSensor::echo_body`].
    fn bundle(&self) -> Vec<Vector3<f64>>;
    /// The geometric (noise-free) echo of `site` at the context's current configuration
    /// and the scene body that returned it (ground truth, never for a controller). By
    /// default the nearest surface in the cone ([`nearest_in_cone`]): a sensor that
    /// measures otherwise (a strongest return, an average over the field) overrides it.
    fn echo_body(
        &self,
        ctx: &QueryContext,
        site: &SensorSite,
        filter: TargetFilter,
        bundle: &[Vector3<f64>],
    ) -> (Echo, Option<usize>) {
        nearest_in_cone(
            ctx,
            site,
            filter,
            bundle,
            self.half_angle_rad(),
            self.min_range_m(),
            self.max_range_m(),
        )
    }
    /// [`RangeSensor::echo_body`] without the body.
    fn echo(
        &self,
        ctx: &QueryContext,
        site: &SensorSite,
        filter: TargetFilter,
        bundle: &[Vector3<f64>],
    ) -> Echo {
        self.echo_body(ctx, site, filter, bundle).0
    }
    /// The sensor's parameters as JSON (for configuration records).
    fn record(&self) -> serde_json::Value;
}

/// A sensor model shared by the array, perception and the controllers.
pub type Sensor = Arc<dyn RangeSensor>;

/// The axis and `rings` rings of `rays_per_ring` directions out to the edge of a cone of
/// half angle `half_angle_rad` (odd rings turned half a step).
pub fn cone_bundle(half_angle_rad: f64, rings: usize, rays_per_ring: usize) -> Vec<Vector3<f64>> {
    let mut dirs = vec![Vector3::x()];
    for ring in 1..=rings {
        let theta = half_angle_rad * ring as f64 / rings as f64;
        let n = rays_per_ring.max(1);
        for k in 0..n {
            let phi = std::f64::consts::TAU * (k as f64 + 0.5 * (ring % 2) as f64) / n as f64;
            dirs.push(Vector3::new(
                theta.cos(),
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
            ));
        }
    }
    dirs
}

/// The nearest surface of the bodies `filter` selects inside the cone of `site` (half
/// angle `half_angle_rad`), within `[min_range_m, max_range_m]`, and the body it is on:
/// exact when the body's closest point to the apex is in the cone, else the nearest hit of
/// the `bundle`'s rays.
pub fn nearest_in_cone(
    ctx: &QueryContext,
    site: &SensorSite,
    filter: TargetFilter,
    bundle: &[Vector3<f64>],
    half_angle_rad: f64,
    min_range_m: f64,
    max_range_m: f64,
) -> (Echo, Option<usize>) {
    let scene = ctx.scene();
    let world_from_sensor = ctx.link_poses(site.arm)[site.link.0] * site.link_from_sensor;
    let apex = Point3::from(world_from_sensor.translation.vector);
    let axis: Unit<Vector3<f64>> = Unit::new_normalize(world_from_sensor.rotation * Vector3::x());
    let alpha = half_angle_rad;
    let cos_alpha = alpha.cos();
    let mut best = f64::INFINITY;
    let mut best_body = None;
    for (i, body) in scene.bodies.iter().enumerate() {
        let keep = match body.owner {
            Owner::Arm { arm, link } if arm == site.arm => filter.own_arm && link != site.link,
            Owner::Arm { .. } => filter.other_arms,
            Owner::Static { .. } => filter.statics,
        };
        if !keep {
            continue;
        }
        let pose = ctx.body_pose(i);
        // Cull: the body's bounding sphere must reach into the cone and the range.
        let c = pose * body.sphere_center;
        let to_c = c - apex;
        let dist_c = to_c.norm();
        let r = body.sphere_radius;
        if dist_c - r > max_range_m.min(best) {
            continue;
        }
        if dist_c > r {
            let angle = (to_c.dot(&axis) / dist_c).clamp(-1.0, 1.0).acos();
            if angle - (r / dist_c).asin() > alpha {
                continue;
            }
        }
        let proj = body.shape.project_point(pose, &apex, true);
        if proj.is_inside {
            return (Echo::BelowMinRange, Some(i));
        }
        let to_p = proj.point - apex;
        let d = to_p.norm();
        if d >= best {
            continue;
        }
        if d > 0.0 && to_p.dot(&axis) >= d * cos_alpha {
            best = d;
            best_body = Some(i);
            continue;
        }
        // The bundle's rays that miss the bounding sphere, or enter it beyond what is already
        // nearer, miss the body too: only the others are cast (the same answer, cheaper —
        // the cast is most of what a cone costs).
        // (Tested in the sensor's frame, where the bundle is; the margin holds the rounding.)
        let reach_r = r * (1.0 + 1e-9) + 1e-9;
        let c_s = world_from_sensor.rotation.inverse_transform_vector(&to_c);
        let to_c2 = dist_c * dist_c;
        let local_apex = pose.inverse_transform_point(&apex);
        for dir in bundle {
            let along = c_s.dot(dir);
            let off2 = to_c2 - along * along;
            if off2 > reach_r * reach_r {
                continue;
            }
            let limit = max_range_m.min(best);
            if along - (reach_r * reach_r - off2).max(0.0).sqrt() > limit + 1e-9 {
                continue;
            }
            // `cast_ray` in the body's frame, its origin moved there once per body.
            let ray = Ray::new(
                local_apex,
                pose.inverse_transform_vector(&(world_from_sensor.rotation * dir)),
            );
            if let Some(toi) = body.shape.cast_local_ray(&ray, limit, true) {
                if toi < best {
                    best = toi;
                    best_body = Some(i);
                }
            }
        }
    }
    if best < min_range_m {
        (Echo::BelowMinRange, best_body)
    } else if best <= max_range_m {
        (Echo::Range(best), best_body)
    } else {
        (Echo::NoEcho, None)
    }
}
