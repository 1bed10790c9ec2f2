//! Table 1's figures (plotters PNGs): success ratio with its interval, T of the successful
//! episodes, and T/T\* of the certified ones — the paper's protocol, per method and mode.
//!
//! Text needs a TrueType font; sera uses the system's DejaVu Sans (Debian package
//! `fonts-dejavu-core`) or the file named by `SERA_FONT`.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use sera_sim::{Behaviour, Mode, Outcome};

use crate::table::{Scope, Table1};
use crate::BenchError;

const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/Library/Fonts/Arial.ttf",
];

/// Registers a font for plot text once per process.
///
/// # Errors
/// [`BenchError::Invalid`] when no usable font is found.
pub fn ensure_font() -> Result<(), BenchError> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let candidates: Vec<String> = std::env::var("SERA_FONT")
            .into_iter()
            .chain(FONT_PATHS.iter().map(|s| s.to_string()))
            .collect();
        for p in &candidates {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                return register_font("sans-serif", FontStyle::Normal, bytes)
                    .map_err(|_| format!("{p} is not a usable TrueType font"));
            }
        }
        Err(format!(
            "no font for plot text (tried SERA_FONT and {}); install fonts-dejavu-core or set SERA_FONT",
            FONT_PATHS.join(", ")
        ))
    })
    .clone()
    .map_err(BenchError::Invalid)
}

fn err<E: std::fmt::Display>(e: E) -> BenchError {
    BenchError::Invalid(format!("drawing a plot: {e}"))
}

/// A 2-D chart on a bitmap with `f64` axes (the CLI's figures use it too).
pub type Chart2d<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A chart with one column per method (labelled by name) and a value axis `0..y_max`.
fn method_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    methods: &[String],
    y_max: f64,
    y_desc: &str,
) -> Result<Chart2d<'a, 'b>, BenchError> {
    let n = methods.len() as f64;
    let mut c = ChartBuilder::on(root)
        .margin(15)
        .caption(caption, ("sans-serif", 16))
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-0.5..n - 0.5, 0.0..y_max)
        .map_err(err)?;
    c.configure_mesh()
        .x_labels(methods.len())
        .x_label_formatter(&|x| {
            methods
                .get(x.round().max(0.0) as usize)
                .cloned()
                .unwrap_or_default()
        })
        .y_desc(y_desc)
        .draw()
        .map_err(err)?;
    Ok(c)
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
    value: &dyn Fn(&crate::runner::Episode) -> Option<f64>,
) -> Result<(), BenchError> {
    let names: Vec<String> = t.methods.iter().map(|m| m.name().to_string()).collect();
    let paper = |b: Behaviour| matches!(b, Behaviour::Scripted | Behaviour::Random);
    let y_max = t
        .episodes
        .iter()
        .filter(|e| paper(e.behaviour))
        .filter_map(value)
        .fold(1.0, f64::max)
        * 1.05;
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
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
            if let Some(med) = crate::stats::quantile(&vs, 0.5) {
                c.draw_series(std::iter::once(PathElement::new(
                    vec![(x - 0.12, med), (x + 0.12, med)],
                    BLACK.stroke_width(3),
                )))
                .map_err(err)?;
            }
        }
    }
    root.present().map_err(err)
}

/// Writes `sr.png`, `t.png` and `t_star.png` of `t` into `dir`.
///
/// # Errors
/// [`BenchError`] when no font is found or a file cannot be written.
pub fn table1(dir: &Path, t: &Table1) -> Result<(), BenchError> {
    ensure_font()?;
    let names: Vec<String> = t.methods.iter().map(|m| m.name().to_string()).collect();
    {
        let out = dir.join("sr.png");
        let root = BitMapBackend::new(&out, (900, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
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
        root.present().map_err(err)?;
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
