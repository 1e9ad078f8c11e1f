//! Simulated perception sees like a VLM: only what the assertion's crop shows, not objects
//! hidden by others, not unrendered states; and its mistakes belong to the question, so
//! paraphrases of one question are misjudged together.

mod common;

use std::sync::Arc;

use common::*;
use vispred_core::{BBox, Colour, Coverage, GroundAtom, PredicateId, State};
use vispred_nsp::{Fault, Limits, LocalEngine, NspProgram, NspSet};
use vispred_perception::{Perceiver, PerceiverConfig, PerceptionProfile, SimBackend, SimConfig};

fn perceiver(programs: Vec<Arc<NspProgram>>, config: SimConfig) -> Perceiver {
    let (set, _) = NspSet::from_programs(types(), programs).unwrap();
    let engine = Box::new(LocalEngine::new(Limits::default()).unwrap());
    let backend = Arc::new(SimBackend::new("test", Arc::new(TestJudge), config).unwrap());
    Perceiver::new(set, engine, backend, None, PerceiverConfig::default()).unwrap()
}

/// `OnCropped(?a: block, ?b: block)`: asks whether a is on b, showing the crop of `objs` only.
fn on_cropped_to(objs: &str) -> Arc<NspProgram> {
    program(
        "OnCropped",
        &format!(
            "# OnCropped(?a: block, ?b: block) — a rests on b\n\
             def holds(state, objects):\n    a, b = objects\n    if a == b:\n        return False\n    \
             return state.evaluate_simple_assertion(f\"{{a.id_name}} is on {{b.id_name}}\", state.crop_to_objects({objs}, margin=0))\n"
        ),
    )
}

fn profile(text: &str) -> PerceptionProfile {
    PerceptionProfile::parse(text, "test.toml").unwrap()
}

/// block0 rests on block1 (the judge's `on` is 1 + the object index below: block1 is object 2).
fn stacked() -> State {
    state(2, &[("block0", "on", 3.0)])
}

fn truth_of(p: &Perceiver, s: &State, pred: u32, args: &[&str]) -> Option<bool> {
    let a = p.abstract_state(s).unwrap();
    let ids: Vec<_> = args.iter().map(|n| id(s, n)).collect();
    a.evaluation.truth(&GroundAtom::new(PredicateId(pred), &ids))
}

#[test]
fn an_object_outside_the_crop_is_not_seen() {
    let s = stacked();
    // Cropped to both blocks, the relation is seen and judged.
    let both = perceiver(vec![on_cropped_to("[a, b]")], SimConfig::default());
    assert_eq!(truth_of(&both, &s, 0, &["block0", "block1"]), Some(true));
    // Cropped to block0 alone (no margin), block1 is outside the crop: a cautious "no".
    let wrong = perceiver(vec![on_cropped_to("[a]")], SimConfig::default());
    assert_eq!(truth_of(&wrong, &s, 0, &["block0", "block1"]), Some(false));
    // That "no" is a guess, under the perfect profile too: as unsure as an answer can be,
    // where the seen relation is certain.
    let atom = GroundAtom::new(PredicateId(0), &[id(&s, "block0"), id(&s, "block1")]);
    assert_eq!(wrong.abstract_state(&s).unwrap().confidences().get(&atom), Some(&0.5));
    assert_eq!(both.abstract_state(&s).unwrap().confidences().get(&atom), Some(&1.0));
    // Configured to say so, it is a per-assertion error naming the unseen object.
    let strict = SimConfig { seed: 0, profile: profile("[sight]\nunseen = \"error\"\n") };
    let p = perceiver(vec![on_cropped_to("[a]")], strict);
    let a = p.abstract_state(&s).unwrap();
    let ids = [id(&s, "block0"), id(&s, "block1")];
    assert_eq!(a.evaluation.truth(&GroundAtom::new(PredicateId(0), &ids)), None);
    let unseen =
        a.errors().iter().find(|e| e.objects == ["block0", "block1"]).expect("an error for OnCropped(block0, block1)");
    assert!(
        matches!(&unseen.fault, Fault::Assertion { text, message } if text == "block0 is on block1" && message.contains("cannot see block1 in the image crop")),
        "{unseen}"
    );
}

#[test]
fn how_much_must_be_inside_the_crop_is_configurable() {
    let s = stacked();
    // A crop holding half of block1's 8 columns: seen at the default 0.3, not at 0.6.
    let half = program(
        "OnHalf",
        "# OnHalf(?a: block, ?b: block) — x\n\
         def holds(state, objects):\n    a, b = objects\n    if a == b:\n        return False\n    \
         return state.evaluate_simple_assertion(f\"{a.id_name} is on {b.id_name}\", state.crop_to_objects([a], left_margin=0, lower_margin=0, top_margin=2, right_margin=4))\n",
    );
    let seen = perceiver(vec![half.clone()], SimConfig::default());
    assert_eq!(truth_of(&seen, &s, 0, &["block0", "block1"]), Some(true));
    let picky = SimConfig { seed: 0, profile: profile("[sight]\nmin_in_crop = 0.6\n") };
    assert_eq!(truth_of(&perceiver(vec![half], picky), &s, 0, &["block0", "block1"]), Some(false));
}

#[test]
fn a_mostly_occluded_object_is_not_seen() {
    let mut s = stacked();
    let mut obs = (**s.observation.as_ref().unwrap()).clone();
    // Every object shows all of its 64 pixels, except block1 (object 2): 64 of 400.
    obs.coverage = vec![Coverage { visible: 64, unoccluded: 64 }; s.objects.len()];
    obs.coverage[2].unoccluded = 400;
    s.observation = Some(Arc::new(obs));
    let p = perceiver(vec![on_cropped_to("[a, b]")], SimConfig::default());
    assert_eq!(truth_of(&p, &s, 0, &["block0", "block1"]), Some(false), "block1 is 84% hidden");
    let lenient = SimConfig { seed: 0, profile: profile("[sight]\nmin_visible = 0.1\n") };
    assert_eq!(truth_of(&perceiver(vec![on_cropped_to("[a, b]")], lenient), &s, 0, &["block0", "block1"]), Some(true));
}

#[test]
fn an_unrendered_state_cannot_be_asked_about() {
    let mut s = stacked();
    s.observation = None;
    let backend = SimBackend::new("test", Arc::new(TestJudge), SimConfig::default()).unwrap();
    let crop = BBox { left: 0, lower: 0, right: 10, upper: 10 };
    let e = backend.answer_text(&s, &s.fingerprint(), crop, "block0 is on block1").unwrap_err();
    assert!(e.contains("no image"), "{e}");
}

/// Three wordings of "is block k red?" and one of its negation.
fn paraphrases(k: &str) -> [String; 4] {
    [
        format!("{k} is red"),
        format!("the colour of {k} is red"),
        format!("{k} is a red block"),
        format!("{k} is not red"),
    ]
}

#[test]
fn paraphrases_of_one_question_are_misjudged_together_at_every_rate() {
    let blocks = 12;
    let set: Vec<(String, f64)> = (0..blocks)
        .map(|i| (format!("block{i}"), colour_code(if i % 2 == 0 { Colour::Red } else { Colour::Blue })))
        .collect();
    let set: Vec<(&str, &str, f64)> = set.iter().map(|(o, c)| (o.as_str(), "colour", *c)).collect();
    let s = state(blocks, &set);
    let fp = s.fingerprint();
    let crop = BBox { left: 0, lower: 0, right: s.observation.as_ref().unwrap().width - 1, upper: 47 };
    for rate in [0.0, 0.1, 0.3, 0.5, 0.9, 1.0] {
        for seed in 0..4 {
            let backend = SimBackend::new("test", Arc::new(TestJudge), SimConfig::uniform(seed, rate)).unwrap();
            let mut wrong = 0;
            for i in 0..blocks {
                let k = format!("block{i}");
                let [a, b, c, not] = paraphrases(&k).map(|t| backend.answer_text(&s, &fp, crop, &t).unwrap());
                assert!(a == b && b == c && not != a, "rate {rate}, seed {seed}, {k}: {a} {b} {c} {not}");
                wrong += usize::from(a != (i % 2 == 0));
            }
            if rate == 0.0 {
                assert_eq!(wrong, 0);
            } else if rate == 1.0 {
                assert_eq!(wrong, blocks);
            }
        }
    }
}

#[test]
fn relations_and_their_passive_wordings_are_misjudged_together() {
    let s = state(1, &[("block0", "held", 1.0)]);
    let fp = s.fingerprint();
    let crop = BBox { left: 0, lower: 0, right: 63, upper: 47 };
    let wordings = ["robby is holding block0", "block0 is held by robby", "the gripper of robby is grasping block0"];
    for seed in 0..40 {
        let backend = SimBackend::new("test", Arc::new(TestJudge), SimConfig::uniform(seed, 0.5)).unwrap();
        let answers: Vec<bool> = wordings.iter().map(|t| backend.answer_text(&s, &fp, crop, t).unwrap()).collect();
        assert!(answers.iter().all(|&x| x == answers[0]), "seed {seed}: {answers:?}");
    }
}

#[test]
fn the_profile_is_part_of_the_cache_namespace() {
    let a = SimBackend::new("test", Arc::new(TestJudge), SimConfig::default()).unwrap();
    let b = SimBackend::new("test", Arc::new(TestJudge), SimConfig::uniform(0, 0.05)).unwrap();
    let c = SimBackend::new(
        "test",
        Arc::new(TestJudge),
        SimConfig { seed: 0, profile: PerceptionProfile::load("uniform-5").unwrap() },
    )
    .unwrap();
    use vispred_perception::Backend;
    assert_ne!(a.namespace(), b.namespace());
    assert!(c.namespace().contains("profile=uniform-5#"), "{}", c.namespace());
    // `--error-rate 0.05` and the preset answer alike, so they share cached answers' content hash.
    assert_eq!(b.namespace().rsplit('#').next(), c.namespace().rsplit('#').next());
}
