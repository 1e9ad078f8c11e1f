//! The protocol's server side: any [`Environment`] (with the judge and ground truth a
//! simulator has) answering requests read from a stream. `vispred envs serve ENV` runs a
//! built-in world through it, which makes it the reference implementation of
//! docs/env-protocol.md and, through the client, its regression test.
//!
//! States travel as handles that hold the whole true state (objects and every feature), so
//! any handle stays valid across restarts; their fingerprint is the true state's, as the
//! in-process learner view uses, so simulated perception draws the same misjudgements
//! through the protocol as in process.

use std::collections::BTreeMap;
use std::io::{self, BufRead, Write};
use std::sync::Arc;

use base64::Engine as _;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use vispred_core::{
    Environment, GroundSkill, Judge, ObjectId, Objects, PredicateTable, SkillOutcome, Split, State, Task,
};

use crate::convert;
use crate::wire::{self, PROTOCOL_VERSION, code};

/// What a served world offers beyond the [`Environment`] trait.
pub trait Served {
    /// The simulator itself (true states, hidden features included), not a learner's view.
    fn env(&self) -> &dyn Environment;
    /// The judge of the visual vocabulary, if `perceive` is offered.
    fn judge(&self) -> Option<&dyn Judge>;
    /// The given predicates with their parameter types (those of the initial model).
    fn given(&self) -> &PredicateTable;
    /// Whether `task` has a solution at all.
    fn solvable(&self, task: &Task) -> bool;
    /// How far down `object`'s label is moved (the protocol's `label_offsets`).
    fn label_offset(&self, state: &State, object: ObjectId) -> i32;
    /// The render of `state` before labelling (the client labels it); the default takes the
    /// environment's render and drops its labelled copy.
    fn frame(&self, state: &State) -> Result<vispred_marks::Frame, vispred_core::EnvError> {
        let o = self.env().render(state)?;
        Ok(vispred_marks::Frame { width: o.width, height: o.height, rgb: o.rgb, mask: o.mask, coverage: o.coverage })
    }
}

/// Builds the served world from `describe`'s settings; an error names the setting.
pub type Maker<'a> = dyn FnMut(&BTreeMap<String, String>) -> Result<Box<dyn Served>, Refusal> + 'a;

/// An error response: code, message and the offending field.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Refusal {
    pub code: i64,
    pub message: String,
    pub field: Option<String>,
}

impl Refusal {
    pub fn params(field: impl Into<String>, message: impl Into<String>) -> Self {
        Refusal { code: code::INVALID_PARAMS, message: message.into(), field: Some(field.into()) }
    }

    fn internal(message: impl Into<String>) -> Self {
        Refusal { code: code::INTERNAL, message: message.into(), field: None }
    }
}

/// Answers requests from `input` until it ends.
pub fn serve(make: &mut Maker<'_>, input: impl BufRead, mut output: impl Write) -> io::Result<()> {
    let mut world: Option<Box<dyn Served>> = None;
    for line in input.lines() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let (id, outcome) = match serde_json::from_str::<Value>(&line) {
            Err(e) => (Value::Null, Err(Refusal { code: code::PARSE, message: format!("not JSON: {e}"), field: None })),
            Ok(request) => {
                let id = request.get("id").cloned().unwrap_or(Value::Null);
                (id, answer(make, &mut world, &request))
            }
        };
        let response = match outcome {
            Ok(result) => json!({"jsonrpc": "2.0", "id": id, "result": result}),
            Err(r) => {
                let data = r.field.map(|f| json!({"field": f}));
                json!({"jsonrpc": "2.0", "id": id, "error": {"code": r.code, "message": r.message, "data": data}})
            }
        };
        writeln!(output, "{response}")?;
        output.flush()?;
    }
    Ok(())
}

fn answer(make: &mut Maker<'_>, world: &mut Option<Box<dyn Served>>, request: &Value) -> Result<Value, Refusal> {
    let invalid = |m: &str| Refusal { code: code::INVALID_REQUEST, message: m.into(), field: None };
    if request.get("jsonrpc").and_then(Value::as_str) != Some("2.0") {
        return Err(invalid("not a JSON-RPC 2.0 request (\"jsonrpc\": \"2.0\" is missing)"));
    }
    if !request.get("id").is_some_and(Value::is_u64) {
        return Err(invalid("the request's id must be a non-negative integer"));
    }
    let method = request.get("method").and_then(Value::as_str).ok_or_else(|| invalid("the method is missing"))?;
    let params = request.get("params").cloned().unwrap_or(json!({}));
    if method == "describe" {
        let p: DescribeParams = params_of(params)?;
        if p.protocol != PROTOCOL_VERSION {
            return Err(Refusal {
                code: code::VERSION,
                message: format!("this environment speaks protocol {PROTOCOL_VERSION}, not {}", p.protocol),
                field: Some("protocol".into()),
            });
        }
        let w = make(&p.settings)?;
        let d = describe(w.as_ref());
        *world = Some(w);
        return serde_json::to_value(d).map_err(|e| Refusal::internal(e.to_string()));
    }
    let Some(w) = world.as_deref() else {
        return Err(Refusal::internal("`describe` must come first"));
    };
    let to_json = |v: Result<Value, serde_json::Error>| v.map_err(|e| Refusal::internal(e.to_string()));
    match method {
        "tasks" => to_json(serde_json::to_value(tasks(w, params_of(params)?)?)),
        "execute" => to_json(serde_json::to_value(execute(w, params_of(params)?)?)),
        "render" => to_json(serde_json::to_value(render(w, params_of(params)?)?)),
        "goal_holds" => {
            let p: GoalParams = params_of(params)?;
            let state = restore(w.env(), &p.state)?;
            let goal = atoms_in(w.env().goal_predicates(), &state, &p.goal, "goal")?;
            Ok(json!({"holds": w.env().goal_holds(&state, &goal)}))
        }
        "classify_given" => to_json(serde_json::to_value(classify(w, params_of(params)?)?)),
        "perceive" => to_json(serde_json::to_value(perceive(w, params_of(params)?)?)),
        other => Err(Refusal { code: code::NO_METHOD, message: format!("no method `{other}`"), field: None }),
    }
}

#[derive(Deserialize)]
struct DescribeParams {
    protocol: u32,
    #[serde(default)]
    settings: BTreeMap<String, String>,
}

#[derive(Deserialize)]
struct TasksParams {
    split: String,
    n: usize,
    seed: u64,
}

#[derive(Deserialize)]
struct StateParams {
    state: String,
}

#[derive(Deserialize)]
struct ExecuteParams {
    state: String,
    skill: wire::SkillW,
}

#[derive(Deserialize)]
struct GoalParams {
    state: String,
    goal: Vec<wire::AtomW>,
}

#[derive(Deserialize)]
struct ClassifyParams {
    state: String,
    predicates: Vec<String>,
}

#[derive(Deserialize)]
struct PerceiveParams {
    state: String,
    questions: Vec<wire::QuestionW>,
}

fn params_of<T: DeserializeOwned>(v: Value) -> Result<T, Refusal> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        let message = e.into_inner().to_string();
        Refusal::params(field_of(&path, &message), message)
    })
}

/// The field a deserialisation error is about: its path, or for a missing field (whose path
/// is its parent's) the parent's path and the field's name.
pub(crate) fn field_of(path: &str, message: &str) -> String {
    let missing = message.strip_prefix("missing field `").and_then(|m| m.split('`').next());
    match (path, missing) {
        (".", Some(name)) => name.to_string(),
        (".", None) => "params".to_string(),
        (p, Some(name)) => format!("{p}.{name}"),
        (p, None) => p.to_string(),
    }
}

/// What `describe` says of a served world.
pub fn describe(w: &dyn Served) -> wire::Describe {
    let env = w.env();
    let types = env.types();
    let types_w = types
        .ids()
        .skip(1)
        .map(|t| {
            let ty = types.ty(t);
            wire::TypeW {
                name: ty.name.clone(),
                parent: ty.parent.filter(|&p| p != vispred_core::TypeId::OBJECT).map(|p| types.name(p).to_string()),
                features: ty
                    .features
                    .iter()
                    .map(|f| wire::FeatureW { name: f.name.clone(), visible: f.visible })
                    .collect(),
            }
        })
        .collect();
    let sig = |name: &str, params: &[vispred_core::TypeId]| wire::Signature {
        name: name.to_string(),
        params: params.iter().map(|&t| types.name(t).to_string()).collect(),
    };
    let d = env.describe();
    wire::Describe {
        protocol: PROTOCOL_VERSION,
        name: env.name().to_string(),
        summary: d.summary,
        types: types_w,
        skills: env.skills().iter().map(|s| sig(&s.name, &s.params)).collect(),
        goal_predicates: env.goal_predicates().iter().map(|(_, p)| sig(&p.name, &p.params)).collect(),
        initial_model: env.initial_model().map(str::to_string),
        // The wire's keys are the world's own, without vispred's `env.` prefix.
        settings: d
            .settings
            .into_iter()
            .map(|s| wire::SettingW {
                key: s.key.strip_prefix("env.").unwrap_or(&s.key).to_string(),
                value: s.value,
                doc: s.doc,
            })
            .collect(),
        run_defaults: env
            .setting_defaults()
            .iter()
            .map(|(k, v)| wire::KeyValue { key: k.to_string(), value: v.to_string() })
            .collect(),
        max_skill_calls: env.max_skill_calls(),
        num_tasks: Some(wire::NumTasks {
            train: env.default_num_tasks(Split::Train),
            test: env.default_num_tasks(Split::Test),
        }),
        perceive: w.judge().is_some(),
    }
}

/// The handle of a true state: its objects and every feature value.
#[derive(Serialize, Deserialize)]
struct Handle {
    /// (name, type, id) per object.
    o: Vec<(String, String, u32)>,
    /// Per object, every feature of its type in order.
    v: Vec<Vec<f64>>,
}

/// `state` as the wire carries it: the handle, its visible features, its fingerprint.
pub fn state_out(state: &State) -> wire::StateW {
    let types = &state.types;
    let handle = Handle {
        o: state.objects.iter().map(|(_, o)| (o.name.clone(), types.name(o.ty).to_string(), o.id)).collect(),
        v: state.objects.iter().map(|(id, _)| state.values(id).to_vec()).collect(),
    };
    let mut features = BTreeMap::new();
    for (id, o) in state.objects.iter() {
        let row = types.ty(o.ty).features.iter().zip(state.values(id)).filter(|(f, _)| f.visible);
        features.insert(o.name.clone(), row.map(|(f, v)| (f.name.clone(), *v)).collect());
    }
    let fingerprint: String = state.fingerprint().iter().map(|b| format!("{b:02x}")).collect();
    // A handle of names and finite numbers always serialises.
    let handle = serde_json::to_string(&handle).unwrap_or_default();
    wire::StateW { handle, features, fingerprint: Some(fingerprint) }
}

/// The true state behind a handle.
pub fn restore(env: &dyn Environment, handle: &str) -> Result<State, Refusal> {
    let bad = |m: String| Refusal { code: code::BAD_STATE, message: m, field: Some("state".into()) };
    let h: Handle = serde_json::from_str(handle).map_err(|e| bad(format!("not a state handle of this world: {e}")))?;
    let types = env.types();
    let mut objects = Objects::new();
    for (name, ty, id) in &h.o {
        let t = types.get(ty).ok_or_else(|| bad(format!("`{ty}` is no type of this world")))?;
        objects.add(name, t, *id).map_err(|e| bad(e.to_string()))?;
    }
    State::from_values(types, Arc::new(objects), h.v).map_err(|e| bad(e.to_string()))
}

fn tasks(w: &dyn Served, p: TasksParams) -> Result<wire::Tasks, Refusal> {
    let split = match p.split.as_str() {
        "train" => Split::Train,
        "test" => Split::Test,
        other => return Err(Refusal::params("split", format!("`{other}` is neither `train` nor `test`"))),
    };
    let env = w.env();
    let tasks = env.tasks(split, p.n, p.seed).map_err(|e| Refusal::internal(e.to_string()))?;
    let preds = env.goal_predicates();
    let out = tasks
        .iter()
        .map(|t| wire::TaskW {
            objects: t
                .init
                .objects
                .iter()
                .map(|(_, o)| wire::ObjectW {
                    name: o.name.clone(),
                    ty: t.init.types.name(o.ty).to_string(),
                    id: Some(o.id),
                })
                .collect(),
            state: state_out(&t.init),
            goal: convert::atoms_out(preds, &t.init, &t.goal),
            solvable: w.solvable(t),
        })
        .collect();
    Ok(wire::Tasks { tasks: out })
}

fn execute(w: &dyn Served, p: ExecuteParams) -> Result<wire::Executed, Refusal> {
    let env = w.env();
    let state = restore(env, &p.state)?;
    let spec = env
        .skills()
        .iter()
        .find(|s| s.name.eq_ignore_ascii_case(&p.skill.name))
        .ok_or_else(|| Refusal::params("skill.name", format!("no skill `{}`", p.skill.name)))?;
    if spec.params.len() != p.skill.args.len() {
        let m = format!("{} takes {} arguments, not {}", spec.name, spec.params.len(), p.skill.args.len());
        return Err(Refusal::params("skill.args", m));
    }
    let mut args = Vec::new();
    for (i, (name, &want)) in p.skill.args.iter().zip(&spec.params).enumerate() {
        let field = format!("skill.args[{i}]");
        let id = state.objects.get(name).ok_or_else(|| Refusal::params(&field, format!("no object `{name}`")))?;
        if !state.types.is_subtype(state.objects.object(id).ty, want) {
            return Err(Refusal::params(&field, format!("`{name}` is not a {}", state.types.name(want))));
        }
        args.push(id);
    }
    Ok(match env.execute(&state, &GroundSkill::new(spec.name.clone(), &args)) {
        Ok(SkillOutcome::Success(next)) => {
            wire::Executed { success: true, state: Some(state_out(&next)), reason: None }
        }
        Ok(SkillOutcome::Failure { reason }) => wire::Executed { success: false, state: None, reason: Some(reason) },
        Err(e) => return Err(Refusal::internal(e.to_string())),
    })
}

fn render(w: &dyn Served, p: StateParams) -> Result<wire::RenderW, Refusal> {
    let state = restore(w.env(), &p.state)?;
    let obs = w.frame(&state).map_err(|e| Refusal::internal(e.to_string()))?;
    let b64 = |bytes: Vec<u8>| base64::engine::general_purpose::STANDARD.encode(bytes);
    let png = |r: Result<Vec<u8>, vispred_marks::png::PngError>| r.map_err(|e| Refusal::internal(e.to_string()));
    let image = png(vispred_marks::png::encode_rgb_fast(&obs.rgb, obs.width, obs.height))?;
    let mask = png(vispred_marks::png::encode_mask(&obs.mask, obs.width, obs.height))?;
    let name = |id: ObjectId| state.objects.object(id).name.clone();
    let coverage = (!obs.coverage.is_empty()).then(|| {
        obs.coverage
            .iter()
            .enumerate()
            .map(|(i, c)| (name(ObjectId(i as u32)), wire::CoverageW { visible: c.visible, unoccluded: c.unoccluded }))
            .collect()
    });
    let label_offsets = state
        .objects
        .iter()
        .map(|(id, o)| (o.name.clone(), w.label_offset(&state, id)))
        .filter(|(_, d)| *d != 0)
        .collect();
    Ok(wire::RenderW {
        width: obs.width,
        height: obs.height,
        image: b64(image),
        mask: Some(b64(mask)),
        boxes: None,
        coverage,
        label_offsets,
    })
}

fn atoms_in(
    preds: &PredicateTable,
    state: &State,
    list: &[wire::AtomW],
    at: &str,
) -> Result<Vec<vispred_core::GroundAtom>, Refusal> {
    convert::atoms(preds, &state.types, &state.objects, list, at).map_err(|(f, m)| Refusal::params(f, m))
}

fn classify(w: &dyn Served, p: ClassifyParams) -> Result<wire::Atoms, Refusal> {
    let state = restore(w.env(), &p.state)?;
    let given = w.given();
    let mut table = PredicateTable::new();
    for (i, name) in p.predicates.iter().enumerate() {
        let id = given.get(name).ok_or_else(|| {
            Refusal::params(format!("predicates[{i}]"), format!("`{name}` is not a given predicate of this world"))
        })?;
        table.add(given.pred(id).clone()).map_err(|e| Refusal::params(format!("predicates[{i}]"), e.to_string()))?;
    }
    let atoms = w.env().classify_given(&state, &table).map_err(|e| Refusal::internal(e.to_string()))?;
    Ok(wire::Atoms { atoms: convert::atoms_out(&table, &state, &atoms) })
}

fn perceive(w: &dyn Served, p: PerceiveParams) -> Result<wire::Answers, Refusal> {
    let judge = w.judge().ok_or_else(|| Refusal {
        code: code::NO_METHOD,
        message: "no method `perceive`".into(),
        field: None,
    })?;
    let state = restore(w.env(), &p.state)?;
    let mut answers = Vec::with_capacity(p.questions.len());
    for (i, q) in p.questions.iter().enumerate() {
        let query =
            convert::question_in(q, &state, &format!("questions[{i}]")).map_err(|(f, m)| Refusal::params(f, m))?;
        answers.push(match judge.judge(&state, &query) {
            Ok(t) => wire::AnswerW::Truth(t),
            Err(e) => wire::AnswerW::Cannot { error: e.0 },
        });
    }
    Ok(wire::Answers { answers })
}
