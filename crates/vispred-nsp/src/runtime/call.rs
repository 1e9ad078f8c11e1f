//! One evaluation of `holds(state, objects)` under the limits, and the classification of how it
//! ended: a truth value, a deferred assertion, or a fault naming the limit or error.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use starlark::ErrorKind;
use starlark::environment::Module;
use starlark::eval::Evaluator;
use starlark::values::list::AllocList;
use vispred_core::ObjectId;

use crate::api::ctx::{BatchEnv, CallCtx, Compiled};
use crate::api::state::StateValue;
use crate::api::values::ObjectValue;
use crate::base::{CallOutcome, panic_message};
use crate::error::Fault;
use crate::limits::Limits;

/// `print` output is discarded: programs must not write to the worker's protocol stream, and
/// nobody reads it.
struct Silent;

impl starlark::PrintHandler for Silent {
    fn println(&self, _text: &str) -> starlark::Result<()> {
        Ok(())
    }
}

static SILENT: Silent = Silent;

/// Applies the limits to a fresh evaluator.
pub(crate) fn configure(eval: &mut Evaluator<'_, '_, '_>, limits: &Limits) -> Result<(), Fault> {
    let refused = |e: anyhow::Error| Fault::Runtime { message: e.to_string() };
    eval.set_max_tick_count(limits.max_ticks).map_err(refused)?;
    eval.set_max_heap_size(limits.max_heap_bytes as usize).map_err(refused)?;
    eval.set_max_callstack_size(limits.max_callstack as usize).map_err(refused)?;
    eval.set_print_handler(&SILENT);
    // Polled every 1000 ticks: a clock read there is cheaper than a watchdog thread per call.
    let deadline = Instant::now() + Duration::from_millis(limits.deadline_ms);
    eval.set_check_cancelled(Box::new(move || Instant::now() >= deadline));
    Ok(())
}

/// Which limit or error a Starlark error reports. Starlark's limit errors are private types,
/// so their messages are matched.
pub(crate) fn fault_of(err: starlark::Error, limits: &Limits) -> Fault {
    if matches!(err.kind(), ErrorKind::StackOverflow(_)) {
        return Fault::CallStackLimit { limit: u64::from(limits.max_callstack) };
    }
    let plain = err.without_diagnostic().to_string();
    if plain.contains("Execution duration limit of") {
        Fault::TickLimit { limit: limits.max_ticks }
    } else if plain.contains("Heap memory limit of") {
        Fault::HeapLimit { limit: limits.max_heap_bytes }
    } else if plain.contains("Evaluation cancelled") {
        Fault::Deadline { limit_ms: limits.deadline_ms }
    } else if plain.contains("Starlark call stack overflow") {
        Fault::CallStackLimit { limit: u64::from(limits.max_callstack) }
    } else {
        Fault::Runtime { message: truncate(err.to_string(), 4000) }
    }
}

fn truncate(mut s: String, max: usize) -> String {
    if s.len() > max {
        let cut = (0..=max).rev().find(|&i| s.is_char_boundary(i)).unwrap_or(0);
        s.truncate(cut);
        s.push_str(" …");
    }
    s
}

/// Evaluates `compiled` on `args`.
pub(crate) fn call(compiled: &Compiled, args: &[ObjectId], env: &BatchEnv) -> CallOutcome {
    let ctx = CallCtx::new(env);
    let result = catch_unwind(AssertUnwindSafe(|| {
        Module::with_temp_heap(|module| {
            let mut eval = Evaluator::new(&module);
            configure(&mut eval, env.limits)?;
            eval.extra = Some(&ctx);
            let heap = module.heap();
            let holds = heap.access_owned_frozen_value(&compiled.holds);
            let objects = heap.alloc(AllocList(args.iter().map(|o| ObjectValue(ctx.object(*o).clone()))));
            match eval.eval_function(holds, &[heap.alloc(StateValue), objects], &[]) {
                Ok(v) => v.unpack_bool().ok_or_else(|| Fault::NotBool { got: v.get_type().to_string() }),
                Err(e) => Err(fault_of(e, env.limits)),
            }
        })
    }));
    let interrupt = ctx.interrupt.into_inner();
    if let Some(query) = interrupt.pending {
        return CallOutcome::Pending(query);
    }
    if let Some((text, message)) = interrupt.failed {
        return CallOutcome::Failed(Fault::Assertion { text, message });
    }
    match result {
        Ok(Ok(b)) => CallOutcome::Value(b),
        Ok(Err(fault)) => CallOutcome::Failed(fault),
        Err(p) => CallOutcome::Failed(Fault::Panic { message: panic_message(p) }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_message_is_cut_at_a_character_boundary() {
        assert_eq!(truncate("short".into(), 10), "short");
        // "é" is two bytes: a cut at byte 3 would split the second one.
        assert_eq!(truncate("aéé".into(), 4), "aé …");
        assert_eq!(truncate("abcdef".into(), 3), "abc …");
    }
}
