//! The estimate of arm_1 over one episode (`sera bench perception --plots`): how far the
//! estimate's links are from the true ones and how far its volume reaches, above the true
//! clearance with the updates whose volume missed a link marked.

use std::path::Path;

use plotters::prelude::*;
use sera_bench::perception::Scored;

use crate::chart::{chart, err, figure, legend, present, Frame, Png, Result};

/// Draws one episode's scored updates (`rows`, in time order) to `path`; `links` names
/// the per-link columns of each row (arm_1's links with bodies).
///
/// # Errors
/// [`crate::PlotError`] when the figure cannot be drawn or written.
pub fn estimate_episode(
    path: &Path,
    title: &str,
    links: &[String],
    rows: &[&Scored],
) -> Result<()> {
    let png = Png::at(path);
    let root = figure(&png, (1000, 720))?;
    let (top, bottom) = root.split_vertically(430);
    let t_end = rows.last().map_or(1.0, |r| r.t_s).max(0.1);
    let max_e = rows
        .iter()
        .flat_map(|r| r.links.iter().map(|l| l.1.max(l.2)))
        .fold(0.05f64, f64::max)
        .min(1.5);
    let frame = Frame::titled(title, 20).axes("t (s)", "m");
    let mut c = chart(&top, &frame, 0.0..t_end, 0.0..max_e * 1.05, None)?;
    // The distal links: where the sensors leave most open.
    let shown: Vec<usize> = (0..links.len()).rev().take(3).collect();
    let colours = [RED, BLUE, GREEN];
    for (n, &k) in shown.iter().enumerate() {
        let col = colours[n % colours.len()];
        c.draw_series(LineSeries::new(
            rows.iter()
                .filter_map(|r| r.links.get(k).map(|l| (r.t_s, l.1))),
            col.stroke_width(2),
        ))
        .map_err(err)?
        .label(format!("{} error", links[k]))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
        c.draw_series(LineSeries::new(
            rows.iter()
                .filter_map(|r| r.links.get(k).map(|l| (r.t_s, l.2))),
            col.mix(0.35).stroke_width(1),
        ))
        .map_err(err)?
        .label(format!("{} volume reach", links[k]))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.mix(0.35)));
    }
    legend(&mut c, Some(SeriesLabelPosition::UpperRight), 0.8, 13)?;
    let max_c = rows
        .iter()
        .map(|r| r.clearance_m)
        .fold(0.05f64, f64::max)
        .min(1.5);
    let frame = Frame::titled(
        "true clearance; red: an update whose volume missed a link of arm_1",
        16,
    )
    .axes("t (s)", "clearance (m)");
    let mut c = chart(&bottom, &frame, 0.0..t_end, 0.0..max_c * 1.05, None)?;
    c.draw_series(LineSeries::new(
        rows.iter().map(|r| (r.t_s, r.clearance_m)),
        BLACK.stroke_width(2),
    ))
    .map_err(err)?;
    c.draw_series(
        rows.iter()
            .filter(|r| !r.contained)
            .map(|r| Circle::new((r.t_s, r.clearance_m), 4, RED.filled())),
    )
    .map_err(err)?;
    present(&root, &png)
}
