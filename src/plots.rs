//! PNG figures (plotters): sensor-placement face plots and coverage curves.
//!
//! Text needs a TrueType font; sera uses the system's DejaVu Sans (Debian package
//! `fonts-dejavu-core`) or the file named by `SERA_FONT`.

use std::path::Path;

use anyhow::{anyhow, bail, Result};
use plotters::prelude::*;
use sera_bench::plots::Chart2d;
use sera_scene::Scene;
use sera_sensors::placement::FaceContacts;
use sera_sensors::SensorSite;

use sera_sensors::SensorsFile;

/// Registers a font for plot text once per process (shared with `sera-bench`'s figures).
pub fn ensure_font() -> Result<()> {
    Ok(sera_bench::plots::ensure_font()?)
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing a plot: {e}")
}

fn histogram(values: impl Iterator<Item = f64>, lo: f64, hi: f64, bins: usize) -> Vec<usize> {
    let mut h = vec![0; bins];
    for v in values {
        let k = (((v - lo) / (hi - lo)) * bins as f64).floor();
        if k >= 0.0 {
            h[(k as usize).min(bins - 1)] += 1;
        }
    }
    h
}

/// One face: the contact scatter in the face's planar coordinates with marginal histograms,
/// the paper's site (mean, red cross) and the greedy sensors on the face (blue triangles).
fn face_plot(
    path: &Path,
    title: &str,
    f: &FaceContacts,
    paper: &[(f64, f64)],
    greedy: &[(f64, f64)],
) -> Result<()> {
    let (hu, hv) = f.face.half_size_uv();
    let root = BitMapBackend::new(path, (900, 860)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, bottom) = root.split_vertically(180);
    let (top_left, top_right) = top.split_horizontally(700);
    let (main, right) = bottom.split_horizontally(700);
    let bins = 24;
    let hu_counts = histogram(f.uv.iter().map(|p| p.0), -hu, hu, bins);
    let hv_counts = histogram(f.uv.iter().map(|p| p.1), -hv, hv, bins);
    let max_u = *hu_counts.iter().max().unwrap_or(&1).max(&1) as f64;
    let max_v = *hv_counts.iter().max().unwrap_or(&1).max(&1) as f64;

    let mut hist_u = ChartBuilder::on(&top_left)
        .margin_left(10)
        .margin_right(10)
        .margin_top(30)
        .y_label_area_size(60)
        .caption(title, ("sans-serif", 20))
        .build_cartesian_2d(-hu..hu, 0.0..max_u * 1.05)
        .map_err(err)?;
    hist_u
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc("contacts")
        .draw()
        .map_err(err)?;
    let wu = 2.0 * hu / bins as f64;
    hist_u
        .draw_series(hu_counts.iter().enumerate().map(|(i, &c)| {
            let x0 = -hu + wu * i as f64;
            Rectangle::new([(x0, 0.0), (x0 + wu, c as f64)], BLUE.mix(0.5).filled())
        }))
        .map_err(err)?;
    top_right
        .draw(&Text::new(
            format!("{} contacts", f.uv.len()),
            (10, 80),
            ("sans-serif", 18),
        ))
        .map_err(err)?;

    let mut scatter = ChartBuilder::on(&main)
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(-hu..hu, -hv..hv)
        .map_err(err)?;
    scatter
        .configure_mesh()
        .x_desc("u on the face (m, link box frame)")
        .y_desc("v on the face (m)")
        .draw()
        .map_err(err)?;
    scatter
        .draw_series(
            f.uv.iter()
                .map(|&(u, v)| Circle::new((u, v), 2, BLUE.mix(0.25).filled())),
        )
        .map_err(err)?;
    scatter
        .draw_series(
            greedy
                .iter()
                .map(|&(u, v)| TriangleMarker::new((u, v), 9, GREEN.mix(0.9).filled())),
        )
        .map_err(err)?
        .label("greedy coverage sensor")
        .legend(|(x, y)| TriangleMarker::new((x, y), 6, GREEN.filled()));
    scatter
        .draw_series(
            paper
                .iter()
                .map(|&(u, v)| Cross::new((u, v), 10, RED.stroke_width(3))),
        )
        .map_err(err)?
        .label("paper site E[Px, Py]")
        .legend(|(x, y)| Cross::new((x, y), 6, RED.stroke_width(2)));
    scatter
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(err)?;

    let mut hist_v = ChartBuilder::on(&right)
        .margin(10)
        .margin_bottom(55)
        .x_label_area_size(30)
        .build_cartesian_2d(0.0..max_v * 1.05, -hv..hv)
        .map_err(err)?;
    hist_v
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(0)
        .x_labels(3)
        .draw()
        .map_err(err)?;
    let wv = 2.0 * hv / bins as f64;
    hist_v
        .draw_series(hv_counts.iter().enumerate().map(|(i, &c)| {
            let y0 = -hv + wv * i as f64;
            Rectangle::new([(0.0, y0), (c as f64, y0 + wv)], BLUE.mix(0.5).filled())
        }))
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Coverage (share of held-out and training events detected) against the number of sensors.
fn coverage_plot(path: &Path, report: &SensorsFile) -> Result<()> {
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let n = report
        .methods
        .iter()
        .map(|m| m.test_curve.len().max(m.train_curve.len()))
        .max()
        .unwrap_or(1)
        .max(1);
    let mut chart = ChartBuilder::on(&root)
        .margin(15)
        .caption(
            "Collisions detected before contact vs number of sensors",
            ("sans-serif", 22),
        )
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0usize..n + 1, 0.0..100.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("sensors")
        .y_desc("events detected (%)")
        .draw()
        .map_err(err)?;
    for (m, colour) in report.methods.iter().zip([GREEN, RED]) {
        let pts = |v: &[f64]| -> Vec<(usize, f64)> {
            std::iter::once((0, 0.0))
                .chain(v.iter().enumerate().map(|(i, s)| (i + 1, s * 100.0)))
                .collect()
        };
        chart
            .draw_series(LineSeries::new(pts(&m.test_curve), colour.stroke_width(3)))
            .map_err(err)?
            .label(format!("{} — held-out", m.method))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
        chart
            .draw_series(
                pts(&m.test_curve)
                    .into_iter()
                    .map(|p| Circle::new(p, 4, colour.filled())),
            )
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                pts(&m.train_curve),
                colour.mix(0.5).stroke_width(1),
            ))
            .map_err(err)?
            .label(format!("{} — training", m.method))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.mix(0.5)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Writes the placement figures into `dir`; returns how many files were written.
pub fn placement(
    scene: &Scene,
    dir: &Path,
    report: &SensorsFile,
    tagged: &[FaceContacts],
    paper: &[SensorSite],
    chosen: &[SensorSite],
) -> Result<usize> {
    ensure_font()?;
    let mut files = 0;
    coverage_plot(&dir.join("coverage.png"), report)?;
    files += 1;
    for f in tagged {
        let on_face = |sites: &[SensorSite]| -> Vec<(f64, f64)> {
            sites
                .iter()
                .filter(|s| s.link == f.face.link)
                .filter_map(|s| {
                    let p = nalgebra::Point3::from(s.link_from_sensor.translation.vector);
                    let pb = f.face.link_from_box.inverse_transform_point(&p);
                    let (axis, positive) = sera_sensors::Face::classify(&f.face.half_extents, &pb);
                    (axis == f.face.axis && positive == f.face.positive).then(|| f.face.uv_of(&p))
                })
                .collect()
        };
        let (p, g) = (on_face(paper), on_face(chosen));
        if p.is_empty() && g.is_empty() {
            continue; // only the faces that carry a sensor of either method
        }
        let name = f.face.name(scene);
        let file = dir.join(format!(
            "face_{}.png",
            name.replace('+', "p").replace('-', "m").replace('/', "_")
        ));
        face_plot(
            &file,
            &format!("{name}: collision points and sensor sites"),
            f,
            &p,
            &g,
        )?;
        files += 1;
    }
    if files == 0 {
        bail!("nothing to plot");
    }
    Ok(files)
}

fn hull_path(h: &[[f64; 2]]) -> Vec<(f64, f64)> {
    h.iter().chain(h.first()).map(|p| (p[0], p[1])).collect()
}

/// `latent.png` (held-out latent means, safe green / colliding red, both convex hulls) and
/// `latent_grid.png` (the decoder's label over a grid of the latent box).
pub fn latent(
    dir: &Path,
    report: &sera_vae::eval::EvalReport,
    data: &sera_vae::eval::EvalData,
) -> Result<()> {
    ensure_font()?;
    let [x0, x1, y0, y1] = report.latent_box;
    let (x0, x1, y0, y1) = (x0 as f32, x1 as f32, y0 as f32, y1 as f32);
    let hs = hull_path(&report.hulls.safe);
    let hc = hull_path(&report.hulls.colliding);
    let to32 = |v: &[(f64, f64)]| {
        v.iter()
            .map(|&(a, b)| (a as f32, b as f32))
            .collect::<Vec<_>>()
    };
    {
        let path = dir.join("latent.png");
        let root = BitMapBackend::new(&path, (900, 850)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut c = ChartBuilder::on(&root)
            .margin(15)
            .caption(
                format!(
                    "Latent means of held-out samples: hull overlap {:.1}% of safe, {:.1}% of colliding",
                    100.0 * report.hulls.overlap_share_of_safe,
                    100.0 * report.hulls.overlap_share_of_colliding
                ),
                ("sans-serif", 18),
            )
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        c.configure_mesh()
            .x_desc("z1")
            .y_desc("z2")
            .draw()
            .map_err(err)?;
        let step = (data.latent.len() / 20_000).max(1);
        for (want, colour) in [(true, GREEN), (false, RED)] {
            c.draw_series(
                data.latent
                    .iter()
                    .zip(&data.safe)
                    .step_by(step)
                    .filter(|(_, s)| **s == want)
                    .map(|(p, _)| {
                        Circle::new((p[0] as f32, p[1] as f32), 2, colour.mix(0.35).filled())
                    }),
            )
            .map_err(err)?
            .label(if want {
                "safe (I_F = 1)"
            } else {
                "colliding (I_F = 0)"
            })
            .legend(move |(x, y)| Circle::new((x, y), 4, colour.filled()));
        }
        c.draw_series(std::iter::once(PathElement::new(
            to32(&hs),
            GREEN.stroke_width(3),
        )))
        .map_err(err)?
        .label("safe hull")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREEN.stroke_width(3)));
        c.draw_series(std::iter::once(PathElement::new(
            to32(&hc),
            RED.stroke_width(3),
        )))
        .map_err(err)?
        .label("colliding hull")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(3)));
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    {
        let path = dir.join("latent_grid.png");
        let root = BitMapBackend::new(&path, (900, 850)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut c = ChartBuilder::on(&root)
            .margin(15)
            .caption(
                format!(
                    "Decoded latent grid: {:.1}% of points classified safe (green)",
                    100.0 * report.grid_safe_share
                ),
                ("sans-serif", 18),
            )
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        c.configure_mesh()
            .x_desc("z1")
            .y_desc("z2")
            .draw()
            .map_err(err)?;
        let g = report.grid;
        let (dx, dy) = ((x1 - x0) / (g - 1) as f32, (y1 - y0) / (g - 1) as f32);
        c.draw_series((0..g * g).map(|k| {
            let (ix, iy) = (k % g, k / g);
            let (x, y) = (x0 + dx * ix as f32, y0 + dy * iy as f32);
            let p = data.grid_safe_prob[k];
            let colour = if p > 0.5 {
                RGBColor(120, 200, 120)
            } else {
                RGBColor(230, 120, 120)
            };
            Rectangle::new(
                [(x - dx / 2.0, y - dy / 2.0), (x + dx / 2.0, y + dy / 2.0)],
                colour.filled(),
            )
        }))
        .map_err(err)?;
        c.draw_series(std::iter::once(PathElement::new(
            to32(&hs),
            GREEN.stroke_width(2),
        )))
        .map_err(err)?;
        c.draw_series(std::iter::once(PathElement::new(
            to32(&hc),
            RED.stroke_width(2),
        )))
        .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(())
}

/// The decoder's probability that a sample is safe on a `g × g` grid over `latent_box`
/// (the layout of [`sera_vae::eval::latent_grid`]).
fn decoded_safe(vae: &sera_vae::Vae, latent_box: [f64; 4], g: usize) -> Vec<f32> {
    let z = sera_vae::eval::latent_grid(latent_box, g, vae.config.latent);
    let (mut j, mut p) = (vec![0f32; g * g * vae.config.joints], vec![0f32; g * g]);
    vae.decode_batch(&z, &mut j, &mut p, &mut sera_vae::Scratch::default());
    p
}

/// A chart over the latent box (axes z1, z2) with the decoded map `p` (a square grid from
/// [`decoded_safe`]) drawn as cells: `colours[0]` where safe, `colours[1]` where colliding.
fn latent_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    caption: String,
    latent_box: [f64; 4],
    p: &[f32],
    colours: [RGBColor; 2],
) -> Result<Chart2d<'a, 'b>> {
    let [x0, x1, y0, y1] = latent_box;
    let g = (p.len() as f64).sqrt().round() as usize;
    let mut c = ChartBuilder::on(root)
        .margin(15)
        .caption(caption, ("sans-serif", 16))
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    c.configure_mesh()
        .x_desc("z1")
        .y_desc("z2")
        .draw()
        .map_err(err)?;
    let (dx, dy) = ((x1 - x0) / (g - 1) as f64, (y1 - y0) / (g - 1) as f64);
    c.draw_series((0..g * g).map(|k| {
        let (x, y) = (x0 + dx * (k % g) as f64, y0 + dy * (k / g) as f64);
        let colour = if p[k] > 0.5 { colours[0] } else { colours[1] };
        Rectangle::new(
            [(x - dx / 2.0, y - dy / 2.0), (x + dx / 2.0, y + dy / 2.0)],
            colour.filled(),
        )
    }))
    .map_err(err)?;
    Ok(c)
}

/// `graph.png` (the roadmap's edges over the decoder's safe/colliding map) and `path.png`
/// (a start → goal shortest path on it).
pub fn roadmap(
    dir: &Path,
    vae: &sera_vae::Vae,
    roadmap: &sera_graph::Roadmap,
    latent_box: [f64; 4],
    path: &[u32],
) -> Result<()> {
    ensure_font()?;
    let g = 120usize;
    let p = decoded_safe(vae, latent_box, g);
    for (file, with_path) in [("graph.png", false), ("path.png", true)] {
        let out = dir.join(file);
        let root = BitMapBackend::new(&out, (900, 850)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let caption = if with_path {
            format!(
                "Shortest path (A*) across the roadmap: {} nodes",
                path.len()
            )
        } else {
            format!("Latent roadmap: {} nodes, {} edges over the decoded safe (green) / colliding (red) map", roadmap.nodes.len(), roadmap.edges.len())
        };
        let mut c = latent_chart(
            &root,
            caption,
            latent_box,
            &p,
            [RGBColor(200, 235, 200), RGBColor(245, 200, 200)],
        )?;
        let at = |i: u32| {
            let l = roadmap.nodes[i as usize].latent;
            (l[0], l[1])
        };
        c.draw_series(
            roadmap
                .edges
                .iter()
                .map(|&(a, b, _)| PathElement::new(vec![at(a), at(b)], BLACK.mix(0.12))),
        )
        .map_err(err)?;
        c.draw_series(
            roadmap
                .nodes
                .iter()
                .map(|n| Circle::new((n.latent[0], n.latent[1]), 1, BLUE.mix(0.5).filled())),
        )
        .map_err(err)?;
        if with_path && !path.is_empty() {
            c.draw_series(std::iter::once(PathElement::new(
                path.iter().map(|&i| at(i)).collect::<Vec<_>>(),
                RGBColor(230, 120, 0).stroke_width(4),
            )))
            .map_err(err)?;
            for (i, label) in [(path[0], "start"), (path[path.len() - 1], "goal")] {
                c.draw_series(std::iter::once(Circle::new(at(i), 7, BLACK.filled())))
                    .map_err(err)?;
                c.draw_series(std::iter::once(Text::new(label, at(i), ("sans-serif", 18))))
                    .map_err(err)?;
            }
        }
        root.present().map_err(err)?;
    }
    Ok(())
}

/// `latent_path.png` of an episode: the roadmap over the decoder's safe/colliding map, the
/// initial plan (blue), the later replanned paths (grey) and the way arm_2 actually went
/// (orange: the latent position of the roadmap node nearest to its configuration over
/// time) — the paper's adaptive-path figure. Joint-space nodes (no latent) are left out.
pub fn episode_latent(
    out: &Path,
    vae: &sera_vae::Vae,
    roadmap: &sera_graph::Roadmap,
    latent_box: [f64; 4],
    result: &sera_sim::EpisodeResult,
) -> Result<()> {
    ensure_font()?;
    let p = decoded_safe(vae, latent_box, 100);
    let root = BitMapBackend::new(out, (900, 850)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut c = latent_chart(
        &root,
        format!(
            "{:?}: initial plan (blue), replans (grey, {}), followed (orange)",
            result.outcome, result.stats.replans
        ),
        latent_box,
        &p,
        [RGBColor(215, 240, 215), RGBColor(245, 210, 210)],
    )?;
    let at = |i: u32| {
        let l = roadmap.nodes[i as usize].latent;
        (l[0], l[1])
    };
    let finite = |i: &u32| roadmap.nodes[*i as usize].latent[0].is_finite();
    c.draw_series(
        roadmap
            .edges
            .iter()
            .filter(|(a, b, _)| finite(a) && finite(b))
            .map(|&(a, b, _)| PathElement::new(vec![at(a), at(b)], BLACK.mix(0.06))),
    )
    .map_err(err)?;
    let line = |nodes: &[u32]| -> Vec<(f64, f64)> {
        nodes.iter().filter(|i| finite(i)).map(|&i| at(i)).collect()
    };
    for (k, (_, path)) in result.paths.iter().enumerate().skip(1) {
        let _ = k;
        c.draw_series(std::iter::once(PathElement::new(
            line(path),
            RGBColor(120, 120, 120).stroke_width(1),
        )))
        .map_err(err)?;
    }
    if let Some((_, first)) = result.paths.first() {
        c.draw_series(std::iter::once(PathElement::new(
            line(first),
            RGBColor(40, 90, 220).stroke_width(3),
        )))
        .map_err(err)?;
    }
    let followed: Vec<(f64, f64)> = result
        .trace
        .iter()
        .filter_map(|r| {
            let (i, _) = roadmap
                .nodes
                .iter()
                .enumerate()
                .filter(|(_, n)| n.latent[0].is_finite())
                .map(|(i, n)| (i, sera_graph::roadmap::distance(&n.q, &r.q2)))
                .min_by(|a, b| a.1.total_cmp(&b.1))?;
            Some(at(i as u32))
        })
        .collect();
    c.draw_series(std::iter::once(PathElement::new(
        followed.clone(),
        RGBColor(240, 130, 0).stroke_width(3),
    )))
    .map_err(err)?;
    for (pt, label) in [(followed.first(), "start"), (followed.last(), "end")] {
        if let Some(&pt) = pt {
            c.draw_series(std::iter::once(Circle::new(pt, 6, BLACK.filled())))
                .map_err(err)?;
            c.draw_series(std::iter::once(Text::new(label, pt, ("sans-serif", 18))))
                .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// `clearance.png` of an episode: the true arm–arm clearance, the distance arm_2 sensed to
/// its remembered obstacle points and the safety distance S in force, over time; replans
/// as vertical ticks at the bottom.
pub fn episode_clearance(out: &Path, result: &sera_sim::EpisodeResult) -> Result<()> {
    ensure_font()?;
    let t_end = result.trace.last().map_or(1.0, |r| r.t).max(0.1);
    let y_max = result
        .trace
        .iter()
        .map(|r| r.clearance_m)
        .fold(0.1, f64::max)
        .min(1.0)
        * 1.1;
    let root = BitMapBackend::new(out, (1000, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut c = ChartBuilder::on(&root)
        .margin(15)
        .caption(
            format!(
                "{:?} — true clearance (black), sensed distance (blue), safety distance S (red)",
                result.outcome
            ),
            ("sans-serif", 16),
        )
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, 0.0..y_max)
        .map_err(err)?;
    c.configure_mesh()
        .x_desc("time (s)")
        .y_desc("distance (m)")
        .draw()
        .map_err(err)?;
    c.draw_series(LineSeries::new(
        result.trace.iter().map(|r| (r.t, r.clearance_m.max(0.0))),
        BLACK.stroke_width(2),
    ))
    .map_err(err)?;
    c.draw_series(
        result
            .trace
            .iter()
            .filter(|r| r.telemetry.sensed_distance_m.is_finite())
            .map(|r| {
                Circle::new(
                    (r.t, r.telemetry.sensed_distance_m.min(y_max)),
                    2,
                    BLUE.filled(),
                )
            }),
    )
    .map_err(err)?;
    c.draw_series(
        result
            .trace
            .iter()
            .filter(|r| r.telemetry.safety_m > 0.0)
            .map(|r| Circle::new((r.t, r.telemetry.safety_m.min(y_max)), 2, RED.filled())),
    )
    .map_err(err)?;
    let mut last = 0;
    for r in &result.trace {
        if r.replans > last {
            last = r.replans;
            c.draw_series(std::iter::once(PathElement::new(
                vec![(r.t, 0.0), (r.t, y_max * 0.06)],
                RGBColor(230, 120, 0).stroke_width(2),
            )))
            .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}
