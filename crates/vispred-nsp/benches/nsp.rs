//! NSP runtime benchmarks (`cargo bench -p vispred-nsp`): per-call cost of a trivial
//! feature-threshold predicate in process and through the worker, abstracting one state with
//! 10 predicates over 6 objects, and a check that a state's assertions form one batch.

use std::sync::Arc;
use std::time::{Duration, Instant};

use vispred_core::{Args, BBox, Feature, ObjectId, Objects, Observation, State, TypeTable};
use vispred_nsp::worker::{WorkerCommand, WorkerConfig, WorkerPool};
use vispred_nsp::{Answers, CallOutcome, Engine, Job, Limits, LocalEngine, NspProgram, NspSet, Session, SessionConfig};

fn types() -> Arc<TypeTable> {
    let mut t = TypeTable::new();
    let v = Feature::visible;
    t.add_with_features("robot", None, vec![v("x"), v("y"), v("fingers")]).unwrap();
    t.add_with_features("block", None, vec![v("x"), v("y"), v("z")]).unwrap();
    Arc::new(t)
}

/// A robot and `blocks` blocks with distinct features and a synthetic observation.
fn state(types: &Arc<TypeTable>, blocks: usize) -> State {
    let mut o = Objects::new();
    o.add("robby", types.get("robot").unwrap(), 1).unwrap();
    for b in 0..blocks {
        o.add(&format!("block{b}"), types.get("block").unwrap(), 2 + b as u32).unwrap();
    }
    let n = o.len() as u32;
    let o = Arc::new(o);
    let mut s = State::zeros(types.clone(), o.clone());
    for (id, obj) in o.iter() {
        for (k, f) in types.ty(obj.ty).features.iter().enumerate() {
            s.set(id, &f.name, (id.0 as f64 * 0.37 + k as f64 * 0.11) % 1.0).unwrap();
        }
    }
    let bboxes = (0..n).map(|i| Some(BBox { left: 8 * i, lower: 4, right: 8 * i + 7, upper: 11 })).collect();
    let (w, h) = (8 * n + 8, 16);
    s.observation = Some(Arc::new(Observation {
        width: w,
        height: h,
        rgb: vec![0; (w * h * 3) as usize],
        labelled: vec![0; (w * h * 3) as usize],
        mask: vec![0; (w * h) as usize],
        bboxes,
    }));
    s
}

fn program(types: &Arc<TypeTable>, name: &str, text: &str) -> Arc<NspProgram> {
    Arc::new(NspProgram::parse(name, text, types, &Limits::default()).unwrap())
}

const TRIVIAL: &str =
    "# High(?b: block) — z above 0.1\ndef holds(state, objects):\n    return state.get(objects[0], \"z\") > 0.1\n";

/// The median of `reps` timings of `f`, after one warm-up run.
fn median(reps: usize, mut f: impl FnMut() -> Duration) -> Duration {
    f();
    let mut t: Vec<Duration> = (0..reps).map(|_| f()).collect();
    t.sort();
    t[reps / 2]
}

fn per_call(engine: &mut dyn Engine, state: &State, programs: &[Arc<NspProgram>], jobs: &[Job]) -> Duration {
    let answers = Answers::new();
    let start = Instant::now();
    let out = engine.run(state, programs, jobs, &answers);
    let took = start.elapsed();
    assert!(out.iter().all(|o| matches!(o, CallOutcome::Value(_))), "{:?}", out.first());
    took / jobs.len() as u32
}

/// Ten predicates of arity 1 and 2 over a robot and five blocks (feature tests only).
fn ten_predicates(types: &Arc<TypeTable>) -> Vec<Arc<NspProgram>> {
    let unary = [
        ("High", "state.get(b, 'z') > 0.1"),
        ("Low", "state.get(b, 'z') <= 0.1"),
        ("Left", "state.get(b, 'x') < 0.5"),
        ("Far", "math.sqrt(state.get(b, 'x') ** 2 + state.get(b, 'y') ** 2) > 0.6"),
        ("Middle", "0.2 < state.get(b, 'y') < 0.8"),
    ];
    let binary = [
        ("Above", "state.get(a, 'z') > state.get(b, 'z')"),
        ("LeftOf", "state.get(a, 'x') < state.get(b, 'x')"),
        ("Near", "a != b and abs(state.get(a, 'x') - state.get(b, 'x')) < 0.2"),
        (
            "Stacked",
            "a != b and abs(state.get(a, 'x') - state.get(b, 'x')) < 0.05 and state.get(a, 'z') > state.get(b, 'z')",
        ),
    ];
    let mut out: Vec<Arc<NspProgram>> = unary
        .iter()
        .map(|(n, e)| {
            program(
                types,
                n,
                &format!("# {n}(?b: block) — x\ndef holds(state, objects):\n    b, = objects\n    return {e}\n"),
            )
        })
        .collect();
    out.extend(binary.iter().map(|(n, e)| {
        program(
            types,
            n,
            &format!(
                "# {n}(?a: block, ?b: block) — x\ndef holds(state, objects):\n    a, b = objects\n    return {e}\n"
            ),
        )
    }));
    out.push(program(
        types,
        "GripperOpen",
        "# GripperOpen(?r: robot) — x\ndef holds(state: State, objects: Sequence[Object]) -> bool:\n    robot, = objects\n    return state.get(robot, 'fingers') > 0.5\n",
    ));
    out
}

fn abstract_once(engine: &mut dyn Engine, state: &State, set: &NspSet) -> (Duration, usize) {
    let start = Instant::now();
    let e =
        Session::new(state, set, SessionConfig::default()).unwrap().evaluate(engine, |_, q| vec![Ok(true); q.len()]);
    assert!(e.errors.is_empty(), "{:?}", e.errors);
    (start.elapsed(), e.values.len())
}

fn main() {
    let types = types();
    let worker = || {
        let cmd = WorkerCommand::new(env!("CARGO_BIN_EXE_vispred-nsp-worker"));
        WorkerPool::new(WorkerConfig::new(cmd)).unwrap()
    };
    let mut local = LocalEngine::new(Limits::default()).unwrap();
    let mut pool = worker();

    // 1. A trivial threshold predicate: 10 000 calls in one batch (100 blocks x 100 repeats).
    let big = state(&types, 100);
    let trivial = vec![program(&types, "High", TRIVIAL)];
    let jobs: Vec<Job> =
        (0..10_000).map(|i| Job { program: 0, args: Args::new(&[ObjectId(1 + (i % 100) as u32)]) }).collect();
    let in_process = median(9, || per_call(&mut local, &big, &trivial, &jobs));
    let single = median(51, || per_call(&mut local, &big, &trivial, &jobs[..1]));
    let through_worker = median(9, || per_call(&mut pool, &big, &trivial, &jobs));
    let worker_single = median(51, || per_call(&mut pool, &big, &trivial, &jobs[..1]));
    println!("trivial threshold predicate, in process:     {:>8.3} µs/call (batch of 10 000)", micros(in_process));
    println!("                             in process:     {:>8.3} µs for a batch of one call", micros(single));
    println!("                             through worker: {:>8.3} µs/call (batch of 10 000)", micros(through_worker));
    println!("                             through worker: {:>8.3} µs for a batch of one call", micros(worker_single));

    // 2. One state, 10 predicates, 6 objects (a robot and 5 blocks): all type-consistent tuples.
    let six = state(&types, 5);
    let (set, _) = NspSet::from_programs(types.clone(), ten_predicates(&types)).unwrap();
    let mut calls = 0;
    let abs_local = median(51, || {
        let (t, n) = abstract_once(&mut local, &six, &set);
        calls = n;
        t
    });
    let abs_worker = median(51, || abstract_once(&mut pool, &six, &set).0);
    println!(
        "abstract one state (10 predicates, 6 objects, {calls} evaluations), in process:     {:>8.3} ms",
        millis(abs_local)
    );
    println!(
        "abstract one state (10 predicates, 6 objects, {calls} evaluations), through worker: {:>8.3} ms",
        millis(abs_worker)
    );

    // 3. Assertions: every program's assertion on a state arrives in one round, i.e. one batch.
    let asking = program(
        &types,
        "IsRed",
        "# IsRed(?b: block) — x\ndef holds(state, objects):\n    b, = objects\n    if state.get(b, 'z') < 0.0:\n        return False\n    return state.evaluate_simple_assertion(f\"{b.id_name} is red\", state.crop_to_objects([b]))\n",
    );
    let (set, _) = NspSet::from_programs(types.clone(), [asking]).unwrap();
    let mut batches = Vec::new();
    let start = Instant::now();
    let e = Session::new(&six, &set, SessionConfig::default()).unwrap().evaluate(&mut local, |_, q| {
        batches.push(q.len());
        vec![Ok(true); q.len()]
    });
    let took = start.elapsed();
    assert_eq!(batches, vec![5], "one batch of 5 assertions per state");
    assert_eq!(e.atoms.len(), 5);
    println!(
        "assertion batching: {} assertions in {} batch(es) per state, {} rounds, {:.3} ms",
        batches[0],
        batches.len(),
        e.rounds,
        millis(took)
    );
    println!("worker pool: {:?}", pool.stats());
}

fn micros(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

fn millis(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}
