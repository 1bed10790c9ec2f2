//! `sera replay --rrd FILE` (cargo feature `rerun`): an episode as a Rerun recording — every
//! link box of both arms and the table at every logged instant on the `sim_time` timeline,
//! each sensor's ray (its boresight, as long as the echo's range when it echoed), arm_2's
//! target, and the true clearance as a time series — to open in the Rerun viewer.

use std::path::Path;

use anyhow::{Context, Result};
use sera_scene::{Owner, QueryContext, Scene};
use sera_sensors::SensorSite;

/// Writes the episode (`{"scenario", "result"}` as `sera run --out` writes it) to `path`.
///
/// # Errors
/// A trace row that does not fit the scene, or the recording not written.
pub fn write_rrd(
    scene: &Scene,
    sites: &[SensorSite],
    episode: &serde_json::Value,
    path: &Path,
) -> Result<()> {
    let rec = rerun::RecordingStreamBuilder::new("sera")
        .save(path)
        .with_context(|| format!("creating {}", path.display()))?;
    let trace = sera_plot::report::episode_trace(scene, episode)?;
    let bodies: Vec<(usize, String, [u8; 3], [f32; 3])> = scene
        .bodies
        .iter()
        .enumerate()
        .filter_map(|(i, b)| {
            let (name, rgb) = match b.owner {
                Owner::Arm { arm, link } => (
                    format!(
                        "world/{}/{}",
                        scene.arms[arm].name, scene.arms[arm].robot.links[link.0].name
                    ),
                    if arm == 0 {
                        [230, 85, 13]
                    } else {
                        [49, 130, 189]
                    },
                ),
                Owner::Static { index } => (
                    format!("world/{}", scene.statics[index].name),
                    [170, 170, 170],
                ),
            };
            b.cuboid.map(|c| {
                let h = c.half_extents;
                (i, name, rgb, [h.x as f32, h.y as f32, h.z as f32])
            })
        })
        .collect();
    let mut ctx = QueryContext::new(scene);
    for sera_plot::report::TraceFrame { row, q1, q2 } in &trace.frames {
        ctx.set_configuration(&[q1, q2]);
        rec.set_duration_secs("sim_time", row["t"].as_f64().unwrap_or(0.0));
        for (i, name, rgb, half) in &bodies {
            let p = ctx.body_pose(*i);
            let t = p.translation.vector;
            let r = p.rotation;
            rec.log(
                name.as_str(),
                &rerun::Boxes3D::from_centers_and_half_sizes(
                    [(t.x as f32, t.y as f32, t.z as f32)],
                    [(half[0], half[1], half[2])],
                )
                .with_quaternions([rerun::Quaternion::from_xyzw([
                    r.i as f32, r.j as f32, r.k as f32, r.w as f32,
                ])])
                .with_colors([rerun::Color::from_rgb(rgb[0], rgb[1], rgb[2])]),
            )?;
        }
        let lit: Vec<usize> = row["lit"]
            .as_array()
            .map(|v| {
                v.iter()
                    .filter_map(|x| x.as_u64().map(|x| x as usize))
                    .collect()
            })
            .unwrap_or_default();
        let (mut origins, mut vectors, mut colors) = (Vec::new(), Vec::new(), Vec::new());
        for (s, site) in sites.iter().enumerate() {
            let p = ctx.link_poses(site.arm)[site.link.0] * site.link_from_sensor;
            let o = p.translation.vector;
            let axis = p.rotation * nalgebra::Vector3::x();
            let on = lit.contains(&s);
            let len = if on { 0.15 } else { 0.04 };
            origins.push((o.x as f32, o.y as f32, o.z as f32));
            vectors.push((
                (axis.x * len) as f32,
                (axis.y * len) as f32,
                (axis.z * len) as f32,
            ));
            colors.push(if on {
                rerun::Color::from_rgb(255, 215, 0)
            } else {
                rerun::Color::from_rgb(70, 70, 70)
            });
        }
        rec.log(
            "world/sensors",
            &rerun::Arrows3D::from_vectors(vectors)
                .with_origins(origins)
                .with_colors(colors),
        )?;
        if let Some(x) = trace.target(row) {
            rec.log(
                "world/target",
                &rerun::Points3D::new([(x[0] as f32, x[1] as f32, x[2] as f32)])
                    .with_radii([0.015])
                    .with_colors([rerun::Color::from_rgb(44, 160, 44)]),
            )?;
        }
        if let Some(c) = row["clearance_m"].as_f64() {
            rec.log("clearance_m", &rerun::Scalars::single(c))?;
        }
    }
    rec.flush_blocking();
    Ok(())
}
