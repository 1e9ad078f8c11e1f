//! Confidences through the perceiver and the cache, abstracting only wanted atoms, and
//! re-asking from another view.

mod common;

use std::sync::{Arc, Mutex};

use common::*;
use vispred_core::{BBox, Colour, GroundAtom, PredicateId, State};
use vispred_nsp::{Answer, Limits, LocalEngine, NspProgram, NspSet};
use vispred_perception::{
    AnswerSource, AssertionRequest, Backend, BackendError, Cache, Judged, Perceiver, PerceiverConfig, ReplayBackend,
    widen,
};

fn is_red() -> Arc<NspProgram> {
    program(
        "IsRed",
        "# IsRed(?b: block) — the block is red\n\
         def holds(state, objects):\n    b, = objects\n    \
         return state.evaluate_simple_assertion(f\"{b.id_name} is red\", state.crop_to_objects([b]))\n",
    )
}

/// Asks two questions one after another: both blocks red.
fn both_red() -> Arc<NspProgram> {
    program(
        "BothRed",
        "# BothRed(?a: block, ?b: block) — both are red\n\
         def holds(state, objects):\n    a, b = objects\n    \
         if not state.evaluate_simple_assertion(f\"{a.id_name} is red\", state.crop_to_objects([a])):\n        \
         return False\n    \
         return state.evaluate_simple_assertion(f\"{b.id_name} is red\", state.crop_to_objects([b]))\n",
    )
}

/// `IsRed`, `BothRed`, `NOT-IsRed` (predicates 0, 1, 2).
fn set() -> NspSet {
    let (mut set, mut table) = NspSet::from_programs(types(), [is_red(), both_red()]).unwrap();
    let red = table.get("IsRed").unwrap();
    let not = table.add(NspSet::negation_predicate("NOT-IsRed", table.pred(red))).unwrap();
    set.add_negation(not, "NOT-IsRed", red).unwrap();
    set
}

const RED: PredicateId = PredicateId(0);
const BOTH: PredicateId = PredicateId(1);
const NOT_RED: PredicateId = PredicateId(2);

/// Answers whether a block is red from the colours it was made with; its confidence is a
/// function of the block's digit and the view. Records (text, crop, view) asked.
struct Judging {
    red: Vec<bool>,
    seen: Mutex<Vec<(String, BBox, u32)>>,
    nan_for: Option<&'static str>,
}

impl Judging {
    fn new(red: Vec<bool>) -> Arc<Self> {
        Arc::new(Judging { red, seen: Mutex::new(Vec::new()), nan_for: None })
    }
    fn confidence(text: &str, view: u32) -> f64 {
        let digit = text.as_bytes()[5] - b'0';
        0.55 + 0.1 * f64::from(digit) + 0.01 * f64::from(view)
    }
}

impl Backend for Judging {
    fn namespace(&self) -> String {
        "judging".into()
    }
    fn describe(&self) -> String {
        "judging".into()
    }
    fn answer(&self, r: &AssertionRequest<'_>) -> Result<Vec<Answer>, BackendError> {
        Ok(self.answer_judged(r)?.into_iter().map(|j| j.answer).collect())
    }
    fn answer_judged(&self, r: &AssertionRequest<'_>) -> Result<Vec<Judged>, BackendError> {
        let mut seen = self.seen.lock().unwrap();
        Ok(r.assertions
            .iter()
            .map(|a| {
                seen.push((a.text.clone(), a.crop, a.view));
                let block = usize::from(a.text.as_bytes()[5] - b'0');
                let confidence = match self.nan_for {
                    Some(t) if a.text == t => f64::NAN,
                    _ => Self::confidence(&a.text, a.view).min(1.7),
                };
                Judged { answer: Ok(self.red[block]), confidence }
            })
            .collect())
    }
}

fn perceiver(backend: Arc<dyn Backend>, cache: Option<Arc<Cache>>) -> Perceiver {
    let engine = Box::new(LocalEngine::new(Limits::default()).unwrap());
    Perceiver::new(set(), engine, backend, cache, PerceiverConfig::default()).unwrap()
}

fn scene() -> State {
    let set = [("block0", "colour", colour_code(Colour::Red)), ("block1", "colour", colour_code(Colour::Red))];
    state(3, &set)
}

fn atom(s: &State, pred: PredicateId, names: &[&str]) -> GroundAtom {
    GroundAtom::new(pred, &names.iter().map(|n| id(s, n)).collect::<Vec<_>>())
}

#[test]
fn confidences_reach_the_abstraction_and_a_rerun_from_the_cache_is_bit_identical() {
    let s = scene();
    let cache = Arc::new(Cache::in_memory().unwrap());
    let live = Judging::new(vec![true, true, false]);
    let first = perceiver(live.clone(), Some(cache.clone())).abstract_state(&s).unwrap();
    // Three distinct questions ("blockN is red"), asked once each.
    assert_eq!((first.questions(), live.seen.lock().unwrap().len()), (3, 3));
    for a in &first.assertions {
        assert_eq!(a.confidence, Judging::confidence(&a.query.text, 0));
        assert_eq!((a.source, a.view), (AnswerSource::Backend, 0));
    }
    let c = first.confidences();
    let (c0, c1, c2) = (Judging::confidence("block0", 0), Judging::confidence("block1", 0), 0.75);
    assert_eq!(c[&atom(&s, RED, &["block0"])], c0);
    assert_eq!(c[&atom(&s, NOT_RED, &["block2"])], c2, "a negation is as sure as its body");
    // BothRed(block1, block0) used both answers: the least of them.
    assert_eq!(c[&atom(&s, BOTH, &["block1", "block0"])], c0.min(c1));
    // BothRed(block2, block0) stopped at the first (false) answer: only that one counts.
    assert_eq!(c[&atom(&s, BOTH, &["block2", "block0"])], c2);
    assert_eq!(c.len(), 3 + 9 + 3);

    // The same from the cache alone, and through a replay: bit for bit.
    let down = Judging::new(vec![]);
    let again = perceiver(down.clone(), Some(cache.clone())).abstract_state(&s).unwrap();
    assert!(down.seen.lock().unwrap().is_empty());
    assert!(again.assertions.iter().all(|a| a.source == AnswerSource::Cache));
    let bits = |a: &vispred_perception::Abstraction| {
        a.assertions.iter().map(|q| (q.answer.clone(), q.confidence.to_bits())).collect::<Vec<_>>()
    };
    assert_eq!((bits(&again), &again.evaluation), (bits(&first), &first.evaluation));
    assert_eq!(again.questions(), 3);
    let replay = Arc::new(ReplayBackend::new(cache.clone(), "judging"));
    let replayed = perceiver(replay, None).abstract_state(&s).unwrap();
    assert_eq!(bits(&replayed), bits(&first));
    assert_eq!(replayed.confidences(), first.confidences());
}

#[test]
fn a_nan_confidence_is_an_error_answer_and_an_overlarge_one_is_clamped() {
    let s = scene();
    let cache = Arc::new(Cache::in_memory().unwrap());
    let mut j = Judging { red: vec![true, true, true], seen: Mutex::new(Vec::new()), nan_for: Some("block1 is red") };
    j.red[2] = false;
    let a = perceiver(Arc::new(j), Some(cache.clone())).abstract_state(&s).unwrap();
    let e = a.errors().iter().map(|e| e.to_string()).find(|e| e.starts_with("IsRed(block1)")).unwrap();
    assert!(e.contains("confidence in its answer is not a number"), "{e}");
    // block2's 0.75 is kept; nothing NaN or above 1 reaches the cache.
    let rows = cache.assertion_rows().unwrap();
    assert_eq!(rows.len(), 2);
    assert!(rows.iter().all(|r| (0.0..=1.0).contains(&r.confidence)));
    let clamped = Judging::new(vec![true; 10]);
    let s = state(10, &[]);
    let a = perceiver(clamped, None).abstract_atoms(&s, &[atom(&s, RED, &["block9"])]).unwrap();
    assert_eq!(a.assertions[0].confidence, 1.0);
}

#[test]
fn only_the_wanted_atoms_are_asked_about() {
    let s = scene();
    let cache = Arc::new(Cache::in_memory().unwrap());
    let full = perceiver(Judging::new(vec![true, true, false]), None).abstract_state(&s).unwrap();
    let live = Judging::new(vec![true, true, false]);
    let p = perceiver(live.clone(), Some(cache.clone()));
    let wanted = [atom(&s, NOT_RED, &["block2"]), atom(&s, BOTH, &["block0", "block1"])];
    let a = p.abstract_atoms(&s, &wanted).unwrap();
    let asked: Vec<String> = live.seen.lock().unwrap().iter().map(|q| q.0.clone()).collect();
    assert_eq!(asked, ["block2 is red", "block0 is red", "block1 is red"]);
    assert_eq!(a.questions(), 3);
    // The true ones among the evaluated calls (IsRed(block2), its negation, BothRed(block0, block1)).
    assert_eq!(a.atoms(), &[atom(&s, BOTH, &["block0", "block1"]), atom(&s, NOT_RED, &["block2"])]);
    assert_eq!(a.evaluation.values.len(), 3);
    for (atom, v) in &a.evaluation.values {
        assert_eq!(full.evaluation.truth(atom), Some(*v));
    }
    // Wanting one atom whose question is cached asks nothing new.
    let b = p.abstract_atoms(&s, &[atom(&s, RED, &["block0"])]).unwrap();
    assert_eq!((b.requests, b.questions(), live.seen.lock().unwrap().len()), (0, 1, 3));
    assert_eq!(b.assertions[0].source, AnswerSource::Cache);
}

#[test]
fn a_reask_asks_on_a_widened_crop_under_its_own_view_and_cache_key() {
    let s = scene();
    let cache = Arc::new(Cache::in_memory().unwrap());
    let live = Judging::new(vec![true, true, false]);
    let p = perceiver(live.clone(), Some(cache.clone()));
    let want = [atom(&s, RED, &["block2"])];
    let first = p.abstract_atoms(&s, &want).unwrap();
    let again = p.reask(&s, &want, 1).unwrap();
    let obs = s.observation.as_deref().unwrap();
    let crop0 = first.assertions[0].query.crop;
    assert_eq!(again.assertions[0].query.crop, widen(crop0, obs.width, obs.height, 1));
    assert_ne!(again.assertions[0].query.crop, crop0);
    assert_eq!((again.assertions[0].view, again.assertions[0].confidence), (1, Judging::confidence("block2", 1)));
    assert_eq!(again.confidences()[&want[0]], Judging::confidence("block2", 1));
    let seen: Vec<u32> = live.seen.lock().unwrap().iter().map(|q| q.2).collect();
    assert_eq!(seen, [0, 1]);
    // Both views are cached apart; asking either again costs nothing.
    assert_eq!(cache.assertion_rows().unwrap().len(), 2);
    p.reask(&s, &want, 1).unwrap();
    p.abstract_atoms(&s, &want).unwrap();
    assert_eq!(live.seen.lock().unwrap().len(), 2);
    // A second re-ask widens further.
    let third = p.reask(&s, &want, 2).unwrap();
    let (c1, c2) = (again.assertions[0].query.crop, third.assertions[0].query.crop);
    assert_eq!(c2, widen(crop0, obs.width, obs.height, 2));
    assert!(c2.left <= c1.left && c2.right >= c1.right && c2.lower <= c1.lower && c2.upper >= c1.upper);
}

#[test]
fn widening_adds_a_twentieth_of_the_crop_per_side_per_view_within_the_image() {
    let crop = BBox { left: 20, lower: 10, right: 29, upper: 14 };
    assert_eq!(widen(crop, 100, 50, 0), crop);
    assert_eq!(widen(crop, 100, 50, 1), BBox { left: 19, lower: 9, right: 30, upper: 15 });
    assert_eq!(widen(crop, 100, 50, 3), BBox { left: 18, lower: 9, right: 31, upper: 15 });
    // Past the fourth view the crops come round again.
    assert_eq!(widen(crop, 100, 50, 5), widen(crop, 100, 50, 1));
    assert_eq!(widen(crop, 100, 50, u32::MAX), widen(crop, 100, 50, 3));
    let big = BBox { left: 2, lower: 2, right: 97, upper: 47 };
    assert_eq!(widen(big, 100, 50, 4), BBox { left: 0, lower: 0, right: 99, upper: 49 }, "within the image");
}

fn sim(profile: &str) -> Arc<vispred_perception::SimBackend> {
    let profile = vispred_perception::PerceptionProfile::parse(profile, "test.toml").unwrap();
    let config = vispred_perception::SimConfig { seed: 4, profile };
    Arc::new(vispred_perception::SimBackend::new("test", Arc::new(TestJudge), config).unwrap())
}

#[test]
fn simulated_reasks_redraw_transient_misjudgements_but_not_persistent_ones() {
    let set: Vec<(String, f64)> = (0..12).map(|i| (format!("block{i}"), colour_code(Colour::Red))).collect();
    let set: Vec<(&str, &str, f64)> = set.iter().map(|(o, c)| (o.as_str(), "colour", *c)).collect();
    let s = state(12, &set);
    let atoms: Vec<GroundAtom> = (0..12).map(|i| atom(&s, RED, &[&format!("block{i}")])).collect();
    let values = |p: &Perceiver, view| {
        let a = p.reask(&s, &atoms, view).unwrap();
        assert!(a.confidences().values().all(|c| (0.0..=1.0).contains(c)));
        atoms.iter().map(|x| a.evaluation.truth(x)).collect::<Vec<_>>()
    };
    let transient = perceiver(sim("[rates]\ndefault = 0.5\n"), None);
    let first = values(&transient, 0);
    assert_ne!(first, vec![Some(true); 12], "some first looks are wrong");
    assert!((1..4).any(|v| values(&transient, v) != first), "re-asks draw afresh");
    let sticky = perceiver(sim("persistence = 1.0\n[rates]\ndefault = 0.5\n"), None);
    let first = values(&sticky, 0);
    assert_ne!(first, vec![Some(true); 12]);
    assert!((1..4).all(|v| values(&sticky, v) == first), "no re-ask undoes a persistent misjudgement");
    // Perfect perception stays certain.
    let perfect = perceiver(sim("[rates]\ndefault = 0.0\n"), None).abstract_state(&s).unwrap();
    assert!(perfect.confidences().values().all(|&c| c == 1.0) && !perfect.confidences().is_empty());
}

#[test]
fn the_report_shows_doubted_answers_with_their_confidence_and_reasks_with_their_view() {
    let s = scene();
    let p = perceiver(Judging::new(vec![true, true, false]), None);
    let (_, preds) = {
        let (mut set, mut table) = NspSet::from_programs(types(), [is_red(), both_red()]).unwrap();
        let red = table.get("IsRed").unwrap();
        let not = table.add(NspSet::negation_predicate("NOT-IsRed", table.pred(red))).unwrap();
        set.add_negation(not, "NOT-IsRed", red).unwrap();
        (set, table)
    };
    let a = p.reask(&s, &[atom(&s, RED, &["block2"])], 2).unwrap();
    let report = vispred_perception::format_abstraction(&a, &preds, &s, "judging");
    assert!(report.contains("\"block2 is red\" [crop "), "{report}");
    assert!(report.contains("-> false (confidence 0.77) from view 2; asked for (IsRed block2)"), "{report}");
}
