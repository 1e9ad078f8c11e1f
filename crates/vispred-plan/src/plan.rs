//! Plans in IPC format: one `(action arg ...)` per line, `;` comments. Reading resolves names
//! against the lifted model, so a plan can be checked without grounding.

use vispred_core::parse::syntax_error;
use vispred_core::sexpr::parse_all;
use vispred_core::{Domain, ObjectId, Problem, Span, SyntaxError};

use crate::search::{Plan, Space};

/// The plan as IPC text, ending with a `; cost = N (unit cost)` line (`general cost` when
/// the problem's metric is `total-cost`), as Fast Downward writes it.
pub fn format_plan(space: &Space, plan: &Plan) -> String {
    let mut s = String::new();
    for &a in &plan.actions {
        s.push_str(&space.task.actions[a as usize].name);
        s.push('\n');
    }
    let kind = if space.task.metric { "general" } else { "unit" };
    s.push_str(&format!("; cost = {} ({kind} cost)\n", plan.cost));
    s
}

/// One step of a plan read from text.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlanStep {
    pub hla: usize,
    pub args: Vec<ObjectId>,
    pub span: Span,
    /// The step as written.
    pub text: String,
}

/// Reads an IPC plan of `problem`.
pub fn parse_plan(text: &str, source: &str, domain: &Domain, problem: &Problem) -> Result<Vec<PlanStep>, SyntaxError> {
    let (top, _) = parse_all(text, source)?;
    let mut steps = Vec::with_capacity(top.len());
    for e in &top {
        let Some(items) = e.as_list() else {
            return Err(syntax_error(source, e.span(), "expected a step `(action arg ...)`"));
        };
        let Some(name) = items.first().and_then(|h| h.name()) else {
            return Err(syntax_error(source, e.span(), "expected a step `(action arg ...)`"));
        };
        let Some(hla) = domain.hlas.iter().position(|h| h.name.eq_ignore_ascii_case(name)) else {
            return Err(syntax_error(source, items[0].span(), format!("unknown action `{name}`")));
        };
        let h = &domain.hlas[hla];
        if items.len() - 1 != h.num_params {
            return Err(syntax_error(
                source,
                e.span(),
                format!("`{}` takes {} argument(s), found {}", h.name, h.num_params, items.len() - 1),
            ));
        }
        let mut args = Vec::with_capacity(h.num_params);
        for (i, a) in items[1..].iter().enumerate() {
            let Some(obj) = a.name().and_then(|n| problem.objects.get(n)) else {
                return Err(syntax_error(
                    source,
                    a.span(),
                    format!("unknown object `{}`", a.name().unwrap_or("(list)")),
                ));
            };
            let want = h.vars[i].ty;
            let have = problem.objects.object(obj).ty;
            if !domain.types.is_subtype(have, want) {
                return Err(syntax_error(
                    source,
                    a.span(),
                    format!(
                        "`{}` has type `{}`, but parameter {} of `{}` needs `{}`",
                        problem.objects.name(obj),
                        domain.types.name(have),
                        h.vars[i].name,
                        h.name,
                        domain.types.name(want)
                    ),
                ));
            }
            args.push(obj);
        }
        let text = format!(
            "({}{})",
            h.name,
            args.iter().map(|o| format!(" {}", problem.objects.name(*o))).collect::<String>()
        );
        steps.push(PlanStep { hla, args, span: e.span(), text });
    }
    Ok(steps)
}
