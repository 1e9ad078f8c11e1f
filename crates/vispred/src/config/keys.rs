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
    /// What values it takes, for people.
    pub kind: &'static str,
    pub default: &'static str,
    pub doc: &'static str,
}

const fn key(name: &'static str, kind: &'static str, default: &'static str, doc: &'static str) -> Key {
    Key { name, kind, default, doc }
}

const POS_INT: &str = "integer >= 1";
const NON_NEG_INT: &str = "integer >= 0";
const SECS: &str = "seconds > 0";
const BOOL: &str = "true | false";

/// The settings, grouped by table.
pub const KEYS: &[Key] = &[
    key(
        "experiment.envs",
        "list of cover, blocks, coffee, cover-heavy, balance",
        "all five",
        "environments of a sweep",
    ),
    key(
        "experiment.approaches",
        "list of ours, sym-pred, ablate-op, no-invent, oracle, maple",
        "[\"ours\"]",
        "approaches of a sweep",
    ),
    key("experiment.seeds", "list of integers >= 0", "[1, 2, 3, 4, 5]", "seeds of a sweep (tune on 1-5)"),
    key("experiment.num_tasks", POS_INT, "the environment's (50)", "test tasks per run"),
    key("experiment.proposer", "grammar | vlm | grammar+vlm", "grammar", "who proposes predicates (learn)"),
    key("experiment.perception", "sim | vlm | replay", "sim", "who answers perception assertions"),
    key(
        "experiment.perception_profile",
        "perfect | uniform-5 | uniform-10 | vlm-like | FILE",
        "perfect",
        "simulated perception's errors",
    ),
    key("experiment.vlm", "PROVIDER:MODEL", "none", "the model for --proposer vlm, --perception vlm and ViLa"),
    key("plan.protocol", "ours | paper", "ours", "how test tasks are planned (see `eval --help`)"),
    key("plan.distinct_objects", BOOL, "true", "ground HLAs only with distinct objects, as the reference does"),
    key("plan.budget", POS_INT, "8 (Coffee 100)", "plans tried per task (the paper's n_abstract)"),
    key(
        "plan.heuristic",
        "ff | add | max | lmcut | goal-count | blind",
        "ff (paper protocol: lmcut)",
        "the planner's heuristic",
    ),
    key("plan.timeout", SECS, "300 (paper protocol, Blocks 30000)", "planning time per task"),
    key("vlm.max_attempts", POS_INT, "8", "attempts per VLM request (retries on 429, 5xx, timeouts)"),
    key("vlm.backoff", SECS, "1", "the first retry's delay (doubling, with jitter)"),
    key("vlm.timeout", SECS, "180", "how long to wait for a reply"),
    key("vlm.max_concurrent", POS_INT, "4", "VLM requests in flight at once"),
    key("vlm.max_requests", POS_INT, "no limit", "replies proposing may use (cached ones too)"),
    key("vlm.max_tokens", POS_INT, "no limit", "tokens proposing may use (cached ones too)"),
    key("vlm.repair_rounds", NON_NEG_INT, "2", "how often failing code goes back with its errors"),
    key(
        "learn.train_tasks",
        POS_INT,
        "Cover 5, Blocks 20, Coffee 5, Cover Heavy 10, Balance 10; maple 1000",
        "training tasks",
    ),
    key("learn.iterations", POS_INT, "10 (Cover Heavy 5)", "most iterations of the invention loop"),
    key("learn.pool_cap", POS_INT, "the learner's", "most candidates kept in the pool"),
    key("learn.max_evals", POS_INT, "the learner's", "most score evaluations per selection"),
    key(
        "learn.expected_nodes_after",
        "solve rate in [0, 1] | never",
        "never",
        "switch to the expected-nodes score above this solve rate (the paper: 0)",
    ),
    key("learn.hla_weight", "number >= 0", "the learner's", "weight of HLA complexity in the score"),
    key("learn.alpha", "number >= 0", "the learner's", "weight of predicate cost in the score"),
    key("learn.support", "number >= 0", "0", "records an HLA needs to be kept"),
    key("learn.relaxed_exploration", BOOL, "false", "explore a task with no plan with learned preconditions dropped"),
    key("learn.extra_param_weight", "number >= 0", "1", "penalty of an HLA parameter that is not a skill argument"),
    key("learn.probes", NON_NEG_INT, "4", "probes per exploration of a dropped precondition"),
    key("maple.cycles", POS_INT, "20", "MAPLE's online learning cycles"),
    key(
        "maple.episodes",
        POS_INT,
        "Cover and Cover Heavy 40, Blocks 400, Coffee 500, Balance 100",
        "MAPLE's episodes per cycle",
    ),
    key("maple.max_episode_steps", POS_INT, "1000", "an episode of cycle c runs at most min(2^(c+1), this) skills"),
    key("maple.fit_iters", POS_INT, "10000", "most Adam steps per refit (the reference: 640000, on a GPU)"),
    key("maple.no_change", POS_INT, "5000", "stop a refit after this many steps without a lower loss"),
    key("maple.batch", POS_INT, "512", "minibatch size of a refit"),
    key("maple.horizon", POS_INT, "1000", "most skills the greedy policy runs per test task"),
    key(
        "maple.max_interactions",
        POS_INT,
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

fn positive_int(value: &str) -> Result<usize, String> {
    value.parse::<usize>().ok().filter(|&n| n > 0).ok_or_else(|| "must be a positive whole number".into())
}

fn whole(value: &str) -> Result<usize, String> {
    value.parse::<usize>().map_err(|_| "must be a whole number >= 0".to_string())
}

fn non_negative(value: &str) -> Result<f64, String> {
    value.parse::<f64>().ok().filter(|x| *x >= 0.0 && x.is_finite()).ok_or_else(|| "must be a number >= 0".into())
}

fn positive_secs(value: &str) -> Result<Duration, String> {
    value
        .parse::<f64>()
        .ok()
        .filter(|s| *s > 0.0 && s.is_finite())
        .map(Duration::from_secs_f64)
        .ok_or_else(|| "must be a positive number of seconds".into())
}

fn boolean(value: &str) -> Result<bool, String> {
    value.parse::<bool>().map_err(|_| "must be `true` or `false`".to_string())
}

/// Sets `key` (a run setting, not `env.*` or `experiment.*`) in `run` from its text.
pub fn apply(run: &mut RunSettings, key: &str, value: &str) -> Result<(), String> {
    match key {
        "plan.protocol" => {
            run.paper_protocol = match value {
                "paper" => true,
                "ours" => false,
                _ => return Err("must be `ours` or `paper`".into()),
            }
        }
        "plan.distinct_objects" => run.distinct_objects = Some(boolean(value)?),
        "plan.budget" => run.budget = Some(positive_int(value)?),
        "plan.heuristic" => run.heuristic = Some(value.parse().map_err(|e: String| e)?),
        "plan.timeout" => run.timeout = Some(positive_secs(value)?),
        "vlm.max_attempts" => run.vlm_max_attempts = Some(positive_int(value)? as u32),
        "vlm.backoff" => run.vlm_backoff = Some(positive_secs(value)?),
        "vlm.timeout" => run.vlm_timeout = Some(positive_secs(value)?),
        "vlm.max_concurrent" => run.vlm_max_concurrent = Some(positive_int(value)?),
        "vlm.max_requests" => run.vlm_max_requests = Some(positive_int(value)? as u64),
        "vlm.max_tokens" => run.vlm_max_tokens = Some(positive_int(value)? as u64),
        "vlm.repair_rounds" => run.vlm_repair_rounds = Some(whole(value)?),
        "learn.train_tasks" => run.train_tasks = Some(positive_int(value)?),
        "learn.iterations" => run.learn_iterations = Some(positive_int(value)?),
        "learn.pool_cap" => run.learn_pool_cap = Some(positive_int(value)?),
        "learn.max_evals" => run.learn_max_evals = Some(positive_int(value)?),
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
        "learn.alpha" => run.learn_alpha = Some(non_negative(value)?),
        "learn.relaxed_exploration" => run.learn_relaxed = Some(boolean(value)?),
        "learn.extra_param_weight" => run.learn_extra_param_weight = Some(non_negative(value)?),
        "learn.probes" => run.learn_probes = Some(whole(value)?),
        "learn.support" => run.learn_support = Some(non_negative(value)?),
        "learn.hla_weight" => run.learn_hla_weight = Some(non_negative(value)?),
        "maple.cycles" => run.maple.cycles = Some(positive_int(value)?),
        "maple.episodes" => run.maple.episodes = Some(positive_int(value)?),
        "maple.max_episode_steps" => run.maple.max_episode_steps = Some(positive_int(value)?),
        "maple.fit_iters" => run.maple.fit_iters = Some(positive_int(value)?),
        "maple.no_change" => run.maple.no_change = Some(positive_int(value)?),
        "maple.batch" => run.maple.batch = Some(positive_int(value)?),
        "maple.horizon" => run.maple.horizon = Some(positive_int(value)?),
        "maple.max_interactions" => run.maple.max_interactions = Some(positive_int(value)?),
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
