//! Learning HLAs from segments (docs/design.md §6): cluster-and-intersect ([`cluster`]: effects
//! partitioned by lifted effects and skill, preconditions the intersection of the members'
//! lifted initial atoms) and the optimistic precondition learner ([`optimistic`]: drop
//! preconditions that positive and negative data do not need, paper App. B.2).
//!
//! Everything works on atoms of the learning pool's predicate table; [`LearnedHla::to_hla`]
//! turns a result into the core's lifted operator.

pub mod cluster;
pub mod optimistic;

use vispred_core::{
    Formula, GroundAtom, GroundSkill, Hla, LiftedAtom, ObjectId, PredicateId, PredicateTable, SkillCall, Term, TypeId,
    TypeTable, VarDecl,
};

pub use cluster::{Cluster, cluster_and_intersect, intersect};
pub use optimistic::{Negative, PreSearch, learn_preconditions, learn_preconditions_keeping};

/// An atom over an HLA's variables.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LAtom {
    pub pred: PredicateId,
    pub args: Vars,
}

/// The variables of an [`LAtom`], stored inline: scoring makes and compares such atoms by the
/// million, and an allocation each was a large share of its time. Compared, ordered and
/// hashed exactly as the slice of variables (so as the `Vec<u16>` it replaces).
#[derive(Clone, Copy, Default)]
pub struct Vars {
    len: u8,
    v: [u16; vispred_core::MAX_ARITY],
}

impl Vars {
    /// Panics past the core's maximum arity, which predicate tables refuse up front.
    #[inline]
    pub fn push(&mut self, x: u16) {
        self.v[self.len as usize] = x;
        self.len += 1;
    }
}

impl std::ops::Deref for Vars {
    type Target = [u16];
    #[inline]
    fn deref(&self) -> &[u16] {
        &self.v[..self.len as usize]
    }
}

impl PartialEq for Vars {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl Eq for Vars {}

impl PartialOrd for Vars {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Vars {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (**self).cmp(&**other)
    }
}

impl std::hash::Hash for Vars {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        (**self).hash(state)
    }
}

impl std::fmt::Debug for Vars {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        (**self).fmt(f)
    }
}

impl FromIterator<u16> for Vars {
    fn from_iter<I: IntoIterator<Item = u16>>(iter: I) -> Self {
        let mut out = Vars::default();
        for x in iter {
            out.push(x);
        }
        out
    }
}

impl From<Vec<u16>> for Vars {
    fn from(v: Vec<u16>) -> Self {
        v.into_iter().collect()
    }
}

impl From<&[u16]> for Vars {
    fn from(v: &[u16]) -> Self {
        v.iter().copied().collect()
    }
}

impl LAtom {
    pub fn ground(&self, binding: &[ObjectId]) -> GroundAtom {
        let mut ids = [ObjectId(0); vispred_core::MAX_ARITY];
        for (slot, &v) in ids.iter_mut().zip(self.args.iter()) {
            *slot = binding[v as usize];
        }
        GroundAtom::new(self.pred, &ids[..self.args.len()])
    }
}

/// How [`LearnedHla::applicable`] searches: the free variables the preconditions mention, in
/// binding order, and per depth the preconditions whose variables are then all bound.
#[derive(Clone, Debug)]
pub struct SearchPlan {
    pub order: Vec<usize>,
    pub at: Vec<Vec<usize>>,
}

/// A learned lifted operator over one skill.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct LearnedHla {
    pub skill: String,
    /// The type of each variable.
    pub params: Vec<TypeId>,
    /// The variable passed as each skill argument.
    pub skill_args: Vec<u16>,
    pub pre: Vec<LAtom>,
    pub add: Vec<LAtom>,
    pub del: Vec<LAtom>,
}

impl LearnedHla {
    /// The core operator, named `name`, with atoms mapped through `pred_map` (pool ids to
    /// model ids); `None` if an atom's predicate is not in the model.
    pub fn to_hla(
        &self,
        name: &str,
        types: &TypeTable,
        pred_map: &dyn Fn(PredicateId) -> Option<PredicateId>,
    ) -> Option<Hla> {
        let lift = |a: &LAtom| -> Option<LiftedAtom> {
            Some(LiftedAtom { pred: pred_map(a.pred)?, args: a.args.iter().map(|&v| Term::Var(v)).collect() })
        };
        let vars = self
            .params
            .iter()
            .enumerate()
            .map(|(i, &t)| VarDecl { name: format!("?{}{i}", var_prefix(types.name(t))), ty: t })
            .collect();
        let pre: Option<Vec<Formula>> = self.pre.iter().map(|a| lift(a).map(Formula::Atom)).collect();
        Some(Hla {
            name: name.to_string(),
            vars,
            num_params: self.params.len(),
            pre: Formula::And(pre?),
            add: self.add.iter().map(lift).collect::<Option<Vec<_>>>()?,
            del: self.del.iter().map(lift).collect::<Option<Vec<_>>>()?,
            effects: Vec::new(),
            skill: SkillCall { name: self.skill.clone(), args: self.skill_args.clone() },
            cost: None,
        })
    }

    /// The variables' bindings fixed by the skill's arguments; `None` if they conflict (one
    /// variable, two objects) or repeat an object.
    fn fixed(&self, skill_args: &[ObjectId]) -> Option<Vec<Option<ObjectId>>> {
        let mut fixed: Vec<Option<ObjectId>> = vec![None; self.params.len()];
        self.fix_into(skill_args, &mut fixed).then_some(fixed)
    }

    /// [`Self::fixed`] into `fixed` (one slot per variable, all `None`); whether it is
    /// consistent.
    fn fix_into(&self, skill_args: &[ObjectId], fixed: &mut [Option<ObjectId>]) -> bool {
        for (k, &v) in self.skill_args.iter().enumerate() {
            let Some(&o) = skill_args.get(k) else { return false };
            match fixed[v as usize] {
                Some(prev) if prev != o => return false,
                _ => fixed[v as usize] = Some(o),
            }
        }
        fixed.iter().enumerate().all(|(i, o)| o.is_none() || !fixed[..i].contains(o))
    }

    /// Every binding of the variables the preconditions mention, with the skill variables
    /// taking `skill_args` and the others distinct objects of their types (none repeated).
    /// Variables no precondition mentions are left at the first object of their type: they
    /// cannot change whether the preconditions hold. At most `limit` bindings.
    pub fn groundings(
        &self,
        skill_args: &[ObjectId],
        objects_of: &dyn Fn(TypeId) -> Vec<ObjectId>,
        limit: usize,
    ) -> Vec<Vec<ObjectId>> {
        let Some(fixed) = self.fixed(skill_args) else { return Vec::new() };
        let n = self.params.len();
        let mentioned: Vec<bool> = (0..n).map(|v| self.pre.iter().any(|a| a.args.contains(&(v as u16)))).collect();
        let mut out = Vec::new();
        let mut cur: Vec<Option<ObjectId>> = fixed.clone();
        fn rec(
            i: usize,
            hla: &LearnedHla,
            mentioned: &[bool],
            objects_of: &dyn Fn(TypeId) -> Vec<ObjectId>,
            cur: &mut Vec<Option<ObjectId>>,
            out: &mut Vec<Vec<ObjectId>>,
            limit: usize,
        ) {
            if out.len() >= limit {
                return;
            }
            if i == cur.len() {
                out.push(cur.iter().map(|o| o.unwrap_or(ObjectId(u32::MAX))).collect());
                return;
            }
            if cur[i].is_some() || !mentioned[i] {
                return rec(i + 1, hla, mentioned, objects_of, cur, out, limit);
            }
            for o in objects_of(hla.params[i]) {
                if cur.contains(&Some(o)) {
                    continue;
                }
                cur[i] = Some(o);
                rec(i + 1, hla, mentioned, objects_of, cur, out, limit);
                cur[i] = None;
            }
        }
        rec(0, self, &mentioned, objects_of, &mut cur, &mut out, limit);
        out
    }

    /// Whether some binding consistent with `skill_args` (distinct objects, typed) has every
    /// precondition hold (`holds` answers membership). Searches variable by variable and
    /// checks each atom as soon as its variables are bound.
    pub fn applicable(
        &self,
        skill_args: &[ObjectId],
        objects_of: &dyn Fn(TypeId) -> Vec<ObjectId>,
        holds: &dyn Fn(&GroundAtom) -> bool,
    ) -> bool {
        let plan = self.search_plan();
        let objects: Vec<Vec<ObjectId>> = plan.order.iter().map(|&v| objects_of(self.params[v])).collect();
        let refs: Vec<&[ObjectId]> = objects.iter().map(|o| &o[..]).collect();
        self.applicable_with(&plan, skill_args, &refs, holds)
    }

    /// The order `applicable` binds the free variables in, and the atoms checked at each
    /// depth; it depends only on the HLA, so a caller testing many states computes it once.
    pub fn search_plan(&self) -> SearchPlan {
        let n = self.params.len();
        let fixed: Vec<bool> = (0..n).map(|v| self.skill_args.contains(&(v as u16))).collect();
        let mentioned: Vec<bool> = (0..n).map(|v| self.pre.iter().any(|a| a.args.contains(&(v as u16)))).collect();
        let order: Vec<usize> = (0..n).filter(|&v| !fixed[v] && mentioned[v]).collect();
        let depth_of = |a: &LAtom| -> usize {
            a.args.iter().filter_map(|&v| order.iter().position(|&x| x == v as usize)).map(|d| d + 1).max().unwrap_or(0)
        };
        let mut at: Vec<Vec<usize>> = vec![Vec::new(); order.len() + 1];
        for (i, a) in self.pre.iter().enumerate() {
            at[depth_of(a)].push(i);
        }
        SearchPlan { order, at }
    }

    /// `applicable` with its plan computed and `objects[d]` the candidate objects of the
    /// plan's `d`-th variable.
    pub fn applicable_with(
        &self,
        plan: &SearchPlan,
        skill_args: &[ObjectId],
        objects: &[&[ObjectId]],
        holds: &dyn Fn(&GroundAtom) -> bool,
    ) -> bool {
        // Scoring tests HLAs by the million: the binding lives on the stack when it fits.
        const INLINE: usize = 16;
        let n = self.params.len();
        let (mut inline, mut heap) = ([None; INLINE], Vec::new());
        let cur: &mut [Option<ObjectId>] = if n <= INLINE {
            &mut inline[..n]
        } else {
            heap.resize(n, None);
            &mut heap[..]
        };
        if !self.fix_into(skill_args, cur) {
            return false;
        }
        let ground = |a: &LAtom, cur: &[Option<ObjectId>]| -> GroundAtom {
            let mut ids = [ObjectId(0); vispred_core::MAX_ARITY];
            for (slot, &v) in ids.iter_mut().zip(a.args.iter()) {
                *slot = cur[v as usize].expect("bound");
            }
            GroundAtom::new(a.pred, &ids[..a.args.len()])
        };
        if !plan.at[0].iter().all(|&i| holds(&ground(&self.pre[i], cur))) {
            return false;
        }
        fn rec(
            d: usize,
            hla: &LearnedHla,
            plan: &SearchPlan,
            objects: &[&[ObjectId]],
            cur: &mut [Option<ObjectId>],
            holds: &dyn Fn(&GroundAtom) -> bool,
            ground: &dyn Fn(&LAtom, &[Option<ObjectId>]) -> GroundAtom,
        ) -> bool {
            if d == plan.order.len() {
                return true;
            }
            let v = plan.order[d];
            for &o in objects[d] {
                if cur.contains(&Some(o)) {
                    continue;
                }
                cur[v] = Some(o);
                if plan.at[d + 1].iter().all(|&i| holds(&ground(&hla.pre[i], cur)))
                    && rec(d + 1, hla, plan, objects, cur, holds, ground)
                {
                    return true;
                }
                cur[v] = None;
            }
            false
        }
        rec(0, self, plan, objects, cur, holds, &ground)
    }

    /// Whether this HLA, bound by the segment's skill arguments, predicts the segment's
    /// outcome: the atoms it would add or delete that change anything are exactly the
    /// segment's. An effect over a variable the skill does not bind cannot be checked, so it
    /// predicts nothing.
    pub fn predicts(&self, seg: &Segment) -> bool {
        let Some(fixed) = self.fixed(&seg.skill.args) else { return false };
        let ground = |a: &LAtom| -> Option<GroundAtom> {
            let mut ids = [ObjectId(0); vispred_core::MAX_ARITY];
            for (slot, &v) in ids.iter_mut().zip(a.args.iter()) {
                *slot = fixed[v as usize]?;
            }
            Some(GroundAtom::new(a.pred, &ids[..a.args.len()]))
        };
        let (Some(add), Some(del)) = (
            self.add.iter().map(ground).collect::<Option<Vec<_>>>(),
            self.del.iter().map(ground).collect::<Option<Vec<_>>>(),
        ) else {
            return false;
        };
        let holds = |a: &GroundAtom| seg.init.binary_search(a).is_ok();
        let mut added: Vec<GroundAtom> = add.iter().filter(|a| !holds(a)).copied().collect();
        let mut deleted: Vec<GroundAtom> = del.iter().filter(|d| holds(d) && !add.contains(d)).copied().collect();
        let (mut seen_add, mut seen_del) = (seg.add.clone(), seg.del.clone());
        for v in [&mut added, &mut deleted, &mut seen_add, &mut seen_del] {
            v.sort_unstable();
            v.dedup();
        }
        added == seen_add && deleted == seen_del
    }

    /// A readable one-line form, for logs.
    pub fn describe(&self, preds: &PredicateTable, types: &TypeTable) -> String {
        let list = |xs: &[LAtom]| xs.iter().map(|a| self.atom_text(a, preds, types)).collect::<Vec<_>>().join(", ");
        format!(
            "{}({}): pre [{}] add [{}] del [{}]",
            self.skill,
            self.skill_args_text(types).join(", "),
            list(&self.pre),
            list(&self.add),
            list(&self.del)
        )
    }

    /// The name of variable `i` as the model file writes it (`?b0`).
    pub fn var_name(&self, i: u16, types: &TypeTable) -> String {
        format!("?{}{i}", var_prefix(types.name(self.params[i as usize])))
    }

    /// `a` over this HLA's variables, readable (`Clear(?b1)`).
    pub fn atom_text(&self, a: &LAtom, preds: &PredicateTable, types: &TypeTable) -> String {
        let args: Vec<String> = a.args.iter().map(|&x| self.var_name(x, types)).collect();
        format!("{}({})", preds.name(a.pred), args.join(", "))
    }

    /// The variables passed as the skill's arguments, by name.
    pub fn skill_args_text(&self, types: &TypeTable) -> Vec<String> {
        self.skill_args.iter().map(|&x| self.var_name(x, types)).collect()
    }

    /// The variables with their types (`?b0 - block`).
    pub fn params_text(&self, types: &TypeTable) -> Vec<String> {
        (0..self.params.len())
            .map(|i| format!("{} - {}", self.var_name(i as u16, types), types.name(self.params[i])))
            .collect()
    }
}

/// A short variable prefix from a type name (`block` → `b`).
fn var_prefix(ty: &str) -> String {
    ty.chars().next().filter(|c| c.is_ascii_alphabetic()).map_or("x".into(), |c| c.to_ascii_lowercase().to_string())
}

/// One executed skill, abstracted: the atoms before (sorted), and the primitive atoms it
/// added and deleted.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Shared with the step it came from: scoring builds segments by the million.
    pub skill: std::sync::Arc<GroundSkill>,
    /// The atoms before, shared with the state's abstraction (segments of one state are many
    /// while scoring, and copying its atoms for each was a large share of the time).
    pub init: std::sync::Arc<[GroundAtom]>,
    pub add: Vec<GroundAtom>,
    pub del: Vec<GroundAtom>,
    /// The dataset state before the skill (for negatives and reports).
    pub state: u32,
    /// The atoms perception was unsure of before the skill, true or not in `init` (sorted;
    /// empty when every answer was sure): intersection does not let them rule out a
    /// precondition (docs/design.md §5.2).
    pub unsure: Vec<GroundAtom>,
}

#[cfg(test)]
mod tests {
    use super::*;

    const HELD: PredicateId = PredicateId(0);
    const COVERS: PredicateId = PredicateId(1);
    const FAR_RIGHT: PredicateId = PredicateId(2);

    fn atom(p: PredicateId, args: &[u32]) -> GroundAtom {
        GroundAtom::new(p, &args.iter().map(|&o| ObjectId(o)).collect::<Vec<_>>())
    }

    /// Place(?b0, ?t1) learned where the target was far right: it deletes `FarRight(?t1)`.
    fn place() -> LearnedHla {
        let l = |p: PredicateId, v: &[u16]| LAtom { pred: p, args: v.into() };
        LearnedHla {
            skill: "Place".into(),
            params: vec![TypeId(0), TypeId(1)],
            skill_args: vec![0, 1],
            pre: vec![l(HELD, &[0]), l(FAR_RIGHT, &[1])],
            add: vec![l(COVERS, &[0, 1])],
            del: vec![l(HELD, &[0]), l(FAR_RIGHT, &[1])],
        }
    }

    fn segment(init: Vec<GroundAtom>, add: Vec<GroundAtom>, del: Vec<GroundAtom>) -> Segment {
        let mut init = init;
        init.sort_unstable();
        Segment {
            skill: std::sync::Arc::new(GroundSkill::new("Place", &[ObjectId(5), ObjectId(7)])),
            init: init.into(),
            add,
            del,
            state: 0,
            unsure: Vec::new(),
        }
    }

    /// A placement on a target that was not far right changes what the HLA says except the
    /// delete of an atom that was false: the HLA predicts it. One that left the block held
    /// does not match.
    #[test]
    fn an_hla_predicts_a_segment_whose_changes_it_makes_up_to_no_ops() {
        let h = place();
        let elsewhere = segment(vec![atom(HELD, &[5])], vec![atom(COVERS, &[5, 7])], vec![atom(HELD, &[5])]);
        assert!(h.predicts(&elsewhere));
        let kept = segment(vec![atom(HELD, &[5])], vec![atom(COVERS, &[5, 7])], vec![]);
        assert!(!h.predicts(&kept));
        let far =
            segment(vec![atom(HELD, &[5]), atom(FAR_RIGHT, &[7])], vec![atom(COVERS, &[5, 7])], vec![atom(HELD, &[5])]);
        assert!(!h.predicts(&far), "FarRight(t) held and stayed: the HLA would delete it");
    }

    /// An effect over a variable the skill does not bind cannot be checked.
    #[test]
    fn an_effect_over_an_unbound_variable_predicts_nothing() {
        let mut h = place();
        h.params.push(TypeId(0));
        h.add = vec![LAtom { pred: COVERS, args: vec![2, 1].into() }];
        let seg = segment(vec![atom(HELD, &[5])], vec![atom(COVERS, &[5, 7])], vec![atom(HELD, &[5])]);
        assert!(!h.predicts(&seg));
    }
}
