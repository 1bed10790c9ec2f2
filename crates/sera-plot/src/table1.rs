//! Table 1's figures: success ratio with its interval, T of the successful episodes, and
//! T/T\* of the certified ones — the paper's protocol, per method and mode.

use std::path::Path;

use plotters::prelude::*;
use sera_bench::table::{Scope, Table1};
use sera_sim::{Behaviour, Mode, Outcome};

use crate::chart::{chart, err, figure, present, Area, Chart2d, Frame, Png, Result};

/// A chart with one column per method (labelled by name) and a value axis `0..y_max`.
fn method_chart<'a, 'b>(
    root: &'a Area<'b>,
    caption: &str,
    methods: &[String],
    y_max: f64,
    y_desc: &str,
) -> Result<Chart2d<'a, 'b>> {
    let n = methods.len() as f64;
    let frame = Frame {
        y_desc: Some(y_desc),
        x_labels: Some(methods.len()),
        ..Frame::titled(caption, 16).label_areas(40, 50)
    };
    let name = |x: &f64| {
        methods
            .get(x.round().max(0.0) as usize)
            .cloned()
            .unwrap_or_default()
    };
    chart(root, &frame, -0.5..n - 0.5, 0.0..y_max, Some(&name))
}

fn colour(mode: Mode) -> RGBColor {
    match mode {
        Mode::A => RGBColor(40, 90, 220),
        Mode::B => RGBColor(240, 130, 0),
    }
}

/// One dot per value per method and mode, a bar at the median.
fn dots(
    path: &Path,
    caption: &str,
    y_desc: &str,
    t: &Table1,
    value: &dyn Fn(&sera_bench::runner::Episode) -> Option<f64>,
) -> Result<()> {
    let names: Vec<String> = t.methods.iter().map(|m| m.name().to_string()).collect();
    let paper = |b: Behaviour| matches!(b, Behaviour::Scripted | Behaviour::Random);
    let y_max = t
        .episodes
        .iter()
        .filter(|e| paper(e.behaviour))
        .filter_map(value)
        .fold(1.0, f64::max)
        * 1.05;
    let png = Png::at(path);
    let root = figure(&png, (900, 500))?;
    let mut c = method_chart(&root, caption, &names, y_max, y_desc)?;
    for (k, &m) in t.methods.iter().enumerate() {
        for (off, mode) in [(-0.15, Mode::A), (0.15, Mode::B)] {
            let vs: Vec<f64> = t
                .episodes
                .iter()
                .filter(|e| e.method == m && e.mode == mode && paper(e.behaviour))
                .filter_map(value)
                .collect();
            let x = k as f64 + off;
            let col = colour(mode);
            c.draw_series(vs.iter().enumerate().map(|(i, &v)| {
                let jitter = ((i * 37) % 17) as f64 / 17.0 * 0.16 - 0.08;
                Circle::new((x + jitter, v), 2, col.mix(0.6).filled())
            }))
            .map_err(err)?;
            if let Some(med) = sera_bench::stats::quantile(&vs, 0.5) {
                c.draw_series(std::iter::once(PathElement::new(
                    vec![(x - 0.12, med), (x + 0.12, med)],
                    BLACK.stroke_width(3),
                )))
                .map_err(err)?;
            }
        }
    }
    present(&root, &png)
}

/// Writes `sr.png`, `t.png` and `t_star.png` of `t` into `dir`.
///
/// # Errors
/// [`crate::PlotError`] when no font is found or a file cannot be written.
pub fn table1(dir: &Path, t: &Table1) -> Result<()> {
    let names: Vec<String> = t.methods.iter().map(|m| m.name().to_string()).collect();
    {
        let out = dir.join("sr.png");
        let png = Png::at(&out);
        let root = figure(&png, (900, 500))?;
        let mut c = method_chart(
            &root,
            "SR, arm_1 scripted and random: all episodes (bars), certified only (dots); A blue, B orange",
            &names,
            100.0,
            "SR (%)",
        )?;
        for (k, &m) in t.methods.iter().enumerate() {
            for (off, mode) in [(-0.15, Mode::A), (0.15, Mode::B)] {
                let x = k as f64 + off;
                let col = colour(mode);
                if let Some(cell) = t.cell(m, mode, Scope::Paper) {
                    c.draw_series(std::iter::once(Rectangle::new(
                        [(x - 0.12, 0.0), (x + 0.12, 100.0 * cell.success_ratio)],
                        col.filled(),
                    )))
                    .map_err(err)?;
                    c.draw_series(std::iter::once(PathElement::new(
                        vec![
                            (x, 100.0 * cell.success_ci95.0),
                            (x, 100.0 * cell.success_ci95.1),
                        ],
                        BLACK.stroke_width(2),
                    )))
                    .map_err(err)?;
                }
                if let Some(cell) = t
                    .cell(m, mode, Scope::PaperCertified)
                    .filter(|c| c.episodes > 0)
                {
                    c.draw_series(std::iter::once(Circle::new(
                        (x, 100.0 * cell.success_ratio),
                        5,
                        BLACK.filled(),
                    )))
                    .map_err(err)?;
                }
            }
        }
        present(&root, &png)?;
    }
    dots(
        &dir.join("t.png"),
        "T of successful episodes, arm_1 scripted and random: A blue, B orange; bar = median",
        "T (s)",
        t,
        &|e| (e.outcome == Outcome::Success).then_some(e.t_total_s),
    )?;
    dots(
        &dir.join("t_star.png"),
        "T / T* of successful certified episodes (1 = as fast as the omniscient bound)",
        "T / T*",
        t,
        &|e| {
            (e.outcome == Outcome::Success && e.certified == Some(true))
                .then_some(e.t_star_s)
                .flatten()
                .map(|ts| e.t_total_s / ts)
        },
    )
}
