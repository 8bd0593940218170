//! Figures: mean learning curve with a shaded 95% band per method, as SVG or PNG.
//!
//! Drawn with plotters without its default `ttf` feature (which needs the system's fontconfig,
//! absent on CI): text goes through `ab_glyph` with DejaVu Sans, shipped in `assets/fonts` and
//! embedded in the binary, so a figure renders the same on any machine. The output format follows
//! the file extension (`.svg` or `.png`).
//!
//! [`plot_curves`] draws one chart (Figures 5-8); [`plot_panels`] draws a grid of charts with a
//! shared title (Figure 9's beta sweep: one panel per beta and stage).

use crate::curves::{Band, XAxis};
use crate::error::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// DejaVu Sans (Bitstream Vera license, see assets/fonts/DejaVuSans-LICENSE.txt).
static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// The family name plotters asks for by default (`("sans-serif", size)`).
const FAMILY: &str = "sans-serif";

/// Colours by series index (the Tableau 10 palette, as matplotlib's default cycle): series 0 is
/// blue, 1 orange, 2 green, ... so META / DR / RANDOM keep their colours across figures when passed
/// in that order.
pub const PALETTE: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

/// Opacity of the shaded 95% band.
const BAND_ALPHA: f64 = 0.2;

fn register_font() -> std::result::Result<(), String> {
    static DONE: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
            .map_err(|_| "the embedded DejaVu Sans font could not be parsed".to_string())
    })
    .clone()
}

/// One line of a figure: a method's mean curve and, optionally, its 95% band.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label ("META", "DR", "META β=1.5", ...).
    pub label: String,
    /// x values (env steps or epochs), increasing.
    pub x: Vec<f64>,
    /// Mean over seeds at each x.
    pub mean: Vec<f64>,
    /// 95% half-width at each x; `None` draws the line alone (one seed).
    pub ci95: Option<Vec<f64>>,
    /// Colour override; `None` takes `PALETTE[index]`.
    pub color: Option<(u8, u8, u8)>,
}

impl Series {
    /// A series from a seed-averaged band, with x on the chosen axis.
    pub fn from_band(label: impl Into<String>, band: &Band, axis: XAxis) -> Series {
        Series { label: label.into(), x: band.xs(axis), mean: band.mean.clone(), ci95: band.ci95.clone(), color: None }
    }
}

/// Where the legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegendPosition {
    /// Top left corner.
    UpperLeft,
    /// Top right corner.
    UpperRight,
    /// Bottom left corner.
    LowerLeft,
    /// Bottom right corner (default: returns rise over training, so this corner is usually empty).
    LowerRight,
}

/// Titles, labels and size of a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotSpec {
    /// Title above the chart.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// Width in pixels (SVG user units).
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Legend corner.
    pub legend: LegendPosition,
}

impl PlotSpec {
    /// Figures 6 and 8: x is fine-tuning env steps.
    pub fn fine_tuning(title: impl Into<String>) -> PlotSpec {
        PlotSpec {
            title: title.into(),
            x_label: "fine-tuning env steps".into(),
            y_label: "team return".into(),
            width: 900,
            height: 600,
            legend: LegendPosition::LowerRight,
        }
    }

    /// Figures 5 and 7: x is pre-training epochs.
    pub fn pre_training(title: impl Into<String>) -> PlotSpec {
        PlotSpec { x_label: "pre-training epochs".into(), ..PlotSpec::fine_tuning(title) }
    }
}

/// One panel of a grid figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Panel title ("β = 1.5, pre-training").
    pub title: String,
    /// x axis label of this panel.
    pub x_label: String,
    /// The lines.
    pub series: Vec<Series>,
}

fn check_series(series: &[Series], out: &Path) -> Result<()> {
    let bad = |message: String| Error::Plot { path: out.to_path_buf(), message };
    if series.is_empty() {
        return Err(bad("nothing to plot: no series".into()));
    }
    for s in series {
        if s.x.is_empty() {
            return Err(bad(format!("series `{}` has no points", s.label)));
        }
        if s.mean.len() != s.x.len() || s.ci95.as_ref().is_some_and(|c| c.len() != s.x.len()) {
            return Err(bad(format!("series `{}`: x, mean and ci95 differ in length", s.label)));
        }
        let all = s.x.iter().chain(&s.mean).chain(s.ci95.iter().flatten());
        if all.clone().any(|v| !v.is_finite()) {
            return Err(bad(format!("series `{}` has a non-finite value", s.label)));
        }
    }
    Ok(())
}

/// Draw a mean curve with a shaded 95% band per series, with legend, axis labels and title, to
/// `out`; `.svg` writes SVG, `.png` writes PNG.
pub fn plot_curves(series: &[Series], spec: &PlotSpec, out: impl AsRef<Path>) -> Result<()> {
    let panel = Panel { title: spec.title.clone(), x_label: spec.x_label.clone(), series: series.to_vec() };
    render(out.as_ref(), spec, Job::Single(&panel))
}

/// Draw several panels in a grid of `cols` columns (rows as needed) under one title
/// (`spec.title`); each panel has its own title and x label and shares `spec.y_label`. The figure
/// is `cols * spec.width` by `rows * spec.height`, scaled down by 0.6 per panel.
pub fn plot_panels(panels: &[Panel], cols: usize, spec: &PlotSpec, out: impl AsRef<Path>) -> Result<()> {
    let out = out.as_ref();
    if panels.is_empty() || cols == 0 {
        return Err(Error::Plot { path: out.to_path_buf(), message: "no panels, or 0 columns".into() });
    }
    render(out, spec, Job::Grid(panels, cols))
}

/// What to draw on the root area.
#[derive(Clone, Copy)]
enum Job<'a> {
    Single(&'a Panel),
    Grid(&'a [Panel], usize),
}

impl Job<'_> {
    fn panels(&self) -> &[Panel] {
        match self {
            Job::Single(p) => std::slice::from_ref(*p),
            Job::Grid(p, _) => p,
        }
    }

    /// Pixel size of the whole figure.
    fn size(&self, spec: &PlotSpec) -> (u32, u32) {
        match *self {
            Job::Single(_) => (spec.width, spec.height),
            Job::Grid(p, cols) => {
                let rows = p.len().div_ceil(cols) as f64;
                let s = GRID_SCALE;
                ((cols as f64 * spec.width as f64 * s) as u32, (rows * spec.height as f64 * s) as u32 + 40)
            }
        }
    }
}

/// Size of a grid panel relative to a single chart.
const GRID_SCALE: f64 = 0.6;

fn draw_job<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    job: Job,
    spec: &PlotSpec,
) -> std::result::Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    match job {
        Job::Single(panel) => draw_chart(&root, panel, spec, 1.0)?,
        Job::Grid(panels, cols) => {
            let rows = panels.len().div_ceil(cols);
            let body = root.titled(&spec.title, (FAMILY, 26)).map_err(|e| e.to_string())?;
            for (area, panel) in body.split_evenly((rows, cols)).iter().zip(panels) {
                draw_chart(area, panel, spec, 0.9)?;
            }
        }
    }
    root.present().map_err(|e| e.to_string())
}

/// Pick the backend from the extension, draw, and write the file.
fn render(out: &Path, spec: &PlotSpec, job: Job) -> Result<()> {
    let fail = |message: String| Error::Plot { path: out.to_path_buf(), message };
    for p in job.panels() {
        check_series(&p.series, out)?;
    }
    if spec.width < 100 || spec.height < 100 {
        return Err(fail(format!("figure size {}x{}: at least 100x100 pixels", spec.width, spec.height)));
    }
    register_font().map_err(fail)?;
    let size = job.size(spec);
    let ext = out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    // plotters writes the file itself, picking the format from the extension: draw into a
    // temp path with the same extension, moved into place only when the figure is whole.
    chrono_files::write_with(out, |tmp| match ext.as_deref() {
        Some("svg") => draw_job(SVGBackend::new(tmp, size).into_drawing_area(), job, spec).map_err(fail),
        Some("png") => draw_job(BitMapBackend::new(tmp, size).into_drawing_area(), job, spec).map_err(fail),
        _ => Err(fail("unknown figure format: the file name must end in .svg or .png".into())),
    })
}

fn draw_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    spec: &PlotSpec,
    scale: f64,
) -> std::result::Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let (x0, x1, y0, y1) = extent(&panel.series);
    let px = |v: f64| (v * scale).round() as u32;
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FAMILY, px(24.0)))
        .margin(px(12.0))
        .margin_right(px(36.0))
        .x_label_area_size(px(50.0))
        .y_label_area_size(px(64.0))
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&spec.y_label)
        .axis_desc_style((FAMILY, px(18.0)))
        .label_style((FAMILY, px(14.0)))
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .bold_line_style(RGBColor(225, 225, 225))
        .light_line_style(WHITE)
        .draw()
        .map_err(|e| err(&e))?;
    for (i, s) in panel.series.iter().enumerate() {
        let (r, g, b) = s.color.unwrap_or(PALETTE[i % PALETTE.len()]);
        let color = RGBColor(r, g, b);
        if let Some(ci) = &s.ci95 {
            let upper = s.x.iter().zip(&s.mean).zip(ci).map(|((&x, &m), &h)| (x, m + h));
            let lower = s.x.iter().zip(&s.mean).zip(ci).map(|((&x, &m), &h)| (x, m - h)).rev();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    upper.chain(lower).collect::<Vec<_>>(),
                    color.mix(BAND_ALPHA).filled(),
                )))
                .map_err(|e| err(&e))?;
        }
        chart
            .draw_series(LineSeries::new(s.x.iter().copied().zip(s.mean.iter().copied()), color.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3)));
    }
    let position = match spec.legend {
        LegendPosition::UpperLeft => SeriesLabelPosition::UpperLeft,
        LegendPosition::UpperRight => SeriesLabelPosition::UpperRight,
        LegendPosition::LowerLeft => SeriesLabelPosition::LowerLeft,
        LegendPosition::LowerRight => SeriesLabelPosition::LowerRight,
    };
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FAMILY, px(16.0)))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .draw()
        .map_err(|e| err(&e))?;
    Ok(())
}

/// Axis tick text: whole numbers with thousands separators (`10,000`), one decimal otherwise.
fn tick(v: f64) -> String {
    if v.fract().abs() < 1e-9 && v.abs() < 1e15 {
        let s = crate::markdown::thousands(v.abs().round() as u64);
        if v < 0.0 {
            format!("-{s}")
        } else {
            s
        }
    } else {
        format!("{v:.1}")
    }
}

/// Data extent over means and bands, padded 5% (and widened if flat) so lines do not touch the
/// frame.
fn extent(series: &[Series]) -> (f64, f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for (i, (&x, &m)) in s.x.iter().zip(&s.mean).enumerate() {
            let h = s.ci95.as_ref().map_or(0.0, |c| c[i]);
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(m - h);
            y1 = y1.max(m + h);
        }
    }
    if x1 <= x0 {
        (x0, x1) = (x0 - 1.0, x1 + 1.0);
    }
    if y1 <= y0 {
        (y0, y1) = (y0 - 1.0, y1 + 1.0);
    }
    let pad = 0.05 * (y1 - y0);
    (x0, x1, y0 - pad, y1 + pad)
}
