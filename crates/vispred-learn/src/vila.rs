//! Reading a ViLa plan: the lines after `Plan:` in a model's reply, each `Skill(obj:type, ...)`
//! with objects named by their `id_name` (as labelled on the image). Anything that does not
//! name a real skill and real objects of the right types makes the whole plan invalid, as in
//! the paper's baseline; the error says which line and why.

use std::sync::Arc;
use std::time::Instant;

use vispred_core::{Environment, Episode, GroundSkill, SkillSpec, State, Task};
use vispred_perception::vlm::{Message, Part, Request, VILA_PROMPT, VlmClient, images, template};

use crate::error::LearnError;
use crate::eval::{EvalReport, TaskRecord, record, summarize};
use crate::execute::{PlanAttempt, TaskOutcome, execute_skills, goal_in_model_names};

/// Why a reply is not a ViLa plan.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PlanReplyError {
    #[error("the reply has no `Plan:` line")]
    NoPlanLine,
    #[error("the plan after `Plan:` is empty")]
    Empty,
    /// A line that does not name a skill and objects of the right types (`reason` says how).
    #[error("plan line {line} `{text}`: {reason}")]
    Line { line: usize, text: String, reason: String },
}

/// The plan in `reply`, or why it is not one.
pub fn parse_vila_plan(reply: &str, skills: &[SkillSpec], state: &State) -> Result<Vec<GroundSkill>, PlanReplyError> {
    let lines: Vec<&str> = reply.lines().collect();
    let start = lines
        .iter()
        .rposition(|l| l.trim().trim_matches(['*', '#', ' ']).eq_ignore_ascii_case("plan:"))
        .ok_or(PlanReplyError::NoPlanLine)?;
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
        let step = parse_step(line, skills, state);
        plan.push(step.map_err(|reason| PlanReplyError::Line { line: i + 1, text: raw.trim().to_string(), reason })?);
    }
    if plan.is_empty() {
        return Err(PlanReplyError::Empty);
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
            .find(|(_, o)| o.name.eq_ignore_ascii_case(obj_name))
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

/// The ViLa request for a task's (rendered) initial state: objects by `id_name`, the type
/// hierarchy, the skills, the goal, and the labelled image.
pub fn vila_request(env: &dyn Environment, state: &State, task: &Task) -> Result<Request, LearnError> {
    let obs = state.observation.as_ref().ok_or(LearnError::NoImage)?;
    let types = &state.types;
    let objects: Vec<String> = state.objects.iter().map(|(_, o)| format!("{}:{}", o.name, types.name(o.ty))).collect();
    let type_lines: Vec<String> = types
        .ids()
        .skip(1)
        .map(|t| format!("{} - {}", types.name(t), types.ty(t).parent.map_or("object", |p| types.name(p))))
        .collect();
    let skills: Vec<String> = env
        .skills()
        .iter()
        .map(|s| format!("{}({})", s.name, s.params.iter().map(|&p| types.name(p)).collect::<Vec<_>>().join(", ")))
        .collect();
    let goal = goal_in_model_names(env, task, state);
    let text = template::render(
        VILA_PROMPT,
        &[
            ("objects", &objects.join("\n")),
            ("types", &type_lines.join("\n")),
            ("skills", &skills.join("\n")),
            ("goal", &goal.join("\n")),
        ],
    )?;
    let img = images::crop(obs, None)?;
    let png = images::png(&img)?;
    Ok(Request {
        messages: vec![Message::user(vec![Part::Png(Arc::new(png)), Part::Text(text)])],
        temperature: 0.0,
        max_tokens: 2048,
        seed: Some(0),
    })
}

/// ViLa on one task: one zero-shot plan from the VLM, executed open loop. An unreadable plan
/// is a failed plan, as in the paper's baseline.
pub fn run_vila_task(env: &dyn Environment, task: &Task, client: &VlmClient) -> TaskOutcome {
    let t0 = Instant::now();
    let mut out = TaskOutcome::default();
    if let Err(e) = vila_attempt(env, task, client, &mut out) {
        out.error = Some(vispred_core::error::chain(&e));
    }
    out.time_s = t0.elapsed().as_secs_f64();
    out
}

fn vila_attempt(
    env: &dyn Environment,
    task: &Task,
    client: &VlmClient,
    out: &mut TaskOutcome,
) -> Result<(), LearnError> {
    let mut episode = Episode::new(env, &task.init, true)?;
    let request = vila_request(env, episode.state(), task)?;
    let reply = client.complete(&request)?;
    out.plans_tried = 1;
    let plan = match parse_vila_plan(&reply.text, env.skills(), episode.state()) {
        Ok(p) => p,
        Err(why) => {
            out.attempts.push(PlanAttempt {
                skills: Vec::new(),
                failed_at: Some(0),
                failure: Some(why.to_string()),
                reached_goal: false,
            });
            return Ok(());
        }
    };
    let mut attempt = execute_skills(&mut episode, plan, &mut out.skills_executed)?;
    if attempt.failed_at.is_none() && env.goal_holds(episode.state(), &task.goal) {
        attempt.reached_goal = true;
        out.solved = true;
    }
    out.attempts.push(attempt);
    Ok(())
}

/// ViLa over a task set.
pub fn evaluate_vila(
    env: &dyn Environment,
    tasks: &[Task],
    solvable: &[bool],
    client: &VlmClient,
    mut progress: impl FnMut(usize, &TaskRecord),
) -> EvalReport {
    let mut records = Vec::with_capacity(tasks.len());
    for (i, task) in tasks.iter().enumerate() {
        let out = run_vila_task(env, task, client);
        let rec = record(i, &out, solvable.get(i).copied().unwrap_or(true));
        progress(i, &rec);
        records.push(rec);
    }
    summarize(records, 1)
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
        let reply = "The red block is on the table.\nPlan:\nPick(robby:robot, block0:block)\nStack(robby:robot, block1:block)[0.5]\n";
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
            ("Plan:\nFly(robby:robot)", "unknown skill `Fly`"),
            ("Plan:\nPick(robby:robot)", "takes 2 argument(s), got 1"),
            ("Plan:\nPick(robby:robot, block9:block)", "no object `block9`"),
            ("Plan:\nPick(robby:block, block0:block)", "`robby` is a robot, not a block"),
            ("Plan:\nPick(block0:block, robby:robot)", "argument 1 of `Pick` must be a robot"),
            ("Plan:\nPick(robby, robby)", "must be a block"),
        ];
        for (reply, want) in cases {
            let e = parse_vila_plan(reply, &skills, &state).unwrap_err();
            assert!(e.to_string().contains(want), "{reply}: {e}");
        }
    }
}
