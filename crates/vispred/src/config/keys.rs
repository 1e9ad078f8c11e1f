//! Every setting a run takes, with its type, default and meaning: the one list that
//! `vispred config keys` prints, that a config file and `--set` are checked against, and that
//! fills [`RunSettings`]. Environment settings (`env.*`) belong to each environment and are
//! listed by `vispred envs describe ENV`.

use std::time::Duration;

use crate::cmd::setup::RunSettings;

/// One setting.
#[derive(Clone, Copy, Debug)]
pub struct Key {
    pub name: &'static str,
    /// What values it takes: for numbers the range `apply` enforces, printed from the same
    /// value, so the documented range is the checked one.
    pub kind: Kind,
    pub default: &'static str,
    pub doc: &'static str,
}

/// The values a setting takes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// A whole number in `[min, max]`.
    Int(u64, u64),
    /// A duration in seconds, `(0, max]`.
    Secs(f64),
    /// A number in `[min, max]`.
    Num(f64, f64),
    Bool,
    /// Anything else (a choice, a list), described for people; its own parser checks it.
    Text(&'static str),
}

impl std::fmt::Display for Kind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Kind::Int(min, max) => write!(f, "integer in {min}..={max}"),
            Kind::Secs(max) => write!(f, "seconds in (0, {max}]"),
            Kind::Num(min, max) => write!(f, "number in [{min}, {max}]"),
            Kind::Bool => write!(f, "true | false"),
            Kind::Text(t) => write!(f, "{t}"),
        }
    }
}

const fn key(name: &'static str, kind: Kind, default: &'static str, doc: &'static str) -> Key {
    Key { name, kind, default, doc }
}

/// The most tasks a run may ask for (`--num-tasks`, `experiment.num_tasks`,
/// `learn.train_tasks`): every task is generated, kept and evaluated, so a mistyped count
/// must end in a clear error, not in an allocation failure.
pub const MAX_TASKS: u64 = 100_000;
/// A week: the longest any single timeout may be.
const WEEK: f64 = 604_800.0;
/// The largest weight a score term may have.
const MAX_WEIGHT: f64 = 1e6;
const BOOL: Kind = Kind::Bool;
const fn int(min: u64, max: u64) -> Kind {
    Kind::Int(min, max)
}
const fn weight() -> Kind {
    Kind::Num(0.0, MAX_WEIGHT)
}

/// The settings, grouped by table.
pub const KEYS: &[Key] = &[
    key(
        "experiment.envs",
        Kind::Text("list of cover, blocks, coffee, cover-heavy, balance"),
        "all five",
        "environments of a sweep",
    ),
    key(
        "experiment.approaches",
        Kind::Text("list of ours, sym-pred, ablate-op, no-invent, oracle, maple"),
        "[\"ours\"]",
        "approaches of a sweep",
    ),
    key("experiment.seeds", Kind::Text("list of integers >= 0"), "[1, 2, 3, 4, 5]", "seeds of a sweep (tune on 1-5)"),
    key("experiment.num_tasks", int(1, MAX_TASKS), "the environment's (50)", "test tasks per run"),
    key("experiment.proposer", Kind::Text("grammar | vlm | grammar+vlm"), "grammar", "who proposes predicates (learn)"),
    key("experiment.perception", Kind::Text("sim | vlm | replay"), "sim", "who answers perception assertions"),
    key(
        "experiment.perception_profile",
        Kind::Text("perfect | uniform-5 | uniform-10 | vlm-like | FILE"),
        "perfect",
        "simulated perception's errors",
    ),
    key(
        "experiment.vlm",
        Kind::Text("PROVIDER:MODEL"),
        "none",
        "the model for --proposer vlm, --perception vlm and ViLa",
    ),
    key("plan.protocol", Kind::Text("ours | paper"), "ours", "how test tasks are planned (see `eval --help`)"),
    key("plan.distinct_objects", BOOL, "true", "ground HLAs only with distinct objects, as the reference does"),
    key("plan.budget", int(1, 100_000), "8 (Coffee 100)", "plans tried per task (the paper's n_abstract)"),
    key(
        "plan.heuristic",
        Kind::Text("ff | add | max | lmcut | goal-count | blind"),
        "ff (paper protocol: lmcut)",
        "the planner's heuristic",
    ),
    key("plan.timeout", Kind::Secs(WEEK), "300 (paper protocol, Blocks 30000)", "planning time per task"),
    key("vlm.max_attempts", int(1, 100), "8", "attempts per VLM request (retries on 429, 5xx, timeouts)"),
    key("vlm.backoff", Kind::Secs(3600.0), "1", "the first retry's delay (doubling, with jitter)"),
    key("vlm.timeout", Kind::Secs(86_400.0), "180", "how long to wait for a reply"),
    key("vlm.max_concurrent", int(1, 256), "4", "VLM requests in flight at once"),
    key("vlm.max_requests", int(1, 1_000_000_000), "no limit", "replies proposing may use (cached ones too)"),
    key("vlm.max_tokens", int(1, 1_000_000_000_000), "no limit", "tokens proposing may use (cached ones too)"),
    key("vlm.repair_rounds", int(0, 100), "2", "how often failing code goes back with its errors"),
    key(
        "learn.train_tasks",
        int(1, MAX_TASKS),
        "Cover 5, Blocks 20, Coffee 5, Cover Heavy 10, Balance 10; maple 1000",
        "training tasks",
    ),
    key("learn.iterations", int(1, 10_000), "10 (Cover Heavy 5)", "most iterations of the invention loop"),
    key("learn.pool_cap", int(1, 10_000_000), "the learner's", "most candidates kept in the pool"),
    key("learn.max_evals", int(1, 1_000_000_000), "the learner's", "most score evaluations per selection"),
    key(
        "learn.expected_nodes_after",
        Kind::Text("solve rate in [0, 1] | never"),
        "never",
        "switch to the expected-nodes score above this solve rate (the paper: 0)",
    ),
    key("learn.hla_weight", weight(), "the learner's", "weight of HLA complexity in the score"),
    key("learn.alpha", weight(), "the learner's", "weight of predicate cost in the score"),
    key("learn.support", weight(), "0", "records an HLA needs to be kept"),
    key("learn.relaxed_exploration", BOOL, "false", "explore a task with no plan with learned preconditions dropped"),
    key("learn.extra_param_weight", weight(), "1", "penalty of an HLA parameter that is not a skill argument"),
    key("learn.probes", int(0, 10_000), "4", "probes per exploration of a dropped precondition"),
    key("maple.cycles", int(1, 100_000), "20", "MAPLE's online learning cycles"),
    key(
        "maple.episodes",
        int(1, 10_000_000),
        "Cover and Cover Heavy 40, Blocks 400, Coffee 500, Balance 100",
        "MAPLE's episodes per cycle",
    ),
    key(
        "maple.max_episode_steps",
        int(1, 10_000_000),
        "1000",
        "an episode of cycle c runs at most min(2^(c+1), this) skills",
    ),
    key(
        "maple.fit_iters",
        int(1, 1_000_000_000),
        "10000",
        "most Adam steps per refit (the reference: 640000, on a GPU)",
    ),
    key("maple.no_change", int(1, 1_000_000_000), "5000", "stop a refit after this many steps without a lower loss"),
    key("maple.batch", int(1, 1 << 20), "512", "minibatch size of a refit"),
    key("maple.horizon", int(1, 10_000_000), "1000", "most skills the greedy policy runs per test task"),
    key(
        "maple.max_interactions",
        int(1, 1_000_000_000_000),
        "none",
        "stop training after this many executed skills (MAPLE on another approach's interaction budget)",
    ),
];

/// The setting called `name`.
pub fn find(name: &str) -> Option<&'static Key> {
    KEYS.iter().find(|k| k.name == name)
}

/// The known key nearest to `name` (for "did you mean").
pub fn nearest(name: &str) -> Option<&'static str> {
    KEYS.iter().map(|k| (edit_distance(k.name, name), k.name)).filter(|(d, _)| *d <= 3).min().map(|(_, n)| n)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// `value` as a whole number in the range of `key`.
pub(crate) fn whole(key: &Key, value: &str) -> Result<u64, String> {
    let Kind::Int(min, max) = key.kind else { return Err(format!("`{}` is not an integer setting", key.name)) };
    value
        .parse::<u64>()
        .ok()
        .filter(|n| (min..=max).contains(n))
        .ok_or_else(|| format!("must be a whole number in {min}..={max}"))
}

/// `value` as a number in the range of `key`.
fn number(key: &Key, value: &str) -> Result<f64, String> {
    let Kind::Num(min, max) = key.kind else { return Err(format!("`{}` is not a number setting", key.name)) };
    value
        .parse::<f64>()
        .ok()
        .filter(|x| (min..=max).contains(x))
        .ok_or_else(|| format!("must be a number in [{min}, {max}]"))
}

/// `value` as a duration in the range of `key`: checked before it becomes a `Duration`,
/// which panics on values it cannot hold.
fn secs(key: &Key, value: &str) -> Result<Duration, String> {
    let Kind::Secs(max) = key.kind else { return Err(format!("`{}` is not a duration setting", key.name)) };
    value
        .parse::<f64>()
        .ok()
        .filter(|s| *s > 0.0 && *s <= max)
        .map(Duration::from_secs_f64)
        .ok_or_else(|| format!("must be a number of seconds in (0, {max}]"))
}

fn boolean(value: &str) -> Result<bool, String> {
    value.parse::<bool>().map_err(|_| "must be `true` or `false`".to_string())
}

/// Sets `key` (a run setting, not `env.*` or `experiment.*`) in `run` from its text.
pub(crate) fn apply(run: &mut RunSettings, key: &str, value: &str) -> Result<(), String> {
    let Some(k) = find(key) else { return Err(format!("`{key}` is not a run setting")) };
    let int = || whole(k, value);
    let count = || whole(k, value).map(|n| n as usize);
    match key {
        "plan.protocol" => {
            run.paper_protocol = match value {
                "paper" => true,
                "ours" => false,
                _ => return Err("must be `ours` or `paper`".into()),
            }
        }
        "plan.distinct_objects" => run.distinct_objects = Some(boolean(value)?),
        "plan.budget" => run.budget = Some(count()?),
        "plan.heuristic" => run.heuristic = Some(value.parse().map_err(|e: String| e)?),
        "plan.timeout" => run.timeout = Some(secs(k, value)?),
        "vlm.max_attempts" => run.vlm_max_attempts = Some(int()? as u32),
        "vlm.backoff" => run.vlm_backoff = Some(secs(k, value)?),
        "vlm.timeout" => run.vlm_timeout = Some(secs(k, value)?),
        "vlm.max_concurrent" => run.vlm_max_concurrent = Some(count()?),
        "vlm.max_requests" => run.vlm_max_requests = Some(int()?),
        "vlm.max_tokens" => run.vlm_max_tokens = Some(int()?),
        "vlm.repair_rounds" => run.vlm_repair_rounds = Some(count()?),
        "learn.train_tasks" => run.train_tasks = Some(count()?),
        "learn.iterations" => run.learn_iterations = Some(count()?),
        "learn.pool_cap" => run.learn_pool_cap = Some(count()?),
        "learn.max_evals" => run.learn_max_evals = Some(count()?),
        "learn.expected_nodes_after" => {
            run.learn_switch = Some(match value {
                "never" => None,
                v => Some(
                    v.parse::<f64>()
                        .ok()
                        .filter(|x| (0.0..=1.0).contains(x))
                        .ok_or("must be a solve rate in [0, 1] or `never`")?,
                ),
            })
        }
        "learn.alpha" => run.learn_alpha = Some(number(k, value)?),
        "learn.relaxed_exploration" => run.learn_relaxed = Some(boolean(value)?),
        "learn.extra_param_weight" => run.learn_extra_param_weight = Some(number(k, value)?),
        "learn.probes" => run.learn_probes = Some(count()?),
        "learn.support" => run.learn_support = Some(number(k, value)?),
        "learn.hla_weight" => run.learn_hla_weight = Some(number(k, value)?),
        "maple.cycles" => run.maple.cycles = Some(count()?),
        "maple.episodes" => run.maple.episodes = Some(count()?),
        "maple.max_episode_steps" => run.maple.max_episode_steps = Some(count()?),
        "maple.fit_iters" => run.maple.fit_iters = Some(count()?),
        "maple.no_change" => run.maple.no_change = Some(count()?),
        "maple.batch" => run.maple.batch = Some(count()?),
        "maple.horizon" => run.maple.horizon = Some(count()?),
        "maple.max_interactions" => run.maple.max_interactions = Some(count()?),
        other => return Err(format!("`{other}` is not a run setting")),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every run setting of the list is one `apply` knows, and the other way round.
    #[test]
    fn the_list_and_apply_agree() {
        for k in KEYS.iter().filter(|k| !k.name.starts_with("experiment.")) {
            let mut run = RunSettings::default();
            // Some value of the right type is accepted; `apply` knows the key either way.
            let tried: Vec<Result<(), String>> =
                ["1", "true", "ours", "ff", "0.5", "never"].iter().map(|v| apply(&mut run, k.name, v)).collect();
            assert!(tried.iter().any(Result::is_ok), "{}: {tried:?}", k.name);
            assert!(tried.iter().all(|r| r.as_ref().err().is_none_or(|e| !e.contains("is not a run setting"))));
        }
        assert_eq!(nearest("plan.budgte"), Some("plan.budget"));
        assert_eq!(nearest("zzz"), None);
    }
}
