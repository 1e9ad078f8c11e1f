//! Reading a ViLa plan: the lines after `Plan:` in a model's reply, each `Skill(obj:type, ...)`
//! with objects named by their `id_name` (as labelled on the image). Anything that does not
//! name a real skill and real objects of the right types makes the whole plan invalid, as in
//! the paper's baseline; the error says which line and why.

use vispred_core::{GroundSkill, SkillSpec, State};

/// The plan in `reply`, or why it is not one.
pub fn parse_vila_plan(reply: &str, skills: &[SkillSpec], state: &State) -> Result<Vec<GroundSkill>, String> {
    let lines: Vec<&str> = reply.lines().collect();
    let start = lines
        .iter()
        .rposition(|l| l.trim().trim_matches(['*', '#', ' ']).eq_ignore_ascii_case("plan:"))
        .ok_or_else(|| "the reply has no `Plan:` line".to_string())?;
    let mut plan = Vec::new();
    for (i, raw) in lines.iter().enumerate().skip(start + 1) {
        let line = raw.trim().trim_matches('`');
        if line.is_empty() {
            continue;
        }
        // Tolerate list markers and numbering; the content itself is checked strictly.
        let line = line.trim_start_matches(['-', '*', ' ']);
        let line = match line.split_once(['.', ')']) {
            Some((n, rest)) if !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) => rest.trim(),
            _ => line,
        };
        plan.push(parse_step(line, skills, state).map_err(|e| format!("plan line {} `{}`: {e}", i + 1, raw.trim()))?);
    }
    if plan.is_empty() {
        return Err("the plan after `Plan:` is empty".into());
    }
    Ok(plan)
}

fn parse_step(line: &str, skills: &[SkillSpec], state: &State) -> Result<GroundSkill, String> {
    let open = line.find('(').ok_or("expected `Skill(object:type, ...)`")?;
    let close = line.rfind(')').filter(|&c| c > open).ok_or("missing `)`")?;
    let name = line[..open].trim();
    let spec = skills.iter().find(|s| s.name.eq_ignore_ascii_case(name)).ok_or_else(|| {
        format!(
            "unknown skill `{name}` (skills: {})",
            skills.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", ")
        )
    })?;
    let inner = line[open + 1..close].trim();
    let args: Vec<&str> = if inner.is_empty() { Vec::new() } else { inner.split(',').map(str::trim).collect() };
    if args.len() != spec.params.len() {
        return Err(format!("`{}` takes {} argument(s), got {}", spec.name, spec.params.len(), args.len()));
    }
    let mut objs = Vec::with_capacity(args.len());
    for (k, arg) in args.iter().enumerate() {
        let (obj_name, ty_name) = match arg.split_once(':') {
            Some((o, t)) => (o.trim(), Some(t.trim())),
            None => (*arg, None),
        };
        let (id, obj) = state
            .objects
            .iter()
            .find(|(_, o)| o.id_name(&state.types).eq_ignore_ascii_case(obj_name))
            .ok_or_else(|| format!("no object `{obj_name}` in the scene"))?;
        if let Some(t) = ty_name.filter(|t| !state.types.name(obj.ty).eq_ignore_ascii_case(t)) {
            return Err(format!("`{obj_name}` is a {}, not a {t}", state.types.name(obj.ty)));
        }
        if !state.types.is_subtype(obj.ty, spec.params[k]) {
            return Err(format!(
                "argument {} of `{}` must be a {}, `{obj_name}` is a {}",
                k + 1,
                spec.name,
                state.types.name(spec.params[k]),
                state.types.name(obj.ty)
            ));
        }
        objs.push(id);
    }
    Ok(GroundSkill { name: spec.name.clone(), args: objs })
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use vispred_core::{Objects, State, TypeTable};

    use super::*;

    fn world() -> (Vec<SkillSpec>, State) {
        let mut types = TypeTable::new();
        let robot = types.add("robot", None).unwrap();
        let block = types.add("block", None).unwrap();
        let mut objects = Objects::new();
        objects.add("robby", robot, 1).unwrap();
        objects.add("block0", block, 3).unwrap();
        objects.add("block1", block, 4).unwrap();
        let skills = vec![
            SkillSpec { name: "Pick".into(), params: vec![robot, block] },
            SkillSpec { name: "Stack".into(), params: vec![robot, block] },
        ];
        (skills, State::zeros(Arc::new(types), Arc::new(objects)))
    }

    #[test]
    fn reads_the_lines_after_plan() {
        let (skills, state) = world();
        let reply = "The red block is on the table.\nPlan:\nPick(robot1:robot, block3:block)\nStack(robot1:robot, block4:block)[0.5]\n";
        let plan = parse_vila_plan(reply, &skills, &state).unwrap();
        assert_eq!(plan.len(), 2);
        assert_eq!(plan[0].name, "Pick");
        assert_eq!(plan[1].args, vec![vispred_core::ObjectId(0), vispred_core::ObjectId(2)]);
    }

    #[test]
    fn invalid_plans_say_why() {
        let (skills, state) = world();
        let cases = [
            ("no plan here", "no `Plan:` line"),
            ("Plan:\n", "empty"),
            ("Plan:\nFly(robot1:robot)", "unknown skill `Fly`"),
            ("Plan:\nPick(robot1:robot)", "takes 2 argument(s), got 1"),
            ("Plan:\nPick(robot1:robot, block9:block)", "no object `block9`"),
            ("Plan:\nPick(robot1:block, block3:block)", "`robot1` is a robot, not a block"),
            ("Plan:\nPick(block3:block, robot1:robot)", "argument 1 of `Pick` must be a robot"),
            ("Plan:\nPick(robot1, robot1)", "must be a block"),
        ];
        for (reply, want) in cases {
            let e = parse_vila_plan(reply, &skills, &state).unwrap_err();
            assert!(e.contains(want), "{reply}: {e}");
        }
    }
}
