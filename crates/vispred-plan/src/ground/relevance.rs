//! Relevance of derived facts: a derived fact matters only if an action precondition, an effect
//! condition or the goal reads it, directly or through the axioms that derive the facts they
//! read (Fast Downward's `compute_necessary_axiom_literals`). Reachability alone keeps every
//! instance of an auxiliary predicate whose body can hold, which in ADL domains is most of
//! them: airport-adl's `(not (exists (?a1) ...))` preconditions ground to ~229,000 derived facts
//! of which the 4,254 actions read ~1%, and evaluating the rest in every state cost 97% of the
//! search time.

use crate::task::{CountSide, FactId, GroundTask};

/// Drop the derived facts nothing reads and the axioms that derive them, renumbering the kept
/// derived facts in their order. Basic facts keep their ids; the states a search visits, and
/// therefore every heuristic value, plan and expansion count, are unchanged.
pub(super) fn prune_irrelevant_derived(task: &mut GroundTask) {
    let n_basic = task.n_basic;
    let n_derived = task.n_derived();
    if n_derived == 0 {
        return;
    }
    let needed = needed_derived(task);
    if needed.iter().all(|&n| n) {
        return;
    }

    let mut new_id = vec![FactId::MAX; n_derived];
    let kept = needed.iter().enumerate().filter(|(_, n)| **n).map(|(i, _)| i);
    for (id, i) in (n_basic as FactId..).zip(kept) {
        new_id[i] = id;
    }
    let map = |f: &mut FactId| {
        if *f as usize >= n_basic {
            *f = new_id[*f as usize - n_basic];
            debug_assert_ne!(*f, FactId::MAX, "a read derived fact is needed");
        }
    };

    for act in &mut task.actions {
        act.pre_pos.iter_mut().chain(act.pre_neg.iter_mut()).for_each(map);
        for e in &mut act.effects {
            e.cond_pos.iter_mut().chain(e.cond_neg.iter_mut()).for_each(map);
        }
    }
    task.goal_pos.iter_mut().chain(task.goal_neg.iter_mut()).for_each(map);
    for stratum in &mut task.axiom_strata {
        stratum.retain(|r| needed[r.head as usize - n_basic]);
        for r in stratum.iter_mut() {
            map(&mut r.head);
            r.pos.iter_mut().chain(r.neg.iter_mut()).for_each(map);
            for c in &mut r.counts {
                for side in [&mut c.lhs, &mut c.rhs] {
                    if let CountSide::Facts(fs) = side {
                        fs.iter_mut().for_each(map);
                    }
                }
            }
        }
    }
    task.axiom_strata.retain(|s| !s.is_empty());

    let mut i = 0;
    task.facts.retain(|_| {
        let keep = i < n_basic || needed[i - n_basic];
        i += 1;
        keep
    });
    task.fact_of.retain(|_, f| (*f as usize) < n_basic || needed[*f as usize - n_basic]);
    task.fact_of.values_mut().for_each(map);
}

/// Which derived facts (by `f - n_basic`) are read, transitively through the axioms.
fn needed_derived(task: &GroundTask) -> Vec<bool> {
    let n_basic = task.n_basic;
    let n_derived = task.n_derived();
    // CSR of the rules by head, over all strata.
    let rules: Vec<_> = task.axiom_strata.iter().flatten().collect();
    let mut start = vec![0u32; n_derived + 1];
    for r in &rules {
        start[r.head as usize - n_basic + 1] += 1;
    }
    for i in 0..n_derived {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut by_head = vec![0u32; rules.len()];
    for (ri, r) in rules.iter().enumerate() {
        let k = &mut fill[r.head as usize - n_basic];
        by_head[*k as usize] = ri as u32;
        *k += 1;
    }

    let mut needed = vec![false; n_derived];
    let mut stack: Vec<FactId> = Vec::new();
    let mark = |f: FactId, needed: &mut Vec<bool>, stack: &mut Vec<FactId>| {
        if f as usize >= n_basic && !needed[f as usize - n_basic] {
            needed[f as usize - n_basic] = true;
            stack.push(f);
        }
    };
    for act in &task.actions {
        let conds = act.effects.iter().flat_map(|e| e.cond_pos.iter().chain(&e.cond_neg));
        for &f in act.pre_pos.iter().chain(&act.pre_neg).chain(conds) {
            mark(f, &mut needed, &mut stack);
        }
    }
    for &f in task.goal_pos.iter().chain(&task.goal_neg) {
        mark(f, &mut needed, &mut stack);
    }
    while let Some(f) = stack.pop() {
        let i = f as usize - n_basic;
        for &ri in &by_head[start[i] as usize..start[i + 1] as usize] {
            let r = rules[ri as usize];
            let counted = r.counts.iter().flat_map(|c| [&c.lhs, &c.rhs]).flat_map(|s| match s {
                CountSide::Facts(fs) => fs.as_slice(),
                CountSide::Int(_) => &[],
            });
            for &g in r.pos.iter().chain(&r.neg).chain(counted) {
                mark(g, &mut needed, &mut stack);
            }
        }
    }
    needed
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pddl::{parse_domain, parse_problem};

    const DOMAIN: &str = "(define (domain d) (:requirements :adl :derived-predicates)
      (:types obj)
      (:predicates (p ?x - obj) (q ?x - obj) (r ?x - obj) (unused ?x - obj) (done))
      (:derived (r ?x - obj) (and (p ?x) (not (q ?x))))
      (:derived (unused ?x - obj) (q ?x))
      (:action flip :parameters (?x - obj)
        :precondition (and (p ?x) (not (exists (?y - obj) (and (q ?y) (not (= ?y ?x))))))
        :effect (q ?x))
      (:action finish :parameters (?x - obj) :precondition (r ?x) :effect (done)))";
    const PROBLEM: &str = "(define (problem t) (:domain d) (:objects a b c - obj)
      (:init (p a) (p b) (p c)) (:goal (done)))";

    fn task() -> GroundTask {
        let domain = parse_domain(DOMAIN, "d").unwrap();
        let problem = parse_problem(PROBLEM, "t", &domain).unwrap();
        crate::ground(&domain, &problem).unwrap()
    }

    #[test]
    fn derived_facts_nothing_reads_are_dropped_with_their_axioms() {
        let t = task();
        let names: Vec<&str> = t.facts[t.n_basic..].iter().map(|f| f.name.as_str()).collect();
        // `r` is read by `finish`, the auxiliary of `flip`'s `not exists` by `flip`.
        assert_eq!(names.iter().filter(|n| n.starts_with("(r ")).count(), 3, "{names:?}");
        assert!(names.iter().any(|n| n.starts_with("(aux-")), "{names:?}");
        assert!(!names.iter().any(|n| n.starts_with("(unused")), "{names:?}");
        for rule in t.axiom_strata.iter().flatten() {
            assert!(!t.facts[rule.head as usize].name.starts_with("(unused"));
            for &f in rule.pos.iter().chain(&rule.neg) {
                assert!((f as usize) < t.n_facts());
            }
        }
        // Ids stay dense and the atom index agrees with them.
        for (id, f) in t.facts.iter().enumerate() {
            assert_eq!(t.fact(&f.atom), Some(id as FactId), "{}", f.name);
        }
    }
}
