//! End-to-end test of the report's figures, read back from the files `vispred report`
//! writes: learning curves go forward (each iteration once, never back to iteration 0) and
//! name their seeds, percentages end at 100 %, legends sit right of the plot, and the PNGs
//! are at print resolution (a pHYs chunk, ≥ 150 dpi at a paper column's 3.3 inches).

use std::path::Path;

mod common;

use common::{CoverSweep, temp_dir, text, vispred};

/// An attribute's number in an SVG element's text.
fn attr(el: &str, name: &str) -> Option<f64> {
    el.split(&format!(" {name}=\"")).nth(1)?.split('"').next()?.parse().ok()
}

/// Every `<text>` of an SVG: its x and its text.
fn texts(svg: &str) -> Vec<(f64, String)> {
    svg.split("<text")
        .skip(1)
        .filter_map(|el| Some((attr(el, "x")?, el.split_once('>')?.1.split("</text>").next()?.trim().to_string())))
        .collect()
}

/// The x coordinates of each `<polyline>` of an SVG.
fn polylines(svg: &str) -> Vec<Vec<f64>> {
    svg.split("<polyline")
        .skip(1)
        .filter_map(|el| {
            let pts = el.split("points=\"").nth(1)?.split('"').next()?;
            Some(pts.split_whitespace().filter_map(|p| p.split(',').next()?.parse().ok()).collect())
        })
        .collect()
}

/// A PNG's width and its declared resolution (pHYs, in dots per inch).
fn png_size_dpi(path: &Path) -> (u32, Option<f64>) {
    let png = std::fs::read(path).unwrap();
    let width = u32::from_be_bytes(png[16..20].try_into().unwrap());
    let dpi = png.windows(4).position(|w| w == b"pHYs").and_then(|at| {
        let ppm = u32::from_be_bytes(png[at + 4..at + 8].try_into().ok()?);
        (png[at + 12] == 1).then_some(ppm as f64 * 0.0254)
    });
    (width, dpi)
}

#[test]
fn figures_draw_curves_forward_on_axes_that_fit_at_print_resolution() {
    let dir = temp_dir("report-figures");
    let (cache, db, runs) = (dir.join("cache"), dir.join("r.sqlite"), dir.join("runs"));
    let sweep =
        CoverSweep { approaches: "ours,oracle", seeds: "1,2", num_tasks: 1, workers: 2, sets: &["learn.iterations=2"] };
    let sweep = sweep.args(&db, &runs);
    let sweep: Vec<&str> = sweep.iter().map(String::as_str).collect();
    let o = vispred(&sweep, &cache);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let conn = rusqlite::Connection::open(&db).unwrap();
    let iterations: i64 = conn
        .query_row("SELECT COUNT(*) FROM curve c JOIN runs r ON r.id = c.run_id WHERE r.approach = 'ours'", [], |x| {
            x.get(0)
        })
        .unwrap();
    assert!(iterations > 2, "two seeds with more than one iteration between them: {iterations}");
    let out = dir.join("report");
    let o = vispred(&["report", "--db", db.to_str().unwrap(), "--out", out.to_str().unwrap()], &cache);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));

    let curves = std::fs::read_to_string(out.join("learning_cover.svg")).unwrap();
    let lines = polylines(&curves);
    assert!(!lines.is_empty(), "{curves}");
    for xs in &lines {
        assert!(xs.windows(2).all(|w| w[1] >= w[0]), "a curve goes back in x: {xs:?}");
    }
    let labels: Vec<String> = texts(&curves).into_iter().map(|t| t.1).collect();
    assert!(labels.iter().any(|t| t == "ours (2 seeds)"), "the legend names the seeds: {labels:?}");
    assert!(!labels.iter().any(|t| t == "120") && labels.iter().any(|t| t == "100"), "{labels:?}");

    let success = std::fs::read_to_string(out.join("success.svg")).unwrap();
    let ticks: Vec<String> = texts(&success).into_iter().map(|t| t.1).collect();
    assert!(ticks.iter().any(|t| t == "100") && !ticks.iter().any(|t| t == "120"), "0-100 %: {ticks:?}");
    // The grid's horizontal lines end at the plot's right edge; the legend is right of it.
    let plot_right = success
        .split("<line")
        .skip(1)
        .filter(|l| attr(l, "y1") == attr(l, "y2"))
        .filter_map(|l| attr(l, "x2"))
        .fold(0.0, f64::max);
    let legend_x = texts(&success).into_iter().find(|t| t.1 == "ours").map(|t| t.0).unwrap();
    assert!(plot_right > 0.0 && legend_x > plot_right, "legend at {legend_x}, plot to {plot_right}");

    for fig in ["success", "success_seeds", "budget_used", "learning_cover"] {
        let (width, dpi) = png_size_dpi(&out.join(format!("{fig}.png")));
        let svg_width = attr(&std::fs::read_to_string(out.join(format!("{fig}.svg"))).unwrap(), "width").unwrap();
        assert!(width as f64 >= 3.0 * svg_width - 1.0 && width >= 1500, "{fig}.png is {width} px wide");
        let dpi = dpi.unwrap_or_else(|| panic!("{fig}.png declares no resolution"));
        assert!(dpi >= 150.0 && width as f64 / dpi >= 3.3, "{fig}.png: {width} px at {dpi} dpi");
    }
}
