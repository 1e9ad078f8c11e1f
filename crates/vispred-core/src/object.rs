//! Objects and the ordered object set of a task or state. Objects are referred to by
//! [`ObjectId`], a dense index into their [`Objects`] set, so atoms stay small and `Copy`.

use std::collections::HashMap;

use crate::error::CoreError;
use crate::types::{TypeId, TypeTable};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct ObjectId(pub u32);

impl ObjectId {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Object {
    /// The object's name in its task (`block0`, `robby`, `plate1`): its one identifier
    /// everywhere a person or a VLM reads it — the set-of-marks label drawn on the image,
    /// assertions, prompts and PDDL atoms — so a question about `block0` is about the
    /// `block0` of `(On block0 block1)`.
    pub name: String,
    pub ty: TypeId,
    /// The reference's body id (kept in fingerprints and as a program's `obj.id`; not drawn).
    pub id: u32,
}

/// An ordered set of objects with name lookup. Domain constants come first when a PDDL problem
/// is read, so a constant has the same [`ObjectId`] in every problem of its domain.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Objects {
    list: Vec<Object>,
    by_name: HashMap<String, ObjectId>,
}

impl Objects {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn add(&mut self, name: &str, ty: TypeId, id: u32) -> Result<ObjectId, CoreError> {
        if self.by_name.contains_key(&name.to_lowercase()) {
            return Err(CoreError::Duplicate { what: "object", name: name.to_string() });
        }
        let oid = ObjectId(self.list.len() as u32);
        self.list.push(Object { name: name.to_string(), ty, id });
        self.by_name.insert(name.to_lowercase(), oid);
        Ok(oid)
    }

    pub fn get(&self, name: &str) -> Option<ObjectId> {
        self.by_name.get(crate::error::name_key(name).as_ref()).copied()
    }

    pub fn object(&self, id: ObjectId) -> &Object {
        &self.list[id.index()]
    }

    pub fn name(&self, id: ObjectId) -> &str {
        &self.list[id.index()].name
    }

    pub fn len(&self) -> usize {
        self.list.len()
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = (ObjectId, &Object)> {
        self.list.iter().enumerate().map(|(i, o)| (ObjectId(i as u32), o))
    }

    /// The objects whose type is `ty` or a descendant of it, in set order.
    pub fn of_type(&self, types: &TypeTable, ty: TypeId) -> Vec<ObjectId> {
        self.iter().filter(|(_, o)| types.is_subtype(o.ty, ty)).map(|(id, _)| id).collect()
    }

    /// For every type of `types`, the objects of that type (subtypes included).
    pub fn by_type(&self, types: &TypeTable) -> Vec<Vec<ObjectId>> {
        types.ids().map(|t| self.of_type(types, t)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_looked_up_case_insensitively() {
        let mut types = TypeTable::new();
        let block = types.add("block", None).unwrap();
        let mut objects = Objects::new();
        let a = objects.add("BlockA", block, 3).unwrap();
        assert_eq!(objects.get("blocka"), Some(a));
        assert_eq!(objects.get("BLOCKA"), Some(a));
        assert_eq!(objects.get("blockb"), None);
        assert!(matches!(objects.add("blocka", block, 4), Err(CoreError::Duplicate { what: "object", .. })));
        assert_eq!(objects.len(), 1);
        assert_eq!(objects.object(a).name, "BlockA", "the label is the name");
    }

    #[test]
    fn objects_of_a_type_include_subtypes_in_set_order() {
        let mut types = TypeTable::new();
        let item = types.add("item", None).unwrap();
        let cup = types.add("cup", Some(item)).unwrap();
        let robot = types.add("robot", None).unwrap();
        let mut objects = Objects::new();
        let c = objects.add("c", cup, 0).unwrap();
        let r = objects.add("r", robot, 0).unwrap();
        let i = objects.add("i", item, 1).unwrap();
        assert_eq!(objects.of_type(&types, item), [c, i]);
        assert_eq!(objects.of_type(&types, cup), [c]);
        assert_eq!(objects.of_type(&types, TypeId::OBJECT), [c, r, i]);
        let by_type = objects.by_type(&types);
        assert_eq!(by_type.len(), types.len());
        assert_eq!(by_type[robot.index()], [r]);
    }
}
