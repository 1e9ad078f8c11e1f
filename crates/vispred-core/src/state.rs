//! Low-level states: every object's feature values, plus an optional observation (the rendered
//! image, per-object masks and boxes) that perception programs look at.

use std::any::Any;
use std::fmt;
use std::sync::Arc;

use crate::object::{ObjectId, Objects};
use crate::types::TypeTable;

#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum StateError {
    #[error("object `{object}` (type {ty}) has no feature `{feature}`; its features are: {available}")]
    NoSuchFeature { object: String, ty: String, feature: String, available: String },
    #[error("feature `{feature}` of `{object}` is not visible to the learner")]
    Hidden { object: String, feature: String },
    #[error("state has {got} values for `{object}`, its type declares {want}")]
    Shape { object: String, got: usize, want: usize },
}

/// A pixel box in image coordinates with the origin at the bottom-left (so `upper >= lower`),
/// as the reference's bbox features are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct BBox {
    pub left: u32,
    pub lower: u32,
    pub right: u32,
    pub upper: u32,
}

/// A rendered view of a state.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Observation {
    pub width: u32,
    pub height: u32,
    /// RGB, row-major from the top row.
    pub rgb: Vec<u8>,
    /// `rgb` with set-of-marks labels drawn on it: what a VLM is shown.
    pub labelled: Vec<u8>,
    /// Per pixel: 0 for no object, otherwise the `ObjectId` + 1 of the object seen there.
    pub mask: Vec<u16>,
    /// Per object (by `ObjectId`): its mask's bounding box, `None` if it is not visible.
    pub bboxes: Vec<Option<BBox>>,
    /// Per object (by `ObjectId`): how much of it the image shows. Empty when the renderer
    /// did not compute it (then nothing counts as occluded).
    pub coverage: Vec<Coverage>,
}

/// How much of one object a render shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Coverage {
    /// Pixels of its mask: where it is the nearest thing seen.
    pub visible: u32,
    /// Pixels it would cover in the frame with nothing in front of it.
    pub unoccluded: u32,
}

impl Coverage {
    /// The fraction of the object that is not hidden by others (1 when it covers nothing).
    pub fn visible_fraction(&self) -> f64 {
        if self.unoccluded == 0 { 1.0 } else { (f64::from(self.visible) / f64::from(self.unoccluded)).min(1.0) }
    }
}

impl Observation {
    /// A content hash of what a viewer sees (size, labelled image, mask).
    pub fn fingerprint(&self) -> [u8; 32] {
        let mut h = blake3::Hasher::new();
        h.update(&self.width.to_le_bytes());
        h.update(&self.height.to_le_bytes());
        h.update(&self.labelled);
        for m in &self.mask {
            h.update(&m.to_le_bytes());
        }
        *h.finalize().as_bytes()
    }
}

/// Where a state sits in its episode: the ground skills executed before it (as
/// `Pick(robot1:robot, block3:block)` strings) and the state at the start of the last one.
/// Perception uses both as context (the previous action and the previous image).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct History {
    pub skills: Vec<String>,
    pub prev: Option<Arc<State>>,
}

/// What a simulator keeps with a state it hands out but does not show: for example the true
/// state behind a learner's view of it, whose hidden features are masked. Opaque to everyone
/// but the simulator that made it; its fingerprint is part of the state's identity.
pub trait Payload: Any + Send + Sync + fmt::Debug {
    fn fingerprint(&self) -> [u8; 32];
    fn as_any(&self) -> &dyn Any;
}

#[derive(Clone, Debug)]
pub struct State {
    pub types: Arc<TypeTable>,
    pub objects: Arc<Objects>,
    /// Per object, one value per feature of its type.
    values: Vec<Vec<f64>>,
    pub observation: Option<Arc<Observation>>,
    pub history: Option<Arc<History>>,
    pub payload: Option<Arc<dyn Payload>>,
}

impl PartialEq for State {
    fn eq(&self, other: &Self) -> bool {
        self.types == other.types
            && self.objects == other.objects
            && self.values == other.values
            && self.observation == other.observation
            && self.history == other.history
            && self.payload.as_ref().map(|p| p.fingerprint()) == other.payload.as_ref().map(|p| p.fingerprint())
    }
}

impl State {
    /// A state with every feature 0.
    pub fn zeros(types: Arc<TypeTable>, objects: Arc<Objects>) -> Self {
        let values = objects.iter().map(|(_, o)| vec![0.0; types.ty(o.ty).features.len()]).collect();
        State { types, objects, values, observation: None, history: None, payload: None }
    }

    pub fn from_values(
        types: Arc<TypeTable>,
        objects: Arc<Objects>,
        values: Vec<Vec<f64>>,
    ) -> Result<Self, StateError> {
        for (id, o) in objects.iter() {
            let want = types.ty(o.ty).features.len();
            let got = values.get(id.index()).map_or(0, |v| v.len());
            if got != want {
                return Err(StateError::Shape { object: o.name.clone(), got, want });
            }
        }
        Ok(State { types, objects, values, observation: None, history: None, payload: None })
    }

    fn feature_index(&self, obj: ObjectId, feature: &str) -> Result<usize, StateError> {
        let o = self.objects.object(obj);
        self.types.feature_index(o.ty, feature).ok_or_else(|| StateError::NoSuchFeature {
            object: o.name.clone(),
            ty: self.types.name(o.ty).to_string(),
            feature: feature.to_string(),
            available: self.types.ty(o.ty).features.iter().map(|f| f.name.as_str()).collect::<Vec<_>>().join(", "),
        })
    }

    /// Any feature, hidden ones included (for simulators and judges, not for the learner).
    pub fn get(&self, obj: ObjectId, feature: &str) -> Result<f64, StateError> {
        let i = self.feature_index(obj, feature)?;
        Ok(self.values[obj.index()][i])
    }

    /// A feature the learner may read; hidden features are refused.
    pub fn get_visible(&self, obj: ObjectId, feature: &str) -> Result<f64, StateError> {
        let i = self.feature_index(obj, feature)?;
        let o = self.objects.object(obj);
        if !self.types.ty(o.ty).features[i].visible {
            return Err(StateError::Hidden { object: o.name.clone(), feature: feature.to_string() });
        }
        Ok(self.values[obj.index()][i])
    }

    pub fn set(&mut self, obj: ObjectId, feature: &str, value: f64) -> Result<(), StateError> {
        let i = self.feature_index(obj, feature)?;
        self.values[obj.index()][i] = value;
        Ok(())
    }

    pub fn values(&self, obj: ObjectId) -> &[f64] {
        &self.values[obj.index()]
    }

    /// A content hash of the objects (names, types, ids), every feature value bit for bit, and
    /// the payload's fingerprint (so two views that look alike but stand for different states
    /// differ). Observations and history are not included: see [`Observation::fingerprint`].
    pub fn fingerprint(&self) -> [u8; 32] {
        let mut h = blake3::Hasher::new();
        if let Some(p) = &self.payload {
            h.update(b"payload\0");
            h.update(&p.fingerprint());
        }
        for (id, o) in self.objects.iter() {
            h.update(o.name.as_bytes());
            h.update(&[0]);
            h.update(self.types.name(o.ty).as_bytes());
            h.update(&[0]);
            h.update(&o.id.to_le_bytes());
            for v in &self.values[id.index()] {
                h.update(&v.to_bits().to_le_bytes());
            }
        }
        *h.finalize().as_bytes()
    }

    /// Bitwise equality of all features and payloads (observations ignored): the same
    /// low-level state.
    pub fn same_features(&self, other: &State) -> bool {
        if self.payload.as_ref().map(|p| p.fingerprint()) != other.payload.as_ref().map(|p| p.fingerprint()) {
            return false;
        }
        self.values.len() == other.values.len()
            && self
                .values
                .iter()
                .zip(&other.values)
                .all(|(a, b)| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::Feature;

    fn state() -> State {
        let mut types = TypeTable::new();
        let robot =
            types.add_with_features("robot", None, vec![Feature::visible("x"), Feature::hidden("fuel")]).unwrap();
        let mut objects = Objects::new();
        objects.add("r", robot, 1).unwrap();
        State::from_values(Arc::new(types), Arc::new(objects), vec![vec![1.5, 7.0]]).unwrap()
    }

    #[test]
    fn a_value_per_feature_of_its_type_is_required() {
        let s = state();
        let wrong = State::from_values(s.types.clone(), s.objects.clone(), vec![vec![1.0]]);
        assert!(matches!(wrong, Err(StateError::Shape { got: 1, want: 2, .. })));
        let none = State::from_values(s.types.clone(), s.objects.clone(), vec![]);
        assert!(matches!(none, Err(StateError::Shape { got: 0, want: 2, .. })));
    }

    #[test]
    fn hidden_features_are_refused_to_the_learner_only() {
        let s = state();
        let r = ObjectId(0);
        assert_eq!(s.get(r, "fuel").unwrap(), 7.0);
        assert!(matches!(s.get_visible(r, "fuel"), Err(StateError::Hidden { .. })));
        assert_eq!(s.get_visible(r, "x").unwrap(), 1.5);
        assert!(
            matches!(s.get(r, "speed"), Err(StateError::NoSuchFeature { available, .. }) if available == "x, fuel")
        );
    }

    #[test]
    fn the_fingerprint_sees_every_bit_of_every_value() {
        let a = state();
        let mut b = state();
        assert_eq!(a.fingerprint(), b.fingerprint());
        assert!(a.same_features(&b));
        b.set(ObjectId(0), "fuel", 7.0 + f64::EPSILON * 8.0).unwrap();
        assert_ne!(a.fingerprint(), b.fingerprint());
        assert!(!a.same_features(&b));
        let mut c = state();
        c.set(ObjectId(0), "x", -0.0).unwrap();
        let mut d = state();
        d.set(ObjectId(0), "x", 0.0).unwrap();
        assert_ne!(c.fingerprint(), d.fingerprint(), "-0.0 and 0.0 differ bit for bit");
    }

    #[test]
    fn the_visible_fraction_is_capped_and_1_for_an_object_out_of_frame() {
        assert_eq!(Coverage { visible: 0, unoccluded: 0 }.visible_fraction(), 1.0);
        assert_eq!(Coverage { visible: 5, unoccluded: 20 }.visible_fraction(), 0.25);
        assert_eq!(Coverage { visible: 30, unoccluded: 20 }.visible_fraction(), 1.0);
    }
}
