//! Deferred assertion queries: what a program asked `evaluate_simple_assertion` about, and the
//! answers it is re-run with. A query is identified by its text and crop box within one state.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};
use vispred_core::{BBox, ObjectId};

/// The answer to one assertion: its truth, or why perception could not decide it.
pub type Answer = Result<bool, String>;

/// What identifies an assertion within one state: the text and the image crop it is about.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct QueryKey {
    pub text: String,
    #[serde(with = "bbox_serde")]
    pub crop: BBox,
}

impl QueryKey {
    fn sort_key(&self) -> (&str, [u32; 4]) {
        (&self.text, [self.crop.left, self.crop.lower, self.crop.right, self.crop.upper])
    }
}

/// An assertion a program reached and could not continue past without an answer.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct AssertionQuery {
    pub text: String,
    /// The attention crop (union of the objects' mask boxes plus margins), image coordinates
    /// with the origin at the bottom-left.
    #[serde(with = "bbox_serde")]
    pub crop: BBox,
    /// The objects the crop was made for (the attention objects).
    #[serde(with = "ids_serde")]
    pub objects: Vec<ObjectId>,
}

impl AssertionQuery {
    pub fn key(&self) -> QueryKey {
        QueryKey { text: self.text.clone(), crop: self.crop }
    }
}

/// The answers known for one state.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Answers {
    map: HashMap<QueryKey, Answer>,
}

impl Answers {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn insert(&mut self, key: QueryKey, answer: Answer) {
        self.map.insert(key, answer);
    }

    pub fn get(&self, key: &QueryKey) -> Option<&Answer> {
        self.map.get(key)
    }

    pub fn len(&self) -> usize {
        self.map.len()
    }

    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    /// Every answer, sorted by key (a deterministic order for the wire).
    pub fn sorted(&self) -> Vec<(QueryKey, Answer)> {
        let mut v: Vec<_> = self.map.iter().map(|(k, a)| (k.clone(), a.clone())).collect();
        v.sort_by(|a, b| a.0.sort_key().cmp(&b.0.sort_key()));
        v
    }
}

impl FromIterator<(QueryKey, Answer)> for Answers {
    fn from_iter<I: IntoIterator<Item = (QueryKey, Answer)>>(iter: I) -> Self {
        Answers { map: iter.into_iter().collect() }
    }
}

pub(crate) mod bbox_serde {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use vispred_core::BBox;

    pub fn serialize<S: Serializer>(b: &BBox, s: S) -> Result<S::Ok, S::Error> {
        [b.left, b.lower, b.right, b.upper].serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<BBox, D::Error> {
        let [left, lower, right, upper] = <[u32; 4]>::deserialize(d)?;
        Ok(BBox { left, lower, right, upper })
    }
}

pub(crate) mod ids_serde {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use vispred_core::ObjectId;

    pub fn serialize<S: Serializer>(ids: &[ObjectId], s: S) -> Result<S::Ok, S::Error> {
        ids.iter().map(|o| o.0).collect::<Vec<u32>>().serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<ObjectId>, D::Error> {
        Ok(Vec::<u32>::deserialize(d)?.into_iter().map(ObjectId).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(text: &str, left: u32) -> QueryKey {
        QueryKey { text: text.into(), crop: BBox { left, lower: 0, right: 9, upper: 9 } }
    }

    #[test]
    fn answers_are_sorted_by_text_then_crop_for_the_wire() {
        let answers: Answers =
            [(key("b", 0), Ok(true)), (key("a", 5), Err("unclear".into())), (key("a", 1), Ok(false))]
                .into_iter()
                .collect();
        let order: Vec<(String, u32)> = answers.sorted().into_iter().map(|(k, _)| (k.text, k.crop.left)).collect();
        assert_eq!(order, [("a".to_string(), 1), ("a".to_string(), 5), ("b".to_string(), 0)]);
    }

    #[test]
    fn the_same_text_on_another_crop_is_another_query() {
        let mut answers = Answers::new();
        answers.insert(key("is red", 0), Ok(true));
        assert_eq!(answers.get(&key("is red", 0)), Some(&Ok(true)));
        assert_eq!(answers.get(&key("is red", 1)), None);
        answers.insert(key("is red", 0), Ok(false));
        assert_eq!(answers.len(), 1);
    }

    #[test]
    fn a_query_crosses_the_wire_as_plain_numbers() {
        let q = AssertionQuery {
            text: "x".into(),
            crop: BBox { left: 1, lower: 2, right: 3, upper: 4 },
            objects: vec![ObjectId(7)],
        };
        let json = serde_json::to_string(&q).unwrap();
        assert_eq!(json, r#"{"text":"x","crop":[1,2,3,4],"objects":[7]}"#);
        assert_eq!(serde_json::from_str::<AssertionQuery>(&json).unwrap(), q);
        assert_eq!(q.key(), QueryKey { text: "x".into(), crop: q.crop });
    }
}
