//! Between the wire's names and vispred's tables: what `describe` declares, tasks' objects,
//! states' features, atoms and visual questions. Every check names the field it refuses
//! (`types[2].parent`, `tasks[0].state.features.block0.x`).

use std::sync::Arc;

use vispred_core::{
    Colour, Feature, GroundAtom, ObjectId, Objects, Predicate, PredicateKind, PredicateTable, Property, Relation,
    SkillSpec, State, TypeId, TypeTable, VisualQuery,
};

use crate::wire::{self, PROTOCOL_VERSION};

/// A field's path and what is wrong with it.
pub type Bad = (String, String);

/// What `describe` declared, as vispred's tables.
#[derive(Clone, Debug)]
pub struct Declared {
    pub name: String,
    pub types: Arc<TypeTable>,
    pub skills: Vec<SkillSpec>,
    pub goal_preds: PredicateTable,
    pub initial_model: Option<String>,
    pub max_skill_calls: Option<usize>,
    pub num_tasks: Option<wire::NumTasks>,
    pub perceive: bool,
}

/// A name that enters PDDL and Starlark (types, objects, predicates): vispred's identifier
/// rule, reserved words of both languages refused.
fn name_ok(field: String, name: &str) -> Result<(), Bad> {
    vispred_core::name::check_name(name)
        .map_err(|e| (field, format!("`{}`: {e}", vispred_core::text::for_message(name, 80))))
}

/// A name that stays a name (the world's, skills', features'): the identifier rule's
/// characters and length, any word.
fn plain_name_ok(field: String, name: &str) -> Result<(), Bad> {
    let ok = name.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && name.chars().count() <= vispred_core::name::MAX_NAME_LEN
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    match ok {
        true => Ok(()),
        false => Err((
            field,
            format!(
                "`{}`: a name is an ASCII letter, then letters, digits, `_` or `-`, at most {} characters",
                vispred_core::text::for_message(name, 80),
                vispred_core::name::MAX_NAME_LEN
            ),
        )),
    }
}

pub fn declared(d: &wire::Describe) -> Result<Declared, Bad> {
    if d.protocol != PROTOCOL_VERSION {
        return Err((
            "protocol".into(),
            format!("version {} is not the {PROTOCOL_VERSION} vispred speaks", d.protocol),
        ));
    }
    plain_name_ok("name".into(), &d.name)?;
    if d.max_skill_calls == Some(0) {
        return Err(("max_skill_calls".into(), "must be at least 1 (null: no cap)".into()));
    }
    let mut types = TypeTable::new();
    for (i, t) in d.types.iter().enumerate() {
        name_ok(format!("types[{i}].name"), &t.name)?;
        let parent = match &t.parent {
            None => None,
            Some(p) => Some(types.get(p).ok_or_else(|| {
                (format!("types[{i}].parent"), format!("`{p}` is not a type declared before `{}`", t.name))
            })?),
        };
        let mut features = Vec::new();
        for (j, f) in t.features.iter().enumerate() {
            plain_name_ok(format!("types[{i}].features[{j}].name"), &f.name)?;
            if features.iter().any(|g: &Feature| g.name.eq_ignore_ascii_case(&f.name)) {
                return Err((format!("types[{i}].features[{j}].name"), format!("`{}` is declared twice", f.name)));
            }
            features.push(if f.visible { Feature::visible(&f.name) } else { Feature::hidden(&f.name) });
        }
        types.add_with_features(&t.name, parent, features).map_err(|e| (format!("types[{i}].name"), e.to_string()))?;
    }
    let type_of =
        |field: String, name: &str| types.get(name).ok_or_else(|| (field, format!("`{name}` is not a declared type")));
    let mut skills = Vec::new();
    for (i, s) in d.skills.iter().enumerate() {
        plain_name_ok(format!("skills[{i}].name"), &s.name)?;
        if skills.iter().any(|k: &SkillSpec| k.name.eq_ignore_ascii_case(&s.name)) {
            return Err((format!("skills[{i}].name"), format!("`{}` is declared twice", s.name)));
        }
        let params = s
            .params
            .iter()
            .enumerate()
            .map(|(j, p)| type_of(format!("skills[{i}].params[{j}]"), p))
            .collect::<Result<_, _>>()?;
        skills.push(SkillSpec { name: s.name.clone(), params });
    }
    let mut goal_preds = PredicateTable::new();
    for (i, p) in d.goal_predicates.iter().enumerate() {
        name_ok(format!("goal_predicates[{i}].name"), &p.name)?;
        let params: Vec<TypeId> = p
            .params
            .iter()
            .enumerate()
            .map(|(j, t)| type_of(format!("goal_predicates[{i}].params[{j}]"), t))
            .collect::<Result<_, _>>()?;
        let param_names = (0..params.len()).map(|j| format!("?x{j}")).collect();
        goal_preds
            .add(Predicate { name: p.name.clone(), params, param_names, kind: PredicateKind::Primitive })
            .map_err(|e| (format!("goal_predicates[{i}].name"), e.to_string()))?;
    }
    Ok(Declared {
        name: d.name.clone(),
        types: Arc::new(types),
        skills,
        goal_preds,
        initial_model: d.initial_model.clone(),
        max_skill_calls: d.max_skill_calls,
        num_tasks: d.num_tasks,
        perceive: d.perceive,
    })
}

/// A task's objects.
pub fn objects(d: &Declared, list: &[wire::ObjectW], at: &str) -> Result<Arc<Objects>, Bad> {
    // Masks name objects by 1 + their position in 16 bits.
    if list.len() >= usize::from(u16::MAX) {
        return Err((
            format!("{at}.objects"),
            format!("{} objects: at most {} are supported", list.len(), u16::MAX - 1),
        ));
    }
    let mut ids = std::collections::HashSet::new();
    let mut objects = Objects::new();
    for (i, o) in list.iter().enumerate() {
        name_ok(format!("{at}.objects[{i}].name"), &o.name)?;
        let ty = d
            .types
            .get(&o.ty)
            .ok_or_else(|| (format!("{at}.objects[{i}].type"), format!("`{}` is not a declared type", o.ty)))?;
        let id = o.id.unwrap_or(i as u32);
        if !ids.insert(id) {
            return Err((format!("{at}.objects[{i}].id"), format!("id {id} is given to another object of the task")));
        }
        objects.add(&o.name, ty, id).map_err(|e| (format!("{at}.objects[{i}].name"), e.to_string()))?;
    }
    Ok(Arc::new(objects))
}

/// A state over `objects`: every visible feature from `w`, hidden ones 0.
/// The longest handle a state may have (docs/env-protocol.md §2).
pub const MAX_HANDLE: usize = 4 << 20;

pub fn state(d: &Declared, objects: &Arc<Objects>, w: &wire::StateW, at: &str) -> Result<State, Bad> {
    if w.handle.len() > MAX_HANDLE {
        return Err((format!("{at}.handle"), format!("{} bytes: at most {MAX_HANDLE}", w.handle.len())));
    }
    if let Some(f) = &w.fingerprint
        && !(1..=128).contains(&f.chars().count())
    {
        return Err((format!("{at}.fingerprint"), "1 to 128 characters".into()));
    }
    if let Some(name) = w.features.keys().find(|n| objects.get(n).is_none()) {
        return Err((format!("{at}.features.{name}"), "no such object in the task".into()));
    }
    let mut values = Vec::with_capacity(objects.len());
    for (_, o) in objects.iter() {
        let feats = &d.types.ty(o.ty).features;
        let given = w.features.iter().find(|(k, _)| k.eq_ignore_ascii_case(&o.name)).map(|(_, v)| v);
        let mut row = Vec::with_capacity(feats.len());
        for f in feats {
            let v = given.and_then(|g| g.iter().find(|(k, _)| k.eq_ignore_ascii_case(&f.name)).map(|(_, v)| *v));
            row.push(match (f.visible, v) {
                (false, _) => 0.0,
                (true, Some(v)) if v.is_finite() => v,
                (true, Some(v)) => {
                    return Err((format!("{at}.features.{}.{}", o.name, f.name), format!("{v} is not finite")));
                }
                (true, None) => {
                    return Err((
                        format!("{at}.features.{}.{}", o.name, f.name),
                        "a visible feature is missing".into(),
                    ));
                }
            });
        }
        values.push(row);
    }
    State::from_values(d.types.clone(), objects.clone(), values).map_err(|e| (at.to_string(), e.to_string()))
}

/// Atoms over `preds` and `objects`, arity and argument types checked.
pub fn atoms(
    preds: &PredicateTable,
    types: &TypeTable,
    objects: &Objects,
    list: &[wire::AtomW],
    at: &str,
) -> Result<Vec<GroundAtom>, Bad> {
    let mut out = Vec::with_capacity(list.len());
    for (i, a) in list.iter().enumerate() {
        let pred = preds.get(&a.predicate).ok_or_else(|| {
            (format!("{at}[{i}].predicate"), format!("`{}` is not one of these predicates", a.predicate))
        })?;
        let p = preds.pred(pred);
        if p.arity() != a.args.len() {
            return Err((
                format!("{at}[{i}].args"),
                format!("{} takes {} arguments, not {}", p.name, p.arity(), a.args.len()),
            ));
        }
        let mut args = Vec::with_capacity(a.args.len());
        for (j, (name, &want)) in a.args.iter().zip(&p.params).enumerate() {
            let id = objects
                .get(name)
                .ok_or_else(|| (format!("{at}[{i}].args[{j}]"), format!("`{name}` is no object of the task")))?;
            if !types.is_subtype(objects.object(id).ty, want) {
                return Err((format!("{at}[{i}].args[{j}]"), format!("`{name}` is not a {}", types.name(want))));
            }
            args.push(id);
        }
        out.push(GroundAtom::new(pred, &args));
    }
    Ok(out)
}

/// Atoms as the wire writes them.
pub fn atoms_out(preds: &PredicateTable, state: &State, atoms: &[GroundAtom]) -> Vec<wire::AtomW> {
    atoms
        .iter()
        .map(|a| wire::AtomW {
            predicate: preds.name(a.pred).to_string(),
            args: a.args.iter().map(|o| state.objects.object(o).name.clone()).collect(),
        })
        .collect()
}

/// A visual question as the wire writes it (before negation: the judge is asked the truth).
pub fn question(q: &VisualQuery, state: &State) -> wire::QuestionW {
    let name = |o: ObjectId| state.objects.object(o).name.clone();
    match *q {
        VisualQuery::Relation { rel, a, b, .. } => wire::QuestionW {
            relation: Some(rel.key().into()),
            property: None,
            colour: None,
            args: vec![name(a), name(b)],
        },
        VisualQuery::Property { prop, a, .. } => wire::QuestionW {
            relation: None,
            property: Some(prop.key().into()),
            colour: match prop {
                Property::Colour(c) => Some(c.name().into()),
                _ => None,
            },
            args: vec![name(a)],
        },
    }
}

/// A question read back (the server's side), with the field that is wrong when it is not one.
pub fn question_in(q: &wire::QuestionW, state: &State, at: &str) -> Result<VisualQuery, Bad> {
    let obj = |j: usize| -> Result<ObjectId, Bad> {
        let name = q.args.get(j).ok_or_else(|| (format!("{at}.args"), format!("argument {} is missing", j + 1)))?;
        state.objects.get(name).ok_or_else(|| (format!("{at}.args[{j}]"), format!("`{name}` is no object of the task")))
    };
    let arity = |n: usize| {
        if q.args.len() == n {
            Ok(())
        } else {
            Err((format!("{at}.args"), format!("takes {n} arguments, not {}", q.args.len())))
        }
    };
    match (&q.relation, &q.property) {
        (Some(r), None) => {
            let rel = Relation::ALL
                .into_iter()
                .find(|x| x.key() == r)
                .ok_or_else(|| (format!("{at}.relation"), format!("`{r}` is not a relation of the vocabulary")))?;
            arity(2)?;
            Ok(VisualQuery::Relation { rel, a: obj(0)?, b: obj(1)?, negated: false })
        }
        (None, Some(p)) => {
            let prop = if p == "colour" {
                let c =
                    q.colour.as_deref().ok_or_else(|| (format!("{at}.colour"), "the colour is missing".to_string()))?;
                let colour = Colour::ALL
                    .into_iter()
                    .find(|x| x.name() == c)
                    .ok_or_else(|| (format!("{at}.colour"), format!("`{c}` is not a colour of the vocabulary")))?;
                Property::Colour(colour)
            } else {
                Property::all()
                    .into_iter()
                    .find(|x| x.key() == p && !matches!(x, Property::Colour(_)))
                    .ok_or_else(|| (format!("{at}.property"), format!("`{p}` is not a property of the vocabulary")))?
            };
            arity(1)?;
            Ok(VisualQuery::Property { prop, a: obj(0)?, negated: false })
        }
        _ => Err((at.to_string(), "a question has exactly one of `relation` and `property`".into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn describe() -> wire::Describe {
        serde_json::from_value(serde_json::json!({
            "protocol": 1, "name": "jars",
            "types": [
                {"name": "robot", "parent": null, "features": [{"name": "x", "visible": true}]},
                {"name": "jar", "features": [{"name": "x", "visible": true}, {"name": "closed", "visible": false}]}
            ],
            "skills": [{"name": "Open", "params": ["robot", "jar"]}],
            "goal_predicates": [{"name": "IsOpen", "params": ["jar"]}]
        }))
        .unwrap()
    }

    #[test]
    fn what_describe_declares_is_checked_field_by_field() {
        let d = declared(&describe()).unwrap();
        assert_eq!(d.skills[0].params.len(), 2);
        assert!(!d.types.ty(d.types.get("jar").unwrap()).features[1].visible);
        let mut bad = describe();
        bad.types[1].parent = Some("bottle".into());
        assert_eq!(declared(&bad).unwrap_err().0, "types[1].parent");
        let mut bad = describe();
        bad.skills[0].params[1] = "lid".into();
        assert_eq!(declared(&bad).unwrap_err().0, "skills[0].params[1]");
        let mut bad = describe();
        bad.protocol = 2;
        assert_eq!(declared(&bad).unwrap_err().0, "protocol");
        let mut bad = describe();
        bad.name = "two words".into();
        assert_eq!(declared(&bad).unwrap_err().0, "name");
    }

    #[test]
    fn states_take_visible_features_and_zero_hidden_ones() {
        let d = declared(&describe()).unwrap();
        let objs = vec![
            wire::ObjectW { name: "robby".into(), ty: "robot".into(), id: None },
            wire::ObjectW { name: "jar0".into(), ty: "jar".into(), id: Some(9) },
        ];
        let objects = objects(&d, &objs, "tasks[0]").unwrap();
        let w: wire::StateW = serde_json::from_value(serde_json::json!({
            "handle": "h", "features": {"robby": {"x": 1.5}, "jar0": {"x": 2.0, "closed": 1.0}}
        }))
        .unwrap();
        let s = state(&d, &objects, &w, "tasks[0].state").unwrap();
        assert_eq!(s.values(ObjectId(1)), &[2.0, 0.0], "the hidden feature is zeroed whatever was sent");
        assert_eq!(s.objects.object(ObjectId(1)).id, 9);
        let mut missing = w.clone();
        missing.features.get_mut("robby").unwrap().clear();
        assert_eq!(state(&d, &objects, &missing, "tasks[0].state").unwrap_err().0, "tasks[0].state.features.robby.x");
        let mut stranger = w;
        stranger.features.insert("ghost".into(), Default::default());
        assert_eq!(state(&d, &objects, &stranger, "s").unwrap_err().0, "s.features.ghost");
    }

    #[test]
    fn questions_round_trip_and_nonsense_is_refused() {
        let d = declared(&describe()).unwrap();
        let objs = vec![
            wire::ObjectW { name: "robby".into(), ty: "robot".into(), id: None },
            wire::ObjectW { name: "jar0".into(), ty: "jar".into(), id: None },
        ];
        let objects = objects(&d, &objs, "t").unwrap();
        let s = State::zeros(d.types.clone(), objects);
        for q in [
            VisualQuery::Relation { rel: Relation::Holding, a: ObjectId(0), b: ObjectId(1), negated: false },
            VisualQuery::Property { prop: Property::Colour(Colour::Orange), a: ObjectId(1), negated: false },
            VisualQuery::Property { prop: Property::Open, a: ObjectId(1), negated: false },
        ] {
            assert_eq!(question_in(&question(&q, &s), &s, "q").unwrap(), q);
        }
        let odd = wire::QuestionW { relation: Some("hugging".into()), property: None, colour: None, args: vec![] };
        assert_eq!(question_in(&odd, &s, "questions[0]").unwrap_err().0, "questions[0].relation");
        let both = wire::QuestionW {
            relation: Some("holding".into()),
            property: Some("open".into()),
            colour: None,
            args: vec![],
        };
        assert!(question_in(&both, &s, "q").is_err());
    }
}
