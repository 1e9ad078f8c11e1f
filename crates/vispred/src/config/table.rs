//! The settings: one row per key — name, kind, meaning and the field of [`Settings`] it sets.
//! The config parser, `--set`, `vispred config keys`, the `--set` help of `learn` and `eval`
//! and docs/settings.md all read this table. A default is the field's value in
//! [`Settings::default`]; an environment's own defaults are its
//! [`vispred_core::Environment::setting_defaults`].
//!
//! Adding a setting: one row here (a [`Field`] reading and writing the library config field)
//! and the code that uses the field.

use vispred_learn::ExecMode;
use vispred_learn::propose::Strategy;

use super::experiment::{APPROACHES, items, one_of, show_list};
use super::keys::{Custom, Field, Key, Kind, whole};
use super::settings::Protocol;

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

/// A row reading and writing one field of [`Settings`].
macro_rules! at {
    ($ty:ty, $($f:ident).+) => {
        &Field::<$ty> { get: |s| s.$($f).+, set: |s, v| s.$($f).+ = v }
    };
}

const fn key(name: &'static str, kind: Kind, doc: &'static str, field: &'static dyn super::keys::Access) -> Key {
    Key::new(name, kind, doc, field)
}

/// The settings, grouped by table.
pub const KEYS: &[Key] = &[
    key(
        "experiment.envs",
        Kind::Text("list of environments (`vispred envs list`)"),
        "environments of a sweep",
        &Custom {
            get: |s| show_list(&s.experiment.envs),
            set: |s, v| {
                s.experiment.envs = items(v, |e| one_of(e, &vispred_sim::ENV_NAMES, "environment"))?;
                Ok(())
            },
        },
    ),
    key(
        "experiment.approaches",
        Kind::Text("list of ours, sym-pred, ablate-op, no-invent, oracle, maple"),
        "approaches of a sweep",
        &Custom {
            get: |s| show_list(&s.experiment.approaches),
            set: |s, v| {
                s.experiment.approaches = items(v, |a| one_of(a, &APPROACHES, "approach"))?;
                Ok(())
            },
        },
    ),
    key(
        "experiment.seeds",
        Kind::Text("list of integers >= 0"),
        "seeds of a sweep (tune on 1-5)",
        &Custom {
            get: |s| show_list(&s.experiment.seeds),
            set: |s, v| {
                s.experiment.seeds =
                    items(v, |x| x.parse::<u64>().map_err(|_| format!("seed `{x}` is not a whole number >= 0")))?;
                Ok(())
            },
        },
    ),
    key(
        "experiment.num_tasks",
        int(1, MAX_TASKS),
        "test tasks per run (`env`: the environment's, see `vispred envs list`)",
        at!(Option<usize>, experiment.num_tasks),
    )
    .unset_by("env"),
    key(
        "experiment.proposer",
        Kind::Text("grammar | vlm | grammar+vlm"),
        "who proposes predicates (learn)",
        &Custom {
            get: |s| s.experiment.proposer.clone(),
            set: |s, v| {
                s.experiment.proposer = one_of(v, &["grammar", "vlm", "grammar+vlm"], "proposer")?;
                Ok(())
            },
        },
    ),
    key(
        "experiment.perception",
        Kind::Text("sim | vlm | replay"),
        "who answers perception assertions",
        &Custom {
            get: |s| s.experiment.perception.clone(),
            set: |s, v| {
                s.experiment.perception = one_of(v, &["sim", "vlm", "replay"], "perception")?;
                Ok(())
            },
        },
    ),
    key(
        "experiment.perception_profile",
        Kind::Text("perfect | uniform-5 | uniform-10 | vlm-like | vlm-sticky | FILE"),
        "simulated perception's errors (a FILE in a config is found beside it)",
        &Custom {
            get: |s| s.experiment.perception_profile.clone(),
            set: |s, v| {
                s.experiment.perception_profile = v.to_string();
                Ok(())
            },
        },
    ),
    key(
        "experiment.vlm",
        Kind::Text("PROVIDER:MODEL | none"),
        "the model for --proposer vlm, --perception vlm and ViLa",
        &Custom {
            get: |s| s.experiment.vlm.clone().unwrap_or_else(|| "none".into()),
            set: |s, v| {
                s.experiment.vlm = match v {
                    "none" => None,
                    v if v.contains(':') => Some(v.to_string()),
                    _ => return Err("is PROVIDER:MODEL, e.g. `openai:gpt-4o`".into()),
                };
                Ok(())
            },
        },
    ),
    key(
        "plan.protocol",
        Kind::Text("ours | paper"),
        "how test tasks are planned: `ours`, a lazy GBFS plan with hFF first, then the plan stream with \
         hFF; `paper`, the reference's A* with plan.paper_heuristic, ties broken at random from the seed, \
         plan.paper_timeout per task",
        &Custom {
            get: |s| match s.plan.protocol {
                Protocol::Ours => "ours".into(),
                Protocol::Paper => "paper".into(),
            },
            set: |s, v| {
                s.plan.protocol = match v {
                    "paper" => Protocol::Paper,
                    "ours" => Protocol::Ours,
                    _ => return Err("must be `ours` or `paper`".into()),
                };
                Ok(())
            },
        },
    ),
    key(
        "plan.distinct_objects",
        BOOL,
        "ground HLAs only with distinct objects, as the reference does (evaluation and exploration)",
        &Field::<bool> {
            get: |s| s.exec.ground.distinct_objects,
            set: |s, v| {
                s.exec.ground.distinct_objects = v;
                s.invent.explore.ground.distinct_objects = v;
            },
        },
    ),
    key(
        "plan.budget",
        int(1, 100_000),
        "plans tried per task, in evaluation and exploration (the paper's n_abstract)",
        &Field::<usize> {
            get: |s| s.exec.max_plans,
            set: |s, v| {
                s.exec.max_plans = v;
                s.invent.explore.max_plans = v;
            },
        },
    ),
    key(
        "plan.heuristic",
        Kind::Text("ff | add | max | lmcut | goal-count | blind"),
        "the planner's heuristic, in evaluation and exploration (paper protocol, unset: plan.paper_heuristic)",
        &Field::<vispred_plan::HeuristicKind> {
            get: |s| s.exec.heuristic,
            set: |s, v| {
                s.exec.heuristic = v;
                s.invent.explore.heuristic = v;
            },
        },
    )
    .also(|s| format!("exploration {}", s.invent.explore.heuristic)),
    key(
        "plan.timeout",
        Kind::Secs(WEEK),
        "planning time per task, in evaluation and exploration (paper protocol, unset: plan.paper_timeout)",
        &Field::<std::time::Duration> {
            get: |s| s.exec.plan_timeout,
            set: |s, v| {
                s.exec.plan_timeout = v;
                s.invent.explore.plan_timeout = v;
            },
        },
    )
    .also(|s| format!("exploration {}", s.invent.explore.plan_timeout.as_secs_f64())),
    key(
        "plan.paper_heuristic",
        Kind::Text("ff | add | max | lmcut | goal-count | blind"),
        "the paper protocol's heuristic unless plan.heuristic is set (goal-count where the model has derived predicates)",
        at!(vispred_plan::HeuristicKind, plan.paper_heuristic),
    ),
    key(
        "plan.paper_timeout",
        Kind::Secs(WEEK),
        "the paper protocol's planning time per task unless plan.timeout is set (the reference's per environment)",
        at!(std::time::Duration, plan.paper_timeout),
    ),
    key(
        "exec.mode",
        Kind::Text("reset | closed-loop"),
        "how test tasks' plans are run: `closed-loop`, one episode per task that looks after every skill at \
         the atoms the plan needs and replans from a new look on a mismatch, a failed skill or a missed goal \
         (plan.budget plans in all); `reset`, each plan from the task's initial state, open loop (the paper's \
         protocol, which plan.protocol=paper implies)",
        &Custom {
            get: |s| s.exec.mode.name().into(),
            set: |s, v| {
                s.exec.mode = match v {
                    "reset" => ExecMode::Reset,
                    "closed-loop" => ExecMode::ClosedLoop,
                    _ => return Err("must be `reset` or `closed-loop`".into()),
                };
                Ok(())
            },
        },
    ),
    key(
        "perception.reask_below",
        Kind::Num(0.0, 1.0),
        "an answer less confident than this is unsure: learning counts it as unknown (no effect, no veto \
         of a precondition); the closed loop asks it again from a wider view, and one that stays below it \
         keeps what the model predicts; answers without a confidence are sure",
        at!(f64, exec.reask.below),
    ),
    key(
        "perception.max_reasks",
        int(0, 8),
        "closed loop: how many other views an unsure answer is asked from, at most (0: never again)",
        at!(u32, exec.reask.max),
    ),
    key(
        "vlm.logprobs",
        Kind::Bool,
        "ask OpenAI-compatible and Gemini servers for token log-probabilities, which give VLM answers their \
         confidence (a server that rejects the field is asked again without it, and its answers are certain)",
        at!(bool, client.logprobs),
    ),
    key(
        "vlm.max_attempts",
        int(1, 100),
        "attempts per VLM request (retries on 429, 5xx, timeouts)",
        at!(u32, client.max_attempts),
    ),
    key(
        "vlm.backoff",
        Kind::Secs(3600.0),
        "the first retry's delay (doubling, with jitter)",
        at!(std::time::Duration, client.initial_backoff),
    ),
    key(
        "vlm.timeout",
        Kind::Secs(86_400.0),
        "how long to wait for a reply",
        at!(std::time::Duration, client.read_timeout),
    ),
    key("vlm.max_concurrent", int(1, 256), "VLM requests in flight at once", at!(usize, client.max_concurrent)),
    key(
        "vlm.max_requests",
        int(1, 1_000_000_000),
        "replies proposing may use (cached ones too, so a rerun stops where the first run did); when spent, \
         the iteration finishes and the model so far is saved and evaluated",
        at!(Option<u64>, vlm.budget.max_requests),
    )
    .unset_by("none"),
    key(
        "vlm.max_tokens",
        int(1, 1_000_000_000_000),
        "tokens proposing may use (cached ones too), as vlm.max_requests",
        at!(Option<u64>, vlm.budget.max_tokens),
    )
    .unset_by("none"),
    key(
        "vlm.repair_rounds",
        int(0, 100),
        "how often failing code goes back to the VLM with its errors",
        at!(usize, vlm.repair_rounds),
    ),
    key(
        "vlm.batches",
        int(1, 100),
        "VLM proposal batches per proposal round (docs/design.md §3.1)",
        at!(usize, invent.vlm_batches),
    ),
    key(
        "learn.train_tasks",
        int(1, MAX_TASKS),
        "training tasks (`env`: the environment's, see `vispred envs list`; maple: 1000)",
        at!(Option<usize>, train_tasks),
    )
    .unset_by("env"),
    key("learn.iterations", int(1, 10_000), "most iterations of the invention loop", at!(usize, invent.max_iterations)),
    key(
        "learn.first_strategy",
        Kind::Text("transitions | discrimination"),
        "the first proposal round's strategy (S2 transitions, S1 discrimination); rounds alternate after it",
        &Custom {
            get: |s| match s.invent.first_strategy {
                Strategy::Transitions => "transitions".into(),
                Strategy::Discrimination => "discrimination".into(),
            },
            set: |s, v| {
                s.invent.first_strategy = match v {
                    "transitions" => Strategy::Transitions,
                    "discrimination" => Strategy::Discrimination,
                    _ => return Err("must be `transitions` or `discrimination`".into()),
                };
                Ok(())
            },
        },
    ),
    key("learn.pool_cap", int(1, 10_000_000), "most candidates entering selection", at!(usize, invent.pool_cap)),
    key(
        "learn.max_evals",
        int(1, 1_000_000_000),
        "most score evaluations per selection",
        at!(usize, invent.select.max_evals),
    ),
    key(
        "learn.expected_nodes_after",
        Kind::Num(0.0, 1.0),
        "switch to the expected-nodes score once the solve rate exceeds this (the paper: 0)",
        at!(Option<f64>, invent.expected_nodes_after),
    )
    .unset_by("never"),
    key("learn.hla_weight", weight(), "weight of the HLAs' size in the score", at!(f64, invent.select.hla_weight)),
    key("learn.alpha", weight(), "weight of predicate complexity in the score", at!(f64, invent.select.alpha)),
    key(
        "learn.support",
        weight(),
        "records each invented predicate must set right to be selected",
        at!(f64, invent.select.support),
    ),
    key(
        "learn.relaxed_exploration",
        BOOL,
        "explore a training task the model finds no plan for with its learned preconditions dropped",
        at!(bool, invent.explore.relaxed_when_stuck),
    ),
    key(
        "learn.extra_param_weight",
        weight(),
        "score weight of each HLA parameter that is not a skill argument",
        at!(f64, invent.select.extra_param_weight),
    ),
    key(
        "learn.probes",
        int(0, 10_000),
        "most probes per exploration of a precondition the optimistic learner dropped, run once no plan fails \
         at the best solve rate: the skill is tried where only that precondition is false (0: none)",
        at!(usize, invent.explore.probes),
    ),
    key(
        "learn.blocker_tests",
        int(0, 10_000),
        "most tests per exploration of a precondition that blocks a training task the model finds no plan for, \
         run when the probes run: the skill is tried where the model with that precondition dropped would run it \
         (docs/design.md §2.1; 0: none, and the loop may stop on a model that plans for few tasks)",
        at!(usize, invent.explore.blocker_tests),
    ),
    key(
        "learn.blocker_tests_per_task",
        int(0, 10_000),
        "most blocker tests of one training task over the whole run: past it, the task's blocking preconditions \
         count as tested (a task that is truly impossible costs at most this many)",
        at!(usize, invent.explore.blocker_tests_per_task),
    ),
    key(
        "learn.walks",
        int(0, 10_000),
        "most walks per exploration from a training task that no relaxation of the model plans for (its goal \
         needs an effect or a predicate the model lacks): untried skills are run from the task's initial state \
         (docs/design.md §2.2; they run where blocker tests do, so learn.blocker_tests=0 turns them off too; 0: \
         none, and the loop may stop on a model that plans for no task)",
        at!(usize, invent.explore.walks),
    ),
    key(
        "learn.walks_per_task",
        int(0, 10_000),
        "most walks from one training task over the whole run",
        at!(usize, invent.explore.walks_per_task),
    ),
    key(
        "learn.walk_length",
        int(1, 10_000),
        "most skills one walk runs (never past the world's cap of skill calls)",
        at!(usize, invent.explore.walk_length),
    ),
    key("maple.cycles", int(1, 100_000), "MAPLE's online learning cycles", at!(usize, maple.cycles)),
    key("maple.episodes", int(1, 10_000_000), "MAPLE's episodes per cycle", at!(usize, maple.episodes_per_cycle)),
    key(
        "maple.max_episode_steps",
        int(1, 10_000_000),
        "an episode of cycle c runs at most min(2^(c+1), this) skills",
        at!(usize, maple.max_episode_steps),
    ),
    key(
        "maple.fit_iters",
        int(1, 1_000_000_000),
        "most Adam steps per refit (the reference: 640000, on a GPU)",
        at!(usize, maple.fit.max_iters),
    ),
    key(
        "maple.no_change",
        int(1, 1_000_000_000),
        "stop a refit after this many steps without a lower minibatch loss",
        at!(usize, maple.fit.n_iter_no_change),
    ),
    key("maple.batch", int(1, 1 << 20), "minibatch size of a refit", at!(usize, maple.fit.batch)),
    key(
        "maple.horizon",
        int(1, 10_000_000),
        "most skills the greedy policy runs per test task",
        at!(usize, maple.horizon),
    ),
    key(
        "maple.max_interactions",
        int(1, 1_000_000_000_000),
        "stop training after this many executed skills (MAPLE on another approach's interaction budget)",
        at!(Option<usize>, maple.max_interactions),
    )
    .unset_by("none"),
];

/// `--num-tasks`: a count in the range `experiment.num_tasks` documents.
pub(crate) fn num_tasks(value: &str) -> Result<usize, String> {
    let key = super::keys::find("experiment.num_tasks").expect("experiment.num_tasks is listed");
    whole(key, value).map(|n| n as usize)
}

#[cfg(test)]
#[path = "table_tests.rs"]
mod tests;
