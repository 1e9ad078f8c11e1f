//! What predicate programs can use: the globals (the state API's value
//! types, `math`, `sum`, `round`, `pow`, `evaluate_simple_assertion`) and a prelude of the
//! annotation names VLM code writes (`Sequence`, `List`, `Set`, `RawState`, ...).

pub(crate) mod ctx;
pub(crate) mod math;
pub mod state;
pub(crate) mod values;

use starlark::environment::{FrozenModule, Globals, GlobalsBuilder, LibraryExtension, Module};
use starlark::eval::Evaluator;
use starlark::starlark_module;
use starlark::syntax::AstModule;
use starlark::values::Value;

use self::state::StateValue;
use self::values::{ImageValue, ObjectValue, TypeValue};
use crate::program::dialect;

#[starlark_module]
#[starlark_types(StateValue as State, ObjectValue as Object, TypeValue as Type, ImageValue as Image)]
fn api_globals(builder: &mut GlobalsBuilder) {
    /// `evaluate_simple_assertion(text, image)`, the same as the state method.
    fn evaluate_simple_assertion<'v>(
        #[starlark(require = pos)] assertion: &str,
        #[starlark(require = pos)] image: Value<'v>,
        eval: &mut Evaluator<'v, '_, '_>,
    ) -> anyhow::Result<bool> {
        state::assert_simple(assertion, image, eval)
    }
}

/// Annotation names as the typing module would provide them.
const PRELUDE: &str = "\
RawState = State
Sequence = list
List = list
Collection = list
Iterable = list
Set = set
Dict = dict
Tuple = tuple
Any = typing.Any
Callable = typing.Callable
";

/// The globals and prelude every program is compiled against (built once per engine).
pub(crate) struct Environment {
    pub globals: Globals,
    pub prelude: FrozenModule,
}

/// The prelude (fixed text of this crate) did not load: a bug here, not in a program.
#[derive(Debug, thiserror::Error)]
#[error("the prelude of the state API did not load")]
pub struct PreludeError(#[source] anyhow::Error);

impl Environment {
    pub fn new() -> Result<Self, PreludeError> {
        use LibraryExtension::*;
        let globals = GlobalsBuilder::extended_by(&[Typing, Print, StructType, SetType, Map, Filter])
            .with(math::builtins)
            .with_namespace("math", math::math_module)
            .with(api_globals)
            .build();
        let starlark = |e: starlark::Error| PreludeError(e.into_anyhow());
        let ast = AstModule::parse("<prelude>", PRELUDE.to_string(), &dialect()).map_err(starlark)?;
        let prelude = Module::with_temp_heap(|module| {
            Evaluator::new(&module).eval_module(ast, &globals).map_err(starlark)?;
            module.freeze().map_err(|e| PreludeError(e.into()))
        })?;
        Ok(Environment { globals, prelude })
    }
}
