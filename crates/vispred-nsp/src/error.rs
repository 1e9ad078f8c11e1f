//! Why a program did not load ([`LoadError`]) and why one evaluation stopped without a truth
//! value ([`Fault`], [`CallError`]). Every error names its predicate, and where it can, the
//! line and column or the limit that was hit, because these messages go back to the proposer
//! for repair.

use std::fmt;

use serde::{Deserialize, Serialize};

/// One problem at a position of a program's source (1-based line and column).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SourceProblem {
    pub line: u32,
    pub col: u32,
    pub message: String,
    /// What to write instead, when there is a known replacement.
    pub suggestion: Option<String>,
}

impl fmt::Display for SourceProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.line, self.col, self.message)?;
        if let Some(s) = &self.suggestion {
            write!(f, " (instead: {s})")?;
        }
        Ok(())
    }
}

/// Why a program could not be loaded.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
pub enum LoadErrorKind {
    #[error("{0}")]
    Header(String),
    /// The file could not be read (missing, not a regular file, over its size cap).
    #[error("cannot read the file: {0}")]
    Read(String),
    /// A name of the header breaks the identifier rule (`vispred_core::name`): which name and
    /// its `NameError`, kept as text since load errors cross the worker's wire.
    #[error("{0}; {rule}", rule = crate::header::name_rule())]
    Name(String),
    #[error("parameter type `{ty}` does not exist; the types are: {known}")]
    UnknownType { ty: String, known: String },
    #[error("the source uses Python that Starlark lacks:\n{}", list(.0))]
    Unsupported(Vec<SourceProblem>),
    #[error("source is {bytes} bytes; the limit is {limit}")]
    TooLarge { bytes: usize, limit: usize },
    #[error("{what} nest {depth} deep; the limit is {limit}")]
    TooDeep { what: String, depth: usize, limit: usize },
    #[error("syntax error: {0}")]
    Syntax(String),
    #[error("`load(...)` is not allowed: a predicate program is one self-contained file")]
    LoadStatement,
    #[error("no `def holds(state, objects):` found (the function the runtime calls)")]
    NoHolds,
    #[error("{0}")]
    HoldsSignature(String),
    #[error("the header declares {declared} parameter(s) but the code unpacks {unpacked} from `objects`")]
    ArityMismatch { declared: usize, unpacked: usize },
    #[error("`{name}` names type `{ty}`, which does not exist; the types are: {known}")]
    UnknownTypeName { name: String, ty: String, known: String },
    #[error("{0}")]
    Compile(String),
    #[error("compiling or running the file's top-level code failed: {0}")]
    TopLevel(Box<Fault>),
}

fn list(problems: &[SourceProblem]) -> String {
    problems.iter().map(|p| format!("  {p}")).collect::<Vec<_>>().join("\n")
}

/// A program that could not be loaded: where (`origin`, a file path or name), at which position
/// when one is known (line 0 = unknown), and why.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LoadError {
    pub origin: String,
    pub line: u32,
    pub col: u32,
    pub kind: LoadErrorKind,
}

impl LoadError {
    pub fn new(origin: &str, kind: LoadErrorKind) -> Self {
        LoadError { origin: origin.to_string(), line: 0, col: 0, kind }
    }

    pub fn at(origin: &str, line: u32, col: u32, kind: LoadErrorKind) -> Self {
        LoadError { origin: origin.to_string(), line, col, kind }
    }
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.col) {
            (0, _) => write!(f, "{}: {}", self.origin, self.kind),
            (l, 0) => write!(f, "{}:{l}: {}", self.origin, self.kind),
            (l, c) => write!(f, "{}:{l}:{c}: {}", self.origin, self.kind),
        }
    }
}

impl std::error::Error for LoadError {}

/// Why one evaluation of a program (one predicate on one object tuple) produced no truth value.
/// The limit variants name the limit that stopped it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
pub enum Fault {
    #[error("tick limit exceeded: more than {limit} function calls and loop iterations")]
    TickLimit { limit: u64 },
    #[error("Starlark heap limit of {limit} bytes exceeded")]
    HeapLimit { limit: u64 },
    #[error("call-stack depth limit of {limit} frames exceeded (unbounded recursion?)")]
    CallStackLimit { limit: u64 },
    #[error("wall-clock deadline of {limit_ms} ms exceeded; evaluation cancelled")]
    Deadline { limit_ms: u64 },
    #[error("worker killed at the wall-clock limit of {limit_ms} ms (stuck inside one native operation?)")]
    WorkerWallClock { limit_ms: u64 },
    #[error("worker killed by its CPU-time limit ({limit_s} s per batch)")]
    WorkerCpu { limit_s: u64 },
    #[error("memory exhausted (worker address-space limit {limit_bytes} bytes): {detail}")]
    WorkerMemory { limit_bytes: u64, detail: String },
    #[error("worker process died: {detail}")]
    WorkerCrashed { detail: String },
    #[error("no worker process available: {detail}")]
    WorkerUnavailable { detail: String },
    #[error("interpreter panic: {message}")]
    Panic { message: String },
    #[error("holds() returned a value of type `{got}`; it must return a bool")]
    NotBool { got: String },
    #[error("{message}")]
    Runtime { message: String },
    #[error("assertion `{text}` could not be answered: {message}")]
    Assertion { text: String, message: String },
    #[error("assertion `{text}` was asked but never answered")]
    Unanswered { text: String },
    #[error("still reaching new assertions after {limit} rounds of answers")]
    TooManyRounds { limit: u64 },
    #[error("the program did not load: {0}")]
    Load(Box<LoadError>),
    #[error("the negated predicate {body} failed on these objects")]
    BodyFailed { body: String },
    #[error("not run: the same program already {cause}")]
    Skipped { cause: String },
}

impl Fault {
    /// The name of the sandbox limit this fault reports, if it is one.
    pub fn limit(&self) -> Option<&'static str> {
        Some(match self {
            Fault::TickLimit { .. } => "tick budget",
            Fault::HeapLimit { .. } => "heap cap",
            Fault::CallStackLimit { .. } => "call-stack depth",
            Fault::Deadline { .. } => "deadline",
            Fault::WorkerWallClock { .. } => "worker wall clock",
            Fault::WorkerCpu { .. } => "worker CPU time",
            Fault::WorkerMemory { .. } => "worker address space",
            _ => return None,
        })
    }
}

/// A fault of one predicate on one object tuple, for reports: `Holding(robot1, block3): ...`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CallError {
    pub predicate: String,
    pub objects: Vec<String>,
    pub fault: Fault,
}

impl fmt::Display for CallError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}({}): {}", self.predicate, self.objects.join(", "), self.fault)
    }
}

impl std::error::Error for CallError {}
