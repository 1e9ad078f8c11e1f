//! First-order formulas over predicates: the bodies of derived predicates, HLA preconditions
//! and goals. Variables are numbered slots into a scope's variable list (parameters first,
//! then every quantified variable), so evaluation binds into a flat array.

use std::fmt;

use crate::atom::GroundAtom;
use crate::object::{ObjectId, Objects};
use crate::predicate::{PredicateId, PredicateTable};
use crate::types::{TypeId, TypeTable};

/// Index of a variable in its scope's [`VarDecl`] list.
pub type Slot = u16;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Term {
    Var(Slot),
    /// A domain constant (an object every problem of the domain has, with this id).
    Const(ObjectId),
}

impl Term {
    pub fn resolve(self, binding: &[ObjectId]) -> ObjectId {
        match self {
            Term::Var(s) => binding[s as usize],
            Term::Const(o) => o,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LiftedAtom {
    pub pred: PredicateId,
    pub args: Vec<Term>,
}

impl LiftedAtom {
    pub fn ground(&self, binding: &[ObjectId]) -> GroundAtom {
        let mut ids = [ObjectId(0); crate::atom::MAX_ARITY];
        for (slot, t) in ids.iter_mut().zip(&self.args) {
            *slot = t.resolve(binding);
        }
        GroundAtom::new(self.pred, &ids[..self.args.len()])
    }
}

/// A variable of a scope: its name as written (with `?`) and its type.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct VarDecl {
    pub name: String,
    pub ty: TypeId,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CmpOp {
    Eq,
    Lt,
    Le,
    Gt,
    Ge,
}

impl CmpOp {
    pub fn apply(self, a: i64, b: i64) -> bool {
        match self {
            CmpOp::Eq => a == b,
            CmpOp::Lt => a < b,
            CmpOp::Le => a <= b,
            CmpOp::Gt => a > b,
            CmpOp::Ge => a >= b,
        }
    }

    pub fn symbol(self) -> &'static str {
        match self {
            CmpOp::Eq => "=",
            CmpOp::Lt => "<",
            CmpOp::Le => "<=",
            CmpOp::Gt => ">",
            CmpOp::Ge => ">=",
        }
    }
}

/// One side of a `count` comparison.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum CountExpr {
    Int(i64),
    /// The number of bindings of `vars` (fresh slots) for which `body` holds.
    Count {
        vars: Vec<Slot>,
        body: Box<Formula>,
    },
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Formula {
    Atom(LiftedAtom),
    Eq(Term, Term),
    Not(Box<Formula>),
    /// `(and)` is true.
    And(Vec<Formula>),
    /// `(or)` is false.
    Or(Vec<Formula>),
    Imply(Box<Formula>, Box<Formula>),
    Exists(Vec<Slot>, Box<Formula>),
    Forall(Vec<Slot>, Box<Formula>),
    Compare(CmpOp, CountExpr, CountExpr),
}

/// A literal of a conjunctive condition.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Literal {
    Atom { atom: LiftedAtom, positive: bool },
    Eq { a: Term, b: Term, positive: bool },
}

impl Formula {
    pub fn truth() -> Formula {
        Formula::And(Vec::new())
    }

    pub fn and(parts: Vec<Formula>) -> Formula {
        if parts.len() == 1 { parts.into_iter().next().unwrap() } else { Formula::And(parts) }
    }

    /// The literals of a conjunction of literals (`None` if the formula is anything richer).
    pub fn as_literals(&self) -> Option<Vec<Literal>> {
        let mut out = Vec::new();
        fn walk(f: &Formula, out: &mut Vec<Literal>) -> bool {
            match f {
                Formula::And(parts) => parts.iter().all(|p| walk(p, out)),
                Formula::Atom(a) => {
                    out.push(Literal::Atom { atom: a.clone(), positive: true });
                    true
                }
                Formula::Eq(a, b) => {
                    out.push(Literal::Eq { a: *a, b: *b, positive: true });
                    true
                }
                Formula::Not(inner) => match &**inner {
                    Formula::Atom(a) => {
                        out.push(Literal::Atom { atom: a.clone(), positive: false });
                        true
                    }
                    Formula::Eq(a, b) => {
                        out.push(Literal::Eq { a: *a, b: *b, positive: false });
                        true
                    }
                    _ => false,
                },
                _ => false,
            }
        }
        walk(self, &mut out).then_some(out)
    }

    /// Calls `visit(pred, strict)` for every atom, where `strict` says the atom is reached
    /// through negation, `forall`, the antecedent of `imply`, or `count`: positions in which a
    /// derived predicate may only use predicates of strictly lower strata.
    pub fn visit_predicates(&self, visit: &mut impl FnMut(PredicateId, bool)) {
        self.visit_inner(false, visit)
    }

    fn visit_inner(&self, strict: bool, visit: &mut impl FnMut(PredicateId, bool)) {
        match self {
            Formula::Atom(a) => visit(a.pred, strict),
            Formula::Eq(..) => {}
            Formula::Not(f) => f.visit_inner(true, visit),
            Formula::And(fs) | Formula::Or(fs) => fs.iter().for_each(|f| f.visit_inner(strict, visit)),
            Formula::Imply(a, b) => {
                a.visit_inner(true, visit);
                b.visit_inner(strict, visit);
            }
            Formula::Exists(_, f) => f.visit_inner(strict, visit),
            Formula::Forall(_, f) => f.visit_inner(true, visit),
            Formula::Compare(_, a, b) => {
                for c in [a, b] {
                    if let CountExpr::Count { body, .. } = c {
                        body.visit_inner(true, visit);
                    }
                }
            }
        }
    }

    /// Evaluates the formula in `ctx` under `binding` (one entry per slot of the scope).
    pub fn eval<D: AtomSource + ?Sized>(&self, ctx: &EvalCtx<'_, D>, binding: &mut [ObjectId]) -> bool {
        match self {
            Formula::Atom(a) => ctx.db.holds(&a.ground(binding)),
            Formula::Eq(a, b) => a.resolve(binding) == b.resolve(binding),
            Formula::Not(f) => !f.eval(ctx, binding),
            Formula::And(fs) => fs.iter().all(|f| f.eval(ctx, binding)),
            Formula::Or(fs) => fs.iter().any(|f| f.eval(ctx, binding)),
            Formula::Imply(a, b) => !a.eval(ctx, binding) || b.eval(ctx, binding),
            Formula::Exists(vars, f) => ctx.any_binding(vars, binding, &mut |b| f.eval(ctx, b)),
            Formula::Forall(vars, f) => !ctx.any_binding(vars, binding, &mut |b| !f.eval(ctx, b)),
            Formula::Compare(op, a, b) => op.apply(ctx.count(a, binding), ctx.count(b, binding)),
        }
    }
}

/// Anything that can say whether a ground atom holds.
pub trait AtomSource {
    fn holds(&self, atom: &GroundAtom) -> bool;
}

impl AtomSource for crate::atom::AbstractState {
    fn holds(&self, atom: &GroundAtom) -> bool {
        self.contains(atom)
    }
}

impl<S: std::hash::BuildHasher> AtomSource for std::collections::HashSet<GroundAtom, S> {
    fn holds(&self, atom: &GroundAtom) -> bool {
        self.contains(atom)
    }
}

/// What formula evaluation needs besides the binding: the atoms, the objects of every type,
/// and the type of every slot of the scope.
pub struct EvalCtx<'a, D: AtomSource + ?Sized> {
    pub db: &'a D,
    /// Indexed by `TypeId`: the objects of that type (subtypes included).
    pub by_type: &'a [Vec<ObjectId>],
    pub var_types: &'a [TypeId],
}

impl<D: AtomSource + ?Sized> EvalCtx<'_, D> {
    /// `true` if some assignment of `vars` makes `test` true (stops at the first one).
    fn any_binding(
        &self,
        vars: &[Slot],
        binding: &mut [ObjectId],
        test: &mut dyn FnMut(&mut [ObjectId]) -> bool,
    ) -> bool {
        let Some((&first, rest)) = vars.split_first() else { return test(binding) };
        let ty = self.var_types[first as usize];
        for &o in &self.by_type[ty.index()] {
            binding[first as usize] = o;
            if self.any_binding(rest, binding, test) {
                return true;
            }
        }
        false
    }

    fn count(&self, c: &CountExpr, binding: &mut [ObjectId]) -> i64 {
        match c {
            CountExpr::Int(i) => *i,
            CountExpr::Count { vars, body } => {
                let mut n = 0i64;
                self.any_binding(vars, binding, &mut |b| {
                    if body.eval(self, b) {
                        n += 1;
                    }
                    false
                });
                n
            }
        }
    }
}

/// Prints formulas in PDDL syntax.
pub struct FormulaFmt<'a> {
    pub vars: &'a [VarDecl],
    pub preds: &'a PredicateTable,
    pub types: &'a TypeTable,
    pub constants: &'a Objects,
}

impl FormulaFmt<'_> {
    pub fn term(&self, t: Term) -> String {
        match t {
            Term::Var(s) => self.vars[s as usize].name.clone(),
            Term::Const(o) => self.constants.name(o).to_string(),
        }
    }

    pub fn atom(&self, a: &LiftedAtom) -> String {
        let mut s = format!("({}", self.preds.name(a.pred));
        for t in &a.args {
            s.push(' ');
            s.push_str(&self.term(*t));
        }
        s.push(')');
        s
    }

    /// `?x - block ?y - plate` (types of `object` are left implicit).
    /// `?a - t ?b`: each variable with its type. `object` is left implicit only where no typed
    /// variable follows, since a bare name takes the type written after it (`?a ?b - t` makes
    /// `?a` a `t`).
    pub fn typed_vars(&self, slots: impl IntoIterator<Item = Slot>) -> String {
        let vars: Vec<&VarDecl> = slots.into_iter().map(|s| &self.vars[s as usize]).collect();
        let mut parts = Vec::with_capacity(vars.len());
        for (i, v) in vars.iter().enumerate() {
            let typed_after = vars[i + 1..].iter().any(|w| w.ty != TypeId::OBJECT);
            if v.ty == TypeId::OBJECT && !typed_after {
                parts.push(v.name.clone());
            } else {
                parts.push(format!("{} - {}", v.name, self.types.name(v.ty)));
            }
        }
        parts.join(" ")
    }

    pub fn formula(&self, f: &Formula) -> String {
        let mut out = String::new();
        self.write(f, &mut out).expect("writing to a String cannot fail");
        out
    }

    fn write(&self, f: &Formula, out: &mut String) -> fmt::Result {
        use std::fmt::Write;
        match f {
            Formula::Atom(a) => out.push_str(&self.atom(a)),
            Formula::Eq(a, b) => write!(out, "(= {} {})", self.term(*a), self.term(*b))?,
            Formula::Not(g) => {
                out.push_str("(not ");
                self.write(g, out)?;
                out.push(')');
            }
            Formula::And(fs) | Formula::Or(fs) => {
                out.push_str(if matches!(f, Formula::And(_)) { "(and" } else { "(or" });
                for g in fs {
                    out.push(' ');
                    self.write(g, out)?;
                }
                out.push(')');
            }
            Formula::Imply(a, b) => {
                out.push_str("(imply ");
                self.write(a, out)?;
                out.push(' ');
                self.write(b, out)?;
                out.push(')');
            }
            Formula::Exists(vs, g) | Formula::Forall(vs, g) => {
                let q = if matches!(f, Formula::Exists(..)) { "exists" } else { "forall" };
                write!(out, "({q} ({}) ", self.typed_vars(vs.iter().copied()))?;
                self.write(g, out)?;
                out.push(')');
            }
            Formula::Compare(op, a, b) => {
                write!(out, "({} ", op.symbol())?;
                self.write_count(a, out)?;
                out.push(' ');
                self.write_count(b, out)?;
                out.push(')');
            }
        }
        Ok(())
    }

    fn write_count(&self, c: &CountExpr, out: &mut String) -> fmt::Result {
        use std::fmt::Write;
        match c {
            CountExpr::Int(i) => write!(out, "{i}"),
            CountExpr::Count { vars, body } => {
                write!(out, "(count ({}) ", self.typed_vars(vars.iter().copied()))?;
                self.write(body, out)?;
                out.push(')');
                Ok(())
            }
        }
    }
}
