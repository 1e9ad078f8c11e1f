//! Hostile programs are contained: each ends with an error naming the predicate and the limit
//! or fault that stopped it, a worker that a limit killed is gone and replaced, the test process
//! never aborts, and other predicates still evaluate. How long containment takes is measured in
//! `benches/nsp.rs`, not asserted here: timings depend on the machine's load.

mod common;

use std::sync::Arc;

use common::*;
use vispred_core::State;
use vispred_nsp::worker::{WorkerCommand, WorkerConfig, WorkerPool};
use vispred_nsp::{
    Engine, Evaluation, Fault, Limits, LoadErrorKind, LocalEngine, NspProgram, NspSet, Session, SessionConfig,
};

const WORKER: &str = env!("CARGO_BIN_EXE_vispred-nsp-worker");

fn pool() -> WorkerPool {
    WorkerPool::new(WorkerConfig::new(WorkerCommand::new(WORKER))).unwrap()
}

fn hostile(name: &str, body: &str) -> String {
    format!("# {name}(?b: block) — hostile\ndef holds(state, objects):\n{body}\n")
}

fn fine() -> Arc<NspProgram> {
    program(
        "Fine",
        "# Fine(?b: block) — fine\ndef holds(state, objects):\n    return state.get(objects[0], 'x') > 0.5\n",
    )
}

/// Evaluates `programs` on a one-block state in which `Fine` holds.
fn evaluate(engine: &mut dyn Engine, programs: impl IntoIterator<Item = Arc<NspProgram>>) -> Evaluation {
    let s: State = state(1, &[("block0", "x", 0.9)]);
    let (set, _) = NspSet::from_programs(types(), programs).unwrap();
    Session::new(&s, &set, SessionConfig::default()).unwrap().evaluate(engine, |_, q| vec![Ok(true); q.len()])
}

/// Evaluates `name` (hostile) and `Fine` on a one-block state.
fn run(engine: &mut dyn Engine, name: &str, body: &str) -> Evaluation {
    evaluate(engine, [program(name, &hostile(name, body)), fine()])
}

/// Asserts that the hostile predicate failed with a fault matching `expect`, and that `Fine`
/// still holds. Returns the fault and the error text.
fn contained(engine: &mut dyn Engine, name: &str, body: &str, expect: impl Fn(&Fault) -> bool) -> (Fault, String) {
    let e = run(engine, name, body);
    assert_eq!(e.errors.len(), 1, "{name}: {:?}", e.errors);
    let err = &e.errors[0];
    assert_eq!((err.predicate.as_str(), err.objects.as_slice()), (name, &["block0".to_string()][..]));
    assert!(expect(root(&err.fault)), "{name}: unexpected fault {:?}", err.fault);
    assert_eq!(e.atoms.len(), 1, "{name}: Fine must still hold");
    let text = err.to_string();
    eprintln!("{name}: {text:.300}");
    (root(&err.fault).clone(), text)
}

/// Faults that report the worker process itself ending: a limit of the sandbox's OS layer (or
/// a crash) rather than one the interpreter enforces inside the process.
fn ends_worker(f: &Fault) -> bool {
    matches!(
        f,
        Fault::WorkerWallClock { .. }
            | Fault::WorkerCpu { .. }
            | Fault::WorkerMemory { .. }
            | Fault::WorkerCrashed { .. }
    )
}

/// Whether a process exists; a dead child the pool failed to reap would still be listed.
fn process_exists(pid: u32) -> bool {
    std::path::Path::new(&format!("/proc/{pid}")).exists()
}

fn live_worker(p: &WorkerPool) -> u32 {
    p.worker_pids()[0].expect("the pool holds a worker")
}

/// [`contained`] in a one-worker pool, checking what became of the worker: a fault that
/// reports the worker ending must come with that process gone (reaped) and replaced by a new
/// one; any other fault was caught inside the worker, which must carry on. Either way the pool
/// then answers a well-behaved program.
fn contained_in_worker(p: &mut WorkerPool, name: &str, body: &str, expect: impl Fn(&Fault) -> bool) -> String {
    // A live worker before the hostile program, so that its fate can be observed.
    p.check(&fine()).unwrap();
    let (before, deaths) = (live_worker(p), p.stats().deaths);
    let (fault, text) = contained(p, name, body, expect);
    let after = live_worker(p);
    if ends_worker(&fault) {
        assert!(!process_exists(before), "{name}: worker {before} survived {fault:?}");
        assert_ne!(after, before, "{name}: the killed worker was not replaced");
        assert_eq!(p.stats().deaths, deaths + 1, "{name}: {fault:?}");
    } else {
        assert_eq!(after, before, "{name}: a fault caught inside the worker ({fault:?}) must not replace it");
        assert_eq!(p.stats().deaths, deaths, "{name}: {fault:?}");
    }
    let e = evaluate(p, [fine()]);
    assert!(e.errors.is_empty() && e.atoms.len() == 1, "{name}: the pool stopped answering: {:?}", e.errors);
    assert_eq!(live_worker(p), after, "{name}: a well-behaved program needs no new worker");
    text
}

/// The fault itself, or for a program that failed while loading (Starlark folds constant
/// expressions such as `'x' * 2000000000` at compile time), the fault that stopped the load.
fn root(f: &Fault) -> &Fault {
    match f {
        Fault::Load(l) => match &l.kind {
            LoadErrorKind::TopLevel(inner) => inner,
            _ => f,
        },
        _ => f,
    }
}

fn rss_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

const INFINITE_LOOP: &str =
    "    for i in range(2147483647):\n        for j in range(2147483647):\n            pass\n    return True";
const RECURSION: &str = "    def f(n):\n        return f(n + 1)\n    return f(0)";
const BIG_LIST: &str = "    xs = [0] * 2000000000\n    return len(xs) > 0";
const BIG_STRING: &str = "    s = 'x' * 2000000000\n    return len(s) > 0";
const BIG_RANGE: &str = "    xs = list(range(2000000000))\n    return len(xs) > 0";
const BIGINT: &str = "    x = 3\n    for i in range(40):\n        x = x * x\n    return x > 0";
const RAISES: &str = "    fail('the program gave up')";
const NOT_BOOL: &str = "    return 1";
const UNKNOWN_API: &str = "    return state.teleport(objects[0])";

#[test]
fn in_process_limits_contain_loops_recursion_and_errors() {
    // A generous deadline, so that the tick budget is what stops the loop even in a debug build.
    let limits = Limits { max_ticks: 200_000, deadline_ms: 10_000, ..Limits::default() };
    let mut e = LocalEngine::new(limits).unwrap();
    let (f, t) = contained(&mut e, "Loop", INFINITE_LOOP, |f| matches!(f, Fault::TickLimit { limit: 200_000 }));
    assert!(t.contains("Loop(block0): tick limit exceeded: more than 200000"), "{t}");
    assert_eq!(f.limit(), Some("tick budget"));
    let (f, t) = contained(&mut e, "Recurse", RECURSION, |f| matches!(f, Fault::CallStackLimit { limit: 200 }));
    assert!(t.contains("call-stack depth limit of 200"), "{t}");
    assert_eq!(f.limit(), Some("call-stack depth"));
    let (f, t) = contained(&mut e, "Raises", RAISES, |f| matches!(f, Fault::Runtime { .. }));
    assert!(t.contains("the program gave up"), "{t}");
    assert_eq!(f.limit(), None, "a program's own error is not a limit");
    contained(&mut e, "NotBool", NOT_BOOL, |f| matches!(f, Fault::NotBool { got } if got == "int"));
    let (_, t) = contained(&mut e, "Unknown", UNKNOWN_API, |f| matches!(f, Fault::Runtime { .. }));
    assert!(t.contains("teleport"), "{t}");
    // The annotation is checked too.
    let (_, t) = contained(&mut e, "Annotated", "    return 'yes'", |f| matches!(f, Fault::NotBool { .. }));
    assert!(t.contains("`string`"), "{t}");
}

#[test]
fn in_process_deadline_cancels_slow_ticks() {
    let limits = Limits { deadline_ms: 100, max_ticks: u64::MAX, ..Limits::default() };
    let mut e = LocalEngine::new(limits).unwrap();
    let body = "    n = 0\n    for i in range(2147483647):\n        n = n + len(str(i))\n    return n > 0";
    let (f, t) = contained(&mut e, "Slow", body, |f| matches!(f, Fault::Deadline { limit_ms: 100 }));
    assert!(t.contains("Slow(block0): wall-clock deadline of 100 ms exceeded; evaluation cancelled"), "{t}");
    assert_eq!(f.limit(), Some("deadline"));
}

#[test]
fn in_process_heap_cap() {
    let limits = Limits { max_heap_bytes: 1 << 20, max_ticks: u64::MAX, deadline_ms: 10_000, ..Limits::default() };
    let mut e = LocalEngine::new(limits).unwrap();
    let body = "    xs = []\n    for i in range(1000000):\n        xs.append('x' * 1000)\n    return True";
    let (f, t) = contained(&mut e, "Hog", body, |f| matches!(f, Fault::HeapLimit { limit } if *limit == 1 << 20));
    assert!(t.contains("Hog(block0): Starlark heap limit of 1048576 bytes exceeded"), "{t}");
    assert_eq!(f.limit(), Some("heap cap"));
}

#[test]
fn worker_contains_every_hostile_program() {
    let before = rss_kib();
    let mut p = pool();
    // The tick budget stops it in a release build; an unoptimised one reaches the deadline first.
    let t = contained_in_worker(&mut p, "Loop", INFINITE_LOOP, |f| {
        matches!(f, Fault::TickLimit { limit: 1_000_000 } | Fault::Deadline { limit_ms: 500 })
    });
    assert!(t.contains("tick limit exceeded: more than 1000000") || t.contains("deadline of 500 ms"), "{t}");
    let t = contained_in_worker(&mut p, "Recurse", RECURSION, |f| matches!(f, Fault::CallStackLimit { limit: 200 }));
    assert!(t.contains("call-stack depth limit of 200"), "{t}");
    let mem = |f: &Fault| {
        matches!(f, Fault::WorkerMemory { limit_bytes: 1_073_741_824, .. } | Fault::HeapLimit { limit: 67_108_864 })
    };
    let t = contained_in_worker(&mut p, "BigList", BIG_LIST, mem);
    assert!(t.contains("BigList(block0): memory exhausted (worker address-space limit 1073741824 bytes)"), "{t}");
    let t = contained_in_worker(&mut p, "BigString", BIG_STRING, mem);
    assert!(t.starts_with("BigString(block0): ") && t.contains("memory exhausted"), "{t}");
    let huge = |f: &Fault| matches!(f, Fault::Panic { .. } | Fault::WorkerMemory { .. });
    let t = contained_in_worker(&mut p, "BigRange", BIG_RANGE, huge);
    assert!(t.starts_with("BigRange(block0): "), "{t}");
    // The same sizes computed at run time, so that evaluation (not constant folding) meets them.
    let n = "2000000000 + len(objects) - 1";
    contained_in_worker(&mut p, "RtList", &format!("    xs = [0] * ({n})\n    return len(xs) > 0"), mem);
    contained_in_worker(&mut p, "RtString", &format!("    s = 'x' * ({n})\n    return len(s) > 0"), mem);
    contained_in_worker(&mut p, "RtRange", &format!("    xs = list(range({n}))\n    return len(xs) > 0"), huge);
    // One multiplication of huge integers never reaches a tick checkpoint: only the OS-level
    // limits stop it.
    let t = contained_in_worker(&mut p, "BigInt", BIGINT, |f| {
        matches!(f, Fault::WorkerWallClock { limit_ms: 1000 } | Fault::WorkerCpu { limit_s: 2 })
    });
    assert!(
        t.starts_with("BigInt(block0): worker killed at the wall-clock limit of 1000 ms")
            || t.starts_with("BigInt(block0): worker killed by its CPU-time limit (2 s per batch)"),
        "{t}"
    );
    contained_in_worker(&mut p, "Raises", RAISES, |f| matches!(f, Fault::Runtime { .. }));
    contained_in_worker(&mut p, "NotBool", NOT_BOOL, |f| matches!(f, Fault::NotBool { .. }));
    contained_in_worker(&mut p, "Unknown", UNKNOWN_API, |f| matches!(f, Fault::Runtime { .. }));
    let stats = p.stats();
    assert!(stats.deaths >= 5 && stats.spawned == stats.deaths + 1, "{stats:?}");
    // The parent never allocated the hostile memory.
    assert!(rss_kib() < before + 200 * 1024, "parent RSS grew from {before} KiB to {} KiB", rss_kib());
}

#[test]
fn cpu_rlimit_kills_a_native_hang_when_the_wall_clock_is_generous() {
    let config =
        WorkerConfig { cpu_seconds_per_batch: 1, job_wall_ms: 10_000, ..WorkerConfig::new(WorkerCommand::new(WORKER)) };
    let mut p = WorkerPool::new(config).unwrap();
    // CPU time, not wall time, is limited here: on a busy machine a CPU second takes longer, so
    // the wall-clock kill must not be what stopped it.
    let t = contained_in_worker(&mut p, "BigInt", BIGINT, |f| matches!(f, Fault::WorkerCpu { limit_s: 1 }));
    assert!(t.starts_with("BigInt(block0): worker killed by its CPU-time limit (1 s per batch)"), "{t}");
    assert_eq!(p.stats().deaths, 1);
}

#[test]
fn a_program_that_kills_its_worker_at_load_time_is_reported_and_the_rest_run() {
    let mut p = pool();
    p.check(&fine()).unwrap();
    let first = live_worker(&p);
    let src = "# TopBomb(?b: block) — x\nXS = [0] * 2000000000\ndef holds(state, objects):\n    return True\n";
    let s = state(2, &[("block0", "x", 0.9), ("block1", "x", 0.7)]);
    let (set, _) = NspSet::from_programs(types(), [program("TopBomb", src), fine()]).unwrap();
    let e = Session::new(&s, &set, SessionConfig::default()).unwrap().evaluate(&mut p, |_, q| vec![Ok(true); q.len()]);
    assert_eq!(e.atoms.len(), 2);
    assert_eq!(e.errors.len(), 2, "{:?}", e.errors);
    for err in &e.errors {
        assert!(
            matches!(root(&err.fault), Fault::WorkerMemory { limit_bytes: 1_073_741_824, .. }),
            "{err}: the address-space limit must be what stopped the load"
        );
        assert!(err.to_string().starts_with("TopBomb(block") && err.to_string().contains("memory exhausted"), "{err}");
    }
    // The load killed the worker once; the failure is remembered rather than retried per job.
    assert!(!process_exists(first), "worker {first} survived loading TopBomb");
    assert_ne!(live_worker(&p), first);
    assert!(p.check(&program("TopBomb", src)).is_err());
    assert_eq!(p.stats().deaths, 1, "{:?}", p.stats());
}

#[test]
fn after_a_kill_the_rest_of_that_programs_jobs_are_skipped_not_rerun() {
    let mut p = pool();
    let s = state(3, &[]);
    let (set, _) = NspSet::from_programs(types(), [program("BigList", &hostile("BigList", BIG_LIST))]).unwrap();
    let e = Session::new(&s, &set, SessionConfig::default()).unwrap().evaluate(&mut p, |_, q| vec![Ok(true); q.len()]);
    let faults: Vec<&Fault> = e.errors.iter().map(|e| &e.fault).collect();
    assert!(matches!(faults[0], Fault::WorkerMemory { .. }), "{faults:?}");
    assert!(
        faults[1..].iter().all(|f| matches!(f, Fault::Skipped { cause } if cause.contains("BigList(block0)"))),
        "{faults:?}"
    );
    assert_eq!(p.stats().deaths, 1);
}

fn load_error(name: &str, text: &str) -> String {
    NspProgram::parse(name, text, &types(), &Limits::default()).expect_err(name).to_string()
}

#[test]
fn malformed_programs_are_refused_before_running() {
    let parens = format!("    return {}True{}", "(".repeat(10_000), ")".repeat(10_000));
    let t = load_error("Nested", &hostile("Nested", &parens));
    assert!(t.starts_with("Nested:3:") && t.contains("brackets nest 65 deep; the limit is 64"), "{t}");
    let t = load_error(
        "Arity",
        "# Arity(?b: block) — x\ndef holds(state, objects):\n    a, b = objects\n    return True\n",
    );
    assert_eq!(t, "Arity:3:5: the header declares 1 parameter(s) but the code unpacks 2 from `objects`");
    let t = load_error("Arity2", "# Arity2(?b: block) — x\ndef holds(state):\n    return True\n");
    assert!(t.contains("must be `def holds(state, objects)`: it takes 1 parameter(s)"), "{t}");
    let t = load_error(
        "Loads",
        "# Loads(?b: block) — x\nload('evil.star', 'x')\ndef holds(state, objects):\n    return True\n",
    );
    assert_eq!(t, "Loads:2:6: `load(...)` is not allowed: a predicate program is one self-contained file");
    let t = load_error("Spin", &hostile("Spin", "    while True:\n        pass\n    return True"));
    assert!(t.contains("Spin:3:5") && t.contains("for _ in range"), "{t}");
    let t = load_error("NoHolds", "# NoHolds(?b: block) — x\ndef other(state, objects):\n    return True\n");
    assert!(t.contains("no `def holds(state, objects):`"), "{t}");
    let t = load_error("BadType", "# BadType(?b: brick) — x\ndef holds(state, objects):\n    return True\n");
    assert!(
        t.contains("parameter type `brick` does not exist; the types are: robot, block, jug, coffee_machine"),
        "{t}"
    );
    let t = load_error("BadTypeName", &hostile("BadTypeName", "    return len(state.get_objects(_brick_type)) > 0"));
    assert!(t.contains("`_brick_type` names type `brick`"), "{t}");
    let own = hostile("OwnName", "    _tmp_type = 1\n    return _tmp_type == 1");
    assert!(NspProgram::parse("OwnName", &own, &types(), &Limits::default()).is_ok());
    let t = load_error("Syntax", &hostile("Syntax", "    return (1 +"));
    assert!(t.starts_with("Syntax:4:1: syntax error: Parse error: unexpected new line"), "{t}");
    let big =
        format!("# Big(?b: block) — x\n{}def holds(state, objects):\n    return True\n", "# padding\n".repeat(4000));
    assert!(load_error("Big", &big).contains("the limit is 32768"));
}

#[test]
fn a_program_that_calls_an_unknown_function_fails_to_compile_with_its_name() {
    let mut e = LocalEngine::new(Limits::default()).unwrap();
    let p = program("Np", &hostile("Np", "    return numpy.mean([1]) > 0"));
    let err = e.check(&p).unwrap_err().to_string();
    assert!(err.contains("numpy"), "{err}");
    let mut w = pool();
    assert!(w.check(&p).unwrap_err().to_string().contains("numpy"));
}

#[test]
fn the_deepest_allowed_recursion_fits_the_evaluation_stack() {
    let limits = Limits { max_callstack: 1000, ..Limits::default() };
    let body = |n: u32| {
        format!(
            "    def f(n):\n        if n == 0:\n            return True\n        return f(n - 1)\n    return f({n})"
        )
    };
    let mut local = LocalEngine::new(limits.clone()).unwrap();
    let config = WorkerConfig { limits, ..WorkerConfig::new(WorkerCommand::new(WORKER)) };
    let mut worker = WorkerPool::new(config).unwrap();
    for engine in [&mut local as &mut dyn Engine, &mut worker] {
        let e = run(engine, "Deep", &body(990));
        assert!(e.errors.is_empty(), "{:?}", e.errors);
        assert_eq!(e.atoms.len(), 2);
        contained(engine, "TooDeep", &body(1000), |f| matches!(f, Fault::CallStackLimit { limit: 1000 }));
    }
    assert_eq!(worker.stats().deaths, 0);
}

#[test]
fn a_worker_command_that_does_not_speak_the_protocol_is_reported() {
    // `/bin/true` exits at once: depending on timing the pool sees its output end or its
    // stdin closed; both must be reported as an unavailable worker.
    for (cmd, expect) in
        [("/bin/true", "its output ended|did not accept input"), ("/nonexistent/worker", "cannot start")]
    {
        let mut p = WorkerPool::new(WorkerConfig::new(WorkerCommand::new(cmd))).unwrap();
        let e = run(&mut p, "Any", "    return True");
        assert_eq!(e.errors.len(), 2);
        let t = e.errors[0].to_string();
        let mentioned = expect.split('|').any(|x| t.contains(x));
        assert!(matches!(e.errors[0].fault, Fault::WorkerUnavailable { .. }) && mentioned, "{t}");
        // Nothing that failed the handshake is kept or counted as a worker.
        assert_eq!(p.worker_pids(), vec![None], "{cmd}");
        assert_eq!((p.stats().spawned, p.stats().deaths), (0, 0), "{cmd}");
    }
}
