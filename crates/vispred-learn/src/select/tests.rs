//! Selection and its scores on the gate records of `testkit::gate_records` (7 records; see
//! there for what they are), where each number below can be worked out by hand.

use super::*;
use crate::testkit::{COLOUR, IS_OPEN, Kit, LOCKED, UNLOCKED, gate_records};

/// Scores without any complexity term: −100·right/records alone.
fn bare() -> SelectConfig {
    SelectConfig { alpha: 0.0, hla_weight: 0.0, extra_param_weight: 0.0, ..SelectConfig::default() }
}

fn scorer<'k>(kit: &'k Kit, kind: ScoreKind, cfg: SelectConfig) -> Scorer<'k> {
    Scorer::new(&kit.data, &kit.truths, &kit.pool, kind, cfg)
}

/// The size of a set's intersection HLAs (parameters, preconditions and effects).
fn hla_size(kit: &Kit, set: &[CandId]) -> usize {
    let s = scorer(kit, ScoreKind::Classification, bare());
    let hlas = s.hlas(&mut Abstracted::new(&kit.truths, set));
    hlas.iter().map(|h| h.params.len() + h.pre.len() + h.add.len() + h.del.len()).sum()
}

/// Ψ0 alone: Open without preconditions accepts its 2 failures, Unlock (which changes no
/// given atom) its 1: 4 of 7 right. `Unlocked` makes Open refuse its failures (6);
/// `Locked` makes Unlock refuse its failure, as the atom Unlock deletes (5); both, all 7.
/// `Colour` explains nothing: Open ran on gates of both colours, Unlock on a dark one.
#[test]
fn classification_counts_the_records_the_intersection_hlas_classify_right() {
    let kit = gate_records();
    assert_eq!((kit.data.num_transitions(), kit.data.num_failures()), (4, 3));
    let mut s = scorer(&kit, ScoreKind::Classification, bare());
    for (set, right) in [
        (vec![IS_OPEN], 4),
        (vec![IS_OPEN, LOCKED], 5),
        (vec![IS_OPEN, COLOUR], 4),
        (vec![IS_OPEN, UNLOCKED], 6),
        (vec![IS_OPEN, LOCKED, UNLOCKED], 7),
    ] {
        let mut abs = Abstracted::new(&kit.truths, &set);
        let hlas = s.hlas(&mut abs);
        assert_eq!(s.accuracy(&hlas, &mut abs), (right, 7), "{set:?}");
        let score = s.score(&set);
        assert!((score - -100.0 * right as f64 / 7.0).abs() < 1e-9, "{set:?}: {score}");
    }
    assert_eq!(s.evals(), 5);
}

/// The HLAs of Ψ0 ∪ {Locked, Unlocked}: Open needs the gate unlocked and opens it; Unlock
/// needs it locked and swaps the two.
#[test]
fn intersection_hlas_of_a_set_by_hand() {
    let kit = gate_records();
    let s = scorer(&kit, ScoreKind::Classification, bare());
    let hlas = s.hlas(&mut Abstracted::new(&kit.truths, &[IS_OPEN, LOCKED, UNLOCKED]));
    let text: Vec<String> = hlas.iter().map(|h| h.describe(kit.pool.table(), kit.pool.types())).collect();
    assert_eq!(
        text,
        [
            "Open(?r0, ?g1): pre [Unlocked(?g1)] add [IsOpen(?g1)] del []",
            "Unlock(?r0, ?g1): pre [Locked(?g1)] add [Unlocked(?g1)] del [Locked(?g1)]",
        ]
    );
}

/// The complexity terms, each alone: α per unit of candidate cost (arity + 1), the HLAs'
/// size, and `support` records owed per invented predicate (Ψ0 owes nothing).
#[test]
fn the_complexity_terms_are_alpha_cost_hla_size_and_support() {
    let kit = gate_records();
    let best = [IS_OPEN, LOCKED, UNLOCKED];
    let alpha = SelectConfig { alpha: 1.0, ..bare() };
    let mut s = scorer(&kit, ScoreKind::Classification, alpha);
    assert_eq!(s.complexity(&best), 6.0);
    assert!((s.score(&[IS_OPEN]) - (-400.0 / 7.0 + 2.0)).abs() < 1e-9);
    assert!((s.score(&best) - (-100.0 + 6.0)).abs() < 1e-9);
    // Open: 2 parameters, 1 precondition, 1 add; Unlock: 2, 1, 1 add and 1 delete.
    assert_eq!(hla_size(&kit, &[IS_OPEN]), 5);
    assert_eq!(hla_size(&kit, &best), 9);
    let size = SelectConfig { hla_weight: 1.0, ..bare() };
    let mut s = scorer(&kit, ScoreKind::Classification, size);
    assert!((s.score(&best) - (-100.0 + 9.0)).abs() < 1e-9);
    let support = SelectConfig { support: 1.0, ..bare() };
    let mut s = scorer(&kit, ScoreKind::Classification, support);
    assert!((s.score(&[IS_OPEN]) - -400.0 / 7.0).abs() < 1e-9, "Ψ0 owes nothing");
    assert!((s.score(&best) - -100.0 * 5.0 / 7.0).abs() < 1e-9, "two invented predicates owe two records");
}

/// With demonstrations the expected-nodes score plans them; without any it is the penalty
/// alone, and a set whose model cannot state the goal is infinitely bad.
#[test]
fn expected_nodes_without_demos_is_the_penalty_and_without_the_goal_infinite() {
    let mut kit = gate_records();
    let mut s = scorer(&kit, ScoreKind::ExpectedNodes, SelectConfig { alpha: 1.0, ..bare() });
    assert!(s.score(&[UNLOCKED]).is_infinite(), "IsOpen, the goal's predicate, is not in the set");
    let demos: usize = kit.data.tasks().iter().map(|t| t.demos.len()).sum();
    assert_eq!(demos, 3);
    drop(s);
    kit.data = kit.env.dataset();
    let mut s = scorer(&kit, ScoreKind::ExpectedNodes, SelectConfig { alpha: 1.0, ..bare() });
    assert_eq!(s.score(&[IS_OPEN, UNLOCKED]), 4.0, "no demos: α·cost alone");
}

/// Greedy best-first from Ψ0 scores all 8 subsets of the 3 candidates, then tries the 5
/// local moves around the best: dropping Locked or Unlocked, adding Colour, swapping
/// Colour for either. Nothing beats {Locked, Unlocked}, and the runner-up is that set with
/// Colour, which classifies as well but costs α·2 more.
#[test]
fn greedy_search_picks_the_set_that_classifies_every_record() {
    let kit = gate_records();
    let mut s = scorer(&kit, ScoreKind::Classification, SelectConfig::default()).keeping_top(3);
    let sel = select(&mut s, &[IS_OPEN], &[LOCKED, COLOUR, UNLOCKED]);
    assert_eq!(sel.set, [IS_OPEN, LOCKED, UNLOCKED]);
    assert_eq!(sel.evals, 13);
    let want = -100.0 + 1e-4 * 6.0 + 0.05 * 9.0;
    assert!((sel.score - want).abs() < 1e-9, "{}", sel.score);
    let top: Vec<(&[CandId], Option<usize>)> = s.top().iter().map(|e| (&e.set[..], e.right)).collect();
    assert_eq!(
        top,
        [
            (&[IS_OPEN, LOCKED, UNLOCKED][..], Some(7)),
            (&[IS_OPEN, LOCKED, COLOUR, UNLOCKED][..], Some(7)),
            (&[IS_OPEN, UNLOCKED][..], Some(6)),
        ]
    );
    assert!((s.top()[1].score - (want + 1e-4 * 2.0)).abs() < 1e-9);
}

/// A search cut short by its budget has tried the candidates in the order given; the local
/// moves afterwards finish the job.
#[test]
fn a_search_cut_short_tries_candidates_in_order_and_refinement_finishes_it() {
    let kit = gate_records();
    let cut = SelectConfig { max_evals: 2, refine_evals: 0, ..SelectConfig::default() };
    let mut s = scorer(&kit, ScoreKind::Classification, cut.clone());
    let sel = select(&mut s, &[IS_OPEN], &[LOCKED, COLOUR, UNLOCKED]);
    assert_eq!((sel.set.as_slice(), sel.evals), (&[IS_OPEN, LOCKED][..], 2), "Ψ0, then Ψ0 + Locked");
    let mut s = scorer(&kit, ScoreKind::Classification, SelectConfig { max_evals: 1, ..cut.clone() });
    assert_eq!(select(&mut s, &[IS_OPEN], &[LOCKED]).set, [IS_OPEN], "only the root was scored");
    let refined = SelectConfig { refine_evals: 500, ..cut };
    let mut s = scorer(&kit, ScoreKind::Classification, refined);
    let sel = select(&mut s, &[IS_OPEN], &[LOCKED, COLOUR, UNLOCKED]);
    assert_eq!(sel.set, [IS_OPEN, LOCKED, UNLOCKED], "adding Unlocked is a local move");
}

/// Per record, whether the HLAs accept it: Ψ0's HLAs accept every record.
#[test]
fn classify_records_marks_what_the_hlas_accept() {
    let kit = gate_records();
    let s = scorer(&kit, ScoreKind::Classification, bare());
    let set = [IS_OPEN, UNLOCKED];
    let mut abs = Abstracted::new(&kit.truths, &set);
    let hlas = s.hlas(&mut abs);
    let got: Vec<(String, bool, bool)> = classify_records(&kit.data, &hlas, &mut abs)
        .into_iter()
        .map(|(r, ok)| (r.skill.name.clone(), r.positive, ok))
        .collect();
    let want = |name: &str, positive, ok| (name.to_string(), positive, ok);
    // Positives first (transitions by state), then failures; Unlock's failure is accepted.
    let mut sorted = got.clone();
    sorted.sort();
    assert_eq!(
        sorted,
        [
            want("Open", false, false),
            want("Open", false, false),
            want("Open", true, true),
            want("Open", true, true),
            want("Open", true, true),
            want("Unlock", false, true),
            want("Unlock", true, true),
        ]
    );
    assert!(got[..4].iter().all(|r| r.1) && got[4..].iter().all(|r| !r.1), "{got:?}");
}
