//! Probing dropped preconditions on the gate world: a probe goes to a reached state where the
//! skill's objects look like a positive's but for the dropped atom, runs the skill there, and
//! records what happened — a failure when the atom was needed, a positive when it was not.

mod common;

use common::{Gates, perception};
use vispred_core::{AbstractState, Environment, GroundAtom, ObjectId, PredicateId, Split, State, Task};
use vispred_learn::candidate::{CandId, Pool};
use vispred_learn::data::Dataset;
use vispred_learn::explore::{ExploreConfig, ExploreModel, Renders, explore, initial_state, run_plan};
use vispred_learn::hla::{LAtom, LearnedHla};
use vispred_learn::initial::{given_predicates, initial_domain, initial_hlas};
use vispred_learn::model::model_domain;
use vispred_learn::operators::{Abstracted, Intersected};
use vispred_learn::probe::{Planned, Probe, ProbeResult, plan_probes, run_probes};
use vispred_learn::propose::{GrammarConfig, GrammarProposer, RoundInput, Strategy, eligible};
use vispred_learn::truth::{TruthContext, Truths};

struct World {
    env: Gates,
    tasks: Vec<Task>,
    pool: Pool,
    truths: Truths,
    data: Dataset,
    renders: Renders,
}

/// The gate tasks explored once with the initial model (Open without preconditions), and the
/// grammar's feature candidates proposed on the data.
fn world() -> World {
    let env = Gates::new(2);
    let initial = initial_domain(&env).unwrap();
    let mut pool = Pool::new(env.types(), &given_predicates(&initial, &env.types()).unwrap());
    let hlas = initial_hlas(&initial, &pool).unwrap();
    let tasks = env.tasks(Split::Train, 6, 1).unwrap();
    let mut data = Dataset::new(tasks.iter().map(|t| t.goal.clone()).collect());
    let mut truths = Truths::new();
    let mut renders = Renders::default();
    let given: Vec<CandId> = vec![0];
    let (domain, to_model) = model_domain(&pool, &given, &hlas).unwrap();
    let mut abstract_init = |d: &mut Dataset, s: u32| {
        truths
            .update(&TruthContext { pool: &pool, data: d, env: &env, perception: &perception(), programs: None }, None);
        let atoms: Vec<GroundAtom> = truths
            .state_atoms(&given, s)
            .into_iter()
            .filter_map(|a| to_model(a.pred).map(|q| GroundAtom { pred: q, args: a.args }))
            .collect();
        Ok(AbstractState::from_atoms(atoms))
    };
    let cfg = ExploreConfig::default();
    let model = ExploreModel { domain: &domain, relaxed: None, abstract_init: &mut abstract_init, novel: false };
    explore(&env, &tasks, model, &mut data, &mut renders, &cfg, |_| {}).unwrap();
    let config = GrammarConfig { vocabulary: false, derived_rules: false, ..GrammarConfig::default() };
    let p = perception();
    let input = RoundInput {
        data: &data,
        env: &env,
        perception: &p,
        programs: None,
        given: &given,
        selection: &given,
        classified: &[],
        iteration: 1,
        strategy: Strategy::Discrimination,
    };
    GrammarProposer::new(config).propose(&mut pool, &mut truths, &input);
    truths
        .update(&TruthContext { pool: &pool, data: &data, env: &env, perception: &perception(), programs: None }, None);
    World { env, tasks, pool, truths, data, renders }
}

impl World {
    /// A gate candidate true of exactly the gates whose `locked` feature is `locked`.
    fn lock_candidate(&self, locked: bool) -> CandId {
        eligible(&self.pool, &self.truths, &self.data)
            .into_iter()
            .find(|&c| {
                self.pool.get(c).params.len() == 1
                    && (0..self.data.num_states() as u32).all(|s| {
                        let st = self.data.state(s);
                        let want: Vec<ObjectId> =
                            gates(st).into_iter().filter(|&g| is_locked(st, g) == locked).collect();
                        let got: Vec<ObjectId> = self.truths.atoms(c, s).iter().map(|a| a.args.get(0)).collect();
                        got == want
                    })
            })
            .expect("the grammar proposes the lock threshold")
    }

    /// The state a probe runs in, reached again by replaying its prefix.
    fn probe_state(&mut self, p: &Probe) -> State {
        let init = initial_state(&self.env, &mut self.renders, &self.tasks[p.task]).unwrap();
        let run = run_plan(&self.env, &mut self.renders, &init, &p.prefix, &[]).unwrap();
        assert!(run.failed_at.is_none(), "the prefix replays");
        run.states.last().unwrap().clone()
    }
}

fn gates(st: &State) -> Vec<ObjectId> {
    st.objects.iter().filter(|(_, o)| st.types.name(o.ty) == "gate").map(|(id, _)| id).collect()
}

fn is_locked(st: &State, g: ObjectId) -> bool {
    st.get(g, "locked").unwrap() > 0.5
}

fn is_open(st: &State, g: ObjectId) -> bool {
    st.get(g, "open").unwrap() > 0.5
}

/// Open(robot, gate) adding IsOpen(gate), with preconditions `pre` (atoms over the gate).
fn open_hla(pre: &[CandId]) -> LearnedHla {
    let gate = |c: CandId| LAtom { pred: Pool::pred_id(c), args: vec![1].into() };
    let env = Gates::new(1);
    let types = env.types();
    LearnedHla {
        skill: "Open".into(),
        params: vec![types.get("robot").unwrap(), types.get("gate").unwrap()],
        skill_args: vec![0, 1],
        pre: pre.iter().map(|&c| gate(c)).collect(),
        add: vec![LAtom { pred: PredicateId(0), args: vec![1].into() }],
        del: vec![],
    }
}

fn probes_of(planned: Vec<Planned>) -> Vec<Probe> {
    assert!(planned.iter().all(|p| p.hla == 0), "every probe tests the first HLA's dropped atom");
    planned.into_iter().map(|p| p.probe).collect()
}

/// The intersection HLA Open with precondition `c(gate)`, whose positives saw the gate closed
/// and `c` true (so the context of a positive is `c(gate)` alone).
fn intersected(c: CandId) -> Intersected {
    Intersected {
        hla: open_hla(&[c]),
        contexts: vec![vec![LAtom { pred: Pool::pred_id(c), args: vec![1].into() }]],
        segments: 1,
    }
}

#[test]
fn a_needed_precondition_probed_fails_and_is_recorded_as_a_failure() {
    let mut w = world();
    let unlocked = w.lock_candidate(false);
    let set = vec![0, unlocked];
    let (transitions, failures) = (w.data.num_transitions(), w.data.num_failures());
    let probes = {
        let mut abs = Abstracted::new(&w.truths, &set);
        probes_of(plan_probes(&w.data, &mut abs, &[open_hla(&[])], &[intersected(unlocked)], 3))
    };
    assert!(!probes.is_empty(), "exploration reached states with a closed, locked gate Open was not tried on");
    for p in &probes {
        let st = w.probe_state(p);
        let g = p.skill.args[1];
        assert!(is_locked(&st, g) && !is_open(&st, g), "only the dropped atom differs from a positive: {p:?}");
        let s = w.data.lookup(&st).expect("a recorded state");
        assert!(!w.data.failures().any(|f| f.state == s && f.skill == p.skill), "not tried before");
    }
    let out = run_probes(&w.env, &w.tasks, &probes, &mut w.data, &mut w.renders, false).unwrap();
    assert_eq!(out.failed, probes.len(), "Open fails on a locked gate");
    assert!(out.results.iter().all(|r| *r == ProbeResult::Failed) && out.results.len() == probes.len());
    assert_eq!(w.data.num_failures(), failures + probes.len());
    assert_eq!(w.data.num_transitions(), transitions, "the replayed prefixes were recorded already");
    let interactions: usize = probes.iter().map(|p| p.prefix.len() + 1).sum();
    assert_eq!(out.interactions, interactions);
    w.truths.update(
        &TruthContext { pool: &w.pool, data: &w.data, env: &w.env, perception: &perception(), programs: None },
        None,
    );
    let again = {
        let mut abs = Abstracted::new(&w.truths, &set);
        probes_of(plan_probes(&w.data, &mut abs, &[open_hla(&[])], &[intersected(unlocked)], 3))
    };
    assert!(again.iter().all(|p| !probes.contains(p)), "a probe is never repeated");
}

#[test]
fn an_unneeded_precondition_probed_succeeds_and_is_recorded_as_a_positive() {
    let mut w = world();
    let locked = w.lock_candidate(true);
    let set = vec![0, locked];
    let transitions = w.data.num_transitions();
    let probes = {
        let mut abs = Abstracted::new(&w.truths, &set);
        probes_of(plan_probes(&w.data, &mut abs, &[open_hla(&[])], &[intersected(locked)], 2))
    };
    assert!(!probes.is_empty() && probes.len() <= 2);
    for p in &probes {
        let st = w.probe_state(p);
        assert!(!is_locked(&st, p.skill.args[1]) && !is_open(&st, p.skill.args[1]), "{p:?}");
    }
    let out = run_probes(&w.env, &w.tasks, &probes, &mut w.data, &mut w.renders, false).unwrap();
    assert_eq!(out.failed, 0, "Open succeeds on an unlocked gate");
    assert_eq!(out.results, vec![ProbeResult::Succeeded; probes.len()]);
    assert_eq!(w.data.num_transitions(), transitions + probes.len(), "each probe is a new positive");
}

#[test]
fn nothing_dropped_or_an_accepting_sibling_means_no_probe() {
    let w = world();
    let unlocked = w.lock_candidate(false);
    let mut abs = Abstracted::new(&w.truths, &[0, unlocked]);
    let kept = plan_probes(&w.data, &mut abs, &[open_hla(&[unlocked])], &[intersected(unlocked)], 5);
    assert!(kept.is_empty(), "the final HLA kept every precondition");
    // A sibling HLA of Open that needs nothing explains any outcome: nothing to learn.
    let sibling = Intersected { hla: open_hla(&[]), contexts: vec![vec![]], segments: 1 };
    let explained =
        plan_probes(&w.data, &mut abs, &[open_hla(&[]), open_hla(&[])], &[intersected(unlocked), sibling], 5);
    assert!(explained.is_empty(), "{explained:?}");
    assert!(plan_probes(&w.data, &mut abs, &[open_hla(&[])], &[intersected(unlocked)], 0).is_empty());
}
