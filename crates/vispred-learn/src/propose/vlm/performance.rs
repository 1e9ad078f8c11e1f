//! The operator-performance block (docs/design.md §3.2): what the current HLAs get wrong, for the S1 and
//! S2 prompts. Every recorded (state, ground skill) is classified by the model — a state where
//! the skill ran is a true positive if some HLA of the skill accepts it, else a false
//! negative; a state where it failed is a false positive if accepted, else a true negative —
//! and the block shows, per skill, the ground skills the model gets wrong, with example
//! states where it ran and where it failed although the model accepts it. S2 also shows what
//! each successful run led to. The number of images is steered into a range by showing more
//! or fewer ground skills and examples.
//!
//! The block is text plus the states whose images go with it; drawing the `state_k` labels on
//! the images is the caller's (it has the renderer).

use vispred_core::State;

use crate::data::{Dataset, StateIx};
use crate::operators::Record;

/// One classified record.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Example {
    /// The skill's name.
    pub skill: String,
    /// The ground skill as the prompt shows it (`Pick(robot, b1)`).
    pub key: String,
    pub state: StateIx,
    /// Where the skill led, for a successful run.
    pub next: Option<StateIx>,
    /// Whether the skill ran.
    pub positive: bool,
    /// Whether the current model accepts it.
    pub accepted: bool,
}

/// Which prompt the block is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Purpose {
    /// S1: tell successes from failures.
    Discrimination,
    /// S2: model what the skills change (successor states shown).
    Transitions,
}

/// Limits of the block (docs/design.md §3.2's defaults).
#[derive(Clone, Debug)]
pub struct BlockConfig {
    /// Most skills shown.
    pub max_skills: usize,
    /// The images wanted: the number of ground skills and examples shown is adjusted, over at
    /// most `attempts` tries, until the block has between `min_images` and `max_images`.
    pub min_images: usize,
    pub max_images: usize,
    pub attempts: usize,
    /// Orders the skills (the reference shuffles them).
    pub seed: u64,
}

impl Default for BlockConfig {
    fn default() -> Self {
        BlockConfig { max_skills: 10, min_images: 6, max_images: 10, attempts: 10, seed: 0 }
    }
}

/// The block: its text, and the states shown, in the order of their `state_k` labels.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Block {
    pub text: String,
    pub images: Vec<StateIx>,
}

/// How one attempt shows the data.
#[derive(Clone, Copy, Debug)]
struct Shown {
    groundings: usize,
    examples: usize,
    /// Also ground skills the model gets right, and (S1) failures it rejects.
    all: bool,
}

/// Per ground skill, its records by category.
#[derive(Default)]
struct Counts<'e> {
    tp: Vec<&'e Example>,
    fn_: Vec<&'e Example>,
    fp: Vec<&'e Example>,
    tn: Vec<&'e Example>,
}

impl Counts<'_> {
    fn total(&self) -> usize {
        self.tp.len() + self.fn_.len() + self.fp.len() + self.tn.len()
    }

    fn accuracy(&self) -> f64 {
        (self.tp.len() + self.tn.len()) as f64 / self.total().max(1) as f64
    }
}

/// The block for `examples`; `describe` writes a state as the compact object description
/// that follows its line (a state is shown once per category).
pub fn performance_block(
    examples: &[Example],
    purpose: Purpose,
    cfg: &BlockConfig,
    describe: &dyn Fn(StateIx) -> String,
) -> Block {
    let mut shown = Shown { groundings: 1, examples: 1, all: false };
    let mut best: Option<Block> = None;
    for attempt in 1..=cfg.attempts.max(1) {
        if attempt > 5 {
            shown.all = true;
        }
        let mut block = render(examples, purpose, cfg, describe, shown);
        if purpose == Purpose::Discrimination && block.images.is_empty() && !shown.all {
            shown.all = true;
            block = render(examples, purpose, cfg, describe, shown);
        }
        let n = block.images.len();
        let in_range = (cfg.min_images..=cfg.max_images).contains(&n);
        // Keep the attempt closest to the range (the first of equals).
        let distance = |b: &Block| {
            let n = b.images.len();
            cfg.min_images.saturating_sub(n) + n.saturating_sub(cfg.max_images)
        };
        if best.as_ref().is_none_or(|b| distance(&block) < distance(b)) {
            best = Some(block);
        }
        if in_range {
            break;
        }
        // Too many: fewer examples or fewer ground skills, alternately; too few: more.
        if n > cfg.max_images {
            if attempt % 2 == 1 && shown.examples > 1 {
                shown.examples -= 1;
            } else if shown.groundings > 1 {
                shown.groundings -= 1;
            } else if shown.examples > 1 {
                shown.examples -= 1;
            } else {
                break;
            }
        } else if attempt % 2 == 1 {
            shown.examples += 1;
        } else {
            shown.groundings += 1;
        }
    }
    best.unwrap_or_default()
}

fn render(
    examples: &[Example],
    purpose: Purpose,
    cfg: &BlockConfig,
    describe: &dyn Fn(StateIx) -> String,
    shown: Shown,
) -> Block {
    // Skills in a seeded order, each with its ground skills in the order first met.
    let mut skills: Vec<(&str, Vec<(&str, Counts<'_>)>)> = Vec::new();
    for e in examples {
        let keys = &mut slot(&mut skills, &e.skill).1;
        let c = &mut slot(keys, &e.key).1;
        match (e.positive, e.accepted) {
            (true, true) => c.tp.push(e),
            (true, false) => c.fn_.push(e),
            (false, true) => c.fp.push(e),
            (false, false) => c.tn.push(e),
        }
    }
    skills.sort_by_key(|(name, _)| blake3::hash(format!("{}:{name}", cfg.seed).as_bytes()).as_bytes()[..8].to_vec());
    skills.truncate(cfg.max_skills);

    let mut block = Block::default();
    let mut lines: Vec<String> = Vec::new();
    for (skill, mut keys) in skills {
        keys.sort_by(|a, b| b.1.accuracy().total_cmp(&a.1.accuracy()).then(a.0.cmp(b.0)));
        let wrong: Vec<&(&str, Counts<'_>)> =
            keys.iter().filter(|(_, c)| shown.all || c.accuracy() < 1.0).take(shown.groundings).collect();
        if wrong.is_empty() {
            continue;
        }
        lines.push(format!("Skill {skill}:"));
        for (key, c) in wrong {
            lines.push(format!(
                "  Action `{key}`: the current model accepts it in {} of {} states where it ran and in {} of {} where it failed (accuracy {:.2}).",
                c.tp.len(),
                c.tp.len() + c.fn_.len(),
                c.fp.len(),
                c.fp.len() + c.tn.len(),
                c.accuracy()
            ));
            if !(shown.all || (!c.tp.is_empty() && !c.fp.is_empty())) {
                continue;
            }
            let mut failures: Vec<&Example> = c.fp.clone();
            if shown.all && purpose == Purpose::Discrimination {
                failures.extend(c.tn.iter().copied());
            }
            let ran: Vec<&Example> =
                if shown.all { c.tp.iter().chain(&c.fn_).copied().collect() } else { c.tp.clone() };
            for (examples_of, verb) in [(ran, "successfully executed on"), (failures, "failed to execute on")] {
                let mut seen: Vec<StateIx> = Vec::new();
                for e in examples_of {
                    if seen.len() >= shown.examples {
                        break;
                    }
                    if seen.contains(&e.state) {
                        continue;
                    }
                    let text = describe(e.state);
                    let label = add_image(&mut block, e.state);
                    lines.push(format!("    Action `{key}` {verb} {label}."));
                    lines.push(format!("    {label}: {text}"));
                    if purpose == Purpose::Transitions
                        && let Some(next) = e.next
                    {
                        let after = add_image(&mut block, next);
                        lines.push(format!("    This action results in {after}."));
                        lines.push(format!("    {after}: {}", describe(next)));
                    }
                    seen.push(e.state);
                }
            }
        }
    }
    block.text = lines.join("\n");
    block
}

/// The examples of `classified` (each record with whether the model accepts it), ground
/// skills written with the objects' image labels (`Pick(robby, block0)`, the objects' names); a successful run's
/// next state is its transition's after.
pub fn examples(data: &Dataset, classified: &[(Record, bool)]) -> Vec<Example> {
    let mut transitions = data.transitions().peekable();
    classified
        .iter()
        .map(|(r, accepted)| {
            let state = data.state(r.state);
            let names: Vec<String> = r.skill.args.iter().map(|&o| state.objects.object(o).name.clone()).collect();
            // Records list the positives in the order of the transitions.
            let next = match transitions.peek() {
                Some(t) if r.positive && t.before == r.state && t.skill == r.skill => {
                    transitions.next().map(|t| t.after)
                }
                _ => None,
            };
            Example {
                skill: r.skill.name.clone(),
                key: format!("{}({})", r.skill.name, names.join(", ")),
                state: r.state,
                next,
                positive: r.positive,
                accepted: *accepted,
            }
        })
        .collect()
}

/// A state as the block writes it: each object by its image label with its type, and with
/// `features` its learner-visible features (the symbolic baseline's prompts show them; the
/// image shows the rest).
pub fn state_dict(state: &State, features: bool) -> String {
    let mut parts = Vec::new();
    for (id, o) in state.objects.iter() {
        let ty = state.types.ty(o.ty);
        let mut fields = vec![format!("\"type\": \"{}\"", ty.name)];
        if features {
            for f in ty.features.iter().filter(|f| f.visible) {
                if let Ok(v) = state.get_visible(id, &f.name) {
                    fields.push(format!("\"{}\": {}", f.name, round3(v)));
                }
            }
        }
        parts.push(format!("\"{}\": {{{}}}", o.name, fields.join(", ")));
    }
    format!("{{{}}}", parts.join(", "))
}

/// A feature value with at most three decimals (`0.5`, `12`, `-0.125`).
fn round3(v: f64) -> String {
    let r = (v * 1000.0).round() / 1000.0;
    let r = if r == 0.0 { 0.0 } else { r };
    format!("{r}")
}

/// The entry named `name` of a list kept in the order names are first met, added if new.
fn slot<'a, 'n, T: Default>(list: &'a mut Vec<(&'n str, T)>, name: &'n str) -> &'a mut (&'n str, T) {
    let i = match list.iter().position(|(k, _)| *k == name) {
        Some(i) => i,
        None => {
            list.push((name, T::default()));
            list.len() - 1
        }
    };
    &mut list[i]
}

/// The label of `state`'s image, adding it if it is new.
fn add_image(block: &mut Block, state: StateIx) -> String {
    let k = match block.images.iter().position(|&s| s == state) {
        Some(k) => k,
        None => {
            block.images.push(state);
            block.images.len() - 1
        }
    };
    format!("state_{k}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ex(key: &str, state: StateIx, positive: bool, accepted: bool) -> Example {
        let skill = key.split('(').next().unwrap().to_string();
        Example { skill, key: key.into(), state, next: positive.then_some(state + 100), positive, accepted }
    }

    fn describe(s: StateIx) -> String {
        format!("{{\"s\": {s}}}")
    }

    /// Pick(b1) is accepted where it ran (states 1, 2) and where it failed (3): the model is
    /// wrong about it, and both kinds of example are shown. Pick(b2) is always right.
    fn data() -> Vec<Example> {
        vec![
            ex("Pick(r, b1)", 1, true, true),
            ex("Pick(r, b1)", 2, true, true),
            ex("Pick(r, b1)", 3, false, true),
            ex("Pick(r, b2)", 4, true, true),
            ex("Pick(r, b2)", 5, false, false),
            ex("Place(r, b1)", 6, true, false),
            ex("Place(r, b1)", 7, false, false),
        ]
    }

    #[test]
    fn the_block_names_what_the_model_gets_wrong_with_examples_of_both_kinds() {
        let cfg = BlockConfig { min_images: 1, max_images: 3, ..BlockConfig::default() };
        let b = performance_block(&data(), Purpose::Discrimination, &cfg, &describe);
        assert!(b.text.contains("Action `Pick(r, b1)`: the current model accepts it in 2 of 2 states where it ran and in 1 of 1 where it failed (accuracy 0.67)."), "{}", b.text);
        assert!(b.text.contains("Action `Pick(r, b1)` successfully executed on state_"), "{}", b.text);
        assert!(b.text.contains("Action `Pick(r, b1)` failed to execute on state_"), "{}", b.text);
        assert!(!b.text.contains("Pick(r, b2)"), "a ground skill the model gets right is not shown: {}", b.text);
        // Place is wrong (a false negative) but has no false positive: listed without examples.
        assert!(b.text.contains("Action `Place(r, b1)`: the current model accepts it in 0 of 1"), "{}", b.text);
        assert!(!b.text.contains("Place(r, b1)` successfully"), "{}", b.text);
        assert_eq!(b.images.len(), 2);
        assert!(b.images.contains(&3) && (b.images.contains(&1) || b.images.contains(&2)));
    }

    #[test]
    fn transitions_show_successors_and_more_images_are_asked_for_until_in_range() {
        let cfg = BlockConfig { min_images: 4, max_images: 6, ..BlockConfig::default() };
        let b = performance_block(&data(), Purpose::Transitions, &cfg, &describe);
        assert!(b.text.contains("This action results in state_"), "{}", b.text);
        assert!((4..=6).contains(&b.images.len()), "{} images: {}", b.images.len(), b.text);
        // Successors are the states 100 after their runs.
        assert!(b.images.iter().any(|&s| s >= 100));
    }

    #[test]
    fn the_closest_attempt_stands_when_the_range_cannot_be_met_and_the_seed_orders_skills() {
        // Six skills, each with one ground skill accepted in two runs and two failures.
        let mut many = Vec::new();
        for k in 0..6 {
            for s in 0..4 {
                many.push(ex(&format!("Skill{k}(o)"), k * 10 + s, s % 2 == 0, true));
            }
        }
        // One success and one failure per skill is the fewest the block can show: 12 > 4.
        let cfg = BlockConfig { min_images: 2, max_images: 4, ..BlockConfig::default() };
        let b = performance_block(&many, Purpose::Discrimination, &cfg, &describe);
        assert_eq!(b.images.len(), 12, "{}", b.text);
        let order = |seed| {
            let cfg = BlockConfig { seed, ..cfg.clone() };
            let t = performance_block(&many, Purpose::Discrimination, &cfg, &describe).text;
            t.lines().filter(|l| l.starts_with("Skill ")).map(String::from).collect::<Vec<_>>()
        };
        assert_eq!(order(1), order(1));
        assert!((0..8).any(|s| order(s) != order(1)), "the seed orders the skills");
        let capped = BlockConfig { max_skills: 2, ..cfg.clone() };
        let b = performance_block(&many, Purpose::Discrimination, &capped, &describe);
        assert_eq!(b.text.lines().filter(|l| l.starts_with("Skill ")).count(), 2);
        assert_eq!(b.images.len(), 4);
    }

    /// A robot and a block; the block's height is visible, its colour hidden.
    fn world() -> (Dataset, Vec<(Record, bool)>) {
        use std::sync::Arc;
        use vispred_core::{Feature, GroundSkill, Objects, TypeTable};
        let mut types = TypeTable::new();
        let robot = types.add_with_features("robot", None, vec![Feature::visible("fingers")]).unwrap();
        let block =
            types.add_with_features("block", None, vec![Feature::visible("z"), Feature::hidden("colour")]).unwrap();
        let mut objects = Objects::default();
        let r = objects.add("robby", robot, 0).unwrap();
        let b = objects.add("cube", block, 3).unwrap();
        let (types, objects) = (Arc::new(types), Arc::new(objects));
        let mut data = Dataset::new(vec![]);
        let mut state = |z: f64| {
            let mut s = State::zeros(types.clone(), objects.clone());
            s.set(b, "z", z).unwrap();
            s.set(r, "fingers", 0.04).unwrap();
            data.add_state(&s)
        };
        let (s0, s1, s2) = (state(0.1), state(0.5), state(0.25));
        let pick = GroundSkill::new("Pick", &[r, b]);
        data.add_transition(crate::data::Transition { before: s0, skill: pick.clone(), after: s1 });
        data.add_failure(crate::data::Failure { state: s2, skill: pick.clone() });
        let classified = crate::operators::records(&data).into_iter().map(|r| (r, true)).collect();
        (data, classified)
    }

    #[test]
    fn examples_name_objects_by_their_labels_and_runs_by_where_they_led() {
        let (data, classified) = world();
        let e = examples(&data, &classified);
        assert_eq!(e.len(), 2);
        assert_eq!(e[0].key, "Pick(robby, cube)");
        assert_eq!((e[0].positive, e[0].next), (true, Some(1)));
        assert_eq!((e[1].positive, e[1].next, e[1].accepted), (false, None, true));
        let plain = state_dict(data.state(0), false);
        assert_eq!(plain, r#"{"robby": {"type": "robot"}, "cube": {"type": "block"}}"#);
        let full = state_dict(data.state(0), true);
        assert_eq!(full, r#"{"robby": {"type": "robot", "fingers": 0.04}, "cube": {"type": "block", "z": 0.1}}"#);
        assert!(!full.contains("colour"), "hidden features never appear");
    }

    #[test]
    fn identical_states_are_shown_once_per_category() {
        let d = vec![ex("Go(a)", 1, true, true), ex("Go(a)", 1, true, true), ex("Go(a)", 2, false, true)];
        let cfg = BlockConfig { min_images: 1, max_images: 10, ..BlockConfig::default() };
        let b = performance_block(&d, Purpose::Discrimination, &cfg, &describe);
        assert_eq!(b.text.matches("successfully executed").count(), 1, "{}", b.text);
    }
}
