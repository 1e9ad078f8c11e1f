//! PDDL writer. What it writes, the reader reads back to the same [`Domain`] and [`Problem`].
//! An HLA whose skill is not simply "the action itself with all parameters" gets a
//! `;; vispred: skill NAME ?args` line, which other PDDL tools treat as a comment.

use std::fmt::Write;

use vispred_core::formula::FormulaFmt;
use vispred_core::{CostTerm, Domain, Formula, Hla, Objects, PredicateKind, Problem, TypeId, TypeTable};

/// The requirement flags `domain` needs, for writing when none were recorded.
pub fn needed_requirements(domain: &Domain) -> Vec<String> {
    let mut req = vec![":strips".to_string()];
    if !domain.types.is_untyped() {
        req.push(":typing".into());
    }
    let mut neg = false;
    let mut eq = false;
    let mut quant_e = false;
    let mut quant_u = false;
    let mut disj = false;
    let mut visit = |f: &Formula| scan(f, &mut neg, &mut eq, &mut quant_e, &mut quant_u, &mut disj);
    domain.hlas.iter().for_each(|h| visit(&h.pre));
    domain.hlas.iter().flat_map(|h| &h.effects).for_each(|e| visit(&e.cond));
    domain.derived.rules().iter().for_each(|r| visit(&r.body));
    for (flag, on) in [
        (":negative-preconditions", neg),
        (":disjunctive-preconditions", disj),
        (":equality", eq),
        (":existential-preconditions", quant_e),
        (":universal-preconditions", quant_u),
        (":derived-predicates", domain.has_derived()),
        (":conditional-effects", domain.hlas.iter().any(|h| !h.effects.is_empty())),
        (":action-costs", uses_costs(domain)),
    ] {
        if on {
            req.push(flag.to_string());
        }
    }
    req
}

fn uses_costs(domain: &Domain) -> bool {
    !domain.functions.is_empty() || domain.hlas.iter().any(|h| h.cost.is_some())
}

fn scan(f: &Formula, neg: &mut bool, eq: &mut bool, qe: &mut bool, qu: &mut bool, disj: &mut bool) {
    match f {
        Formula::Atom(_) | Formula::Compare(..) => {}
        Formula::Eq(..) => *eq = true,
        Formula::Not(g) => {
            *neg = true;
            scan(g, neg, eq, qe, qu, disj)
        }
        Formula::And(fs) => fs.iter().for_each(|g| scan(g, neg, eq, qe, qu, disj)),
        Formula::Or(fs) => {
            *disj = true;
            fs.iter().for_each(|g| scan(g, neg, eq, qe, qu, disj))
        }
        Formula::Imply(a, b) => {
            *disj = true;
            scan(a, neg, eq, qe, qu, disj);
            scan(b, neg, eq, qe, qu, disj)
        }
        Formula::Exists(_, g) => {
            *qe = true;
            scan(g, neg, eq, qe, qu, disj)
        }
        Formula::Forall(_, g) => {
            *qu = true;
            scan(g, neg, eq, qe, qu, disj)
        }
    }
}

/// Names with their types as a PDDL typed list, consecutive names of one type sharing its
/// label: `a b - block c - plate`. `object` is left implicit only where no other type follows:
/// a bare name takes the type written after it, so `?a ?b - t` would make `?a` a `t` too.
fn typed_list(items: &[(&str, TypeId)], types: &TypeTable) -> String {
    let mut out = String::new();
    let mut i = 0;
    while i < items.len() {
        let ty = items[i].1;
        let mut j = i;
        while j < items.len() && items[j].1 == ty {
            if !out.is_empty() {
                out.push(' ');
            }
            out.push_str(items[j].0);
            j += 1;
        }
        if ty != TypeId::OBJECT || j < items.len() {
            let _ = write!(out, " - {}", types.name(ty));
        }
        i = j;
    }
    out
}

fn typed_objects(objects: &Objects, types: &TypeTable, skip: usize) -> String {
    let list: Vec<(&str, TypeId)> = objects.iter().skip(skip).map(|(_, o)| (o.name.as_str(), o.ty)).collect();
    typed_list(&list, types)
}

fn typed_vars(vars: &[vispred_core::VarDecl], slots: impl IntoIterator<Item = u16>, types: &TypeTable) -> String {
    let list: Vec<(&str, TypeId)> =
        slots.into_iter().map(|s| (vars[s as usize].name.as_str(), vars[s as usize].ty)).collect();
    typed_list(&list, types)
}

pub fn write_domain(domain: &Domain) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "(define (domain {})", domain.name);
    let req = if domain.requirements.is_empty() { needed_requirements(domain) } else { domain.requirements.clone() };
    let _ = writeln!(s, "  (:requirements {})", req.join(" "));
    if !domain.types.is_untyped() {
        let _ = writeln!(s, "  (:types {})", domain.types);
    }
    if !domain.constants.is_empty() {
        let _ = writeln!(s, "  (:constants {})", typed_objects(&domain.constants, &domain.types, 0));
    }
    s.push_str("  (:predicates");
    for (_, p) in domain.predicates.iter() {
        let names: Vec<String> =
            (0..p.params.len()).map(|i| p.param_names.get(i).cloned().unwrap_or_else(|| format!("?x{i}"))).collect();
        let list: Vec<(&str, TypeId)> = names.iter().map(String::as_str).zip(p.params.iter().copied()).collect();
        let params = typed_list(&list, &domain.types);
        let _ = write!(s, "\n    ({}{}{params})", p.name, if params.is_empty() { "" } else { " " });
        if p.kind == PredicateKind::Derived
            && domain.derived.rules().iter().all(|r| r.pred != domain.predicates.get(&p.name).unwrap())
        {
            s.push_str(" ; derived, no rules: always false");
        }
    }
    s.push_str(")\n");
    if uses_costs(domain) {
        s.push_str("  (:functions (total-cost) - number");
        for f in &domain.functions {
            let _ = write!(s, " ({}", f.name);
            for (i, ty) in f.params.iter().enumerate() {
                let _ = write!(s, " ?x{i} - {}", domain.types.name(*ty));
            }
            s.push_str(") - number");
        }
        s.push_str(")\n");
    }
    for r in domain.derived.rules() {
        let text = r.to_pddl(&domain.predicates, &domain.types, &domain.constants);
        let _ = writeln!(s, "  {}", text.replace('\n', "\n  "));
    }
    for h in &domain.hlas {
        write_action(&mut s, h, domain);
    }
    s.push_str(")\n");
    s
}

fn write_action(s: &mut String, h: &Hla, domain: &Domain) {
    let fmt =
        FormulaFmt { vars: &h.vars, preds: &domain.predicates, types: &domain.types, constants: &domain.constants };
    let default_skill = h.skill.name == h.name && h.skill.args.iter().copied().eq(0..h.num_params as u16);
    if !default_skill {
        let args: Vec<_> = h.skill.args.iter().map(|&a| h.vars[a as usize].name.as_str()).collect();
        let _ = writeln!(s, "  ;; vispred: skill {} {}", h.skill.name, args.join(" "));
    }
    let _ = writeln!(s, "  (:action {}", h.name);
    let _ = writeln!(s, "    :parameters ({})", typed_vars(&h.vars, 0..h.num_params as u16, &domain.types));
    let _ = writeln!(s, "    :precondition {}", fmt.formula(&h.pre));
    let mut eff: Vec<String> = h.add.iter().map(|a| fmt.atom(a)).collect();
    eff.extend(h.del.iter().map(|a| format!("(not {})", fmt.atom(a))));
    for e in &h.effects {
        let mut lits: Vec<String> = e.add.iter().map(|a| fmt.atom(a)).collect();
        lits.extend(e.del.iter().map(|a| format!("(not {})", fmt.atom(a))));
        let mut text = format!("(and {})", lits.join(" "));
        if e.cond != Formula::truth() {
            text = format!("(when {} {text})", fmt.formula(&e.cond));
        }
        if !e.vars.is_empty() {
            text = format!("(forall ({}) {text})", typed_vars(&h.vars, e.vars.iter().copied(), &domain.types));
        }
        eff.push(text);
    }
    match &h.cost {
        None => {}
        Some(CostTerm::Const(c)) => eff.push(format!("(increase (total-cost) {c})")),
        Some(CostTerm::Function { function, args }) => {
            let args: String = args.iter().map(|t| format!(" {}", fmt.term(*t))).collect();
            eff.push(format!("(increase (total-cost) ({}{args}))", domain.functions[*function].name));
        }
    }
    let _ = writeln!(s, "    :effect (and {}))", eff.join(" "));
}

pub fn write_problem(problem: &Problem, domain: &Domain) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "(define (problem {})", problem.name);
    let dn = if problem.domain_name.is_empty() { &domain.name } else { &problem.domain_name };
    let _ = writeln!(s, "  (:domain {dn})");
    let _ = writeln!(s, "  (:objects {})", typed_objects(&problem.objects, &domain.types, domain.constants.len()));
    s.push_str("  (:init");
    for a in problem.init.iter() {
        let _ = write!(s, "\n    {}", a.display(&domain.predicates, &problem.objects));
    }
    for ((f, args), v) in &problem.function_values {
        let args: String = args.iter().map(|o| format!(" {}", problem.objects.name(*o))).collect();
        let _ = write!(s, "\n    (= ({}{args}) {v})", domain.functions[*f].name);
    }
    s.push_str(")\n");
    let fmt = FormulaFmt {
        vars: &problem.goal.vars,
        preds: &domain.predicates,
        types: &domain.types,
        constants: &problem.objects,
    };
    if problem.metric {
        let _ = writeln!(s, "  (:goal {})", fmt.formula(&problem.goal.formula));
        s.push_str("  (:metric minimize (total-cost)))\n");
    } else {
        let _ = writeln!(s, "  (:goal {}))", fmt.formula(&problem.goal.formula));
    }
    s
}
