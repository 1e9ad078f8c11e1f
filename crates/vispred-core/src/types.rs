//! Object types: single inheritance from the root type `object`, each type with an ordered list
//! of named features (some of which may be hidden from the learner).

use std::collections::HashMap;
use std::fmt;

use crate::error::CoreError;

/// Index of a type in its [`TypeTable`]. `TypeId(0)` is always the root type `object`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TypeId(pub u32);

impl TypeId {
    /// The root type every other type descends from.
    pub const OBJECT: TypeId = TypeId(0);

    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// A named feature of a type. Hidden features exist in the simulator's state (a judge may read
/// them) but the learner must never see them: they are what only the image shows.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Feature {
    pub name: String,
    pub visible: bool,
}

impl Feature {
    pub fn visible(name: impl Into<String>) -> Self {
        Feature { name: name.into(), visible: true }
    }

    pub fn hidden(name: impl Into<String>) -> Self {
        Feature { name: name.into(), visible: false }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Type {
    pub name: String,
    /// `None` only for the root type `object`.
    pub parent: Option<TypeId>,
    /// The complete, ordered feature list of this type (not inherited implicitly).
    pub features: Vec<Feature>,
}

/// All types of a domain or environment.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TypeTable {
    types: Vec<Type>,
    by_name: HashMap<String, TypeId>,
}

impl Default for TypeTable {
    fn default() -> Self {
        Self::new()
    }
}

impl TypeTable {
    /// A table holding only the root type `object`.
    pub fn new() -> Self {
        let root = Type { name: "object".to_string(), parent: None, features: Vec::new() };
        let mut by_name = HashMap::new();
        by_name.insert(root.name.clone(), TypeId::OBJECT);
        TypeTable { types: vec![root], by_name }
    }

    /// Adds a type below `parent` (the root when `None`).
    pub fn add(&mut self, name: &str, parent: Option<TypeId>) -> Result<TypeId, CoreError> {
        self.add_with_features(name, parent, Vec::new())
    }

    pub fn add_with_features(
        &mut self,
        name: &str,
        parent: Option<TypeId>,
        features: Vec<Feature>,
    ) -> Result<TypeId, CoreError> {
        if self.by_name.contains_key(&name.to_lowercase()) {
            return Err(CoreError::Duplicate { what: "type", name: name.to_string() });
        }
        let parent = parent.unwrap_or(TypeId::OBJECT);
        if parent.index() >= self.types.len() {
            return Err(CoreError::NoSuchParent { name: name.to_string(), parent: parent.0 });
        }
        let id = TypeId(self.types.len() as u32);
        self.types.push(Type { name: name.to_string(), parent: Some(parent), features });
        self.by_name.insert(name.to_lowercase(), id);
        Ok(id)
    }

    /// Re-parents an existing type. Used by PDDL readers, where `(:types a - b b)` may name a
    /// parent before declaring it. Refuses to create a cycle.
    pub fn set_parent(&mut self, ty: TypeId, parent: TypeId) -> Result<(), CoreError> {
        if ty == TypeId::OBJECT {
            return Err(CoreError::RootParent);
        }
        if self.is_subtype(parent, ty) {
            return Err(CoreError::TypeCycle { ty: self.name(ty).to_string() });
        }
        self.types[ty.index()].parent = Some(parent);
        Ok(())
    }

    pub fn get(&self, name: &str) -> Option<TypeId> {
        self.by_name.get(crate::error::name_key(name).as_ref()).copied()
    }

    pub fn ty(&self, id: TypeId) -> &Type {
        &self.types[id.index()]
    }

    pub fn name(&self, id: TypeId) -> &str {
        &self.types[id.index()].name
    }

    pub fn len(&self) -> usize {
        self.types.len()
    }

    pub fn is_empty(&self) -> bool {
        self.types.is_empty()
    }

    pub fn ids(&self) -> impl Iterator<Item = TypeId> + '_ {
        (0..self.types.len() as u32).map(TypeId)
    }

    /// `true` when `sub` is `sup` or one of its descendants.
    pub fn is_subtype(&self, sub: TypeId, sup: TypeId) -> bool {
        let mut cur = Some(sub);
        while let Some(t) = cur {
            if t == sup {
                return true;
            }
            cur = self.types[t.index()].parent;
        }
        false
    }

    /// The most specific type both `a` and `b` descend from.
    pub fn common_ancestor(&self, a: TypeId, b: TypeId) -> TypeId {
        let mut cur = Some(a);
        while let Some(t) = cur {
            if self.is_subtype(b, t) {
                return t;
            }
            cur = self.types[t.index()].parent;
        }
        TypeId::OBJECT
    }

    /// Position of `feature` in the type's feature list.
    pub fn feature_index(&self, ty: TypeId, feature: &str) -> Option<usize> {
        self.types[ty.index()].features.iter().position(|f| f.name == feature)
    }

    /// `true` when the table declares nothing but `object` (an untyped PDDL domain).
    pub fn is_untyped(&self) -> bool {
        self.types.len() == 1
    }
}

impl fmt::Display for TypeTable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, t) in self.types.iter().enumerate().skip(1) {
            if i > 1 {
                write!(f, " ")?;
            }
            let parent = t.parent.map(|p| self.name(p)).unwrap_or("object");
            write!(f, "{} - {}", t.name, parent)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hierarchy_and_features() {
        let mut t = TypeTable::new();
        let block = t.add_with_features("block", None, vec![Feature::visible("x"), Feature::hidden("heavy")]).unwrap();
        let small = t.add("small", Some(block)).unwrap();
        assert!(t.is_subtype(small, block));
        assert!(t.is_subtype(small, TypeId::OBJECT));
        assert!(!t.is_subtype(block, small));
        assert_eq!(t.feature_index(block, "heavy"), Some(1));
        assert!(t.add("block", None).is_err());
        assert!(t.set_parent(block, small).is_err(), "cycle must be refused");
    }
}
