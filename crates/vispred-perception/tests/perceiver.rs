//! The orchestrator: batching, context passed to backends, flips, replay, error handling and
//! determinism of atoms and cache contents.

mod common;

use std::sync::{Arc, Mutex};

use common::*;
use vispred_core::{BBox, Classifier, Colour, GroundAtom, State};
use vispred_nsp::{Answer, Fault, Limits, LocalEngine, NspProgram, NspSet};
use vispred_perception::{
    AssertionRequest, Backend, BackendError, Cache, Perceiver, PerceiverConfig, PerceptionError, ReplayBackend,
    SimBackend, SimConfig,
};

/// `IsColour(?b: block)`: asks whether a block is red.
fn is_red() -> Arc<NspProgram> {
    program(
        "IsRed",
        "# IsRed(?b: block) — the block is red\n\
         def holds(state, objects):\n    b, = objects\n    \
         return state.evaluate_simple_assertion(f\"{b.id_name} is red\", state.crop_to_objects([b]))\n",
    )
}

fn on() -> Arc<NspProgram> {
    program(
        "On",
        "# On(?a: block, ?b: block) — a rests on b\n\
         def holds(state, objects):\n    a, b = objects\n    if a == b:\n        return False\n    \
         return state.evaluate_simple_assertion(f\"{a.id_name} is on {b.id_name}\", state.crop_to_objects([a, b]))\n",
    )
}

fn sim(config: SimConfig) -> Arc<SimBackend> {
    Arc::new(SimBackend::new("test", Arc::new(TestJudge), config).unwrap())
}

fn perceiver(
    programs: Vec<Arc<NspProgram>>,
    backend: Arc<dyn Backend>,
    cache: Option<Arc<Cache>>,
    n: usize,
) -> Perceiver {
    let (set, _) = NspSet::from_programs(types(), programs).unwrap();
    let engine = Box::new(LocalEngine::new(Limits::default()).unwrap());
    let config = PerceiverConfig { max_per_request: n, ..PerceiverConfig::default() };
    Perceiver::new(set, engine, backend, cache, config).unwrap()
}

/// What a request looked like: its size, previous action, previous values, previous image box.
type Seen = (usize, Option<String>, Vec<Option<bool>>, Option<BBox>);

/// Records requests and answers `true` (or gives `short` fewer answers than asked).
struct Recorder {
    seen: Mutex<Vec<Seen>>,
    short: usize,
}

impl Backend for Recorder {
    fn namespace(&self) -> String {
        "recorder".into()
    }
    fn describe(&self) -> String {
        "recorder".into()
    }
    fn answer(&self, r: &AssertionRequest<'_>) -> Result<Vec<Answer>, BackendError> {
        let prev: Vec<Option<bool>> = r.assertions.iter().map(|a| a.prev_value).collect();
        self.seen.lock().unwrap().push((r.assertions.len(), r.prev_action.map(str::to_string), prev, r.prev_image_box));
        Ok(vec![Ok(true); r.assertions.len().saturating_sub(self.short)])
    }
}

#[test]
fn requests_hold_at_most_n_assertions() {
    let s = state(4, &[]);
    let rec = Arc::new(Recorder { seen: Mutex::new(Vec::new()), short: 0 });
    let p = perceiver(vec![on()], rec.clone(), None, 5);
    let a = p.abstract_state(&s).unwrap();
    // 4 x 4 tuples, minus the 4 with a == b: 12 assertions in one round.
    assert_eq!(a.assertions.len(), 12);
    assert_eq!(a.requests, 3);
    let sizes: Vec<usize> = rec.seen.lock().unwrap().iter().map(|r| r.0).collect();
    assert_eq!(sizes, [5, 5, 2]);
    // The default of 10 makes it two requests.
    let p = perceiver(vec![on()], rec, None, 10);
    assert_eq!(p.abstract_state(&s).unwrap().requests, 2);
}

#[test]
fn context_carries_the_previous_action_image_and_truth_values() {
    let prev = state(2, &[]);
    let s = with_history(state(2, &[]), prev, "Pick(robby:robot, block0:block)");
    let rec = Arc::new(Recorder { seen: Mutex::new(Vec::new()), short: 0 });
    let p = perceiver(vec![is_red()], rec.clone(), None, 10);
    let a = p.abstract_state(&s).unwrap();
    assert_eq!(a.atoms().len(), 2);
    assert_eq!((a.requests, a.context_requests), (1, 1));
    let seen = rec.seen.lock().unwrap();
    // First the previous state (no history of its own), then the current one.
    assert_eq!(seen.len(), 2);
    assert_eq!((seen[0].1.as_deref(), seen[0].2.as_slice()), (None, &[None, None][..]));
    assert_eq!(seen[1].1.as_deref(), Some("Pick(robby:robot, block0:block)"));
    assert_eq!(seen[1].2, [Some(true), Some(true)]);
    // block0 and block1 are objects 1 and 2: their boxes in the previous image.
    assert_eq!(seen[1].3, Some(BBox { left: 8, lower: 6, right: 23, upper: 15 }));
}

#[test]
fn a_reply_with_too_few_answers_fails_only_the_unanswered_assertions() {
    let s = state(3, &[]);
    let rec = Arc::new(Recorder { seen: Mutex::new(Vec::new()), short: 1 });
    let p = perceiver(vec![is_red()], rec, None, 10);
    let a = p.abstract_state(&s).unwrap();
    assert_eq!(a.atoms().len(), 2);
    assert_eq!(a.errors().len(), 1);
    let e = a.errors()[0].to_string();
    assert!(
        e.starts_with(
            "IsRed(block2): assertion `block2 is red` could not be answered: the backend's reply had no answer"
        ),
        "{e}"
    );
}

#[test]
fn unknown_phrasing_is_a_recorded_error_not_a_false() {
    let s = state(1, &[]);
    let wood = program(
        "Wooden",
        "# Wooden(?b: block) — x\ndef holds(state, objects):\n    \
         return state.evaluate_simple_assertion(f\"{objects[0].id_name} is made of wood\", state.crop_to_objects(objects))\n",
    );
    let p = perceiver(vec![wood], sim(SimConfig::default()), None, 10);
    let a = p.abstract_state(&s).unwrap();
    assert!(a.atoms().is_empty());
    assert_eq!(a.evaluation.truth(&GroundAtom::new(vispred_core::PredicateId(0), &[id(&s, "block0")])), None);
    assert!(
        matches!(&a.errors()[0].fault, Fault::Assertion { text, message } if text == "block0 is made of wood" && message.contains("vocabulary"))
    );
    // A relation the environment cannot judge is an error too.
    let touch = program(
        "Touch",
        "# Touch(?b: block) — x\ndef holds(state, objects):\n    \
         return state.evaluate_simple_assertion(f\"{objects[0].id_name} is touching jug0\", state.crop_to_objects(objects))\n",
    );
    let p = perceiver(vec![touch], sim(SimConfig::default()), None, 10);
    let e = p.abstract_state(&s).unwrap().errors()[0].to_string();
    assert!(e.contains("the environment cannot judge touching(block0, jug0)"), "{e}");
    // The strict classifier interface refuses a state with failed predicates.
    assert!(matches!(p.classify(&s), Err(PerceptionError::Predicates { errors, .. }) if errors.len() == 1));
}

fn coloured(n: usize) -> State {
    let set: Vec<(String, f64)> = (0..n)
        .map(|i| (format!("block{i}"), colour_code(if i % 3 == 0 { Colour::Red } else { Colour::Blue })))
        .collect();
    let set: Vec<(&str, &str, f64)> = set.iter().map(|(o, c)| (o.as_str(), "colour", *c)).collect();
    state(n, &set)
}

#[test]
fn error_rate_flips_deterministically_and_independently_of_order() {
    let s = coloured(12);
    let truth = perceiver(vec![is_red()], sim(SimConfig::uniform(1, 0.0)), None, 10).classify(&s).unwrap();
    assert_eq!(truth.len(), 4);
    let noisy = |seed| perceiver(vec![is_red()], sim(SimConfig::uniform(seed, 0.5)), None, 3).classify(&s).unwrap();
    let a = noisy(7);
    assert_eq!(a, noisy(7));
    assert_ne!(a, truth);
    assert_ne!(a, noisy(8));
    // Asking in a different batching (and so order) gives the same flips.
    let b = perceiver(vec![is_red()], sim(SimConfig::uniform(7, 0.5)), None, 1).classify(&s).unwrap();
    assert_eq!(a, b);
    assert!(SimBackend::new("x", Arc::new(TestJudge), SimConfig::uniform(0, 1.5)).is_err());
}

#[test]
fn same_programs_states_and_seed_give_identical_atoms_and_cache_contents() {
    let states: Vec<State> = (3..6).map(coloured).collect();
    let run = |order: &[usize]| {
        let cache = Arc::new(Cache::in_memory().unwrap());
        let p = perceiver(vec![is_red(), on()], sim(SimConfig::uniform(3, 0.2)), Some(cache.clone()), 10);
        let atoms: Vec<Vec<GroundAtom>> =
            order.iter().map(|&i| p.abstract_state(&states[i]).unwrap().evaluation.atoms).collect();
        let mut by_state = vec![Vec::new(); states.len()];
        for (k, &i) in order.iter().enumerate() {
            by_state[i] = atoms[k].clone();
        }
        (by_state, cache.assertion_rows().unwrap())
    };
    let (a1, c1) = run(&[0, 1, 2]);
    let (a2, c2) = run(&[2, 0, 1]);
    assert_eq!(a1, a2);
    assert_eq!(c1, c2);
    assert!(!c1.is_empty());
    assert!(c1.iter().all(|r| r.key.namespace.starts_with("sim4:test:seed=3:profile=uniform(0.2)#")));
}

#[test]
fn replay_answers_from_the_cache_and_a_miss_is_an_error() {
    let s = coloured(3);
    let dir = std::env::temp_dir().join(format!("vispred-replay-{}", std::process::id()));
    let cache = Arc::new(Cache::open(&dir.join("c.sqlite")).unwrap());
    let live = sim(SimConfig::default());
    let namespace = live.namespace();
    let recorded = perceiver(vec![is_red()], live, Some(cache.clone()), 10).abstract_state(&s).unwrap();
    let replay = Arc::new(ReplayBackend::new(cache.clone(), &namespace));
    let replayed = perceiver(vec![is_red()], replay.clone(), None, 10).abstract_state(&s).unwrap();
    assert_eq!(replayed.evaluation.atoms, recorded.evaluation.atoms);
    assert!(replayed.errors().is_empty());
    // A state never seen: every assertion misses.
    let other = coloured(4);
    let missed = perceiver(vec![is_red()], replay, None, 10).abstract_state(&other).unwrap();
    assert_eq!(missed.errors().len(), 4);
    assert!(
        missed.errors()[0]
            .to_string()
            .contains("not in the perception cache (replaying `sim4:test:seed=0:profile=perfect#")
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

struct Down;

impl Backend for Down {
    fn namespace(&self) -> String {
        "down".into()
    }
    fn describe(&self) -> String {
        "down".into()
    }
    fn answer(&self, _: &AssertionRequest<'_>) -> Result<Vec<Answer>, BackendError> {
        Err(BackendError::Other("connection refused".into()))
    }
}

#[test]
fn a_failed_request_fails_the_abstraction_and_caches_nothing() {
    let cache = Arc::new(Cache::in_memory().unwrap());
    let p = perceiver(vec![is_red()], Arc::new(Down), Some(cache.clone()), 10);
    let e = p.abstract_state(&coloured(2)).unwrap_err();
    assert_eq!(e.to_string(), "perception backend: connection refused");
    assert!(cache.assertion_rows().unwrap().is_empty());
}

#[test]
fn another_set_can_be_evaluated_with_the_same_perceiver_and_reported() {
    let s = coloured(2);
    let p = perceiver(vec![is_red()], sim(SimConfig::default()), None, 10);
    let (other, preds) = NspSet::from_programs(types(), [on(), is_red()]).unwrap();
    let a = p.abstract_state_with(&other, &s).unwrap();
    assert_eq!(a.atoms().len(), 1);
    let report = vispred_perception::format_abstraction(&a, &preds, &s, &p.backend().describe());
    // Each atom with the questions behind it, and each question with the atom that asked it,
    // all naming objects as the image labels and PDDL do.
    let expected = "atoms that hold (1):\n  (IsRed block0)\n      asked \"block0 is red\" -> true\nassertions asked (4, 1 request(s) to simulated perception (test judge, profile perfect)):\n  \"block0 is on block1\" [crop 0,0 to 53,45] -> false; asked for (On block0 block1)\n";
    assert!(report.starts_with(expected), "{report}");
    assert!(report.contains("\"block0 is red\" [crop 0,0 to 45,43] -> true; asked for (IsRed block0)\n"), "{report}");
}
