//! Checking a proposed program or rule before it joins the pool. A rejection that the model
//! can fix ([`Rejection::Repair`]) carries the message the repair prompt sends back — what is
//! wrong, where (line and column) and, where known, what to write instead (a name that breaks
//! the identifier rule of `vispred_core::name` says which part of it); a name the pool has
//! already is a duplicate (the first definition wins, docs/design.md §3.4) and is not sent back.
//! Running a program on the data's states is the caller's step: it needs the sandbox.

use std::sync::Arc;

use vispred_core::name::{NameError, check_name};
use vispred_core::{PredicateId, TypeId, TypeTable};
use vispred_nsp::{Limits, NspProgram};

use crate::candidate::{CandId, Pool, Template};

/// A piece that passed: what the pool needs to add it.
#[derive(Clone, Debug, PartialEq)]
pub struct Checked {
    pub name: String,
    pub params: Vec<TypeId>,
    pub template: Template,
}

/// Why a piece was not taken.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Rejection {
    /// Something the model can fix; the message says what and where.
    Repair(String),
    /// The pool has a predicate of this name already.
    Duplicate(String),
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rejection::Repair(m) => f.write_str(m),
            Rejection::Duplicate(name) => write!(f, "a predicate named `{name}` exists already"),
        }
    }
}

/// Loads `source` as a program of our dialect (header, normalisation, syntax, `holds`, arity,
/// type names: see [`NspProgram::parse`]), without running it.
pub fn check_program(source: &str, pool: &Pool, limits: &Limits) -> Result<Checked, Rejection> {
    let types: &Arc<TypeTable> = pool.types();
    // The reference's concept predicates are Python over a set of atoms (docs/design.md §3.5); ours are
    // rules, so such a program goes back asking for the rule.
    const AS_RULE: &str = "a predicate defined over other predicates' atoms is written as one \
                           `(:derived (Name ?x - type) body)` rule in a ```pddl block, not as a program";
    let over_atoms = source.lines().position(|l| {
        let l = l.trim_start();
        l.starts_with("def ") && l.split_once('(').is_some_and(|(_, args)| args.contains("atoms"))
    });
    let program = NspProgram::parse("proposal", source, types, limits)
        .map_err(|e| Rejection::Repair(if over_atoms.is_some() { format!("{e}; {AS_RULE}") } else { e.to_string() }))?;
    if let Some(line) = over_atoms {
        return Err(Rejection::Repair(format!(
            "proposal:{}: a program reads the state (`def holds(state, objects)`), not atoms; {AS_RULE}",
            line + 1
        )));
    }
    if pool.find(&program.name).is_some() {
        return Err(Rejection::Duplicate(program.name.clone()));
    }
    Ok(Checked {
        name: program.name.clone(),
        params: program.params.iter().map(|p| p.ty).collect(),
        template: Template::Program { source: source.to_string() },
    })
}

/// Parses `text` as one `(:derived (Head ?x - type …) body)` rule over the pool's
/// predicates; its dependencies are the pool's candidates its body names.
pub fn check_rule(text: &str, pool: &Pool) -> Result<Checked, Rejection> {
    use vispred_core::derived::{declare_derived_head, parse_derived_form};
    let repair = |e: vispred_core::SyntaxError| Rejection::Repair(e.to_string());
    let (forms, _) = vispred_core::sexpr::parse_all(text, "rule").map_err(repair)?;
    let form = match forms.as_slice() {
        [form] => form,
        [] => return Err(Rejection::Repair("an empty rule: write one `(:derived (Name ?x - type) body)`".into())),
        _ => {
            return Err(Rejection::Repair(format!("{} forms where one `(:derived …)` rule was expected", forms.len())));
        }
    };
    head_names(form)?;
    let mut table = pool.table().clone();
    let objects = Default::default();
    let before = table.len();
    let head = declare_derived_head(form, "rule", pool.types(), &mut table, &objects).map_err(repair)?;
    let name = table.pred(head).name.clone();
    if head.index() < before {
        return Err(Rejection::Duplicate(name));
    }
    let rule = parse_derived_form(form, "rule", pool.types(), &table, &objects).map_err(repair)?;
    let mut deps: Vec<CandId> = Vec::new();
    let mut unknown = None;
    rule.body.visit_predicates(&mut |p: PredicateId, _| {
        if p == head {
            return;
        }
        match pool.find(&table.pred(p).name) {
            Some(c) if !deps.contains(&c) => deps.push(c),
            Some(_) => {}
            None => unknown = Some(table.pred(p).name.clone()),
        }
    });
    if let Some(n) = unknown {
        return Err(Rejection::Repair(format!("`{n}` is not a predicate of the model")));
    }
    // The pool's rules do not name the new head, so a cycle through negation, `forall` or
    // `count` can only be the rule's own: one that would invalidate every derived candidate.
    if let Err(e) = vispred_core::derived::DerivedSet::new(vec![rule], &table) {
        return Err(Rejection::Repair(format!("`{name}`: {e}; a rule may use itself only positively")));
    }
    deps.sort_unstable();
    Ok(Checked {
        name,
        params: table.pred(head).params.clone(),
        template: Template::Derived { rule: text.to_string(), deps },
    })
}

/// The head's name keeps the identifier rule, and its variables the length cap (checked before
/// the rule is parsed, whose errors would quote them whole).
fn head_names(form: &vispred_core::sexpr::SExpr) -> Result<(), Rejection> {
    let Some(head) = form.as_list().and_then(|items| items.get(1)).and_then(|h| h.as_list()) else { return Ok(()) };
    let Some((name, vars)) = head.split_first() else { return Ok(()) };
    let Some(text) = name.name() else { return Ok(()) };
    let at = |what: &str, span: vispred_core::Span, e: NameError| {
        Rejection::Repair(format!("rule:{span}: the {what} name {e}; {}", vispred_nsp::header::name_rule()))
    };
    check_name(text).map_err(|e| at("predicate", name.span(), e))?;
    for v in vars {
        let Some(word) = v.name() else { continue };
        let (what, word) = word.strip_prefix('?').map_or(("type", word), |var| ("parameter", var));
        if let Err(e @ NameError::TooLong { .. }) = check_name(word) {
            return Err(at(what, v.span(), e));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pool() -> Pool {
        super::super::tests::blocks_pool()
    }

    const BARE: &str = "# Bare(?b: block) — nothing is on the block\n\
                         def holds(state, objects):\n    b, = objects\n    return state.get(b, \"z\") > 0\n";

    #[test]
    fn a_good_program_passes_and_a_broken_one_says_where() {
        let pool = pool();
        let ok = check_program(BARE, &pool, &Limits::default()).unwrap();
        assert_eq!((ok.name.as_str(), ok.params.len()), ("Bare", 1));
        let broken = BARE.replace("return state.get(b, \"z\") > 0", "return state.get(b, \"z\") >");
        let Err(Rejection::Repair(m)) = check_program(&broken, &pool, &Limits::default()) else { panic!() };
        assert!(m.starts_with("proposal:4:"), "{m}");
        let typed = BARE.replace("?b: block", "?b: cube");
        let Err(Rejection::Repair(m)) = check_program(&typed, &pool, &Limits::default()) else { panic!() };
        assert!(m.contains("cube") && m.contains("block"), "{m}");
        let dup = BARE.replace("Bare", "Atop");
        assert_eq!(check_program(&dup, &pool, &Limits::default()), Err(Rejection::Duplicate("Atop".into())));
    }

    #[test]
    fn rules_name_their_dependencies_and_errors_their_place() {
        let pool = pool();
        let rule = "(:derived (Above ?a - block ?b - block)\n  (or (Atop ?a ?b) (exists (?c - block) (and (Atop ?a ?c) (Above ?c ?b)))))";
        let ok = check_rule(rule, &pool).unwrap();
        assert_eq!(ok.name, "Above");
        assert!(matches!(&ok.template, Template::Derived { deps, .. } if deps == &vec![0]));
        let Err(Rejection::Repair(m)) = check_rule("(:derived (Above ?a - block ?b - block)\n  (Under ?a ?b))", &pool)
        else {
            panic!()
        };
        assert!(m.contains("Under") && m.contains(":2:"), "{m}");
        let Err(Rejection::Repair(m)) = check_rule("(:derived (Above ?a - block ?b - block) (Atop ?a ?b)", &pool)
        else {
            panic!()
        };
        assert!(m.contains("rule:"), "{m}");
        assert_eq!(
            check_rule("(:derived (Atop ?a - block ?b - block) (Atop ?b ?a))", &pool),
            Err(Rejection::Duplicate("Atop".into()))
        );
        // A rule through its own negation would make every derived candidate invalid.
        let Err(Rejection::Repair(m)) = check_rule("(:derived (Odd ?b - block) (not (Odd ?b)))", &pool) else {
            panic!()
        };
        assert!(m.contains("only positively"), "{m}");
    }
}
