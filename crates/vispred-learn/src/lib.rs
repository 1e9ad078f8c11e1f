//! Running and learning abstract world models in environments. Running: the execution loop
//! ([`execute::run_task`]) abstracts a task's initial state with a model, streams plans,
//! executes their skills open-loop and checks the goal on the true state (or, with
//! `ExecMode::ClosedLoop`, runs one monitored episode that replans: [`closed_loop`]); [`eval`]
//! does it over a task set. Learning: online invention ([`invent::Invention`], paper Alg. 1) —
//! exploration, the grammar proposer, predicate selection, HLA learning and probing of
//! dropped preconditions — and the ViLa baseline ([`vila`]). Environments are seen only
//! through `vispred_core::Environment`.

pub mod abstraction;
pub mod blockers;
pub mod candidate;
pub mod closed_loop;
pub mod data;
pub mod error;
pub mod eval;
pub mod execute;
pub mod explore;
pub mod hla;
pub mod initial;
pub mod invent;
pub mod maple;
pub mod model;
pub mod operators;
pub mod probe;
pub mod problem;
pub mod propose;
pub mod select;
#[cfg(test)]
mod testkit;
pub mod trace;
pub mod truth;
pub mod vila;
pub mod walk;
pub mod watch;

pub use abstraction::{ClassifyError, GivenClassifier, ModelAbstractor, ModelClassifier, ProgramClassifier};
pub use error::LearnError;
pub use eval::{EvalReport, TaskRecord, evaluate};
pub use execute::{Abstractor, ExecConfig, ExecMode, PlanAttempt, TaskOutcome, run_task};
