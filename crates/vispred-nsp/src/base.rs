//! The bottom layer: what one evaluation is ([`Job`]) and how it ended ([`CallOutcome`]), and
//! the big-stack thread that parsing and calls run on. It uses no other layer of the crate, so
//! every layer — the program loader, the state API, the runtime, the engines and the worker —
//! can share it.

use std::any::Any;

use serde::{Deserialize, Serialize};
use vispred_core::Args;

use crate::error::Fault;
use crate::query::AssertionQuery;

/// One evaluation to make: `programs[program]` on `args`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Job {
    pub program: usize,
    pub args: Args,
}

/// How one evaluation ended.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CallOutcome {
    Value(bool),
    /// It reached an assertion whose answer is not known yet, and stopped there.
    Pending(AssertionQuery),
    Failed(Fault),
}

/// Why [`on_big_stack`] has no result.
#[derive(Debug, thiserror::Error)]
pub(crate) enum ThreadError {
    #[error("cannot start the evaluation thread")]
    Spawn(#[source] std::io::Error),
    /// The code panicked, with this message.
    #[error("{0}")]
    Panic(String),
}

/// Runs `f` on a new thread with a `stack_bytes` native stack; a panic becomes an `Err`.
pub(crate) fn on_big_stack<R: Send>(stack_bytes: usize, f: impl FnOnce() -> R + Send) -> Result<R, ThreadError> {
    std::thread::scope(|s| {
        let handle = std::thread::Builder::new()
            .name("nsp-eval".into())
            .stack_size(stack_bytes)
            .spawn_scoped(s, f)
            .map_err(ThreadError::Spawn)?;
        handle.join().map_err(|p| ThreadError::Panic(panic_message(p)))
    })
}

/// The message a panic carried, if it was a string.
pub(crate) fn panic_message(p: Box<dyn Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_result_comes_back_from_the_big_stack() {
        let data = [1, 2, 3];
        assert_eq!(on_big_stack(8 << 20, || data.iter().sum::<i32>()).unwrap(), 6);
    }

    #[test]
    fn a_deep_recursion_fits_on_the_big_stack() {
        // About 4 KiB of frame per level, 4000 levels: more than a default 2 MiB thread has.
        fn depth(n: u32) -> u32 {
            let pad = std::hint::black_box([0u8; 4096]);
            if n == 0 { u32::from(pad[0]) } else { 1 + depth(n - 1) }
        }
        assert_eq!(on_big_stack(64 << 20, || depth(4000)).unwrap(), 4000);
    }

    #[test]
    fn a_panic_is_an_error_with_its_message() {
        let e = on_big_stack(8 << 20, || -> u32 { panic!("limit {} hit", 7) }).unwrap_err();
        assert!(matches!(&e, ThreadError::Panic(m) if m == "limit 7 hit"), "{e:?}");
        let e = on_big_stack(8 << 20, || -> u32 { std::panic::panic_any(42u8) }).unwrap_err();
        assert_eq!(e.to_string(), "(no message)");
    }
}
