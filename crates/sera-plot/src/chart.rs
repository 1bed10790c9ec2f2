//! The one chart helper: a white bitmap of a given size ([`figure`]), a [`Frame`] (margins,
//! caption, label areas, axis descriptions, which grid lines) built on it with any axis
//! ranges ([`chart`]), the legend box ([`legend`]), and the font every figure's text needs
//! ([`ensure_font`]).

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

/// Errors drawing a figure.
#[derive(Debug, Clone, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// No usable font for the figures' text.
    #[error("{0}")]
    Font(String),
    /// plotters failed (usually: the file cannot be written).
    #[error("drawing a plot: {0}")]
    Draw(String),
    /// Nothing to draw.
    #[error("nothing to plot: {0}")]
    Empty(String),
    /// A file of the report could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The operating-system error (shared: the error type is `Clone`).
        #[source]
        source: std::sync::Arc<std::io::Error>,
    },
    /// An episode file the report or a replay cannot read (naming the row and field).
    #[error("episode: {0}")]
    Episode(String),
}

/// `Result` with [`PlotError`].
pub type Result<T> = std::result::Result<T, PlotError>;

/// plotters' error as a [`PlotError::Draw`].
pub(crate) fn err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/Library/Fonts/Arial.ttf",
];

/// Registers a font for plot text once per process: `SERA_FONT`, else the first of the
/// usual DejaVu Sans paths.
///
/// # Errors
/// [`PlotError::Font`] when no usable font is found.
pub fn ensure_font() -> Result<()> {
    static DONE: OnceLock<std::result::Result<(), String>> = OnceLock::new();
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
    .map_err(PlotError::Font)
}

/// A drawing area on a bitmap.
pub type Area<'b> = DrawingArea<BitMapBackend<'b>, Shift>;

/// A chart on a bitmap with `f64` axes.
pub type Chart2d<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Where a figure goes: drawn into `NAME.tmp.png` beside it and renamed over `path` once
/// complete, so that a full disk or a kill never leaves a truncated PNG under its name.
#[derive(Debug, Clone)]
pub struct Png {
    tmp: std::path::PathBuf,
    path: std::path::PathBuf,
}

impl Png {
    /// The figure `path`.
    pub fn at(path: &Path) -> Self {
        Self {
            tmp: path.with_extension("tmp.png"),
            path: path.to_path_buf(),
        }
    }
}

/// A white `size` bitmap for `png` (registers the font first).
///
/// # Errors
/// [`PlotError::Font`], or [`PlotError::Draw`] when it cannot be filled.
pub fn figure(png: &Png, size: (u32, u32)) -> Result<Area<'_>> {
    ensure_font()?;
    let root = BitMapBackend::new(&png.tmp, size).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    Ok(root)
}

/// Writes the figure and moves it to its name.
///
/// # Errors
/// [`PlotError::Io`] naming the figure when it cannot be written.
pub fn present(root: &Area<'_>, png: &Png) -> Result<()> {
    let io = |source: std::io::Error| PlotError::Io {
        path: png.path.clone(),
        source: std::sync::Arc::new(source),
    };
    if let Err(e) = root.present() {
        let _ = std::fs::remove_file(&png.tmp);
        return Err(io(std::io::Error::other(e.to_string())));
    }
    std::fs::rename(&png.tmp, &png.path).map_err(io)
}

/// How a chart sits in its area and what its axes say. `Default`: 15 px margins, no
/// caption, label areas 40 (x) and 55 (y) px, both grids, plotters' label counts.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame<'t> {
    /// The caption and its font size.
    pub caption: Option<(String, u32)>,
    /// Margins (px): top, right, bottom, left.
    pub margin: [u32; 4],
    /// Height of the x label area (px).
    pub x_area: u32,
    /// Width of the y label area (px).
    pub y_area: u32,
    /// What the x axis measures.
    pub x_desc: Option<&'t str>,
    /// What the y axis measures.
    pub y_desc: Option<&'t str>,
    /// How many x labels (plotters' choice when `None`).
    pub x_labels: Option<usize>,
    /// How many y labels.
    pub y_labels: Option<usize>,
    /// Draw the vertical grid lines.
    pub x_mesh: bool,
    /// Draw the horizontal grid lines.
    pub y_mesh: bool,
}

impl Default for Frame<'_> {
    fn default() -> Self {
        Self {
            caption: None,
            margin: [15; 4],
            x_area: 40,
            y_area: 55,
            x_desc: None,
            y_desc: None,
            x_labels: None,
            y_labels: None,
            x_mesh: true,
            y_mesh: true,
        }
    }
}

impl<'t> Frame<'t> {
    /// The default frame with a caption of `size` px.
    pub fn titled(caption: impl Into<String>, size: u32) -> Self {
        Self {
            caption: Some((caption.into(), size)),
            ..Self::default()
        }
    }

    /// With axis descriptions.
    pub fn axes(self, x: &'t str, y: &'t str) -> Self {
        Self {
            x_desc: Some(x),
            y_desc: Some(y),
            ..self
        }
    }

    /// With label areas of `x` and `y` px.
    pub fn label_areas(self, x: u32, y: u32) -> Self {
        Self {
            x_area: x,
            y_area: y,
            ..self
        }
    }
}

/// The chart of `frame` on `area` over `x` × `y`, its grid and labels drawn; `x_format`
/// names the x labels (a category axis).
///
/// # Errors
/// [`PlotError::Draw`].
pub fn chart<'a, 'b, X, Y, XR, YR, XT, YT>(
    area: &'a Area<'b>,
    frame: &Frame<'_>,
    x: X,
    y: Y,
    x_format: Option<&dyn Fn(&XT) -> String>,
) -> Result<ChartContext<'a, BitMapBackend<'b>, Cartesian2d<XR, YR>>>
where
    X: AsRangedCoord<CoordDescType = XR, Value = XT>,
    Y: AsRangedCoord<CoordDescType = YR, Value = YT>,
    XR: Ranged<ValueType = XT> + ValueFormatter<XT>,
    YR: Ranged<ValueType = YT> + ValueFormatter<YT>,
{
    let [top, right, bottom, left] = frame.margin;
    let mut b = ChartBuilder::on(area);
    b.margin_top(top)
        .margin_right(right)
        .margin_bottom(bottom)
        .margin_left(left)
        .x_label_area_size(frame.x_area)
        .y_label_area_size(frame.y_area);
    if let Some((text, size)) = &frame.caption {
        b.caption(text, ("sans-serif", *size));
    }
    let mut c = b.build_cartesian_2d(x, y).map_err(err)?;
    let mut mesh = c.configure_mesh();
    if !frame.x_mesh {
        mesh.disable_x_mesh();
    }
    if !frame.y_mesh {
        mesh.disable_y_mesh();
    }
    if let Some(n) = frame.x_labels {
        mesh.x_labels(n);
    }
    if let Some(n) = frame.y_labels {
        mesh.y_labels(n);
    }
    if let Some(d) = frame.x_desc {
        mesh.x_desc(d);
    }
    if let Some(d) = frame.y_desc {
        mesh.y_desc(d);
    }
    if let Some(f) = x_format {
        mesh.x_label_formatter(f);
    }
    mesh.draw().map_err(err)?;
    Ok(c)
}

/// The legend box of `c`'s labelled series: `at` (plotters' default, upper left, when
/// `None`), a white background of opacity `background`, black border, `font` px text.
///
/// # Errors
/// [`PlotError::Draw`].
pub fn legend<'a, 'b, XR, YR>(
    c: &mut ChartContext<'a, BitMapBackend<'b>, Cartesian2d<XR, YR>>,
    at: Option<SeriesLabelPosition>,
    background: f64,
    font: u32,
) -> Result<()>
where
    'b: 'a,
    XR: Ranged,
    YR: Ranged,
{
    let mut l = c.configure_series_labels();
    if let Some(p) = at {
        l.position(p);
    }
    l.background_style(WHITE.mix(background))
        .border_style(BLACK)
        .label_font(("sans-serif", font))
        .draw()
        .map_err(err)
}

/// Counts of `values` in `bins` equal bins over `lo..hi` (values at `hi` in the last).
pub fn histogram(values: impl Iterator<Item = f64>, lo: f64, hi: f64, bins: usize) -> Vec<usize> {
    let mut h = vec![0; bins];
    for v in values {
        let k = (((v - lo) / (hi - lo)) * bins as f64).floor();
        if k >= 0.0 {
            h[(k as usize).min(bins - 1)] += 1;
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_bins_every_value_in_range_and_keeps_the_top_edge() {
        let h = histogram([0.0, 0.49, 0.5, 0.99, 1.0, -0.1].into_iter(), 0.0, 1.0, 2);
        assert_eq!(h, vec![2, 3]);
    }

    #[test]
    fn a_frame_draws_into_a_file_and_an_unwritable_one_is_an_error() {
        if ensure_font().is_err() {
            return; // no font on this machine: every figure says so (tested by the CLI)
        }
        let dir = std::env::temp_dir().join(format!("sera-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("f.png");
        let png = Png::at(&path);
        let root = figure(&png, (200, 150)).unwrap();
        let frame = Frame::titled("t", 12).axes("x", "y");
        let name = |x: &f64| format!("m{x}");
        chart(&root, &frame, 0.0..1.0, 0.0..2.0, Some(&name)).unwrap();
        present(&root, &png).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 100);
        assert!(
            !dir.join("f.tmp.png").exists(),
            "the temporary file is renamed"
        );
        let bad = dir.join("no/such/dir/f.png");
        let png = Png::at(&bad);
        let root = figure(&png, (50, 50)).unwrap();
        let e = present(&root, &png).unwrap_err();
        assert!(
            matches!(e, PlotError::Io { .. }) && e.to_string().contains("no/such/dir/f.png"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
