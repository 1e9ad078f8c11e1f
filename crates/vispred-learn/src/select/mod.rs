//! Predicate selection (docs/design.md §5): greedy best-first search over predicate sets, from the given
//! predicates Ψ0 adding one candidate at a time, capped at a number of score evaluations.
//! Scores are minimised:
//! * classification: `−100·(right − support·k)/records + α·Σcost + w·|HLAs| + w_x·extra`,
//!   where `right` is how many records the set's HLAs (learned by cluster-and-intersect)
//!   classify right, `k` the invented predicates in the set (each must set `support` records
//!   right; off by default), `|HLAs|` their size and `extra` their parameters that are not
//!   skill arguments — the spec's `−acc + α·complexity` with terms for small data;
//! * expected nodes (Silver et al. 2023): how many search nodes the set's HLAs would need to
//!   find each demonstration's plan, with a large penalty when they would not find one.

mod expected;
mod scorer;

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::Duration;

use vispred_core::{FxHashSet, ObjectId, TypeId};
use vispred_plan::HeuristicKind;

use crate::candidate::CandId;
use crate::data::{Dataset, StateIx};
use crate::hla::LearnedHla;
use crate::operators::{Abstracted, Record, SegmentSource, accepts, objects_of, records};

pub use scorer::{Evaluated, Scorer};

/// Which score.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScoreKind {
    Classification,
    ExpectedNodes,
}

#[derive(Clone, Debug)]
pub struct SelectConfig {
    /// Most score evaluations (the reference's `grammar_search_gbfs_num_evals`).
    pub max_evals: usize,
    /// Score evaluations for improving the search's result by local moves afterwards
    /// (dropping a predicate, or swapping one for another); 0 turns it off.
    pub refine_evals: usize,
    /// Weight of the complexity cost (per unit of candidate cost).
    pub alpha: f64,
    /// Weight of the HLAs' size (parameters, preconditions and effects, summed over HLAs): predicates
    /// whose truth changes for objects a skill does not touch make HLAs large.
    pub hla_weight: f64,
    /// Classification: how many records each invented predicate in the set must set right to
    /// pay for itself (0 by default: measured on seeds 1–5, 1 record kept Coffee from
    /// learning that the jug must be turned, which one record shows).
    pub support: f64,
    /// Weight of each HLA parameter that is not a skill argument, on top of `hla_weight`:
    /// such a parameter is an object the HLA must find in the state, and a predicate that
    /// needs one to explain a record or two (a target "left of" the table) usually fits
    /// where the training tasks put things rather than what the skill needs.
    pub extra_param_weight: f64,
    /// Expected nodes: plans tried per demonstration and the planning timeout.
    pub max_plans: usize,
    pub plan_timeout: Duration,
    pub heuristic: HeuristicKind,
    /// The segments HLAs are learned from, in scoring and in the final step.
    pub segments: SegmentSource,
}

impl Default for SelectConfig {
    fn default() -> Self {
        SelectConfig {
            max_evals: 1000,
            refine_evals: 500,
            alpha: 1e-4,
            hla_weight: 0.05,
            support: 0.0,
            extra_param_weight: 1.0,
            max_plans: 8,
            plan_timeout: Duration::from_secs(1),
            heuristic: HeuristicKind::GoalCount,
            segments: SegmentSource::Transitions,
        }
    }
}

/// A set in the search queue, ordered by score then by when it was found.
struct Entry {
    score: f64,
    order: usize,
    set: Vec<CandId>,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        // Max-heap: the lowest score, then the earliest, comes out first.
        other.score.total_cmp(&self.score).then(other.order.cmp(&self.order))
    }
}

/// The outcome of a selection.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// The best set found (sorted; it starts from the root).
    pub set: Vec<CandId>,
    pub score: f64,
    pub evals: usize,
}

/// Greedy best-first search from `root` over `root` plus candidates of `pool_cands`.
pub fn select(scorer: &mut Scorer<'_>, root: &[CandId], pool_cands: &[CandId]) -> Selection {
    let mut root: Vec<CandId> = root.to_vec();
    root.sort_unstable();
    // Candidates in the order given (the proposer's ranking): when the budget ends a level
    // early, the most promising have been tried.
    let mut seen_cands: FxHashSet<CandId> = FxHashSet::default();
    let cands: Vec<CandId> =
        pool_cands.iter().copied().filter(|c| !root.contains(c) && seen_cands.insert(*c)).collect();
    let start = scorer.evals();
    let s0 = scorer.score(&root);
    let mut best = Selection { set: root.clone(), score: s0, evals: 0 };
    let mut seen: FxHashSet<Vec<CandId>> = FxHashSet::default();
    seen.insert(root.clone());
    let mut open = BinaryHeap::new();
    let mut order = 0;
    open.push(Entry { score: s0, order, set: root.clone() });
    'search: while let Some(Entry { set, score, .. }) = open.pop() {
        if tracing::enabled!(tracing::Level::TRACE) {
            let names: Vec<&str> =
                set.iter().filter(|c| !root.contains(c)).map(|&c| scorer.pool().get(c).name.as_str()).collect();
            tracing::trace!(score, set = ?names, "selection expands");
        }
        for &c in &cands {
            if set.binary_search(&c).is_ok() {
                continue;
            }
            let mut child = set.clone();
            child.insert(child.binary_search(&c).unwrap_err(), c);
            if !seen.insert(child.clone()) {
                continue;
            }
            if scorer.evals() - start >= scorer.config().max_evals {
                break 'search;
            }
            let s = scorer.score(&child);
            order += 1;
            if s < best.score {
                best = Selection { set: child.clone(), score: s, evals: 0 };
            }
            open.push(Entry { score: s, order, set: child });
        }
    }
    best = refine(scorer, best, &root, &cands);
    best.evals = scorer.evals() - start;
    best
}

/// First-improvement local search from `best`: drop a selected predicate, add one, or swap one
/// for an unselected candidate, whenever that lowers the score, until no move does or the budget is
/// spent. Greedy search adds predicates one at a time by immediate gain, so it can end with
/// a set whose members a cheaper set explains as well (a pixel-box test where a named visual
/// relation does the same); these moves find such sets.
fn refine(scorer: &mut Scorer<'_>, mut best: Selection, root: &[CandId], cands: &[CandId]) -> Selection {
    let budget = scorer.config().refine_evals;
    let start = scorer.evals();
    let mut tried: FxHashSet<Vec<CandId>> = FxHashSet::default();
    'improve: loop {
        let chosen: Vec<CandId> = best.set.iter().copied().filter(|c| !root.contains(c)).collect();
        let mut moves: Vec<Vec<CandId>> = Vec::new();
        for &x in &chosen {
            moves.push(best.set.iter().copied().filter(|&c| c != x).collect());
        }
        // Additions (the search may have stopped a level short), then swaps, by candidate
        // rank, so the budget goes to the most promising.
        for &y in cands {
            if best.set.binary_search(&y).is_err() {
                let mut m = best.set.clone();
                m.insert(m.binary_search(&y).unwrap_err(), y);
                moves.push(m);
            }
        }
        for &y in cands {
            if best.set.binary_search(&y).is_ok() {
                continue;
            }
            for &x in &chosen {
                let mut m: Vec<CandId> = best.set.iter().copied().filter(|&c| c != x).collect();
                m.insert(m.binary_search(&y).unwrap_err(), y);
                moves.push(m);
            }
        }
        for m in moves {
            if scorer.evals() - start >= budget {
                break 'improve;
            }
            if !tried.insert(m.clone()) {
                continue;
            }
            let s = scorer.score(&m);
            if s < best.score {
                best = Selection { set: m, score: s, evals: 0 };
                continue 'improve;
            }
        }
        break;
    }
    best
}

/// Per record, whether the HLAs accept it (for reports and proposal focus).
pub fn classify_records(data: &Dataset, hlas: &[LearnedHla], abs: &mut Abstracted<'_>) -> Vec<(Record, bool)> {
    let refs: Vec<&LearnedHla> = hlas.iter().collect();
    records(data)
        .into_iter()
        .map(|r| {
            let state = data.state(r.state);
            let ok = accepts(&refs, &r, state, abs.of(r.state));
            (r, ok)
        })
        .collect()
}

/// Objects of a state by type, for callers that enumerate groundings.
pub fn typed_objects(data: &Dataset, s: StateIx) -> impl Fn(TypeId) -> Vec<ObjectId> + '_ {
    move |t| objects_of(data.state(s), t)
}

#[cfg(test)]
mod tests;
