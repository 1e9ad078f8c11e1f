//! Compiling a program: running its top-level code (under the same limits as a call) and
//! freezing the module, so that `holds` can be called on any number of states.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;

use starlark::environment::Module;
use starlark::eval::Evaluator;
use starlark::syntax::AstModule;

use super::call::{configure, fault_of};
use crate::api::Environment;
use crate::api::ctx::Compiled;
use crate::api::values::{NspRefValue, TypeValue};
use crate::base::panic_message;
use crate::error::{Fault, LoadError, LoadErrorKind};
use crate::limits::Limits;
use crate::program::{NspProgram, dialect};

/// Runs the program's top-level code and freezes it.
pub(crate) fn compile(program: &Arc<NspProgram>, env: &Environment, limits: &Limits) -> Result<Compiled, LoadError> {
    let origin = &program.origin;
    let ast = AstModule::parse(origin, program.source.clone(), &dialect())
        .map_err(|e| LoadError::new(origin, LoadErrorKind::Syntax(e.without_diagnostic().to_string())))?;
    let top_level = |fault: Fault| LoadError::new(origin, LoadErrorKind::TopLevel(Box::new(fault)));
    let frozen = catch_unwind(AssertUnwindSafe(|| {
        Module::with_temp_heap(|module| {
            module.import_public_symbols(&env.prelude);
            let heap = module.heap();
            let types = program.types();
            for t in types.ids().skip(1) {
                let name = types.name(t);
                if name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                    module.set(&format!("_{name}_type"), heap.alloc(TypeValue(Arc::from(name))));
                }
            }
            for r in &program.references {
                module.set(&format!("_{r}_NSP_holds"), heap.alloc(NspRefValue { name: r.clone() }));
            }
            {
                let mut eval = Evaluator::new(&module);
                configure(&mut eval, limits)?;
                eval.eval_module(ast, &env.globals).map_err(|e| fault_of(e, limits))?;
            }
            module.freeze().map_err(|e| Fault::Runtime { message: e.err_msg })
        })
    }))
    .map_err(|p| top_level(Fault::Panic { message: panic_message(p) }))?
    .map_err(top_level)?;
    // `_Name_NSP_holds` is private by Starlark's naming rule, so look it up regardless.
    let (holds, _) =
        frozen.get_any_visibility(&program.entry).map_err(|_| LoadError::new(origin, LoadErrorKind::NoHolds))?;
    if holds.value().get_type() != "function" {
        return Err(LoadError::new(
            origin,
            LoadErrorKind::HoldsSignature(format!(
                "`{}` is a {}, not a function",
                program.entry,
                holds.value().get_type()
            )),
        ));
    }
    Ok(Compiled::new(program.clone(), holds, frozen))
}
