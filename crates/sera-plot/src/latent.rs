//! The manifold's figures: held-out latent means with both hulls, the decoder's label over
//! the latent box, the roadmap on it with a shortest path, and an episode's paths in it.

use std::path::Path;

use plotters::prelude::*;

use crate::chart::{chart, err, figure, legend, present, Area, Chart2d, Frame, Png, Result};

fn hull_path(h: &[[f64; 2]]) -> Vec<(f64, f64)> {
    h.iter().chain(h.first()).map(|p| (p[0], p[1])).collect()
}

/// `latent.png` (held-out latent means, safe green / colliding red, both convex hulls) and
/// `latent_grid.png` (the decoder's label over a grid of the latent box) in `dir`.
///
/// # Errors
/// [`crate::PlotError`] when no font is found or a file cannot be written.
pub fn latent(
    dir: &Path,
    report: &sera_vae::eval::EvalReport,
    data: &sera_vae::eval::EvalData,
) -> Result<()> {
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
        let png = Png::at(&path);
        let root = figure(&png, (900, 850))?;
        let frame = Frame::titled(
            format!(
                "Latent means of held-out samples: hull overlap {:.1}% of safe, {:.1}% of colliding",
                100.0 * report.hulls.overlap_share_of_safe,
                100.0 * report.hulls.overlap_share_of_colliding
            ),
            18,
        )
        .axes("z1", "z2");
        let mut c = chart(&root, &frame, x0..x1, y0..y1, None)?;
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
        legend(&mut c, None, 0.85, 14)?;
        present(&root, &png)?;
    }
    {
        let path = dir.join("latent_grid.png");
        let png = Png::at(&path);
        let root = figure(&png, (900, 850))?;
        let frame = Frame::titled(
            format!(
                "Decoded latent grid: {:.1}% of points classified safe (green)",
                100.0 * report.grid_safe_share
            ),
            18,
        )
        .axes("z1", "z2");
        let mut c = chart(&root, &frame, x0..x1, y0..y1, None)?;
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
        present(&root, &png)?;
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
    root: &'a Area<'b>,
    caption: String,
    latent_box: [f64; 4],
    p: &[f32],
    colours: [RGBColor; 2],
) -> Result<Chart2d<'a, 'b>> {
    let [x0, x1, y0, y1] = latent_box;
    let g = (p.len() as f64).sqrt().round() as usize;
    let frame = Frame::titled(caption, 16).axes("z1", "z2");
    let mut c = chart(root, &frame, x0..x1, y0..y1, None)?;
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
/// (a start → goal shortest path on it) in `dir`.
///
/// # Errors
/// [`crate::PlotError`] when no font is found or a file cannot be written.
pub fn roadmap(
    dir: &Path,
    vae: &sera_vae::Vae,
    roadmap: &sera_graph::Roadmap,
    latent_box: [f64; 4],
    path: &[u32],
) -> Result<()> {
    let g = 120usize;
    let p = decoded_safe(vae, latent_box, g);
    for (file, with_path) in [("graph.png", false), ("path.png", true)] {
        let out = dir.join(file);
        let png = Png::at(&out);
        let root = figure(&png, (900, 850))?;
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
        present(&root, &png)?;
    }
    Ok(())
}

/// `latent_path.png` of an episode: the roadmap over the decoder's safe/colliding map, the
/// initial plan (blue), the later replanned paths (grey) and the way arm_2 actually went
/// (orange: the latent position of the roadmap node nearest to its configuration over
/// time) — the paper's adaptive-path figure. Joint-space nodes (no latent) are left out.
///
/// # Errors
/// [`crate::PlotError`] when no font is found or the file cannot be written.
pub fn episode(
    out: &Path,
    vae: &sera_vae::Vae,
    roadmap: &sera_graph::Roadmap,
    latent_box: [f64; 4],
    result: &sera_sim::EpisodeResult,
) -> Result<()> {
    let p = decoded_safe(vae, latent_box, 100);
    let png = Png::at(out);
    let root = figure(&png, (900, 850))?;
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
    for (_, path) in result.paths.iter().skip(1) {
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
    present(&root, &png)
}
