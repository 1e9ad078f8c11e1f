//! The learning trace: what the invention loop decided and why, as a sequence of events
//! ([`TraceEvent`]) handed to [`crate::invent::Observer::trace`]. The binary writes each event
//! as one JSON line (`trace.jsonl` in the run directory) and the report shows them as a
//! timeline, so that "why did it learn this precondition?" is answered from the run alone.
//!
//! Events are deterministic: they hold no wall time, only what the data decided, so two
//! runs of one seed write the same trace. Scores that are infinite (a set whose model
//! cannot be built or planned with) are `null`.
//!
//! # Schema
//!
//! Every event is a JSON object with `"event"` naming its kind (snake case) and
//! `"iteration"` (0 is the first exploration, before anything is learned). Predicate sets
//! list the invented predicates only: the given predicates Ψ0 are in every set.
//!
//! | `event` | fields |
//! |---|---|
//! | `iteration_start` | `strategy` (`"S1"`, `"S2"`; `null` at iteration 0), `proposes` (whether this iteration runs a proposal round) |
//! | `explored` | `solve_rate` (ρ), `failed_plans` (ν, failed probes and refuted blockers included), `tasks_without_plan`, `relaxed_tasks`, `blocker_tests` (tests of preconditions blocking a task without a plan), `blockers_wrong` (those whose skill succeeded: the model was wrong), `novel` (plans tried before were passed over: the iteration before changed nothing), `interactions` (skills executed by this exploration, probes and tests included), `states`, `transitions`, `failures` (the dataset after it) |
//! | `proposed` | `strategy`, `new_candidates`, `pool_size` |
//! | `scored` | `score_kind` (`classification`, `expected_nodes`), `candidates` (entering selection), `evaluations`, `top`: the best sets scored, best first, each `{predicates, score, right, records}` (`right`/`records`: records the set's intersection HLAs classify right, of how many; classification only) |
//! | `selected` | `set`, `score`, `runner_up` (`{predicates, score, right, records}` or `null`), `why` (a sentence), `per_skill` (`{skill, true_positives, false_negatives, false_positives, true_negatives}` of the set's intersection HLAs) |
//! | `hla` | `name` (as in `domain.pddl`), `skill`, `skill_args`, `parameters` (`?b0 - block`), `preconditions` (`{atom, positives, rules_out, failures}`: every positive segment of the HLA has the atom; `rules_out` counts the failures of the skill that the HLA without this atom would accept, `failures` the first of them as `{failure, state, skill}`), `add`, `delete`, `segments` (positive segments the HLA was learned from; 0 for an HLA kept from the previous model) |
//! | `probe` | `task`, `skill`, `hla` and `precondition` (the precondition tested; `null` when replayed from a checkpoint, or for a blocker test of several preconditions together), `outcome` (`succeeded`, `failed`, `not_reached`), `blocking` (`true`: a precondition that blocks a task, docs/design.md §2.1; `false`: one the optimistic learner dropped) |
//! | `stopped` | `reason` (`no_failed_plans`: no plan failed and no blocking precondition was left untested; `iteration_limit`, `vlm_budget_spent`, `learning_off`), `best_iteration`, `solve_rate`, `failed_plans` (of the best model, the one kept) |

use serde::{Deserialize, Serialize};

pub use crate::probe::ProbeResult;

/// One step of the learning trace (see the module documentation for the schema).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum TraceEvent {
    /// An iteration begins.
    IterationStart { iteration: usize, strategy: Option<String>, proposes: bool },
    /// An exploration (and the probes after it) ended.
    Explored {
        iteration: usize,
        #[serde(deserialize_with = "number::f64")]
        solve_rate: f64,
        failed_plans: usize,
        tasks_without_plan: usize,
        relaxed_tasks: usize,
        #[serde(default)]
        blocker_tests: usize,
        #[serde(default)]
        blockers_wrong: usize,
        /// The exploration looked for plans not tried before (the last iteration changed
        /// nothing).
        #[serde(default)]
        novel: bool,
        /// Walks from tasks no relaxation of the model plans for, and those that reached
        /// the goal.
        #[serde(default)]
        walks: usize,
        #[serde(default)]
        walks_reached: usize,
        interactions: usize,
        states: usize,
        transitions: usize,
        failures: usize,
    },
    /// A proposal round added candidates.
    Proposed { iteration: usize, strategy: String, new_candidates: usize, pool_size: usize },
    /// Selection scored predicate sets.
    Scored { iteration: usize, score_kind: String, candidates: usize, evaluations: usize, top: Vec<ScoredSet> },
    /// The set selection chose.
    Selected {
        iteration: usize,
        set: Vec<String>,
        #[serde(deserialize_with = "number::opt_f64")]
        score: Option<f64>,
        runner_up: Option<ScoredSet>,
        why: String,
        per_skill: Vec<Confusion>,
    },
    /// An HLA learned for the selected set.
    Hla {
        iteration: usize,
        name: String,
        skill: String,
        skill_args: Vec<String>,
        parameters: Vec<String>,
        preconditions: Vec<Precondition>,
        add: Vec<String>,
        delete: Vec<String>,
        segments: usize,
    },
    /// A probe of a dropped precondition ran.
    Probe {
        iteration: usize,
        task: usize,
        skill: String,
        hla: Option<String>,
        precondition: Option<String>,
        outcome: ProbeResult,
        /// The precondition blocks a task the model found no plan for (a blocker test,
        /// docs/design.md §2.1), rather than one the optimistic learner dropped.
        #[serde(default)]
        blocking: bool,
    },
    /// The loop ended.
    Stopped {
        iteration: usize,
        reason: StopReason,
        best_iteration: usize,
        #[serde(deserialize_with = "number::f64")]
        solve_rate: f64,
        failed_plans: usize,
    },
}

impl TraceEvent {
    /// The iteration the event belongs to.
    pub fn iteration(&self) -> usize {
        match self {
            TraceEvent::IterationStart { iteration, .. }
            | TraceEvent::Explored { iteration, .. }
            | TraceEvent::Proposed { iteration, .. }
            | TraceEvent::Scored { iteration, .. }
            | TraceEvent::Selected { iteration, .. }
            | TraceEvent::Hla { iteration, .. }
            | TraceEvent::Probe { iteration, .. }
            | TraceEvent::Stopped { iteration, .. } => *iteration,
        }
    }
}

/// A predicate set selection scored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScoredSet {
    /// Its invented predicates, by name.
    pub predicates: Vec<String>,
    /// Lower is better; `null` when infinite.
    #[serde(deserialize_with = "number::opt_f64")]
    pub score: Option<f64>,
    /// Records its intersection HLAs classify right, of how many (classification only).
    pub right: Option<usize>,
    pub records: Option<usize>,
}

/// How the intersection HLAs of a set classify one skill's records.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Confusion {
    pub skill: String,
    /// Positives accepted, positives refused, failures accepted, failures refused.
    pub true_positives: usize,
    pub false_negatives: usize,
    pub false_positives: usize,
    pub true_negatives: usize,
}

/// A precondition of a learned HLA and the evidence for it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Precondition {
    /// The atom over the HLA's parameters (`Clear(?b1)`).
    pub atom: String,
    /// Positive segments of the HLA, all of which have the atom.
    pub positives: usize,
    /// Failures of the skill that the HLA without this atom would accept: the atom is what
    /// tells them from the positives.
    pub rules_out: usize,
    /// The first of those failures.
    pub failures: Vec<FailureRef>,
}

/// A recorded failure: its index among the dataset's failures, its state, the skill.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FailureRef {
    pub failure: usize,
    pub state: usize,
    pub skill: String,
}

/// Why the loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// No plan failed at the best solve rate so far and no precondition that blocks a
    /// training task is left untested (docs/design.md §1): the model looks done.
    NoFailedPlans,
    /// The configured number of iterations ran.
    IterationLimit,
    /// The VLM proposer's budget is spent.
    VlmBudgetSpent,
    /// Learning is off: the initial model was explored once.
    LearningOff,
}

impl StopReason {
    /// The reason's name as results and the trace write it (`no_failed_plans`, ...).
    pub fn tag(self) -> &'static str {
        match self {
            StopReason::NoFailedPlans => "no_failed_plans",
            StopReason::IterationLimit => "iteration_limit",
            StopReason::VlmBudgetSpent => "vlm_budget_spent",
            StopReason::LearningOff => "learning_off",
        }
    }

    /// The reason as a sentence, for the run's log.
    pub fn describe(self) -> &'static str {
        match self {
            StopReason::NoFailedPlans => {
                "no plan failed at the best solve rate and no precondition blocking a training task was left untested"
            }
            StopReason::IterationLimit => "the iteration limit (learn.iterations) was reached",
            StopReason::VlmBudgetSpent => "the VLM's budget is spent",
            StopReason::LearningOff => "learning is off: the initial model was explored once",
        }
    }
}

/// Numbers read through `serde_json::Value`: the workspace's `serde_json/arbitrary_precision`
/// (which starlark turns on) hands an internally tagged enum's buffered numbers over as maps,
/// which a plain `f64` refuses.
mod number {
    use serde::Deserialize;
    use serde::de::{Deserializer, Error};

    pub fn f64<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        serde_json::Value::deserialize(d)?.as_f64().ok_or_else(|| D::Error::custom("expected a number"))
    }

    pub fn opt_f64<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        match serde_json::Value::deserialize(d)? {
            serde_json::Value::Null => Ok(None),
            v => v.as_f64().map(Some).ok_or_else(|| D::Error::custom("expected a number or null")),
        }
    }
}

/// A score as the trace writes it (JSON has no infinity).
pub(crate) fn finite(score: f64) -> Option<f64> {
    score.is_finite().then_some(score)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stop_reasons_tag_is_its_serialised_name() {
        for r in
            [StopReason::NoFailedPlans, StopReason::IterationLimit, StopReason::VlmBudgetSpent, StopReason::LearningOff]
        {
            assert_eq!(serde_json::to_string(&r).unwrap(), format!("\"{}\"", r.tag()));
        }
    }

    #[test]
    fn events_are_tagged_snake_case_and_round_trip() {
        let e = TraceEvent::Stopped {
            iteration: 3,
            reason: StopReason::NoFailedPlans,
            best_iteration: 2,
            solve_rate: 1.0,
            failed_plans: 0,
        };
        let json = serde_json::to_string(&e).unwrap();
        assert!(json.starts_with(r#"{"event":"stopped","iteration":3,"reason":"no_failed_plans""#), "{json}");
        assert_eq!(serde_json::from_str::<TraceEvent>(&json).unwrap(), e);
        assert_eq!(e.iteration(), 3);
        let p = TraceEvent::Probe {
            iteration: 1,
            task: 0,
            skill: "Pick(b0)".into(),
            hla: None,
            precondition: None,
            outcome: ProbeResult::NotReached,
            blocking: false,
        };
        let json = serde_json::to_string(&p).unwrap();
        assert!(json.contains(r#""event":"probe""#) && json.contains(r#""outcome":"not_reached""#), "{json}");
        assert_eq!(serde_json::from_str::<TraceEvent>(&json).unwrap(), p);
    }

    #[test]
    fn infinite_scores_are_null() {
        assert_eq!(finite(f64::INFINITY), None);
        assert_eq!(finite(-2.5), Some(-2.5));
        let s = ScoredSet { predicates: vec![], score: finite(f64::INFINITY), right: None, records: None };
        assert!(serde_json::to_string(&s).unwrap().contains(r#""score":null"#));
    }
}
