//! The worker protocol: JSON lines on the child's stdin (requests) and stdout (replies).
//! States cross as what programs may see — types, objects, visible feature values (as bit
//! patterns, so every float survives), image size and mask boxes; hidden features are sent as
//! zero and still refused by the worker, pixels are not sent at all.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use vispred_core::{BBox, CoreError, Feature, Objects, Observation, State, StateError, TypeId, TypeTable};

use crate::base::CallOutcome;
use crate::error::LoadError;
use crate::limits::Limits;
use crate::program::{NspProgram, Param};
use crate::query::{Answer, QueryKey};

/// Bumped whenever a message changes shape.
pub(crate) const PROTOCOL_VERSION: u32 = 1;

#[derive(Debug, Serialize, Deserialize)]
pub(crate) enum Request {
    Init { limits: Limits },
    Load { key: u32, program: ProgramWire, types: TypesWire },
    Eval(EvalWire),
    Exit,
}

#[derive(Debug, Serialize, Deserialize)]
pub(crate) struct EvalWire {
    pub state: StateWire,
    pub answers: Vec<(QueryKey, Answer)>,
    /// The batch's programs in order: a loaded key, or `None` for one that did not load
    /// (calls to it then fail), with its name.
    pub programs: Vec<(String, Option<u32>)>,
    /// `(index into programs, object indices)`.
    pub jobs: Vec<(usize, Vec<u32>)>,
    /// Seconds of CPU time this batch may use on top of what the worker has used so far (0:
    /// leave the process's CPU limit alone).
    pub cpu_budget_s: u64,
}

#[derive(Debug, Serialize, Deserialize)]
pub(crate) enum Reply {
    Ready { version: u32 },
    Loaded { key: u32, error: Option<LoadError> },
    Outcome { index: usize, outcome: CallOutcome },
    Done { cpu_ms: u64 },
    Fatal { message: String },
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct TypeWire {
    name: String,
    parent: Option<u32>,
    /// `(name, visible)`.
    features: Vec<(String, bool)>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct TypesWire(Vec<TypeWire>);

/// A request whose types, state or program does not make sense (the parent sends only what it
/// built itself, so this is a bug or a foreign sender).
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    #[error(transparent)]
    Core(#[from] CoreError),
    #[error(transparent)]
    State(#[from] StateError),
    #[error("object {name} has unknown type #{ty}")]
    UnknownObjectType { name: String, ty: u32 },
    #[error("program hash must be 32 bytes")]
    HashLength,
    #[error("parameter type #{ty} does not exist")]
    UnknownParamType { ty: u32 },
}

impl TypesWire {
    pub fn from_table(t: &TypeTable) -> Self {
        TypesWire(
            t.ids()
                .map(|id| {
                    let ty = t.ty(id);
                    let features = ty.features.iter().map(|f| (f.name.clone(), f.visible)).collect();
                    TypeWire { name: ty.name.clone(), parent: ty.parent.map(|p| p.0), features }
                })
                .collect(),
        )
    }

    pub fn to_table(&self) -> Result<TypeTable, WireError> {
        let mut t = TypeTable::new();
        for ty in self.0.iter().skip(1) {
            let features = ty.features.iter().map(|(n, v)| Feature { name: n.clone(), visible: *v }).collect();
            t.add_with_features(&ty.name, None, features)?;
        }
        for (i, ty) in self.0.iter().enumerate().skip(1) {
            if let Some(p) = ty.parent.filter(|&p| p != 0) {
                t.set_parent(TypeId(i as u32), TypeId(p))?;
            }
        }
        Ok(t)
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct StateWire {
    types: TypesWire,
    objects: Vec<(String, u32, u32)>,
    values: Vec<Vec<u64>>,
    image: Option<ImageWire>,
}

/// The observation's geometry: size and per-object mask boxes.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct ImageWire {
    width: u32,
    height: u32,
    boxes: Vec<Option<[u32; 4]>>,
}

impl StateWire {
    pub fn from_state(s: &State) -> Self {
        let objects = s.objects.iter().map(|(_, o)| (o.name.clone(), o.ty.0, o.id)).collect();
        let values = s
            .objects
            .iter()
            .map(|(id, o)| {
                let feats = &s.types.ty(o.ty).features;
                s.values(id).iter().zip(feats).map(|(v, f)| if f.visible { v.to_bits() } else { 0 }).collect()
            })
            .collect();
        let image = s.observation.as_ref().map(|obs| {
            let boxes = obs.bboxes.iter().map(|b| b.map(|b| [b.left, b.lower, b.right, b.upper])).collect();
            ImageWire { width: obs.width, height: obs.height, boxes }
        });
        StateWire { types: TypesWire::from_table(&s.types), objects, values, image }
    }

    pub fn to_state(&self) -> Result<State, WireError> {
        let types = Arc::new(self.types.to_table()?);
        let mut objects = Objects::new();
        for (name, ty, id) in &self.objects {
            if *ty as usize >= types.len() {
                return Err(WireError::UnknownObjectType { name: name.clone(), ty: *ty });
            }
            objects.add(name, TypeId(*ty), *id)?;
        }
        let values = self.values.iter().map(|vs| vs.iter().map(|b| f64::from_bits(*b)).collect()).collect();
        let mut state = State::from_values(types, Arc::new(objects), values)?;
        state.observation = self.image.as_ref().map(|img| {
            let bboxes = img
                .boxes
                .iter()
                .map(|b| b.map(|[left, lower, right, upper]| BBox { left, lower, right, upper }))
                .collect();
            // Programs never read pixels; only the geometry crosses the pipe.
            Arc::new(Observation {
                width: img.width,
                height: img.height,
                rgb: vec![],
                labelled: vec![],
                mask: vec![],
                bboxes,
                coverage: vec![],
            })
        });
        Ok(state)
    }
}

#[derive(Debug, Serialize, Deserialize)]
pub(crate) struct ProgramWire {
    origin: String,
    name: String,
    params: Vec<(String, u32)>,
    meaning: String,
    source: String,
    entry: String,
    references: Vec<String>,
    hash: Vec<u8>,
}

impl ProgramWire {
    pub fn from_program(p: &NspProgram) -> Self {
        ProgramWire {
            origin: p.origin.clone(),
            name: p.name.clone(),
            params: p.params.iter().map(|q| (q.var.clone(), q.ty.0)).collect(),
            meaning: p.meaning.clone(),
            source: p.source.clone(),
            entry: p.entry.clone(),
            references: p.references.clone(),
            hash: p.hash.to_vec(),
        }
    }

    /// The program, trusted as checked by the parent.
    pub fn to_program(&self, types: Arc<TypeTable>) -> Result<NspProgram, WireError> {
        let hash: [u8; 32] = self.hash.as_slice().try_into().map_err(|_| WireError::HashLength)?;
        if let Some((_, ty)) = self.params.iter().find(|(_, t)| *t as usize >= types.len()) {
            return Err(WireError::UnknownParamType { ty: *ty });
        }
        let params = self.params.iter().map(|(var, ty)| Param { var: var.clone(), ty: TypeId(*ty) }).collect();
        Ok(NspProgram {
            origin: self.origin.clone(),
            name: self.name.clone(),
            params,
            meaning: self.meaning.clone(),
            source: self.source.clone(),
            original: self.source.clone(),
            rewritten_lines: Vec::new(),
            entry: self.entry.clone(),
            references: self.references.clone(),
            hash,
            types,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `robot` (visible `x`, hidden `secret`) and `block` (below `robot`, just to have a
    /// parent) with two objects, and an image of their geometry.
    fn state() -> State {
        let mut types = TypeTable::new();
        let robot =
            types.add_with_features("robot", None, vec![Feature::visible("x"), Feature::hidden("secret")]).unwrap();
        let block = types.add_with_features("block", Some(robot), vec![Feature::visible("x"), Feature::visible("y")]);
        let block = block.unwrap();
        let mut objects = Objects::new();
        objects.add("r", robot, 1).unwrap();
        objects.add("b", block, 4).unwrap();
        let values = vec![vec![0.1, 42.0], vec![-3.5, f64::MIN_POSITIVE]];
        let mut s = State::from_values(Arc::new(types), Arc::new(objects), values).unwrap();
        s.observation = Some(Arc::new(Observation {
            width: 64,
            height: 48,
            rgb: vec![1, 2, 3],
            labelled: vec![],
            mask: vec![],
            bboxes: vec![None, Some(BBox { left: 1, lower: 2, right: 3, upper: 4 })],
            coverage: vec![],
        }));
        s
    }

    #[test]
    fn a_state_crosses_with_what_programs_may_see() {
        let sent = state();
        let wire: StateWire =
            serde_json::from_str(&serde_json::to_string(&StateWire::from_state(&sent)).unwrap()).unwrap();
        let got = wire.to_state().unwrap();
        assert_eq!(*got.types, *sent.types);
        assert_eq!(
            got.objects.iter().map(|(_, o)| (o.name.clone(), o.ty, o.id)).collect::<Vec<_>>(),
            [("r".to_string(), TypeId(1), 1), ("b".to_string(), TypeId(2), 4)]
        );
        // Visible values bit for bit; the hidden one as zero.
        assert_eq!(got.values(vispred_core::ObjectId(0)), [0.1, 0.0]);
        assert_eq!(got.values(vispred_core::ObjectId(1)), [-3.5, f64::MIN_POSITIVE]);
        let obs = got.observation.as_deref().unwrap();
        assert_eq!(
            (obs.width, obs.height, obs.bboxes.clone()),
            (64, 48, sent.observation.as_ref().unwrap().bboxes.clone())
        );
        assert!(obs.rgb.is_empty(), "pixels are not sent");
    }

    #[test]
    fn an_object_of_an_unknown_type_is_refused() {
        let mut wire = StateWire::from_state(&state());
        wire.objects[1].1 = 9;
        assert!(matches!(wire.to_state(), Err(WireError::UnknownObjectType { ty: 9, .. })));
    }

    #[test]
    fn a_program_with_a_bad_hash_or_parameter_type_is_refused() {
        let types = Arc::new(state().types.as_ref().clone());
        let source = "# Near(?r: robot) — near\ndef holds(state, objects):\n    return True\n";
        let program = NspProgram::parse("near.star", source, &types, &Limits::default()).unwrap();
        let mut wire = ProgramWire::from_program(&program);
        let back = wire.to_program(types.clone()).unwrap();
        assert_eq!(
            (back.name.as_str(), back.hash, back.params.clone()),
            ("Near", program.hash, program.params.clone())
        );
        wire.params[0].1 = 7;
        assert!(matches!(wire.to_program(types.clone()), Err(WireError::UnknownParamType { ty: 7 })));
        wire.hash.pop();
        assert!(matches!(wire.to_program(types), Err(WireError::HashLength)));
    }
}
