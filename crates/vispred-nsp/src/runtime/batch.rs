//! Running a batch of jobs (program, object tuple) on one state, in this process and on the
//! current thread: the in-process engine and the worker both use this.

use std::collections::HashMap;

use vispred_core::State;

use super::call::call;
use crate::api::ctx::{BatchEnv, Compiled};
use crate::base::{CallOutcome, Job};
use crate::error::{Fault, LoadError};
use crate::limits::Limits;
use crate::query::Answers;

/// A program of the batch by name, compiled or with the reason it did not load.
pub(crate) type Prepared<'a> = (&'a str, Result<&'a Compiled, &'a LoadError>);

/// Evaluates `jobs` in order, handing each outcome to `emit` as soon as it is known.
pub(crate) fn run_jobs(
    state: &State,
    programs: &[Prepared<'_>],
    jobs: &[Job],
    answers: &Answers,
    limits: &Limits,
    mut emit: impl FnMut(usize, CallOutcome),
) {
    let by_name = programs.iter().map(|(n, r)| (*n, r.map_err(|e| e.to_string()))).collect::<HashMap<_, _>>();
    let env = BatchEnv::new(state, answers, by_name, limits);
    for (i, job) in jobs.iter().enumerate() {
        let outcome = match programs.get(job.program) {
            None => CallOutcome::Failed(Fault::Runtime {
                message: format!("job names program {}, which is not in the batch", job.program),
            }),
            Some((_, Err(e))) => CallOutcome::Failed(Fault::Load(Box::new((*e).clone()))),
            Some((_, Ok(c))) => match check_job(c, job, state) {
                Ok(args) => call(c, &args, &env),
                Err(message) => CallOutcome::Failed(Fault::Runtime { message }),
            },
        };
        emit(i, outcome);
    }
}

/// The job's objects, if they exist in the state and fit the predicate's parameter types.
fn check_job(c: &Compiled, job: &Job, state: &State) -> Result<Vec<vispred_core::ObjectId>, String> {
    let p = &c.program;
    let args = job.args.to_vec();
    if args.len() != p.arity() {
        return Err(format!("{} takes {} object(s); the job has {}", p.signature(), p.arity(), args.len()));
    }
    for (o, param) in args.iter().zip(&p.params) {
        if o.index() >= state.objects.len() {
            return Err(format!("object #{} does not exist in this state", o.0));
        }
        let ty = state.objects.object(*o).ty;
        if !state.types.is_subtype(ty, param.ty) {
            return Err(format!(
                "{}: {} does not have type {}",
                p.signature(),
                state.objects.name(*o),
                state.types.name(param.ty)
            ));
        }
    }
    Ok(args)
}
