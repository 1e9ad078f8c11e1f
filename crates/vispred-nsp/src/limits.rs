//! The sandbox limits applied to every evaluation, in-process and inside the worker.

use serde::{Deserialize, Serialize};

/// The most call-stack frames a program may use. Each Starlark frame costs native stack, and
/// evaluation runs on a thread whose stack is sized for this many.
pub const MAX_CALLSTACK: u32 = 1000;

/// Per-evaluation limits. One evaluation is one predicate on one object tuple (or one run of a
/// file's top-level code when it is loaded).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Limits {
    /// Function calls plus loop iterations (Starlark checks every 1000).
    pub max_ticks: u64,
    /// The Starlark heap, checked at the same points as ticks.
    pub max_heap_bytes: u64,
    /// Call-stack depth, at most [`MAX_CALLSTACK`].
    pub max_callstack: u32,
    /// Wall-clock deadline of one evaluation, enforced cooperatively at tick checkpoints. A
    /// program stuck inside one native operation is only stopped by the worker's kill.
    pub deadline_ms: u64,
    /// Source size, checked before parsing.
    pub max_source_bytes: usize,
    /// Bracket nesting and runs of prefix operators, checked before parsing (deep nesting
    /// overflows the parser's native stack).
    pub max_nesting: usize,
    /// Length of one assertion text.
    pub max_assertion_chars: usize,
    /// Native stack of the thread that parses and evaluates.
    pub stack_bytes: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_ticks: 1_000_000,
            max_heap_bytes: 64 << 20,
            max_callstack: 200,
            deadline_ms: 500,
            max_source_bytes: 32 << 10,
            max_nesting: 64,
            max_assertion_chars: 1000,
            stack_bytes: 64 << 20,
        }
    }
}

/// Why a set of [`Limits`] cannot be used.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LimitsError {
    /// A limit of 0 would stop every evaluation before it starts.
    #[error("limit `{name}` must be positive")]
    NotPositive { name: &'static str },
    #[error("max_callstack is {got}; at most {MAX_CALLSTACK} is allowed")]
    CallStackTooDeep { got: u32 },
    #[error("stack_bytes is {got}; at least 8 MiB is needed")]
    StackTooSmall { got: usize },
}

impl Limits {
    /// Checks that every limit is set and within what the runtime can honour.
    pub fn validate(&self) -> Result<(), LimitsError> {
        let zero = [
            ("max_ticks", self.max_ticks == 0),
            ("max_heap_bytes", self.max_heap_bytes == 0),
            ("max_callstack", self.max_callstack == 0),
            ("deadline_ms", self.deadline_ms == 0),
            ("max_source_bytes", self.max_source_bytes == 0),
            ("max_nesting", self.max_nesting == 0),
            ("max_assertion_chars", self.max_assertion_chars == 0),
        ];
        if let Some((name, _)) = zero.iter().find(|(_, z)| *z) {
            return Err(LimitsError::NotPositive { name });
        }
        if self.max_callstack > MAX_CALLSTACK {
            return Err(LimitsError::CallStackTooDeep { got: self.max_callstack });
        }
        if self.stack_bytes < 8 << 20 {
            return Err(LimitsError::StackTooSmall { got: self.stack_bytes });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_usable() {
        assert_eq!(Limits::default().validate(), Ok(()));
    }

    #[test]
    fn a_zero_limit_is_named() {
        let limits = Limits { deadline_ms: 0, ..Limits::default() };
        assert_eq!(limits.validate(), Err(LimitsError::NotPositive { name: "deadline_ms" }));
        let limits = Limits { max_assertion_chars: 0, ..Limits::default() };
        assert_eq!(limits.validate(), Err(LimitsError::NotPositive { name: "max_assertion_chars" }));
    }

    #[test]
    fn the_call_stack_and_native_stack_have_bounds() {
        let deep = Limits { max_callstack: MAX_CALLSTACK + 1, ..Limits::default() };
        assert_eq!(deep.validate(), Err(LimitsError::CallStackTooDeep { got: MAX_CALLSTACK + 1 }));
        assert_eq!(Limits { max_callstack: MAX_CALLSTACK, ..Limits::default() }.validate(), Ok(()));
        let small = Limits { stack_bytes: (8 << 20) - 1, ..Limits::default() };
        assert_eq!(small.validate(), Err(LimitsError::StackTooSmall { got: (8 << 20) - 1 }));
        assert_eq!(Limits { stack_bytes: 8 << 20, ..Limits::default() }.validate(), Ok(()));
    }
}
