//! A domain: its sections (types, constants, predicates, functions), derived rules and actions.

use vispred_core::derived::{declare_derived_head, parse_derived_form};
use vispred_core::parse::{ParseCtx, TypedName, parse_typed_names, parse_typed_names_either};
use vispred_core::sexpr::{SExpr, parse_all};
use vispred_core::{
    DerivedSet, Domain, FunctionDecl, Objects, Predicate, PredicateKind, PredicateTable, Span, SyntaxError, TypeId,
    TypeTable,
};

use super::action::read_action;
use super::{check_requirements, core_err, define, err, read_objects, section_items};

/// Reads a PDDL domain.
pub fn parse_domain(text: &str, source: &str) -> Result<Domain, SyntaxError> {
    let (top, pragmas) = parse_all(text, source)?;
    let (name, sections) = define(&top, "domain", source)?;
    let mut domain = Domain { name: name.to_string(), ..Domain::default() };
    for s in sections {
        let Some(head) = s.head() else {
            return Err(err(source, s.span(), "expected a domain section like `(:predicates ...)`"));
        };
        match head {
            ":requirements" => domain.requirements = check_requirements(section_items(s), source)?,
            ":types" => read_types(section_items(s), &mut domain.types, source)?,
            ":constants" => read_objects(section_items(s), &domain.types, &mut domain.constants, source)?,
            ":predicates" => read_predicates(section_items(s), &domain.types, &mut domain.predicates, source)?,
            ":derived" | ":action" => {}
            ":functions" => domain.functions = read_functions(section_items(s), &domain.types, source)?,
            ":durative-action" | ":constraints" | ":process" | ":event" => {
                return Err(err(source, s.span(), format!("unsupported: `{head}`")));
            }
            _ => return Err(err(source, s.span(), format!("unknown domain section `{head}`"))),
        }
    }
    // Derived heads first: bodies and actions may use any derived predicate.
    for s in sections.iter().filter(|s| s.head() == Some(":derived")) {
        declare_derived_head(s, source, &domain.types, &mut domain.predicates, &domain.constants)?;
    }
    let mut rules = Vec::new();
    for s in sections.iter().filter(|s| s.head() == Some(":derived")) {
        rules.push(parse_derived_form(s, source, &domain.types, &domain.predicates, &domain.constants)?);
    }
    let mut prev_line = 0;
    for s in sections.iter().filter(|s| s.head() == Some(":action")) {
        let pragma = pragmas.iter().rev().find(|p| p.span.line > prev_line && p.span.line < s.span().line);
        prev_line = s.span().line;
        let hla = read_action(s, &domain, pragma, source)?;
        if domain.hlas.iter().any(|h| h.name.eq_ignore_ascii_case(&hla.name)) {
            return Err(err(source, s.span(), format!("action `{}` is defined twice", hla.name)));
        }
        domain.hlas.push(hla);
    }
    let first_derived = sections.iter().find(|s| s.head() == Some(":derived")).map_or(Span::default(), |s| s.span());
    domain.derived = DerivedSet::new(rules, &domain.predicates).map_err(|e| core_err(source, first_derived, e))?;
    Ok(domain)
}

fn read_types(items: &[SExpr], types: &mut TypeTable, source: &str) -> Result<(), SyntaxError> {
    let names = parse_typed_names(items, source)?;
    // Declare every name first (parents may be named before they are declared).
    for tn in &names {
        for (n, span) in [(Some(&tn.name), tn.span), (tn.ty.as_ref(), tn.type_span)] {
            if let Some(n) = n.filter(|n| types.get(n).is_none()) {
                types.add(n, None).map_err(|e| core_err(source, span, e))?;
            }
        }
    }
    for tn in &names {
        let ty = types.get(&tn.name).unwrap();
        if ty == TypeId::OBJECT {
            if tn.ty.as_deref().is_some_and(|p| !p.eq_ignore_ascii_case("object")) {
                return Err(err(source, tn.span, "the root type `object` cannot have a parent"));
            }
            continue;
        }
        let parent = tn.ty.as_deref().map_or(TypeId::OBJECT, |p| types.get(p).unwrap());
        types.set_parent(ty, parent).map_err(|e| core_err(source, tn.span, e))?;
    }
    Ok(())
}

fn read_predicates(
    items: &[SExpr],
    types: &TypeTable,
    preds: &mut PredicateTable,
    source: &str,
) -> Result<(), SyntaxError> {
    let none = Objects::new();
    for p in items {
        let parts = p.as_list().unwrap_or_default();
        let Some(name) = parts.first().and_then(|h| h.name()) else {
            return Err(err(source, p.span(), "expected a predicate declaration `(name ?x - type ...)`"));
        };
        if name == "=" {
            return Err(err(source, p.span(), "`=` is built in and cannot be declared"));
        }
        // Parameter names of a declaration are documentation only: `(in ?obj ?obj)` is legal.
        let ctx = ParseCtx { source, types, preds: &PredicateTable::new(), constants: &none };
        let mut params = Vec::new();
        let mut param_names = Vec::new();
        for tn in parse_typed_names_either(&parts[1..], source)? {
            if !tn.name.starts_with('?') {
                return Err(err(source, tn.span, format!("expected a variable like `?x`, found `{}`", tn.name)));
            }
            params.push(param_type(&tn, types, &ctx)?);
            param_names.push(tn.name);
        }
        preds
            .add(Predicate { name: name.to_string(), params, param_names, kind: PredicateKind::Primitive })
            .map_err(|e| core_err(source, p.span(), e))?;
    }
    Ok(())
}

/// The type of a declared parameter. Parameter types of predicates and functions only check
/// their atoms, so `(either a b)` reads as the most specific type above both: atoms of either
/// member type stay legal.
fn param_type(tn: &TypedName, types: &TypeTable, ctx: &ParseCtx<'_>) -> Result<TypeId, SyntaxError> {
    if tn.either.is_empty() {
        return vispred_core::parse::resolve_type(tn.ty.as_deref(), tn.type_span, ctx);
    }
    let mut ty: Option<TypeId> = None;
    for m in &tn.either {
        let m = vispred_core::parse::resolve_type(Some(m), tn.type_span, ctx)?;
        ty = Some(ty.map_or(m, |t| types.common_ancestor(t, m)));
    }
    Ok(ty.unwrap_or(TypeId::OBJECT))
}

/// `(:functions (total-cost) - number (f ?x - t ...) - number ...)`: numeric functions, all
/// but `total-cost` static cost tables (the only use `:action-costs` allows).
fn read_functions(items: &[SExpr], types: &TypeTable, source: &str) -> Result<Vec<FunctionDecl>, SyntaxError> {
    let none = Objects::new();
    let ctx = ParseCtx { source, types, preds: &PredicateTable::new(), constants: &none };
    let mut out: Vec<FunctionDecl> = Vec::new();
    let mut i = 0;
    while i < items.len() {
        let item = &items[i];
        if item.as_atom() == Some("-") {
            match items.get(i + 1).and_then(|t| t.as_atom()) {
                Some(t) if t.eq_ignore_ascii_case("number") => {}
                Some(t) => {
                    return Err(err(source, items[i + 1].span(), format!("unsupported: functions of type `{t}`")));
                }
                None => return Err(err(source, item.span(), "`-` must be followed by `number`")),
            }
            i += 2;
            continue;
        }
        let parts = item.as_list().unwrap_or_default();
        let Some(name) = parts.first().and_then(|h| h.name()) else {
            return Err(err(source, item.span(), "expected a function declaration `(name ?x - type ...)`"));
        };
        let mut params = Vec::new();
        for tn in parse_typed_names_either(&parts[1..], source)? {
            if !tn.name.starts_with('?') {
                return Err(err(source, tn.span, format!("expected a variable like `?x`, found `{}`", tn.name)));
            }
            params.push(param_type(&tn, types, &ctx)?);
        }
        if name.eq_ignore_ascii_case("total-cost") {
            if !params.is_empty() {
                return Err(err(source, item.span(), "`total-cost` takes no arguments"));
            }
        } else if out.iter().any(|f| f.name.eq_ignore_ascii_case(name)) {
            return Err(err(source, item.span(), format!("function `{name}` is declared twice")));
        } else {
            out.push(FunctionDecl { name: name.to_string(), params });
        }
        i += 1;
    }
    Ok(out)
}
