//! Relevance to the goal, as Fast Downward's translator prunes (its "necessary" variables and
//! operators, and `compute_necessary_axiom_literals` for axioms). A fact matters if the goal
//! reads it, or a precondition or effect condition of an action that changes a fact that
//! matters, or the body of an axiom deriving one that matters. Actions that change no fact that
//! matters are dropped, effects on facts that do not matter too, and those facts leave every
//! state, so states that differ only in them are one state.
//!
//! Reachability alone keeps much more: airport-adl's `(not (exists (?a1) ...))` preconditions
//! ground to ~229,000 derived facts of which its 4,254 actions read ~1%, and evaluating the rest
//! cost 97% of the search time; in logistics98 the packages the goal does not mention are
//! moved by most of the actions.
//!
//! Any plan of the full task minus its dropped actions is a plan of the pruned one (those
//! actions change nothing a kept action or the goal reads), so costs and solvability are kept.

use crate::task::{CountSide, FactId, GroundRule, GroundTask};

/// No conditional effect: the action's unconditional adds and deletes.
const PLAIN: u32 = u32::MAX;

/// Drop what the goal does not depend on, renumbering the kept facts in their order (basic
/// facts first, then derived ones). With `actions` false, every action and basic fact is kept
/// and only derived facts that nothing reads go: the search is then exactly the one over the
/// full task (a model being learned wants that: exploration tries actions that change nothing
/// the model knows of).
pub(super) fn prune_irrelevant(task: &mut GroundTask, actions: bool) {
    let r = Relevance::compute(task, actions);
    let n_facts = task.n_facts();
    if r.fact.iter().all(|&f| f) && r.action.iter().all(|&a| a) && r.effect.iter().flatten().all(|&e| e) {
        return;
    }
    let n_basic = task.n_basic;
    let mut new_id = vec![FactId::MAX; n_facts];
    let kept = (0..n_facts).filter(|&f| r.fact[f]);
    for (id, f) in (0..).zip(kept) {
        new_id[f] = id;
    }
    let map = |f: &FactId| new_id[*f as usize];
    let map_all = |v: &mut Vec<FactId>| {
        v.retain(|&f| r.fact[f as usize]);
        v.iter_mut().for_each(|f| *f = map(f));
    };

    let mut a = 0;
    task.actions.retain(|_| {
        a += 1;
        r.action[a - 1]
    });
    let effect_kept: Vec<&Vec<bool>> = r.effect.iter().zip(&r.action).filter(|(_, k)| **k).map(|(e, _)| e).collect();
    for (act, kept) in task.actions.iter_mut().zip(effect_kept) {
        // Preconditions and the conditions of kept effects matter by construction.
        map_all(&mut act.pre_pos);
        map_all(&mut act.pre_neg);
        map_all(&mut act.add);
        map_all(&mut act.del);
        let mut e = 0;
        act.effects.retain(|_| {
            e += 1;
            kept[e - 1]
        });
        for eff in &mut act.effects {
            for v in [&mut eff.cond_pos, &mut eff.cond_neg, &mut eff.add, &mut eff.del] {
                map_all(v);
            }
        }
    }
    map_all(&mut task.goal_pos);
    map_all(&mut task.goal_neg);
    map_all(&mut task.init);
    for stratum in &mut task.axiom_strata {
        stratum.retain(|rule| r.fact[rule.head as usize]);
        for rule in stratum.iter_mut() {
            rule.head = map(&rule.head);
            map_all(&mut rule.pos);
            map_all(&mut rule.neg);
            for c in &mut rule.counts {
                for side in [&mut c.lhs, &mut c.rhs] {
                    if let CountSide::Facts(fs) = side {
                        map_all(fs);
                    }
                }
            }
        }
    }
    task.axiom_strata.retain(|s| !s.is_empty());

    let mut f = 0;
    task.facts.retain(|_| {
        f += 1;
        r.fact[f - 1]
    });
    task.n_basic = (0..n_basic).filter(|&f| r.fact[f]).count();
    task.fact_of.retain(|_, f| r.fact[*f as usize]);
    task.fact_of.values_mut().for_each(|f| *f = map(f));
}

struct Relevance {
    fact: Vec<bool>,
    action: Vec<bool>,
    /// Per action, per conditional effect.
    effect: Vec<Vec<bool>>,
}

impl Relevance {
    fn compute(task: &GroundTask, actions: bool) -> Self {
        let n_facts = task.n_facts();
        let n_basic = task.n_basic;
        let changers = Csr::new(
            n_basic,
            task.actions.iter().enumerate().flat_map(|(a, act)| {
                let plain = act.add.iter().chain(&act.del).map(move |&f| (f, (a as u32, PLAIN)));
                let conditional =
                    act.effects.iter().enumerate().flat_map(move |(e, eff)| {
                        eff.add.iter().chain(&eff.del).map(move |&f| (f, (a as u32, e as u32)))
                    });
                plain.chain(conditional)
            }),
        );
        let rules: Vec<&GroundRule> = task.axiom_strata.iter().flatten().collect();
        let derivers = Csr::new(n_facts, rules.iter().enumerate().map(|(ri, rule)| (rule.head, (ri as u32, PLAIN))));

        let mut r = Relevance {
            fact: vec![false; n_facts],
            action: vec![false; task.actions.len()],
            effect: task.actions.iter().map(|a| vec![false; a.effects.len()]).collect(),
        };
        let mut stack = Vec::new();
        let mark = |f: FactId, fact: &mut Vec<bool>, stack: &mut Vec<FactId>| {
            if !fact[f as usize] {
                fact[f as usize] = true;
                stack.push(f);
            }
        };
        for &f in task.goal_pos.iter().chain(&task.goal_neg) {
            mark(f, &mut r.fact, &mut stack);
        }
        if !actions {
            (0..n_basic as FactId).for_each(|f| mark(f, &mut r.fact, &mut stack));
            r.action.iter_mut().for_each(|a| *a = true);
            r.effect.iter_mut().flatten().for_each(|e| *e = true);
            for act in &task.actions {
                let conds = act.effects.iter().flat_map(|e| e.cond_pos.iter().chain(&e.cond_neg));
                for &g in act.pre_pos.iter().chain(&act.pre_neg).chain(conds) {
                    mark(g, &mut r.fact, &mut stack);
                }
            }
        }
        while let Some(f) = stack.pop() {
            if (f as usize) >= n_basic {
                for &(ri, _) in derivers.get(f) {
                    let rule = rules[ri as usize];
                    let counted = rule.counts.iter().flat_map(|c| [&c.lhs, &c.rhs]).flat_map(|s| match s {
                        CountSide::Facts(fs) => fs.as_slice(),
                        CountSide::Int(_) => &[],
                    });
                    for &g in rule.pos.iter().chain(&rule.neg).chain(counted) {
                        mark(g, &mut r.fact, &mut stack);
                    }
                }
                continue;
            }
            for &(a, e) in changers.get(f) {
                let act = &task.actions[a as usize];
                if !r.action[a as usize] {
                    r.action[a as usize] = true;
                    for &g in act.pre_pos.iter().chain(&act.pre_neg) {
                        mark(g, &mut r.fact, &mut stack);
                    }
                }
                if e != PLAIN && !r.effect[a as usize][e as usize] {
                    r.effect[a as usize][e as usize] = true;
                    let eff = &act.effects[e as usize];
                    for &g in eff.cond_pos.iter().chain(&eff.cond_neg) {
                        mark(g, &mut r.fact, &mut stack);
                    }
                }
            }
        }
        r
    }
}

/// Items grouped by a fact id (compressed rows).
struct Csr {
    start: Vec<u32>,
    items: Vec<(u32, u32)>,
}

impl Csr {
    fn new(n: usize, pairs: impl Iterator<Item = (FactId, (u32, u32))> + Clone) -> Self {
        let mut start = vec![0u32; n + 1];
        for (f, _) in pairs.clone() {
            start[f as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut items = vec![(0, 0); start[n] as usize];
        for (f, item) in pairs {
            items[fill[f as usize] as usize] = item;
            fill[f as usize] += 1;
        }
        Csr { start, items }
    }

    fn get(&self, f: FactId) -> &[(u32, u32)] {
        let f = f as usize;
        if f + 1 >= self.start.len() {
            return &[];
        }
        &self.items[self.start[f] as usize..self.start[f + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pddl::{parse_domain, parse_problem};

    const DOMAIN: &str = "(define (domain d) (:requirements :adl :derived-predicates)
      (:types obj)
      (:predicates (p ?x - obj) (q ?x - obj) (r ?x - obj) (unused ?x - obj) (done) (noise ?x - obj))
      (:derived (r ?x - obj) (and (p ?x) (not (q ?x))))
      (:derived (unused ?x - obj) (q ?x))
      (:action flip :parameters (?x - obj)
        :precondition (and (p ?x) (not (exists (?y - obj) (and (q ?y) (not (= ?y ?x))))))
        :effect (q ?x))
      (:action stir :parameters (?x - obj) :precondition (p ?x) :effect (noise ?x))
      (:action finish :parameters (?x - obj) :precondition (r ?x) :effect (done)))";
    const PROBLEM: &str = "(define (problem t) (:domain d) (:objects a b c - obj)
      (:init (p a) (p b) (p c)) (:goal (done)))";

    fn task() -> GroundTask {
        let domain = parse_domain(DOMAIN, "d").unwrap();
        let problem = parse_problem(PROBLEM, "t", &domain).unwrap();
        let config = crate::GroundConfig { goal_relevance: true, ..Default::default() };
        crate::ground_with(&domain, &problem, &config).unwrap()
    }

    #[test]
    fn what_the_goal_does_not_depend_on_is_dropped() {
        let t = task();
        let names: Vec<&str> = t.facts.iter().map(|f| f.name.as_str()).collect();
        // `r` is read by `finish`, so `q` by r's axiom, so `flip` (which adds q) matters, and
        // the auxiliary of its `not exists` with it.
        assert_eq!(names.iter().filter(|n| n.starts_with("(r ")).count(), 3, "{names:?}");
        assert_eq!(names.iter().filter(|n| n.starts_with("(q ")).count(), 3, "{names:?}");
        assert!(names.iter().any(|n| n.starts_with("(aux-")), "{names:?}");
        // Nothing reads `unused` or `noise`, so `stir` goes too.
        assert!(!names.iter().any(|n| n.starts_with("(unused") || n.starts_with("(noise")), "{names:?}");
        assert!(!t.actions.iter().any(|a| a.name.starts_with("(stir")));
        assert_eq!(t.actions.iter().filter(|a| a.name.starts_with("(flip")).count(), 3);
        // Ids stay dense, basic before derived, and the atom index agrees with them.
        assert!(t.facts[..t.n_basic].iter().all(|f| !f.name.starts_with("(r ") && !f.name.starts_with("(aux")));
        for (id, f) in t.facts.iter().enumerate() {
            assert_eq!(t.fact(&f.atom), Some(id as FactId), "{}", f.name);
        }
        for rule in t.axiom_strata.iter().flatten() {
            assert!(rule.pos.iter().chain(&rule.neg).all(|&f| (f as usize) < t.n_facts()));
        }
    }

    #[test]
    fn sorting_by_name_only_reorders_the_actions() {
        let domain = parse_domain(DOMAIN, "d").unwrap();
        // Objects declared against name order, so grounding order and name order differ.
        let problem = parse_problem(&PROBLEM.replace("a b c", "c a b"), "t", &domain).unwrap();
        let config = crate::GroundConfig { goal_relevance: true, ..Default::default() };
        let plain = crate::ground_with(&domain, &problem, &config).unwrap();
        let sorted =
            crate::ground_with(&domain, &problem, &crate::GroundConfig { sort_by_name: true, ..config }).unwrap();
        let names = |t: &GroundTask| t.actions.iter().map(|a| a.name.clone()).collect::<Vec<_>>();
        let mut expected = names(&plain);
        assert!(!expected.is_sorted(), "{expected:?}");
        expected.sort();
        assert_eq!(names(&sorted), expected);
        // The same actions, each with what it had.
        for a in &sorted.actions {
            assert_eq!(plain.actions.iter().find(|b| b.name == a.name), Some(a));
        }
        assert_eq!((&sorted.facts, &sorted.init), (&plain.facts, &plain.init));
    }
}
