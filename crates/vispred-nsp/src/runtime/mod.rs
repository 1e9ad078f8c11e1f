//! Running programs in this process: compiling them, calling `holds` under the limits, and
//! doing so on a thread whose stack is big enough for the parser and deep call stacks.

pub(crate) mod batch;
pub(crate) mod call;
pub(crate) mod compile;
pub(crate) mod ctx;

/// Runs `f` on a new thread with a `stack_bytes` native stack; a panic becomes an `Err`.
pub(crate) fn on_big_stack<R: Send>(stack_bytes: usize, f: impl FnOnce() -> R + Send) -> Result<R, String> {
    std::thread::scope(|s| {
        let handle = std::thread::Builder::new()
            .name("nsp-eval".into())
            .stack_size(stack_bytes)
            .spawn_scoped(s, f)
            .map_err(|e| format!("cannot start the evaluation thread: {e}"))?;
        handle.join().map_err(call::panic_message)
    })
}
