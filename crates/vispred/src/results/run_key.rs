//! A run's configuration as the report groups it: the settings that decide its results
//! (every setting of its `config.toml` resolved over its environment's defaults, kept where it
//! differs from them, and what the run used that is not a setting: test tasks, perception,
//! profile, proposer, VLM), one `key=value` line each, sorted; and the run key, their hash.
//! `maple.*` settings count for MAPLE runs only, the one approach that reads them, and
//! `learn.*` ones not for approaches that learn nothing (oracle, ViLa).
//! The seed, the environment, the approach and every path a run writes to are not part of
//! it, so that two seeds of one configuration share a key and a rerun elsewhere is the same run.

use serde_json::Value;

use crate::config::{self, table};

/// What a run used that is not a setting, as the lines name it.
pub const FACTS: [&str; 5] = ["num_tasks", "perception", "perception_profile", "proposer", "vlm"];

/// The settings lines of a run from its `config.toml` text and `results.json`.
pub fn run_settings(config_toml: &str, env: &str, results: &Value) -> String {
    let written = flatten(config_toml, env);
    let mut lines = resolved(&written, env).unwrap_or(written);
    // Only MAPLE reads `maple.*`: another approach's run with other MAPLE settings is the same
    // run. Approaches that learn nothing (the hand-written oracle, ViLa) read no `learn.*`.
    let approach = results["approach"].as_str();
    if approach != Some("maple") {
        lines.retain(|(k, _)| !k.starts_with("maple."));
    }
    if matches!(approach, Some("oracle" | "vila")) {
        lines.retain(|(k, _)| !k.starts_with("learn."));
    }
    lines.extend(facts(config_toml, results));
    lines.sort();
    lines.dedup();
    lines.iter().map(|(k, v)| format!("{k}={v}\n")).collect()
}

/// The run key of a run's settings lines: 16 hex digits of their blake3 hash.
pub fn run_key(settings: &str) -> String {
    blake3::hash(format!("vispred run settings\n{settings}").as_bytes()).to_hex()[..16].to_string()
}

/// The settings lines as (key, value) pairs.
pub fn parse_lines(settings: &str) -> Vec<(&str, &str)> {
    settings.lines().filter_map(|l| l.split_once('=')).collect()
}

/// The value setting `key` has in environment `env` when a run does not set it; none for
/// keys without a default (facts, unknown keys).
pub fn default_value(env: &str, key: &str) -> Option<String> {
    if key.starts_with(vispred_sim::config::PREFIX) {
        return env_defaults(env).into_iter().find(|(k, _)| k == key).map(|(_, v)| v);
    }
    let k = config::keys::find(key)?;
    let defaults = config::load(None, &[], Some(env)).ok()?;
    Some(k.get(&defaults.settings))
}

/// Whether `key` names something a run's settings lines may hold.
pub fn is_known(key: &str) -> bool {
    FACTS.contains(&key) || key.starts_with(vispred_sim::config::PREFIX) || config::keys::find(key).is_some()
}

/// An environment's own settings (`env.*`) at their defaults, as values print; none for an
/// unknown environment. Made once per environment and process.
fn env_defaults(env: &str) -> Vec<(String, String)> {
    type Settings = Vec<(String, String)>;
    static MEMO: std::sync::Mutex<Vec<(String, Settings)>> = std::sync::Mutex::new(Vec::new());
    let mut memo = MEMO.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, d)) = memo.iter().find(|(e, _)| e == env) {
        return d.clone();
    }
    let defaults: Vec<(String, String)> = vispred_sim::make_env(env, &vispred_sim::EnvConfig::new())
        .map(|e| e.describe().settings.into_iter().map(|s| (s.key, normal(&s.value))).collect())
        .unwrap_or_default();
    memo.push((env.to_string(), defaults.clone()));
    defaults
}

/// An environment setting's value in one spelling (`[2]` and `2`, `1.0` and `1` alike).
fn normal(text: &str) -> String {
    match vispred_sim::config::Value::parse(text) {
        Ok(vispred_sim::config::Value::List(items)) if items.len() == 1 => items[0].to_string(),
        Ok(v) => v.to_string(),
        Err(_) => text.to_string(),
    }
}

/// The grid's lists and the `experiment.*` defaults a sweep turns into the flags of its runs
/// (so the run used the facts below, not them).
fn is_experiment(key: &str) -> bool {
    key.starts_with("experiment.")
}

/// The assignments of a `config.toml`, as `--set` would write them (comments skipped; an
/// `[env.NAME]` table only for `env`).
fn flatten(text: &str, env: &str) -> Vec<(String, String)> {
    let Ok(table) = text.parse::<toml::Table>() else { return Vec::new() };
    let mut out = Vec::new();
    walk(&table, "", env, &mut out);
    out.retain(|(k, _)| !is_experiment(k));
    out
}

fn walk(table: &toml::Table, prefix: &str, env: &str, out: &mut Vec<(String, String)>) {
    for (k, v) in table {
        let full = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(sub) if prefix == "env" => {
                if k == env {
                    walk(sub, "env", env, out);
                }
            }
            toml::Value::Table(sub) => walk(sub, &full, env, out),
            other => out.push((full, text_of(other))),
        }
    }
}

/// A TOML value as setting text (strings unquoted, lists as `[a, b]`).
fn text_of(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Array(items) => format!("[{}]", items.iter().map(text_of).collect::<Vec<_>>().join(", ")),
        other => other.to_string(),
    }
}

/// The settings `written` resolves to that differ from `env`'s defaults, and its environment
/// settings; none when they do not resolve (a setting this vispred no longer knows), and
/// the written lines stand for the configuration instead.
fn resolved(written: &[(String, String)], env: &str) -> Option<Vec<(String, String)>> {
    let sets: Vec<String> = written.iter().map(|(k, v)| format!("{k}={v}")).collect();
    let loaded = config::load(None, &sets, Some(env)).ok()?;
    let defaults = config::load(None, &[], Some(env)).ok()?;
    let mut out: Vec<(String, String)> = table::KEYS
        .iter()
        .filter(|k| !is_experiment(k.name))
        .filter_map(|k| {
            let v = k.get(&loaded.settings);
            (v != k.get(&defaults.settings)).then(|| (k.name.to_string(), v))
        })
        .collect();
    let env_defaults = env_defaults(env);
    let set_here = loaded.env.keys().filter_map(|k| Some((k.to_string(), normal(&loaded.env.get(k)?.to_string()))));
    out.extend(set_here.filter(|kv| !env_defaults.contains(kv)));
    Some(out)
}

/// What the run used beyond its settings: its test tasks, perception, profile (by content
/// hash), proposer (the `# proposer:` line `learn` heads its `config.toml` with) and VLM.
fn facts(config_toml: &str, results: &Value) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut put = |k: &str, v: Option<String>| {
        if let Some(v) = v.filter(|v| !v.is_empty()) {
            out.push((k.to_string(), v));
        }
    };
    put("num_tasks", results["num_tasks"].as_u64().map(|n| n.to_string()));
    put("perception", results["perception"].as_str().map(str::to_string));
    let profile = &results["perception_profile"];
    put("perception_profile", profile["hash"].as_str().or_else(|| profile["name"].as_str()).map(str::to_string));
    let proposer = config_toml.lines().find_map(|l| l.strip_prefix("# proposer:")).map(|p| p.trim().to_string());
    put("proposer", proposer.or_else(|| results["proposer"].as_str().map(str::to_string)));
    put("vlm", results["vlm"]["model"].as_str().map(str::to_string));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const CONFIG: &str = "# The resolved configuration of this run.\n# proposer: grammar\n\n\
        learn.iterations = 1  # --set\nplan.budget = 8  # quick.toml:3\n\n# learn.probes = 4  # default\n";

    fn results() -> Value {
        serde_json::json!({"num_tasks": 2, "perception": "sim", "perception_profile": {"name": "noisy", "hash": "ab12"}})
    }

    #[test]
    fn the_settings_are_what_differs_from_the_defaults_and_the_facts() {
        let s = run_settings(CONFIG, "cover", &results());
        let lines = parse_lines(&s);
        assert!(lines.contains(&("learn.iterations", "1")), "{s}");
        assert!(lines.contains(&("num_tasks", "2")) && lines.contains(&("perception_profile", "ab12")), "{s}");
        assert!(lines.contains(&("proposer", "grammar")), "{s}");
        assert!(!s.contains("learn.probes") && !s.contains("seed"), "defaults and the seed are left out: {s}");
        // The order of assignments and a default written out do not change the key.
        let probes = default_value("cover", "learn.probes").unwrap();
        let reordered =
            format!("# proposer: grammar\n[plan]\nbudget = 8\n[learn]\nprobes = {probes}\niterations = 1\n");
        let r = run_settings(&reordered, "cover", &results());
        assert_eq!(run_key(&r), run_key(&s));
        // A changed setting does.
        let other = run_settings("learn.iterations = 2\nplan.budget = 8\n# proposer: grammar\n", "cover", &results());
        assert_ne!(run_key(&other), run_key(&s));
        assert_eq!(run_key(&s).len(), 16);
    }

    /// An oracle run reads no learning setting: two sweeps that differ only in one store the
    /// same oracle run; a learning approach's runs stay apart.
    #[test]
    fn learning_settings_do_not_split_the_runs_of_an_approach_that_learns_nothing() {
        let with = |approach: &str, iterations: u32| {
            let mut r = results();
            r["approach"] = approach.into();
            run_key(&run_settings(&format!("learn.iterations = {iterations}\n"), "cover", &r))
        };
        assert_eq!(with("oracle", 1), with("oracle", 3));
        assert_eq!(with("vila", 1), with("vila", 3));
        assert_ne!(with("ours", 1), with("ours", 3));
    }

    #[test]
    fn an_unknown_setting_keeps_the_written_lines_and_experiment_lists_are_left_out() {
        let s = run_settings("learn.gone = 3\nexperiment.seeds = [1, 2]\n", "cover", &Value::Null);
        assert_eq!(s, "learn.gone=3\n");
        assert!(is_known("learn.iterations") && is_known("num_tasks") && is_known("env.train_objects"));
        assert!(!is_known("learn.iteratons"));
    }
}
