//! Parsing assertion text into the generic visual vocabulary: find the objects it names (by
//! name, which is also the label drawn on the image), normalise the wording (articles, possessives,
//! contractions, "the gripper of X", negation), and look the result up in the pattern table.

use std::collections::HashMap;

use vispred_core::text::for_message;
use vispred_core::{ObjectId, State, VisualQuery};

use super::patterns::{FIRST, Meaning, SECOND, TYPE_WORD, table};

/// Why an assertion could not be parsed. The assertion is quoted escaped and cut to 200
/// characters: it comes from a program, which may have been written by a model.
#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum ParseError {
    #[error("`{0}` names no object of the state (objects are named as labelled in the image, e.g. block0)")]
    NoObject(String),
    #[error("`{0}` names {1} objects; an assertion is about one object or two")]
    TooManyObjects(String, usize),
    #[error(
        "`{0}` is outside the simulated perception vocabulary (relations: holding, on top of, directly on top of, \
         inside, covers, touching, next to, above, below, left of, right of; properties: open, closed, empty, \
         filled, turned on, turned off, upright, tilted, clear, on the table, and the colours red, green, blue, \
         yellow, black, white, grey, brown, orange)"
    )]
    Unknown(String),
}

fn quoted(text: &str) -> String {
    for_message(text, 200)
}

const FILLERS: [&str; 20] = [
    "the",
    "a",
    "an",
    "currently",
    "now",
    "still",
    "clearly",
    "visibly",
    "actually",
    "indeed",
    "being",
    "fully",
    "completely",
    "firmly",
    "securely",
    "properly",
    "really",
    "definitely",
    "physically",
    "successfully",
];

/// Parts of a robot that stand for the robot in an assertion ("the gripper of robot1 is open").
const GRIPPER_WORDS: [&str; 6] = ["gripper", "hand", "fingers", "claw", "end-effector", "grasp"];

const SCENE_WORDS: [&str; 6] = ["image", "scene", "picture", "photo", "view", "state"];

const COLOURS: [&str; 10] = ["red", "green", "blue", "yellow", "black", "white", "grey", "gray", "brown", "orange"];

pub struct AssertionParser {
    table: HashMap<String, Meaning>,
}

impl Default for AssertionParser {
    fn default() -> Self {
        Self::new()
    }
}

impl AssertionParser {
    pub fn new() -> Self {
        AssertionParser { table: table() }
    }

    /// The query `text` asserts about objects of `state`.
    pub fn parse(&self, text: &str, state: &State) -> Result<VisualQuery, ParseError> {
        let names = object_names(state);
        let mut objects = Vec::new();
        let mut words = Vec::new();
        for w in words_of(text) {
            match names.get(w.as_str()) {
                Some(&id) => {
                    objects.push(id);
                    words.push(if objects.len() == 1 { FIRST.to_string() } else { SECOND.to_string() });
                }
                None => words.push(w),
            }
        }
        match objects.len() {
            0 => return Err(ParseError::NoObject(quoted(text))),
            1 | 2 => {}
            n => return Err(ParseError::TooManyObjects(quoted(text), n)),
        }
        let words = normalise(words, state, &objects);
        let (meaning, negated) = self.lookup(&words).ok_or_else(|| ParseError::Unknown(quoted(text)))?;
        Ok(match meaning {
            Meaning::Relation { rel, swapped } if objects.len() == 2 => {
                let (a, b) = if swapped { (objects[1], objects[0]) } else { (objects[0], objects[1]) };
                VisualQuery::Relation { rel, a, b, negated }
            }
            Meaning::Property(prop) if objects.len() == 1 => VisualQuery::Property { prop, a: objects[0], negated },
            _ => return Err(ParseError::Unknown(quoted(text))),
        })
    }

    /// The meaning of the sentence as written, or else with its negations removed (and then
    /// whether an odd number of them flips it).
    fn lookup(&self, words: &[String]) -> Option<(Meaning, bool)> {
        if let Some(m) = self.table.get(&words.join(" ")) {
            return Some((*m, false));
        }
        let nots = words.iter().filter(|w| *w == "not").count();
        let plain: Vec<&str> = words.iter().map(String::as_str).filter(|w| *w != "not").collect();
        (nots > 0).then(|| self.table.get(&plain.join(" ")).map(|m| (*m, nots % 2 == 1))).flatten()
    }
}

/// Every object's label (its name), lowercase.
fn object_names(state: &State) -> HashMap<String, ObjectId> {
    state.objects.iter().map(|(id, o)| (o.name.to_lowercase(), id)).collect()
}

/// Lowercase words with contractions and possessives split off.
fn words_of(text: &str) -> Vec<String> {
    let cleaned: String = text
        .to_lowercase()
        .replace(['’', '‘'], "'")
        .chars()
        .map(|c| if c.is_alphanumeric() || matches!(c, '_' | '-' | '\'') { c } else { ' ' })
        .collect();
    let mut out = Vec::new();
    for raw in cleaned.split_whitespace() {
        let w = raw.trim_matches(|c| c == '-' || c == '\'');
        let expanded: &[&str] = match w {
            "isn't" | "aren't" | "wasn't" | "weren't" => &["is", "not"],
            "doesn't" | "don't" | "didn't" => &["does", "not"],
            "hasn't" | "haven't" => &["has", "not"],
            "are" | "was" | "were" => &["is"],
            "do" => &["does"],
            _ => &[],
        };
        if !expanded.is_empty() {
            out.extend(expanded.iter().map(|s| s.to_string()));
        } else if let Some(base) = w.strip_suffix("'s").or_else(|| raw.strip_suffix("s'")) {
            out.push(base.to_string());
            out.push("'s".to_string());
        } else if !w.is_empty() {
            out.push(w.to_string());
        }
    }
    out
}

/// Rewrites wording variants to the forms the patterns use.
fn normalise(words: Vec<String>, state: &State, objects: &[ObjectId]) -> Vec<String> {
    let is_slot = |w: &str| w == FIRST || w == SECOND;
    let type_names: Vec<String> = state.types.ids().map(|t| state.types.name(t).to_lowercase()).collect();
    let slot_types = |slot: &str| -> Vec<String> {
        let o = if slot == FIRST { objects[0] } else { objects[objects.len() - 1] };
        let ty = state.objects.object(o).ty;
        state
            .types
            .ids()
            .filter(|&t| state.types.is_subtype(ty, t))
            .map(|t| state.types.name(t).to_lowercase())
            .collect()
    };
    let mut w: Vec<String> = words.into_iter().filter(|x| !FILLERS.contains(&x.as_str()) && x != "'s").collect();
    // "no longer" is "not".
    while let Some(i) = (0..w.len().saturating_sub(1)).find(|&i| w[i] == "no" && w[i + 1] == "longer") {
        w.splice(i..i + 2, ["not".to_string()]);
    }
    // "gripper of X" → "X gripper"; "X hand" → "X gripper"; "colour of X" → "X colour".
    let mut i = 0;
    while i + 2 < w.len() {
        let colour = w[i] == "colour" || w[i] == "color";
        if w[i + 1] == "of" && is_slot(&w[i + 2]) && (colour || GRIPPER_WORDS.contains(&w[i].as_str())) {
            let part = if colour { w[i].clone() } else { "gripper".to_string() };
            let slot = w[i + 2].clone();
            w.splice(i..i + 3, [slot, part]);
        }
        i += 1;
    }
    for i in 1..w.len() {
        if is_slot(&w[i - 1]) && GRIPPER_WORDS.contains(&w[i].as_str()) {
            w[i] = "gripper".to_string();
        }
    }
    // "the block block3" → "block3".
    let mut k = 0;
    while k + 1 < w.len() {
        if is_slot(&w[k + 1]) && slot_types(&w[k + 1]).contains(&w[k]) {
            w.remove(k);
        } else {
            k += 1;
        }
    }
    // "red block" → "red #type".
    for i in 1..w.len() {
        let noun = type_names.contains(&w[i]) || matches!(w[i].as_str(), "object" | "one" | "thing");
        if COLOURS.contains(&w[i - 1].as_str()) && noun {
            w[i] = TYPE_WORD.to_string();
        }
    }
    for c in w.iter_mut() {
        if c == "gray" {
            *c = "grey".to_string();
        }
    }
    // "... in the image" adds nothing.
    if w.len() >= 2 && w[w.len() - 2] == "in" && SCENE_WORDS.contains(&w[w.len() - 1].as_str()) {
        w.truncate(w.len() - 2);
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_split_contractions_and_possessives() {
        assert_eq!(words_of("Robot1's gripper isn't open."), ["robot1", "'s", "gripper", "is", "not", "open"]);
        assert_eq!(words_of("block3 — is ‘held’ by robot1!"), ["block3", "is", "held", "by", "robot1"]);
    }
}
