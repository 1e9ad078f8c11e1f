//! `vispred predicate eval`: one perception program on a task's initial state.

use std::sync::Arc;

use vispred_nsp::{Limits, NspProgram};

use super::setup::{backend, env_and_task, open_cache, perceiver};
use crate::cli::PredicateCommand;
use crate::exit::Exit;

pub fn run(cmd: &PredicateCommand) -> Result<u8, Exit> {
    let PredicateCommand::Eval { program, task, perception } = cmd;
    let (env, t) = env_and_task(task)?;
    if perception.perception == "truth" {
        return Err(Exit::input("--perception truth runs no programs; use sim, replay or vlm"));
    }
    let types = env.types();
    let prog = NspProgram::from_file(program, &types, &Limits::default()).map_err(Exit::error)?;
    let cache = open_cache()?;
    let (_, run) = super::setup::settings(&task.set)?;
    let (backend, _) = backend(perception, &run, (env.name(), &super::setup::sim_judge(&env)), task.seed, &cache)?;
    // A program given on the command line is untrusted: it runs in a sandboxed worker.
    let (p, table) =
        perceiver(env.as_ref(), vec![Arc::new(prog)], backend, cache, perception.max_per_request as usize, false)?;
    let state = env.observe(&t.init).map_err(Exit::error)?;
    let a = p.abstract_state(&state).map_err(Exit::error)?;
    print!("{}", vispred_perception::format_abstraction(&a, &table, &state, &p.backend().describe()));
    Ok(if a.errors().is_empty() { 0 } else { 1 })
}
