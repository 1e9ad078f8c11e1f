//! Derived predicates (derived NSPs): PDDL `:derived` rules with `and`, `or`, `not`, `imply`,
//! `exists`, `forall`, `=`, recursion, and `count` comparisons; stratification; and the
//! fixed-point evaluator that completes an abstract state.
//!
//! Semantics: a derived atom holds iff some rule derives it in the least fixed point of its
//! stratum, computed after all lower strata (negation as failure). Within a stratum rules may
//! recurse through positive positions; negation, `forall`, the antecedent of `imply` and `count`
//! may only use lower strata.

use std::collections::{HashMap, HashSet};

use rustc_hash::FxHashSet;

use crate::atom::{AbstractState, GroundAtom, MAX_ARITY};
use crate::error::{CoreError, SyntaxError};
use crate::formula::{EvalCtx, Formula, FormulaFmt, VarDecl};
use crate::object::{ObjectId, Objects};
use crate::parse::{ParseCtx, VarScope, parse_formula, parse_var_decls, syntax_error};
use crate::predicate::{Predicate, PredicateId, PredicateKind, PredicateTable};
use crate::sexpr::{SExpr, parse_all};
use crate::types::{TypeId, TypeTable};

/// `head(vars[..arity]) <- body`; `vars` also holds the body's quantified variables.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct DerivedRule {
    pub pred: PredicateId,
    pub vars: Vec<VarDecl>,
    pub body: Formula,
}

impl DerivedRule {
    pub fn arity(&self, preds: &PredicateTable) -> usize {
        preds.pred(self.pred).arity()
    }

    /// `(:derived (head ?x - t) body)`.
    pub fn to_pddl(&self, preds: &PredicateTable, types: &TypeTable, constants: &Objects) -> String {
        let fmt = FormulaFmt { vars: &self.vars, preds, types, constants };
        let arity = self.arity(preds);
        let mut head = format!("({}", preds.name(self.pred));
        for (i, v) in self.vars[..arity].iter().enumerate() {
            // `object` may stay implicit only at the end: a bare name takes the type written
            // after it, so `?a ?b - t` would make `?a` a `t`.
            let implicit = v.ty == TypeId::OBJECT && self.vars[i + 1..arity].iter().all(|w| w.ty == TypeId::OBJECT);
            head.push_str(&format!(" {}", v.name));
            if !implicit {
                head.push_str(&format!(" - {}", types.name(v.ty)));
            }
        }
        head.push(')');
        format!("(:derived {head}\n    {})", fmt.formula(&self.body))
    }
}

/// A stratified set of derived rules.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct DerivedSet {
    rules: Vec<DerivedRule>,
    /// Rule indices per stratum, lowest first.
    strata: Vec<Vec<usize>>,
    stratum_of: HashMap<PredicateId, usize>,
    /// For a derived predicate, the rules of its own stratum whose bodies read it: the rules
    /// to run again once it gains atoms.
    readers: HashMap<PredicateId, Vec<usize>>,
}

impl DerivedSet {
    pub fn empty() -> Self {
        Self::default()
    }

    /// Stratifies `rules`. Every rule's head must be a derived predicate of `preds`.
    pub fn new(rules: Vec<DerivedRule>, preds: &PredicateTable) -> Result<Self, CoreError> {
        for r in &rules {
            if preds.pred(r.pred).kind != PredicateKind::Derived {
                return Err(CoreError::NotDerived { pred: preds.name(r.pred).to_string() });
            }
        }
        let strata_of_preds = stratify(&rules, preds)?;
        let n_strata = strata_of_preds.values().copied().max().map_or(0, |m| m + 1);
        let mut strata = vec![Vec::new(); n_strata];
        for (i, r) in rules.iter().enumerate() {
            strata[strata_of_preds[&r.pred]].push(i);
        }
        let mut readers: HashMap<PredicateId, Vec<usize>> = HashMap::new();
        for (i, r) in rules.iter().enumerate() {
            let own = strata_of_preds[&r.pred];
            r.body.visit_predicates(&mut |p, _| {
                if strata_of_preds.get(&p) == Some(&own) {
                    let list = readers.entry(p).or_default();
                    if list.last() != Some(&i) {
                        list.push(i);
                    }
                }
            });
        }
        Ok(DerivedSet { rules, strata, stratum_of: strata_of_preds, readers })
    }

    pub fn rules(&self) -> &[DerivedRule] {
        &self.rules
    }

    pub fn is_empty(&self) -> bool {
        self.rules.is_empty()
    }

    /// Rule indices per stratum, lowest first.
    pub fn strata(&self) -> &[Vec<usize>] {
        &self.strata
    }

    pub fn stratum_of(&self, pred: PredicateId) -> Option<usize> {
        self.stratum_of.get(&pred).copied()
    }

    /// Completes `state` with all derived atoms. Atoms of derived predicates already in `state`
    /// are discarded first: derived atoms are always recomputed from the primitive ones.
    pub fn evaluate(
        &self,
        state: &AbstractState,
        objects: &Objects,
        types: &TypeTable,
        preds: &PredicateTable,
    ) -> AbstractState {
        self.evaluate_counting(state, objects, types, preds).0
    }

    /// [`DerivedSet::evaluate`], and how many passes of a rule over its head bindings it took.
    ///
    /// Within a stratum a rule's body reads the stratum's predicates only positively, so the
    /// stratum's least fixed point is reached in any order that runs a rule again whenever a
    /// predicate it reads gained atoms. Each rule runs once, then again only after such a gain
    /// (semi-naive at the level of rules): running every rule of the stratum until none derives
    /// anything, as before, took n passes over n rules for a chain `(p_i) <- (p_i+1)`.
    pub(crate) fn evaluate_counting(
        &self,
        state: &AbstractState,
        objects: &Objects,
        types: &TypeTable,
        preds: &PredicateTable,
    ) -> (AbstractState, usize) {
        let by_type = objects.by_type(types);
        let mut db: FxHashSet<GroundAtom> =
            state.iter().filter(|a| preds.pred(a.pred).kind != PredicateKind::Derived).copied().collect();
        let mut passes = 0;
        let mut queued = vec![false; self.rules.len()];
        let mut queue = std::collections::VecDeque::new();
        for stratum in &self.strata {
            queue.extend(stratum.iter().copied());
            stratum.iter().for_each(|&ri| queued[ri] = true);
            while let Some(ri) = queue.pop_front() {
                queued[ri] = false;
                passes += 1;
                let rule = &self.rules[ri];
                if self.apply_rule(rule, preds, &by_type, &mut db) {
                    for &rj in self.readers.get(&rule.pred).map_or(&[][..], Vec::as_slice) {
                        if !queued[rj] {
                            queued[rj] = true;
                            queue.push_back(rj);
                        }
                    }
                }
            }
        }
        (db.into_iter().collect(), passes)
    }

    /// One pass of `rule` over all head bindings; returns whether a new atom was derived.
    fn apply_rule(
        &self,
        rule: &DerivedRule,
        preds: &PredicateTable,
        by_type: &[Vec<ObjectId>],
        db: &mut FxHashSet<GroundAtom>,
    ) -> bool {
        let head = preds.pred(rule.pred);
        let arity = head.arity();
        let var_types: Vec<_> = rule.vars.iter().map(|v| v.ty).collect();
        let mut binding = vec![ObjectId(0); rule.vars.len().max(1)];
        let domains: Vec<&[ObjectId]> = head.params.iter().map(|t| by_type[t.index()].as_slice()).collect();
        if domains.iter().any(|d| d.is_empty()) {
            return false;
        }
        let mut idx = [0usize; MAX_ARITY];
        let mut changed = false;
        loop {
            for (k, d) in domains.iter().enumerate() {
                binding[k] = d[idx[k]];
            }
            let atom = GroundAtom::new(rule.pred, &binding[..arity]);
            if !db.contains(&atom) {
                let holds = {
                    let ctx = EvalCtx { db: &*db, by_type, var_types: &var_types };
                    rule.body.eval(&ctx, &mut binding)
                };
                if holds {
                    db.insert(atom);
                    changed = true;
                }
            }
            // Odometer over the head's parameter domains.
            let mut k = arity;
            loop {
                if k == 0 {
                    return changed;
                }
                k -= 1;
                idx[k] += 1;
                if idx[k] < domains[k].len() {
                    break;
                }
                idx[k] = 0;
            }
        }
    }
}

/// Assigns every derived predicate a stratum, or names a cycle through a strict dependency.
fn stratify(rules: &[DerivedRule], preds: &PredicateTable) -> Result<HashMap<PredicateId, usize>, CoreError> {
    // Graph over derived predicates: head -> body predicate, strict when through negation etc.
    let mut nodes: Vec<PredicateId> = Vec::new();
    let mut index: HashMap<PredicateId, usize> = HashMap::new();
    let mut node = |p: PredicateId, nodes: &mut Vec<PredicateId>| -> usize {
        *index.entry(p).or_insert_with(|| {
            nodes.push(p);
            nodes.len() - 1
        })
    };
    let mut edges: Vec<Vec<(usize, bool)>> = Vec::new();
    for r in rules {
        let h = node(r.pred, &mut nodes);
        let mut deps = Vec::new();
        r.body.visit_predicates(&mut |p, strict| {
            if preds.pred(p).kind == PredicateKind::Derived {
                deps.push((p, strict));
            }
        });
        for (p, strict) in deps {
            let d = node(p, &mut nodes);
            edges.resize(nodes.len(), Vec::new());
            edges[h].push((d, strict));
        }
        edges.resize(nodes.len(), Vec::new());
    }
    match stratify_graph(&edges) {
        Ok(strata) => Ok(nodes.iter().enumerate().map(|(i, &p)| (p, strata[i])).collect()),
        Err(cycle) => {
            let name = |i: usize| preds.name(nodes[i]).to_string();
            let mut s = format!("{} -(negated)-> {}", name(cycle[0]), name(cycle[1]));
            for &w in &cycle[2..] {
                s.push_str(&format!(" -> {}", name(w)));
            }
            Err(CoreError::NotStratifiable { cycle: s })
        }
    }
}

/// Stratifies a dependency graph: `edges[u]` lists `(v, strict)` for "u depends on v", strict
/// when v must lie in a strictly lower stratum. Returns a stratum per node (lowest 0), or a
/// cycle through a strict edge as the node path `u, v, ..., u` (the first edge is the strict one).
pub fn stratify_graph(edges: &[Vec<(usize, bool)>]) -> Result<Vec<usize>, Vec<usize>> {
    let sccs = tarjan(edges);
    let mut comp = vec![0usize; edges.len()];
    for (ci, c) in sccs.iter().enumerate() {
        for &v in c {
            comp[v] = ci;
        }
    }
    for (u, es) in edges.iter().enumerate() {
        for &(v, strict) in es {
            if strict && comp[u] == comp[v] {
                return Err(cycle_through(u, v, edges, &comp));
            }
        }
    }
    // Tarjan emits components dependencies-first, so one pass fixes every stratum.
    let mut comp_stratum = vec![0usize; sccs.len()];
    for (ci, c) in sccs.iter().enumerate() {
        let mut s = 0;
        for &u in c {
            for &(v, strict) in &edges[u] {
                if comp[v] != ci {
                    s = s.max(comp_stratum[comp[v]] + usize::from(strict));
                }
            }
        }
        comp_stratum[ci] = s;
    }
    Ok((0..edges.len()).map(|v| comp_stratum[comp[v]]).collect())
}

/// The path `u, v, ..., u` closing the strict edge u -> v inside one component.
fn cycle_through(u: usize, v: usize, edges: &[Vec<(usize, bool)>], comp: &[usize]) -> Vec<usize> {
    // Breadth-first path v -> ... -> u inside the component.
    let mut prev: HashMap<usize, usize> = HashMap::new();
    let mut queue = std::collections::VecDeque::from([v]);
    let mut seen: HashSet<usize> = HashSet::from([v]);
    while let Some(x) = queue.pop_front() {
        if x == u {
            break;
        }
        for &(y, _) in &edges[x] {
            if comp[y] == comp[u] && seen.insert(y) {
                prev.insert(y, x);
                queue.push_back(y);
            }
        }
    }
    let mut back = vec![u];
    let mut cur = u;
    while cur != v {
        cur = prev[&cur];
        back.push(cur);
    }
    back.reverse(); // v ... u
    let mut path = vec![u];
    path.extend(back);
    path
}

/// Strongly connected components; each component comes after every component it reaches.
fn tarjan(edges: &[Vec<(usize, bool)>]) -> Vec<Vec<usize>> {
    struct T<'a> {
        edges: &'a [Vec<(usize, bool)>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on_stack: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        out: Vec<Vec<usize>>,
    }
    // Iterative DFS: derived sets proposed by a model may be large and deep.
    impl T<'_> {
        fn run(&mut self, root: usize) {
            let mut work: Vec<(usize, usize)> = vec![(root, 0)];
            self.visit(root);
            while let Some(top) = work.last_mut() {
                let v = top.0;
                if top.1 < self.edges[v].len() {
                    let w = self.edges[v][top.1].0;
                    top.1 += 1;
                    if self.index[w].is_none() {
                        self.visit(w);
                        work.push((w, 0));
                    } else if self.on_stack[w] {
                        self.low[v] = self.low[v].min(self.index[w].unwrap());
                    }
                } else {
                    work.pop();
                    if let Some(&(p, _)) = work.last() {
                        self.low[p] = self.low[p].min(self.low[v]);
                    }
                    if self.low[v] == self.index[v].unwrap() {
                        let mut c = Vec::new();
                        loop {
                            let w = self.stack.pop().unwrap();
                            self.on_stack[w] = false;
                            c.push(w);
                            if w == v {
                                break;
                            }
                        }
                        self.out.push(c);
                    }
                }
            }
        }
        fn visit(&mut self, v: usize) {
            self.index[v] = Some(self.next);
            self.low[v] = self.next;
            self.next += 1;
            self.stack.push(v);
            self.on_stack[v] = true;
        }
    }
    let n = edges.len();
    let mut t = T {
        edges,
        index: vec![None; n],
        low: vec![0; n],
        on_stack: vec![false; n],
        stack: Vec::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in 0..n {
        if t.index[v].is_none() {
            t.run(v);
        }
    }
    t.out
}

/// Parses a file of `(:derived (Name ?x - t ...) body)` forms (the derived-predicate
/// language on its own). Heads not yet in `preds` are declared as derived predicates; a head
/// that is declared must agree on arity and types.
pub fn parse_derived_rules(
    text: &str,
    source: &str,
    types: &TypeTable,
    preds: &mut PredicateTable,
    constants: &Objects,
) -> Result<Vec<DerivedRule>, SyntaxError> {
    let (top, _) = parse_all(text, source)?;
    for form in &top {
        declare_derived_head(form, source, types, preds, constants)?;
    }
    top.iter().map(|form| parse_derived_form(form, source, types, preds, constants)).collect()
}

/// Declares (or marks as derived) the head predicate of a `(:derived ...)` form.
pub fn declare_derived_head(
    form: &SExpr,
    source: &str,
    types: &TypeTable,
    preds: &mut PredicateTable,
    constants: &Objects,
) -> Result<PredicateId, SyntaxError> {
    let (name, decls, head_span) = derived_head(form, source, types, preds, constants)?;
    let params: Vec<_> = decls.iter().map(|d| d.ty).collect();
    match preds.get(&name) {
        Some(id) => {
            let p = preds.pred_mut(id);
            if p.params != params {
                return Err(syntax_error(
                    source,
                    head_span,
                    format!("derived predicate `{name}` does not match its declaration's parameter types"),
                ));
            }
            p.kind = PredicateKind::Derived;
            Ok(id)
        }
        None => preds
            .add(Predicate {
                name: name.clone(),
                params,
                param_names: decls.iter().map(|d| d.name.clone()).collect(),
                kind: PredicateKind::Derived,
            })
            .map_err(|e| syntax_error(source, head_span, e.to_string())),
    }
}

fn derived_head(
    form: &SExpr,
    source: &str,
    types: &TypeTable,
    preds: &PredicateTable,
    constants: &Objects,
) -> Result<(String, Vec<VarDecl>, crate::error::Span), SyntaxError> {
    let items = form.as_list().unwrap_or_default();
    if form.head() != Some(":derived") || items.len() != 3 {
        return Err(syntax_error(source, form.span(), "expected `(:derived (name ?x - type ...) formula)`"));
    }
    let head = items[1].as_list().unwrap_or_default();
    let Some(name) = head.first().and_then(|h| h.name()) else {
        return Err(syntax_error(
            source,
            items[1].span(),
            "expected the derived predicate's head `(name ?x - type ...)`",
        ));
    };
    let ctx = ParseCtx { source, types, preds, constants };
    let decls = parse_var_decls(&head[1..], &ctx)?;
    Ok((name.to_string(), decls, items[1].span()))
}

/// Parses one `(:derived ...)` form whose head is already declared in `preds`.
pub fn parse_derived_form(
    form: &SExpr,
    source: &str,
    types: &TypeTable,
    preds: &PredicateTable,
    constants: &Objects,
) -> Result<DerivedRule, SyntaxError> {
    let (name, decls, _) = derived_head(form, source, types, preds, constants)?;
    let pred = preds.get(&name).expect("head declared before parsing bodies");
    let ctx = ParseCtx { source, types, preds, constants };
    let mut scope = VarScope::new(decls);
    let body = parse_formula(&form.as_list().unwrap()[2], &ctx, &mut scope)?;
    Ok(DerivedRule { pred, vars: scope.decls, body })
}

#[cfg(test)]
#[path = "derived_tests.rs"]
mod tests;
