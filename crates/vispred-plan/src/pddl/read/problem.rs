//! A problem of a domain: objects, initial atoms and function values, goal, metric.

use std::collections::BTreeMap;

use vispred_core::parse::{ParseCtx, VarScope, parse_formula, parse_ground_atom};
use vispred_core::sexpr::{SExpr, parse_all};
use vispred_core::{AbstractState, Domain, Goal, GroundAtom, ObjectId, PredicateKind, Problem, Span, SyntaxError};

use super::{check_requirements, cost_number, define, err, function_term, is_total_cost, read_objects, section_items};

/// The initial atoms and the cost functions' values, as [`Problem`] keeps them.
type InitValues = (Vec<GroundAtom>, BTreeMap<(usize, Vec<ObjectId>), u32>);

/// Reads a PDDL problem of `domain`. Its objects start with the domain's constants.
pub fn parse_problem(text: &str, source: &str, domain: &Domain) -> Result<Problem, SyntaxError> {
    let (top, _) = parse_all(text, source)?;
    let (name, sections) = define(&top, "problem", source)?;
    let mut objects = domain.constants.clone();
    let mut domain_name = String::new();
    let mut init_sexprs: &[SExpr] = &[];
    let mut goal = None;
    let mut metric = false;
    for s in sections {
        let Some(head) = s.head() else {
            return Err(err(source, s.span(), "expected a problem section like `(:init ...)`"));
        };
        match head {
            ":domain" => domain_name = section_items(s).first().and_then(|d| d.name()).unwrap_or_default().to_string(),
            ":requirements" => {
                check_requirements(section_items(s), source)?;
            }
            ":objects" => read_objects(section_items(s), &domain.types, &mut objects, source)?,
            ":init" => init_sexprs = section_items(s),
            ":goal" => {
                let g = section_items(s);
                if g.len() != 1 {
                    return Err(err(source, s.span(), "`:goal` takes exactly one formula"));
                }
                goal = Some(&g[0]);
            }
            ":metric" => {
                let m = section_items(s);
                let minimize = m.first().and_then(|d| d.as_atom()).is_some_and(|d| d.eq_ignore_ascii_case("minimize"));
                if m.len() != 2 || !minimize || !is_total_cost(&m[1]) {
                    return Err(err(source, s.span(), "unsupported: metrics other than `minimize (total-cost)`"));
                }
                let costs = domain.requirements.iter().any(|r| r == ":action-costs")
                    || !domain.functions.is_empty()
                    || domain.hlas.iter().any(|h| h.cost.is_some());
                if !costs {
                    return Err(err(
                        source,
                        s.span(),
                        "`:metric minimize (total-cost)`, but the domain has no action costs (`:action-costs`)",
                    ));
                }
                metric = true;
            }
            ":constraints" | ":length" => {
                return Err(err(source, s.span(), format!("unsupported: `{head}`")));
            }
            _ => return Err(err(source, s.span(), format!("unknown problem section `{head}`"))),
        }
    }
    let ctx = ParseCtx { source, types: &domain.types, preds: &domain.predicates, constants: &objects };
    let (init, function_values) = read_init(init_sexprs, domain, &ctx)?;
    let Some(goal) = goal else {
        return Err(err(source, Span { line: 1, col: 1 }, "the problem has no `:goal`"));
    };
    let mut scope = VarScope::new(Vec::new());
    let formula = parse_formula(goal, &ctx, &mut scope)?;
    Ok(Problem {
        name: name.to_string(),
        domain_name,
        objects,
        init: AbstractState::from_atoms(init),
        goal: Goal { vars: scope.decls, formula },
        function_values,
        metric,
    })
}

/// `:init`: the true atoms (primitive only) and the values of the cost functions.
fn read_init(items: &[SExpr], domain: &Domain, ctx: &ParseCtx<'_>) -> Result<InitValues, SyntaxError> {
    let source = ctx.source;
    let mut init = Vec::with_capacity(items.len());
    let mut function_values = BTreeMap::new();
    for a in items {
        if a.head() == Some("=") {
            let parts = a.as_list().unwrap_or_default();
            if parts.len() != 3 {
                return Err(err(source, a.span(), "expected `(= (f o ...) N)`"));
            }
            let value = cost_number(&parts[2], source)?;
            if is_total_cost(&parts[1]) {
                continue; // total-cost starts at 0 whatever is written
            }
            let (f, args) = function_term(&parts[1], &domain.functions, source)?;
            let mut objs: Vec<ObjectId> = Vec::with_capacity(args.len());
            for o in args {
                let name = o.as_atom().unwrap_or_default();
                let id =
                    ctx.constants.get(name).ok_or_else(|| err(source, o.span(), format!("unknown object `{name}`")))?;
                objs.push(id);
            }
            if function_values.insert((f, objs), value).is_some() {
                return Err(err(source, a.span(), "this function value is given twice"));
            }
            continue;
        }
        if a.head() == Some("not") {
            return Err(err(
                source,
                a.span(),
                "`:init` lists true atoms only (the closed-world assumption makes the rest false)",
            ));
        }
        let atom = parse_ground_atom(a, ctx)?;
        if domain.predicates.pred(atom.pred).kind == PredicateKind::Derived {
            return Err(err(
                source,
                a.span(),
                format!("derived predicate `{}` cannot appear in `:init`", domain.predicates.name(atom.pred)),
            ));
        }
        init.push(atom);
    }
    Ok((init, function_values))
}
