//! Search tests: plan streams against brute-force enumeration, random tasks whose plans must
//! validate and whose optimal costs must agree, and ground axioms against the core evaluator.

use proptest::prelude::*;

use super::*;
use crate::axioms::AxiomScratch;
use crate::heuristic::{self, HeuristicKind};
use crate::plan::PlanStep;
use crate::testutil::{BLOCKS, BLOCKS_DERIVED, BLOCKS3, BLOCKS3_DERIVED, space};
use crate::{ground, pddl, validate};

const SMALL: &str = r#"
(define (problem two) (:domain blocks)
  (:objects a b c)
  (:init (clear a) (clear b) (clear c) (ontable a) (ontable b) (ontable c) (handempty))
  (:goal (on a b)))
"#;

/// Every walk from the initial state that ends at its first goal state, up to `max_len`.
fn all_walks(space: &Space, max_len: usize) -> Vec<Vec<u32>> {
    let mut scratch = AxiomScratch::default();
    let mut out = Vec::new();
    let mut stack = vec![(space.initial_state(&mut scratch), Vec::new())];
    let mut applicable = Vec::new();
    while let Some((bits, path)) = stack.pop() {
        if space.is_goal(&bits) {
            out.push(path);
            continue;
        }
        if path.len() == max_len {
            continue;
        }
        space.applicable(&bits, &mut applicable);
        for &a in &applicable.clone() {
            let mut succ = Vec::new();
            space.apply(&bits, a, &mut succ, &mut scratch);
            let mut p = path.clone();
            p.push(a);
            stack.push((succ, p));
        }
    }
    out
}

fn is_plan(space: &Space, actions: &[u32]) -> bool {
    let mut scratch = AxiomScratch::default();
    let mut bits = space.initial_state(&mut scratch);
    for &a in actions {
        if !space.is_applicable(&bits, a) {
            return false;
        }
        let mut next = Vec::new();
        space.apply(&bits, a, &mut next, &mut scratch);
        bits = next;
    }
    space.is_goal(&bits)
}

#[test]
fn the_plan_stream_yields_the_k_cheapest_distinct_plans_in_order() {
    let s = space(BLOCKS, SMALL);
    for kind in [HeuristicKind::Blind, HeuristicKind::Max] {
        let k = 40;
        let mut stream = PlanStream::new(&s, heuristic::make(kind, &s).unwrap(), k, Limits::default());
        let mut plans = Vec::new();
        while let StreamItem::Plan(p) = stream.next_plan() {
            plans.push(p);
        }
        assert_eq!(plans.len(), k);
        assert!(plans.windows(2).all(|w| w[0].cost <= w[1].cost), "costs must not decrease");
        let mut distinct = plans.iter().map(|p| p.actions.clone()).collect::<Vec<_>>();
        distinct.sort();
        distinct.dedup();
        assert_eq!(distinct.len(), k, "plans must be distinct");
        assert!(plans.iter().all(|p| is_plan(&s, &p.actions)));
        // Against brute force: the k cheapest walks have exactly these costs, and every walk
        // cheaper than the last cost yielded is among the plans.
        let max_cost = plans.last().unwrap().cost;
        let mut walks = all_walks(&s, max_cost as usize);
        walks.sort_by_key(|w| w.len());
        let brute: Vec<u32> = walks.iter().take(k).map(|w| w.len() as u32).collect();
        let got: Vec<u32> = plans.iter().map(|p| p.cost).collect();
        assert_eq!(got, brute, "{kind}");
        for w in walks.iter().filter(|w| (w.len() as u32) < max_cost) {
            assert!(distinct.contains(w), "{kind}: missing a cheaper walk");
        }
    }
}

#[test]
fn the_plan_stream_includes_plans_with_effect_free_steps() {
    // `look` changes nothing in the model, yet a plan that looks first is a different plan:
    // exploration must be able to try it (the paper's initial HLAs are like this).
    let d = "(define (domain e) (:predicates (p)) (:action look :parameters () :precondition () :effect ())
             (:action make :parameters () :precondition () :effect (p)))";
    let p = "(define (problem e) (:domain e) (:init) (:goal (p)))";
    let s = space(d, p);
    let mut stream = PlanStream::new(&s, heuristic::make(HeuristicKind::Blind, &s).unwrap(), 3, Limits::default());
    let names = |p: &Plan| p.actions.iter().map(|&a| s.task.actions[a as usize].name.clone()).collect::<Vec<_>>();
    let StreamItem::Plan(p1) = stream.next_plan() else { panic!() };
    let StreamItem::Plan(p2) = stream.next_plan() else { panic!() };
    let StreamItem::Plan(p3) = stream.next_plan() else { panic!() };
    assert_eq!(names(&p1), ["(make)"]);
    assert_eq!(names(&p2), ["(look)", "(make)"]);
    assert_eq!(names(&p3), ["(look)", "(look)", "(make)"]);
    assert_eq!(stream.next_plan(), StreamItem::Exhausted);
}

#[test]
fn searches_find_valid_plans_and_a_star_is_optimal() {
    for (d, p) in [(BLOCKS, BLOCKS3), (BLOCKS_DERIVED, BLOCKS3_DERIVED)] {
        let s = space(d, p);
        let mut optimal = None;
        for kind in [SearchKind::LazyGbfs, SearchKind::Gbfs, SearchKind::Astar] {
            for h in [
                HeuristicKind::Ff,
                HeuristicKind::Add,
                HeuristicKind::Max,
                HeuristicKind::GoalCount,
                HeuristicKind::Blind,
            ] {
                let mut heur = heuristic::make(h, &s).unwrap();
                let (outcome, stats) = search(&s, kind, heur.as_mut(), &Limits::default());
                let Outcome::Solved(plan) = outcome else { panic!("{kind} {h}: {outcome:?}") };
                assert!(is_plan(&s, &plan.actions), "{kind} {h}");
                assert!(stats.expanded > 0 && stats.evaluated > 0);
                if kind == SearchKind::Astar && h.is_admissible() {
                    assert_eq!(*optimal.get_or_insert(plan.cost), plan.cost, "{h}");
                }
            }
        }
        assert_eq!(optimal, Some(6), "c off a, a onto b needs b onto c first: 6 steps");
    }
}

#[test]
fn proven_unsolvable_and_limits() {
    let d = "(define (domain u) (:requirements :negative-preconditions) (:predicates (p) (q))
             (:action a :parameters () :precondition (not (p)) :effect (p))
             (:action b :parameters () :precondition (and (p) (not (q))) :effect (not (p))))";
    // q is unreachable: every search exhausts the (finite) space.
    let p = "(define (problem u) (:domain u) (:init) (:goal (and (p) (q))))";
    let s = space(d, p);
    assert!(s.task.goal_unreachable);
    for kind in [SearchKind::LazyGbfs, SearchKind::Gbfs, SearchKind::Astar] {
        let mut h = heuristic::make(HeuristicKind::Blind, &s).unwrap();
        assert_eq!(search(&s, kind, h.as_mut(), &Limits::default()).0, Outcome::Unsolvable);
    }
    // Reachable in the relaxation, but not really: (p) and (not p) at once.
    let p2 = "(define (problem u) (:domain u) (:init) (:goal (and (p) (not (p)))))";
    let s2 = space(d, p2);
    for kind in [SearchKind::LazyGbfs, SearchKind::Gbfs, SearchKind::Astar] {
        let mut h = heuristic::make(HeuristicKind::Blind, &s2).unwrap();
        assert_eq!(search(&s2, kind, h.as_mut(), &Limits::default()).0, Outcome::Unsolvable);
    }
    let s3 = space(BLOCKS, BLOCKS3);
    let mut h = heuristic::make(HeuristicKind::Blind, &s3).unwrap();
    let limits = Limits { deadline: None, max_expansions: Some(2) };
    assert_eq!(search(&s3, SearchKind::Astar, h.as_mut(), &limits).0, Outcome::LimitReached);
}

#[test]
fn ground_axioms_agree_with_the_core_evaluator_on_reachable_states() {
    let dtext = include_str!("../../../../examples/balance/domain.pddl");
    let ptext = include_str!("../../../../examples/balance/problem.pddl");
    let d = pddl::parse_domain(dtext, "d").unwrap();
    let p = pddl::parse_problem(ptext, "p", &d).unwrap();
    let s = Space::new(ground(&d, &p).unwrap());
    let n_preds = d.predicates.len();
    let mut scratch = AxiomScratch::default();
    let mut bits = s.initial_state(&mut scratch);
    let mut applicable = Vec::new();
    let mut rng = 12345u64;
    for _ in 0..300 {
        // Planner view: true derived facts over the domain's own predicates.
        let mut planner: Vec<vispred_core::GroundAtom> = (s.task.n_basic..s.task.n_facts())
            .filter(|&f| crate::state::Layout::get(&bits, f as u32))
            .filter_map(|f| crate::ground::domain_atom(&s.task, f as u32, n_preds))
            .collect();
        planner.sort();
        // Core view, from the same basic facts.
        let basic: Vec<_> = (0..s.task.n_basic)
            .filter(|&f| crate::state::Layout::get(&bits, f as u32))
            .map(|f| s.task.facts[f].atom)
            .collect();
        let init = vispred_core::AbstractState::from_atoms(basic);
        let full = d.derived.evaluate(&init, &p.objects, &d.types, &d.predicates);
        let core: Vec<_> = full
            .iter()
            .filter(|a| d.predicates.pred(a.pred).kind == vispred_core::PredicateKind::Derived)
            .copied()
            .collect();
        assert_eq!(planner, core);
        s.applicable(&bits, &mut applicable);
        if applicable.is_empty() {
            break;
        }
        rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let a = applicable[(rng >> 33) as usize % applicable.len()];
        let mut next = Vec::new();
        s.apply(&bits, a, &mut next, &mut scratch);
        bits = next;
    }
}

/// A random propositional task as PDDL, optionally with derived predicates and with action
/// costs (0 to 4, under a `total-cost` metric).
/// A meter that never stops grounding.
fn unlimited() -> crate::limits::Meter {
    crate::limits::Meter::new(&crate::Budget::unlimited(), crate::Phase::Grounding)
}

fn random_task(seed: u64, derived: bool, costs: bool) -> (String, String) {
    let mut r = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
    let mut next = move |n: u64| {
        r ^= r << 13;
        r ^= r >> 7;
        r ^= r << 17;
        r % n
    };
    let n = 6;
    let lit = |i: u64, pos: bool| if pos { format!("(p{i})") } else { format!("(not (p{i}))") };
    let mut dom = format!(
        "(define (domain r) (:requirements :strips :negative-preconditions :derived-predicates{})\n (:predicates",
        if costs { " :action-costs" } else { "" }
    );
    for i in 0..n {
        dom.push_str(&format!(" (p{i})"));
    }
    dom.push_str(" (d0) (d1))\n");
    if costs {
        dom.push_str(" (:functions (total-cost) - number)\n");
    }
    if derived {
        dom.push_str(&format!(" (:derived (d0) (or (p{}) (and (p{}) (not (p{})))))\n", next(n), next(n), next(n)));
        dom.push_str(&format!(" (:derived (d1) (and (not (d0)) (p{})))\n", next(n)));
    }
    for a in 0..7 {
        let mut pre: Vec<String> = (0..next(3)).map(|_| lit(next(n), next(3) > 0)).collect();
        if derived && next(4) == 0 {
            pre.push(if next(2) == 0 { "(d0)".into() } else { "(not (d1))".into() });
        }
        let add: Vec<String> = (0..1 + next(2)).map(|_| lit(next(n), true)).collect();
        let del: Vec<String> = (0..next(3)).map(|_| lit(next(n), false)).collect();
        let cost = if costs { format!(" (increase (total-cost) {})", next(5)) } else { String::new() };
        dom.push_str(&format!(
            " (:action a{a} :parameters () :precondition (and {}) :effect (and {} {}{cost}))\n",
            pre.join(" "),
            add.join(" "),
            del.join(" ")
        ));
    }
    dom.push(')');
    let init: Vec<String> = (0..n).filter(|_| next(2) == 0).map(|i| format!("(p{i})")).collect();
    let mut goal: Vec<String> = (0..1 + next(3)).map(|_| lit(next(n), next(4) > 0)).collect();
    if derived && next(3) == 0 {
        goal.push("(d1)".into());
    }
    let metric = if costs { " (:metric minimize (total-cost))" } else { "" };
    let prob =
        format!("(define (problem r) (:domain r) (:init {}) (:goal (and {})){metric})", init.join(" "), goal.join(" "));
    (dom, prob)
}

/// A generated task, read (generated text always reads).
fn read_task(dtext: &str, ptext: &str) -> (vispred_core::Domain, vispred_core::Problem) {
    let d = pddl::parse_domain(dtext, "random").unwrap();
    let p = pddl::parse_problem(ptext, "random", &d).unwrap();
    (d, p)
}

/// Searches `s` with `kind` and `hk` and checks a plan against the lifted model: it validates
/// (the validator shares no code with the grounder) and costs what the model says its steps
/// cost. `Ok(None)` when the heuristic refuses the task; otherwise the plan's cost, or `None`
/// when the search proves the task unsolvable.
fn checked_search(
    d: &vispred_core::Domain,
    p: &vispred_core::Problem,
    s: &Space,
    kind: SearchKind,
    hk: HeuristicKind,
    (dtext, ptext): (&str, &str),
) -> Result<Option<Option<u64>>, TestCaseError> {
    let Ok(mut h) = heuristic::make(hk, s) else { return Ok(None) };
    let (outcome, _) = search(s, kind, h.as_mut(), &Limits::default());
    match &outcome {
        Outcome::Solved(plan) => {
            let steps: Vec<PlanStep> = plan
                .actions
                .iter()
                .map(|&a| {
                    let ga = &s.task.actions[a as usize];
                    PlanStep { hla: ga.hla, args: ga.args.clone(), span: Default::default(), text: ga.name.clone() }
                })
                .collect();
            prop_assert!(validate::validate(d, p, &steps).is_ok(), "{kind} {hk}\n{dtext}\n{ptext}");
            prop_assert_eq!(u64::from(plan.cost), validate::plan_cost(d, p, &steps).unwrap());
            Ok(Some(Some(u64::from(plan.cost))))
        }
        Outcome::Unsolvable => Ok(Some(None)),
        other => panic!("{other:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    #[test]
    fn every_returned_plan_is_valid_and_optimal_costs_agree(seed in any::<u64>(), derived in any::<bool>(), costs in any::<bool>()) {
        let (dtext, ptext) = random_task(seed, derived, costs);
        let (d, p) = read_task(&dtext, &ptext);
        let s = Space::new(ground(&d, &p).unwrap());
        let mut optimal: Option<Option<u64>> = None;
        for kind in [SearchKind::Astar, SearchKind::LazyGbfs, SearchKind::Gbfs] {
            for hk in [HeuristicKind::Blind, HeuristicKind::Max, HeuristicKind::LmCut, HeuristicKind::Ff, HeuristicKind::Add, HeuristicKind::GoalCount] {
                let Some(cost) = checked_search(&d, &p, &s, kind, hk, (&dtext, &ptext))? else {
                    prop_assert!(hk == HeuristicKind::LmCut && s.has_axioms());
                    continue;
                };
                if kind == SearchKind::Astar && hk.is_admissible() {
                    prop_assert_eq!(*optimal.get_or_insert(cost), cost, "{} disagrees", hk);
                } else if let Some(opt) = optimal {
                    // Completeness: satisficing searches solve exactly the solvable tasks.
                    prop_assert_eq!(opt.is_some(), cost.is_some(), "{} {}", kind, hk);
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// By default only derived facts nothing reads are dropped, which changes no search: the
    /// same outcome after the same expansions, for every search and heuristic.
    #[test]
    fn dropping_unread_derived_facts_changes_no_search(seed in any::<u64>(), costs in any::<bool>(), cond in any::<bool>()) {
        let (dtext, ptext) = if cond { random_cond_task(seed, true, costs) } else { random_task(seed, true, costs) };
        let (d, p) = read_task(&dtext, &ptext);
        let all = crate::ground::ground_reachable(&d, &p, &Default::default(), &mut unlimited()).unwrap();
        let pruned = ground(&d, &p).unwrap();
        prop_assert_eq!(pruned.actions.len(), all.actions.len());
        let (all, pruned) = (Space::new(all), Space::new(pruned));
        for kind in [SearchKind::Astar, SearchKind::LazyGbfs, SearchKind::Gbfs] {
            for hk in [HeuristicKind::Blind, HeuristicKind::Max, HeuristicKind::LmCut, HeuristicKind::Ff, HeuristicKind::Add, HeuristicKind::GoalCount] {
                let (Ok(mut h1), Ok(mut h2)) = (heuristic::make(hk, &all), heuristic::make(hk, &pruned)) else { continue };
                let (o1, mut s1) = search(&all, kind, h1.as_mut(), &Limits::default());
                let (o2, mut s2) = search(&pruned, kind, h2.as_mut(), &Limits::default());
                (s1.search_time, s2.search_time) = Default::default();
                prop_assert_eq!(o1, o2, "{} {}\n{}\n{}", kind, hk, dtext, ptext);
                prop_assert_eq!(s1, s2, "{} {}", kind, hk);
            }
        }
    }

    /// Dropping what the goal does not depend on keeps optimal costs and solvability: A* with
    /// blind search and with LM-cut on the pruned task against blind A* on the full one, for
    /// every kind of random task; the pruned task's plans validate against the lifted model.
    #[test]
    fn pruning_what_the_goal_does_not_depend_on_keeps_optimal_costs(seed in any::<u64>(), costs in any::<bool>(), cond in any::<bool>(), derived in any::<bool>()) {
        let (dtext, ptext) = if cond { random_cond_task(seed, derived, costs) } else { random_task(seed, derived, costs) };
        let (d, p) = read_task(&dtext, &ptext);
        let all = crate::ground::ground_reachable(&d, &p, &Default::default(), &mut unlimited()).unwrap();
        let config = crate::GroundConfig { goal_relevance: true, ..Default::default() };
        let pruned = crate::ground_with(&d, &p, &config).unwrap();
        prop_assert!(pruned.n_facts() <= all.n_facts() && pruned.actions.len() <= all.actions.len());
        let (all, pruned) = (Space::new(all), Space::new(pruned));
        let mut blind = heuristic::make(HeuristicKind::Blind, &all).unwrap();
        let full_cost = match search(&all, SearchKind::Astar, blind.as_mut(), &Limits::default()).0 {
            Outcome::Solved(plan) => Some(u64::from(plan.cost)),
            Outcome::Unsolvable => None,
            other => panic!("{other:?}"),
        };
        for hk in [HeuristicKind::Blind, HeuristicKind::LmCut] {
            if let Some(cost) = checked_search(&d, &p, &pruned, SearchKind::Astar, hk, (&dtext, &ptext))? {
                prop_assert_eq!(cost, full_cost, "{}\n{}\n{}", hk, dtext, ptext);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, ..ProptestConfig::default() })]

    /// The incremental LM-cut equals LM-cut by the book (hmax recomputed from scratch for every
    /// cut, the same precondition choice) in every reachable state of random tasks, whose many
    /// hmax ties make the precondition choice matter.
    #[test]
    fn incremental_lmcut_equals_lmcut_by_the_book_on_random_tasks(seed in any::<u64>(), derived in any::<bool>(), costs in any::<bool>()) {
        use crate::heuristic::{lmcut, relaxed::RelaxedTask};
        let (dtext, ptext) = random_task(seed, derived, costs);
        let (d, p) = read_task(&dtext, &ptext);
        let s = Space::new(ground(&d, &p).unwrap());
        let rt = RelaxedTask::new(&s.task);
        let mut lm = lmcut::LmCut::new(&rt);
        for bits in reachable_states(&s) {
            prop_assert_eq!(lm.evaluate(&rt, &bits), lmcut::reference::lmcut(&rt, &bits), "{}\n{}", dtext, ptext);
        }
    }

    /// Dropping dominated effects from the relaxation keeps hmax and hadd, dead ends
    /// included, in every reachable state, with and without conditional effects.
    #[test]
    fn dominated_effects_change_no_hmax_or_hadd_value(seed in any::<u64>(), derived in any::<bool>(), costs in any::<bool>(), cond in any::<bool>()) {
        use crate::heuristic::exploration::{Combine, Exploration};
        use crate::heuristic::relaxed::RelaxedTask;
        let (dtext, ptext) = if cond { random_cond_task(seed, derived, costs) } else { random_task(seed, derived, costs) };
        let (d, p) = read_task(&dtext, &ptext);
        let s = Space::new(ground(&d, &p).unwrap());
        let (full, simplified) = (RelaxedTask::new(&s.task), RelaxedTask::simplified(&s.task));
        prop_assert!(simplified.ops.len() <= full.ops.len());
        let (mut on_full, mut on_simplified) = (Exploration::new(&full), Exploration::new(&simplified));
        for bits in reachable_states(&s) {
            for combine in [Combine::Max, Combine::Add] {
                prop_assert_eq!(on_full.run(&full, &bits, combine), on_simplified.run(&simplified, &bits, combine), "{:?}\n{}\n{}", combine, dtext, ptext);
            }
        }
    }
}

/// Every state reachable from the initial state, in breadth-first order.
fn reachable_states(s: &Space) -> Vec<Vec<u64>> {
    let mut scratch = AxiomScratch::default();
    let mut reg = crate::state::StateRegistry::new(s.layout);
    reg.insert(&s.initial_state(&mut scratch));
    let (mut applicable, mut succ, mut i) = (Vec::new(), Vec::new(), 0);
    while i < reg.len() {
        let bits = reg.get(i as u32).to_vec();
        s.applicable(&bits, &mut applicable);
        for &a in &applicable {
            s.apply(&bits, a, &mut succ, &mut scratch);
            reg.insert(&succ);
        }
        i += 1;
    }
    (0..reg.len()).map(|i| reg.get(i as u32).to_vec()).collect()
}

/// A random lifted task over three objects with conditional and universal effects (`when`,
/// `forall`, `when` under `forall`, disjunctive conditions), optionally with a derived
/// predicate and action costs.
fn random_cond_task(seed: u64, derived: bool, costs: bool) -> (String, String) {
    let mut r = seed.wrapping_mul(0xD1B5_4A32_D192_ED03) | 1;
    let mut next = move |n: u64| {
        r ^= r << 13;
        r ^= r >> 7;
        r ^= r << 17;
        r % n
    };
    let lit = |var: &str, next: &mut dyn FnMut(u64) -> u64| {
        let atom = match next(4) {
            0 => format!("(f{})", next(2)),
            1 if derived => format!("(d0 {var})"),
            _ => format!("(p{} {var})", next(3)),
        };
        if next(3) == 0 { format!("(not {atom})") } else { atom }
    };
    let eff_lit = |var: &str, next: &mut dyn FnMut(u64) -> u64| {
        let atom = if next(4) == 0 { format!("(f{})", next(2)) } else { format!("(p{} {var})", next(3)) };
        if next(2) == 0 { format!("(not {atom})") } else { atom }
    };
    let mut dom = format!(
        "(define (domain c) (:requirements :adl :derived-predicates{})\n (:constants o0 o1 o2)\n (:predicates (p0 ?x) (p1 ?x) (p2 ?x) (f0) (f1) (d0 ?x))\n",
        if costs { " :action-costs" } else { "" }
    );
    if costs {
        dom.push_str(" (:functions (total-cost) - number)\n");
    }
    if derived {
        dom.push_str(" (:derived (d0 ?x) (or (p0 ?x) (and (f1) (not (p2 ?x)))))\n");
    }
    for a in 0..5 {
        let pre: Vec<String> = (0..next(3)).map(|_| lit("?x", &mut next)).collect();
        let mut eff: Vec<String> = (0..next(2)).map(|_| eff_lit("?x", &mut next)).collect();
        for _ in 0..1 + next(3) {
            let e = match next(5) {
                0 => format!("(when {} {})", lit("?x", &mut next), eff_lit("?x", &mut next)),
                1 => format!(
                    "(when (or {} {}) (and {} {}))",
                    lit("?x", &mut next),
                    lit("?x", &mut next),
                    eff_lit("?x", &mut next),
                    eff_lit("?x", &mut next)
                ),
                2 => format!("(forall (?y) {})", eff_lit("?y", &mut next)),
                3 => format!("(forall (?y) (when {} {}))", lit("?y", &mut next), eff_lit("?y", &mut next)),
                _ => format!(
                    "(forall (?y) (when (and {} {}) {}))",
                    lit("?x", &mut next),
                    lit("?y", &mut next),
                    eff_lit(if next(2) == 0 { "?x" } else { "?y" }, &mut next)
                ),
            };
            eff.push(e);
        }
        if costs {
            eff.push(format!("(increase (total-cost) {})", next(4)));
        }
        dom.push_str(&format!(
            " (:action a{a} :parameters (?x) :precondition (and {}) :effect (and {}))\n",
            pre.join(" "),
            eff.join(" ")
        ));
    }
    dom.push(')');
    let mut init: Vec<String> = Vec::new();
    for p in 0..3 {
        for o in 0..3 {
            if next(3) == 0 {
                init.push(format!("(p{p} o{o})"));
            }
        }
    }
    if next(2) == 0 {
        init.push("(f0)".into());
    }
    let goal: Vec<String> = (0..1 + next(3)).map(|_| lit(&format!("o{}", next(3)), &mut next)).collect();
    let metric = if costs { " (:metric minimize (total-cost))" } else { "" };
    let prob =
        format!("(define (problem c) (:domain c) (:init {}) (:goal (and {})){metric})", init.join(" "), goal.join(" "));
    (dom, prob)
}

/// The optimal plan cost by uniform-cost search over the lifted model's states, with the
/// validator's successor function (which shares no code with grounding); `None` if the goal
/// is unreachable.
fn lifted_optimum(d: &vispred_core::Domain, p: &vispred_core::Problem) -> Option<u64> {
    use std::cmp::Reverse;
    use std::collections::{BinaryHeap, HashMap};
    use vispred_core::{AbstractState, ObjectId};
    let objects: Vec<ObjectId> = (0..p.objects.len() as u32).map(ObjectId).collect();
    let mut steps = Vec::new();
    for (hla, h) in d.hlas.iter().enumerate() {
        for &o in &objects {
            let args = vec![o; h.num_params];
            let text = format!("({} {})", h.name, p.objects.name(o));
            steps.push(PlanStep { hla, args, span: Default::default(), text });
        }
    }
    let mut best: HashMap<AbstractState, u64> = HashMap::new();
    let mut open = BinaryHeap::new();
    best.insert(p.init.clone(), 0);
    open.push(Reverse((0u64, p.init.clone())));
    while let Some(Reverse((g, state))) = open.pop() {
        if best[&state] < g {
            continue;
        }
        if validate::is_goal(d, p, &state) {
            return Some(g);
        }
        for step in &steps {
            let Ok(next) = validate::successor(d, p, &state, step) else { continue };
            let c = g + validate::plan_cost(d, p, std::slice::from_ref(step)).unwrap();
            if best.get(&next).is_none_or(|&old| c < old) {
                best.insert(next.clone(), c);
                open.push(Reverse((c, next)));
            }
        }
    }
    None
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn conditional_effects_plans_validate_and_optimal_costs_match_the_lifted_optimum(seed in any::<u64>(), derived in any::<bool>(), costs in any::<bool>()) {
        let (dtext, ptext) = random_cond_task(seed, derived, costs);
        let (d, p) = read_task(&dtext, &ptext);
        // The writer's text reads back to the same model.
        let d2 = pddl::parse_domain(&pddl::write_domain(&d), "c2").unwrap();
        prop_assert_eq!(&d2.hlas, &d.hlas);
        let s = Space::new(ground(&d, &p).unwrap());
        let optimum = lifted_optimum(&d, &p);
        for kind in [SearchKind::Astar, SearchKind::LazyGbfs, SearchKind::Gbfs] {
            for hk in [HeuristicKind::Blind, HeuristicKind::Max, HeuristicKind::LmCut, HeuristicKind::Ff, HeuristicKind::Add, HeuristicKind::GoalCount] {
                let Some(cost) = checked_search(&d, &p, &s, kind, hk, (&dtext, &ptext))? else {
                    prop_assert!(hk == HeuristicKind::LmCut && s.task.has_conditional_effects());
                    continue;
                };
                if kind == SearchKind::Astar && hk.is_admissible() {
                    prop_assert_eq!(cost, optimum, "{} {}\n{}\n{}", kind, hk, dtext, ptext);
                } else {
                    prop_assert_eq!(cost.is_some(), optimum.is_some(), "{} {}\n{}\n{}", kind, hk, dtext, ptext);
                }
            }
        }
    }
}
