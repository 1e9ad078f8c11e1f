//! The optimistic precondition learner (docs/design.md §6.3, paper App. B.2). Starting from a cluster's
//! intersection preconditions, search over subsets (removing one atom at a time) for the set
//! that minimises `J = −accuracy + α·|pre|`: positives are the cluster's own segments, which
//! must stay applicable; negatives are the failures of its skill and the segments of the other
//! clusters of the same skill, which must stay inapplicable under every grounding consistent
//! with the skill's objects (no object repeated).
//!
//! Each datum is reduced once to bit masks over the intersection's atoms (which of them hold
//! under each grounding), so a candidate set is scored with a few bit operations per datum.

use std::collections::BinaryHeap;

use vispred_core::{FxHashSet, GroundAtom, ObjectId, TypeId};

use super::{LAtom, LearnedHla};

/// A datum the HLA must not accept: atoms (sorted) and the skill's objects.
pub struct Negative<'a> {
    pub atoms: &'a [GroundAtom],
    pub skill_args: &'a [ObjectId],
    /// The objects of the state, by type.
    pub objects_of: &'a dyn Fn(TypeId) -> Vec<ObjectId>,
}

/// How to search subsets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PreSearch {
    /// Greedy best-first, returning the best set seen (capped at `max_expansions`).
    Gbfs { max_expansions: usize },
    /// Enforced hill climbing: from the current set, look up to `depth` removals ahead
    /// (breadth first) for a strictly better set, move there, repeat.
    HillClimbing { depth: usize },
}

impl Default for PreSearch {
    fn default() -> Self {
        PreSearch::Gbfs { max_expansions: 1000 }
    }
}

/// Most groundings of one negative looked at (a negative with more counts only through them).
const MAX_GROUNDINGS: usize = 4096;

/// Most preconditions one search handles; atoms past it are kept as they are.
const MAX_ATOMS: usize = 128;

type Mask = u128;

/// The learned preconditions: a subset of `hla.pre`. `positives` are the member bindings'
/// initial atoms (sorted) with their bindings.
pub fn learn_preconditions(
    hla: &LearnedHla,
    positives: &[(&[GroundAtom], &[ObjectId])],
    negatives: &[Negative<'_>],
    alpha: f64,
    search: PreSearch,
) -> Vec<LAtom> {
    learn_preconditions_keeping(hla, positives, negatives, alpha, search, &|_| false)
}

/// [`learn_preconditions`], never dropping an atom `keep` says to keep.
pub fn learn_preconditions_keeping(
    hla: &LearnedHla,
    positives: &[(&[GroundAtom], &[ObjectId])],
    negatives: &[Negative<'_>],
    alpha: f64,
    search: PreSearch,
    keep: &dyn Fn(&LAtom) -> bool,
) -> Vec<LAtom> {
    let n = hla.pre.len().min(MAX_ATOMS);
    let atoms = &hla.pre[..n];
    let removable: Mask = atoms.iter().enumerate().filter(|(_, a)| !keep(a)).fold(0, |m, (i, _)| m | (1 << i));
    let full: Mask = if n == 128 { Mask::MAX } else { (1 << n) - 1 };
    let sat = |state: &[GroundAtom], binding: &[ObjectId]| -> Mask {
        atoms
            .iter()
            .enumerate()
            .filter(|(_, a)| state.binary_search(&a.ground(binding)).is_ok())
            .fold(0, |m, (i, _)| m | (1 << i))
    };
    let pos: Vec<Mask> = positives.iter().map(|(s, b)| sat(s, b)).collect();
    // Per negative, the maximal masks of its groundings (a subset is satisfied in some
    // grounding exactly when it is inside one of them).
    let neg: Vec<Vec<Mask>> = negatives
        .iter()
        .map(|d| {
            let mut masks: Vec<Mask> =
                hla.groundings(d.skill_args, d.objects_of, MAX_GROUNDINGS).iter().map(|g| sat(d.atoms, g)).collect();
            masks.sort_unstable_by(|a, b| b.count_ones().cmp(&a.count_ones()).then(b.cmp(a)));
            masks.dedup();
            let mut maximal: Vec<Mask> = Vec::new();
            for m in masks {
                if !maximal.iter().any(|&x| m & !x == 0) {
                    maximal.push(m);
                }
            }
            maximal
        })
        .collect();
    let total = (pos.len() + neg.len()).max(1) as f64;
    let cost = |pre: Mask| -> f64 {
        let tp = pos.iter().filter(|&&m| pre & !m == 0).count();
        let tn = neg.iter().filter(|ms| ms.iter().all(|&m| pre & !m != 0)).count();
        -((tp + tn) as f64 / total) + alpha * pre.count_ones() as f64
    };
    let best = match search {
        PreSearch::Gbfs { max_expansions } => gbfs(full, removable, n, &cost, max_expansions),
        PreSearch::HillClimbing { depth } => hill_climb(full, removable, n, &cost, depth),
    };
    let mut out: Vec<LAtom> =
        atoms.iter().enumerate().filter(|(i, _)| best & (1 << i) != 0).map(|(_, a)| a.clone()).collect();
    out.extend_from_slice(&hla.pre[n..]);
    out
}

/// A cost with a total order for the heap (lower is better), ties to the larger set.
#[derive(PartialEq)]
struct Node(f64, Mask);

impl Eq for Node {}

impl PartialOrd for Node {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Node {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        // BinaryHeap is a max-heap: the lowest cost must compare greatest.
        other
            .0
            .total_cmp(&self.0)
            .then_with(|| self.1.count_ones().cmp(&other.1.count_ones()))
            .then(self.1.cmp(&other.1))
    }
}

fn gbfs(start: Mask, removable: Mask, n: usize, cost: &dyn Fn(Mask) -> f64, max_expansions: usize) -> Mask {
    let mut seen: FxHashSet<Mask> = FxHashSet::default();
    let mut open = BinaryHeap::new();
    let c0 = cost(start);
    let mut best = (c0, start);
    open.push(Node(c0, start));
    seen.insert(start);
    let mut expansions = 0;
    while let Some(Node(_, m)) = open.pop() {
        if expansions >= max_expansions {
            break;
        }
        expansions += 1;
        for i in 0..n {
            if m & removable & (1 << i) == 0 {
                continue;
            }
            let child = m & !(1 << i);
            if !seen.insert(child) {
                continue;
            }
            let c = cost(child);
            if c < best.0 || (c == best.0 && child.count_ones() > best.1.count_ones()) {
                best = (c, child);
            }
            open.push(Node(c, child));
        }
    }
    best.1
}

fn hill_climb(start: Mask, removable: Mask, n: usize, cost: &dyn Fn(Mask) -> f64, depth: usize) -> Mask {
    let mut cur = (cost(start), start);
    let mut seen: FxHashSet<Mask> = FxHashSet::default();
    seen.insert(start);
    'climb: loop {
        let mut layer = vec![cur.1];
        for _ in 0..=depth {
            let mut next = Vec::new();
            let mut found: Option<(f64, Mask)> = None;
            for &m in &layer {
                for i in 0..n {
                    if m & removable & (1 << i) == 0 {
                        continue;
                    }
                    let child = m & !(1 << i);
                    if !seen.insert(child) {
                        continue;
                    }
                    let c = cost(child);
                    if c < cur.0 && found.is_none_or(|f| c < f.0) {
                        found = Some((c, child));
                    }
                    next.push(child);
                }
            }
            if let Some(f) = found {
                cur = f;
                continue 'climb;
            }
            if next.is_empty() {
                break;
            }
            layer = next;
        }
        return cur.1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vispred_core::PredicateId;

    /// Paper App. B.2's Pour example: Pour(?robot, ?kettle, ?cup) succeeds when the kettle has
    /// coffee; every success also happened to have the cup on the table. Failures had the cup
    /// on the table but no coffee. Intersection keeps both; the optimistic learner only
    /// KettleHasCoffee.
    #[test]
    fn pour_keeps_only_what_the_negatives_need() {
        let (has_coffee, cup_on_table) = (PredicateId(0), PredicateId(1));
        let (robot, kettle, cup) = (ObjectId(0), ObjectId(1), ObjectId(2));
        let hla = LearnedHla {
            skill: "Pour".into(),
            params: vec![TypeId(1), TypeId(2), TypeId(3)],
            skill_args: vec![0, 1, 2],
            pre: vec![
                LAtom { pred: has_coffee, args: vec![1].into() },
                LAtom { pred: cup_on_table, args: vec![2].into() },
            ],
            add: vec![],
            del: vec![],
        };
        let mut good = [GroundAtom::new(has_coffee, &[kettle]), GroundAtom::new(cup_on_table, &[cup])];
        good.sort();
        let bad = vec![GroundAtom::new(cup_on_table, &[cup])];
        let binding = [robot, kettle, cup];
        let objects = |_t: TypeId| vec![];
        let positives = vec![(&good[..], &binding[..]); 3];
        let negatives: Vec<Negative> =
            (0..2).map(|_| Negative { atoms: &bad, skill_args: &binding, objects_of: &objects }).collect();
        for search in [PreSearch::default(), PreSearch::HillClimbing { depth: 5 }] {
            let pre = learn_preconditions(&hla, &positives, &negatives, 1e-4, search);
            assert_eq!(pre, vec![LAtom { pred: has_coffee, args: vec![1].into() }], "{search:?}");
        }
        // Without negatives nothing is needed: the learner drops everything.
        let pre = learn_preconditions(&hla, &positives, &[], 1e-4, PreSearch::default());
        assert!(pre.is_empty());
    }

    /// A free variable: the HLA must be inapplicable under every grounding of it.
    #[test]
    fn negatives_are_rejected_under_every_grounding() {
        let p = PredicateId(0);
        let q = PredicateId(1);
        // Vars: 0 skill arg, 1 free. Pre: P(?0, ?1), Q(?1).
        let hla = LearnedHla {
            skill: "S".into(),
            params: vec![TypeId(1), TypeId(1)],
            skill_args: vec![0],
            pre: vec![LAtom { pred: p, args: vec![0, 1].into() }, LAtom { pred: q, args: vec![1].into() }],
            add: vec![],
            del: vec![],
        };
        let (a, b, c) = (ObjectId(0), ObjectId(1), ObjectId(2));
        let mut pos_atoms = [GroundAtom::new(p, &[a, b]), GroundAtom::new(q, &[b])];
        pos_atoms.sort();
        // The negative has P(a, b) and Q(c): no single grounding satisfies both.
        let mut neg_atoms = vec![GroundAtom::new(p, &[a, b]), GroundAtom::new(q, &[c])];
        neg_atoms.sort();
        let objects = |_t: TypeId| vec![a, b, c];
        let binding = [a, b];
        let positives = vec![(&pos_atoms[..], &binding[..])];
        let args = [a];
        let negatives = vec![Negative { atoms: &neg_atoms, skill_args: &args, objects_of: &objects }];
        let pre = learn_preconditions(&hla, &positives, &negatives, 1e-4, PreSearch::default());
        assert_eq!(pre.len(), 2, "both atoms are needed together: {pre:?}");
    }

    /// Pre: P(?1), Q(?1). Four positives have both; one negative lacks P, another lacks Q.
    fn two_needed() -> (LearnedHla, Vec<GroundAtom>, Vec<GroundAtom>, Vec<GroundAtom>) {
        let (p, q) = (PredicateId(0), PredicateId(1));
        let hla = LearnedHla {
            skill: "S".into(),
            params: vec![TypeId(1), TypeId(2)],
            skill_args: vec![0, 1],
            pre: vec![LAtom { pred: p, args: vec![1].into() }, LAtom { pred: q, args: vec![1].into() }],
            add: vec![],
            del: vec![],
        };
        let o = ObjectId(1);
        (
            hla,
            vec![GroundAtom::new(p, &[o]), GroundAtom::new(q, &[o])],
            vec![GroundAtom::new(q, &[o])],
            vec![GroundAtom::new(p, &[o])],
        )
    }

    /// J trades accuracy for size: a precondition that rules out one datum in six is worth
    /// 1/6 of accuracy, kept at α = 0.1 and dropped at α = 0.2 (both searches agree).
    #[test]
    fn alpha_decides_whether_a_precondition_pays_for_itself() {
        let (hla, good, no_p, no_q) = two_needed();
        let binding = [ObjectId(0), ObjectId(1)];
        let objects = |_t: TypeId| vec![];
        let positives = vec![(&good[..], &binding[..]); 4];
        let negatives = vec![
            Negative { atoms: &no_p, skill_args: &binding, objects_of: &objects },
            Negative { atoms: &no_q, skill_args: &binding, objects_of: &objects },
        ];
        for search in [PreSearch::default(), PreSearch::HillClimbing { depth: 2 }] {
            assert_eq!(learn_preconditions(&hla, &positives, &negatives, 0.1, search), hla.pre, "{search:?}");
            assert_eq!(learn_preconditions(&hla, &positives, &negatives, 0.2, search), [], "{search:?}");
        }
        // Only the first negative: Q is not needed, P is.
        let pre = learn_preconditions(&hla, &positives, &negatives[..1], 1e-4, PreSearch::default());
        assert_eq!(pre, hla.pre[..1]);
    }

    /// An atom `keep` names stays even when no datum needs it.
    #[test]
    fn kept_atoms_are_never_dropped() {
        let (hla, good, _, _) = two_needed();
        let binding = [ObjectId(0), ObjectId(1)];
        let positives = vec![(&good[..], &binding[..])];
        let keep_q = |a: &LAtom| a.pred == PredicateId(1);
        let pre = learn_preconditions_keeping(&hla, &positives, &[], 1e-4, PreSearch::default(), &keep_q);
        assert_eq!(pre, hla.pre[1..]);
    }
}
