//! Parsing formulas, typed lists and atoms from s-expressions, with errors that carry the
//! source name, line and column. Shared by the derived-predicate language and the PDDL reader.

use crate::atom::GroundAtom;
use crate::error::{Span, SyntaxError};
use crate::formula::{CmpOp, CountExpr, Formula, LiftedAtom, Slot, Term, VarDecl};
use crate::object::{ObjectId, Objects};
use crate::predicate::PredicateTable;
use crate::sexpr::SExpr;
use crate::types::{TypeId, TypeTable};

/// What names resolve against while parsing.
pub struct ParseCtx<'a> {
    pub source: &'a str,
    pub types: &'a TypeTable,
    pub preds: &'a PredicateTable,
    /// Objects usable as constants in formulas (domain constants; in a problem, all objects).
    pub constants: &'a Objects,
}

impl ParseCtx<'_> {
    pub fn err(&self, span: Span, message: impl Into<String>) -> SyntaxError {
        SyntaxError { source_name: self.source.to_string(), span, message: message.into() }
    }
}

/// Builds a [`SyntaxError`] for `source`.
pub fn syntax_error(source: &str, span: Span, message: impl Into<String>) -> SyntaxError {
    SyntaxError { source_name: source.to_string(), span, message: message.into() }
}

/// The variables of one scope: parameters first, then quantified variables as they are met.
/// Names may be shadowed by inner quantifiers.
#[derive(Clone, Debug, Default)]
pub struct VarScope {
    pub decls: Vec<VarDecl>,
    visible: Vec<(String, Slot)>,
}

impl VarScope {
    pub fn new(params: Vec<VarDecl>) -> Self {
        let visible = params.iter().enumerate().map(|(i, d)| (d.name.clone(), i as Slot)).collect();
        VarScope { decls: params, visible }
    }

    pub fn lookup(&self, name: &str) -> Option<Slot> {
        self.visible.iter().rev().find(|(n, _)| n.eq_ignore_ascii_case(name)).map(|(_, s)| *s)
    }

    /// Declares a quantified variable, visible until the matching [`VarScope::pop`].
    pub fn push(&mut self, decl: VarDecl) -> Slot {
        let slot = self.decls.len() as Slot;
        self.visible.push((decl.name.clone(), slot));
        self.decls.push(decl);
        slot
    }

    /// Ends the visibility of the last `n` pushed variables (their slots stay allocated).
    pub fn pop(&mut self, n: usize) {
        self.visible.truncate(self.visible.len() - n);
    }
}

/// One entry of a typed list: `?x - block` gives `("?x", Some("block"))`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TypedName {
    pub name: String,
    pub ty: Option<String>,
    /// The member types of an `(either a b ...)` type (then `ty` is `None`); only
    /// [`parse_typed_names_either`] returns these.
    pub either: Vec<String>,
    pub span: Span,
    pub type_span: Span,
}

/// Parses `a b - t c - u d` into names with optional type names. `either` types are refused.
pub fn parse_typed_names(items: &[SExpr], source: &str) -> Result<Vec<TypedName>, SyntaxError> {
    parse_typed_list(items, source, false)
}

/// [`parse_typed_names`] that also accepts `(either a b ...)` types.
pub fn parse_typed_names_either(items: &[SExpr], source: &str) -> Result<Vec<TypedName>, SyntaxError> {
    parse_typed_list(items, source, true)
}

fn parse_typed_list(items: &[SExpr], source: &str, allow_either: bool) -> Result<Vec<TypedName>, SyntaxError> {
    let mut out: Vec<TypedName> = Vec::new();
    let mut pending = 0usize;
    let mut i = 0;
    while i < items.len() {
        let item = &items[i];
        match item {
            SExpr::Atom { text, span, .. } if text == "-" => {
                let Some(ty) = items.get(i + 1) else {
                    return Err(syntax_error(source, *span, "`-` must be followed by a type name"));
                };
                let (ty_name, either) = match ty {
                    SExpr::Atom { text, .. } => (Some(text.clone()), Vec::new()),
                    SExpr::List { items: members, .. } if ty.head() == Some("either") && allow_either => {
                        let names: Option<Vec<String>> =
                            members[1..].iter().map(|m| m.as_atom().map(str::to_string)).collect();
                        match names {
                            Some(n) if !n.is_empty() => (None, n),
                            _ => return Err(syntax_error(source, ty.span(), "expected `(either TYPE TYPE ...)`")),
                        }
                    }
                    SExpr::List { .. } if ty.head() == Some("either") => {
                        return Err(syntax_error(
                            source,
                            ty.span(),
                            "unsupported: `either` types here (they are read in predicate declarations only)",
                        ));
                    }
                    SExpr::List { span, .. } => return Err(syntax_error(source, *span, "expected a type name")),
                };
                if pending == 0 {
                    return Err(syntax_error(source, *span, "`-` with no names before it"));
                }
                let n = out.len();
                for entry in &mut out[n - pending..] {
                    entry.ty = ty_name.clone();
                    entry.either = either.clone();
                    entry.type_span = ty.span();
                }
                pending = 0;
                i += 2;
            }
            SExpr::Atom { text, span, .. } => {
                out.push(TypedName { name: text.clone(), ty: None, either: Vec::new(), span: *span, type_span: *span });
                pending += 1;
                i += 1;
            }
            SExpr::List { span, .. } => {
                return Err(syntax_error(source, *span, "expected a name, found a list"));
            }
        }
    }
    Ok(out)
}

/// Parses a typed variable list (`?x - block ?y`) against known types.
pub fn parse_var_decls(items: &[SExpr], ctx: &ParseCtx<'_>) -> Result<Vec<VarDecl>, SyntaxError> {
    let mut out = Vec::new();
    for tn in parse_typed_names(items, ctx.source)? {
        if !tn.name.starts_with('?') || tn.name.len() < 2 {
            return Err(ctx.err(tn.span, format!("expected a variable like `?x`, found `{}`", tn.name)));
        }
        if out.iter().any(|d: &VarDecl| d.name.eq_ignore_ascii_case(&tn.name)) {
            return Err(ctx.err(tn.span, format!("variable {} declared twice", tn.name)));
        }
        let ty = resolve_type(tn.ty.as_deref(), tn.type_span, ctx)?;
        out.push(VarDecl { name: tn.name, ty });
    }
    Ok(out)
}

pub fn resolve_type(name: Option<&str>, span: Span, ctx: &ParseCtx<'_>) -> Result<TypeId, SyntaxError> {
    match name {
        None => Ok(TypeId::OBJECT),
        Some(n) => ctx.types.get(n).ok_or_else(|| ctx.err(span, format!("unknown type `{n}`"))),
    }
}

fn expect_list<'e>(e: &'e SExpr, ctx: &ParseCtx<'_>, what: &str) -> Result<&'e [SExpr], SyntaxError> {
    e.as_list().ok_or_else(|| ctx.err(e.span(), format!("expected {what}, found `{}`", e.as_atom().unwrap_or(""))))
}

/// Parses a formula in `scope`.
pub fn parse_formula(e: &SExpr, ctx: &ParseCtx<'_>, scope: &mut VarScope) -> Result<Formula, SyntaxError> {
    let items = expect_list(e, ctx, "a formula in parentheses")?;
    let Some(head) = items.first() else {
        return Err(ctx.err(e.span(), "empty formula `()`"));
    };
    let Some(head_name) = head.as_atom() else {
        return Err(ctx.err(head.span(), "expected a predicate name or connective"));
    };
    let args = &items[1..];
    let arity = |n: usize| -> Result<(), SyntaxError> {
        if args.len() == n {
            Ok(())
        } else {
            Err(ctx.err(e.span(), format!("`{head_name}` takes {n} argument(s), found {}", args.len())))
        }
    };
    Ok(match head_name {
        "and" | "or" => {
            let parts = args.iter().map(|a| parse_formula(a, ctx, scope)).collect::<Result<Vec<_>, _>>()?;
            if head_name == "and" { Formula::And(parts) } else { Formula::Or(parts) }
        }
        "not" => {
            arity(1)?;
            Formula::Not(Box::new(parse_formula(&args[0], ctx, scope)?))
        }
        "imply" => {
            arity(2)?;
            let a = parse_formula(&args[0], ctx, scope)?;
            let b = parse_formula(&args[1], ctx, scope)?;
            Formula::Imply(Box::new(a), Box::new(b))
        }
        "exists" | "forall" => {
            arity(2)?;
            let (slots, body) = parse_quantified(&args[0], &args[1], ctx, scope)?;
            if head_name == "exists" { Formula::Exists(slots, body) } else { Formula::Forall(slots, body) }
        }
        "=" | "<" | "<=" | ">" | ">=" => {
            arity(2)?;
            let is_count =
                |a: &SExpr| a.head() == Some("count") || a.as_atom().is_some_and(|t| t.parse::<i64>().is_ok());
            if head_name == "=" && !is_count(&args[0]) && !is_count(&args[1]) {
                Formula::Eq(parse_term(&args[0], ctx, scope)?, parse_term(&args[1], ctx, scope)?)
            } else {
                let op = match head_name {
                    "=" => CmpOp::Eq,
                    "<" => CmpOp::Lt,
                    "<=" => CmpOp::Le,
                    ">" => CmpOp::Gt,
                    _ => CmpOp::Ge,
                };
                Formula::Compare(op, parse_count(&args[0], ctx, scope)?, parse_count(&args[1], ctx, scope)?)
            }
        }
        "count" => return Err(ctx.err(e.span(), "`count` must be compared with `=`, `<`, `<=`, `>` or `>=`")),
        "when" | "preference" | "increase" | "decrease" | "assign" | "scale-up" | "scale-down" => {
            return Err(ctx.err(head.span(), format!("unsupported: `{head_name}`")));
        }
        _ => Formula::Atom(parse_atom(items, e.span(), ctx, scope)?),
    })
}

fn parse_quantified(
    vars: &SExpr,
    body: &SExpr,
    ctx: &ParseCtx<'_>,
    scope: &mut VarScope,
) -> Result<(Vec<Slot>, Box<Formula>), SyntaxError> {
    let decl_items = expect_list(vars, ctx, "a variable list")?;
    let decls = parse_var_decls(decl_items, ctx)?;
    if decls.is_empty() {
        return Err(ctx.err(vars.span(), "a quantifier needs at least one variable"));
    }
    let n = decls.len();
    let slots: Vec<Slot> = decls.into_iter().map(|d| scope.push(d)).collect();
    let result = parse_formula(body, ctx, scope);
    scope.pop(n);
    Ok((slots, Box::new(result?)))
}

fn parse_count(e: &SExpr, ctx: &ParseCtx<'_>, scope: &mut VarScope) -> Result<CountExpr, SyntaxError> {
    if let Some(t) = e.as_atom() {
        return t
            .parse::<i64>()
            .map(CountExpr::Int)
            .map_err(|_| ctx.err(e.span(), format!("expected an integer or `(count ...)`, found `{t}`")));
    }
    let items = e.as_list().unwrap_or_default();
    if e.head() != Some("count") || items.len() != 3 {
        return Err(ctx.err(e.span(), "expected an integer or `(count (?v - type ...) formula)`"));
    }
    let (vars, body) = parse_quantified(&items[1], &items[2], ctx, scope)?;
    Ok(CountExpr::Count { vars, body })
}

pub fn parse_term(e: &SExpr, ctx: &ParseCtx<'_>, scope: &VarScope) -> Result<Term, SyntaxError> {
    let Some(name) = e.name() else {
        return Err(ctx.err(e.span(), "expected a variable or object name, found a list"));
    };
    if name.starts_with('?') {
        return scope.lookup(name).map(Term::Var).ok_or_else(|| ctx.err(e.span(), format!("unbound variable {name}")));
    }
    ctx.constants
        .get(name)
        .map(Term::Const)
        .ok_or_else(|| ctx.err(e.span(), format!("unknown object or constant `{name}`")))
}

/// Parses `(pred t1 ... tn)` (already split into items) and checks arity and types.
pub fn parse_atom(
    items: &[SExpr],
    span: Span,
    ctx: &ParseCtx<'_>,
    scope: &VarScope,
) -> Result<LiftedAtom, SyntaxError> {
    let name = items[0].name().unwrap_or("");
    let Some(pred) = ctx.preds.get(name) else {
        return Err(ctx.err(items[0].span(), format!("unknown predicate `{name}`")));
    };
    let decl = ctx.preds.pred(pred);
    if decl.arity() != items.len() - 1 {
        return Err(ctx.err(span, format!("`{name}` takes {} argument(s), found {}", decl.arity(), items.len() - 1)));
    }
    let mut args = Vec::with_capacity(decl.arity());
    for (i, item) in items[1..].iter().enumerate() {
        let t = parse_term(item, ctx, scope)?;
        let ty = match t {
            Term::Var(s) => scope.decls[s as usize].ty,
            Term::Const(o) => ctx.constants.object(o).ty,
        };
        let want = decl.params[i];
        if !ctx.types.is_subtype(ty, want) && !ctx.types.is_subtype(want, ty) {
            return Err(ctx.err(
                item.span(),
                format!(
                    "argument {} of `{name}` must be of type `{}`, found type `{}`",
                    i + 1,
                    ctx.types.name(want),
                    ctx.types.name(ty)
                ),
            ));
        }
        args.push(t);
    }
    Ok(LiftedAtom { pred, args })
}

/// Parses a ground atom `(pred obj ...)` over `ctx.constants` (a problem's objects).
pub fn parse_ground_atom(e: &SExpr, ctx: &ParseCtx<'_>) -> Result<GroundAtom, SyntaxError> {
    let items = expect_list(e, ctx, "an atom in parentheses")?;
    if items.is_empty() || items[0].as_atom().is_none() {
        return Err(ctx.err(e.span(), "expected `(predicate object ...)`"));
    }
    if items[0].as_atom() == Some("=") {
        return Err(ctx.err(e.span(), "equality is built in and cannot be stated as a fact"));
    }
    let lifted = parse_atom(items, e.span(), ctx, &VarScope::default())?;
    let objs: Vec<ObjectId> = lifted
        .args
        .iter()
        .map(|t| match t {
            Term::Const(o) => *o,
            Term::Var(_) => unreachable!("an empty scope binds no variables"),
        })
        .collect();
    // A typed init atom must really fit its predicate (parse_atom only refuses disjoint types).
    let decl = ctx.preds.pred(lifted.pred);
    for (i, o) in objs.iter().enumerate() {
        let obj = ctx.constants.object(*o);
        if !ctx.types.is_subtype(obj.ty, decl.params[i]) {
            return Err(ctx.err(
                items[i + 1].span(),
                format!(
                    "object `{}` has type `{}`, but argument {} of `{}` needs `{}`",
                    obj.name,
                    ctx.types.name(obj.ty),
                    i + 1,
                    decl.name,
                    ctx.types.name(decl.params[i])
                ),
            ));
        }
    }
    Ok(GroundAtom::new(lifted.pred, &objs))
}
