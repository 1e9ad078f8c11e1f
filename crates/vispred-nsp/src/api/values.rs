//! The Starlark values programs see besides the state: objects, types, image crops, and the
//! callable handles `_<Name>_NSP_holds` through which one predicate uses another.

use std::cmp::Ordering;
use std::fmt;
use std::hash::Hasher;
use std::sync::Arc;

use allocative::Allocative;
use starlark::any::ProvidesStaticType;
use starlark::collections::StarlarkHasher;
use starlark::eval::{Arguments, Evaluator};
use starlark::starlark_simple_value;
use starlark::values::{Heap, NoSerialize, StarlarkPagablePanic, StarlarkValue, Value, ValueLike, starlark_value};
use vispred_core::{BBox, ObjectId, TypeId};

use super::ctx::call_ctx;

/// What the runtime knows about an object, shared by every value that stands for it.
#[derive(Debug)]
pub(crate) struct ObjectInfo {
    pub id: ObjectId,
    pub name: String,
    pub id_name: String,
    pub number: u32,
    pub ty: TypeId,
    pub type_name: Arc<str>,
}

/// An object: `.name`, `.id_name` (`block0`, the label drawn on the image: the name), `.id`, `.type`.
/// Its string form is the `id_name`, so `f"{block} is red"` names it as the image does.
#[derive(Debug, ProvidesStaticType, NoSerialize, Allocative, StarlarkPagablePanic)]
pub(crate) struct ObjectValue(#[allocative(skip)] pub Arc<ObjectInfo>);
starlark_simple_value!(ObjectValue);

impl fmt::Display for ObjectValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0.id_name)
    }
}

#[starlark_value(type = "Object")]
impl<'v> StarlarkValue<'v> for ObjectValue {
    fn get_attr(&self, attribute: &str, heap: Heap<'v>) -> Option<Value<'v>> {
        let o = &self.0;
        Some(match attribute {
            "name" => heap.alloc_str(&o.name).to_value(),
            "id_name" => heap.alloc_str(&o.id_name).to_value(),
            "id" => heap.alloc(o.number),
            "type" => heap.alloc(TypeValue(o.type_name.clone())),
            _ => return None,
        })
    }

    fn dir_attr(&self) -> Vec<String> {
        ["id", "id_name", "name", "type"].map(String::from).to_vec()
    }

    fn equals(&self, other: Value<'v>) -> starlark::Result<bool> {
        Ok(other.downcast_ref::<ObjectValue>().is_some_and(|o| o.0.id == self.0.id))
    }

    fn compare(&self, other: Value<'v>) -> starlark::Result<Ordering> {
        match other.downcast_ref::<ObjectValue>() {
            Some(o) => Ok(self.0.id.cmp(&o.0.id)),
            None => starlark::values::ValueError::unsupported_with(self, "compare", other),
        }
    }

    fn write_hash(&self, hasher: &mut StarlarkHasher) -> starlark::Result<()> {
        hasher.write_u32(self.0.id.0);
        Ok(())
    }
}

/// An object type: `.name`; its string form is the name. The globals `_<type>_type` are these.
#[derive(Debug, ProvidesStaticType, NoSerialize, Allocative, StarlarkPagablePanic)]
pub(crate) struct TypeValue(#[allocative(skip)] pub Arc<str>);
starlark_simple_value!(TypeValue);

impl fmt::Display for TypeValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

#[starlark_value(type = "Type")]
impl<'v> StarlarkValue<'v> for TypeValue {
    fn get_attr(&self, attribute: &str, heap: Heap<'v>) -> Option<Value<'v>> {
        (attribute == "name").then(|| heap.alloc_str(&self.0).to_value())
    }

    fn dir_attr(&self) -> Vec<String> {
        vec!["name".to_string()]
    }

    fn equals(&self, other: Value<'v>) -> starlark::Result<bool> {
        Ok(other.downcast_ref::<TypeValue>().is_some_and(|t| t.0 == self.0))
    }

    fn write_hash(&self, hasher: &mut StarlarkHasher) -> starlark::Result<()> {
        hasher.write(self.0.as_bytes());
        Ok(())
    }
}

/// A crop of the state's labelled image: a box and the objects it was made for. Programs only
/// pass it to `evaluate_simple_assertion`; `.width` and `.height` are its size in pixels.
#[derive(Debug, ProvidesStaticType, NoSerialize, Allocative, StarlarkPagablePanic)]
pub(crate) struct ImageValue {
    #[allocative(skip)]
    pub crop: BBox,
    #[allocative(skip)]
    pub objects: Vec<ObjectId>,
}
starlark_simple_value!(ImageValue);

impl fmt::Display for ImageValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = &self.crop;
        write!(f, "<Image {}x{} at ({}, {})>", c.right + 1 - c.left, c.upper + 1 - c.lower, c.left, c.lower)
    }
}

#[starlark_value(type = "Image")]
impl<'v> StarlarkValue<'v> for ImageValue {
    fn get_attr(&self, attribute: &str, heap: Heap<'v>) -> Option<Value<'v>> {
        let c = &self.crop;
        match attribute {
            "width" => Some(heap.alloc(c.right + 1 - c.left)),
            "height" => Some(heap.alloc(c.upper + 1 - c.lower)),
            _ => None,
        }
    }

    fn dir_attr(&self) -> Vec<String> {
        vec!["height".to_string(), "width".to_string()]
    }
}

/// `_<Name>_NSP_holds(state, objects)`: evaluates another predicate of the same set on the
/// same state, within the caller's limits, and returns its truth value. If that predicate
/// reaches an assertion whose answer is not known yet, the caller stops there too.
#[derive(Debug, ProvidesStaticType, NoSerialize, Allocative, StarlarkPagablePanic)]
pub(crate) struct NspRefValue {
    pub name: String,
}
starlark_simple_value!(NspRefValue);

impl fmt::Display for NspRefValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "_{}_NSP_holds", self.name)
    }
}

#[starlark_value(type = "function")]
impl<'v> StarlarkValue<'v> for NspRefValue {
    fn invoke(
        &self,
        _me: Value<'v>,
        args: &Arguments<'v, '_>,
        eval: &mut Evaluator<'v, '_, '_>,
    ) -> starlark::Result<Value<'v>> {
        args.no_named_args()?;
        let [state, objects] = args.positional(eval.heap())?;
        let target = call_ctx(eval)?.reference(&self.name).map_err(starlark::Error::new_other)?;
        target.check_arguments(objects).map_err(starlark::Error::new_other)?;
        let holds = eval.heap().access_owned_frozen_value(&target.holds);
        let result = eval.eval_function(holds, &[state, objects], &[])?;
        match result.unpack_bool() {
            Some(b) => Ok(Value::new_bool(b)),
            None => Err(starlark::Error::new_other(anyhow::anyhow!(
                "{self} returned a value of type `{}`; it must return a bool",
                result.get_type()
            ))),
        }
    }
}
