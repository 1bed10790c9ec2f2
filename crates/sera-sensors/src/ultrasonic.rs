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

use nalgebra::{Point3, Unit, UnitQuaternion, Vector3};
use parry3d_f64::query::Ray;
use sera_scene::{Owner, QueryContext};
use serde::{Deserialize, Serialize};

use crate::site::SensorSite;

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

impl UltrasonicModel {
    /// Half of the cone angle (rad).
    pub fn half_angle_rad(&self) -> f64 {
        0.5 * self.fov_deg.to_radians()
    }

    /// Unit ray directions of the bundle in the sensor frame (+x first).
    pub fn bundle(&self) -> Vec<Vector3<f64>> {
        let mut dirs = vec![Vector3::x()];
        let alpha = self.half_angle_rad();
        for ring in 1..=self.rings {
            let theta = alpha * ring as f64 / self.rings as f64;
            let n = self.rays_per_ring.max(1);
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

    /// The geometric (noise-free) echo of `site` at the context's current configuration
    /// (call `ctx.set_configuration` first), hearing the bodies selected by `filter`.
    pub fn echo(
        &self,
        ctx: &QueryContext,
        site: &SensorSite,
        filter: TargetFilter,
        bundle: &[Vector3<f64>],
    ) -> Echo {
        self.echo_body(ctx, site, filter, bundle).0
    }

    /// [`UltrasonicModel::echo`] and the index of the scene body that returned it (the
    /// nearest one in the cone; `None` for no echo). Ground truth for the simulator's
    /// reports — which part of the other arm was heard — never for a controller.
    pub fn echo_body(
        &self,
        ctx: &QueryContext,
        site: &SensorSite,
        filter: TargetFilter,
        bundle: &[Vector3<f64>],
    ) -> (Echo, Option<usize>) {
        let scene = ctx.scene();
        let world_from_sensor = ctx.link_poses(site.arm)[site.link.0] * site.link_from_sensor;
        let apex = Point3::from(world_from_sensor.translation.vector);
        let axis: Unit<Vector3<f64>> =
            Unit::new_normalize(world_from_sensor.rotation * Vector3::x());
        let alpha = self.half_angle_rad();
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
            if dist_c - r > self.max_range_m.min(best) {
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
            for dir in bundle {
                let ray = Ray::new(apex, world_from_sensor.rotation * dir);
                if let Some(toi) = body
                    .shape
                    .cast_ray(pose, &ray, self.max_range_m.min(best), true)
                {
                    if toi < best {
                        best = toi;
                        best_body = Some(i);
                    }
                }
            }
        }
        if best < self.min_range_m {
            (Echo::BelowMinRange, best_body)
        } else if best <= self.max_range_m {
            (Echo::Range(best), best_body)
        } else {
            (Echo::NoEcho, None)
        }
    }
}

/// Rotation taking +x to `dir` (helper for building sites from an axis).
pub fn rotation_from_x(dir: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), dir).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}
