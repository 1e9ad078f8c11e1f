//! Hand-built states for the tests: a small scene (two robots' worth of types, blocks, a jug
//! and a coffee machine) with a synthetic observation — an image, a mask and mask boxes.
#![allow(dead_code)]

use std::sync::Arc;

use vispred_core::{BBox, Feature, History, ObjectId, Objects, Observation, State, TypeTable};
use vispred_nsp::{Answer, Limits, NspProgram, QueryRecord};

pub fn types() -> Arc<TypeTable> {
    let mut t = TypeTable::new();
    let v = Feature::visible;
    t.add_with_features("robot", None, vec![v("x"), v("y"), v("fingers")]).unwrap();
    t.add_with_features("block", None, vec![v("x"), v("y"), v("z"), Feature::hidden("colour")]).unwrap();
    t.add_with_features("jug", None, vec![v("x"), v("y"), v("rot")]).unwrap();
    t.add_with_features("coffee_machine", None, vec![v("x"), v("y")]).unwrap();
    Arc::new(t)
}

/// `robby`, `block0..`, `jug0`, `machine` (ids 1, 3.., 7, 8; labels and questions use the names).
pub fn objects(types: &TypeTable, blocks: usize) -> Arc<Objects> {
    let mut o = Objects::new();
    o.add("robby", types.get("robot").unwrap(), 1).unwrap();
    for b in 0..blocks {
        o.add(&format!("block{b}"), types.get("block").unwrap(), 3 + b as u32).unwrap();
    }
    o.add("jug0", types.get("jug").unwrap(), 7).unwrap();
    o.add("machine", types.get("coffee_machine").unwrap(), 8).unwrap();
    Arc::new(o)
}

/// An observation in which object `i` occupies an 8x8 square at `(8 i, 4 + 2 i)`.
pub fn observation(objects: &Objects) -> Observation {
    let (w, h) = ((8 * (objects.len() as u32 + 1)).max(64), 48u32);
    let mut mask = vec![0u16; (w * h) as usize];
    let mut bboxes = Vec::new();
    for (id, _) in objects.iter() {
        let i = id.0;
        let (left, lower) = (8 * i, 4 + 2 * i);
        let bbox = BBox { left, lower, right: left + 7, upper: lower + 7 };
        for y in bbox.lower..=bbox.upper {
            for x in bbox.left..=bbox.right {
                // Rows are stored from the top; boxes count from the bottom.
                mask[((h - 1 - y) * w + x) as usize] = (i + 1) as u16;
            }
        }
        bboxes.push(Some(bbox));
    }
    let rgb: Vec<u8> = mask.iter().flat_map(|&m| [(m * 40) as u8, 100, 200]).collect();
    Observation { width: w, height: h, labelled: rgb.clone(), rgb, mask, bboxes, coverage: vec![] }
}

/// A rendered state with `blocks` blocks; `set` gives feature values by object name.
pub fn state(blocks: usize, set: &[(&str, &str, f64)]) -> State {
    let types = types();
    let objects = objects(&types, blocks);
    let mut s = State::zeros(types, objects.clone());
    for (obj, feature, value) in set {
        s.set(objects.get(obj).unwrap(), feature, *value).unwrap();
    }
    s.observation = Some(Arc::new(observation(&objects)));
    s
}

pub fn with_history(mut s: State, prev: State, skill: &str) -> State {
    s.history = Some(Arc::new(History { skills: vec![skill.to_string()], prev: Some(Arc::new(prev)) }));
    s
}

pub fn id(s: &State, name: &str) -> ObjectId {
    s.objects.get(name).unwrap()
}

pub fn program(name: &str, text: &str) -> Arc<NspProgram> {
    Arc::new(NspProgram::parse(name, text, &types(), &Limits::default()).unwrap_or_else(|e| panic!("{e}")))
}

pub fn program_file(name: &str) -> Arc<NspProgram> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/programs").join(format!("{name}.star"));
    Arc::new(NspProgram::from_file(&path, &types(), &Limits::default()).unwrap_or_else(|e| panic!("{e}")))
}

/// Answers assertions from a table of `(text, answer)`; anything else is an error.
pub fn table_answers<'t>(table: &'t [(&'t str, bool)]) -> impl FnMut(&State, &[&QueryRecord]) -> Vec<Answer> + 't {
    move |_, queries| {
        queries
            .iter()
            .map(|q| {
                table
                    .iter()
                    .find(|(t, _)| *t == q.query.text)
                    .map(|(_, a)| Ok(*a))
                    .unwrap_or_else(|| Err(format!("no answer for `{}`", q.query.text)))
            })
            .collect()
    }
}
