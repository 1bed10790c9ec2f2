//! Sensor sites: poses on the planar faces of the links' collision cuboids.
//!
//! The SERA paper treats every link as a cuboid and places proximity sensors on its faces.
//! A [`Face`] is one of the six faces of a link's box; a point on it has two planar
//! coordinates `(u, v)` along the box's other two axes, measured from the face centre. A
//! [`SensorSite`] is a pose in the link frame whose +x axis (the ROS range-sensor
//! convention) is the boresight, normally the face's outward normal.

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use sera_robot::LinkId;
use sera_scene::{Owner, Scene};
use serde::{Deserialize, Serialize};

use crate::error::SensorError;

/// One face of a link's collision cuboid.
#[derive(Debug, Clone, PartialEq)]
pub struct Face {
    /// Arm index in the scene.
    pub arm: usize,
    /// The link.
    pub link: LinkId,
    /// Index of the body in `scene.bodies` (a cuboid, or a hull with its box).
    pub body: usize,
    /// Box axis of the normal (0 = x, 1 = y, 2 = z of the box frame).
    pub axis: usize,
    /// `true` for the face at `+half_extent`, `false` for `-half_extent`.
    pub positive: bool,
    /// The box's half extents.
    pub half_extents: Vector3<f64>,
    /// The box frame in the link frame.
    pub link_from_box: Isometry3<f64>,
}

impl Face {
    /// `arm_2/link3/+x` style name.
    pub fn name(&self, scene: &Scene) -> String {
        let owner = scene.owner_ref(Owner::Arm {
            arm: self.arm,
            link: self.link,
        });
        format!(
            "{owner}/{}{}",
            if self.positive { '+' } else { '-' },
            ['x', 'y', 'z'][self.axis]
        )
    }

    /// The two in-plane box axes `(u, v)`, in cyclic order after the normal axis.
    pub fn planar_axes(&self) -> (usize, usize) {
        ((self.axis + 1) % 3, (self.axis + 2) % 3)
    }

    /// Half sizes of the face along `u` and `v`.
    pub fn half_size_uv(&self) -> (f64, f64) {
        let (u, v) = self.planar_axes();
        (self.half_extents[u], self.half_extents[v])
    }

    /// Area of the face (m²).
    pub fn area(&self) -> f64 {
        let (hu, hv) = self.half_size_uv();
        4.0 * hu * hv
    }

    /// Outward normal in the link frame.
    pub fn normal_in_link(&self) -> Vector3<f64> {
        let mut n = Vector3::zeros();
        n[self.axis] = if self.positive { 1.0 } else { -1.0 };
        self.link_from_box.rotation * n
    }

    /// The point `(u, v)` of the face, in the link frame.
    pub fn point_in_link(&self, u: f64, v: f64) -> Point3<f64> {
        let (ua, va) = self.planar_axes();
        let mut p = Point3::origin();
        p[self.axis] = if self.positive {
            self.half_extents[self.axis]
        } else {
            -self.half_extents[self.axis]
        };
        p[ua] = u;
        p[va] = v;
        self.link_from_box * p
    }

    /// Planar coordinates `(u, v)` of a link-frame point projected on this face's plane.
    pub fn uv_of(&self, point_in_link: &Point3<f64>) -> (f64, f64) {
        let p = self.link_from_box.inverse_transform_point(point_in_link);
        let (ua, va) = self.planar_axes();
        (p[ua], p[va])
    }

    /// A sensor pose at `(u, v)` looking along the outward normal, tilted by `tilt_u` and
    /// `tilt_v` radians towards the face's `+u` and `+v` directions.
    pub fn site(&self, u: f64, v: f64, tilt_u: f64, tilt_v: f64) -> Isometry3<f64> {
        let (ua, va) = self.planar_axes();
        let mut eu = Vector3::zeros();
        eu[ua] = 1.0;
        let mut ev = Vector3::zeros();
        ev[va] = 1.0;
        let n_box = {
            let mut n = Vector3::zeros();
            n[self.axis] = if self.positive { 1.0 } else { -1.0 };
            n
        };
        let dir = (n_box + eu * tilt_u.tan() + ev * tilt_v.tan()).normalize();
        // x = boresight, y/z completed by a right-handed frame with y ≈ the face's u axis.
        let y = (eu - dir * dir.dot(&eu)).normalize();
        let z = dir.cross(&y);
        let rot_box = Rotation3::from_basis_unchecked(&[dir, y, z]);
        let origin = self.point_in_link(u, v);
        Isometry3::from_parts(
            Translation3::from(origin.coords),
            self.link_from_box.rotation * UnitQuaternion::from_rotation_matrix(&rot_box),
        )
    }

    /// The face of the box that a box-frame point lies on (or nearest to): the axis where
    /// the point is relatively farthest out.
    pub fn classify(half_extents: &Vector3<f64>, point_in_box: &Point3<f64>) -> (usize, bool) {
        let r = point_in_box.coords.component_div(half_extents);
        let axis = r.iamax();
        (axis, r[axis] >= 0.0)
    }
}

/// Every face of the box of every body of `arm`'s links: a cuboid's own faces, or those of
/// the oriented box around a mesh hull (a sensor then sits on that box's face, at most the
/// box's gap off the mesh, like a sensor on a bracket). Other shapes have none.
pub fn link_faces(scene: &Scene, arm: usize) -> Vec<Face> {
    let mut out = Vec::new();
    for (i, b) in scene.bodies.iter().enumerate() {
        let (Owner::Arm { arm: a, link }, Some((link_from_box, half))) = (b.owner, &b.face_box)
        else {
            continue;
        };
        if a != arm {
            continue;
        }
        for axis in 0..3 {
            for positive in [true, false] {
                out.push(Face {
                    arm,
                    link,
                    body: i,
                    axis,
                    positive,
                    half_extents: *half,
                    link_from_box: *link_from_box,
                });
            }
        }
    }
    out
}

/// One sensor at the centre of every face of `arm`'s link cuboids, looking along the face
/// normal: the default full set (42 sensors on a Manipulator-H).
pub fn face_centre_sites(scene: &Scene, arm: usize) -> Vec<SensorSite> {
    link_faces(scene, arm)
        .iter()
        .map(|f| SensorSite {
            name: f.name(scene),
            arm,
            link: f.link,
            link_from_sensor: f.site(0.0, 0.0, 0.0, 0.0),
        })
        .collect()
}

/// A mounted sensor: a pose in a link frame; +x is the boresight.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorSite {
    /// A name for reports (`arm_2/link3/+x@(0.010,-0.020)`).
    pub name: String,
    /// Arm index.
    pub arm: usize,
    /// The link it is mounted on.
    pub link: LinkId,
    /// The sensor frame in the link frame.
    pub link_from_sensor: Isometry3<f64>,
}

/// The serialisable form of a site (`sensors.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteRecord {
    /// Report name.
    pub name: String,
    /// Arm name.
    pub arm: String,
    /// Link name.
    pub link: String,
    /// Sensor origin in the link frame (m).
    pub xyz: [f64; 3],
    /// Sensor orientation in the link frame, quaternion x, y, z, w.
    pub xyzw: [f64; 4],
    /// Boresight (+x of the sensor) in the link frame.
    pub axis: [f64; 3],
}

impl SensorSite {
    /// The record for `sensors.json`.
    pub fn record(&self, scene: &Scene) -> SiteRecord {
        let t = self.link_from_sensor.translation.vector;
        let mut q = self.link_from_sensor.rotation.into_inner().coords;
        if q.w < 0.0 {
            q = -q;
        }
        let axis = self.link_from_sensor.rotation * Vector3::x();
        let arm = &scene.arms[self.arm];
        SiteRecord {
            name: self.name.clone(),
            arm: arm.name.clone(),
            link: arm.robot.links[self.link.0].name.clone(),
            xyz: [t.x, t.y, t.z],
            xyzw: [q.x, q.y, q.z, q.w],
            axis: [axis.x, axis.y, axis.z],
        }
    }

    /// Rebuilds a site from its record.
    ///
    /// # Errors
    /// [`SensorError`] naming the sensor and its unknown arm or link, or its bad pose.
    pub fn from_record(scene: &Scene, r: &SiteRecord) -> Result<Self, SensorError> {
        let arm = scene
            .arms
            .iter()
            .position(|a| a.name == r.arm)
            .ok_or_else(|| SensorError::UnknownArm {
                sensor: r.name.clone(),
                arm: r.arm.clone(),
                arms: scene
                    .arms
                    .iter()
                    .map(|a| a.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        let link =
            scene.arms[arm]
                .robot
                .link_id(&r.link)
                .map_err(|source| SensorError::UnknownLink {
                    sensor: r.name.clone(),
                    source: Box::new(source),
                })?;
        let q = nalgebra::Quaternion::new(r.xyzw[3], r.xyzw[0], r.xyzw[1], r.xyzw[2]);
        if !(q.norm() > 0.5 && r.xyz.iter().chain(&r.xyzw).all(|v| v.is_finite())) {
            return Err(SensorError::BadPose {
                sensor: r.name.clone(),
                xyz: r.xyz,
                xyzw: r.xyzw,
            });
        }
        Ok(Self {
            name: r.name.clone(),
            arm,
            link,
            link_from_sensor: Isometry3::from_parts(
                Translation3::new(r.xyz[0], r.xyz[1], r.xyz[2]),
                UnitQuaternion::from_quaternion(q),
            ),
        })
    }
}
