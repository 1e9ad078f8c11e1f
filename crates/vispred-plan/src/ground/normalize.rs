//! Normalisation, FD-style: every derived rule, precondition and goal becomes conjunctions of
//! literals. Disjunctions split into several rules; quantifiers, negated complex formulas and
//! `count` bodies get auxiliary derived predicates. The result is a Datalog program with
//! stratified negation that grounding and axiom evaluation can work on directly.

use std::collections::BTreeSet;

use vispred_core::{CmpOp, CountExpr, Domain, Formula, Goal, Hla, LiftedAtom, PredicateKind, Slot, Term, TypeId};

#[derive(Clone, Debug)]
pub(crate) struct NPred {
    pub name: String,
    pub params: Vec<TypeId>,
    pub derived: bool,
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub(crate) struct NAtom {
    pub pred: u32,
    pub args: Vec<Term>,
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub(crate) enum NCount {
    Int(i64),
    /// Counts the true atoms `atom` over all values of `slots` (which are among its args).
    Atoms {
        atom: NAtom,
        slots: Vec<Slot>,
    },
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub(crate) enum NLit {
    Atom { atom: NAtom, positive: bool },
    Eq { a: Term, b: Term, positive: bool },
    Count { op: CmpOp, negated: bool, lhs: NCount, rhs: NCount },
}

/// `head <- body` over the slots of one scope (`var_types` covers every slot of that scope).
#[derive(Clone, Debug)]
pub(crate) struct NRule {
    pub head: NAtom,
    pub var_types: Vec<TypeId>,
    pub body: Vec<NLit>,
}

/// A conditional effect, over the action's parameters and its own quantified slots.
#[derive(Clone, Debug)]
pub(crate) struct NEffect {
    /// Mentions `slots` only.
    pub cond: Vec<NLit>,
    /// The parameters and the effect's universally quantified slots.
    pub slots: Vec<Slot>,
    pub add: Vec<NAtom>,
    pub del: Vec<NAtom>,
}

#[derive(Clone, Debug)]
pub(crate) struct NAction {
    pub hla: usize,
    pub num_params: usize,
    pub var_types: Vec<TypeId>,
    /// Mentions parameter slots only.
    pub pre: Vec<NLit>,
    pub add: Vec<NAtom>,
    pub del: Vec<NAtom>,
    pub effects: Vec<NEffect>,
}

pub(crate) struct Normalized {
    /// The domain's predicates (same ids) followed by auxiliary ones.
    pub preds: Vec<NPred>,
    pub rules: Vec<NRule>,
    pub actions: Vec<NAction>,
    /// `None` when the goal is unsatisfiable as written (an empty disjunction).
    pub goal: Option<Vec<NLit>>,
}

fn natom(a: &LiftedAtom) -> NAtom {
    NAtom { pred: a.pred.0, args: a.args.clone() }
}

/// `inhabited[t]`: the problem has an object of type `t` (a quantifier over an empty type is
/// decided without its body).
pub(crate) fn normalize(domain: &Domain, goal: &Goal, inhabited: &[bool]) -> Normalized {
    let preds = domain
        .predicates
        .iter()
        .map(|(_, p)| NPred {
            name: p.name.clone(),
            params: p.params.clone(),
            derived: p.kind == PredicateKind::Derived,
        })
        .collect();
    let mut n = Normalizer { preds, rules: Vec::new(), inhabited };
    for r in domain.derived.rules() {
        let var_types: Vec<TypeId> = r.vars.iter().map(|v| v.ty).collect();
        let arity = n.preds[r.pred.index()].params.len();
        let head = NAtom { pred: r.pred.0, args: (0..arity as Slot).map(Term::Var).collect() };
        for body in n.dnf(&r.body, true, &var_types) {
            n.rules.push(NRule { head: head.clone(), var_types: var_types.clone(), body });
        }
    }
    let mut actions = Vec::new();
    for (i, h) in domain.hlas.iter().enumerate() {
        let var_types: Vec<TypeId> = h.vars.iter().map(|v| v.ty).collect();
        let params: Vec<Slot> = (0..h.num_params as Slot).collect();
        let Some(pre) = n.condition(&h.pre, &params, &var_types, &format!("pre-{}", h.name)) else {
            continue; // the precondition is unsatisfiable: the action never applies
        };
        let effects = n.effects(h, i, &var_types);
        actions.push(NAction {
            hla: i,
            num_params: h.num_params,
            var_types,
            pre,
            add: h.add.iter().map(natom).collect(),
            del: h.del.iter().map(natom).collect(),
            effects,
        });
    }
    let goal_types: Vec<TypeId> = goal.vars.iter().map(|v| v.ty).collect();
    let goal = n.condition(&goal.formula, &[], &goal_types, "goal");
    Normalized { preds: n.preds, rules: n.rules, actions, goal }
}

struct Normalizer<'a> {
    preds: Vec<NPred>,
    rules: Vec<NRule>,
    inhabited: &'a [bool],
}

impl Normalizer<'_> {
    /// The conditional effects of `h`, each condition as one conjunction.
    fn effects(&mut self, h: &Hla, hla: usize, var_types: &[TypeId]) -> Vec<NEffect> {
        let params: Vec<Slot> = (0..h.num_params as Slot).collect();
        let mut out = Vec::new();
        for (k, ce) in h.effects.iter().enumerate() {
            let mut slots = params.clone();
            slots.extend(&ce.vars);
            let Some(cond) = self.condition(&ce.cond, &slots, var_types, &format!("when-{}-{hla}-{k}", h.name)) else {
                continue; // the condition is unsatisfiable: the effect never fires
            };
            out.push(NEffect {
                cond,
                slots,
                add: ce.add.iter().map(natom).collect(),
                del: ce.del.iter().map(natom).collect(),
            });
        }
        out
    }

    /// A condition over `params` as one conjunction: as written when it already is one over
    /// the parameters only, otherwise through an auxiliary predicate of the parameters.
    fn condition(&mut self, f: &Formula, params: &[Slot], var_types: &[TypeId], name: &str) -> Option<Vec<NLit>> {
        let mut disjuncts = self.dnf(f, true, var_types);
        if disjuncts.is_empty() {
            return None;
        }
        let simple = disjuncts.len() == 1
            && disjuncts[0]
                .iter()
                .all(|l| !matches!(l, NLit::Count { .. }) && lit_slots(l).iter().all(|s| params.contains(s)));
        if simple {
            return disjuncts.pop();
        }
        let atom = self.aux(name, params.to_vec(), var_types, disjuncts);
        Some(vec![NLit::Atom { atom, positive: true }])
    }

    /// A new derived predicate over `args` defined by `disjuncts`.
    fn aux(&mut self, hint: &str, args: Vec<Slot>, var_types: &[TypeId], disjuncts: Vec<Vec<NLit>>) -> NAtom {
        let pred = self.preds.len() as u32;
        self.preds.push(NPred {
            name: format!("aux-{hint}-{pred}"),
            params: args.iter().map(|&s| var_types[s as usize]).collect(),
            derived: true,
        });
        let head = NAtom { pred, args: args.into_iter().map(Term::Var).collect() };
        for body in disjuncts {
            self.rules.push(NRule { head: head.clone(), var_types: var_types.to_vec(), body });
        }
        head
    }

    /// Disjunctive normal form of `f` (or of its negation when `!positive`), with auxiliary
    /// predicates keeping every conjunction flat. An empty result means "false".
    fn dnf(&mut self, f: &Formula, positive: bool, var_types: &[TypeId]) -> Vec<Vec<NLit>> {
        match (f, positive) {
            (Formula::Atom(a), p) => vec![vec![NLit::Atom { atom: natom(a), positive: p }]],
            (Formula::Eq(a, b), p) => vec![vec![NLit::Eq { a: *a, b: *b, positive: p }]],
            (Formula::Not(g), p) => self.dnf(g, !p, var_types),
            (Formula::And(fs), true) | (Formula::Or(fs), false) => {
                let parts: Vec<(&Formula, bool)> = fs.iter().map(|g| (g, positive)).collect();
                self.conjunction(&parts, var_types)
            }
            (Formula::Or(fs), true) | (Formula::And(fs), false) => {
                fs.iter().flat_map(|g| self.dnf(g, positive, var_types)).collect()
            }
            (Formula::Imply(a, b), true) => {
                let mut out = self.dnf(a, false, var_types);
                out.extend(self.dnf(b, true, var_types));
                out
            }
            (Formula::Imply(a, b), false) => self.conjunction(&[(a, true), (b, false)], var_types),
            // Over a type without objects, `exists` is false and `forall` true, whatever the
            // body: a disjunct of the body that does not mention the variable binds it by no
            // literal, so grounding would not notice that it ranges over nothing.
            (Formula::Exists(vs, _), p) | (Formula::Forall(vs, _), p) if self.over_nothing(vs, var_types) => {
                if matches!(f, Formula::Exists(..)) == p { Vec::new() } else { vec![Vec::new()] }
            }
            (Formula::Exists(_, g), true) => self.dnf(g, true, var_types),
            (Formula::Forall(_, g), false) => self.dnf(g, false, var_types),
            (Formula::Exists(_, g), false) | (Formula::Forall(_, g), true) => {
                // not-exists / forall = not (exists (inner with flipped polarity))
                let inner_positive = matches!(f, Formula::Exists(..));
                let inner = self.dnf(g, inner_positive, var_types);
                let free: Vec<Slot> = free_slots(f).into_iter().collect();
                let atom = self.aux(if positive { "forall" } else { "none" }, free, var_types, inner);
                vec![vec![NLit::Atom { atom, positive: false }]]
            }
            (Formula::Compare(op, a, b), p) => {
                let lhs = self.count(a, var_types);
                let rhs = self.count(b, var_types);
                vec![vec![NLit::Count { op: *op, negated: !p, lhs, rhs }]]
            }
        }
    }

    /// Some of `vs` has a type without objects.
    fn over_nothing(&self, vs: &[Slot], var_types: &[TypeId]) -> bool {
        vs.iter().any(|v| !self.inhabited.get(var_types[*v as usize].index()).copied().unwrap_or(true))
    }

    fn conjunction(&mut self, parts: &[(&Formula, bool)], var_types: &[TypeId]) -> Vec<Vec<NLit>> {
        let mut conj = Vec::new();
        for &(g, p) in parts {
            let mut d = self.dnf(g, p, var_types);
            match d.len() {
                0 => return Vec::new(),
                1 => conj.append(&mut d[0]),
                _ => {
                    let free: Vec<Slot> = free_slots(g).into_iter().collect();
                    let atom = self.aux("or", free, var_types, d);
                    conj.push(NLit::Atom { atom, positive: true });
                }
            }
        }
        vec![conj]
    }

    fn count(&mut self, c: &CountExpr, var_types: &[TypeId]) -> NCount {
        match c {
            CountExpr::Int(i) => NCount::Int(*i),
            CountExpr::Count { vars, body } => {
                let disjuncts = self.dnf(body, true, var_types);
                let mut args: Vec<Slot> = free_slots(body).into_iter().filter(|s| !vars.contains(s)).collect();
                args.extend(vars.iter().copied());
                let atom = self.aux("count", args, var_types, disjuncts);
                NCount::Atoms { atom, slots: vars.clone() }
            }
        }
    }
}

pub(crate) fn lit_slots(l: &NLit) -> Vec<Slot> {
    let terms: Vec<Term> = match l {
        NLit::Atom { atom, .. } => atom.args.clone(),
        NLit::Eq { a, b, .. } => vec![*a, *b],
        NLit::Count { lhs, rhs, .. } => [lhs, rhs]
            .iter()
            .flat_map(|c| match c {
                NCount::Int(_) => Vec::new(),
                NCount::Atoms { atom, slots } => {
                    atom.args.iter().copied().filter(|t| !matches!(t, Term::Var(s) if slots.contains(s))).collect()
                }
            })
            .collect(),
    };
    terms.into_iter().filter_map(|t| if let Term::Var(s) = t { Some(s) } else { None }).collect()
}

/// Slots occurring free in `f` (slots are unique per scope, so "bound inside" is exact).
pub(crate) fn free_slots(f: &Formula) -> BTreeSet<Slot> {
    let mut used = BTreeSet::new();
    let mut bound = BTreeSet::new();
    collect(f, &mut used, &mut bound);
    used.difference(&bound).copied().collect()
}

fn collect(f: &Formula, used: &mut BTreeSet<Slot>, bound: &mut BTreeSet<Slot>) {
    let term = |t: &Term, used: &mut BTreeSet<Slot>| {
        if let Term::Var(s) = t {
            used.insert(*s);
        }
    };
    match f {
        Formula::Atom(a) => a.args.iter().for_each(|t| term(t, used)),
        Formula::Eq(a, b) => {
            term(a, used);
            term(b, used);
        }
        Formula::Not(g) => collect(g, used, bound),
        Formula::And(fs) | Formula::Or(fs) => fs.iter().for_each(|g| collect(g, used, bound)),
        Formula::Imply(a, b) => {
            collect(a, used, bound);
            collect(b, used, bound);
        }
        Formula::Exists(vs, g) | Formula::Forall(vs, g) => {
            bound.extend(vs.iter().copied());
            collect(g, used, bound);
        }
        Formula::Compare(_, a, b) => {
            for c in [a, b] {
                if let CountExpr::Count { vars, body } = c {
                    bound.extend(vars.iter().copied());
                    collect(body, used, bound);
                }
            }
        }
    }
}
