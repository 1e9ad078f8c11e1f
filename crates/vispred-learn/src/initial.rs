//! The model a learner starts from (the paper's Ψ0 and Ω0): the environment's initial model,
//! its predicates as the pool's given candidates and its HLAs as learned-HLA form.

use vispred_core::{Domain, Environment, Formula, PredicateTable, Term, TypeId, TypeTable};

use crate::candidate::Pool;
use crate::error::LearnError;
use crate::hla::{LAtom, LearnedHla};

/// The environment's initial model, parsed.
pub fn initial_domain(env: &dyn Environment) -> Result<Domain, LearnError> {
    let text = env
        .initial_model()
        .ok_or_else(|| LearnError::Model(format!("environment `{}` has no initial model to learn from", env.name())))?;
    vispred_plan::pddl::parse_domain(text, &format!("{}/initial/domain.pddl", env.name()))
        .map_err(|e| LearnError::Model(e.to_string()))
}

/// The given predicates, with the environment's type ids.
pub fn given_predicates(domain: &Domain, types: &TypeTable) -> Result<PredicateTable, LearnError> {
    let mut out = PredicateTable::new();
    for (_, p) in domain.predicates.iter() {
        let mut q = p.clone();
        q.params = p.params.iter().map(|&t| env_type(domain, types, t)).collect::<Result<_, _>>()?;
        out.add(q).map_err(|e| LearnError::Model(e.to_string()))?;
    }
    Ok(out)
}

fn env_type(domain: &Domain, types: &TypeTable, t: TypeId) -> Result<TypeId, LearnError> {
    let name = domain.types.name(t);
    types
        .get(name)
        .ok_or_else(|| LearnError::Model(format!("the initial model's type `{name}` is not the environment's")))
}

/// The initial HLAs over the pool's given candidates (matched by name).
pub fn initial_hlas(domain: &Domain, pool: &Pool) -> Result<Vec<LearnedHla>, LearnError> {
    let atom = |a: &vispred_core::LiftedAtom| -> Result<LAtom, LearnError> {
        let name = domain.predicates.name(a.pred);
        let pred = pool.find(name).ok_or_else(|| LearnError::Model(format!("`{name}` is not a given predicate")))?;
        let args = a
            .args
            .iter()
            .map(|t| match t {
                Term::Var(v) => Ok(*v),
                Term::Const(_) => Err(LearnError::Model("initial HLAs cannot name constants".into())),
            })
            .collect::<Result<Vec<u16>, _>>()?;
        Ok(LAtom { pred: Pool::pred_id(pred), args: args.into() })
    };
    let mut out = Vec::new();
    for h in &domain.hlas {
        if !h.effects.is_empty() {
            return Err(LearnError::Model(format!(
                "initial HLA `{}` has conditional or universal effects, which learned HLAs cannot express",
                h.name
            )));
        }
        let pre = match &h.pre {
            Formula::And(parts) => parts.clone(),
            other => vec![other.clone()],
        };
        let pre = pre
            .iter()
            .map(|f| match f {
                Formula::Atom(a) => atom(a),
                _ => Err(LearnError::Model(format!(
                    "initial HLA `{}` has a precondition that is not a conjunction of atoms",
                    h.name
                ))),
            })
            .collect::<Result<Vec<_>, _>>()?;
        let params = h.params().iter().map(|v| env_type(domain, pool.types(), v.ty)).collect::<Result<Vec<_>, _>>()?;
        out.push(LearnedHla {
            skill: h.skill.name.clone(),
            params,
            skill_args: h.skill.args.clone(),
            pre,
            add: h.add.iter().map(atom).collect::<Result<_, _>>()?,
            del: h.del.iter().map(atom).collect::<Result<_, _>>()?,
        });
    }
    Ok(out)
}
