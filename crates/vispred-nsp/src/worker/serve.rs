//! The worker's side: read requests, compile and run programs, write one reply line per job
//! as soon as it is done (so that if a job kills the process, the parent knows which one).

use std::collections::HashMap;
use std::io::{BufRead, Write};
use std::sync::Arc;

use vispred_core::rlimit::{cpu_used_ms, set_cpu_budget};

use super::wire::{EvalWire, PROTOCOL_VERSION, ProgramWire, Reply, Request, TypesWire, WireError};
use crate::api::{Environment, PreludeError};
use crate::base::{Job, ThreadError, on_big_stack};
use crate::engine::CompiledStore;
use crate::error::{LoadError, LoadErrorKind};
use crate::limits::{Limits, LimitsError};
use crate::program::NspProgram;
use crate::query::Answers;
use crate::runtime::batch::{Prepared, run_jobs};

/// Why a worker stopped serving. The parent only sees the process end (and its stderr); these
/// are what the worker's own last message says.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    #[error("worker i/o")]
    Io(#[from] std::io::Error),
    #[error("worker protocol: bad request")]
    BadRequest(#[source] serde_json::Error),
    #[error("worker protocol: cannot encode a reply")]
    Reply(#[source] serde_json::Error),
    /// The first request was not `Init` (`got` is what came, or `None` at end of input).
    #[error("worker protocol: expected Init first, got {got}")]
    NoInit { got: String },
    #[error("worker protocol: Init sent twice")]
    InitTwice,
    #[error("worker protocol: the limits cannot be used")]
    Limits(#[source] LimitsError),
    #[error("worker protocol: the state cannot be rebuilt")]
    State(#[source] WireError),
    #[error("worker protocol: a job has too many objects")]
    TooManyObjects,
    #[error("worker cannot start")]
    Prelude(#[source] PreludeError),
    #[error("worker cannot start its evaluation thread")]
    Thread(#[source] std::io::Error),
    #[error("worker panicked: {message}")]
    Panic { message: String },
}

/// Serves requests on stdin/stdout until `Exit` or end of input. This is the body of the
/// hidden worker subcommand of the binary that spawns workers.
pub fn serve_stdio() -> Result<(), WorkerError> {
    serve(std::io::stdin(), std::io::stdout())
}

/// Serves requests from `input`, replying on `output`.
pub fn serve<R, W>(input: R, output: W) -> Result<(), WorkerError>
where
    R: std::io::Read + Send,
    W: Write + Send,
{
    let mut input = std::io::BufReader::new(input);
    let mut output = std::io::BufWriter::new(output);
    let limits = match read(&mut input)? {
        Some(Request::Init { limits }) => limits,
        other => return Err(WorkerError::NoInit { got: format!("{other:?}") }),
    };
    if let Err(e) = limits.validate() {
        write(&mut output, &Reply::Fatal { message: e.to_string() })?;
        return Err(WorkerError::Limits(e));
    }
    let stack = limits.stack_bytes;
    on_big_stack(stack, move || Server::new(limits)?.run(&mut input, &mut output)).map_err(|e| match e {
        ThreadError::Spawn(e) => WorkerError::Thread(e),
        ThreadError::Panic(message) => WorkerError::Panic { message },
    })?
}

fn read(input: &mut impl BufRead) -> Result<Option<Request>, WorkerError> {
    let mut line = String::new();
    if input.read_line(&mut line)? == 0 {
        return Ok(None);
    }
    serde_json::from_str(&line).map(Some).map_err(WorkerError::BadRequest)
}

fn write(output: &mut impl Write, reply: &Reply) -> Result<(), WorkerError> {
    serde_json::to_writer(&mut *output, reply).map_err(WorkerError::Reply)?;
    output.write_all(b"\n")?;
    output.flush()?;
    Ok(())
}

struct Server {
    env: Environment,
    limits: Limits,
    programs: HashMap<u32, Arc<NspProgram>>,
    compiled: CompiledStore,
}

impl Server {
    fn new(limits: Limits) -> Result<Self, WorkerError> {
        let env = Environment::new().map_err(WorkerError::Prelude)?;
        Ok(Server { env, limits, programs: HashMap::new(), compiled: CompiledStore::default() })
    }

    fn run(&mut self, input: &mut impl BufRead, output: &mut impl Write) -> Result<(), WorkerError> {
        write(output, &Reply::Ready { version: PROTOCOL_VERSION })?;
        while let Some(request) = read(input)? {
            match request {
                Request::Load { key, program, types } => {
                    let error = self.load(key, &program, &types).err();
                    write(output, &Reply::Loaded { key, error })?;
                }
                Request::Eval(eval) => self.eval(eval, output)?,
                Request::Exit => return Ok(()),
                Request::Init { .. } => return Err(WorkerError::InitTwice),
            }
        }
        Ok(())
    }

    fn load(&mut self, key: u32, program: &ProgramWire, types: &TypesWire) -> Result<(), LoadError> {
        let bad = |e: WireError| LoadError::new("<worker>", LoadErrorKind::Compile(e.to_string()));
        let types = Arc::new(types.to_table().map_err(bad)?);
        let program = Arc::new(program.to_program(types).map_err(bad)?);
        self.compiled.ensure(&program, &self.env, &self.limits);
        let result = self.compiled.get(&program).map(|r| r.as_ref().map(|_| ()).map_err(Clone::clone));
        self.programs.insert(key, program);
        result.unwrap_or(Ok(()))
    }

    fn eval(&mut self, eval: EvalWire, output: &mut impl Write) -> Result<(), WorkerError> {
        // Zero means "no OS limit": used when serving in-process, in tests.
        if eval.cpu_budget_s > 0 {
            set_cpu_budget(eval.cpu_budget_s)?;
        }
        let state = eval.state.to_state().map_err(WorkerError::State)?;
        let answers: Answers = eval.answers.into_iter().collect();
        let not_loaded = LoadError::new("<worker>", LoadErrorKind::Compile("the program did not load".into()));
        let mut prepared: Vec<Prepared> = Vec::with_capacity(eval.programs.len());
        for (name, key) in &eval.programs {
            let compiled = key.and_then(|k| self.programs.get(&k)).and_then(|p| self.compiled.get(p));
            prepared.push(match compiled {
                Some(Ok(c)) => (name.as_str(), Ok(c)),
                Some(Err(e)) => (name.as_str(), Err(e)),
                None => (name.as_str(), Err(&not_loaded)),
            });
        }
        let mut jobs = Vec::with_capacity(eval.jobs.len());
        for (program, args) in &eval.jobs {
            let ids: Vec<vispred_core::ObjectId> = args.iter().map(|&a| vispred_core::ObjectId(a)).collect();
            if ids.len() > vispred_core::MAX_ARITY {
                return Err(WorkerError::TooManyObjects);
            }
            jobs.push(Job { program: *program, args: vispred_core::Args::new(&ids) });
        }
        let mut failure = None;
        run_jobs(&state, &prepared, &jobs, &answers, &self.limits, |index, outcome| {
            if failure.is_none()
                && let Err(e) = write(output, &Reply::Outcome { index, outcome })
            {
                failure = Some(e);
            }
        });
        if let Some(e) = failure {
            return Err(e);
        }
        write(output, &Reply::Done { cpu_ms: cpu_used_ms() })
    }
}
