//! The learning-curve figure of one environment: a panel per measure (failed plans, training
//! solve rate, selected predicates), in each a line per series over the iterations, each
//! iteration once and in order: the mean over the seeds that reached it, a band of ± one
//! std, and — since seeds stop learning at different iterations — the line dashed and the
//! number of seeds written where fewer than all of them remain, so that a mean over fewer
//! seeds is never passed off as the mean over all.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::plots::{
    Chart, PlotError, Scaled, Swatch, axis, colour, count_ticks, draw_legend, err, percent_ticks, with_legend,
};

/// One iteration of a curve.
#[derive(Clone, Debug, PartialEq)]
pub struct CurvePoint {
    pub x: f64,
    pub mean: f64,
    /// Population std over the seeds that reached it.
    pub std: f64,
    /// How many seeds reached it.
    pub n: usize,
}

/// One series' curve: its name, how many seeds it has, its points by iteration.
#[derive(Clone, Debug)]
pub struct Line {
    pub name: String,
    pub seeds: usize,
    pub points: Vec<CurvePoint>,
}

/// What a panel's y axis shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    /// A count: from 0, whole-number ticks.
    Count,
    /// A percentage: 0 to 100.
    Percent,
}

/// One panel: its y label, axis, lines.
#[derive(Clone, Debug)]
pub struct Panel {
    pub label: String,
    pub scale: Scale,
    pub lines: Vec<Line>,
}

/// One environment's learning curves.
#[derive(Clone, Debug)]
pub struct Curves {
    pub title: String,
    pub panels: Vec<Panel>,
}

impl Curves {
    /// The series, in the order of their first appearance.
    pub fn names(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for l in self.panels.iter().flat_map(|p| &p.lines) {
            if !out.contains(&l.name) {
                out.push(l.name.clone());
            }
        }
        out
    }

    /// Each series' legend label, with its number of seeds.
    fn legend(&self) -> Vec<(String, usize)> {
        let names = self.names();
        names
            .iter()
            .map(|n| {
                let seeds = self.panels.iter().flat_map(|p| &p.lines).find(|l| &l.name == n).map_or(0, |l| l.seeds);
                (format!("{n} ({seeds} seed{})", if seeds == 1 { "" } else { "s" }), seeds)
            })
            .collect()
    }
}

/// The panel's axes: the y axis' top and ticks (percentages to 100, counts to a whole number
/// above the band), and the iterations'.
fn ranges(p: &Panel) -> ((f64, Vec<f64>), (f64, Vec<f64>)) {
    let pts = || p.lines.iter().flat_map(|l| &l.points);
    let x_max = pts().map(|q| q.x).fold(0.0, f64::max);
    let y = match p.scale {
        Scale::Percent => percent_ticks(),
        Scale::Count => count_ticks(pts().map(|q| q.mean + q.std).fold(0.0, f64::max), 6),
    };
    (y, count_ticks(x_max, 10))
}

/// One line: its band, then its mean — solid between iterations all seeds reached, dashed
/// where fewer did, with their number written at each point where it changes.
fn draw_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    s: Scaled,
    line: &Line,
    col: RGBColor,
    top: f64,
) -> Result<(), PlotError> {
    let pts = &line.points;
    let hi = |q: &CurvePoint| (q.mean + q.std).min(top);
    let lo = |q: &CurvePoint| (q.mean - q.std).max(0.0);
    if pts.len() > 1 {
        let band: Vec<(f64, f64)> =
            pts.iter().map(|q| (q.x, hi(q))).chain(pts.iter().rev().map(|q| (q.x, lo(q)))).collect();
        chart.draw_series(std::iter::once(Polygon::new(band, col.mix(0.18).filled()))).map_err(err)?;
    } else if let Some(q) = pts.first().filter(|q| q.std > 0.0) {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(q.x, lo(q)), (q.x, hi(q))],
                col.stroke_width(s.u(1.0)),
            )))
            .map_err(err)?;
    }
    let full = |q: &CurvePoint| q.n >= line.seeds;
    // Runs of consecutive points that all seeds reached, as one solid line each; the steps
    // between two points of which one has fewer seeds, dashed.
    let mut solid: Vec<(f64, f64)> = Vec::new();
    for (k, q) in pts.iter().enumerate() {
        if full(q) {
            solid.push((q.x, q.mean));
        }
        let last = k + 1 == pts.len();
        if (!full(q) || last) && !solid.is_empty() {
            let run = std::mem::take(&mut solid);
            chart.draw_series(std::iter::once(PathElement::new(run, col.stroke_width(s.u(2.0))))).map_err(err)?;
        }
        if let Some(next) = pts.get(k + 1).filter(|nx| !(full(q) && full(nx))) {
            let step = [(q.x, q.mean), (next.x, next.mean)];
            chart
                .draw_series(DashedLineSeries::new(step, s.u(5.0), s.u(4.0), col.stroke_width(s.u(2.0))))
                .map_err(err)?;
        }
    }
    chart.draw_series(pts.iter().map(|q| Circle::new((q.x, q.mean), s.u(3.0), col.filled()))).map_err(err)?;
    let style = s.font(11.0).color(&col).pos(Pos::new(HPos::Center, VPos::Bottom));
    for (k, q) in pts.iter().enumerate() {
        let changed = k == 0 || pts[k - 1].n != q.n;
        if !full(q) && changed {
            let text = Text::new(format!("n={}", q.n), (0, -s.px(5.0)), style.clone());
            chart.draw_series(std::iter::once(EmptyElement::at((q.x, q.mean)) + text)).map_err(err)?;
        }
    }
    Ok(())
}

/// The figure: a panel per measure side by side, the legend beside them.
pub fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: Scaled, c: &Curves) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(err)?;
    let root = root.margin(s.u(8.0), 0, 0, 0).titled(&c.title, s.font(22.0)).map_err(err)?;
    let names = c.names();
    let legend = c.legend();
    let labels: Vec<String> = legend.iter().map(|(l, _)| l.clone()).collect();
    let (plots, side) = with_legend(&root, s, &labels);
    let areas = plots.split_evenly((1, c.panels.len().max(1)));
    for (area, panel) in areas.iter().zip(&c.panels) {
        let ((y_top, y_ticks), (x_top, x_ticks)) = ranges(panel);
        let mut chart = ChartBuilder::on(area)
            .margin(s.u(10.0))
            .x_label_area_size(s.u(42.0))
            .y_label_area_size(s.u(52.0))
            .build_cartesian_2d(axis(x_top, x_ticks), axis(y_top, y_ticks))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("iteration")
            .y_desc(&panel.label)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .axis_desc_style(s.font(15.0))
            .label_style(s.font(13.0))
            .draw()
            .map_err(err)?;
        for line in &panel.lines {
            draw_line(&mut chart, s, line, colour(&line.name, &names), y_top)?;
        }
    }
    let entries: Vec<(String, RGBColor)> =
        legend.into_iter().zip(&names).map(|((label, _), n)| (label, colour(n, &names))).collect();
    draw_legend(&side, s, &entries, Swatch::Line, s.px(14.0))?;
    let note = s.font(11.0).color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center));
    let below = s.px(24.0 + 24.0 * entries.len() as f64);
    for (k, text) in ["band: ± 1 std over seeds", "dashed, n=k: fewer seeds"].iter().enumerate() {
        side.draw(&Text::new(text.to_string(), (s.px(8.0), below + s.px(16.0 * k as f64)), note.clone()))
            .map_err(err)?;
    }
    root.present().map_err(err)
}
