//! One worker process as the parent sees it: started with resource limits, spoken to with
//! deadlines, and — when it dies — classified by which limit killed it.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use vispred_core::rlimit::ChildLimits;

use super::WorkerConfig;
use super::wire::{PROTOCOL_VERSION, ProgramWire, Reply, Request, TypesWire};
use crate::error::{Fault, LoadError};
use crate::program::NspProgram;

/// How much of the worker's stderr is kept (its last words explain a crash).
const STDERR_TAIL: usize = 8 << 10;

pub(crate) enum Received {
    Reply(Reply),
    Timeout,
    /// The output ended or was not a reply.
    Gone(String),
}

pub(crate) struct Child {
    process: std::process::Child,
    stdin: BufWriter<std::process::ChildStdin>,
    replies: Receiver<Result<Reply, String>>,
    stderr: Arc<Mutex<Vec<u8>>>,
    threads: Vec<JoinHandle<()>>,
    /// Program hash → key, for the programs this process has loaded.
    pub loaded: HashMap<[u8; 32], u32>,
    next_key: u32,
    reaped: bool,
}

/// Why a worker could not be started.
#[derive(Debug, thiserror::Error)]
pub(crate) enum SpawnError {
    #[error("cannot start `{program}`")]
    Start { program: String, source: std::io::Error },
    #[error("worker pipes were not created")]
    NoPipes,
    #[error("worker did not accept input")]
    Input(#[source] std::io::Error),
    #[error("worker `{program}` {problem}; stderr: {stderr}")]
    NotReady { program: String, problem: NotReady, stderr: String },
}

/// What a worker did instead of saying it is ready.
#[derive(Debug, thiserror::Error)]
pub(crate) enum NotReady {
    #[error("speaks protocol {0}, expected {PROTOCOL_VERSION}")]
    Protocol(u32),
    /// Its own message, e.g. that the limits it was given cannot be used.
    #[error("{0}")]
    Fatal(String),
    #[error("sent {0} instead of Ready")]
    Unexpected(String),
    #[error("was not ready within {0} ms")]
    Timeout(u64),
    /// Why its output ended or could not be read.
    #[error("{0}")]
    Gone(String),
}

impl Child {
    /// Starts a worker and waits for it to be ready.
    pub fn spawn(config: &WorkerConfig) -> Result<Child, SpawnError> {
        let program = &config.command.program;
        let mut cmd = Command::new(program);
        cmd.args(&config.command.args).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped());
        // A crash's first line says what happened; a backtrace would push it out of the tail.
        cmd.env("RUST_BACKTRACE", "0").env("RUST_LIB_BACKTRACE", "0");
        // The lifetime CPU cap is the hard limit; the worker lowers its soft limit per batch.
        let cpu = config.cpu_seconds_lifetime;
        let limits = ChildLimits {
            address_space_bytes: Some(config.address_space_bytes),
            cpu_seconds: Some((cpu, cpu)),
            no_core_dumps: true,
            within_current: false,
        };
        // SAFETY: `ChildLimits::apply` only calls setrlimit, which is async-signal-safe.
        unsafe {
            cmd.pre_exec(move || limits.apply());
        }
        let mut process =
            cmd.spawn().map_err(|source| SpawnError::Start { program: program.display().to_string(), source })?;
        let (Some(stdin), Some(stdout), Some(stderr)) =
            (process.stdin.take(), process.stdout.take(), process.stderr.take())
        else {
            let _ = process.kill();
            let _ = process.wait();
            return Err(SpawnError::NoPipes);
        };
        let (tx, replies) = channel();
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let parsed = match line {
                    Ok(l) => serde_json::from_str::<Reply>(&l).map_err(|e| format!("unreadable reply ({e}): {l:.200}")),
                    Err(e) => Err(e.to_string()),
                };
                let stop = parsed.is_err();
                if tx.send(parsed).is_err() || stop {
                    break;
                }
            }
        });
        let tail = Arc::new(Mutex::new(Vec::new()));
        let tail_writer = tail.clone();
        let errors = std::thread::spawn(move || keep_tail(stderr, &tail_writer));
        let mut child = Child {
            process,
            stdin: BufWriter::new(stdin),
            replies,
            stderr: tail,
            threads: vec![reader, errors],
            loaded: HashMap::new(),
            next_key: 0,
            reaped: false,
        };
        child.handshake(config)?;
        Ok(child)
    }

    fn handshake(&mut self, config: &WorkerConfig) -> Result<(), SpawnError> {
        self.send(&Request::Init { limits: config.limits.clone() }).map_err(SpawnError::Input)?;
        let problem = match self.recv(Duration::from_millis(config.startup_ms)) {
            Received::Reply(Reply::Ready { version }) if version == PROTOCOL_VERSION => return Ok(()),
            Received::Reply(Reply::Ready { version }) => NotReady::Protocol(version),
            Received::Reply(Reply::Fatal { message }) => NotReady::Fatal(message),
            Received::Reply(other) => NotReady::Unexpected(format!("{other:?}")),
            Received::Timeout => NotReady::Timeout(config.startup_ms),
            Received::Gone(why) => NotReady::Gone(why),
        };
        self.kill();
        let program = config.command.program.display().to_string();
        Err(SpawnError::NotReady { program, problem, stderr: self.stderr_tail() })
    }

    pub fn send(&mut self, request: &Request) -> std::io::Result<()> {
        serde_json::to_writer(&mut self.stdin, request)?;
        self.stdin.write_all(b"\n")?;
        self.stdin.flush()
    }

    pub fn recv(&self, timeout: Duration) -> Received {
        match self.replies.recv_timeout(timeout) {
            Ok(Ok(reply)) => Received::Reply(reply),
            Ok(Err(why)) => Received::Gone(why),
            Err(RecvTimeoutError::Timeout) => Received::Timeout,
            Err(RecvTimeoutError::Disconnected) => Received::Gone("its output ended".into()),
        }
    }

    /// Loads a program. `Ok(Some(e))`: it does not compile; `Err(fault)`: the worker died or
    /// was killed while loading it (the child is then finished).
    pub fn load(&mut self, program: &NspProgram, config: &WorkerConfig) -> Result<Option<LoadError>, Fault> {
        let key = self.next_key;
        self.next_key += 1;
        let request = Request::Load {
            key,
            program: ProgramWire::from_program(program),
            types: TypesWire::from_table(program.types()),
        };
        if self.send(&request).is_err() {
            return Err(self.finish(false, config));
        }
        match self.recv(Duration::from_millis(config.job_wall_ms)) {
            Received::Reply(Reply::Loaded { key: k, error }) if k == key => {
                self.loaded.insert(program.hash, key);
                Ok(error)
            }
            Received::Reply(other) => {
                self.kill();
                Err(Fault::WorkerCrashed { detail: format!("protocol error: expected Loaded, got {other:?}") })
            }
            Received::Timeout => {
                self.kill();
                Err(self.finish(true, config))
            }
            Received::Gone(_) => Err(self.finish(false, config)),
        }
    }

    /// Whether the process is still running (a worker can die between batches, e.g. by the
    /// kernel's OOM killer; that must not be blamed on the next batch's first job).
    pub fn is_alive(&mut self) -> bool {
        matches!(self.process.try_wait(), Ok(None))
    }

    pub fn pid(&self) -> u32 {
        self.process.id()
    }

    pub fn kill(&mut self) {
        let _ = self.process.kill();
    }

    /// Asks the worker to exit, and reaps it (killing it if it does not exit promptly).
    pub fn exit(&mut self) {
        let _ = self.send(&Request::Exit);
        let deadline = std::time::Instant::now() + Duration::from_millis(200);
        while matches!(self.process.try_wait(), Ok(None)) && std::time::Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        self.kill();
        let _ = self.reap();
    }

    fn reap(&mut self) -> Option<ExitStatus> {
        if self.reaped {
            return None;
        }
        self.reaped = true;
        let status = self.process.wait().ok();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        status
    }

    fn stderr_text(&self) -> String {
        let bytes = self.stderr.lock().map(|b| b.clone()).unwrap_or_default();
        String::from_utf8_lossy(&bytes).into_owned()
    }

    fn stderr_tail(&self) -> String {
        last_lines(&self.stderr_text(), 3)
    }

    /// Reaps the dead (or just killed) worker and says which limit or fault ended it.
    /// `killed_at_deadline` says the parent killed it for exceeding the wall-clock limit.
    pub fn finish(&mut self, killed_at_deadline: bool, config: &WorkerConfig) -> Fault {
        let status = self.reap();
        if killed_at_deadline {
            return Fault::WorkerWallClock { limit_ms: config.job_wall_ms };
        }
        classify(status, &self.stderr_text(), config)
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        if !self.reaped {
            self.kill();
            let _ = self.reap();
        }
    }
}

fn keep_tail(mut from: impl Read, tail: &Mutex<Vec<u8>>) {
    let mut buf = [0u8; 4096];
    while let Ok(n) = from.read(&mut buf) {
        if n == 0 {
            break;
        }
        if let Ok(mut t) = tail.lock() {
            t.extend_from_slice(&buf[..n]);
            let excess = t.len().saturating_sub(STDERR_TAIL);
            t.drain(..excess);
        }
    }
}

fn last_lines(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join(" | ")
}

const MEMORY_MESSAGES: [&str; 4] =
    ["memory allocation of", "out of memory", "Cannot allocate memory", "failed to allocate"];

fn classify(status: Option<ExitStatus>, stderr: &str, config: &WorkerConfig) -> Fault {
    let memory_line = stderr.lines().find(|l| MEMORY_MESSAGES.iter().any(|m| l.contains(m)));
    if let Some(line) = memory_line {
        return Fault::WorkerMemory { limit_bytes: config.address_space_bytes, detail: line.trim().to_string() };
    }
    let detail = match last_lines(stderr, 3) {
        t if t.is_empty() => "no message".to_string(),
        t => t,
    };
    match status.and_then(|s| s.signal()) {
        Some(libc::SIGXCPU) => Fault::WorkerCpu { limit_s: config.cpu_seconds_per_batch },
        Some(libc::SIGKILL) => Fault::WorkerCrashed {
            detail: "killed by SIGKILL (its lifetime CPU cap, or the kernel's out-of-memory killer)".into(),
        },
        Some(sig) => Fault::WorkerCrashed { detail: format!("killed by signal {sig}; stderr: {detail}") },
        None => match status {
            Some(s) => Fault::WorkerCrashed { detail: format!("exited with {s}; stderr: {detail}") },
            None => Fault::WorkerCrashed { detail: format!("could not be reaped; stderr: {detail}") },
        },
    }
}

#[cfg(test)]
mod tests {
    use std::os::unix::process::ExitStatusExt;

    use super::*;
    use crate::worker::WorkerCommand;

    fn config() -> WorkerConfig {
        WorkerConfig {
            address_space_bytes: 1 << 28,
            cpu_seconds_per_batch: 3,
            ..WorkerConfig::new(WorkerCommand::new("w"))
        }
    }

    /// An exit status as `wait` reports it: a signal number, or an exit code shifted up.
    fn killed_by(signal: i32) -> Option<ExitStatus> {
        Some(ExitStatus::from_raw(signal))
    }

    #[test]
    fn an_allocation_failure_on_stderr_is_the_memory_limit() {
        let stderr = "starting\nmemory allocation of 4294967296 bytes failed\nAborted\n";
        assert_eq!(
            classify(killed_by(libc::SIGABRT), stderr, &config()),
            Fault::WorkerMemory { limit_bytes: 1 << 28, detail: "memory allocation of 4294967296 bytes failed".into() }
        );
    }

    #[test]
    fn sigxcpu_is_the_batch_cpu_limit_and_sigkill_names_its_likely_causes() {
        assert_eq!(classify(killed_by(libc::SIGXCPU), "", &config()), Fault::WorkerCpu { limit_s: 3 });
        let Fault::WorkerCrashed { detail } = classify(killed_by(libc::SIGKILL), "", &config()) else { panic!() };
        assert!(detail.contains("SIGKILL") && detail.contains("lifetime CPU cap"), "{detail}");
    }

    #[test]
    fn another_end_reports_the_last_lines_of_stderr() {
        let stderr = "one\n\n  two  \nthree\nfour\n";
        assert_eq!(
            classify(killed_by(libc::SIGSEGV), stderr, &config()),
            Fault::WorkerCrashed { detail: format!("killed by signal {}; stderr: two | three | four", libc::SIGSEGV) }
        );
        let Fault::WorkerCrashed { detail } = classify(Some(ExitStatus::from_raw(3 << 8)), "", &config()) else {
            panic!()
        };
        assert_eq!(detail, "exited with exit status: 3; stderr: no message");
        let Fault::WorkerCrashed { detail } = classify(None, "bye", &config()) else { panic!() };
        assert_eq!(detail, "could not be reaped; stderr: bye");
    }

    #[test]
    fn a_spawn_error_keeps_its_cause_for_the_fault_detail() {
        let e = SpawnError::Start { program: "/no/such".into(), source: std::io::Error::other("not found") };
        assert_eq!(vispred_core::error::chain(&e), "cannot start `/no/such`: not found");
        let e = SpawnError::NotReady { program: "w".into(), problem: NotReady::Timeout(50), stderr: String::new() };
        assert_eq!(e.to_string(), "worker `w` was not ready within 50 ms; stderr: ");
    }
}
