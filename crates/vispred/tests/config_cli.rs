//! End-to-end tests of experiment configs: `learn --config F` with `--set` overrides, the
//! resolved `config.toml` of a run read back by `--config`, the shipped configs load, bad
//! files are one clear line naming the file, line and key (exit 2), and `config keys`.

use std::path::Path;
use std::process::Output;

mod common;

use common::{temp_dir, text, vispred_fresh};
use serde_json::Value;

fn results(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap()
}

fn learn(config: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args =
        vec!["learn", "--env", "cover", "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    vispred_fresh(&args)
}

#[test]
fn a_config_file_sets_a_run_and_its_resolved_copy_reproduces_it() {
    let dir = temp_dir("config-file");
    let file = dir.join("exp.toml");
    std::fs::write(&file, "[experiment]\nnum_tasks = 4\n\n[learn]\niterations = 1\n\n[env.cover]\ntest_objects = [2]\n[env.blocks]\ntest_objects = [9]\n")
        .unwrap();
    let out = temp_dir("config-run");
    let o = learn(&file, &out, &["--set", "plan.budget=2"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let r = results(&out);
    assert_eq!(r["num_tasks"], 4, "experiment.num_tasks");
    assert_eq!(r["learning"]["iterations"], 1, "learn.iterations");
    let resolved = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(resolved.contains("plan.budget = 2  # --set"), "{resolved}");
    assert!(
        resolved.contains("[env.cover]") && resolved.contains("\ntest_objects = [2]  # "),
        "only Cover's table applies: {resolved}"
    );
    assert!(!resolved.contains("[9]"), "{resolved}");
    // The resolved file alone gives the same run.
    let again = temp_dir("config-again");
    let o = learn(&out.join("config.toml"), &again, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(
        std::fs::read(out.join("model/model.json")).unwrap(),
        std::fs::read(again.join("model/model.json")).unwrap()
    );
    assert_eq!(results(&again)["num_tasks"], 4);
}

#[test]
fn the_shipped_configs_load() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    for name in ["paper.toml", "quick.toml"] {
        let out = temp_dir("config-shipped");
        // One iteration on three tasks: the file loads and the run goes through.
        let o = learn(&root.join(name), &out, &["--set", "learn.iterations=1", "--num-tasks", "3"]);
        assert_eq!(o.status.code(), Some(0), "{name}: {}", text(&o));
    }
}

#[test]
fn bad_config_files_are_one_line_naming_the_file_line_and_key() {
    let dir = temp_dir("config-bad");
    let cases = [
        (
            "[plan]\nbudget = 4\nbudgte = 5\n",
            "bad.toml:3: plan.budgte = 5: unknown setting `plan.budgte` (did you mean `plan.budget`?)",
        ),
        (
            "[learn]\niterations = \"three\"\n",
            "bad.toml:2: learn.iterations = three: `learn.iterations` is integer in 1..=10000, written as a TOML string",
        ),
        ("[experiment]\napproaches = [\"ours\", \"magic\"]\n", "bad.toml:2:"),
        ("[env]\ntrain_objects = [0]\n", "bad.toml:2:"),
        ("[plan\n", "bad.toml:1:"),
    ];
    for (body, want) in cases {
        let file = dir.join("bad.toml");
        std::fs::write(&file, body).unwrap();
        let o = learn(&file, &temp_dir("config-bad-run"), &[]);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{body}: {t}");
        assert!(t.contains(want), "{body}: {t}");
        assert_eq!(t.trim().lines().count(), 1, "one line: {t}");
    }
    let o = learn(&dir.join("missing.toml"), &temp_dir("config-bad-run"), &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("cannot read") && text(&o).contains("missing.toml"), "{}", text(&o));
}

#[test]
fn config_keys_lists_every_setting_with_type_and_default() {
    let o = vispred_fresh(&["config", "keys"]);
    assert_eq!(o.status.code(), Some(0));
    let t = text(&o);
    for key in ["plan.budget", "learn.iterations", "vlm.max_requests", "maple.cycles", "experiment.seeds"] {
        let line = t.lines().find(|l| l.starts_with(&format!("| {key} |"))).unwrap_or_else(|| panic!("{key}: {t}"));
        assert_eq!(line.split(" | ").count(), 5, "five cells: {line}");
    }
    // The environments' own defaults are shown with the key.
    let budget = t.lines().find(|l| l.starts_with("| plan.budget |")).unwrap();
    assert!(budget.contains("| 8 | coffee 100 |"), "{budget}");
}

/// The rows of docs/settings.md: (key, default).
fn documented() -> Vec<(String, String)> {
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/settings.md")).unwrap();
    doc.lines()
        .take_while(|l| !l.starts_with("Environment settings"))
        .filter(|l| l.starts_with("| ") && !l.starts_with("| key ") && !l.starts_with("|---"))
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split(" | ").map(str::trim).collect();
            // A default with a note on what else it sets: `ff (exploration max)`.
            let default = cells[2].split(" (").next().unwrap_or_default().to_string();
            (cells[0].to_string(), default)
        })
        .collect()
}

/// docs/settings.md is what `vispred config keys --markdown` prints; regenerate it with
/// `vispred config keys --markdown > docs/settings.md`.
#[test]
fn docs_settings_md_is_generated_from_the_table() {
    let o = vispred_fresh(&["config", "keys", "--markdown"]);
    assert_eq!(o.status.code(), Some(0));
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/settings.md")).unwrap();
    assert!(
        String::from_utf8_lossy(&o.stdout) == doc,
        "docs/settings.md is stale: run `vispred config keys --markdown > docs/settings.md`"
    );
}

/// Every documented key is accepted by `--set` with its documented default, in every
/// environment; and what `--set` accepts is documented (an unknown key is refused).
#[test]
fn every_documented_key_is_accepted_and_every_accepted_key_documented() {
    let rows = documented();
    assert!(rows.len() > 40, "{rows:?}");
    let sets: Vec<String> = rows.iter().map(|(k, v)| format!("{k}={v}")).collect();
    for env in ["cover", "cover-heavy", "blocks", "coffee", "balance"] {
        let mut args = vec!["envs", "describe", env];
        for s in &sets {
            args.extend(["--set", s.as_str()]);
        }
        let o = vispred_fresh(&args);
        assert_eq!(o.status.code(), Some(0), "{env}: {}", text(&o));
    }
    let o = vispred_fresh(&["envs", "describe", "cover", "--set", "learn.undocumented=1"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    // The keys the `--set` help of learn names are the documented ones of its tables.
    // It lists them per table (`plan.*  budget=8, ...`, continued on indented lines).
    let help = text(&vispred_fresh(&["learn", "--help"]));
    let (mut named, mut table) = (Vec::new(), String::new());
    for line in help.lines().map(str::trim) {
        let items = match line.split_once(".*  ") {
            Some((t, rest)) if !t.contains(' ') => {
                table = t.to_string();
                rest
            }
            _ if !table.is_empty() && line.contains('=') && !line.starts_with('-') => line,
            _ => {
                table.clear();
                continue;
            }
        };
        for item in items.split(", ").filter(|i| !i.is_empty()) {
            named.push(format!("{table}.{}", item.split_once('=').map_or(item, |(k, _)| k)));
        }
    }
    let tables = ["plan.", "exec.", "perception.", "learn.", "vlm.", "maple."];
    let expected: Vec<&str> =
        rows.iter().map(|(k, _)| k.as_str()).filter(|k| tables.iter().any(|t| k.starts_with(t))).collect();
    assert_eq!(named, expected);
    let set_help: Vec<&str> = help
        .lines()
        .map(str::trim)
        .skip_while(|l| !l.starts_with("--set"))
        .skip(1)
        .take_while(|l| !l.starts_with("--"))
        .collect();
    assert!(set_help.len() > 5 && set_help.iter().all(|l| l.len() <= 100), "one paragraph? {set_help:#?}");
}
