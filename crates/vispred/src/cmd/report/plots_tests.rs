//! The figures: labels, colours, axes that fit, legends beside the plot, curves drawn in
//! order, PNGs at print resolution.

use super::*;

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("vispred-plots-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn bars() -> Bars {
    Bars {
        title: "Success".into(),
        y_desc: "success (%)".into(),
        y_max: 100.0,
        envs: vec!["cover".into(), "blocks".into()],
        approaches: vec!["ours".into(), "oracle".into()],
        values: vec![vec![Some((80.0, 30.0)), Some((100.0, 0.0))], vec![None, Some((90.0, 10.0))]],
    }
}

/// Every `<text>` of an SVG: its x and its text.
pub(crate) fn texts(svg: &str) -> Vec<(f64, String)> {
    svg.split("<text")
        .skip(1)
        .filter_map(|el| {
            let x = el.split("x=\"").nth(1)?.split('"').next()?.parse().ok()?;
            let body = el.split_once('>')?.1.split("</text>").next()?.trim().to_string();
            Some((x, body))
        })
        .collect()
}

fn has_text(svg: &str, text: &str) -> bool {
    texts(svg).iter().any(|(_, t)| t == text)
}

/// The texts of an SVG that are numbers (the ticks' labels).
fn numbers(svg: &str) -> Vec<String> {
    texts(svg)
        .into_iter()
        .map(|t| t.1)
        .filter(|t| !t.is_empty() && t.chars().all(|c| c.is_ascii_digit() || c == '.'))
        .collect()
}

/// The x coordinates of each `<polyline>` of `svg`, per line.
pub(crate) fn polylines(svg: &str) -> Vec<Vec<f64>> {
    svg.split("<polyline")
        .skip(1)
        .filter_map(|el| {
            let pts = el.split("points=\"").nth(1)?.split('"').next()?;
            Some(pts.split_whitespace().filter_map(|p| p.split(',').next()?.parse().ok()).collect())
        })
        .collect()
}

#[test]
fn bars_render_with_their_labels_on_a_percent_axis_and_a_legend_beside_them() {
    let dir = scratch("bars");
    Figure::Bars(bars()).save(&dir, "bars").unwrap();
    let svg = std::fs::read_to_string(dir.join("bars.svg")).unwrap();
    for text in ["Success", "success (%)", "environment", "cover", "blocks", "ours", "oracle"] {
        assert!(has_text(&svg, text), "{text} missing");
    }
    let ticks = numbers(&svg);
    assert!(ticks.contains(&"100".to_string()) && !ticks.iter().any(|t| t == "120"), "{ticks:?}");
    // The legend's entries lie right of every bar.
    let x_of = |label: &str| texts(&svg).into_iter().find(|t| t.1 == label).unwrap().0;
    // Rectangles in the series' colours: three bars, then the legend's two swatches, which
    // lie right of every bar, where they cover none.
    let mut rects: Vec<(f64, f64)> = svg
        .split("<rect")
        .skip(1)
        .filter(|r| r.contains("#1F77B4") || r.contains("#2CA02C"))
        .filter_map(|r| {
            let num = |k: &str| r.split(&format!(" {k}=\"")).nth(1)?.split('"').next()?.parse::<f64>().ok();
            Some((num("x")?, num("x")? + num("width")?))
        })
        .collect();
    rects.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert_eq!(rects.len(), 5, "{rects:?}");
    let (bars, swatches) = rects.split_at(3);
    let bars_right = bars.iter().map(|r| r.1).fold(0.0, f64::max);
    assert!(swatches.iter().all(|s| s.0 > bars_right), "{rects:?}");
    assert!(x_of("ours") > bars_right && x_of("oracle") > bars_right);
    let png = std::fs::read(dir.join("bars.png")).unwrap();
    let img = image::load_from_memory(&png).unwrap().to_rgb8();
    assert!(img.width() >= 3 * 520 && img.pixels().any(|p| p.0 == [31, 119, 180]), "{}", img.width());
    // At its declared resolution it is as wide as the SVG at 96 dpi (and far above 150 dpi
    // at a paper column's 3.3 inches).
    assert!((png_dpi(&png).unwrap() - PNG_DPI).abs() < 0.1, "{:?}", png_dpi(&png));
    assert!(img.width() as f64 / 3.3 >= 150.0);
}

#[test]
fn the_strip_draws_one_dot_per_seed() {
    let dir = scratch("strip");
    let strip = Figure::Strip(Strip {
        points: vec![vec![vec![(-0.3, 70.0), (0.2, 90.0)], vec![(0.0, 100.0)]], vec![vec![], vec![(0.1, 80.0)]]],
        bars: bars(),
    });
    strip.save(&dir, "strip").unwrap();
    let svg = std::fs::read_to_string(dir.join("strip.svg")).unwrap();
    assert_eq!(svg.matches("<circle").count(), 8, "each dot is a filled circle and its outline");
    let png = image::open(dir.join("strip.png")).unwrap().to_rgb8();
    assert!(png.pixels().any(|p| p.0 == [31, 119, 180]), "ours' dots in full colour over faded bars");
}

fn point(x: f64, mean: f64, n: usize) -> CurvePoint {
    CurvePoint { x, mean, std: 0.5, n }
}

#[test]
fn curves_go_forward_with_whole_number_ticks_and_say_where_seeds_end() {
    let dir = scratch("curves");
    let line = Line {
        name: "ours".into(),
        seeds: 3,
        points: vec![point(0.0, 4.0, 3), point(1.0, 2.5, 3), point(2.0, 1.0, 2), point(3.0, 0.0, 1)],
    };
    let curves = Figure::Curves(Curves {
        title: "cover".into(),
        panels: vec![
            Panel { label: "failed plans".into(), scale: Scale::Count, lines: vec![line.clone()] },
            Panel { label: "training solve rate (%)".into(), scale: Scale::Percent, lines: vec![line] },
        ],
    });
    curves.save(&dir, "curves").unwrap();
    let svg = std::fs::read_to_string(dir.join("curves.svg")).unwrap();
    assert!(has_text(&svg, "iteration") && has_text(&svg, "ours (3 seeds)"), "{svg}");
    assert!(has_text(&svg, "n=2") && has_text(&svg, "n=1") && !has_text(&svg, "n=3"), "{svg}");
    for xs in polylines(&svg) {
        assert!(xs.windows(2).all(|w| w[1] >= w[0]), "a line goes back: {xs:?}");
    }
    let ticks = numbers(&svg);
    assert!(ticks.iter().all(|t| !t.contains('.')), "whole-number ticks only: {ticks:?}");
    assert!(ticks.contains(&"100".to_string()) && !ticks.contains(&"120".to_string()), "{ticks:?}");
    assert!(image::open(dir.join("curves.png")).unwrap().width() >= 1500);
}

#[test]
fn count_axes_take_whole_steps_and_series_of_one_approach_get_shades() {
    assert_eq!(count_ticks(4.5, 6), (5.0, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]));
    assert_eq!(count_ticks(0.0, 6).0, 1.0);
    assert_eq!(count_ticks(37.0, 6), (40.0, vec![0.0, 10.0, 20.0, 30.0, 40.0]));
    let all = vec!["ours [a=1]".to_string(), "ours [a=2]".to_string(), "oracle".to_string()];
    assert_eq!(colour(&all[0], &all), RGBColor(31, 119, 180));
    assert_ne!(colour(&all[1], &all), colour(&all[0], &all));
    assert_eq!(crc32(b"IEND"), 0xAE42_6082);
}
