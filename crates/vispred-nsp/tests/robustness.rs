//! Arbitrary text never panics the loader, and the worker and in-process engines agree.

mod common;

use common::*;
use proptest::prelude::*;
use vispred_nsp::worker::{WorkerCommand, WorkerConfig, WorkerPool};
use vispred_nsp::{Limits, LocalEngine, NspProgram, NspSet, Session, SessionConfig, normalise::normalise};

const PIECES: [&str; 44] = [
    "def",
    " holds",
    "(",
    ")",
    ":",
    "\n",
    "    ",
    "x",
    "**",
    " is ",
    "not",
    "None",
    "<",
    "<=",
    "for",
    " in ",
    ",",
    "=",
    "'",
    "\"",
    "f\"{",
    "}",
    "import",
    "from",
    "typing",
    "math",
    "assert",
    "—",
    "é",
    "#",
    "\\",
    "[",
    "]",
    "{",
    "objects",
    "state",
    "\"\"\"",
    "# P(?b: block) — x\n",
    "return",
    "lambda",
    "-",
    "not in",
    "0.5",
    "load(",
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn normaliser_never_panics_on_any_text(src in "\\PC{0,120}") {
        let _ = normalise(&src);
    }

    #[test]
    fn loader_never_panics_on_python_like_fragments(parts in prop::collection::vec(prop::sample::select(PIECES.to_vec()), 0..50)) {
        let src: String = parts.concat();
        let _ = normalise(&src);
        let _ = NspProgram::parse("p", &src, &types(), &Limits::default());
        let framed = format!("# P(?b: block) — x\ndef holds(state, objects):\n    {src}\n");
        let _ = NspProgram::parse("p", &framed, &types(), &Limits::default());
    }
}

#[test]
fn worker_and_in_process_engines_give_the_same_evaluation() {
    let names = ["GripperOpen", "Holding", "IsBlack", "JugTilted", "RobotHolding", "JugInMachine", "Near"];
    let (set, _) = NspSet::from_programs(types(), names.iter().map(|n| program_file(n))).unwrap();
    let s = state(3, &[("robby", "fingers", 0.0), ("block0", "x", 0.3), ("block1", "x", 0.35), ("jug0", "rot", 0.4)]);
    let answer = |_: &vispred_core::State, qs: &[&vispred_nsp::QueryRecord]| {
        qs.iter().map(|q| Ok(q.query.text.len() % 2 == 0)).collect::<Vec<_>>()
    };
    let mut local = LocalEngine::new(Limits::default()).unwrap();
    let a = Session::new(&s, &set, SessionConfig::default()).unwrap().evaluate(&mut local, answer);
    let config =
        WorkerConfig { workers: 2, ..WorkerConfig::new(WorkerCommand::new(env!("CARGO_BIN_EXE_vispred-nsp-worker"))) };
    let mut pool = WorkerPool::new(config).unwrap();
    let b = Session::new(&s, &set, SessionConfig::default()).unwrap().evaluate(&mut pool, answer);
    assert!(a.errors.is_empty(), "{:?}", a.errors);
    assert_eq!(a, b);
    assert!(!a.atoms.is_empty() && !a.queries.is_empty());
    assert_eq!(pool.stats().spawned, 2);
}
