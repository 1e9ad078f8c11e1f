//! A small hand-built world for the tests: types, objects, rendered states (synthetic image,
//! mask and boxes) and a judge that decides the generic vocabulary from hidden features.
#![allow(dead_code)]

use std::sync::Arc;

use vispred_core::{
    BBox, Colour, Feature, History, Judge, JudgeError, ObjectId, Objects, Observation, Property, Relation, State,
    TypeTable, VisualQuery,
};
use vispred_nsp::{Limits, NspProgram};

pub fn types() -> Arc<TypeTable> {
    let mut t = TypeTable::new();
    let (v, h) = (Feature::visible, Feature::hidden);
    t.add_with_features("robot", None, vec![v("x"), v("y"), v("fingers")]).unwrap();
    t.add_with_features("block", None, vec![v("x"), v("y"), v("z"), h("colour"), h("held"), h("on")]).unwrap();
    t.add_with_features("jug", None, vec![v("x"), v("y"), v("rot"), h("held"), h("in_machine")]).unwrap();
    t.add_with_features("coffee_machine", None, vec![v("x"), v("y")]).unwrap();
    Arc::new(t)
}

/// `robby`, `block0..`, `jug0`, `machine` (ids 1, 3.., 7, 8: the ids are not what labels show).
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

/// Object `i` occupies an 8x8 square at `(8 i, 4 + 2 i)`.
pub fn observation(objects: &Objects) -> Observation {
    let (w, h) = ((8 * (objects.len() as u32 + 1)).max(64), 48u32);
    let mut mask = vec![0u16; (w * h) as usize];
    let mut bboxes = Vec::new();
    for (id, _) in objects.iter() {
        let i = id.0;
        let bbox = BBox { left: 8 * i, lower: 4 + 2 * i, right: 8 * i + 7, upper: 11 + 2 * i };
        for y in bbox.lower..=bbox.upper {
            for x in bbox.left..=bbox.right {
                mask[((h - 1 - y) * w + x) as usize] = (i + 1) as u16;
            }
        }
        bboxes.push(Some(bbox));
    }
    let rgb: Vec<u8> = mask.iter().flat_map(|&m| [(m * 40) as u8, 100, 200]).collect();
    Observation { width: w, height: h, labelled: rgb.clone(), rgb, mask, bboxes, coverage: vec![] }
}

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

pub fn colour_code(c: Colour) -> f64 {
    Colour::ALL.iter().position(|x| *x == c).unwrap() as f64
}

pub fn program(name: &str, text: &str) -> Arc<NspProgram> {
    Arc::new(NspProgram::parse(name, text, &types(), &Limits::default()).unwrap_or_else(|e| panic!("{e}")))
}

/// The paper's example programs (shared with the NSP crate's tests).
pub fn paper_program(name: &str) -> Arc<NspProgram> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../vispred-nsp/tests/programs")
        .join(format!("{name}.star"));
    Arc::new(NspProgram::from_file(&path, &types(), &Limits::default()).unwrap_or_else(|e| panic!("{e}")))
}

/// Decides the vocabulary from the hidden features: `held`, `on` (1 + index of the object
/// below, 0 for the table), `colour` (index into `Colour::ALL`), `in_machine`.
pub struct TestJudge;

fn feature(s: &State, o: ObjectId, f: &str) -> Result<f64, JudgeError> {
    s.get(o, f).map_err(|e| JudgeError(e.to_string()))
}

fn ty(s: &State, o: ObjectId) -> &str {
    s.types.name(s.objects.object(o).ty)
}

impl Judge for TestJudge {
    fn judge(&self, s: &State, q: &VisualQuery) -> Result<bool, JudgeError> {
        let cannot = || Err(JudgeError(format!("this world cannot judge {q:?}")));
        match *q {
            VisualQuery::Relation { rel: Relation::Holding, a, b, .. } if ty(s, a) == "robot" => {
                Ok(feature(s, b, "held")? > 0.5)
            }
            VisualQuery::Relation { rel: Relation::OnTop | Relation::DirectlyOnTop, a, b, .. }
                if ty(s, a) == "block" =>
            {
                Ok(feature(s, a, "on")? == f64::from(b.0 + 1))
            }
            VisualQuery::Relation { rel: Relation::Inside, a, b, .. }
                if ty(s, a) == "jug" && ty(s, b) == "coffee_machine" =>
            {
                Ok(feature(s, a, "in_machine")? > 0.5)
            }
            VisualQuery::Property { prop, a, .. } => match prop {
                Property::Open => Ok(feature(s, a, "fingers")? > 0.5),
                Property::Closed => Ok(feature(s, a, "fingers")? <= 0.5),
                Property::Tilted => Ok(feature(s, a, "rot")?.abs() > 0.1),
                Property::Upright => Ok(feature(s, a, "rot")?.abs() <= 0.1),
                Property::OnTable => Ok(feature(s, a, "on")? == 0.0),
                Property::Colour(c) => Ok(feature(s, a, "colour")? == colour_code(c)),
                Property::Clear => {
                    let above = s.objects.iter().filter(|(_, o)| s.types.name(o.ty) == "block");
                    Ok(above.map(|(b, _)| s.get(b, "on").unwrap_or(0.0)).all(|on| on != f64::from(a.0 + 1)))
                }
                Property::Empty if ty(s, a) == "robot" => {
                    let held = s.objects.iter().filter(|(_, o)| matches!(s.types.name(o.ty), "block" | "jug"));
                    Ok(held.map(|(o, _)| s.get(o, "held").unwrap_or(0.0)).all(|h| h < 0.5))
                }
                _ => cannot(),
            },
            _ => cannot(),
        }
    }
}
