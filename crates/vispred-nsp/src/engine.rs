//! Engines evaluate batches of jobs — a program and an object tuple — on one state. The
//! [`LocalEngine`] runs them in this process (for trusted, hand-written programs); the
//! [`WorkerPool`](crate::worker::WorkerPool) runs them in sandboxed child processes (for
//! programs a model proposed). Both apply the same [`Limits`].

use std::collections::HashMap;
use std::sync::Arc;

use vispred_core::State;
use vispred_core::error::chain;

use crate::api::ctx::Compiled;
use crate::api::{Environment, PreludeError};
use crate::base::on_big_stack;
pub use crate::base::{CallOutcome, Job};
use crate::error::{Fault, LoadError, LoadErrorKind};
use crate::limits::{Limits, LimitsError};
use crate::program::NspProgram;
use crate::query::Answers;
use crate::runtime::batch::{Prepared, run_jobs};
use crate::runtime::compile::compile;

/// Evaluates jobs on a state.
pub trait Engine: Send {
    /// Runs `jobs` on `state`, one outcome per job in order. `programs` is the predicate set:
    /// what jobs index and what `_<Name>_NSP_holds` resolves to. `answers` are the assertion
    /// answers known for this state.
    fn run(&mut self, state: &State, programs: &[Arc<NspProgram>], jobs: &[Job], answers: &Answers)
    -> Vec<CallOutcome>;

    /// Compiles a program (running its top-level code under the limits), to report a program
    /// that cannot load before it is used.
    fn check(&mut self, program: &Arc<NspProgram>) -> Result<(), LoadError>;
}

/// Compiled programs, by program hash, with the failures remembered too.
#[derive(Default)]
pub(crate) struct CompiledStore {
    map: HashMap<[u8; 32], Result<Compiled, LoadError>>,
}

impl CompiledStore {
    pub fn ensure(&mut self, program: &Arc<NspProgram>, env: &Environment, limits: &Limits) {
        self.map.entry(program.hash).or_insert_with(|| compile(program, env, limits));
    }

    pub fn get(&self, program: &NspProgram) -> Option<&Result<Compiled, LoadError>> {
        self.map.get(&program.hash)
    }

    /// The batch's programs in order, for [`run_jobs`]. Each must have been ensured.
    pub fn prepared<'a>(&'a self, programs: &'a [Arc<NspProgram>]) -> Vec<Prepared<'a>> {
        programs
            .iter()
            .map(|p| {
                let r = self.map.get(&p.hash).expect("program compiled before use");
                (p.name.as_str(), r.as_ref())
            })
            .collect()
    }
}

/// Runs programs in this process, on a thread with a large stack. A program that allocates
/// gigabytes in one operation or hangs in a native call can take this process down or stall
/// it: use it only for trusted programs.
pub struct LocalEngine {
    env: Environment,
    limits: Limits,
    compiled: CompiledStore,
}

/// Why an engine cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error(transparent)]
    Limits(#[from] LimitsError),
    #[error(transparent)]
    Prelude(#[from] PreludeError),
}

impl LocalEngine {
    pub fn new(limits: Limits) -> Result<Self, EngineError> {
        limits.validate()?;
        Ok(LocalEngine { env: Environment::new()?, limits, compiled: CompiledStore::default() })
    }

    pub fn limits(&self) -> &Limits {
        &self.limits
    }
}

impl Engine for LocalEngine {
    fn run(
        &mut self,
        state: &State,
        programs: &[Arc<NspProgram>],
        jobs: &[Job],
        answers: &Answers,
    ) -> Vec<CallOutcome> {
        let LocalEngine { env, limits, compiled } = self;
        let env = &*env;
        let limits = &*limits;
        let result = on_big_stack(limits.stack_bytes, move || {
            for p in programs {
                compiled.ensure(p, env, limits);
            }
            let prepared = compiled.prepared(programs);
            let mut out = Vec::with_capacity(jobs.len());
            run_jobs(state, &prepared, jobs, answers, limits, |_, o| out.push(o));
            out
        });
        result.unwrap_or_else(|e| vec![CallOutcome::Failed(Fault::Panic { message: chain(&e) }); jobs.len()])
    }

    fn check(&mut self, program: &Arc<NspProgram>) -> Result<(), LoadError> {
        let LocalEngine { env, limits, compiled } = self;
        let (env, limits) = (&*env, &*limits);
        let result = on_big_stack(limits.stack_bytes, || {
            compiled.ensure(program, env, limits);
            compiled.get(program).map(|r| r.as_ref().map(|_| ()).map_err(Clone::clone))
        });
        match result {
            Ok(Some(r)) => r,
            Ok(None) => Ok(()),
            Err(e) => Err(LoadError::new(
                &program.origin,
                LoadErrorKind::TopLevel(Box::new(Fault::Panic { message: chain(&e) })),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use vispred_core::{Args, BBox, Feature, ObjectId, Objects, Observation, TypeTable};

    use super::*;
    use crate::query::QueryKey;

    fn state() -> State {
        let mut types = TypeTable::new();
        let block = types.add_with_features("block", None, vec![Feature::visible("z")]).unwrap();
        let mut objects = Objects::new();
        objects.add("a", block, 1).unwrap();
        objects.add("b", block, 2).unwrap();
        let mut s = State::from_values(Arc::new(types), Arc::new(objects), vec![vec![0.5], vec![0.0]]).unwrap();
        let bboxes = vec![Some(BBox { left: 0, lower: 0, right: 3, upper: 3 }), None];
        let (rgb, labelled, mask, coverage) = (vec![], vec![], vec![], vec![]);
        s.observation = Some(Arc::new(Observation { width: 8, height: 8, rgb, labelled, mask, bboxes, coverage }));
        s
    }

    fn program(state: &State, source: &str) -> Arc<NspProgram> {
        Arc::new(NspProgram::parse("test.star", source, &state.types, &Limits::default()).unwrap())
    }

    fn job(program: usize, o: u32) -> Job {
        Job { program, args: Args::new(&[ObjectId(o)]) }
    }

    #[test]
    fn bad_limits_make_no_engine() {
        let limits = Limits { max_ticks: 0, ..Limits::default() };
        assert!(matches!(LocalEngine::new(limits), Err(EngineError::Limits(LimitsError::NotPositive { .. }))));
    }

    #[test]
    fn jobs_get_one_outcome_each_in_order() {
        let s = state();
        let lifted = program(
            &s,
            "# Lifted(?b: block) — above the table\ndef holds(state, objects):\n    return state.get(objects[0], 'z') > 0.1\n",
        );
        let mut engine = LocalEngine::new(Limits::default()).unwrap();
        let out = engine.run(&s, &[lifted], &[job(0, 1), job(0, 0), job(1, 0)], &Answers::new());
        assert_eq!(out[..2], [CallOutcome::Value(false), CallOutcome::Value(true)]);
        assert!(
            matches!(&out[2], CallOutcome::Failed(Fault::Runtime { message }) if message.contains("not in the batch"))
        );
    }

    #[test]
    fn an_assertion_waits_for_its_answer() {
        let s = state();
        let red = program(
            &s,
            "# Red(?b: block) — it is red\ndef holds(state, objects):\n    \
             return state.evaluate_simple_assertion('it is red', state.crop_to_objects(objects))\n",
        );
        let mut engine = LocalEngine::new(Limits::default()).unwrap();
        let CallOutcome::Pending(query) =
            engine.run(&s, std::slice::from_ref(&red), &[job(0, 0)], &Answers::new()).remove(0)
        else {
            panic!("expected a pending assertion")
        };
        assert_eq!((query.text.as_str(), query.objects.as_slice()), ("it is red", &[ObjectId(0)][..]));
        let answers: Answers =
            [(QueryKey { text: query.text.clone(), crop: query.crop }, Ok(true))].into_iter().collect();
        assert_eq!(engine.run(&s, &[red], &[job(0, 0)], &answers), [CallOutcome::Value(true)]);
    }

    #[test]
    fn check_reports_a_program_whose_top_level_fails() {
        let s = state();
        let broken =
            program(&s, "# Broken(?b: block) — never loads\nX = 1 // 0\ndef holds(state, objects):\n    return True\n");
        let mut engine = LocalEngine::new(Limits::default()).unwrap();
        let e = engine.check(&broken).unwrap_err();
        assert!(matches!(e.kind, LoadErrorKind::TopLevel(_)), "{e}");
        let out = engine.run(&s, &[broken], &[job(0, 0)], &Answers::new());
        assert!(matches!(&out[0], CallOutcome::Failed(Fault::Load(_))), "{out:?}");
    }
}
