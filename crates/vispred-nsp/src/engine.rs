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
