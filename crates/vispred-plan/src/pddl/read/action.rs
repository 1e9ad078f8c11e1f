//! An action: parameters, precondition, effects (plain, conditional, universal, cost) and the
//! `skill` pragma that names the skill it runs.

use vispred_core::parse::{ParseCtx, VarScope, parse_formula, parse_term, parse_var_decls};
use vispred_core::sexpr::{Pragma, SExpr};
use vispred_core::{
    CondEffect, CostTerm, Domain, Formula, FunctionDecl, Hla, LiftedAtom, PredicateKind, SkillCall, Slot, SyntaxError,
};

use super::{cost_number, err, function_term, is_total_cost};

pub(super) fn read_action(
    s: &SExpr,
    domain: &Domain,
    pragma: Option<&Pragma>,
    source: &str,
) -> Result<Hla, SyntaxError> {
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
