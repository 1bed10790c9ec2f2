//! An episode's clearance over time (its path in the latent plane is
//! [`crate::latent::episode`]).

use std::path::Path;

use plotters::prelude::*;

use crate::chart::{chart, err, figure, present, Frame, Png, Result};

/// `clearance.png` of an episode: the true arm–arm clearance, the distance arm_2 sensed to
/// its remembered obstacle points and the safety distance S in force, over time; replans
/// as vertical ticks at the bottom.
///
/// # Errors
/// [`crate::PlotError`] when no font is found or the file cannot be written.
pub fn clearance(out: &Path, result: &sera_sim::EpisodeResult) -> Result<()> {
    let t_end = result.trace.last().map_or(1.0, |r| r.t).max(0.1);
    let y_max = result
        .trace
        .iter()
        .map(|r| r.clearance_m)
        .fold(0.1, f64::max)
        .min(1.0)
        * 1.1;
    let png = Png::at(out);
    let root = figure(&png, (1000, 500))?;
    let frame = Frame::titled(
        format!(
            "{:?} — true clearance (black), sensed distance (blue), safety distance S (red)",
            result.outcome
        ),
        16,
    )
    .label_areas(40, 60)
    .axes("time (s)", "distance (m)");
    let mut c = chart(&root, &frame, 0.0..t_end, 0.0..y_max, None)?;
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
    present(&root, &png)
}
