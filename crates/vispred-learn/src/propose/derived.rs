//! Derived candidates of the grammar, as `:derived` rules over other predicates: negation;
//! exists, forall and "none" over one argument; the transitive closure of a binary predicate
//! and its composition with another (reachability through a chain: a block on a plate through
//! the blocks under it); and count comparisons (equal counts for two objects, at least k).
//! Names grow with what a rule is built from (`via_A_B` of long names passes the length cap),
//! so each is fitted to the identifier rule ([`fit_name`]), deterministically.

use vispred_core::name::fit_name;
use vispred_core::{TypeId, TypeTable};

use crate::candidate::{CandId, Candidate, Pool, Provenance, Template};

/// Which templates to apply, and how many candidates each may make.
#[derive(Clone, Debug)]
pub struct DerivedCaps {
    pub per_template: usize,
    /// The `k` of "count at least k".
    pub at_least: Vec<i64>,
}

impl Default for DerivedCaps {
    fn default() -> Self {
        DerivedCaps { per_template: 400, at_least: vec![2, 3] }
    }
}

/// How deep a candidate's derivation goes (primitives 0).
pub fn depth(pool: &Pool, c: CandId) -> usize {
    match &pool.get(c).template {
        Template::Derived { deps, .. } => {
            1 + deps.iter().filter(|&&d| d != c).map(|&d| depth(pool, d)).max().unwrap_or(0)
        }
        _ => 0,
    }
}

struct Maker<'a> {
    pool: &'a Pool,
    types: &'a TypeTable,
    iteration: usize,
    strategy: Option<String>,
    out: Vec<Candidate>,
}

impl Maker<'_> {
    fn typed(&self, vars: &[(String, TypeId)]) -> String {
        vars.iter().map(|(v, t)| format!("{v} - {}", self.types.name(*t))).collect::<Vec<_>>().join(" ")
    }

    /// `name` must be fitted already ([`fit_name`]) when the body names it (a recursive rule).
    fn push(&mut self, name: String, params: &[(String, TypeId)], body: String, deps: Vec<CandId>, origin: &str) {
        let name = fit_name(&name);
        let head = if params.is_empty() { format!("({name})") } else { format!("({name} {})", self.typed(params)) };
        let rule = format!("(:derived {head}\n    {body})");
        // A rule costs its own arity plus half of what it is built from, so a rule over a
        // cheap predicate beats the same truths built from an expensive one.
        let built: f64 = deps.iter().map(|&x| self.pool.get(x).cost).sum();
        self.out.push(Candidate {
            name,
            params: params.iter().map(|p| p.1).collect(),
            template: Template::Derived { rule, deps },
            cost: params.len() as f64 + 1.0 + 0.5 * built,
            provenance: Provenance {
                origin: origin.into(),
                strategy: self.strategy.clone(),
                iteration: self.iteration,
                ..Provenance::default()
            },
        });
    }
}

fn vars(params: &[TypeId], prefix: &str) -> Vec<(String, TypeId)> {
    params.iter().enumerate().map(|(i, &t)| (format!("?{prefix}{i}"), t)).collect()
}

fn call(name: &str, args: &[String]) -> String {
    if args.is_empty() { format!("({name})") } else { format!("({name} {})", args.join(" ")) }
}

/// Derived candidates, in a fixed order, at most `caps.per_template` of each template:
/// negation and quantifiers over `base`; closures, chains and counts over `core` (the given
/// and selected predicates, and chains made from them).
pub fn propose(
    pool: &Pool,
    base: &[CandId],
    core: &[CandId],
    caps: &DerivedCaps,
    iteration: usize,
    strategy: Option<&str>,
) -> Vec<Candidate> {
    let types = pool.types().clone();
    let mut m = Maker { pool, types: &types, iteration, strategy: strategy.map(str::to_string), out: Vec::new() };
    let cands: Vec<(CandId, &Candidate)> = base.iter().map(|&c| (c, pool.get(c))).collect();
    let core: Vec<(CandId, &Candidate)> = core.iter().map(|&c| (c, pool.get(c))).collect();
    negations(&mut m, &cands, caps);
    quantifiers(&mut m, &cands, caps);
    // Transitive closure of a binary predicate over one type, and its composition with
    // another binary predicate from that type: reachability along a chain.
    let binary_same: Vec<(CandId, &Candidate)> =
        core.iter().copied().filter(|(_, p)| p.arity() == 2 && p.params[0] == p.params[1]).collect();
    closures(&mut m, &binary_same, caps);
    chains(&mut m, &binary_same, &core, caps);
    counts(&mut m, &core, caps);
    m.out
}

/// Negation of each base candidate.
fn negations(m: &mut Maker<'_>, cands: &[(CandId, &Candidate)], caps: &DerivedCaps) {
    let mut count = 0;
    for &(c, p) in cands {
        if count >= caps.per_template || p.name.starts_with("not_") {
            continue;
        }
        let vs = vars(&p.params, "x");
        let args: Vec<String> = vs.iter().map(|v| v.0.clone()).collect();
        m.push(
            format!("not_{}", p.name),
            &vs,
            format!("(not {})", call(&p.name, &args)),
            vec![c],
            "grammar:derived:negation",
        );
        count += 1;
    }
}

/// Exists, forall and none over one argument of each base candidate.
fn quantifiers(m: &mut Maker<'_>, cands: &[(CandId, &Candidate)], caps: &DerivedCaps) {
    let types = m.types;
    for (kind, origin) in [("some", "exists"), ("all", "forall"), ("none", "none")] {
        let mut count = 0;
        for &(c, p) in cands {
            for i in 0..p.arity() {
                if count >= caps.per_template {
                    break;
                }
                let vs = vars(&p.params, "x");
                let mut args: Vec<String> = vs.iter().map(|v| v.0.clone()).collect();
                args[i] = "?z".into();
                let head: Vec<(String, TypeId)> =
                    vs.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, v)| v.clone()).collect();
                let zt = types.name(p.params[i]);
                let inner = call(&p.name, &args);
                let body = match kind {
                    "some" => format!("(exists (?z - {zt}) {inner})"),
                    "all" => format!("(forall (?z - {zt}) {inner})"),
                    _ => format!("(not (exists (?z - {zt}) {inner}))"),
                };
                m.push(format!("{kind}{i}_{}", p.name), &head, body, vec![c], &format!("grammar:derived:{origin}"));
                count += 1;
            }
        }
    }
}

/// The transitive closure of each binary predicate over one type.
fn closures(m: &mut Maker<'_>, binary_same: &[(CandId, &Candidate)], caps: &DerivedCaps) {
    let types = m.types;
    for &(c, p) in binary_same.iter().take(caps.per_template) {
        let t = types.name(p.params[0]);
        let name = fit_name(&format!("closure_{}", p.name));
        let body = format!("(or ({0} ?a ?b) (exists (?z - {t}) (and ({0} ?a ?z) ({name} ?z ?b))))", p.name);
        let params = vec![("?a".to_string(), p.params[0]), ("?b".to_string(), p.params[0])];
        m.push(name, &params, body, vec![c], "grammar:derived:closure");
    }
}

/// Reachability along a chain: a binary predicate over one type composed with another from it.
fn chains(m: &mut Maker<'_>, binary_same: &[(CandId, &Candidate)], core: &[(CandId, &Candidate)], caps: &DerivedCaps) {
    let types = m.types;
    let mut count = 0;
    for &(c, p) in binary_same {
        for &(d, q) in core {
            if count >= caps.per_template || q.arity() != 2 || q.params[0] != p.params[0] || d == c {
                continue;
            }
            let t = types.name(p.params[0]);
            for (tag, step) in [("via", format!("({} ?a ?z)", p.name)), ("viainv", format!("({} ?z ?a)", p.name))] {
                let name = fit_name(&format!("{tag}_{}_{}", p.name, q.name));
                let body = format!("(or ({} ?a ?w) (exists (?z - {t}) (and {step} ({name} ?z ?w))))", q.name);
                let params = vec![("?a".to_string(), q.params[0]), ("?w".to_string(), q.params[1])];
                m.push(name, &params, body, vec![c, d], "grammar:derived:chain");
                count += 1;
            }
        }
    }
}

/// Count comparisons over a binary predicate, counting one argument per value of the other.
fn counts(m: &mut Maker<'_>, core: &[(CandId, &Candidate)], caps: &DerivedCaps) {
    let types = m.types;
    let mut count = 0;
    for &(c, p) in core {
        if p.arity() != 2 {
            continue;
        }
        for pos in 0..2 {
            if count >= caps.per_template {
                break;
            }
            let (counted, grouped) = (p.params[pos], p.params[1 - pos]);
            let (ct, gt) = (types.name(counted), types.name(grouped));
            let atom = |g: &str| if pos == 0 { format!("({} ?x {g})", p.name) } else { format!("({} {g} ?x)", p.name) };
            let params = vec![("?u".to_string(), grouped), ("?v".to_string(), grouped)];
            let body = format!(
                "(and (not (= ?u ?v)) (= (count (?x - {ct}) {}) (count (?x - {ct}) {})))",
                atom("?u"),
                atom("?v")
            );
            m.push(format!("eqcount{pos}_{}", p.name), &params, body, vec![c], "grammar:derived:count");
            let _ = gt;
            for &k in &caps.at_least {
                let params = vec![("?u".to_string(), grouped)];
                let body = format!("(>= (count (?x - {ct}) {}) {k})", atom("?u"));
                m.push(format!("atleast{k}_{pos}_{}", p.name), &params, body, vec![c], "grammar:derived:count");
            }
            count += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use vispred_core::name::check_name;
    use vispred_core::{Predicate, PredicateKind, PredicateTable};

    use super::*;

    /// Composed names of long type and predicate names keep the rule, stay distinct, are the
    /// same on every run, and a recursive rule names itself as it is called.
    #[test]
    fn names_of_long_parts_are_fitted_deterministically() {
        let mut types = TypeTable::new();
        let long_type = "container_with_a_rather_long_descriptive_name";
        let t = types.add(long_type, None).unwrap();
        let mut given = PredicateTable::new();
        for name in ["InsideOf_a_long_named_container_type_x", "InsideOf_a_long_named_container_type_y"] {
            let kind = PredicateKind::Primitive;
            given.add(Predicate { name: name.into(), params: vec![t, t], param_names: Vec::new(), kind }).unwrap();
        }
        let pool = Pool::new(Arc::new(types), &given);
        let made = propose(&pool, &[0, 1], &[0, 1], &DerivedCaps::default(), 1, None);
        assert!(made.iter().any(|c| c.name.len() == vispred_core::name::MAX_NAME_LEN), "some names were cut");
        let mut names: Vec<&str> = made.iter().map(|c| c.name.as_str()).collect();
        for n in &names {
            assert_eq!(check_name(n), Ok(()), "{n}");
        }
        let again = propose(&pool, &[0, 1], &[0, 1], &DerivedCaps::default(), 1, None);
        assert_eq!(again, made);
        for c in made.iter().filter(|c| c.name.starts_with("closure_") || c.name.starts_with("via")) {
            let Template::Derived { rule, .. } = &c.template else { panic!() };
            assert!(rule.contains(&format!("({} ?z ?", c.name)), "{rule}");
            assert!(rule.starts_with(&format!("(:derived ({} ", c.name)), "{rule}");
        }
        names.sort_unstable();
        let n = names.len();
        names.dedup();
        assert_eq!(names.len(), n, "distinct parts give distinct names");
    }
}
