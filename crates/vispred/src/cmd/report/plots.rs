//! The report's figures, each as PNG and SVG: grouped bars per environment with error bars
//! (success, paper Fig. 4 top; planning budget used, Fig. 4 bottom), the same bars faded
//! under a strip of one dot per seed (success per seed, so that one failed seed shows as a
//! dot, not only as a wider error bar), and learning curves per environment (failed plans,
//! solve rate and selected predicates per iteration, appendix Fig. 7). Text is set in DejaVu Sans, bundled, so no system fonts are needed.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::exit::Exit;

/// Grouped bars: one group per environment, one bar per approach, mean ± std.
#[derive(Clone, Debug)]
pub struct Bars {
    pub title: String,
    pub y_desc: String,
    /// The y axis runs to this (100 for a percentage) unless a bar is taller.
    pub y_max: f64,
    pub envs: Vec<String>,
    pub approaches: Vec<String>,
    /// `values[e][a]`: (mean, std) of approach `a` in environment `e`, if it ran there.
    pub values: Vec<Vec<Option<(f64, f64)>>>,
}

/// Bars with a strip of dots over them: `points[e][a]` holds, per seed of approach `a` in
/// environment `e`, its offset in [-0.5, 0.5) across the bar and its value.
#[derive(Clone, Debug)]
pub struct Strip {
    pub bars: Bars,
    pub points: Vec<Vec<Vec<(f64, f64)>>>,
}

/// One approach's line: its name and (x, y) points.
pub type Line = (String, Vec<(f64, f64)>);

/// One environment's learning curves: panels of (y label, lines).
#[derive(Clone, Debug)]
pub struct Curves {
    pub title: String,
    pub panels: Vec<(String, Vec<Line>)>,
}

/// A colour per approach, the same in every figure.
fn colour(approach: &str) -> RGBColor {
    match approach {
        "ours" => RGBColor(31, 119, 180),
        "oracle" => RGBColor(44, 160, 44),
        "no-invent" => RGBColor(127, 127, 127),
        "sym-pred" => RGBColor(255, 127, 14),
        "ablate-op" => RGBColor(148, 103, 189),
        "vila" => RGBColor(214, 39, 40),
        "maple" => RGBColor(140, 86, 75),
        _ => RGBColor(23, 190, 207),
    }
}

/// Registers the bundled font plotters draws text with (once per process).
pub(crate) fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // DejaVu Sans is a valid font: registering it cannot fail.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

/// A plotting error as the message the figure writers return.
pub(crate) fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

type Chart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// The series' legend, boxed, at the upper right.
fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>, size: u32) -> Result<(), String> {
    chart
        .configure_series_labels()
        .label_font(("sans-serif", size))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)
}

/// The bars' chart with its axes drawn.
fn bar_chart<'a, DB: DrawingBackend + 'a>(root: &'a DrawingArea<DB, Shift>, b: &Bars) -> Result<Chart<'a, DB>, String> {
    root.fill(&WHITE).map_err(err)?;
    let n = b.envs.len().max(1) as f64;
    let top = b.values.iter().flatten().flatten().map(|(m, s)| m + s).fold(b.y_max, f64::max) * 1.22;
    let mut chart = ChartBuilder::on(root)
        .caption(&b.title, ("sans-serif", 24))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(0f64..n, 0f64..top)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(&b.y_desc)
        .y_label_formatter(&|y| format!("{y:.0}"))
        .x_desc("environment")
        .axis_desc_style(("sans-serif", 17))
        .label_style(("sans-serif", 15))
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

/// Approach `j`'s bars with their error bars (± one std, with caps); faded under a strip.
fn approach_bars<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    b: &Bars,
    j: usize,
    faded: bool,
) -> Result<(), String> {
    let c = colour(&b.approaches[j]);
    let fill = if faded { pale(c).filled() } else { c.filled() };
    let width = slot(b, 0, j).0;
    let bars: Vec<(f64, f64, f64)> = b
        .values
        .iter()
        .enumerate()
        .filter_map(|(i, row)| row.get(j).copied().flatten().map(|(m, s)| (slot(b, i, j).1, m, s)))
        .collect();
    chart
        .draw_series(bars.iter().map(|&(x, m, _)| Rectangle::new([(x, 0.0), (x + width * 0.9, m)], fill)))
        .map_err(err)?
        .label(b.approaches[j].as_str())
        .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], c.filled()));
    let cap = width * 0.2;
    chart
        .draw_series(bars.iter().filter(|b| b.2 > 0.0).flat_map(|&(x, m, s)| {
            let xc = x + width * 0.45;
            let (lo, hi) = ((m - s).max(0.0), m + s);
            [
                PathElement::new(vec![(xc, lo), (xc, hi)], BLACK.stroke_width(1)),
                PathElement::new(vec![(xc - cap, hi), (xc + cap, hi)], BLACK.stroke_width(1)),
                PathElement::new(vec![(xc - cap, lo), (xc + cap, lo)], BLACK.stroke_width(1)),
            ]
        }))
        .map_err(err)?;
    Ok(())
}

/// The strip's dots of approach `j`: its colour, outlined, spread across its bar.
fn approach_dots<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>, s: &Strip, j: usize) -> Result<(), String> {
    let c = colour(&s.bars.approaches[j]);
    let dots: Vec<(f64, f64)> = s
        .points
        .iter()
        .enumerate()
        .flat_map(|(i, row)| {
            let (width, x) = slot(&s.bars, i, j);
            row.get(j).into_iter().flatten().map(move |&(off, y)| (x + width * (0.45 + 0.7 * off), y))
        })
        .collect();
    chart
        .draw_series(
            dots.iter().flat_map(|&p| [Circle::new(p, 4, c.filled()), Circle::new(p, 4, BLACK.stroke_width(1))]),
        )
        .map_err(err)?;
    Ok(())
}

/// Grouped bars, and the strip's dots over them when there is one.
fn draw_bars<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, b: &Bars, strip: Option<&Strip>) -> Result<(), String> {
    let mut chart = bar_chart(root, b)?;
    for j in 0..b.approaches.len() {
        approach_bars(&mut chart, b, j, strip.is_some())?;
    }
    if let Some(s) = strip {
        for j in 0..b.approaches.len() {
            approach_dots(&mut chart, s, j)?;
        }
    }
    let style = ("sans-serif", 17).into_font().color(&BLACK).pos(Pos::new(HPos::Center, VPos::Top));
    for (i, env) in b.envs.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(i as f64 + 0.5, 0.0));
        root.draw(&Text::new(env.clone(), (px, py + 6), style.clone())).map_err(err)?;
    }
    legend(&mut chart, 15)?;
    root.present().map_err(err)
}

fn draw_curves<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Curves) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(&c.title, ("sans-serif", 24)).map_err(err)?;
    let areas = root.split_evenly((1, c.panels.len().max(1)));
    for (k, (area, (label, lines))) in areas.iter().zip(&c.panels).enumerate() {
        let points = lines.iter().flat_map(|(_, p)| p.iter());
        let (x_max, y_max) = points.fold((1.0f64, 1.0f64), |(x, y), p| (x.max(p.0), y.max(p.1)));
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            // Headroom for the legend, which the first panel carries (failed plans fall, so
            // its upper right is free).
            .build_cartesian_2d(0f64..x_max, 0f64..y_max * 1.3)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("iteration")
            .y_desc(label)
            .x_labels((x_max as usize + 1).min(12))
            .x_label_formatter(&|x| format!("{x:.0}"))
            .axis_desc_style(("sans-serif", 16))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        for (approach, pts) in lines {
            let col = colour(approach);
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), col.stroke_width(2)).point_size(3))
                .map_err(err)?
                .label(approach.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2)));
        }
        if k == 0 {
            legend(&mut chart, 14)?;
        }
    }
    root.present().map_err(err)
}

/// A figure of the report.
pub enum Figure {
    Bars(Bars),
    Strip(Strip),
    Curves(Curves),
}

impl Figure {
    fn size(&self) -> (u32, u32) {
        match self {
            Figure::Bars(b) | Figure::Strip(Strip { bars: b, .. }) => ((240 + 150 * b.envs.len() as u32).max(640), 460),
            Figure::Curves(c) => (380 * c.panels.len().max(1) as u32, 380),
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        match self {
            Figure::Bars(b) => draw_bars(root, b, None),
            Figure::Strip(s) => draw_bars(root, &s.bars, Some(s)),
            Figure::Curves(c) => draw_curves(root, c),
        }
    }

    /// Writes `dir/STEM.png` and `dir/STEM.svg`.
    pub fn save(&self, dir: &Path, stem: &str) -> Result<(), Exit> {
        fonts();
        let (w, h) = self.size();
        let fail = |e: String| Exit::input(format!("cannot draw {stem}: {e}"));
        let mut svg = String::new();
        self.draw(&SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area()).map_err(fail)?;
        crate::cmd::files::write_atomic(&dir.join(format!("{stem}.svg")), &svg)?;
        let mut rgb = vec![255u8; (w * h * 3) as usize];
        self.draw(&BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area()).map_err(fail)?;
        let png = dir.join(format!("{stem}.png"));
        image::RgbImage::from_raw(w, h, rgb)
            .expect("the buffer has w × h pixels")
            .save(&png)
            .map_err(|e| Exit::input(format!("cannot write {}: {e}", png.display())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_render_with_their_labels() {
        let dir = std::env::temp_dir().join(format!("vispred-plots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bars = Figure::Bars(Bars {
            title: "Success".into(),
            y_desc: "success (%)".into(),
            y_max: 100.0,
            envs: vec!["cover".into(), "blocks".into()],
            approaches: vec!["ours".into(), "oracle".into()],
            values: vec![vec![Some((80.0, 5.0)), Some((100.0, 0.0))], vec![None, Some((90.0, 10.0))]],
        });
        bars.save(&dir, "bars").unwrap();
        let svg = std::fs::read_to_string(dir.join("bars.svg")).unwrap();
        for text in ["Success", "success (%)", "environment", "cover", "blocks", "ours", "oracle"] {
            assert!(svg.contains(&format!(">{text}<")) || svg.contains(text), "{text} missing");
        }
        let png = image::open(dir.join("bars.png")).unwrap().to_rgb8();
        // Ours' blue is drawn somewhere.
        assert!(png.pixels().any(|p| p.0 == [31, 119, 180]));
        let curves = Figure::Curves(Curves {
            title: "cover".into(),
            panels: vec![("failed plans".into(), vec![("ours".into(), vec![(0.0, 4.0), (1.0, 0.0)])])],
        });
        curves.save(&dir, "curves").unwrap();
        let Figure::Bars(bars) = bars else { unreachable!() };
        let strip = Figure::Strip(Strip {
            points: vec![vec![vec![(-0.3, 70.0), (0.2, 90.0)], vec![(0.0, 100.0)]], vec![vec![], vec![(0.1, 80.0)]]],
            bars,
        });
        strip.save(&dir, "strip").unwrap();
        let svg = std::fs::read_to_string(dir.join("strip.svg")).unwrap();
        // Each dot is a filled circle and its outline.
        assert_eq!(svg.matches("<circle").count(), 8, "{svg}");
        let png = image::open(dir.join("strip.png")).unwrap().to_rgb8();
        assert!(png.pixels().any(|p| p.0 == [31, 119, 180]), "ours' dots in full colour over faded bars");
        assert!(std::fs::read_to_string(dir.join("curves.svg")).unwrap().contains("iteration"));
    }
}
