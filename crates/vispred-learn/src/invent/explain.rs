//! The trace events of the loop's steps (see [`crate::trace`]): what was scored and chosen,
//! the HLAs learned with the evidence for each precondition, probes and their outcomes.

use std::collections::BTreeMap;

use vispred_core::{ObjectId, Task, TypeId};

use crate::candidate::{CandId, Pool};
use crate::data::Dataset;
use crate::explore::ExploreOutcome;
use crate::hla::{LAtom, LearnedHla};
use crate::operators::{Abstracted, Intersected, objects_of};
use crate::probe::{Probe, ProbeResult};
use crate::select::{Evaluated, ScoreKind, Scorer, Selection, classify_records};
use crate::trace::{Confusion, FailureRef, Precondition, ScoredSet, TraceEvent, finite};

/// What a planned probe or blocker test tests: the HLA (by its model name) and the
/// precondition.
pub(super) struct Tested {
    hla: String,
    precondition: Option<String>,
}

impl Tested {
    /// HLA `k`'s precondition `atom` (`None`: several of its preconditions together).
    pub fn of(pool: &Pool, hlas: &[LearnedHla], k: usize, atom: Option<&LAtom>) -> Self {
        let h = &hlas[k];
        Tested { hla: hla_name(hlas, k), precondition: atom.map(|a| h.atom_text(a, pool.table(), pool.types())) }
    }
}

/// HLA `k`'s name in the model file: its skill and how many HLAs of that skill come before it.
pub(super) fn hla_name(hlas: &[LearnedHla], k: usize) -> String {
    let before = hlas[..k].iter().filter(|h| h.skill == hlas[k].skill).count();
    format!("{}{before}", hlas[k].skill)
}

pub(super) fn explored(ite: usize, out: &ExploreOutcome, solve_rate: f64, data: &Dataset) -> TraceEvent {
    TraceEvent::Explored {
        iteration: ite,
        solve_rate,
        failed_plans: out.failed_plans,
        tasks_without_plan: out.plans.iter().filter(|p| p.is_empty()).count(),
        relaxed_tasks: out.relaxed.len(),
        blocker_tests: out.blocker_tests,
        blockers_wrong: out.blockers_wrong,
        novel: out.novel,
        walks: out.walks,
        walks_reached: out.walks_reached,
        interactions: out.interactions,
        states: data.num_states(),
        transitions: data.num_transitions(),
        failures: data.num_failures(),
    }
}

pub(super) fn probe(
    ite: usize,
    tasks: &[Task],
    probe: &Probe,
    why: Option<&Tested>,
    outcome: ProbeResult,
    blocking: bool,
) -> TraceEvent {
    let skill = tasks.get(probe.task).map_or_else(|| probe.skill.name.clone(), |t| probe.skill.label(&t.init));
    TraceEvent::Probe {
        iteration: ite,
        task: probe.task,
        skill,
        hla: why.map(|w| w.hla.clone()),
        precondition: why.and_then(|w| w.precondition.clone()),
        outcome,
        blocking,
    }
}

/// The name the trace gives a score kind.
fn kind_name(kind: ScoreKind) -> &'static str {
    match kind {
        ScoreKind::Classification => "classification",
        ScoreKind::ExpectedNodes => "expected_nodes",
    }
}

fn scored_set(e: &Evaluated, pool: &Pool, given: &[CandId]) -> ScoredSet {
    ScoredSet {
        predicates: invented_names(&e.set, pool, given),
        score: finite(e.score),
        right: e.right,
        records: e.right.map(|_| e.records),
    }
}

fn invented_names(set: &[CandId], pool: &Pool, given: &[CandId]) -> Vec<String> {
    set.iter().filter(|c| !given.contains(c)).map(|&c| pool.get(c).name.clone()).collect()
}

pub(super) fn scored(ite: usize, candidates: usize, scorer: &Scorer<'_>, given: &[CandId], n: usize) -> TraceEvent {
    TraceEvent::Scored {
        iteration: ite,
        score_kind: kind_name(scorer.kind()).into(),
        candidates,
        evaluations: scorer.evals(),
        top: scorer.top().iter().take(n).map(|e| scored_set(e, scorer.pool(), given)).collect(),
    }
}

/// The selected set, the runner-up (the best other set scored) and a sentence on why it won;
/// with how the set's intersection HLAs classify each skill's records.
pub(super) fn selected(ite: usize, sel: &Selection, scorer: &Scorer<'_>, given: &[CandId]) -> TraceEvent {
    let pool = scorer.pool();
    let chosen = scorer.top().iter().find(|e| e.set == sel.set);
    let runner = scorer.top().iter().find(|e| e.set != sel.set);
    let why = why(scorer.kind(), sel, chosen, runner, sel.set.len() == given.len());
    let runner_up = runner.map(|e| scored_set(e, pool, given));
    let set = invented_names(&sel.set, pool, given);
    TraceEvent::Selected {
        iteration: ite,
        set,
        score: finite(sel.score),
        runner_up,
        why,
        per_skill: confusion(scorer, &sel.set),
    }
}

fn accuracy(e: Option<&Evaluated>) -> String {
    match e.and_then(|e| e.right.map(|r| (r, e.records))) {
        Some((right, records)) => format!(" ({right} of {records} records right)"),
        None => String::new(),
    }
}

fn why(kind: ScoreKind, sel: &Selection, chosen: Option<&Evaluated>, runner: Option<&Evaluated>, root: bool) -> String {
    let what = if root { "the given predicates alone" } else { "this set" };
    let kind = kind_name(kind).replace('_', " ");
    match runner {
        None => format!("{what} was the only set scored ({kind} score {:.4}{})", sel.score, accuracy(chosen)),
        Some(r) => format!(
            "{what} had the lowest {kind} score of {} evaluations, {:.4}{}, against {:.4}{} for the runner-up \
             (lower is better; of equal scores the set found first is kept)",
            sel.evals,
            sel.score,
            accuracy(chosen),
            r.score,
            accuracy(Some(r))
        ),
    }
}

/// Per skill, how the intersection HLAs of `set` classify its records.
fn confusion(scorer: &Scorer<'_>, set: &[CandId]) -> Vec<Confusion> {
    let full = scorer.pool().closure(set);
    let mut abs = Abstracted::new(scorer.truths(), &full);
    let hlas = scorer.hlas(&mut abs);
    let mut per: BTreeMap<String, Confusion> = BTreeMap::new();
    for (r, ok) in classify_records(scorer.data(), &hlas, &mut abs) {
        let c = per
            .entry(r.skill.name.clone())
            .or_insert_with(|| Confusion { skill: r.skill.name.clone(), ..Default::default() });
        match (r.positive, ok) {
            (true, true) => c.true_positives += 1,
            (true, false) => c.false_negatives += 1,
            (false, true) => c.false_positives += 1,
            (false, false) => c.true_negatives += 1,
        }
    }
    per.into_values().collect()
}

/// One `hla` event per final HLA: its parameters, effects, and per precondition the failures
/// of its skill that the HLA without it would accept (at most `n` listed).
pub(super) fn hlas(
    ite: usize,
    pool: &Pool,
    data: &Dataset,
    abs: &mut Abstracted<'_>,
    hlas: &[LearnedHla],
    intersection: &[Intersected],
    n: usize,
) -> Vec<TraceEvent> {
    let (preds, types) = (pool.table(), pool.types());
    let text = |h: &LearnedHla, xs: &[LAtom]| xs.iter().map(|a| h.atom_text(a, preds, types)).collect::<Vec<_>>();
    (0..hlas.len())
        .map(|k| {
            let h = &hlas[k];
            let segments = intersection.get(k).map_or(0, |ix| ix.segments);
            let preconditions = (0..h.pre.len())
                .map(|i| {
                    let failures = ruled_out(data, abs, h, i);
                    Precondition {
                        atom: h.atom_text(&h.pre[i], preds, types),
                        positives: segments,
                        rules_out: failures.len(),
                        failures: failures.into_iter().take(n).collect(),
                    }
                })
                .collect();
            TraceEvent::Hla {
                iteration: ite,
                name: hla_name(hlas, k),
                skill: h.skill.clone(),
                skill_args: h.skill_args_text(types),
                parameters: h.params_text(types),
                preconditions,
                add: text(h, &h.add),
                delete: text(h, &h.del),
                segments,
            }
        })
        .collect()
}

/// The failures of `h`'s skill that `h` refuses but would accept without precondition `i`.
fn ruled_out(data: &Dataset, abs: &mut Abstracted<'_>, h: &LearnedHla, i: usize) -> Vec<FailureRef> {
    let mut without = h.clone();
    without.pre.remove(i);
    let mut out = Vec::new();
    for (k, f) in data.failures().enumerate().filter(|(_, f)| f.skill.name == h.skill) {
        let state = data.state(f.state);
        let atoms = abs.of(f.state);
        let holds = |a: &vispred_core::GroundAtom| atoms.binary_search(a).is_ok();
        let objects = |t: TypeId| -> Vec<ObjectId> { objects_of(state, t) };
        if without.applicable(&f.skill.args, &objects, &holds) && !h.applicable(&f.skill.args, &objects, &holds) {
            out.push(FailureRef { failure: k, state: f.state as usize, skill: f.skill.label(state) });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::select::{SelectConfig, select};
    use crate::testkit::{COLOUR, IS_OPEN, LOCKED, UNLOCKED, gate_records};
    use crate::trace::ScoredSet;

    /// The `selected` event names the set selection chose, the best other set scored as the
    /// runner-up (the same set with the distractor, as good but dearer), why it won, and how
    /// the chosen set's HLAs classify each skill's records.
    #[test]
    fn the_selected_event_names_the_set_the_runner_up_and_why() {
        let kit = gate_records();
        let cfg = SelectConfig::default();
        let mut scorer = Scorer::new(&kit.data, &kit.truths, &kit.pool, ScoreKind::Classification, cfg).keeping_top(2);
        let sel = select(&mut scorer, &[IS_OPEN], &[LOCKED, COLOUR, UNLOCKED]);
        let TraceEvent::Selected { iteration, set, score, runner_up, why, per_skill } =
            selected(4, &sel, &scorer, &[IS_OPEN])
        else {
            panic!("a selected event")
        };
        assert_eq!((iteration, set), (4, vec!["Locked".to_string(), "Unlocked".to_string()]));
        assert_eq!(score, Some(sel.score));
        let runner = scorer.top()[1].score;
        assert_eq!(
            runner_up,
            Some(ScoredSet {
                predicates: vec!["Locked".into(), "Colour".into(), "Unlocked".into()],
                score: Some(runner),
                right: Some(7),
                records: Some(7),
            })
        );
        assert_eq!(
            why,
            format!(
                "this set had the lowest classification score of 13 evaluations, {:.4} (7 of 7 records right), \
                 against {runner:.4} (7 of 7 records right) for the runner-up (lower is better; of equal scores \
                 the set found first is kept)",
                sel.score
            )
        );
        let confusion: Vec<(&str, [usize; 4])> = per_skill
            .iter()
            .map(|c| (c.skill.as_str(), [c.true_positives, c.false_negatives, c.false_positives, c.true_negatives]))
            .collect();
        assert_eq!(confusion, [("Open", [3, 0, 0, 2]), ("Unlock", [1, 0, 0, 1])]);
    }

    /// When only the given predicates were scored, there is no runner-up, and the sentence says so.
    #[test]
    fn a_lone_root_has_no_runner_up() {
        let kit = gate_records();
        let mut scorer =
            Scorer::new(&kit.data, &kit.truths, &kit.pool, ScoreKind::Classification, SelectConfig::default());
        let sel = select(&mut scorer, &[IS_OPEN], &[]);
        let TraceEvent::Selected { set, runner_up, why, .. } = selected(1, &sel, &scorer, &[IS_OPEN]) else {
            panic!("a selected event")
        };
        assert!(set.is_empty());
        assert_eq!(runner_up, None);
        assert_eq!(
            why,
            format!("the given predicates alone was the only set scored (classification score {:.4})", sel.score)
        );
    }

    /// Per precondition of an HLA, the failures of its skill it rules out: Open's
    /// `Unlocked(?g1)` rules out both failed Opens, Unlock's `Locked(?g1)` the failed Unlock.
    #[test]
    fn hla_events_name_the_failures_each_precondition_rules_out() {
        let kit = gate_records();
        let scorer = Scorer::new(&kit.data, &kit.truths, &kit.pool, ScoreKind::Classification, SelectConfig::default());
        let set = [IS_OPEN, LOCKED, UNLOCKED];
        let mut abs = Abstracted::new(&kit.truths, &set);
        let hl = scorer.hlas(&mut abs);
        let events = hlas(2, &kit.pool, &kit.data, &mut abs, &hl, &[], 1);
        // Per HLA, per precondition: the atom, the failures it rules out, those listed.
        type Evidence = (String, Vec<(String, usize, usize)>);
        let got: Vec<Evidence> = events
            .iter()
            .map(|e| match e {
                TraceEvent::Hla { name, preconditions, .. } => (
                    name.clone(),
                    preconditions.iter().map(|p| (p.atom.clone(), p.rules_out, p.failures.len())).collect(),
                ),
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!(
            got,
            [
                ("Open0".to_string(), vec![("Unlocked(?g1)".to_string(), 2, 1)]),
                ("Unlock0".to_string(), vec![("Locked(?g1)".to_string(), 1, 1)]),
            ]
        );
    }
}
