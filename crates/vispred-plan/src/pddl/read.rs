//! PDDL domain and problem reader: STRIPS, typing with hierarchy, constants, negative,
//! disjunctive and quantified preconditions, equality, `:derived-predicates` (with vispred's
//! `count` extension), conditional and universally quantified effects (`when`, `forall`),
//! `:action-costs` (`total-cost` increases by constants or by static cost functions,
//! `:metric minimize (total-cost)`), `either` types in predicate declarations (read as the
//! members' common ancestor). Anything else is refused with an
//! `unsupported: ...` error at its position.

use vispred_core::derived::{declare_derived_head, parse_derived_form};
use vispred_core::parse::{
    ParseCtx, TypedName, VarScope, parse_formula, parse_ground_atom, parse_term, parse_typed_names,
    parse_typed_names_either, parse_var_decls, syntax_error,
};
use vispred_core::sexpr::{Pragma, SExpr, parse_all};
use vispred_core::{
    AbstractState, CondEffect, CoreError, CostTerm, DerivedSet, Domain, Formula, FunctionDecl, Goal, Hla, LiftedAtom,
    ObjectId, Objects, Predicate, PredicateKind, PredicateTable, Problem, SkillCall, Slot, Span, SyntaxError, TypeId,
    TypeTable,
};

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

fn read_action(s: &SExpr, domain: &Domain, pragma: Option<&Pragma>, source: &str) -> Result<Hla, SyntaxError> {
    let items = s.as_list().unwrap();
    let Some(name) = items.get(1).and_then(|n| n.name()) else {
        return Err(err(source, s.span(), "expected `(:action NAME :parameters (...) ...)`"));
    };
    let ctx = ParseCtx { source, types: &domain.types, preds: &domain.predicates, constants: &domain.constants };
    let mut params = None;
    let mut pre = None;
    let mut eff = None;
    let mut i = 2;
    while i < items.len() {
        let key = &items[i];
        let Some(value) = items.get(i + 1) else {
            return Err(err(source, key.span(), format!("`{}` has no value", key.as_atom().unwrap_or("?"))));
        };
        match key.as_atom() {
            Some(":parameters") => {
                let list = value.as_list().ok_or_else(|| err(source, value.span(), "expected a parameter list"))?;
                params = Some(parse_var_decls(list, &ctx)?);
            }
            Some(":precondition") => pre = Some(value),
            Some(":effect") => eff = Some(value),
            Some(k) => return Err(err(source, key.span(), format!("unknown action field `{k}`"))),
            None => return Err(err(source, key.span(), "expected `:parameters`, `:precondition` or `:effect`")),
        }
        i += 2;
    }
    let params = params.unwrap_or_default();
    let num_params = params.len();
    let mut scope = VarScope::new(params);
    let pre = match pre {
        None => Formula::truth(),
        Some(p) if p.as_list().is_some_and(|l| l.is_empty()) => Formula::truth(),
        Some(p) => parse_formula(p, &ctx, &mut scope)?,
    };
    let effects = match eff {
        None => Effects::default(),
        Some(e) => read_effect(e, &ctx, &mut scope, &domain.functions)?,
    };
    let skill = match pragma {
        Some(p) => read_skill_pragma(p, &scope, num_params, source)?,
        None => SkillCall { name: name.to_string(), args: (0..num_params as u16).collect() },
    };
    let Effects { add, del, effects, cost } = effects;
    Ok(Hla { name: name.to_string(), vars: scope.decls, num_params, pre, add, del, effects, skill, cost })
}

/// `skill NAME ?a ?b`: the skill an HLA runs and which parameters it passes.
fn read_skill_pragma(p: &Pragma, scope: &VarScope, num_params: usize, source: &str) -> Result<SkillCall, SyntaxError> {
    let mut words = p.text.split_whitespace();
    if words.next() != Some("skill") {
        return Err(err(
            source,
            p.span,
            format!("unknown vispred pragma `{}` (expected `skill NAME ?arg ...`)", p.text),
        ));
    }
    let Some(name) = words.next() else {
        return Err(err(source, p.span, "`skill` pragma needs a skill name"));
    };
    let mut args = Vec::new();
    for w in words {
        match scope.lookup(w) {
            Some(s) if (s as usize) < num_params => args.push(s),
            _ => {
                return Err(err(
                    source,
                    p.span,
                    format!("skill argument `{w}` is not a parameter of the action below"),
                ));
            }
        }
    }
    Ok(SkillCall { name: name.to_string(), args })
}

/// An action's effects as read: plain adds and deletes, conditional/universal effects, and
/// its `total-cost` increase.
#[derive(Default)]
struct Effects {
    add: Vec<LiftedAtom>,
    del: Vec<LiftedAtom>,
    effects: Vec<CondEffect>,
    cost: Option<CostTerm>,
}

/// Where a literal goes: the plain effects, or conditional effect `i`.
#[derive(Clone, Copy)]
enum Target {
    Plain,
    Cond(usize),
}

struct EffectReader<'a, 'c> {
    ctx: &'a ParseCtx<'c>,
    functions: &'a [FunctionDecl],
    out: Effects,
}

impl EffectReader<'_, '_> {
    fn push(&mut self, target: Target, atom: LiftedAtom, positive: bool) {
        let (add, del) = match target {
            Target::Plain => (&mut self.out.add, &mut self.out.del),
            Target::Cond(i) => {
                let c = &mut self.out.effects[i];
                (&mut c.add, &mut c.del)
            }
        };
        if positive { add.push(atom) } else { del.push(atom) }
    }

    /// A new conditional effect nested in `target` (its variables and condition extend the
    /// enclosing ones).
    fn nest(&mut self, target: Target, vars: &[Slot], cond: Option<Formula>) -> Target {
        let (mut all_vars, outer) = match target {
            Target::Plain => (Vec::new(), None),
            Target::Cond(i) => (self.out.effects[i].vars.clone(), Some(self.out.effects[i].cond.clone())),
        };
        all_vars.extend_from_slice(vars);
        let cond = match (outer, cond) {
            (Some(o), Some(c)) if o != Formula::truth() => Formula::And(vec![o, c]),
            (_, Some(c)) => c,
            (Some(o), None) => o,
            (None, None) => Formula::truth(),
        };
        self.out.effects.push(CondEffect { vars: all_vars, cond, add: Vec::new(), del: Vec::new() });
        Target::Cond(self.out.effects.len() - 1)
    }

    fn read(&mut self, e: &SExpr, scope: &mut VarScope, target: Target) -> Result<(), SyntaxError> {
        let ctx = self.ctx;
        let items = e.as_list().ok_or_else(|| ctx.err(e.span(), "expected an effect in parentheses"))?;
        match e.head() {
            Some("and") => {
                for part in &items[1..] {
                    self.read(part, scope, target)?;
                }
            }
            Some("not") => {
                let inner = items
                    .get(1)
                    .filter(|_| items.len() == 2)
                    .ok_or_else(|| ctx.err(e.span(), "`not` takes one atom"))?;
                let atom = effect_atom(inner, ctx, scope)?;
                self.push(target, atom, false);
            }
            Some("forall") => {
                let (Some(vars), Some(body), 3) = (items.get(1), items.get(2), items.len()) else {
                    return Err(ctx.err(e.span(), "expected `(forall (?v - type ...) EFFECT)`"));
                };
                let list = vars.as_list().ok_or_else(|| ctx.err(vars.span(), "expected a variable list"))?;
                let decls = parse_var_decls(list, ctx)?;
                if decls.is_empty() {
                    return Err(ctx.err(vars.span(), "`forall` needs at least one variable"));
                }
                let n = decls.len();
                let slots: Vec<Slot> = decls.into_iter().map(|d| scope.push(d)).collect();
                let inner = self.nest(target, &slots, None);
                let result = self.read(body, scope, inner);
                scope.pop(n);
                result?;
            }
            Some("when") => {
                let (Some(cond), Some(body), 3) = (items.get(1), items.get(2), items.len()) else {
                    return Err(ctx.err(e.span(), "expected `(when CONDITION EFFECT)`"));
                };
                let cond = parse_formula(cond, ctx, scope)?;
                let inner = self.nest(target, &[], Some(cond));
                self.read(body, scope, inner)?;
            }
            Some("increase") if items.get(1).is_some_and(is_total_cost) => {
                let Some(amount) = items.get(2).filter(|_| items.len() == 3) else {
                    return Err(ctx.err(e.span(), "expected `(increase (total-cost) AMOUNT)`"));
                };
                if !matches!(target, Target::Plain) {
                    return Err(ctx.err(e.span(), "unsupported: `total-cost` increases under `when` or `forall`"));
                }
                if self.out.cost.is_some() {
                    return Err(ctx.err(e.span(), "an action increases `total-cost` once"));
                }
                self.out.cost = Some(match amount {
                    SExpr::List { .. } => {
                        let (function, args) = function_term(amount, self.functions, ctx.source)?;
                        let args = args.iter().map(|a| parse_term(a, ctx, scope)).collect::<Result<Vec<_>, _>>()?;
                        CostTerm::Function { function, args }
                    }
                    _ => CostTerm::Const(cost_number(amount, ctx.source)?),
                });
            }
            Some("increase" | "decrease" | "assign" | "scale-up" | "scale-down") => {
                return Err(ctx.err(e.span(), "unsupported: numeric effects"));
            }
            _ if items.is_empty() => {}
            _ => {
                let atom = effect_atom(e, ctx, scope)?;
                self.push(target, atom, true);
            }
        }
        Ok(())
    }
}

/// Reads an action's `:effect`; universally quantified variables are added to `scope`.
fn read_effect(
    e: &SExpr,
    ctx: &ParseCtx<'_>,
    scope: &mut VarScope,
    functions: &[FunctionDecl],
) -> Result<Effects, SyntaxError> {
    let mut reader = EffectReader { ctx, functions, out: Effects::default() };
    reader.read(e, scope, Target::Plain)?;
    let mut out = reader.out;
    // `forall`s that only wrap `when`s (or nothing) leave empty effects behind.
    out.effects.retain(|c| !c.add.is_empty() || !c.del.is_empty());
    Ok(out)
}

fn is_total_cost(e: &SExpr) -> bool {
    e.as_list().is_some_and(|l| l.len() == 1 && l[0].as_atom().is_some_and(|a| a.eq_ignore_ascii_case("total-cost")))
}

fn effect_atom(e: &SExpr, ctx: &ParseCtx<'_>, scope: &VarScope) -> Result<LiftedAtom, SyntaxError> {
    let items = e.as_list().ok_or_else(|| ctx.err(e.span(), "expected an atom in parentheses"))?;
    if items.is_empty() || items[0].name().is_none() || items[0].as_atom() == Some("=") {
        return Err(ctx.err(e.span(), "expected an atom `(predicate ?x ...)` in the effect"));
    }
    let atom = vispred_core::parse::parse_atom(items, e.span(), ctx, scope)?;
    if ctx.preds.pred(atom.pred).kind == PredicateKind::Derived {
        return Err(
            ctx.err(e.span(), format!("derived predicate `{}` cannot appear in an effect", ctx.preds.name(atom.pred)))
        );
    }
    Ok(atom)
}

/// Reads a PDDL problem of `domain`. Its objects start with the domain's constants.
pub fn parse_problem(text: &str, source: &str, domain: &Domain) -> Result<Problem, SyntaxError> {
    let (top, _) = parse_all(text, source)?;
    let (name, sections) = define(&top, "problem", source)?;
    let mut objects = domain.constants.clone();
    let mut domain_name = String::new();
    let mut init_sexprs: &[SExpr] = &[];
    let mut goal = None;
    let mut metric = false;
    for s in sections {
        let Some(head) = s.head() else {
            return Err(err(source, s.span(), "expected a problem section like `(:init ...)`"));
        };
        match head {
            ":domain" => domain_name = section_items(s).first().and_then(|d| d.name()).unwrap_or_default().to_string(),
            ":requirements" => {
                check_requirements(section_items(s), source)?;
            }
            ":objects" => read_objects(section_items(s), &domain.types, &mut objects, source)?,
            ":init" => init_sexprs = section_items(s),
            ":goal" => {
                let g = section_items(s);
                if g.len() != 1 {
                    return Err(err(source, s.span(), "`:goal` takes exactly one formula"));
                }
                goal = Some(&g[0]);
            }
            ":metric" => {
                let m = section_items(s);
                let minimize = m.first().and_then(|d| d.as_atom()).is_some_and(|d| d.eq_ignore_ascii_case("minimize"));
                if m.len() != 2 || !minimize || !is_total_cost(&m[1]) {
                    return Err(err(source, s.span(), "unsupported: metrics other than `minimize (total-cost)`"));
                }
                let costs = domain.requirements.iter().any(|r| r == ":action-costs")
                    || !domain.functions.is_empty()
                    || domain.hlas.iter().any(|h| h.cost.is_some());
                if !costs {
                    return Err(err(
                        source,
                        s.span(),
                        "`:metric minimize (total-cost)`, but the domain has no action costs (`:action-costs`)",
                    ));
                }
                metric = true;
            }
            ":constraints" | ":length" => {
                return Err(err(source, s.span(), format!("unsupported: `{head}`")));
            }
            _ => return Err(err(source, s.span(), format!("unknown problem section `{head}`"))),
        }
    }
    let ctx = ParseCtx { source, types: &domain.types, preds: &domain.predicates, constants: &objects };
    let mut init = Vec::with_capacity(init_sexprs.len());
    let mut function_values = std::collections::BTreeMap::new();
    for a in init_sexprs {
        if a.head() == Some("=") {
            let parts = a.as_list().unwrap_or_default();
            if parts.len() != 3 {
                return Err(err(source, a.span(), "expected `(= (f o ...) N)`"));
            }
            let value = cost_number(&parts[2], source)?;
            if is_total_cost(&parts[1]) {
                continue; // total-cost starts at 0 whatever is written
            }
            let (f, args) = function_term(&parts[1], &domain.functions, source)?;
            let mut objs: Vec<ObjectId> = Vec::with_capacity(args.len());
            for o in args {
                let name = o.as_atom().unwrap_or_default();
                let id = objects.get(name).ok_or_else(|| err(source, o.span(), format!("unknown object `{name}`")))?;
                objs.push(id);
            }
            if function_values.insert((f, objs), value).is_some() {
                return Err(err(source, a.span(), "this function value is given twice"));
            }
            continue;
        }
        if a.head() == Some("not") {
            return Err(err(
                source,
                a.span(),
                "`:init` lists true atoms only (the closed-world assumption makes the rest false)",
            ));
        }
        let atom = parse_ground_atom(a, &ctx)?;
        if domain.predicates.pred(atom.pred).kind == PredicateKind::Derived {
            return Err(err(
                source,
                a.span(),
                format!("derived predicate `{}` cannot appear in `:init`", domain.predicates.name(atom.pred)),
            ));
        }
        init.push(atom);
    }
    let Some(goal) = goal else {
        return Err(err(source, Span { line: 1, col: 1 }, "the problem has no `:goal`"));
    };
    let mut scope = VarScope::new(Vec::new());
    let formula = parse_formula(goal, &ctx, &mut scope)?;
    Ok(Problem {
        name: name.to_string(),
        domain_name,
        objects,
        init: AbstractState::from_atoms(init),
        goal: Goal { vars: scope.decls, formula },
        function_values,
        metric,
    })
}
