//! Cluster-and-intersect (docs/design.md §6.1–6.2). Segments whose skill and lifted effects unify under
//! an injective object-to-variable map share a cluster; a cluster's parameters are the skill's
//! objects and the objects in its effects; its preconditions are the intersection over its
//! members of their lifted initial atoms (atoms whose objects are all parameters).
//!
//! Unification is decided by a canonical lifting: skill arguments take the first variables in
//! order, the other effect objects follow in an order given by the roles they play in the
//! effects (ties resolved by trying their permutations), so equal lifted effects mean a
//! consistent injective map exists.

use vispred_core::{FxHashMap, GroundAtom, GroundSkill, ObjectId, TypeId};

use super::{LAtom, LearnedHla, Segment};

/// A cluster: its HLA (with intersection preconditions) and its members, each a segment index
/// and the object bound to every variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Cluster {
    pub hla: LearnedHla,
    pub members: Vec<(usize, Vec<ObjectId>)>,
}

/// Where an object appears in a segment's effects: (add or delete, predicate, position, the
/// atom's arguments with skill objects named and others not).
type Role = Vec<(u8, u32, usize, Vec<u32>)>;

/// What clustering reads of a segment: its ground skill and effects (sorted).
#[derive(Clone, Copy, Debug)]
pub struct Effects<'s> {
    pub skill: &'s GroundSkill,
    pub add: &'s [GroundAtom],
    pub del: &'s [GroundAtom],
}

impl<'s> From<&'s Segment> for Effects<'s> {
    fn from(seg: &'s Segment) -> Self {
        Effects { skill: &seg.skill, add: &seg.add, del: &seg.del }
    }
}

/// A segment's effects lifted: its variables (the objects bound to them), the variable of
/// each skill argument, and the lifted effects.
#[derive(Clone, Debug, PartialEq)]
pub struct Lifted {
    pub vars: Vec<ObjectId>,
    pub skill_args: Vec<u16>,
    pub add: Vec<LAtom>,
    pub del: Vec<LAtom>,
}

/// The variable order of one segment (skill objects first, then the other objects of its
/// effects) and its effects lifted under it. It reads the skill's arguments, not its name.
pub fn lift_effects(seg: Effects<'_>) -> Lifted {
    let (vars, add, del) = lift_variables(seg);
    let skill_args: Vec<u16> = seg
        .skill
        .args
        .iter()
        .map(|o| vars.iter().position(|v| v == o).expect("skill objects are variables") as u16)
        .collect();
    Lifted { vars, skill_args, add, del }
}

fn lift_variables(seg: Effects<'_>) -> (Vec<ObjectId>, Vec<LAtom>, Vec<LAtom>) {
    let mut vars: Vec<ObjectId> = Vec::new();
    for &o in &seg.skill.args {
        if !vars.contains(&o) {
            vars.push(o);
        }
    }
    let fixed = vars.len();
    let mut others: Vec<ObjectId> = Vec::new();
    for a in seg.add.iter().chain(seg.del) {
        for o in a.args.iter() {
            if !vars.contains(&o) && !others.contains(&o) {
                others.push(o);
            }
        }
    }
    // With at most one other object there is one order (most skills' segments): no roles.
    if others.len() <= 1 {
        vars.extend_from_slice(&others);
        let (add, del) = (lift_all(seg.add, &vars), lift_all(seg.del, &vars));
        return (vars, add, del);
    }
    // The role of an object: where it appears, with skill objects named and others not.
    let role = |o: ObjectId| -> Role {
        let mut r = Vec::new();
        for (kind, atoms) in [(0u8, seg.add), (1u8, seg.del)] {
            for a in atoms.iter() {
                for (pos, x) in a.args.iter().enumerate() {
                    if x == o {
                        let shape = a
                            .args
                            .iter()
                            .map(|y| vars[..fixed].iter().position(|&v| v == y).map_or(u32::MAX, |i| i as u32))
                            .collect();
                        r.push((kind, a.pred.0, pos, shape));
                    }
                }
            }
        }
        r.sort();
        r
    };
    let mut keyed: Vec<(Role, ObjectId)> = others.iter().map(|&o| (role(o), o)).collect();
    keyed.sort_by(|a, b| a.0.cmp(&b.0));
    // Groups of objects with equal roles: try their orders, keep the smallest lifting.
    let mut order: Vec<ObjectId> = keyed.iter().map(|k| k.1).collect();
    let mut best: Option<(Vec<LAtom>, Vec<LAtom>, Vec<ObjectId>)> = None;
    let groups: Vec<(usize, usize)> = {
        let mut g = Vec::new();
        let mut i = 0;
        while i < keyed.len() {
            let mut j = i + 1;
            while j < keyed.len() && keyed[j].0 == keyed[i].0 {
                j += 1;
            }
            g.push((i, j));
            i = j;
        }
        g
    };
    let orders: usize = groups.iter().map(|(i, j)| (1..=j - i).product::<usize>()).product();
    let try_order = |order: &[ObjectId], best: &mut Option<(Vec<LAtom>, Vec<LAtom>, Vec<ObjectId>)>| {
        let mut all = vars.clone();
        all.extend_from_slice(order);
        let (add, del) = (lift_all(seg.add, &all), lift_all(seg.del, &all));
        if best.as_ref().is_none_or(|b| (&add, &del) < (&b.0, &b.1)) {
            *best = Some((add, del, all));
        }
    };
    // Beyond 120 orders the first one stands (a segment with that many interchangeable
    // objects in its effects is not one a robot's skill produces).
    if orders <= 1 || orders > 120 {
        try_order(&order, &mut best);
    } else {
        permute_groups(&mut order, &groups, 0, &mut |o| try_order(o, &mut best));
    }
    let (add, del, all) = best.expect("one order was tried");
    (all, add, del)
}

/// Calls `f` with every order of `order` that permutes objects within each group.
fn permute_groups(order: &mut Vec<ObjectId>, groups: &[(usize, usize)], g: usize, f: &mut dyn FnMut(&[ObjectId])) {
    if g == groups.len() {
        f(order);
        return;
    }
    let (i, j) = groups[g];
    if j - i <= 1 {
        return permute_groups(order, groups, g + 1, f);
    }
    heap_permutations(order, i, j - i, &mut |o| permute_groups(o, groups, g + 1, f));
}

fn heap_permutations(v: &mut Vec<ObjectId>, lo: usize, k: usize, f: &mut dyn FnMut(&mut Vec<ObjectId>)) {
    if k == 1 {
        f(v);
        return;
    }
    for i in 0..k {
        heap_permutations(v, lo, k - 1, f);
        let swap = if k.is_multiple_of(2) { lo + i } else { lo };
        v.swap(swap, lo + k - 1);
    }
}

fn lift_all(atoms: &[GroundAtom], vars: &[ObjectId]) -> Vec<LAtom> {
    let mut out: Vec<LAtom> = atoms
        .iter()
        .map(|a| LAtom {
            pred: a.pred,
            args: a
                .args
                .iter()
                .map(|o| vars.iter().position(|&v| v == o).expect("effect objects are variables") as u16)
                .collect(),
        })
        .collect();
    out.sort();
    out
}

/// Lifts the atoms of `init` whose objects are all bound by `binding` (variable → object).
pub fn lift_bound<'a>(init: impl IntoIterator<Item = &'a GroundAtom>, binding: &[ObjectId]) -> Vec<LAtom> {
    let mut out = Vec::new();
    'atoms: for a in init {
        let mut args = super::Vars::default();
        for o in a.args.iter() {
            match binding.iter().position(|&v| v == o) {
                Some(i) => args.push(i as u16),
                None => continue 'atoms,
            }
        }
        out.push(LAtom { pred: a.pred, args });
    }
    out.sort();
    out.dedup();
    out
}

/// The intersection of the members' lifted initial atoms. After the first member, an atom
/// stays if it holds, grounded by the member's binding, in the member's (sorted) atoms: a
/// binding names distinct objects, so that is membership in the member's lifted atoms, and
/// it costs a lookup per remaining atom instead of lifting every atom of the state.
pub fn intersect(segments: &[Segment], members: &[(usize, Vec<ObjectId>)]) -> Vec<LAtom> {
    let seg = |s: usize| &segments[s];
    intersect_with(
        members,
        |s, binding| {
            let (init, unsure) = (&seg(s).init, &seg(s).unsure);
            if unsure.is_empty() {
                lift_bound(init.iter(), binding)
            } else {
                let mut either: Vec<GroundAtom> = init.iter().chain(unsure).copied().collect();
                either.sort_unstable();
                either.dedup();
                lift_bound(either.iter(), binding)
            }
        },
        |s, a| seg(s).init.binary_search(a).is_ok() || seg(s).unsure.binary_search(a).is_ok(),
        |s, a| seg(s).unsure.binary_search(a).is_err(),
    )
}

/// [`intersect`] over segments known only through `lift_first` (a segment's lifted initial
/// atoms under a binding, sorted and distinct), `holds` (whether a ground atom is among a
/// segment's initial atoms) and `sure` (whether perception was sure of it there): scoring
/// answers them from each predicate's own truths. An atom is kept when it holds (or is
/// unknown) before every member and some member saw it hold surely: an atom perception was
/// never sure of is no evidence of a precondition.
pub fn intersect_with(
    members: &[(usize, Vec<ObjectId>)],
    lift_first: impl FnOnce(usize, &[ObjectId]) -> Vec<LAtom>,
    holds: impl Fn(usize, &GroundAtom) -> bool,
    sure: impl Fn(usize, &GroundAtom) -> bool,
) -> Vec<LAtom> {
    let Some(((first, binding), rest)) = members.split_first() else { return Vec::new() };
    let mut pre = lift_first(*first, binding);
    for (s, binding) in rest {
        if pre.is_empty() {
            break;
        }
        pre.retain(|a| holds(*s, &a.ground(binding)));
    }
    pre.retain(|a| members.iter().any(|(s, binding)| sure(*s, &a.ground(binding))));
    pre
}

/// Clusters `segments` and gives each cluster its intersection preconditions. `type_of`
/// types objects; clusters come in the order their first segment does.
pub fn cluster_and_intersect(segments: &[Segment], type_of: &dyn Fn(usize, ObjectId) -> TypeId) -> Vec<Cluster> {
    let mut clusters = cluster_effects(segments.iter().map(Effects::from), type_of);
    for c in &mut clusters {
        c.hla.pre = intersect(segments, &c.members);
    }
    clusters
}

/// The clusters of segments by their effects alone, preconditions left empty: member
/// indices count the segments in the order given.
pub fn cluster_effects<'s>(
    segments: impl IntoIterator<Item = Effects<'s>>,
    type_of: &dyn Fn(usize, ObjectId) -> TypeId,
) -> Vec<Cluster> {
    let lifted: Vec<(&str, Lifted)> = segments.into_iter().map(|s| (s.skill.name.as_str(), lift_effects(s))).collect();
    cluster_lifted(lifted.iter().map(|(name, l)| (*name, l)), type_of)
}

/// [`cluster_effects`] over segments already lifted, each with its skill's name.
pub fn cluster_lifted<'s>(
    segments: impl IntoIterator<Item = (&'s str, &'s Lifted)>,
    type_of: &dyn Fn(usize, ObjectId) -> TypeId,
) -> Vec<Cluster> {
    type Key<'s> = (&'s str, Vec<TypeId>, &'s [u16], &'s [LAtom], &'s [LAtom]);
    let mut index: FxHashMap<Key<'s>, usize> = FxHashMap::default();
    let mut clusters: Vec<Cluster> = Vec::new();
    for (i, (skill, l)) in segments.into_iter().enumerate() {
        let params: Vec<TypeId> = l.vars.iter().map(|&o| type_of(i, o)).collect();
        let key = (skill, params, &l.skill_args[..], &l.add[..], &l.del[..]);
        match index.get(&key) {
            Some(&c) => clusters[c].members.push((i, l.vars.clone())),
            None => {
                let hla = LearnedHla {
                    skill: skill.to_string(),
                    params: key.1.clone(),
                    skill_args: l.skill_args.clone(),
                    pre: Vec::new(),
                    add: l.add.clone(),
                    del: l.del.clone(),
                };
                index.insert(key, clusters.len());
                clusters.push(Cluster { hla, members: vec![(i, l.vars.clone())] });
            }
        }
    }
    clusters
}

#[cfg(test)]
mod tests {
    use super::*;
    use vispred_core::{GroundSkill, PredicateId};

    fn atom(p: u32, args: &[u32]) -> GroundAtom {
        GroundAtom::new(PredicateId(p), &args.iter().map(|&a| ObjectId(a)).collect::<Vec<_>>())
    }

    fn seg(skill: &str, args: &[u32], init: Vec<GroundAtom>, add: Vec<GroundAtom>, del: Vec<GroundAtom>) -> Segment {
        let mut init = init;
        init.sort();
        Segment {
            skill: GroundSkill::new(skill, &args.iter().map(|&a| ObjectId(a)).collect::<Vec<_>>()).into(),
            init: init.into(),
            add,
            del,
            state: 0,
            unsure: Vec::new(),
        }
    }

    /// Blocks' Pick (robot 0, blocks 1..): from the table (deletes OnTable=1) and off another
    /// block (deletes On=2(b, o), adds Clear=3(o) of an object that is no skill argument).
    #[test]
    fn segments_cluster_by_lifted_effects_and_skill() {
        let on_table = |b| atom(1, &[b]);
        let on = |a, b| atom(2, &[a, b]);
        let clear = |b| atom(3, &[b]);
        let segs = vec![
            seg("Pick", &[0, 1], vec![on_table(1), clear(1), clear(2)], vec![], vec![on_table(1), clear(1)]),
            seg("Pick", &[0, 3], vec![on(3, 2), clear(3)], vec![clear(2)], vec![on(3, 2), clear(3)]),
            seg("Pick", &[0, 2], vec![on_table(2), clear(2), on_table(4)], vec![], vec![on_table(2), clear(2)]),
            seg("Pick", &[0, 5], vec![on(5, 4), clear(5), on_table(4)], vec![clear(4)], vec![on(5, 4), clear(5)]),
        ];
        let cl = cluster_and_intersect(&segs, &|_, o| if o.0 == 0 { TypeId(1) } else { TypeId(2) });
        assert_eq!(cl.len(), 2);
        assert_eq!(cl[0].members.iter().map(|m| m.0).collect::<Vec<_>>(), [0, 2]);
        assert_eq!(cl[1].members.iter().map(|m| m.0).collect::<Vec<_>>(), [1, 3]);
        // Unstack's third variable is the block below; its member maps bind it to 2 and 4.
        assert_eq!(cl[1].hla.params.len(), 3);
        assert_eq!(cl[1].members[0].1, vec![ObjectId(0), ObjectId(3), ObjectId(2)]);
        assert_eq!(cl[1].members[1].1, vec![ObjectId(0), ObjectId(5), ObjectId(4)]);
        // Intersection: OnTable(?b) and Clear(?b) for PickFromTable; On(?b, ?o), Clear(?b) for
        // Unstack (Clear(2) of the first and OnTable(4) of the second are not shared).
        let pre = |c: &Cluster| c.hla.pre.iter().map(|a| (a.pred.0, a.args.to_vec())).collect::<Vec<_>>();
        assert_eq!(pre(&cl[0]), [(1, vec![1]), (3, vec![1])]);
        assert_eq!(pre(&cl[1]), [(2, vec![1, 2]), (3, vec![1])]);
    }

    #[test]
    fn unification_is_injective_and_typed() {
        // Two objects that are not skill arguments swap roles: still one cluster.
        let a = seg("Go", &[0], vec![], vec![atom(1, &[1, 2])], vec![atom(2, &[2])]);
        let b = seg("Go", &[0], vec![], vec![atom(1, &[4, 3])], vec![atom(2, &[3])]);
        // The same effect on one object twice is another lifting (1 variable, not 2).
        let c = seg("Go", &[0], vec![], vec![atom(1, &[5, 5])], vec![atom(2, &[5])]);
        let cl = cluster_and_intersect(&[a.clone(), b, c], &|_, _| TypeId(1));
        assert_eq!(cl.len(), 2);
        assert_eq!(cl[0].members.len(), 2);
        // Types must agree.
        let cl = cluster_and_intersect(&[a.clone(), a], &|i, o| if i == 1 && o.0 == 2 { TypeId(3) } else { TypeId(1) });
        assert_eq!(cl.len(), 2);
    }

    #[test]
    fn tied_roles_are_resolved_by_trying_orders() {
        // Symmetric effects on two non-argument objects, discovered in different orders.
        let a = seg("Mix", &[0], vec![], vec![atom(3, &[1, 2]), atom(3, &[4, 5])], vec![]);
        let b = seg("Mix", &[0], vec![], vec![atom(3, &[9, 6]), atom(3, &[7, 8])], vec![]);
        let cl = cluster_and_intersect(&[a, b], &|_, _| TypeId(1));
        assert_eq!(cl.len(), 1, "{cl:?}");
    }

    /// An atom perception was unsure of before a member does not rule a precondition out,
    /// and one it was sure of before no member is not one.
    #[test]
    fn unsure_atoms_neither_rule_out_nor_make_a_precondition() {
        let with_unsure = |mut s: Segment, unsure: Vec<GroundAtom>| {
            s.unsure = unsure;
            s.unsure.sort();
            s
        };
        // Light(?b) = 4 held before both Picks, but the second answer was an unsure "no";
        // Seen(?b) = 5 only ever unsure ("yes" in the first, "no" in the second).
        let a = with_unsure(
            seg("Pick", &[0, 1], vec![atom(4, &[1]), atom(5, &[1])], vec![atom(1, &[1])], vec![]),
            vec![atom(5, &[1])],
        );
        let b =
            with_unsure(seg("Pick", &[0, 2], vec![], vec![atom(1, &[2])], vec![]), vec![atom(4, &[2]), atom(5, &[2])]);
        let cl = cluster_and_intersect(&[a.clone(), b.clone()], &|_, _| TypeId(1));
        assert_eq!(cl.len(), 1);
        assert_eq!(cl[0].hla.pre, [LAtom { pred: PredicateId(4), args: vec![1].into() }]);
        // Sure of both, the "no" rules Light out.
        let sure = |s: Segment| with_unsure(s, Vec::new());
        let cl = cluster_and_intersect(&[sure(a), sure(b)], &|_, _| TypeId(1));
        assert!(cl[0].hla.pre.is_empty(), "{:?}", cl[0].hla.pre);
    }

    /// Equal lifted effects of different skills are different clusters; clusters come in the
    /// order of their first segment, and without segments the intersection is empty.
    #[test]
    fn clusters_are_per_skill_in_order_of_first_segment() {
        let a = seg("Push", &[0, 1], vec![atom(4, &[1])], vec![atom(1, &[1])], vec![]);
        let b = seg("Pull", &[0, 2], vec![atom(4, &[2])], vec![atom(1, &[2])], vec![]);
        let c = seg("Push", &[0, 3], vec![atom(4, &[3]), atom(5, &[3])], vec![atom(1, &[3])], vec![]);
        let cl = cluster_and_intersect(&[a.clone(), b.clone(), c.clone()], &|_, _| TypeId(1));
        let summary: Vec<(&str, Vec<usize>)> =
            cl.iter().map(|c| (c.hla.skill.as_str(), c.members.iter().map(|m| m.0).collect())).collect();
        assert_eq!(summary, [("Push", vec![0, 2]), ("Pull", vec![1])]);
        assert_eq!(cl[0].hla.pre, [LAtom { pred: PredicateId(4), args: vec![1].into() }], "atom 5 held once");
        let effects = cluster_effects([&a, &b, &c].map(Effects::from), &|_, _| TypeId(1));
        assert!(effects.iter().all(|c| c.hla.pre.is_empty()));
        assert_eq!(effects.iter().map(|c| c.hla.clone().skill).collect::<Vec<_>>(), ["Push", "Pull"]);
        assert_eq!(intersect(&[a], &[]), []);
    }
}
