//! Sensor placement's figures: per face, the contacts in the face's planar coordinates
//! with marginal histograms and both methods' sensors; and coverage against the number of
//! sensors.

use std::path::Path;

use plotters::prelude::*;
use sera_scene::Scene;
use sera_sensors::placement::FaceContacts;
use sera_sensors::{SensorSite, SensorsFile};

use crate::chart::{chart, err, figure, histogram, legend, present, Frame, PlotError, Png, Result};

/// One face: the contact scatter in the face's planar coordinates with marginal histograms,
/// the paper's site (mean, red cross) and the greedy sensors on the face (green triangles).
fn face_plot(
    path: &Path,
    title: &str,
    f: &FaceContacts,
    paper: &[(f64, f64)],
    greedy: &[(f64, f64)],
) -> Result<()> {
    let (hu, hv) = f.face.half_size_uv();
    let png = Png::at(path);
    let root = figure(&png, (900, 860))?;
    let (top, bottom) = root.split_vertically(180);
    let (top_left, top_right) = top.split_horizontally(700);
    let (main, right) = bottom.split_horizontally(700);
    let bins = 24;
    let hu_counts = histogram(f.uv.iter().map(|p| p.0), -hu, hu, bins);
    let hv_counts = histogram(f.uv.iter().map(|p| p.1), -hv, hv, bins);
    let max_u = *hu_counts.iter().max().unwrap_or(&1).max(&1) as f64;
    let max_v = *hv_counts.iter().max().unwrap_or(&1).max(&1) as f64;

    let frame = Frame {
        margin: [30, 10, 0, 10],
        x_area: 0,
        y_area: 60,
        y_desc: Some("contacts"),
        x_labels: Some(0),
        x_mesh: false,
        ..Frame::titled(title, 20)
    };
    let mut hist_u = chart(&top_left, &frame, -hu..hu, 0.0..max_u * 1.05, None)?;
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

    let frame = Frame {
        margin: [10; 4],
        ..Frame::default()
            .label_areas(45, 60)
            .axes("u on the face (m, link box frame)", "v on the face (m)")
    };
    let mut scatter = chart(&main, &frame, -hu..hu, -hv..hv, None)?;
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
    legend(&mut scatter, None, 0.8, 15)?;

    let frame = Frame {
        margin: [10, 10, 55, 10],
        x_area: 30,
        y_area: 0,
        x_labels: Some(3),
        y_labels: Some(0),
        y_mesh: false,
        ..Frame::default()
    };
    let mut hist_v = chart(&right, &frame, 0.0..max_v * 1.05, -hv..hv, None)?;
    let wv = 2.0 * hv / bins as f64;
    hist_v
        .draw_series(hv_counts.iter().enumerate().map(|(i, &c)| {
            let y0 = -hv + wv * i as f64;
            Rectangle::new([(0.0, y0), (c as f64, y0 + wv)], BLUE.mix(0.5).filled())
        }))
        .map_err(err)?;
    present(&root, &png)
}

/// Coverage (share of held-out and training events detected) against the number of sensors.
fn coverage_plot(path: &Path, report: &SensorsFile) -> Result<()> {
    let png = Png::at(path);
    let root = figure(&png, (900, 600))?;
    let n = report
        .methods
        .iter()
        .map(|m| m.test_curve.len().max(m.train_curve.len()))
        .max()
        .unwrap_or(1)
        .max(1);
    let frame = Frame::titled(
        "Collisions detected before contact vs number of sensors",
        22,
    )
    .label_areas(45, 60)
    .axes("sensors", "events detected (%)");
    let mut chart = chart(&root, &frame, 0usize..n + 1, 0.0..100.0, None)?;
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
    legend(&mut chart, Some(SeriesLabelPosition::LowerRight), 0.85, 14)?;
    present(&root, &png)
}

/// Writes the placement figures into `dir` (`coverage.png`, and `face_*.png` for every
/// face that carries a sensor of either method); returns how many files were written.
///
/// # Errors
/// [`PlotError`] when no font is found or a file cannot be written.
pub fn placement(
    scene: &Scene,
    dir: &Path,
    report: &SensorsFile,
    tagged: &[FaceContacts],
    paper: &[SensorSite],
    chosen: &[SensorSite],
) -> Result<usize> {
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
        return Err(PlotError::Empty("no placement figure".into()));
    }
    Ok(files)
}
