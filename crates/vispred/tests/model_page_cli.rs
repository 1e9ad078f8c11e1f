//! Model pages as a reader sees them: examples are crops around the atom's objects, shown at
//! least 200 px wide in headless Chromium (measured in the laid-out page), numbers are
//! rounded, and every learned predicate has a plain-words gloss of its definition.

use std::path::Path;
use std::process::Command;

mod common;

use common::{CoverSweep, temp_dir, text};

fn run(cache: &Path, args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_vispred")).args(args).env("VISPRED_CACHE_DIR", cache).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

/// The PNG's width, from its IHDR chunk.
fn png_width(path: &Path) -> u32 {
    let b = std::fs::read(path).unwrap();
    u32::from_be_bytes(b[16..20].try_into().unwrap())
}

#[test]
fn model_pages_show_readable_crops_rounded_numbers_and_glosses() {
    let dir = temp_dir("model-page");
    let cache = dir.join("cache");
    let (db, runs, out) = (dir.join("r.db"), dir.join("runs"), dir.join("report"));
    let sweep = CoverSweep { approaches: "ours", seeds: "1", num_tasks: 3, workers: 1, sets: &["learn.iterations=1"] };
    let args = sweep.args(&db, &runs);
    run(&cache, &args.iter().map(String::as_str).collect::<Vec<_>>());
    run(&cache, &["report", "--db", db.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let page = std::fs::read_dir(out.join("models"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "html"))
        .expect("a model page");
    let html = std::fs::read_to_string(&page).unwrap();
    // Costs are rounded: no cell of the predicates' table holds a long decimal.
    let table = &html[html.find("<h2>Predicates</h2>").unwrap()..];
    let table = &table[..table.find("</table>").unwrap()];
    for cell in table.split("<td>").skip(1).map(|c| &c[..c.find('<').unwrap_or(0)]) {
        let decimals = cell.split_once('.').map_or(0, |(_, d)| d.chars().take_while(char::is_ascii_digit).count());
        assert!(decimals <= 2, "unrounded number `{cell}` in {}", page.display());
    }
    // Every predicate with a program or a rule has a gloss.
    let learned = html.matches("<pre><code>").count() - html.matches("(:action").count();
    assert!(html.matches("<p class=\"gloss\">True when ").count() >= learned, "{html}");
    // The example images are crops: at least 200 px, narrower than the 800 px frame when the
    // atom has objects.
    let dir_of = page.parent().unwrap();
    let srcs: Vec<&str> = html.split("<img src=\"").skip(1).map(|s| &s[..s.find('"').unwrap()]).collect();
    assert!(!srcs.is_empty());
    for src in &srcs {
        assert!(png_width(&dir_of.join(src)) >= 200, "{src}");
    }
    assert!(srcs.iter().any(|s| png_width(&dir_of.join(s)) < 800), "some example is a crop");
    let chromium = Path::new("/usr/bin/chromium");
    if !chromium.is_file() {
        assert!(
            std::env::var_os("VISPRED_REQUIRE_BROWSER").is_none(),
            "VISPRED_REQUIRE_BROWSER is set but Chromium is missing"
        );
        eprintln!("note: Chromium is not installed; the crops were checked as files only");
        return;
    }
    // The page with a script that writes each example's laid-out width into the DOM, which
    // Chromium then dumps.
    let measured = dir_of.join("measured.html");
    let script = "<script>for (const i of document.querySelectorAll('figure img')) \
                  i.setAttribute('data-shown', Math.round(i.getBoundingClientRect().width));</script></body>";
    std::fs::write(&measured, html.replacen("</body>", script, 1)).unwrap();
    let profile = temp_dir("chromium-profile");
    let o = Command::new(chromium)
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run"])
        .args(["--disable-background-networking", "--disable-component-update", "--disable-sync"])
        .args(["--window-size=1280,900", "--virtual-time-budget=3000"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--dump-dom")
        .arg(format!("file://{}", measured.display()))
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&o.stdout);
    let widths: Vec<u32> =
        dom.split("data-shown=\"").skip(1).map(|s| s[..s.find('"').unwrap()].parse().unwrap()).collect();
    assert_eq!(widths.len(), srcs.len(), "Chromium laid out every example: {dom}");
    assert!(widths.iter().all(|&w| w >= 200), "examples shown at {widths:?} px");
}
