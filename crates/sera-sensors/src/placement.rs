//! Sensor placement: the SERA paper's method (Algorithm block 1) and a coverage-optimal one.
//!
//! **Paper.** Every recorded contact point on arm_2 is expressed in its link's frame
//! (eq. 1) and tagged with the face of the link's cuboid it lies on. For the three longest
//! links and their four long faces, the contacts give a distribution over the face's two
//! planar coordinates; its mean `E[Px, Py]` is that face's sensor site, looking along the
//! face normal.
//!
//! **Coverage (ours).** What a sensor is for is to *hear arm_1 before it touches arm_2*.
//! A collision event is a motion's first colliding state; it is *detected* by a sensor when,
//! in some recorded state between `window_s` and `min_lead_s` before the contact, the
//! sensor's noise-free echo from arm_1 is within `detection_range_m`. Candidates are a
//! `grid × grid` lattice of sites on every face of every link, each looking along the normal
//! or tilted by `tilt_deg` towards the four in-plane directions. Greedy maximum coverage
//! then picks, one at a time, the candidate detecting the most events not yet detected,
//! until `target_share` of the events is detected (or `max_sensors`). Greedy is within
//! 1 − 1/e of the optimum for any sensor count, and both methods are scored on held-out
//! events.

use nalgebra::Point3;
use rayon::prelude::*;
use sera_robot::LinkId;
use sera_scene::{QueryContext, Scene};
use serde::{Deserialize, Serialize};

use crate::sensor::RangeSensor;
use crate::sensor::{Echo, TargetFilter};
use crate::site::{link_faces, Face, SensorSite};

/// Settings of the coverage method; `Default` = sera's values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlacementSettings {
    /// An echo from arm_1 nearer than this counts as a detection (m), default 0.40.
    pub detection_range_m: f64,
    /// Detections later than this before contact are too late to react (s), default 0.10.
    pub min_lead_s: f64,
    /// How long before contact a detection may be (s), default 0.50.
    pub window_s: f64,
    /// Sites per face edge (grid × grid per face), default 3.
    pub grid: usize,
    /// Tilt of the four tilted axes per site (deg), default 20; 0 = normal only.
    pub tilt_deg: f64,
    /// Stop when this share of the training events is detected, default 0.90.
    pub target_share: f64,
    /// Never choose more sensors than this, default 12 (the paper's count).
    pub max_sensors: usize,
}

impl PlacementSettings {
    /// Checks every field's range.
    ///
    /// # Errors
    /// [`crate::SensorError::Setting`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), crate::SensorError> {
        let bad = |field, value: String, allowed| {
            Err(crate::SensorError::Setting {
                field,
                value,
                allowed,
            })
        };
        let d = self.detection_range_m;
        if !(d.is_finite() && d > 0.0 && d <= 10.0) {
            return bad("detection_range", d.to_string(), "in (0, 10] m");
        }
        let (lead, window) = (self.min_lead_s, self.window_s);
        if !(lead.is_finite() && lead >= 0.0) {
            return bad("min_lead_s", lead.to_string(), "finite and >= 0 s");
        }
        if !(window.is_finite() && window > lead && window <= 60.0) {
            return bad(
                "window_s",
                window.to_string(),
                "above min_lead_s and at most 60 s",
            );
        }
        if !(1..=20).contains(&self.grid) {
            return bad("grid", self.grid.to_string(), "1 to 20 sites per face edge");
        }
        let t = self.tilt_deg;
        if !(t.is_finite() && (0.0..90.0).contains(&t)) {
            return bad("tilt_deg", t.to_string(), "in [0, 90) degrees");
        }
        let s = self.target_share;
        if !(s.is_finite() && s > 0.0 && s <= 1.0) {
            return bad("target_share", s.to_string(), "in (0, 1]");
        }
        if self.max_sensors == 0 {
            return bad("max_sensors", "0".into(), "at least 1");
        }
        Ok(())
    }
}

impl Default for PlacementSettings {
    fn default() -> Self {
        Self {
            detection_range_m: 0.40,
            min_lead_s: 0.10,
            window_s: 0.50,
            grid: 3,
            tilt_deg: 20.0,
            target_share: 0.90,
            max_sensors: 12,
        }
    }
}

/// A recorded contact point on the sensing arm, in its link's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkContact {
    /// The link.
    pub link: LinkId,
    /// The point in the link frame (paper eq. 1).
    pub point_in_link: Point3<f64>,
}

/// A collision event: the states of both arms shortly before a contact.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionEvent {
    /// The contact.
    pub contact: LinkContact,
    /// `(q1, q2)` at the recorded states inside the detection window (oldest first).
    pub window: Vec<(Vec<f64>, Vec<f64>)>,
}

/// Contacts tagged with the face they lie on.
#[derive(Debug, Clone)]
pub struct FaceContacts {
    /// The face.
    pub face: Face,
    /// Planar coordinates `(u, v)` of every contact on it.
    pub uv: Vec<(f64, f64)>,
}

/// Tags contacts of `arm` with the cuboid faces they lie on (the face where the point is
/// relatively farthest out of the box centre). Every face of `arm` is listed, in
/// [`link_faces`] order, possibly with no contacts.
pub fn tag_faces(scene: &Scene, arm: usize, contacts: &[LinkContact]) -> Vec<FaceContacts> {
    let mut faces: Vec<FaceContacts> = link_faces(scene, arm)
        .into_iter()
        .map(|face| FaceContacts {
            face,
            uv: Vec::new(),
        })
        .collect();
    for c in contacts {
        let Some(first) = faces.iter().position(|f| f.face.link == c.link) else {
            continue;
        };
        let face = &faces[first].face;
        let p_box = face.link_from_box.inverse_transform_point(&c.point_in_link);
        let (axis, positive) = Face::classify(&face.half_extents, &p_box);
        if let Some(f) = faces
            .iter_mut()
            .find(|f| f.face.link == c.link && f.face.axis == axis && f.face.positive == positive)
        {
            let uv = f.face.uv_of(&c.point_in_link);
            f.uv.push(uv);
        }
    }
    faces
}

/// The paper's sites: for the `links` longest links of `arm` (by the longest side of their
/// cuboid), the four faces parallel to that side, each with its site at the mean of its
/// contacts' planar coordinates (the face centre when it has none), looking along the
/// normal. Returned with the faces, most contacts first.
pub fn paper_sites(
    scene: &Scene,
    arm: usize,
    tagged: &[FaceContacts],
    links: usize,
) -> Vec<(SensorSite, usize)> {
    let mut by_length: Vec<(LinkId, f64, usize)> = Vec::new();
    for f in tagged {
        let (axis, len) = (0..3)
            .map(|i| (i, f.face.half_extents[i]))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        if !by_length.iter().any(|(l, ..)| *l == f.face.link) {
            by_length.push((f.face.link, len, axis));
        }
    }
    by_length.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut out: Vec<(SensorSite, usize)> = Vec::new();
    for &(link, _, long_axis) in by_length.iter().take(links) {
        for f in tagged
            .iter()
            .filter(|f| f.face.link == link && f.face.axis != long_axis)
        {
            let n = f.uv.len();
            let (u, v) = if n == 0 {
                (0.0, 0.0)
            } else {
                let (su, sv) = f.uv.iter().fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
                (su / n as f64, sv / n as f64)
            };
            out.push((
                SensorSite {
                    name: format!("{}@({u:.3},{v:.3})", f.face.name(scene)),
                    arm,
                    link,
                    link_from_sensor: f.face.site(u, v, 0.0, 0.0),
                },
                n,
            ));
        }
    }
    out.sort_by_key(|s| std::cmp::Reverse(s.1));
    out
}

/// Candidate sites of the coverage method on every face of `arm`.
pub fn candidates(scene: &Scene, arm: usize, s: &PlacementSettings) -> Vec<SensorSite> {
    let g = s.grid.max(1);
    let t = s.tilt_deg.to_radians();
    let tilts: Vec<(f64, f64)> = if t == 0.0 {
        vec![(0.0, 0.0)]
    } else {
        vec![(0.0, 0.0), (t, 0.0), (-t, 0.0), (0.0, t), (0.0, -t)]
    };
    let mut out = Vec::new();
    for face in link_faces(scene, arm) {
        let (hu, hv) = face.half_size_uv();
        for i in 0..g {
            for j in 0..g {
                // Cell centres of a g x g grid on the face.
                let u = -hu + hu * (2 * i + 1) as f64 / g as f64;
                let v = -hv + hv * (2 * j + 1) as f64 / g as f64;
                for &(tu, tv) in &tilts {
                    out.push(SensorSite {
                        name: format!(
                            "{}@({u:.3},{v:.3})tilt({:.0},{:.0})",
                            face.name(scene),
                            tu.to_degrees(),
                            tv.to_degrees()
                        ),
                        arm,
                        link: face.link,
                        link_from_sensor: face.site(u, v, tu, tv),
                    });
                }
            }
        }
    }
    out
}

/// `detected[c][e]`: does site `c` detect event `e`? (Parallel over events.)
/// `progress(events_done, events)` is called from worker threads.
pub fn coverage_matrix(
    scene: &Scene,
    model: &dyn RangeSensor,
    sites: &[SensorSite],
    events: &[CollisionEvent],
    s: &PlacementSettings,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<Vec<bool>> {
    let bundle = model.bundle();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let per_event: Vec<Vec<bool>> = events
        .par_iter()
        .map_init(
            || QueryContext::new(scene),
            |ctx, e| {
                let mut hit = vec![false; sites.len()];
                for (q1, q2) in &e.window {
                    ctx.set_configuration(&[q1, q2]);
                    for (c, site) in sites.iter().enumerate() {
                        if hit[c] {
                            continue;
                        }
                        if let Echo::Range(r) =
                            model.echo(ctx, site, TargetFilter::OTHER_ARMS, &bundle)
                        {
                            hit[c] = r <= s.detection_range_m;
                        }
                    }
                }
                let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                progress(d, events.len());
                hit
            },
        )
        .collect();
    (0..sites.len())
        .map(|c| per_event.iter().map(|h| h[c]).collect())
        .collect()
}

/// Greedy maximum coverage on `detected` (candidate × event). Returns the chosen candidate
/// indices in order and the share of events detected after each pick.
pub fn greedy(
    detected: &[Vec<bool>],
    target_share: f64,
    max_sensors: usize,
) -> (Vec<usize>, Vec<f64>) {
    let n_events = detected.first().map_or(0, Vec::len);
    let mut covered = vec![false; n_events];
    let (mut chosen, mut curve) = (Vec::new(), Vec::new());
    let mut count = 0usize;
    while chosen.len() < max_sensors
        && n_events > 0
        && (count as f64) < target_share * n_events as f64
    {
        let best = detected
            .iter()
            .enumerate()
            .filter(|(c, _)| !chosen.contains(c))
            .map(|(c, row)| {
                (
                    c,
                    row.iter()
                        .zip(&covered)
                        .filter(|(d, cov)| **d && !**cov)
                        .count(),
                )
            })
            .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)));
        let Some((c, gain)) = best else { break };
        if gain == 0 {
            break;
        }
        for (cov, &d) in covered.iter_mut().zip(&detected[c]) {
            *cov |= d;
        }
        count += gain;
        chosen.push(c);
        curve.push(count as f64 / n_events as f64);
    }
    (chosen, curve)
}

/// Share of events detected by the first 1, 2, … sites of `order` (rows of `detected`).
pub fn curve(detected: &[Vec<bool>], order: &[usize]) -> Vec<f64> {
    let n = detected.first().map_or(0, Vec::len);
    let mut covered = vec![false; n];
    order
        .iter()
        .map(|&c| {
            for (cov, &d) in covered.iter_mut().zip(&detected[c]) {
                *cov |= d;
            }
            if n == 0 {
                0.0
            } else {
                covered.iter().filter(|&&x| x).count() as f64 / n as f64
            }
        })
        .collect()
}
