//! The phrasings the simulated perception understands, as compact patterns expanded into an
//! exact-match table. Words: `A`, `B` are the objects (in the pattern's order, which may differ
//! from the sentence's: "B is held by A"); `C` is a colour; `T` is the mentioned object's type
//! name; `(x|y)` is a choice; `[x]` is optional; `_` joins words inside a choice.

use std::collections::HashMap;

use vispred_core::{Colour, Property, Relation};

/// What a matched phrasing means.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Meaning {
    /// A relation; `swapped` when the sentence names B before A.
    Relation {
        rel: Relation,
        swapped: bool,
    },
    Property(Property),
}

/// Placeholder words for the mentioned objects in a normalised sentence.
pub(crate) const FIRST: &str = "@1";
pub(crate) const SECOND: &str = "@2";
pub(crate) const TYPE_WORD: &str = "#type";

const ON: &str = "(on|on_top_of|atop|onto|upon)";

fn relation_patterns() -> Vec<(Relation, String)> {
    use Relation::*;
    let placed = "(stacked|resting|sitting|placed|lying|located|positioned|standing|put|set)";
    vec![
        (Holding, "A [gripper] is (holding|gripping|grasping|carrying|grabbing|picking_up) B".into()),
        (Holding, "A [gripper] (holds|grips|grasps|carries|has) B".into()),
        (Holding, "A [gripper] (does|do) (hold|grip|grasp|carry|have) B".into()),
        (Holding, "A has B in (its|his|her|their) (gripper|grasp)".into()),
        (Holding, "A has picked_up B".into()),
        (Holding, "B is (held|gripped|grasped|carried|grabbed|picked_up) by A [gripper]".into()),
        (Holding, "B is in A gripper".into()),
        (DirectlyOnTop, format!("A is directly {ON} B [surface]")),
        (DirectlyOnTop, format!("A is {placed} directly {ON} B [surface]")),
        (DirectlyOnTop, format!("A is directly {placed} {ON} B [surface]")),
        (DirectlyOnTop, format!("A (sits|rests|lies|stands) directly {ON} B [surface]")),
        (OnTop, format!("A is [{placed}] {ON} B [surface]")),
        (OnTop, format!("A (sits|rests|lies|stands) {ON} B [surface]")),
        (OnTop, "A is stacked above B".into()),
        (Inside, format!("A is [{placed}] (in|inside|inside_of|within|into) B")),
        (Inside, "A is contained (in|inside|within) B".into()),
        (Inside, "B contains A".into()),
        (Inside, "B has A (in|inside) it".into()),
        (Covers, "A (covers|is_covering|is_over_and_covering) B".into()),
        (Covers, format!("A is {ON} and covering B")),
        (Covers, format!("A is covering and {ON} B")),
        (Covers, "A (does|do) cover B".into()),
        (Covers, "B is covered by A".into()),
        (Touching, "A is (touching|contacting|in_contact_with) B".into()),
        (Touching, "A (touches|contacts) B".into()),
        (Touching, "A (does|do) touch B".into()),
        (Touching, "A and B is (touching|in_contact)".into()),
        (NextTo, "A is (next_to|beside|adjacent_to|near|close_to|alongside|by_side_of) B".into()),
        (Above, "A is (above|over|higher_than) B".into()),
        (Below, "A is (below|under|underneath|beneath|lower_than) B".into()),
        (LeftOf, "A is [(to|on)] left [side] of B".into()),
        (LeftOf, "A is leftward of B".into()),
        (RightOf, "A is [(to|on)] right [side] of B".into()),
        (RightOf, "A is rightward of B".into()),
    ]
}

fn property_patterns() -> Vec<(Property, String)> {
    use Property::*;
    let liquid = "(liquid|coffee|water|juice|tea)";
    vec![
        (Open, "A [gripper] is (open|opened)".into()),
        (Open, "A has (open|opened) gripper".into()),
        (Closed, "A [gripper] is (closed|shut)".into()),
        (Closed, "A has closed gripper".into()),
        (Empty, "A [gripper] is empty".into()),
        (Empty, "A [gripper] is (holding|carrying|gripping) nothing".into()),
        (Empty, "A [gripper] is not (holding|carrying|gripping) anything".into()),
        (Empty, "A [gripper] (does|do) not (hold|carry|grip|have) anything".into()),
        (Empty, "A [gripper] (holds|has|contains) nothing [(in_it|in_its_gripper)]".into()),
        (Empty, "nothing is in A [gripper]".into()),
        (Filled, "A is (filled|full)".into()),
        (Filled, format!("A is (filled|full) (with|of) {liquid}")),
        (Filled, format!("A (has|contains) {liquid} [in_it]")),
        (Filled, format!("A is holding {liquid}")),
        (Filled, format!("there is {liquid} in A")),
        (TurnedOn, "A is (on|turned_on|switched_on|powered_on|activated|running)".into()),
        (TurnedOn, "A has been (turned_on|switched_on|powered_on|activated)".into()),
        (TurnedOff, "A is (off|turned_off|switched_off|powered_off|deactivated)".into()),
        (TurnedOff, "A has been (turned_off|switched_off|powered_off|deactivated)".into()),
        (Upright, "A is [standing] (upright|vertical|up)".into()),
        (Upright, "A stands upright".into()),
        (Tilted, "A is (tilted|rotated|tipped|tipped_over|slanted|inclined|angled|askew|at_angle)".into()),
        (Tilted, "A is (tilted|rotated) by non-zero angle".into()),
        (Clear, "A is clear".into()),
        (Clear, format!("(nothing|no_object|no_block|no_thing) is [(placed|stacked|resting|sitting)] {ON} A")),
        (Clear, format!("there is (nothing|no_object|no_block) {ON} A")),
        (Clear, format!("A has nothing {ON} (it|top)")),
        (Clear, "A has nothing on_top_of it".into()),
        (
            OnTable,
            format!(
                "A is [directly] [(stacked|resting|sitting|placed|lying|located|positioned|standing)] {ON} table [surface]"
            ),
        ),
        (
            OnTable,
            format!(
                "A is (stacked|resting|sitting|placed|lying|located|positioned|standing) directly {ON} table [surface]"
            ),
        ),
        (OnTable, format!("A (sits|rests|lies|stands) [directly] {ON} table [surface]")),
    ]
}

fn colour_patterns() -> Vec<String> {
    [
        "A is C [#type]",
        "A is (colored|coloured) C",
        "A is C in (color|colour)",
        "A is C (colored|coloured)",
        "A has C (color|colour)",
        "A (color|colour) is C",
    ]
    .map(String::from)
    .to_vec()
}

/// Expands a pattern into every word sequence it stands for.
fn expand(pattern: &str) -> Vec<Vec<String>> {
    let mut out: Vec<Vec<String>> = vec![Vec::new()];
    for token in pattern.split_whitespace() {
        let (optional, body) = match token.strip_prefix('[').and_then(|t| t.strip_suffix(']')) {
            Some(inner) => (true, inner),
            None => (false, token),
        };
        let body = body.strip_prefix('(').and_then(|t| t.strip_suffix(')')).unwrap_or(body);
        let mut choices: Vec<Vec<String>> =
            body.split('|').map(|c| c.split('_').map(str::to_string).collect()).collect();
        if optional {
            choices.push(Vec::new());
        }
        out = out
            .into_iter()
            .flat_map(|prefix| {
                choices.iter().map(move |c| {
                    let mut v = prefix.clone();
                    v.extend(c.iter().cloned());
                    v
                })
            })
            .collect();
    }
    out
}

/// Replaces the slots `A`/`B` by the marker words in the order they occur; returns whether B
/// came first.
fn place(words: &[String]) -> (String, bool) {
    let first_slot = words.iter().find(|w| *w == "A" || *w == "B");
    let swapped = first_slot.is_some_and(|w| w == "B");
    let placed: Vec<&str> = words
        .iter()
        .map(|w| match (w.as_str(), swapped) {
            ("A", false) | ("B", true) => FIRST,
            ("B", false) | ("A", true) => SECOND,
            (other, _) => other,
        })
        .collect();
    (placed.join(" "), swapped)
}

/// The exact-match table from normalised sentences to meanings.
pub(crate) fn table() -> HashMap<String, Meaning> {
    let mut t = HashMap::new();
    for (rel, pattern) in relation_patterns() {
        for words in expand(&pattern) {
            let (key, swapped) = place(&words);
            t.entry(key).or_insert(Meaning::Relation { rel, swapped });
        }
    }
    for (prop, pattern) in property_patterns() {
        for words in expand(&pattern) {
            t.entry(place(&words).0).or_insert(Meaning::Property(prop));
        }
    }
    for pattern in colour_patterns() {
        for colour in Colour::ALL {
            for words in expand(&pattern.replace('C', colour.name())) {
                t.entry(place(&words).0).or_insert(Meaning::Property(Property::Colour(colour)));
            }
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pattern_token_is_balanced_and_the_table_is_small() {
        let all: Vec<String> = relation_patterns()
            .into_iter()
            .map(|p| p.1)
            .chain(property_patterns().into_iter().map(|p| p.1))
            .chain(colour_patterns())
            .collect();
        for p in &all {
            for tok in p.split_whitespace() {
                let count = |c: char| tok.chars().filter(|x| *x == c).count();
                assert!(count('(') == count(')') && count('[') == count(']'), "{p}: `{tok}`");
            }
        }
        let t = table();
        assert!(t.len() > 1000 && t.len() < 50_000, "{}", t.len());
        assert_eq!(t.get("@1 is holding @2"), Some(&Meaning::Relation { rel: Relation::Holding, swapped: false }));
        assert_eq!(t.get("@1 is held by @2"), Some(&Meaning::Relation { rel: Relation::Holding, swapped: true }));
    }
}
