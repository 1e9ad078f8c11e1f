//! The parent's side: an [`Engine`] that runs batches in worker processes, restarts a worker
//! that dies, and turns the death into a fault of the job that caused it.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use vispred_core::State;
use vispred_core::error::chain;

use super::WorkerConfig;
use super::child::{Child, Received, SpawnError};
use super::wire::{EvalWire, Reply, Request, StateWire};
use crate::base::{CallOutcome, Job};
use crate::engine::Engine;
use crate::error::{Fault, LoadError, LoadErrorKind};
use crate::limits::LimitsError;
use crate::program::NspProgram;
use crate::query::{Answer, Answers, QueryKey};

/// Counters for reports and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PoolStats {
    pub spawned: u64,
    /// Workers that died or were killed during a job or a load.
    pub deaths: u64,
    pub batches: u64,
}

/// One worker slot: at most one live process, restarted on demand.
#[derive(Default)]
struct Slot {
    child: Option<Child>,
    /// Programs that failed to load in this slot, so they are not retried every batch.
    load_failures: HashMap<[u8; 32], LoadError>,
    stats: PoolStats,
}

/// Runs programs in `config.workers` child processes (jobs of a batch are split between
/// them). Each child has an address-space and CPU rlimit, and is killed when a job exceeds
/// the wall-clock limit. A job that kills its worker fails with the fault that did it; the
/// rest of that program's jobs in the batch are skipped; other programs carry on in a new
/// worker.
pub struct WorkerPool {
    config: WorkerConfig,
    slots: Vec<Slot>,
}

/// Why a [`WorkerPool`] cannot be made.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PoolError {
    #[error(transparent)]
    Limits(#[from] LimitsError),
    #[error("a worker pool needs at least one worker")]
    NoWorkers,
}

impl WorkerPool {
    pub fn new(config: WorkerConfig) -> Result<Self, PoolError> {
        config.limits.validate()?;
        if config.workers == 0 {
            return Err(PoolError::NoWorkers);
        }
        let slots = (0..config.workers).map(|_| Slot::default()).collect();
        Ok(WorkerPool { config, slots })
    }

    pub fn config(&self) -> &WorkerConfig {
        &self.config
    }

    pub fn stats(&self) -> PoolStats {
        self.slots.iter().fold(PoolStats::default(), |a, s| PoolStats {
            spawned: a.spawned + s.stats.spawned,
            deaths: a.deaths + s.stats.deaths,
            batches: a.batches + s.stats.batches,
        })
    }

    /// The process id of each slot's worker, `None` where none is running. A worker that
    /// died since the last batch is still listed until that slot's next use replaces it.
    /// With [`PoolStats`] this lets callers see which process a fault ended.
    pub fn worker_pids(&self) -> Vec<Option<u32>> {
        self.slots.iter().map(|s| s.child.as_ref().map(Child::pid)).collect()
    }
}

impl Drop for WorkerPool {
    fn drop(&mut self) {
        for slot in &mut self.slots {
            if let Some(mut c) = slot.child.take() {
                c.exit();
            }
        }
    }
}

impl Engine for WorkerPool {
    fn run(
        &mut self,
        state: &State,
        programs: &[Arc<NspProgram>],
        jobs: &[Job],
        answers: &Answers,
    ) -> Vec<CallOutcome> {
        if jobs.is_empty() {
            return Vec::new();
        }
        let batch =
            Batch { state: StateWire::from_state(state), state_ref: state, programs, answers: answers.sorted() };
        let per_slot = jobs.len().div_ceil(self.slots.len());
        let chunks: Vec<&[Job]> = jobs.chunks(per_slot).collect();
        let config = &self.config;
        if chunks.len() == 1 {
            return self.slots[0].run(config, &batch, jobs);
        }
        std::thread::scope(|s| {
            let handles: Vec<_> = self
                .slots
                .iter_mut()
                .zip(&chunks)
                .map(|(slot, chunk)| {
                    let batch = &batch;
                    s.spawn(move || slot.run(config, batch, chunk))
                })
                .collect();
            handles
                .into_iter()
                .zip(&chunks)
                .flat_map(|(h, chunk)| {
                    h.join().unwrap_or_else(|_| {
                        vec![
                            CallOutcome::Failed(Fault::Panic { message: "worker driver thread panicked".into() });
                            chunk.len()
                        ]
                    })
                })
                .collect()
        })
    }

    fn check(&mut self, program: &Arc<NspProgram>) -> Result<(), LoadError> {
        let config = &self.config;
        let slot = &mut self.slots[0];
        if let Some(e) = slot.load_failures.get(&program.hash) {
            return Err(e.clone());
        }
        let child =
            slot.child(config).map_err(|e| top_level(program, Fault::WorkerUnavailable { detail: chain(&e) }))?;
        if child.loaded.contains_key(&program.hash) {
            return Ok(());
        }
        slot.load(config, program)
    }
}

fn top_level(program: &NspProgram, fault: Fault) -> LoadError {
    LoadError::new(&program.origin, LoadErrorKind::TopLevel(Box::new(fault)))
}

/// What is sent for one state, shared by the slots.
struct Batch<'a> {
    state: StateWire,
    state_ref: &'a State,
    programs: &'a [Arc<NspProgram>],
    answers: Vec<(QueryKey, Answer)>,
}

/// How one attempt to run the remaining jobs ended.
enum Attempt {
    Complete,
    /// The job at this index (into the attempt's job list) killed the worker.
    Died(usize, Fault),
}

impl Slot {
    fn child(&mut self, config: &WorkerConfig) -> Result<&mut Child, SpawnError> {
        if self.child.as_mut().is_some_and(|c| !c.is_alive()) {
            self.child = None;
        }
        if self.child.is_none() {
            self.child = Some(Child::spawn(config)?);
            self.stats.spawned += 1;
        }
        Ok(self.child.as_mut().expect("just set"))
    }

    /// Loads a program into the live child, recording a failure to load.
    fn load(&mut self, config: &WorkerConfig, program: &NspProgram) -> Result<(), LoadError> {
        let Some(child) = self.child.as_mut() else { return Ok(()) };
        let failure = match child.load(program, config) {
            Ok(None) => return Ok(()),
            Ok(Some(error)) => error,
            Err(fault) => {
                self.child = None;
                self.stats.deaths += 1;
                top_level(program, fault)
            }
        };
        self.load_failures.insert(program.hash, failure.clone());
        Err(failure)
    }

    fn run(&mut self, config: &WorkerConfig, batch: &Batch, jobs: &[Job]) -> Vec<CallOutcome> {
        self.stats.batches += 1;
        let mut out: Vec<Option<CallOutcome>> = vec![None; jobs.len()];
        // Programs that killed their worker in this batch, and how.
        let mut poisoned: HashMap<usize, String> = HashMap::new();
        loop {
            if let Err(e) = self.child(config) {
                let detail = chain(&e);
                fill(&mut out, |_| Some(CallOutcome::Failed(Fault::WorkerUnavailable { detail: detail.clone() })));
                break;
            }
            for p in batch.programs {
                let loaded = self.child.as_ref().is_some_and(|c| c.loaded.contains_key(&p.hash));
                if !loaded && !self.load_failures.contains_key(&p.hash) {
                    let _ = self.load(config, p);
                }
            }
            if self.child.is_none() {
                // A program killed the worker while loading; start again with a fresh one.
                continue;
            }
            let todo = self.settle(&mut out, jobs, batch.programs, &poisoned);
            if todo.is_empty() {
                break;
            }
            match self.attempt(config, batch, jobs, &todo, &mut out) {
                Attempt::Complete => break,
                Attempt::Died(k, fault) => {
                    let job = jobs[todo[k]];
                    let objects: Vec<&str> = job.args.iter().map(|o| batch.state_ref.objects.name(o)).collect();
                    let name = &batch.programs[job.program].name;
                    poisoned.insert(job.program, format!("failed on {name}({}): {fault}", objects.join(", ")));
                    out[todo[k]] = Some(CallOutcome::Failed(fault));
                    self.stats.deaths += 1;
                }
            }
        }
        out.into_iter()
            .map(|o| {
                o.unwrap_or_else(|| CallOutcome::Failed(Fault::WorkerUnavailable { detail: "job was not run".into() }))
            })
            .collect()
    }

    /// Decides the jobs that need no worker (their program did not load, or killed a worker
    /// earlier in this batch) and returns the indexes of the rest that are still open.
    fn settle(
        &self,
        out: &mut [Option<CallOutcome>],
        jobs: &[Job],
        programs: &[Arc<NspProgram>],
        poisoned: &HashMap<usize, String>,
    ) -> Vec<usize> {
        let mut todo = Vec::new();
        for (i, job) in jobs.iter().enumerate() {
            if out[i].is_some() {
                continue;
            }
            let program = &programs[job.program];
            if let Some(e) = self.load_failures.get(&program.hash) {
                out[i] = Some(CallOutcome::Failed(Fault::Load(Box::new(e.clone()))));
            } else if let Some(cause) = poisoned.get(&job.program) {
                out[i] = Some(CallOutcome::Failed(Fault::Skipped { cause: cause.clone() }));
            } else {
                todo.push(i);
            }
        }
        todo
    }

    /// Sends the open jobs to the live child and collects their outcomes as they arrive.
    fn attempt(
        &mut self,
        config: &WorkerConfig,
        batch: &Batch,
        jobs: &[Job],
        todo: &[usize],
        out: &mut [Option<CallOutcome>],
    ) -> Attempt {
        let Some(mut child) = self.child.take() else { return Attempt::Died(0, no_worker()) };
        let programs = batch
            .programs
            .iter()
            .map(|p| {
                (
                    p.name.clone(),
                    child.loaded.get(&p.hash).copied().filter(|_| !self.load_failures.contains_key(&p.hash)),
                )
            })
            .collect();
        let request = Request::Eval(EvalWire {
            state: batch.state.clone(),
            answers: batch.answers.clone(),
            programs,
            jobs: todo.iter().map(|&i| (jobs[i].program, jobs[i].args.iter().map(|o| o.0).collect())).collect(),
            cpu_budget_s: config.cpu_seconds_per_batch.max(1),
        });
        if child.send(&request).is_err() {
            return Attempt::Died(0, child.finish(false, config));
        }
        let wall = Duration::from_millis(config.job_wall_ms);
        for (k, &i) in todo.iter().enumerate() {
            match child.recv(wall) {
                Received::Reply(Reply::Outcome { index, outcome }) if index == k => out[i] = Some(outcome),
                Received::Reply(other) => {
                    child.kill();
                    let detail = format!("protocol error: expected the outcome of job {k}, got {other:?}");
                    child.finish(false, config);
                    return Attempt::Died(k, Fault::WorkerCrashed { detail });
                }
                Received::Timeout => {
                    child.kill();
                    return Attempt::Died(k, child.finish(true, config));
                }
                Received::Gone(_) => return Attempt::Died(k, child.finish(false, config)),
            }
        }
        match child.recv(wall) {
            Received::Reply(Reply::Done { cpu_ms }) => {
                let retire_at =
                    config.cpu_seconds_lifetime.saturating_sub(2 * config.cpu_seconds_per_batch.max(1)) * 1000;
                if cpu_ms >= retire_at {
                    // Replace the worker before its lifetime CPU cap would kill it mid-batch.
                    child.exit();
                } else {
                    self.child = Some(child);
                }
            }
            _ => child.kill(),
        }
        Attempt::Complete
    }
}

fn no_worker() -> Fault {
    Fault::WorkerUnavailable { detail: "no live worker".into() }
}

fn fill(out: &mut [Option<CallOutcome>], f: impl Fn(usize) -> Option<CallOutcome>) {
    for (i, o) in out.iter_mut().enumerate() {
        if o.is_none() {
            *o = f(i);
        }
    }
}
