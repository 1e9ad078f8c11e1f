//! The log-log plot of `bench growth`, one PNG per environment: a panel per axis, each cost's
//! mean per point over its value at the smallest point (so the costs share one axis and their
//! slopes compare), with a dashed line of slope 1. Text is set in DejaVu Sans, bundled.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::growth_table::{Cost, EnvGrowth};
use crate::cmd::report::plots::{PlotError, err, fonts};
use crate::exit::Exit;

const WIDTH: u32 = 460;
const HEIGHT: u32 = 400;

fn colour(c: Cost) -> RGBColor {
    match c {
        Cost::Learn => RGBColor(31, 119, 180),
        Cost::Selection => RGBColor(148, 103, 189),
        Cost::Evals => RGBColor(44, 160, 44),
        Cost::Interactions => RGBColor(255, 127, 14),
    }
}

/// One panel's lines: the cost, its exponent, its points relative to the first.
type Lines = Vec<(Cost, Option<f64>, Vec<(f64, f64)>)>;

/// A panel: its lines, and the sizes where learning was stopped with the time it had taken
/// then relative to the first learning time (a lower bound).
struct Panel {
    lines: Lines,
    stopped: Vec<(f64, f64)>,
}

fn panel(g: &EnvGrowth, axis: super::growth::Axis) -> Panel {
    let mut learn_first = None;
    let lines = g
        .costs()
        .iter()
        .map(|&c| {
            let means = g.means(axis, c);
            let first = means.first().map_or(1.0, |p| p.1);
            if c == Cost::Learn {
                learn_first = Some(first);
            }
            let rel = means.iter().filter(|p| p.1 > 0.0 && first > 0.0).map(|&(x, y)| (x, y / first)).collect();
            (c, g.exponent(axis, c), rel)
        })
        .collect();
    let stopped = match learn_first {
        Some(first) if first > 0.0 => g.stopped(axis).into_iter().map(|(x, s)| (x, s / first)).collect(),
        _ => Vec::new(),
    };
    Panel { lines, stopped }
}

/// Draws in ln–ln coordinates (the axes label the sizes and ratios themselves), so the x
/// axis can name exactly the sizes measured.
fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, x_desc: &str, panel: &Panel) -> Result<(), PlotError> {
    let lines = &panel.lines;
    let pts = || lines.iter().flat_map(|l| l.2.iter()).chain(&panel.stopped);
    let (x0, x1) = pts().fold((f64::INFINITY, 0f64), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let one_size = !(x0.is_finite() && x1 > x0);
    let (x0, x1) = if one_size { (x0.min(x1).max(1.0), x0.min(x1).max(1.0) * 2.0) } else { (x0, x1) };
    let y1 = pts().map(|p| p.1).fold(x1 / x0, f64::max);
    let y0 = pts().map(|p| p.1).fold(1.0, f64::min);
    let pad = 0.08 * (x1 / x0).ln();
    let (yl0, yl1) = (y0.ln() - 0.1, y1.ln() + 0.35 * (y1 / y0).ln().max(1.0));
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        // Headroom above for the legend.
        .build_cartesian_2d(x0.ln() - pad..x1.ln() + pad, yl0..yl1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(0)
        .y_labels(0)
        .x_desc(x_desc)
        .y_desc("cost ÷ cost at the smallest size")
        .axis_desc_style(("sans-serif", 15))
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    let mut sizes: Vec<f64> = pts().map(|p| p.0).collect();
    sizes.sort_by(f64::total_cmp);
    sizes.dedup();
    let xl0 = x0.ln() - pad;
    ticks(area, &chart, &sizes, |s| (s.ln(), yl0), (HPos::Center, VPos::Top), (0, 5))?;
    // Powers of two: every doubling a line, so slopes read off against the grid.
    let doublings: Vec<f64> = (-6..=12).map(|k| 2f64.powi(k)).filter(|v| (yl0..yl1).contains(&v.ln())).collect();
    let light = RGBColor(225, 225, 225);
    chart
        .draw_series(doublings.iter().map(|v| PathElement::new(vec![(xl0, v.ln()), (x1.ln() + pad, v.ln())], light)))
        .map_err(err)?;
    ticks(area, &chart, &doublings, |v| (xl0, v.ln()), (HPos::Right, VPos::Center), (-5, 0))?;
    let grey = RGBColor(150, 150, 150);
    let ln = |(x, y): (f64, f64)| (x.ln(), y.ln());
    if !one_size {
        chart
            .draw_series(DashedLineSeries::new([ln((x0, 1.0)), ln((x1, x1 / x0))], 6, 4, grey.stroke_width(1)))
            .map_err(err)?
            .label("slope 1")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], grey.stroke_width(1)));
    }
    for (cost, b, pts) in lines {
        let col = colour(*cost);
        let label = match b {
            Some(b) => format!("{} (b = {b:.2})", cost.name()),
            None => cost.name().to_string(),
        };
        chart
            .draw_series(LineSeries::new(pts.iter().copied().map(ln), col.stroke_width(2)).point_size(3))
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2)));
    }
    stopped_marks(&mut chart, panel)?;
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(err)
}

/// Learning that was stopped: a hollow triangle at the time it had taken, joined dashed to
/// the last finished point.
fn stopped_marks<DB: DrawingBackend>(chart: &mut LnChart<'_, DB>, panel: &Panel) -> Result<(), PlotError> {
    let Some(&(x, y)) = panel.stopped.first() else { return Ok(()) };
    let col = colour(Cost::Learn);
    let last = panel.lines.iter().find(|l| l.0 == Cost::Learn).and_then(|l| l.2.last().copied());
    if let Some((lx, ly)) = last {
        chart
            .draw_series(DashedLineSeries::new([(lx.ln(), ly.ln()), (x.ln(), y.ln())], 4, 4, col.stroke_width(1)))
            .map_err(err)?;
    }
    chart
        .draw_series(panel.stopped.iter().map(|&(x, y)| TriangleMarker::new((x.ln(), y.ln()), 7, col.stroke_width(2))))
        .map_err(err)?
        .label("learning stopped at the timeout (at least)")
        .legend(move |(x, y)| TriangleMarker::new((x + 8, y), 6, col.stroke_width(2)));
    Ok(())
}

type LnChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// Labelled ticks at `values`, placed at `at(value)` on the chart and pointing `dir` (pixels)
/// out from the axis, the text anchored at `anchor`.
fn ticks<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    chart: &LnChart<'_, DB>,
    values: &[f64],
    at: impl Fn(f64) -> (f64, f64),
    anchor: (HPos, VPos),
    dir: (i32, i32),
) -> Result<(), PlotError> {
    let (bx, by) = area.get_base_pixel();
    let style = ("sans-serif", 13).into_font().color(&BLACK).pos(Pos::new(anchor.0, anchor.1));
    for &v in values {
        let (px, py) = chart.backend_coord(&at(v));
        let (px, py) = (px - bx, py - by);
        area.draw(&PathElement::new(vec![(px, py), (px + dir.0, py + dir.1)], BLACK.stroke_width(1))).map_err(err)?;
        let text = if v.fract() == 0.0 { format!("{v:.0}") } else { format!("{v}") };
        area.draw(&Text::new(text, (px + dir.0 + dir.0.signum() * 2, py + dir.1 + dir.1.signum() * 2), style.clone()))
            .map_err(err)?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, g: &EnvGrowth) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(&format!("{}: how learning cost grows", g.env), ("sans-serif", 22)).map_err(err)?;
    let axes = g.axes();
    let areas = root.split_evenly((1, axes.len().max(1)));
    for (area, axis) in areas.iter().zip(axes) {
        draw_panel(area, axis.name(), &panel(g, axis))?;
    }
    root.present().map_err(err)
}

/// Writes `g`'s plot to `path` (PNG).
pub(super) fn save(path: &Path, g: &EnvGrowth) -> Result<(), Exit> {
    fonts();
    let (w, h) = (WIDTH * g.axes().len().max(1) as u32, HEIGHT);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    draw(&BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area(), g)
        .map_err(|e| Exit::input(format!("cannot draw {}: {e}", path.display())))?;
    // Written beside and renamed, so an interrupted run never leaves half a PNG.
    let tmp = path.with_extension("png.tmp");
    image::RgbImage::from_raw(w, h, rgb)
        .expect("the buffer has w × h pixels")
        .save_with_format(&tmp, image::ImageFormat::Png)
        .map_err(|e| Exit::input(format!("cannot write {}: {e}", tmp.display())))?;
    std::fs::rename(&tmp, path).map_err(|e| Exit::input(format!("cannot write {}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::super::growth::{Axis, Measured, Outcome, Point};
    use super::*;

    #[test]
    fn a_plot_has_a_panel_per_axis_with_each_cost_drawn() {
        let m = |s: f64| {
            {
                Outcome::Done(Measured {
                    learn_s: s,
                    selection_s: f64::NAN,
                    score_evals: 10.0 * s,
                    interactions: 5.0 * s,
                    iterations: 1.0,
                })
            }
        };
        let p =
            |axis, size: f64| Point { axis, label: String::new(), tasks: 5, objects: vec![2], size, extra: Vec::new() };
        let g = EnvGrowth {
            env: "cover".into(),
            seeds: vec![1],
            points: vec![p(Axis::Tasks, 5.0), p(Axis::Tasks, 10.0), p(Axis::Objects, 3.5), p(Axis::Objects, 7.0)],
            runs: vec![
                vec![(1, m(1.0))],
                vec![(1, m(2.5))],
                vec![(1, m(1.0))],
                vec![(1, Outcome::TimedOut(600.0, String::new()))],
            ],
        };
        let l = panel(&g, Axis::Tasks).lines;
        assert_eq!(l[0].2, vec![(5.0, 1.0), (10.0, 2.5)]);
        // Objects: learning stopped at 600 s where the first point took 1 s.
        assert_eq!(panel(&g, Axis::Objects).stopped, vec![(7.0, 600.0)]);
        // No run recorded a selection time: no line for it.
        assert_eq!(l.iter().map(|l| l.0).collect::<Vec<_>>(), vec![Cost::Learn, Cost::Evals, Cost::Interactions]);
        let dir = std::env::temp_dir().join(format!("vispred-growth-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("growth-cover.png");
        save(&path, &g).unwrap();
        let png = image::open(&path).unwrap().to_rgb8();
        assert_eq!(png.dimensions(), (2 * WIDTH, HEIGHT));
        for c in g.costs() {
            let RGBColor(r, g, b) = colour(c);
            assert!(png.pixels().any(|p| p.0 == [r, g, b]), "{c:?} not drawn");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
