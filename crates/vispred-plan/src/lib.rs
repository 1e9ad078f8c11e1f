//! The planner of vispred: from a lifted model (a [`vispred_core::Domain`] and
//! [`vispred_core::Problem`], read from PDDL or learned) to plans.
//!
//! The pipeline follows Fast Downward's translate/search split:
//! [`ground()`] normalises the model (FD-style axioms for complex conditions), grounds it by
//! relaxed reachability and yields a [`GroundTask`] over dense fact ids; a [`search::Space`]
//! evaluates axioms stratum by stratum on bitset states; [`heuristic`]s (blind, goal-count,
//! hmax, hadd, hFF, LM-cut) guide [`search::search`] (lazy or eager GBFS with preferred
//! operators, A*), and [`search::PlanStream`] yields distinct plans cheapest first.
//! [`pddl`] reads and writes PDDL; [`validate`] checks a plan against the lifted model,
//! independently of the grounder.

pub mod axioms;
pub mod error;
pub mod ground;
pub mod heuristic;
pub mod limits;
pub mod pddl;
pub mod plan;
pub mod search;
pub mod state;
pub mod task;
pub mod validate;

#[cfg(test)]
mod testutil;

pub use error::{Phase, PlanError, UnknownName};
pub use ground::{GroundConfig, ground, ground_with, ground_with_limits};
pub use heuristic::HeuristicKind;
pub use limits::Budget;
pub use search::{Limits, Outcome, Plan, PlanStream, SearchKind, Space, Stats, StreamItem};
pub use task::GroundTask;
