//! `vispred bench growth` end to end on Cover (which learns in about a second): two task
//! scales, one seed; the section lands in --out between its markers, beside what was there,
//! with a row per scale and the plot beside it; bad arguments are refused before any run.

mod common;

use std::process::Command;

use common::{temp_dir, text};

#[test]
fn growth_on_cover_writes_its_section_and_plot() {
    let dir = temp_dir("growth");
    let out = dir.join("docs").join("benchmarks.md");
    std::fs::create_dir_all(out.parent().unwrap()).unwrap();
    std::fs::write(&out, "# Benchmarks\n\n<!-- bench:learn:start -->\nkept\n<!-- bench:learn:end -->\n").unwrap();
    let runs = dir.join("runs");
    let o = Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(["bench", "growth", "--envs", "cover", "--seeds", "1", "--scales", "1,2", "--runs"])
        .arg(&runs)
        .arg("--out")
        .arg(&out)
        .env("VISPRED_CACHE_DIR", dir.join("cache"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let md = std::fs::read_to_string(&out).unwrap();
    assert!(md.contains("<!-- bench:learn:start -->\nkept\n<!-- bench:learn:end -->"), "{md}");
    let start = md.find("<!-- bench:growth:start -->").expect("growth section");
    let end = md.find("<!-- bench:growth:end -->").expect("growth section end");
    let section = &md[start..end];
    assert!(
        section.contains("### cover") && section.contains("against training tasks: learning time b = "),
        "{section}"
    );
    // Cover's default is 5 training tasks: 1× and 2×, each one finished run.
    assert!(
        section.contains("| training tasks | 1× | 5 |") && section.contains("| training tasks | 2× | 10 |"),
        "{section}"
    );
    assert_eq!(section.matches("| 1/1 |").count(), 2, "{section}");
    assert!(section.contains("(figures/growth-cover.png)"));
    let png = out.parent().unwrap().join("figures").join("growth-cover.png");
    assert!(std::fs::metadata(&png).map(|m| m.len() > 0).unwrap_or(false), "{} missing", png.display());
    assert!(runs.join("cover-default-s1").join("results.json").is_file());
    assert!(runs.join("cover-tasks10-s1").join("results.json").is_file());
}

#[test]
fn growth_refuses_an_object_axis_it_cannot_read() {
    let dir = temp_dir("growth-bad");
    for (args, wanted) in [
        (vec!["--objects", "blocks:4-3"], "is not ENV:RANGES"),
        (vec!["--envs", "nowhere"], "unknown environment `nowhere`"),
        (vec!["--scales", "0"], "--scales"),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_vispred"))
            .args(["bench", "growth", "--seeds", "1", "--runs"])
            .arg(dir.join("runs"))
            .arg("--out")
            .arg(dir.join("b.md"))
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(wanted), "{args:?}: {}", text(&o));
        assert!(!dir.join("b.md").exists());
    }
}
