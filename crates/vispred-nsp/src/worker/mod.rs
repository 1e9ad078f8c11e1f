//! Sandboxed evaluation in worker processes: the binary that uses this crate re-executes
//! itself (a hidden subcommand calling [`serve_stdio`]) and the parent's [`WorkerPool`] feeds
//! it batches of (program, object tuple) jobs for one state over a pipe.
//!
//! Each worker runs under `setrlimit`: an address-space cap (an allocation past it fails, and
//! the process aborts instead of exhausting the machine), a CPU-time cap per batch (SIGXCPU),
//! and a hard lifetime CPU cap; core dumps are off. The parent kills a worker whose job takes
//! longer than the wall-clock limit (a native operation such as a huge big-integer multiply
//! cannot be interrupted any other way). Inside, the in-process [`Limits`] apply as well.

mod child;
mod pool;
mod serve;
mod wire;

use std::ffi::OsString;
use std::path::PathBuf;

pub use pool::{PoolError, PoolStats, WorkerPool};
pub use serve::{WorkerError, serve, serve_stdio};
pub use wire::WireError;

use crate::limits::Limits;

/// How to start a worker: a program and its arguments (for the vispred binary, itself and the
/// hidden worker subcommand).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WorkerCommand {
    pub program: PathBuf,
    pub args: Vec<OsString>,
}

impl WorkerCommand {
    pub fn new(program: impl Into<PathBuf>) -> Self {
        WorkerCommand { program: program.into(), args: Vec::new() }
    }

    pub fn arg(mut self, arg: impl Into<OsString>) -> Self {
        self.args.push(arg.into());
        self
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WorkerConfig {
    pub command: WorkerCommand,
    /// The limits applied to every evaluation inside the worker.
    pub limits: Limits,
    /// `RLIMIT_AS` of each worker.
    pub address_space_bytes: u64,
    /// CPU seconds a batch may use on top of what the worker used before it (whole seconds:
    /// between this minus one and this). A backstop: the wall-clock limit normally acts first.
    pub cpu_seconds_per_batch: u64,
    /// The worker's hard CPU cap; it is replaced before reaching it.
    pub cpu_seconds_lifetime: u64,
    /// A job, or loading a program, must finish within this or the worker is killed.
    pub job_wall_ms: u64,
    /// How long a new worker may take to become ready.
    pub startup_ms: u64,
    /// Worker processes; a batch's jobs are split between them.
    pub workers: usize,
}

impl WorkerConfig {
    pub fn new(command: WorkerCommand) -> Self {
        WorkerConfig {
            command,
            limits: Limits::default(),
            address_space_bytes: 1 << 30,
            cpu_seconds_per_batch: 2,
            cpu_seconds_lifetime: 3600,
            job_wall_ms: 1000,
            startup_ms: 5000,
            workers: 1,
        }
    }
}
