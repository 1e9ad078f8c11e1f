//! Perception for vispred: one job — answer the assertions perception programs ask about a
//! state, and use those answers to abstract states.
//!
//! * [`Backend`]: who answers a batch ([`AssertionRequest`]: ≤ N assertions about one state,
//!   with the previous action, previous image and previous truth values as context);
//! * [`SimBackend`]: simulated perception — a generic parser over the visual vocabulary of
//!   [`vispred_core::vocab`], answered by an environment's [`vispred_core::Judge`], with
//!   seeded, order-independent answer flips; [`ReplayBackend`]: answers only from the cache;
//! * [`Cache`]: the SQLite cache of assertion answers and (for VLM clients) request/response
//!   pairs;
//! * [`Perceiver`]: abstracts a state with a set of NSP programs, an engine, a backend and the
//!   cache, reporting per-predicate errors; it is a [`vispred_core::Classifier`].

pub mod abstraction;
pub mod cache;
pub mod error;
#[cfg(test)]
mod fuzz;
pub mod perceiver;
pub mod replay;
pub mod report;
pub mod request;
pub mod sim;
pub mod vlm;

pub use cache::{
    AssertionKey, AssertionRow, Cache, CacheError, CachedAnswer, CachedResponse, ResponseKey, SCHEMA_VERSION,
};
pub use error::PerceptionError;
pub use perceiver::{Abstraction, AnswerSource, AnsweredAssertion, Perceiver, PerceiverConfig, WIDEN_PER_VIEW, widen};
pub use replay::ReplayBackend;
pub use report::format_abstraction;
pub use request::{Assertion, AssertionRequest, Backend, BackendError, Judged, union};
pub use sim::{AssertionParser, ParseError, PerceptionProfile, ProfileError, SimBackend, SimConfig, Unseen};
