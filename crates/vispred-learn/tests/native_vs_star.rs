//! The grammar's primitives are evaluated natively during learning; the model keeps them as
//! `.star` programs. On rendered states of a real environment (explored through the
//! learner's view), both must give the same truth values, candidate by candidate, and the
//! same candidates must be invalid.

use std::sync::Arc;

use vispred_core::{Environment, GroundSkill, Judge, JudgeError, SkillOutcome, Split, State, VisualQuery};
use vispred_learn::candidate::{Candidate, Pool, Template};
use vispred_learn::data::Dataset;
use vispred_learn::explore::{Renders, initial_state};
use vispred_learn::initial::{given_predicates, initial_domain};
use vispred_learn::propose::primitive::{PrimitiveCaps, from_features, vocabulary};
use vispred_learn::truth::{Perception, TruthContext, Truths};
use vispred_nsp::{Limits, LocalEngine, NspSet};
use vispred_perception::{Perceiver, PerceiverConfig, SimBackend, SimConfig};
use vispred_sim::{EnvConfig, LearnerView, SimEnvironment, make_env, reveal};

struct EnvJudge(Arc<dyn SimEnvironment>);

impl Judge for EnvJudge {
    fn judge(&self, state: &State, query: &VisualQuery) -> Result<bool, JudgeError> {
        self.0.judge().expect("simulated environments judge").judge(reveal(state).unwrap_or(state), query)
    }
}

/// Rendered states: each task's start and the states a few skills reach from it.
fn states(env: &dyn Environment, n_tasks: usize) -> Dataset {
    let tasks = env.tasks(Split::Train, n_tasks, 1).unwrap();
    let mut data = Dataset::new(tasks.iter().map(|t| t.goal.clone()).collect());
    let mut renders = Renders::default();
    for task in &tasks {
        let init = initial_state(env, &mut renders, task).unwrap();
        data.add_state(&init);
        let mut cur = init.clone();
        for step in 0..6 {
            let skill = &env.skills()[step % env.skills().len()];
            let args: Option<Vec<_>> = skill
                .params
                .iter()
                .enumerate()
                .map(|(i, &t)| {
                    let objs = cur.objects.of_type(&cur.types, t);
                    objs.get((step + i) % objs.len().max(1)).copied()
                })
                .collect();
            let Some(args) = args else { continue };
            if let SkillOutcome::Success(next) =
                env.execute(&cur, &GroundSkill::new(skill.name.clone(), &args)).unwrap()
            {
                cur = renders.observe(env, &next).unwrap();
                data.add_state(&cur);
            }
        }
    }
    data
}

fn compare(name: &str) {
    let sim: Arc<dyn SimEnvironment> = Arc::from(make_env(name, &EnvConfig::new()).unwrap());
    let view = LearnerView::new(sim.clone());
    let data = states(&view, 3);
    let types = view.types();
    let given = given_predicates(&initial_domain(&view).unwrap(), &types).unwrap();
    let backend = Arc::new(SimBackend::new(name, Arc::new(EnvJudge(sim.clone())), SimConfig::default()).unwrap());
    let perception = Perception { backend: backend.clone(), cache: None, max_per_request: 10, unsure_below: 0.0 };
    let mut cands = vocabulary(&types, 1);
    cands.extend(from_features(&types, &data, &PrimitiveCaps::default(), 1));
    // Natively.
    let mut native = Pool::new(types.clone(), &given);
    let mut ids = Vec::new();
    for c in &cands {
        ids.push(native.add(c.clone()).unwrap());
    }
    let mut nt = Truths::new();
    nt.update(&TruthContext { pool: &native, data: &data, env: &view, perception: &perception, programs: None }, None);
    // As programs, in the NSP runtime, asking the same backend.
    let mut star = Pool::new(types.clone(), &given);
    for c in &cands {
        let source = c.star_source(&types).expect("grammar primitives have programs");
        star.add(Candidate { template: Template::Program { source }, ..c.clone() }).unwrap();
    }
    let engine = Box::new(LocalEngine::new(Limits::default()).unwrap());
    let runner = Perceiver::new(NspSet::new(types.clone()), engine, backend, None, PerceiverConfig::default()).unwrap();
    let mut st = Truths::new();
    st.update(
        &TruthContext { pool: &star, data: &data, env: &view, perception: &perception, programs: Some(&runner) },
        None,
    );
    let (mut valid, mut true_atoms) = (0, 0);
    for (&id, c) in ids.iter().zip(&cands) {
        assert_eq!(
            nt.is_valid(id),
            st.is_valid(id),
            "{name}: {} valid natively {} / as a program {} ({:?} / {:?})",
            c.name,
            nt.is_valid(id),
            st.is_valid(id),
            nt.invalid_reason(id),
            st.invalid_reason(id)
        );
        if !nt.is_valid(id) {
            continue;
        }
        valid += 1;
        for s in 0..data.num_states() as u32 {
            assert_eq!(nt.atoms(id, s), st.atoms(id, s), "{name}: {} in state {s}", c.name);
            true_atoms += nt.atoms(id, s).len();
        }
    }
    assert!(valid > 20 && true_atoms > 100, "{name}: {valid} valid candidates, {true_atoms} true atoms");
}

#[test]
fn cover_grammar_programs_agree_with_native_evaluation() {
    compare("cover");
}

#[test]
fn blocks_grammar_programs_agree_with_native_evaluation() {
    compare("blocks");
}

#[test]
fn coffee_grammar_programs_agree_with_native_evaluation() {
    compare("coffee");
}

#[test]
fn cover_heavy_and_balance_grammar_programs_agree_with_native_evaluation() {
    compare("cover-heavy");
    compare("balance");
}
