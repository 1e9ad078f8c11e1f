//! The report's figures, each as SVG and as PNG at print resolution (3× the SVG's pixels,
//! fonts and strokes scaled alike, tagged 288 dpi so that it opens at the SVG's size):
//! grouped bars per environment with error bars (success, paper Fig. 4 top; planning budget
//! used, Fig. 4 bottom), the same bars faded under a strip of one dot per seed (so that one
//! failed seed shows as a dot, not only as a wider error bar), and learning curves per
//! environment (`curves.rs`). Percentages run from 0 to 100 %, counts have whole-number
//! ticks, and legends sit beside the plot, where they cover no data. Text is set in DejaVu
//! Sans, bundled, so no system fonts are needed.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

pub use super::curves::{CurvePoint, Curves, Line, Panel, Scale};
use crate::exit::Exit;

/// How many PNG pixels stand for one SVG pixel.
pub const PNG_SCALE: f64 = 3.0;
/// The resolution the PNGs declare: the SVG's 96 px per inch, times [`PNG_SCALE`].
pub const PNG_DPI: f64 = 96.0 * PNG_SCALE;

/// Grouped bars: one group per environment, one bar per series, mean ± std.
#[derive(Clone, Debug)]
pub struct Bars {
    pub title: String,
    pub y_desc: String,
    /// The top of the y axis (100 for a percentage): error bars are cut there.
    pub y_max: f64,
    pub envs: Vec<String>,
    /// The series: approaches, with their configuration when the report holds several.
    pub approaches: Vec<String>,
    /// `values[e][a]`: (mean, std) of series `a` in environment `e`, if it ran there.
    pub values: Vec<Vec<Option<(f64, f64)>>>,
}

/// Bars with a strip of dots over them: `points[e][a]` holds, per seed of series `a` in
/// environment `e`, its offset in [-0.5, 0.5) across the bar and its value.
#[derive(Clone, Debug)]
pub struct Strip {
    pub bars: Bars,
    pub points: Vec<Vec<Vec<(f64, f64)>>>,
}

/// The sizes of one rendering: every length and font size of a figure goes through it, so
/// the PNG is the SVG enlarged, not the SVG's layout with small text.
#[derive(Clone, Copy, Debug)]
pub struct Scaled(pub f64);

impl Scaled {
    pub fn px(self, x: f64) -> i32 {
        (x * self.0).round() as i32
    }
    pub fn u(self, x: f64) -> u32 {
        (x * self.0).round().max(1.0) as u32
    }
    pub fn font(self, size: f64) -> FontDesc<'static> {
        ("sans-serif", size * self.0).into_font()
    }
}

/// A colour per approach, the same in every figure; a series of an approach's second or
/// later configuration is that colour darkened or lightened.
pub fn colour(series: &str, all: &[String]) -> RGBColor {
    let approach = super::groups::approach_of(series);
    let base = match approach {
        "ours" => RGBColor(31, 119, 180),
        "oracle" => RGBColor(44, 160, 44),
        "no-invent" => RGBColor(127, 127, 127),
        "sym-pred" => RGBColor(255, 127, 14),
        "ablate-op" => RGBColor(148, 103, 189),
        "vila" => RGBColor(214, 39, 40),
        "maple" => RGBColor(140, 86, 75),
        _ => RGBColor(23, 190, 207),
    };
    let siblings: Vec<&String> = all.iter().filter(|s| super::groups::approach_of(s) == approach).collect();
    let k = siblings.iter().position(|s| *s == series).unwrap_or(0);
    let shade = |x: u8, f: f64| if f < 0.0 { (x as f64 * (1.0 + f)) as u8 } else { x + ((255 - x) as f64 * f) as u8 };
    let f = [0.0, -0.4, 0.45, -0.65, 0.7][k % 5];
    RGBColor(shade(base.0, f), shade(base.1, f), shade(base.2, f))
}

/// Registers the bundled font plotters draws text with (once per process).
pub(crate) fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // DejaVu Sans is a valid font: registering it cannot fail.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

/// What went wrong drawing a figure: plotters' backend errors are generic over the backend,
/// so the figure writers keep their message.
#[derive(Debug)]
pub struct PlotError(String);

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PlotError {}

/// A plotting error as the figure writers return it.
pub(crate) fn err(e: impl std::fmt::Display) -> PlotError {
    PlotError(e.to_string())
}

/// A linear axis with ticks at given values only (plotters picks its own, fractional ones
/// on a count axis).
#[derive(Clone, Debug)]
pub struct Axis {
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
}

impl Ranged for Axis {
    type ValueType = f64;
    type FormatOption = DefaultFormatting;

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let t = if self.hi > self.lo { (v - self.lo) / (self.hi - self.lo) } else { 0.5 };
        limit.0 + ((limit.1 - limit.0) as f64 * t).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        // The ticks are the bold mesh lines; no light lines between them.
        if hint.weight().allow_light_points() { Vec::new() } else { self.ticks.clone() }
    }
}

pub type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<Axis, Axis>>;

/// Whole-number ticks from 0 covering `max`: a step of 1, 2 or 5 × 10^k giving at most
/// `most` steps; the axis' top and its ticks.
pub fn count_ticks(max: f64, most: usize) -> (f64, Vec<f64>) {
    let max = max.max(1.0);
    let mut step = 1.0;
    'find: for p in 0..12 {
        for m in [1.0, 2.0, 5.0] {
            step = m * 10f64.powi(p);
            if (max / step).ceil() as usize <= most {
                break 'find;
            }
        }
    }
    let top = (max / step).ceil() * step;
    (top, (0..=((top / step) as usize)).map(|i| i as f64 * step).collect())
}

/// A percentage axis: 0 to 100 in steps of 20.
pub fn percent_ticks() -> (f64, Vec<f64>) {
    (100.0, (0..=5).map(|i| i as f64 * 20.0).collect())
}

/// An axis over `0..top` with `ticks`.
pub fn axis(top: f64, ticks: Vec<f64>) -> Axis {
    Axis { lo: 0.0, hi: top, ticks }
}

/// The width of a legend of `labels` in font `size`, swatch and padding included.
fn legend_width<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: Scaled, labels: &[String], size: f64) -> u32 {
    let style = TextStyle::from(s.font(size));
    let widest = labels.iter().filter_map(|l| root.estimate_text_size(l, &style).ok()).map(|(w, _)| w).max();
    widest.unwrap_or(0) + s.u(48.0)
}

/// A legend entry's swatch: a filled box (bars) or a line (curves).
#[derive(Clone, Copy)]
pub enum Swatch {
    Box,
    Line,
}

/// Splits `root` into the plot and, on its right, a column for a legend of `labels`.
pub fn with_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: Scaled,
    labels: &[String],
) -> (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>) {
    let w = root.dim_in_pixel().0;
    let lw = legend_width(root, s, labels, 14.0).min(w / 2);
    root.split_horizontally(w - lw)
}

/// Draws a legend of `(label, colour)` entries into `area` (beside the plot, from its top).
pub fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: Scaled,
    entries: &[(String, RGBColor)],
    swatch: Swatch,
    top: i32,
) -> Result<(), PlotError> {
    let style = s.font(14.0).color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center));
    for (i, (label, c)) in entries.iter().enumerate() {
        let y = top + s.px(12.0 + 24.0 * i as f64);
        let x = s.px(8.0);
        match swatch {
            Swatch::Box => area
                .draw(&Rectangle::new([(x, y - s.px(6.0)), (x + s.px(16.0), y + s.px(6.0))], c.filled()))
                .map_err(err)?,
            Swatch::Line => area
                .draw(&PathElement::new(vec![(x, y), (x + s.px(18.0), y)], c.stroke_width(s.u(2.5))))
                .map_err(err)?,
        }
        area.draw(&Text::new(label.clone(), (x + s.px(26.0), y), style.clone())).map_err(err)?;
    }
    Ok(())
}

/// The bars' chart with its axes drawn.
fn bar_chart<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    s: Scaled,
    b: &Bars,
) -> Result<Chart<'a, DB>, PlotError> {
    let n = b.envs.len().max(1) as f64;
    let (top, ticks) = if b.y_max == 100.0 { percent_ticks() } else { count_ticks(b.y_max, 6) };
    let mut chart = ChartBuilder::on(area)
        .margin(s.u(14.0))
        .x_label_area_size(s.u(62.0))
        .y_label_area_size(s.u(64.0))
        .build_cartesian_2d(axis(n, Vec::new()), axis(top, ticks))
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .y_desc(&b.y_desc)
        .y_label_formatter(&|y| format!("{y:.0}"))
        .axis_desc_style(s.font(17.0))
        .label_style(s.font(15.0))
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// Bar `j`'s width and left edge in environment `i`.
fn slot(b: &Bars, i: usize, j: usize) -> (f64, f64) {
    let width = 0.8 / b.approaches.len().max(1) as f64;
    (width, i as f64 + 0.1 + j as f64 * width)
}

/// `c` two-thirds of the way to white, opaque so that the grid does not show through.
fn pale(c: RGBColor) -> RGBColor {
    let up = |x: u8| x + ((255 - x) as f64 * 0.65) as u8;
    RGBColor(up(c.0), up(c.1), up(c.2))
}

/// Series `j`'s bars with their error bars (± one std, with caps, cut at the axis' ends);
/// faded under a strip.
fn approach_bars<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    s: Scaled,
    b: &Bars,
    j: usize,
    faded: bool,
) -> Result<(), PlotError> {
    let c = colour(&b.approaches[j], &b.approaches);
    let fill = if faded { pale(c).filled() } else { c.filled() };
    let width = slot(b, 0, j).0;
    let bars: Vec<(f64, f64, f64)> = b
        .values
        .iter()
        .enumerate()
        .filter_map(|(i, row)| row.get(j).copied().flatten().map(|(m, sd)| (slot(b, i, j).1, m, sd)))
        .collect();
    chart
        .draw_series(bars.iter().map(|&(x, m, _)| Rectangle::new([(x, 0.0), (x + width * 0.9, m.min(b.y_max))], fill)))
        .map_err(err)?;
    let cap = width * 0.2;
    let line = BLACK.stroke_width(s.u(1.0));
    chart
        .draw_series(bars.iter().filter(|b| b.2 > 0.0).flat_map(|&(x, m, sd)| {
            let xc = x + width * 0.45;
            let (lo, hi) = ((m - sd).max(0.0), (m + sd).min(b.y_max));
            [
                PathElement::new(vec![(xc, lo), (xc, hi)], line),
                PathElement::new(vec![(xc - cap, hi), (xc + cap, hi)], line),
                PathElement::new(vec![(xc - cap, lo), (xc + cap, lo)], line),
            ]
        }))
        .map_err(err)?;
    Ok(())
}

/// The strip's dots of series `j`: its colour, outlined, spread across its bar.
fn approach_dots<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    s: Scaled,
    st: &Strip,
    j: usize,
) -> Result<(), PlotError> {
    let c = colour(&st.bars.approaches[j], &st.bars.approaches);
    let dots: Vec<(f64, f64)> = st
        .points
        .iter()
        .enumerate()
        .flat_map(|(i, row)| {
            let (width, x) = slot(&st.bars, i, j);
            row.get(j).into_iter().flatten().map(move |&(off, y)| (x + width * (0.45 + 0.7 * off), y))
        })
        .collect();
    let r = s.u(4.0);
    chart
        .draw_series(
            dots.iter().flat_map(|&p| [Circle::new(p, r, c.filled()), Circle::new(p, r, BLACK.stroke_width(s.u(1.0)))]),
        )
        .map_err(err)?;
    Ok(())
}

/// Grouped bars, and the strip's dots over them when there is one; the legend beside them.
fn draw_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: Scaled,
    b: &Bars,
    strip: Option<&Strip>,
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(err)?;
    let root = root.margin(s.u(8.0), 0, 0, 0).titled(&b.title, s.font(24.0)).map_err(err)?;
    let (plot, side) = with_legend(&root, s, &b.approaches);
    let mut chart = bar_chart(&plot, s, b)?;
    for j in 0..b.approaches.len() {
        approach_bars(&mut chart, s, b, j, strip.is_some())?;
    }
    if let Some(st) = strip {
        for j in 0..b.approaches.len() {
            approach_dots(&mut chart, s, st, j)?;
        }
    }
    let style = s.font(17.0).color(&BLACK).pos(Pos::new(HPos::Center, VPos::Top));
    for (i, env) in b.envs.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(i as f64 + 0.5, 0.0));
        plot.draw(&Text::new(env.clone(), (px, py + s.px(6.0)), style.clone())).map_err(err)?;
    }
    // The axis' name, drawn here rather than by plotters, which would set it over the
    // environments' names.
    let (left, bottom) = chart.backend_coord(&(0.0, 0.0));
    let (right, _) = chart.backend_coord(&(b.envs.len().max(1) as f64, 0.0));
    plot.draw(&Text::new("environment", ((left + right) / 2, bottom + s.px(32.0)), style.clone())).map_err(err)?;
    let entries: Vec<(String, RGBColor)> = b.approaches.iter().map(|a| (a.clone(), colour(a, &b.approaches))).collect();
    draw_legend(&side, s, &entries, Swatch::Box, s.px(14.0))?;
    root.present().map_err(err)
}

/// A figure of the report.
pub enum Figure {
    Bars(Bars),
    Strip(Strip),
    Curves(Curves),
}

/// A rough width of a legend of `labels`, in SVG pixels, before anything is drawn.
fn legend_guess(labels: &[String]) -> u32 {
    48 + 8 * labels.iter().map(|l| l.chars().count() as u32).max().unwrap_or(0)
}

impl Figure {
    /// The SVG's size in pixels.
    fn size(&self) -> (u32, u32) {
        match self {
            Figure::Bars(b) | Figure::Strip(Strip { bars: b, .. }) => {
                ((240 + 150 * b.envs.len() as u32).max(520) + legend_guess(&b.approaches), 460)
            }
            Figure::Curves(c) => (340 * c.panels.len().max(1) as u32 + legend_guess(&c.names()), 380),
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, s: Scaled) -> Result<(), PlotError> {
        match self {
            Figure::Bars(b) => draw_bars(root, s, b, None),
            Figure::Strip(st) => draw_bars(root, s, &st.bars, Some(st)),
            Figure::Curves(c) => super::curves::draw(root, s, c),
        }
    }

    /// Writes `dir/STEM.svg` and `dir/STEM.png` (at [`PNG_SCALE`] × the SVG's size).
    pub fn save(&self, dir: &Path, stem: &str) -> Result<(), Exit> {
        fonts();
        let (w, h) = self.size();
        let fail = |e: PlotError| Exit::input(format!("cannot draw {stem}: {e}"));
        let mut svg = String::new();
        self.draw(&SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area(), Scaled(1.0)).map_err(fail)?;
        crate::cmd::files::write_atomic(&dir.join(format!("{stem}.svg")), &svg)?;
        let s = Scaled(PNG_SCALE);
        let (pw, ph) = (s.u(w as f64), s.u(h as f64));
        let mut rgb = vec![255u8; (pw * ph * 3) as usize];
        self.draw(&BitMapBackend::with_buffer(&mut rgb, (pw, ph)).into_drawing_area(), s).map_err(fail)?;
        let png = dir.join(format!("{stem}.png"));
        let image = image::RgbImage::from_raw(pw, ph, rgb).expect("the buffer has w × h pixels");
        let mut bytes = Vec::new();
        image
            .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
            .map_err(|e| Exit::input(format!("cannot write {}: {e}", png.display())))?;
        std::fs::write(&png, with_dpi(&bytes, PNG_DPI))
            .map_err(|e| Exit::input(format!("cannot write {}: {e}", png.display())))
    }
}

/// The CRC-32 of PNG chunks (ISO 3309, as zlib computes it).
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 == 1 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// `png` with a `pHYs` chunk saying `dpi` after its header, so that viewers and TeX place it
/// at its print size; the image encoder writes none.
fn with_dpi(png: &[u8], dpi: f64) -> Vec<u8> {
    // The signature (8 bytes) and the IHDR chunk (4 + 4 + 13 + 4 bytes) come first.
    const AFTER_IHDR: usize = 33;
    if png.len() < AFTER_IHDR || &png[12..16] != b"IHDR" {
        return png.to_vec();
    }
    let per_metre = (dpi / 0.0254).round() as u32;
    let mut chunk = b"pHYs".to_vec();
    chunk.extend(per_metre.to_be_bytes());
    chunk.extend(per_metre.to_be_bytes());
    chunk.push(1);
    let mut out = png[..AFTER_IHDR].to_vec();
    out.extend(9u32.to_be_bytes());
    out.extend(&chunk);
    out.extend(crc32(&chunk).to_be_bytes());
    out.extend(&png[AFTER_IHDR..]);
    out
}

/// The resolution a PNG declares in its `pHYs` chunk, in dots per inch.
#[cfg(test)]
pub fn png_dpi(png: &[u8]) -> Option<f64> {
    let at = png.windows(4).position(|w| w == b"pHYs")?;
    let ppm = u32::from_be_bytes(png.get(at + 4..at + 8)?.try_into().ok()?);
    (png.get(at + 12) == Some(&1)).then_some(ppm as f64 * 0.0254)
}

#[cfg(test)]
#[path = "plots_tests.rs"]
mod tests;
