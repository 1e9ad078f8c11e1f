//! Errors of the planner crate.

use std::fmt;

use vispred_core::{CoreError, SyntaxError};

use crate::limits::Bytes;

#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("{0}")]
    Syntax(#[from] SyntaxError),
    #[error("{0}")]
    Core(#[from] CoreError),
    #[error("unsupported: {0}")]
    Unsupported(String),
    #[error("{0}")]
    Invalid(String),
    /// The deadline of a [`crate::limits::Budget`] passed (Fast Downward's exit code 23).
    #[error("time limit reached while {phase}")]
    Timeout { phase: Phase },
    /// The process's resident memory passed a [`crate::limits::Budget`]'s (Fast Downward's
    /// exit code 22).
    #[error("memory limit of {} reached while {phase} ({} resident)", Bytes(*.limit), Bytes(*.used))]
    OutOfMemory { phase: Phase, limit: u64, used: u64 },
}

/// A search or heuristic name that is not one of the planner's.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {kind} `{name}` (expected one of: {expected})")]
pub struct UnknownName {
    /// What was named: `search` or `heuristic`.
    pub kind: &'static str,
    pub name: String,
    /// The names accepted, comma-separated.
    pub expected: &'static str,
}

/// Where a limit was hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Grounding,
    Search,
}

impl fmt::Display for Phase {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Phase::Grounding => "grounding",
            Phase::Search => "searching",
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::{HeuristicKind, SearchKind, UnknownName};

    #[test]
    fn unknown_search_and_heuristic_names_list_the_known_ones() {
        let e = "dfs".parse::<SearchKind>().unwrap_err();
        assert_eq!(e, UnknownName { kind: "search", name: "dfs".into(), expected: SearchKind::NAMES });
        assert_eq!(e.to_string(), format!("unknown search `dfs` (expected one of: {})", SearchKind::NAMES));
        let e = "hcea".parse::<HeuristicKind>().unwrap_err();
        assert_eq!(e.to_string(), format!("unknown heuristic `hcea` (expected one of: {})", HeuristicKind::NAMES));
        assert_eq!("A*".parse::<SearchKind>(), Ok(SearchKind::Astar));
    }
}
