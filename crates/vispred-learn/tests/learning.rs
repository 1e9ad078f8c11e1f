//! The learner on a tiny world (gates open only when unlocked): both scores on hand-computed
//! cases, selection finding the lock among distractor features, the whole loop learning a
//! model that solves every task, and determinism.

mod common;

use common::{Gates, INITIAL_NO_EFFECT, given_atoms, perception, setup};
use vispred_core::{Environment, Split};
use vispred_learn::candidate::Pool;
use vispred_learn::data::Dataset;
use vispred_learn::explore::{ExploreConfig, ExploreModel, Renders, explore, replay};
use vispred_learn::hla::LAtom;
use vispred_learn::initial::{given_predicates, initial_domain, initial_hlas};
use vispred_learn::invent::{Checkpoint, InventConfig, Invention, Iteration, Observer, Quiet};
use vispred_learn::model::{build_model, model_domain};
use vispred_learn::operators::{Abstracted, SegmentSource, accepts, clusters, learning_segments, records};
use vispred_learn::propose::{GrammarConfig, GrammarProposer, RoundInput, Strategy, eligible};
use vispred_learn::select::{ScoreKind, Scorer, SelectConfig, classify_records, select};
use vispred_learn::trace::{StopReason, TraceEvent};
use vispred_learn::truth::Truths;

/// A model that makes every gate task look impossible (Open needs the gate open already)
/// plans nothing; explored with its relaxed form (the initial model), the tasks are tried:
/// the model is never credited with them, every relaxed plan counts as failed, and replaying
/// the recorded plans gives the same outcome.
#[test]
fn a_stuck_model_is_explored_relaxed_and_replay_agrees() {
    let env = Gates::new(2);
    let initial = initial_domain(&env).unwrap();
    let pool = Pool::new(env.types(), &given_predicates(&initial, &env.types()).unwrap());
    let relaxed_hlas = initial_hlas(&initial, &pool).unwrap();
    let mut stuck_hlas = relaxed_hlas.clone();
    let open = stuck_hlas.iter_mut().find(|h| h.skill == "Open").unwrap();
    let gate = open.skill_args[1];
    open.pre.push(LAtom { pred: vispred_core::PredicateId(0), args: vec![gate].into() });
    let given: Vec<u32> = vec![0];
    let (stuck, to_model) = model_domain(&pool, &given, &stuck_hlas).unwrap();
    let (relaxed, _) = model_domain(&pool, &given, &relaxed_hlas).unwrap();
    let tasks = env.tasks(Split::Train, 6, 1).unwrap();
    let cfg = ExploreConfig::default();
    let run = |relax: Option<&vispred_core::Domain>| {
        let mut truths = Truths::new();
        let mut data = Dataset::new(tasks.iter().map(|t| t.goal.clone()).collect());
        let mut abstract_init =
            |d: &mut Dataset, s: u32| Ok(given_atoms(&mut truths, &pool, d, &env, &given, &to_model, s));
        let model = ExploreModel { domain: &stuck, relaxed: relax, abstract_init: &mut abstract_init, novel: false };
        let out = explore(&env, &tasks, model, &mut data, &mut Renders::default(), &cfg, |_| {}).unwrap();
        (out, data)
    };
    let (plain, plain_data) = run(None);
    assert!(plain.plans.iter().all(|p| p.is_empty()) && plain.failed_plans == 0 && plain.solved == 0);
    assert_eq!(plain_data.num_transitions(), 0);
    let (out, data) = run(Some(&relaxed));
    assert_eq!(out.relaxed, (0..tasks.len()).collect::<Vec<_>>(), "every task was tried relaxed");
    assert_eq!(out.solved, 0, "the stuck model solved nothing itself");
    let tried: usize = out.plans.iter().map(|p| p.len()).sum();
    assert_eq!(out.failed_plans, tried, "each relaxed plan is a failure of the model (solved ones included)");
    assert!(data.num_transitions() > 0 && data.tasks().iter().any(|t| !t.demos.is_empty()), "gates opened");
    let mut replayed_data = Dataset::new(tasks.iter().map(|t| t.goal.clone()).collect());
    let again = replay(&env, &tasks, &out.plans, &out.relaxed, &mut replayed_data, &mut Renders::default()).unwrap();
    assert_eq!(again, out);
    assert_eq!(replayed_data.num_transitions(), data.num_transitions());
}

/// One round of the grammar's feature candidates (no vocabulary assertions, no rules).
fn propose_features(
    env: &Gates,
    pool: &mut Pool,
    truths: &mut Truths,
    data: &Dataset,
    given: &[u32],
    classified: &[(vispred_learn::operators::Record, bool)],
    strategy: Strategy,
) {
    let config = GrammarConfig { vocabulary: false, derived_rules: false, ..GrammarConfig::default() };
    let p = perception();
    let input = RoundInput {
        data,
        env,
        perception: &p,
        programs: None,
        given,
        selection: given,
        classified,
        iteration: 1,
        strategy,
    };
    GrammarProposer::new(config).propose(pool, truths, &input);
}

#[test]
fn classification_score_of_the_initial_model_by_hand() {
    let env = Gates::new(2);
    let (pool, truths, data, given) = setup(&env, 6);
    let bare = SelectConfig { hla_weight: 0.0, ..SelectConfig::default() };
    let mut scorer = Scorer::new(&data, &truths, &pool, ScoreKind::Classification, bare);
    let mut abs = Abstracted::new(&truths, &given);
    let hlas = scorer.hlas(&mut abs);
    // The initial Open has no precondition: it accepts every record of Open, so exactly the
    // positives are right; Unlock never changes a given atom, and its one cluster accepts all.
    let (right, total) = scorer.accuracy(&hlas, &mut abs);
    assert_eq!(total, data.num_transitions() + data.num_failures());
    assert_eq!(right, data.num_transitions(), "{right} of {total}");
    let s = scorer.score(&given);
    let want = -100.0 * data.num_transitions() as f64 / total as f64 + 1e-4 * 2.0;
    assert!((s - want).abs() < 1e-9, "{s} vs {want}");
    // The HLAs' size adds its weight per parameter, precondition and effect atom.
    let size: usize = hlas.iter().map(|h| h.params.len() + h.pre.len() + h.add.len() + h.del.len()).sum();
    let mut weighted = Scorer::new(&data, &truths, &pool, ScoreKind::Classification, SelectConfig::default());
    let w = SelectConfig::default().hla_weight;
    assert!((weighted.score(&given) - (want + w * size as f64)).abs() < 1e-9);
}

/// Each invented predicate in a set owes `support` records of accuracy; the given ones owe
/// nothing. So a predicate that sets right a single record does not pay for itself.
#[test]
fn invented_predicates_owe_their_support_in_records() {
    let env = Gates::new(2);
    let (mut pool, mut truths, data, given) = setup(&env, 6);
    propose_features(&env, &mut pool, &mut truths, &data, &given, &[], Strategy::Discrimination);
    let c = eligible(&pool, &truths, &data).into_iter().find(|c| !given.contains(c)).expect("a feature candidate");
    let with = |support: f64| SelectConfig { hla_weight: 0.0, support, ..SelectConfig::default() };
    let total = (data.num_transitions() + data.num_failures()) as f64;
    let set = {
        let mut s = given.clone();
        s.push(c);
        s
    };
    let mut free = Scorer::new(&data, &truths, &pool, ScoreKind::Classification, with(0.0));
    let mut owing = Scorer::new(&data, &truths, &pool, ScoreKind::Classification, with(1.0));
    assert!((owing.score(&given) - free.score(&given)).abs() < 1e-12, "Ψ0 owes nothing");
    let d = owing.score(&set) - free.score(&set);
    assert!((d - 100.0 / total).abs() < 1e-9, "one record's worth: {d} vs {}", 100.0 / total);
}

/// Each HLA parameter that is not a skill argument adds `extra_param_weight`: a comparison
/// between two gates makes Open name a second gate.
#[test]
fn hla_parameters_beyond_the_skill_arguments_cost_their_weight() {
    let env = Gates::new(3);
    let (mut pool, mut truths, data, given) = setup(&env, 8);
    propose_features(&env, &mut pool, &mut truths, &data, &given, &[], Strategy::Discrimination);
    let with = |w: f64| SelectConfig { extra_param_weight: w, ..SelectConfig::default() };
    let mut found = false;
    for c in eligible(&pool, &truths, &data).into_iter().filter(|&c| pool.get(c).params.len() == 2) {
        let set = vec![given[0], c];
        let mut plain = Scorer::new(&data, &truths, &pool, ScoreKind::Classification, with(0.0));
        let mut weighted = Scorer::new(&data, &truths, &pool, ScoreKind::Classification, with(2.5));
        let mut abs = Abstracted::new(&truths, &pool.closure(&set));
        let extra: usize = plain
            .hlas(&mut abs)
            .iter()
            .map(|h| {
                let mut args = h.skill_args.clone();
                args.sort_unstable();
                args.dedup();
                h.params.len() - args.len()
            })
            .sum();
        let d = weighted.score(&set) - plain.score(&set);
        assert!((d - 2.5 * extra as f64).abs() < 1e-9, "{}: {d} vs {extra} extra", pool.get(c).name);
        found |= extra > 0;
    }
    assert!(found, "some comparison needs a parameter beyond the skill's arguments");
}

#[test]
fn expected_nodes_of_one_step_demos_by_hand() {
    // One gate, never locked: Open solves every task in one step. Grounded with distinct
    // objects the initial model has two actions, Open and Unlock of the gate. The first
    // skeleton is found after generating both successors of the root and has the demo's
    // length (p_ref = q ≈ 1): 2 nodes. Every later skeleton is longer (p_ref ≈ 1e-5), so the
    // chance of not having found a refinable one stays about 1e-5, which the final term
    // weighs with 1e5: about 1. So each demo adds about 3.
    let mut env = Gates::new(1);
    env.locked = 0.0;
    let (pool, truths, data, given) = setup(&env, 4);
    let demos: usize = data.tasks().iter().map(|t| t.demos.len()).sum();
    assert_eq!(demos, 4, "every task was solved by its first plan");
    assert!(data.tasks().iter().all(|t| t.demos[0].len() == 1));
    let bare = SelectConfig { hla_weight: 0.0, ..SelectConfig::default() };
    let mut scorer = Scorer::new(&data, &truths, &pool, ScoreKind::ExpectedNodes, bare);
    let s = scorer.score(&given) - 1e-4 * 2.0;
    assert!((s - 4.0 * 3.0).abs() < 0.01, "{s}");
}

#[test]
fn selection_finds_the_lock_among_distractors() {
    let env = Gates::new(2);
    let (mut pool, mut truths, data, given) = setup(&env, 8);
    let mut abs = Abstracted::new(&truths, &given);
    let scorer = Scorer::new(&data, &truths, &pool, ScoreKind::Classification, SelectConfig::default());
    let hlas = scorer.hlas(&mut abs);
    let classified = classify_records(&data, &hlas, &mut abs);
    drop(scorer);
    propose_features(&env, &mut pool, &mut truths, &data, &given, &classified, Strategy::Discrimination);
    let pool_cands: Vec<u32> = eligible(&pool, &truths, &data).into_iter().filter(|c| !given.contains(c)).collect();
    let names: Vec<&str> = pool_cands.iter().map(|&c| pool.get(c).name.as_str()).collect();
    assert!(names.iter().any(|n| n.starts_with("colour_")), "distractors are in the pool: {names:?}");
    let mut scorer = Scorer::new(&data, &truths, &pool, ScoreKind::Classification, SelectConfig::default());
    let sel = select(&mut scorer, &given, &pool_cands);
    let chosen: Vec<&str> = sel.set.iter().map(|&c| pool.get(c).name.as_str()).collect();
    assert!(chosen.iter().any(|n| n.starts_with("locked_")), "{chosen:?}");
    assert!(!chosen.iter().any(|n| n.starts_with("colour_") || n.starts_with("x_")), "{chosen:?}");
    assert!(sel.evals <= SelectConfig::default().max_evals + SelectConfig::default().refine_evals);
}

/// The scorer groups states by their objects and atoms and scores each distinct segment and
/// record once, reads effects and intersections from each candidate's truths, reuses
/// liftings and classes, and tests an HLA only where its cached HLAs with one predicate less
/// accept; on every candidate and pair of candidates (singles first, so the pairs find such
/// HLAs cached) it must give what cluster-and-intersect over all segments and a test of every
/// record give.
#[test]
fn grouped_scoring_equals_scoring_every_segment_and_record() {
    let env = Gates::new(3);
    let (mut pool, mut truths, data, given) = setup(&env, 8);
    propose_features(&env, &mut pool, &mut truths, &data, &given, &[], Strategy::Transitions);
    let cands: Vec<u32> = eligible(&pool, &truths, &data).into_iter().filter(|c| !given.contains(c)).collect();
    assert!(cands.len() >= 4, "{} candidates", cands.len());
    let scorer = Scorer::new(&data, &truths, &pool, ScoreKind::Classification, SelectConfig::default());
    let mut sets = 0;
    let singles = cands.iter().take(12).map(|&a| vec![a]);
    let pairs = cands
        .iter()
        .enumerate()
        .take(12)
        .flat_map(|(i, &a)| cands.iter().skip(i + 1).take(12).map(move |&b| vec![a, b]));
    for added in singles.chain(pairs) {
        let mut set = given.clone();
        set.extend(added);
        set.sort_unstable();
        let full = pool.closure(&set);
        let mut abs = Abstracted::new(&truths, &full);
        let grouped = scorer.hlas(&mut abs);
        let segs = learning_segments(&data, SegmentSource::Transitions, &mut abs, &pool);
        let plain: Vec<_> = clusters(&data, &segs).into_iter().map(|c| c.hla).collect();
        assert_eq!(grouped, plain, "HLAs of {set:?}");
        let (right, total) = scorer.accuracy(&grouped, &mut abs);
        let refs: Vec<_> = plain.iter().collect();
        let plain_right = records(&data)
            .iter()
            .filter(|r| accepts(&refs, r, data.state(r.state), abs.of(r.state)) == r.positive)
            .count();
        assert_eq!((right, total), (plain_right, records(&data).len()), "accuracy of {set:?}");
        sets += 1;
    }
    assert!(sets >= 10);
}

fn learn_gates() -> (vispred_learn::invent::Learned, String, Vec<(String, String)>) {
    let env = Gates::new(2);
    let tasks = env.tasks(Split::Train, 6, 3).unwrap();
    let cfg = InventConfig {
        grammar: GrammarConfig { vocabulary: false, ..GrammarConfig::default() },
        expected_nodes_after: None,
        ..InventConfig::default()
    };
    let mut inv = Invention::new(&env, tasks, cfg, perception(), None).unwrap();
    let learned = inv.run(None, &mut Quiet).unwrap();
    let model = build_model(inv.pool(), &learned.set, &learned.hlas, "gates-learned").unwrap();
    (learned, vispred_plan::pddl::write_domain(&model.domain), model.programs)
}

#[test]
fn the_loop_learns_that_gates_open_once_unlocked_and_is_deterministic() {
    let (learned, pddl, programs) = learn_gates();
    assert_eq!(learned.solve_rate, 1.0, "{pddl}");
    assert_eq!(learned.failed_plans, 0, "{pddl}");
    assert!(pddl.contains("locked_"), "the lock is a predicate of the model:\n{pddl}");
    // Unlocking makes the lock predicate change; opening needs it.
    let open = pddl.split(":action Open").nth(1).unwrap_or_default();
    assert!(open.split(":effect").next().unwrap_or_default().contains("locked_"), "{pddl}");
    let (again, pddl2, programs2) = learn_gates();
    assert_eq!(pddl, pddl2);
    assert_eq!(programs, programs2);
    assert_eq!(learned.set, again.set);
}

/// A world whose initial HLAs reach no goal (Open is not known to open anything): no model,
/// relaxed or not, plans for any task, so no plan can fail. Without walks the loop stops at
/// once, having run no skill; with them it learns what Open does and when, and solves every
/// training task.
#[test]
fn a_world_whose_initial_model_reaches_no_goal_is_walked_and_then_learned() {
    let learn = |walks: usize| {
        let env = walked_world();
        let tasks = env.tasks(Split::Train, 6, 3).unwrap();
        let mut inv = Invention::new(&env, tasks, walk_cfg(walks), perception(), None).unwrap();
        let mut rec = Recorder::default();
        let learned = inv.run(None, &mut rec).unwrap();
        let walked: usize =
            rec.events.iter().map(|e| if let TraceEvent::Explored { walks, .. } = e { *walks } else { 0 }).sum();
        (learned, rec.curve.last().map_or(0, |c| c.interactions), walked)
    };
    let (stuck, interactions, walked) = learn(0);
    assert_eq!((stuck.solve_rate, interactions, walked), (0.0, 0, 0));
    assert_eq!(stuck.stop_reason, Some(StopReason::NoFailedPlans));
    let (learned, interactions, walked) = learn(8);
    assert!(walked > 0 && interactions > 0);
    assert_eq!(learned.solve_rate, 1.0, "{:?}", learned.hlas);
    let (again, _, _) = learn(8);
    assert_eq!((&again.set, &again.hlas), (&learned.set, &learned.hlas), "walks are deterministic");
    // Resumed from the checkpoint of the first iteration, the walks replay: the same model.
    let env = walked_world();
    let mut inv =
        Invention::new(&env, env.tasks(Split::Train, 6, 3).unwrap(), walk_cfg(8), perception(), None).unwrap();
    let mut first = FirstCheckpoint::default();
    inv.run(None, &mut first).unwrap();
    let checkpoint = first.0.expect("a first iteration");
    assert!(checkpoint.walks.iter().any(|w| !w.is_empty()), "the checkpoint records the walks");
    let mut inv =
        Invention::new(&env, env.tasks(Split::Train, 6, 3).unwrap(), walk_cfg(8), perception(), None).unwrap();
    let resumed = inv.run(Some(checkpoint), &mut Quiet).unwrap();
    assert_eq!((resumed.set, resumed.hlas), (learned.set, learned.hlas));
}

fn walked_world() -> Gates {
    let mut env = Gates::new(2);
    env.initial = INITIAL_NO_EFFECT;
    env
}

fn walk_cfg(walks: usize) -> InventConfig {
    let mut cfg = InventConfig {
        grammar: GrammarConfig { vocabulary: false, ..GrammarConfig::default() },
        expected_nodes_after: None,
        ..InventConfig::default()
    };
    cfg.explore.walks = walks;
    cfg
}

/// Keeps the checkpoint as it was after iteration 1.
#[derive(Default)]
struct FirstCheckpoint(Option<Checkpoint>);

impl Observer for FirstCheckpoint {
    fn phase(&mut self, _: &str, _: usize) {}
    fn tick(&mut self) {}
    fn iteration(&mut self, it: &Iteration, c: &Checkpoint) {
        if it.iteration == 1 {
            self.0 = Some(c.clone());
        }
    }
    fn trace(&mut self, _: &TraceEvent) {}
}

/// Keeps every trace event and curve line.
#[derive(Default)]
struct Recorder {
    events: Vec<TraceEvent>,
    curve: Vec<Iteration>,
}

impl Observer for Recorder {
    fn phase(&mut self, _: &str, _: usize) {}
    fn tick(&mut self) {}
    fn iteration(&mut self, it: &Iteration, _: &Checkpoint) {
        self.curve.push(it.clone());
    }
    fn trace(&mut self, event: &TraceEvent) {
        self.events.push(event.clone());
    }
}

fn trace_gates() -> (Recorder, vispred_learn::invent::Learned, usize) {
    let env = Gates::new(2);
    let tasks = env.tasks(Split::Train, 6, 3).unwrap();
    let cfg = InventConfig {
        grammar: GrammarConfig { vocabulary: false, ..GrammarConfig::default() },
        trace_top: 3,
        ..InventConfig::default()
    };
    let mut inv = Invention::new(&env, tasks, cfg, perception(), None).unwrap();
    let mut rec = Recorder::default();
    let learned = inv.run(None, &mut rec).unwrap();
    let given = inv.pool().iter().filter(|(_, c)| c.template == vispred_learn::candidate::Template::Given).count();
    (rec, learned, given)
}

#[test]
fn the_loop_traces_why_it_learned_what_it_learned() {
    let (rec, learned, given) = trace_gates();
    let ev = &rec.events;
    assert!(
        matches!(ev[0], TraceEvent::IterationStart { iteration: 0, strategy: None, proposes: false }),
        "{:?}",
        ev[0]
    );
    assert!(matches!(ev[1], TraceEvent::Explored { iteration: 0, .. }), "{:?}", ev[1]);
    let last = rec.curve.len() - 1;
    assert!(last >= 1, "the loop learned something");
    for ite in 1..=last {
        let of: Vec<&TraceEvent> = ev.iter().filter(|e| e.iteration() == ite).collect();
        assert!(matches!(of[0], TraceEvent::IterationStart { proposes, .. } if *proposes == rec.curve[ite].proposed));
        assert_eq!(
            of.iter().filter(|e| matches!(e, TraceEvent::Proposed { .. })).count(),
            rec.curve[ite].proposed as usize
        );
        let Some(TraceEvent::Scored { top, evaluations, .. }) =
            of.iter().find(|e| matches!(e, TraceEvent::Scored { .. }))
        else {
            panic!("iteration {ite} scored nothing: {of:?}")
        };
        assert!(!top.is_empty() && top.len() <= 3, "{top:?}");
        assert!(top.windows(2).all(|w| w[0].score <= w[1].score), "best first: {top:?}");
        assert_eq!(*evaluations, rec.curve[ite].score_evals);
        let Some(TraceEvent::Selected { set, score, why, per_skill, .. }) =
            of.iter().find(|e| matches!(e, TraceEvent::Selected { .. }))
        else {
            panic!("iteration {ite} selected nothing")
        };
        assert_eq!(set[..], rec.curve[ite].selected[given..], "the selected set, Ψ0 omitted");
        assert_eq!(*score, rec.curve[ite].score);
        assert_eq!(top[0].score, *score, "the selected set is the best scored");
        assert!(why.contains("lowest classification score"), "{why}");
        assert!(!per_skill.is_empty());
        let hlas = of.iter().filter(|e| matches!(e, TraceEvent::Hla { .. })).count();
        assert_eq!(hlas, rec.curve[ite].hlas);
        assert!(matches!(
            of.iter().rev().find(|e| !matches!(e, TraceEvent::Stopped { .. })),
            Some(TraceEvent::Explored { .. })
        ));
    }
    let Some(TraceEvent::Stopped { reason, best_iteration, solve_rate, failed_plans, iteration }) = ev.last() else {
        panic!("the trace ends with the stop: {:?}", ev.last())
    };
    assert_eq!(*reason, StopReason::NoFailedPlans);
    assert_eq!((*iteration, *solve_rate, *failed_plans), (last, learned.solve_rate, learned.failed_plans));
    assert!(*best_iteration <= last && *best_iteration >= 1);
    // Open's lock precondition is there because failures on locked gates showed it.
    let opens: Vec<&TraceEvent> = ev
        .iter()
        .filter(|e| matches!(e, TraceEvent::Hla { iteration, skill, .. } if *iteration == *best_iteration && skill == "Open"))
        .collect();
    let locked = opens.iter().find_map(|e| match e {
        TraceEvent::Hla { preconditions, .. } => preconditions.iter().find(|p| p.atom.starts_with("locked_")),
        _ => None,
    });
    let locked = locked.unwrap_or_else(|| panic!("Open needs the lock: {opens:?}"));
    assert!(locked.rules_out > 0 && !locked.failures.is_empty(), "{locked:?}");
    assert!(locked.failures.iter().all(|f| f.skill.starts_with("Open(")), "{locked:?}");
    // Every event is one JSON line that reads back; a second run traces the same.
    for e in ev {
        let line = serde_json::to_string(e).unwrap();
        assert!(!line.contains('\n'));
        assert_eq!(&serde_json::from_str::<TraceEvent>(&line).unwrap(), e);
    }
    assert_eq!(trace_gates().0.events, rec.events, "the trace is deterministic");
}
