//! The context native functions see during one call: the state, its objects, the answers
//! known so far, the other (compiled) predicates of the set, and where a deferred assertion is
//! recorded. It travels in `Evaluator::extra`, so programs cannot reach it except through the
//! API. The runtime builds it; the API only reads it.

use std::cell::RefCell;
use std::collections::HashMap;
use std::sync::Arc;

use starlark::any::ProvidesStaticType;
use starlark::environment::FrozenModule;
use starlark::eval::Evaluator;
use starlark::values::{OwnedFrozenValue, Value, ValueLike};
use vispred_core::State;

use super::values::{ImageValue, ObjectInfo, ObjectValue};
use crate::limits::Limits;
use crate::program::NspProgram;
use crate::query::{Answers, AssertionQuery, QueryKey};

/// A program ready to call: what a job runs, and what `_<Name>_NSP_holds` calls.
pub(crate) struct Compiled {
    pub program: Arc<NspProgram>,
    pub holds: OwnedFrozenValue,
    _module: FrozenModule,
}

impl Compiled {
    pub fn new(program: Arc<NspProgram>, holds: OwnedFrozenValue, module: FrozenModule) -> Self {
        Compiled { program, holds, _module: module }
    }

    /// Checks `objects` (a list of `Object`s) against the predicate's parameter types, for
    /// calls from another predicate.
    pub fn check_arguments(&self, objects: Value) -> anyhow::Result<()> {
        let p = &self.program;
        let list = starlark::values::list::ListRef::from_value(objects)
            .map(|l| l.content().to_vec())
            .or_else(|| starlark::values::tuple::TupleRef::from_value(objects).map(|t| t.content().to_vec()));
        let Some(list) = list else {
            anyhow::bail!("{} expects a list of objects, got `{}`", p.name, objects.get_type())
        };
        if list.len() != p.arity() {
            anyhow::bail!("{} takes {} object(s), got {}", p.signature(), p.arity(), list.len());
        }
        for (v, param) in list.iter().zip(&p.params) {
            let Some(o) = v.downcast_ref::<ObjectValue>() else {
                anyhow::bail!("{} expects objects, got a value of type `{}`", p.name, v.get_type())
            };
            if !p.types().is_subtype(o.0.ty, param.ty) {
                anyhow::bail!(
                    "{}: {} is a {}, not a {}",
                    p.signature(),
                    o.0.id_name,
                    o.0.type_name,
                    p.types().name(param.ty)
                );
            }
        }
        Ok(())
    }
}

/// Everything shared by the calls on one state.
pub(crate) struct BatchEnv<'a> {
    pub state: &'a State,
    pub objects: Vec<Arc<ObjectInfo>>,
    pub answers: &'a Answers,
    /// The set's programs by name, for `_<Name>_NSP_holds`; an `Err` says why one is unusable.
    pub programs: HashMap<&'a str, Result<&'a Compiled, String>>,
    pub limits: &'a Limits,
}

impl<'a> BatchEnv<'a> {
    pub fn new(
        state: &'a State,
        answers: &'a Answers,
        programs: HashMap<&'a str, Result<&'a Compiled, String>>,
        limits: &'a Limits,
    ) -> Self {
        let type_names: Vec<Arc<str>> = state.types.ids().map(|t| Arc::from(state.types.name(t))).collect();
        let objects = state
            .objects
            .iter()
            .map(|(id, o)| {
                Arc::new(ObjectInfo {
                    id,
                    name: o.name.clone(),
                    id_name: o.name.clone(),
                    number: o.id,
                    ty: o.ty,
                    type_name: type_names[o.ty.index()].clone(),
                })
            })
            .collect();
        BatchEnv { state, objects, answers, programs, limits }
    }
}

/// Where a call stopped because it needs an answer, or why an answer it got was an error.
#[derive(Default)]
pub(crate) struct Interrupt {
    pub pending: Option<AssertionQuery>,
    pub failed: Option<(String, String)>,
}

#[derive(ProvidesStaticType)]
pub(crate) struct CallCtx<'a> {
    env: &'a BatchEnv<'a>,
    pub interrupt: RefCell<Interrupt>,
}

impl<'a> CallCtx<'a> {
    pub fn new(env: &'a BatchEnv<'a>) -> Self {
        CallCtx { env, interrupt: RefCell::new(Interrupt::default()) }
    }

    pub fn state(&self) -> &State {
        self.env.state
    }

    pub fn objects_of_type(&self, name: &str) -> anyhow::Result<Vec<Arc<ObjectInfo>>> {
        let types = &self.env.state.types;
        let Some(ty) = types.get(name) else {
            let known: Vec<&str> = types.ids().skip(1).map(|t| types.name(t)).collect();
            anyhow::bail!("there is no type `{name}`; the types are: {}", known.join(", "))
        };
        Ok(self.env.state.objects.of_type(types, ty).into_iter().map(|o| self.env.objects[o.index()].clone()).collect())
    }

    pub fn object(&self, id: vispred_core::ObjectId) -> &Arc<ObjectInfo> {
        &self.env.objects[id.index()]
    }

    /// The known answer, or a recorded query and an error that stops the program here.
    pub fn assertion(&self, text: &str, image: &ImageValue) -> anyhow::Result<bool> {
        let max = self.env.limits.max_assertion_chars;
        if text.chars().count() > max {
            anyhow::bail!("assertion text is longer than {max} characters");
        }
        let key = QueryKey { text: text.to_string(), crop: image.crop };
        match self.env.answers.get(&key) {
            Some(Ok(b)) => Ok(*b),
            Some(Err(why)) => {
                self.interrupt.borrow_mut().failed = Some((text.to_string(), why.clone()));
                anyhow::bail!("assertion `{text}` could not be answered: {why}")
            }
            None => {
                let query = AssertionQuery { text: key.text, crop: key.crop, objects: image.objects.clone() };
                self.interrupt.borrow_mut().pending = Some(query);
                anyhow::bail!("waiting for the answer to `{text}`")
            }
        }
    }

    /// Another predicate of the set, for `_<Name>_NSP_holds`.
    pub fn reference(&self, name: &str) -> anyhow::Result<&'a Compiled> {
        match self.env.programs.get(name) {
            Some(Ok(c)) => Ok(c),
            Some(Err(why)) => anyhow::bail!("predicate `{name}` cannot be used: {why}"),
            None => anyhow::bail!("`_{name}_NSP_holds` names no predicate of this set"),
        }
    }
}

/// The call context of the evaluation, available only while `holds` runs.
pub(crate) fn call_ctx<'a, 'e>(eval: &'a Evaluator<'_, '_, 'e>) -> anyhow::Result<&'a CallCtx<'e>> {
    eval.extra
        .and_then(|x| x.downcast_ref::<CallCtx<'e>>())
        .ok_or_else(|| anyhow::anyhow!("the state API is only available inside holds(state, objects)"))
}
