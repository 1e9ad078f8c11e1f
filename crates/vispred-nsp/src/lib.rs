//! The Starlark runtime for primitive neuro-symbolic predicates (NSPs): one job — turn
//! predicate programs and a state into truth values, safely.
//!
//! * [`NspProgram`]: a `.star` file (a header `Name(?x: type, ...) — meaning` and
//!   `def holds(state, objects)`) parsed, normalised from VLM-style Python ([`normalise`]) and
//!   checked, without running it;
//! * the state API programs call (`state.get`, `state.get_objects`, `state.crop_to_objects`,
//!   `state.evaluate_simple_assertion`, `obj.name` / `.id_name` / `.type`, `math`, `sum`,
//!   `round`, `pow`), with hidden features refused;
//! * [`Engine`]s that evaluate batches of (program, object tuple) jobs under [`Limits`]:
//!   [`LocalEngine`] in process for trusted programs, [`worker::WorkerPool`] in rlimited child
//!   processes for untrusted ones (the child runs [`worker::serve_stdio`]);
//! * [`Session`]: deferred, batched assertions — programs stop at unanswered assertions, the
//!   caller answers the recorded [`AssertionQuery`]s, programs re-run; negations come last.
//!
//! Who answers assertions (a VLM, a simulator, a cache) is not this crate's business: it
//! returns queries and accepts answers.
//!
//! # Layers
//!
//! The top-level modules form layers; a module uses only modules in layers below it, so the
//! module graph has no cycle (`tests/layering.rs` checks it):
//!
//! 1. `header`, `limits`, `query`: the data a program and a call are made of;
//! 2. `error` (its faults), `normalise` and `precheck` (source text before it is parsed);
//! 3. `base`: the call types ([`Job`], [`CallOutcome`]) and the big-stack thread;
//! 4. `program` (loading and the Starlark dialect), `set` (a predicate set of programs);
//! 5. `api`: the values and native functions programs call, and the call context they read;
//! 6. `runtime`: compiling programs and running a batch of jobs in this thread;
//! 7. `engine`: [`Engine`] and [`LocalEngine`];
//! 8. `worker` (the sandboxed engine and its child process) and `session` (deferred
//!    assertions over any engine).

pub mod engine;
pub mod error;
pub mod header;
pub mod limits;
pub mod normalise;
pub mod program;
pub mod query;
pub mod session;
pub mod set;
pub mod worker;

mod api;
mod base;
mod precheck;
mod runtime;

pub use api::PreludeError;
pub use api::state::{CropError, DEFAULT_MARGIN, crop_box};
pub use engine::{CallOutcome, Engine, EngineError, Job, LocalEngine};
pub use error::{CallError, Fault, LoadError, LoadErrorKind, SourceProblem};
pub use limits::{Limits, LimitsError};
pub use program::{NspProgram, Param};
pub use query::{Answer, Answers, AssertionQuery, QueryKey};
pub use session::{Evaluation, QueryRecord, Session, SessionConfig, SessionError, tuples};
pub use set::{EntryKind, NspSet, SetEntry, SetError};
