//! `experiment.*`: the grid a sweep runs (environments, approaches, seeds) and per-run choices
//! that are not the library's (test task count, proposer, perception).

use vispred_sim::ENV_NAMES;

/// The approaches `experiment.approaches` may name.
pub const APPROACHES: [&str; 6] = ["ours", "sym-pred", "ablate-op", "no-invent", "oracle", "maple"];

/// The grid a sweep runs, and per-run defaults.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Experiment {
    pub envs: Vec<String>,
    pub approaches: Vec<String>,
    pub seeds: Vec<u64>,
    pub num_tasks: Option<usize>,
    pub proposer: String,
    pub perception: String,
    pub perception_profile: String,
    pub vlm: Option<String>,
}

impl Default for Experiment {
    fn default() -> Self {
        Experiment {
            envs: ENV_NAMES.iter().map(|s| s.to_string()).collect(),
            approaches: vec!["ours".into()],
            seeds: (1..=5).collect(),
            num_tasks: None,
            proposer: "grammar".into(),
            perception: "sim".into(),
            perception_profile: "perfect".into(),
            vlm: None,
        }
    }
}

/// `v` if it is one of `allowed`.
pub(crate) fn one_of(v: &str, allowed: &[&str], what: &str) -> Result<String, String> {
    if allowed.contains(&v) {
        Ok(v.to_string())
    } else {
        let hint = super::keys::did_you_mean(v, allowed.iter().copied());
        Err(format!("unknown {what} `{v}`{hint} (one of {})", allowed.join(", ")))
    }
}

/// The items of a non-empty list, each checked by `item`.
pub(crate) fn items<T>(value: &str, item: impl Fn(&str) -> Result<T, String>) -> Result<Vec<T>, String> {
    let out = list(value).iter().map(|v| item(v)).collect::<Result<Vec<T>, String>>()?;
    if out.is_empty() {
        return Err("must not be empty".into());
    }
    Ok(out)
}

/// A list as setting text, `[a, b]`.
pub fn show_list<T: ToString>(items: &[T]) -> String {
    format!("[{}]", items.iter().map(T::to_string).collect::<Vec<_>>().join(", "))
}

/// The items of `[a, b]`, `a,b` or `a`, unquoted.
pub fn list(value: &str) -> Vec<String> {
    let inner = value.trim().trim_start_matches('[').trim_end_matches(']');
    inner
        .split(',')
        .map(|s| s.trim().trim_matches('"').trim_matches('\'').to_string())
        .filter(|s| !s.is_empty())
        .collect()
}
