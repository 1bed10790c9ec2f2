//! What the steps after the dataset read from it: the VAE's training rows (the paper's
//! 13-D samples: both arms' joints and the flag) and the collision events sensor placement
//! is scored on. Columns are found by name, so a table from any two-arm scene works.

use nalgebra::Point3;
use sera_scene::{Scene, ADAPTIVE, OTHER};
use sera_sensors::placement::{CollisionEvent, LinkContact, PlacementSettings};

use crate::error::{DatasetError, Result};
use crate::table::Table;

/// A dataset as the VAE trains on it.
#[derive(Debug, Clone, PartialEq)]
pub struct VaeRows {
    /// Row-major `joints…, flag` (flag 1 safe, 0 collided), `f32`.
    pub rows: Vec<f32>,
    /// The joint columns, in order (`arm_1_joint1`, …).
    pub names: Vec<String>,
    /// Joints per arm.
    pub arms: Vec<usize>,
}

fn missing(column: &str, what: &str) -> DatasetError {
    DatasetError::Column {
        column: column.into(),
        message: format!("missing or not {what}"),
    }
}

/// The joint column names of `scene`'s arms (`{arm}_{joint}`), arm by arm.
pub fn joint_columns(scene: &Scene) -> Vec<String> {
    scene
        .arms
        .iter()
        .flat_map(|a| {
            a.robot
                .dof_names()
                .into_iter()
                .map(move |j| format!("{}_{j}", a.name))
        })
        .collect()
}

/// The VAE's rows of `table` (generated in `scene`): at most `max_rows` (0 = all), evenly
/// spaced when capped so that every part of the dataset is represented.
///
/// # Errors
/// [`DatasetError::Column`] naming a joint column or `flag` the table lacks.
pub fn vae_rows(table: &Table, scene: &Scene, max_rows: usize) -> Result<VaeRows> {
    let names = joint_columns(scene);
    let arms = scene.arms.iter().map(|a| a.robot.dof()).collect();
    let cols: Vec<&[f64]> = names
        .iter()
        .map(|n| table.f64s(n).ok_or_else(|| missing(n, "float64")))
        .collect::<Result<_>>()?;
    let flag = table.i32s("flag").ok_or_else(|| missing("flag", "int32"))?;
    let rows = table.rows();
    let take: Vec<usize> = if max_rows > 0 && rows > max_rows {
        (0..max_rows).map(|i| i * rows / max_rows).collect()
    } else {
        (0..rows).collect()
    };
    let mut out = Vec::with_capacity(take.len() * (names.len() + 1));
    for r in take {
        out.extend(cols.iter().map(|c| c[r] as f32));
        out.push(flag[r] as f32);
    }
    Ok(VaeRows {
        rows: out,
        names,
        arms,
    })
}

/// Collision events and contacts of a dataset, split into training and held-out parts.
#[derive(Debug, Clone, Default)]
pub struct Events {
    /// Contacts (all colliding rows) of training motions.
    pub train_contacts: Vec<LinkContact>,
    /// First contact of each colliding training motion.
    pub train: Vec<CollisionEvent>,
    /// The same for held-out motions (every fifth motion).
    pub test: Vec<CollisionEvent>,
}

/// The collision events of `table` (generated in `scene`): each motion's first colliding
/// row is a contact on the adaptive arm, the rows `min_lead_s`..`window_s` before it are its
/// detection window. Every fifth motion (in file order) is held out.
///
/// # Errors
/// [`DatasetError::Column`] naming a missing column or a contact link the arm lacks.
pub fn collision_events(scene: &Scene, t: &Table, s: &PlacementSettings) -> Result<Events> {
    let get = |n: &str| t.f64s(n).ok_or_else(|| missing(n, "float64"));
    let motion = t.i64s("motion").ok_or_else(|| missing("motion", "int64"))?;
    let flag = t.i32s("flag").ok_or_else(|| missing("flag", "int32"))?;
    let time = get("t_s")?;
    let link = t
        .strs("contact_link")
        .ok_or_else(|| missing("contact_link", "text"))?;
    let (px, py, pz) = (
        get("contact_link_x")?,
        get("contact_link_y")?,
        get("contact_link_z")?,
    );
    let joint_cols: Vec<Vec<&[f64]>> = scene
        .arms
        .iter()
        .map(|a| {
            a.robot
                .dof_names()
                .iter()
                .map(|j| get(&format!("{}_{j}", a.name)))
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<_>>()?;
    let adaptive = &scene.arms[ADAPTIVE].robot;
    let contact = |r: usize| -> Result<LinkContact> {
        Ok(LinkContact {
            link: adaptive
                .link_id(&link[r])
                .map_err(|e| DatasetError::Column {
                    column: "contact_link".into(),
                    message: format!("row {r}: '{}': {e}", link[r]),
                })?,
            point_in_link: Point3::new(px[r], py[r], pz[r]),
        })
    };
    let q = |arm: usize, r: usize| -> Vec<f64> { joint_cols[arm].iter().map(|c| c[r]).collect() };
    let mut ev = Events::default();
    let mut start = 0;
    let mut index = 0usize;
    while start < t.rows() {
        let mut end = start;
        while end < t.rows() && motion[end] == motion[start] {
            end += 1;
        }
        let held_out = index % 5 == 4;
        if !held_out {
            for r in (start..end).filter(|&r| flag[r] == 0) {
                ev.train_contacts.push(contact(r)?);
            }
        }
        if let Some(c) = (start..end).find(|&r| flag[r] == 0) {
            let tc = time[c];
            let window = (start..c)
                .filter(|&r| {
                    time[r] >= tc - s.window_s - 1e-9 && time[r] <= tc - s.min_lead_s + 1e-9
                })
                .map(|r| (q(OTHER, r), q(ADAPTIVE, r)))
                .collect();
            let e = CollisionEvent {
                contact: contact(c)?,
                window,
            };
            if held_out {
                ev.test.push(e);
            } else {
                ev.train.push(e);
            }
        }
        start = end;
        index += 1;
    }
    Ok(ev)
}
