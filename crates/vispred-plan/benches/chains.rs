//! `cargo bench -p vispred-plan --bench chains`: derived-predicate chains
//! `(:derived (p0) (p1))` ... `(:derived (pn) (base))` of 10^3, 10^4 and 10^5 rules, each rule
//! listed before the one it waits for (the order in which a naive fixed point finds one atom
//! per pass). Per size it times reading the domain, grounding it (`ground_with`, as
//! `vispred plan` does), evaluating the ground axioms of the initial state (the planner's
//! counter-based evaluator, through `Space::initial_state`), evaluating the lifted rules with
//! vispred-core's `DerivedSet` (what `vispred eval --model` does per state), and planning end to
//! end (read, ground, hFF, lazy GBFS). Each figure is the fastest of a few runs in one process.
//!
//! `cargo bench -p vispred-plan --bench chains -- N...` runs the sizes named instead.

use std::time::Instant;

use vispred_core::{AbstractState, GroundAtom};
use vispred_plan::axioms::AxiomScratch;
use vispred_plan::pddl::{parse_domain, parse_problem};
use vispred_plan::{GroundConfig, HeuristicKind, Limits, Outcome, SearchKind, Space, ground_with, heuristic, search};

fn chain(n: usize) -> (String, String) {
    let preds: String = (0..=n).map(|i| format!(" (p{i})")).collect();
    let rules: String = (0..n).map(|i| format!("(:derived (p{i}) (p{}))\n", i + 1)).collect();
    let domain = format!(
        "(define (domain chain) (:requirements :derived-predicates) (:predicates (base) (done){preds})\n{rules}(:derived (p{n}) (base))\n(:action finish :parameters () :precondition (p0) :effect (done)))"
    );
    (domain, "(define (problem c) (:domain chain) (:init (base)) (:goal (done)))".to_string())
}

/// The fastest of `runs` runs of `f`, in seconds, and its last result.
fn fastest<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        let out = f();
        best = best.min(t.elapsed().as_secs_f64());
        last = Some(out);
    }
    (best, last.expect("at least one run"))
}

fn bench(n: usize) {
    let runs = if n >= 100_000 { 3 } else { 5 };
    let (dtext, ptext) = chain(n);
    let (read_s, (domain, problem)) = fastest(runs, || {
        let d = parse_domain(&dtext, "chain.pddl").expect("the chain reads");
        let p = parse_problem(&ptext, "chain-p.pddl", &d).expect("its problem reads");
        (d, p)
    });
    let config = GroundConfig { goal_relevance: true, sort_by_name: true, ..GroundConfig::default() };
    let (ground_s, task) = fastest(runs, || ground_with(&domain, &problem, &config).expect("the chain grounds"));
    assert_eq!(task.axiom_strata.iter().map(Vec::len).sum::<usize>(), n + 1);
    let space = Space::new(task);
    let mut scratch = AxiomScratch::default();
    let (axioms_s, init) = fastest(runs, || space.initial_state(&mut scratch));
    let derived_true = (space.task.n_basic..space.task.n_facts())
        .filter(|&f| vispred_plan::state::Layout::get(&init, f as u32))
        .count();
    assert_eq!(derived_true, n + 1, "every p_i holds");
    let base = GroundAtom::new(domain.predicates.get("base").expect("declared"), &[]);
    let state = AbstractState::from_atoms(vec![base]);
    let (core_s, full) =
        fastest(runs, || domain.derived.evaluate(&state, &problem.objects, &domain.types, &domain.predicates));
    assert_eq!(full.len(), n + 2, "base and every p_i");
    let (plan_s, outcome) = fastest(runs, || {
        let d = parse_domain(&dtext, "chain.pddl").expect("the chain reads");
        let p = parse_problem(&ptext, "chain-p.pddl", &d).expect("its problem reads");
        let space = Space::new(ground_with(&d, &p, &config).expect("the chain grounds"));
        let mut h = heuristic::make(HeuristicKind::Ff, &space).expect("hFF");
        search::search(&space, SearchKind::LazyGbfs, h.as_mut(), &Limits::default()).0
    });
    assert!(matches!(outcome, Outcome::Solved(ref plan) if plan.actions.len() == 1), "{outcome:?}");
    println!("| {n} | {read_s:.4} | {ground_s:.4} | {:.3} | {:.3} | {plan_s:.4} |", axioms_s * 1e3, core_s * 1e3);
}

fn main() {
    let sizes: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes = if sizes.is_empty() { vec![1_000, 10_000, 100_000] } else { sizes };
    println!(
        "| rules | read s | ground s | ground axioms of a state ms | DerivedSet::evaluate ms | plan end to end s |"
    );
    println!("|---:|---:|---:|---:|---:|---:|");
    for n in sizes {
        bench(n);
    }
}
