//! PDDL domain and problem reader: STRIPS, typing with hierarchy, constants, negative,
//! disjunctive and quantified preconditions, equality, `:derived-predicates` (with vispred's
//! `count` extension), conditional and universally quantified effects (`when`, `forall`),
//! `:action-costs` (`total-cost` increases by constants or by static cost functions,
//! `:metric minimize (total-cost)`), `either` types in predicate declarations (read as the
//! members' common ancestor). Anything else is refused with an
//! `unsupported: ...` error at its position.
//!
//! [`domain`] reads a domain's sections, [`action`] its actions, [`problem`] a problem; this
//! module holds what they share (the `define` frame, requirements, objects, cost terms).

mod action;
mod domain;
mod problem;

pub use domain::parse_domain;
pub use problem::parse_problem;

use vispred_core::parse::{parse_typed_names, syntax_error};
use vispred_core::sexpr::SExpr;
use vispred_core::{CoreError, FunctionDecl, Objects, Span, SyntaxError, TypeId, TypeTable};

/// Requirement flags whose features vispred implements.
const SUPPORTED_REQUIREMENTS: &[&str] = &[
    ":strips",
    ":typing",
    ":negative-preconditions",
    ":disjunctive-preconditions",
    ":equality",
    ":existential-preconditions",
    ":universal-preconditions",
    ":quantified-preconditions",
    ":derived-predicates",
    ":adl",
    ":action-costs",
    ":conditional-effects",
];

fn err(source: &str, span: Span, msg: impl Into<String>) -> SyntaxError {
    syntax_error(source, span, msg)
}

fn core_err(source: &str, span: Span, e: CoreError) -> SyntaxError {
    match e {
        CoreError::Syntax(s) => s,
        other => err(source, span, other.to_string()),
    }
}

/// Splits `(define (kind name) sections...)` into its name and sections.
fn define<'a>(top: &'a [SExpr], kind: &str, source: &str) -> Result<(&'a str, &'a [SExpr]), SyntaxError> {
    let Some(first) = top.first() else {
        return Err(err(
            source,
            Span { line: 1, col: 1 },
            format!("empty file: expected `(define ({kind} NAME) ...)`"),
        ));
    };
    if let Some(extra) = top.get(1) {
        return Err(err(source, extra.span(), "unexpected text after the closing `)` of `define`"));
    }
    let items = first.as_list().unwrap_or_default();
    if first.head() != Some("define") || items.len() < 2 {
        return Err(err(source, first.span(), format!("expected `(define ({kind} NAME) ...)`")));
    }
    let header = items[1].as_list().unwrap_or_default();
    if items[1].head() != Some(kind) || header.len() != 2 || header[1].name().is_none() {
        let found = items[1].head().unwrap_or("?");
        let hint =
            if found == "domain" || found == "problem" { format!(" (this is a {found} file)") } else { String::new() };
        return Err(err(source, items[1].span(), format!("expected `({kind} NAME)`{hint}")));
    }
    Ok((header[1].name().unwrap(), &items[2..]))
}

fn section_items(s: &SExpr) -> &[SExpr] {
    &s.as_list().unwrap_or_default()[1..]
}

fn check_requirements(items: &[SExpr], source: &str) -> Result<Vec<String>, SyntaxError> {
    let mut out = Vec::new();
    for r in items {
        let Some(name) = r.as_atom() else {
            return Err(err(source, r.span(), "expected a requirement flag like `:strips`"));
        };
        if !SUPPORTED_REQUIREMENTS.contains(&name) {
            return Err(err(source, r.span(), format!("unsupported: requirement `{name}`")));
        }
        out.push(name.to_string());
    }
    Ok(out)
}

fn read_objects(items: &[SExpr], types: &TypeTable, objects: &mut Objects, source: &str) -> Result<(), SyntaxError> {
    for tn in parse_typed_names(items, source)? {
        if tn.name.starts_with('?') {
            return Err(err(source, tn.span, format!("`{}` looks like a variable, expected an object name", tn.name)));
        }
        let ty = match &tn.ty {
            None => TypeId::OBJECT,
            Some(t) => types.get(t).ok_or_else(|| err(source, tn.type_span, format!("unknown type `{t}`")))?,
        };
        let id = objects.len() as u32;
        objects.add(&tn.name, ty, id).map_err(|e| core_err(source, tn.span, e))?;
    }
    Ok(())
}

/// A function term `(f a ...)` of `functions`: its index and argument terms.
fn function_term<'a>(
    e: &'a SExpr,
    functions: &[FunctionDecl],
    source: &str,
) -> Result<(usize, &'a [SExpr]), SyntaxError> {
    let parts = e.as_list().ok_or_else(|| err(source, e.span(), "expected a function term `(f ...)`"))?;
    let name = parts.first().and_then(|h| h.name()).unwrap_or_default();
    let Some(f) = functions.iter().position(|f| f.name.eq_ignore_ascii_case(name)) else {
        return Err(err(source, e.span(), format!("unknown function `{name}` (declare it in `:functions`)")));
    };
    if parts.len() - 1 != functions[f].params.len() {
        return Err(err(
            source,
            e.span(),
            format!("function `{name}` takes {} arguments, found {}", functions[f].params.len(), parts.len() - 1),
        ));
    }
    Ok((f, &parts[1..]))
}

/// A cost as `:action-costs` allows it: a non-negative integer.
fn cost_number(e: &SExpr, source: &str) -> Result<u32, SyntaxError> {
    let text = e.as_atom().unwrap_or_default();
    if let Ok(n) = text.parse::<u32>() {
        return Ok(n);
    }
    // `5.0` is an integer written as a decimal.
    match text.parse::<f64>() {
        Ok(x) if x >= 0.0 && x.fract() == 0.0 && x <= f64::from(u32::MAX) => Ok(x as u32),
        _ => Err(err(source, e.span(), format!("action costs are non-negative integers, found `{text}`"))),
    }
}

fn is_total_cost(e: &SExpr) -> bool {
    e.as_list().is_some_and(|l| l.len() == 1 && l[0].as_atom().is_some_and(|a| a.eq_ignore_ascii_case("total-cost")))
}
