//! [`RemoteEnv`]: an environment process behind the [`Environment`] trait. Everything it is
//! sent is checked against what `describe` declared before the learner sees it; hidden
//! features are zeroed here whatever the child sends; a child that exits is started again
//! once. The first fault is kept: every later call fails with it, and the binary ends the
//! run with it ([`RemoteEnv::fault`]).

use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use base64::Engine as _;
use serde::de::DeserializeOwned;
use serde_json::{Value, json};
use vispred_core::{
    Coverage, EnvDescription, EnvError, Environment, GroundAtom, GroundSkill, Judge, JudgeError, ObjectId, Objects,
    Observation, Payload, PredicateTable, SettingInfo, SkillOutcome, SkillSpec, Split, State, Task, TypeTable,
    VisualQuery,
};
use vispred_marks::{Frame, Label, Labeller, Mark};

use crate::child::{Child, ChildSpec, Fault};
use crate::convert::{self, Declared};
use crate::error::{ProtoError, describe_fault};
use crate::wire::{self, PROTOCOL_VERSION};

/// The handle of a state an environment process made (docs/env-protocol.md §2).
#[derive(Debug)]
pub struct RemoteState {
    pub handle: String,
    fingerprint: [u8; 32],
}

impl RemoteState {
    pub fn new(handle: String, fingerprint: Option<&str>) -> Self {
        let fingerprint = match fingerprint {
            Some(f) => hex32(f).unwrap_or_else(|| *blake3::hash(f.as_bytes()).as_bytes()),
            None => *blake3::hash(handle.as_bytes()).as_bytes(),
        };
        RemoteState { handle, fingerprint }
    }
}

/// 64 hex digits as 32 bytes: a fingerprint an environment computed the way vispred does.
fn hex32(s: &str) -> Option<[u8; 32]> {
    if s.len() != 64 {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, b) in out.iter_mut().enumerate() {
        *b = u8::from_str_radix(s.get(2 * i..2 * i + 2)?, 16).ok()?;
    }
    Some(out)
}

impl Payload for RemoteState {
    fn fingerprint(&self) -> [u8; 32] {
        self.fingerprint
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// A task by its initial state's fingerprint and its goal.
type TaskKey = ([u8; 32], Vec<GroundAtom>);

/// An environment process.
pub struct RemoteEnv {
    spec: ChildSpec,
    settings: BTreeMap<String, String>,
    child: Mutex<Option<Child>>,
    /// `describe`'s result as first received: a restarted child must send the same.
    described: Value,
    declared: Declared,
    description: EnvDescription,
    run_defaults: Vec<(&'static str, &'static str)>,
    /// Per task (its initial state's fingerprint and its goal), whether the environment says
    /// it is solvable.
    solvable: Mutex<HashMap<TaskKey, bool>>,
    labeller: Labeller,
    fault: Mutex<Option<ProtoError>>,
    restarts: AtomicUsize,
}

impl RemoteEnv {
    /// Starts the process and asks it to `describe` itself with `settings` (`env.*` keys
    /// without the prefix).
    pub fn start(spec: ChildSpec, settings: BTreeMap<String, String>) -> Result<RemoteEnv, ProtoError> {
        let command = spec.display();
        let bad = |method: &str, field: Option<String>, what: String, stderr: String| ProtoError {
            command: command.clone(),
            method: method.into(),
            field,
            what,
            stderr,
        };
        let mut child = Child::spawn(&spec).map_err(|f| {
            let (field, what) = describe_fault(&f);
            bad("start", field, what, String::new())
        })?;
        let described = child.call("describe", describe_params(&settings)).map_err(|f| {
            let (field, what) = describe_fault(&f);
            bad("describe", field, what, child.last_stderr())
        })?;
        let desc: wire::Describe =
            from_value(described.clone()).map_err(|(field, what)| bad("describe", field, what, child.last_stderr()))?;
        let declared = convert::declared(&desc)
            .map_err(|(field, what)| bad("describe", Some(field), what, child.last_stderr()))?;
        let description = EnvDescription {
            summary: desc.summary.clone(),
            settings: desc
                .settings
                .iter()
                // Set as `--set env.KEY=VALUE`, so listed so.
                .map(|s| SettingInfo { key: format!("env.{}", s.key), value: s.value.clone(), doc: s.doc.clone() })
                .collect(),
        };
        // The trait hands out `'static` pairs; one small table per process.
        let run_defaults = desc
            .run_defaults
            .iter()
            .map(|kv| (&*Box::leak(kv.key.clone().into_boxed_str()), &*Box::leak(kv.value.clone().into_boxed_str())))
            .collect();
        Ok(RemoteEnv {
            spec,
            settings,
            child: Mutex::new(Some(child)),
            described,
            declared,
            description,
            run_defaults,
            solvable: Mutex::new(HashMap::new()),
            labeller: Labeller::new(),
            fault: Mutex::new(None),
            restarts: AtomicUsize::new(0),
        })
    }

    /// The command the environment runs as.
    pub fn command(&self) -> String {
        self.spec.display()
    }

    /// The first fault of the process, if any: the run must end with it.
    pub fn fault(&self) -> Option<ProtoError> {
        self.fault.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// Whether `perceive` is offered (so simulated perception can run).
    pub fn perceives(&self) -> bool {
        self.declared.perceive
    }

    /// Whether the environment said `task` is solvable (true for a task it did not hand out).
    pub fn solvable(&self, task: &Task) -> bool {
        let key = (task.init.fingerprint(), task.goal.clone());
        self.solvable.lock().unwrap_or_else(|e| e.into_inner()).get(&key).copied().unwrap_or(true)
    }

    /// Sends `method` and reads its result as `T`; the first fault is kept and returned by
    /// every later call.
    fn call<T: DeserializeOwned>(&self, method: &str, params: Value) -> Result<T, ProtoError> {
        if let Some(f) = self.fault() {
            return Err(f);
        }
        let outcome = self.call_raw(method, &params);
        let result = outcome
            .and_then(|(v, stderr)| from_value(v).map_err(|(field, what)| self.error(method, field, what, stderr)));
        if let Err(e) = &result {
            *self.fault.lock().unwrap_or_else(|e| e.into_inner()) = Some(e.clone());
        }
        result
    }

    /// One call, restarting an exited process once.
    fn call_raw(&self, method: &str, params: &Value) -> Result<(Value, String), ProtoError> {
        let mut guard = self.child.lock().unwrap_or_else(|e| e.into_inner());
        let first = match guard.as_mut() {
            Some(c) => c.call(method, params.clone()),
            None => Err(Fault::Exited("it is not running".into())),
        };
        let stderr = |g: &Option<Child>| g.as_ref().map(Child::last_stderr).unwrap_or_default();
        match first {
            Ok(v) => Ok((v, stderr(&guard))),
            Err(f) if f.is_exit() && self.restarts.fetch_add(1, Ordering::SeqCst) == 0 => {
                let last = stderr(&guard);
                tracing::warn!(command = %self.command(), method, "the environment process stopped; starting it again");
                *guard = None;
                let mut child = Child::spawn(&self.spec).map_err(|f| self.fault_error(method, &f, last.clone()))?;
                let again = child.call("describe", describe_params(&self.settings));
                match again {
                    Ok(d) if d == self.described => {}
                    Ok(_) => {
                        return Err(self.error(
                            "describe",
                            None,
                            "after a restart the environment describes itself differently".into(),
                            child.last_stderr(),
                        ));
                    }
                    Err(f) => return Err(self.fault_error("describe", &f, child.last_stderr())),
                }
                let v = child
                    .call(method, params.clone())
                    .map_err(|f| self.fault_error(method, &f, child.last_stderr()))?;
                let s = child.last_stderr();
                *guard = Some(child);
                Ok((v, s))
            }
            Err(f) => Err(self.fault_error(method, &f, stderr(&guard))),
        }
    }

    fn error(&self, method: &str, field: Option<String>, what: String, stderr: String) -> ProtoError {
        ProtoError { command: self.command(), method: method.into(), field, what, stderr }
    }

    fn fault_error(&self, method: &str, f: &Fault, stderr: String) -> ProtoError {
        let (field, what) = describe_fault(f);
        self.error(method, field, what, stderr)
    }

    /// The handle of a state this environment made.
    fn handle<'s>(&self, state: &'s State) -> Result<&'s str, EnvError> {
        state
            .payload
            .as_ref()
            .and_then(|p| p.as_any().downcast_ref::<RemoteState>())
            .map(|r| r.handle.as_str())
            .ok_or_else(|| {
                EnvError::Skill(format!(
                    "this state was not produced by environment `{}` (a learner can only act on states it was given)",
                    self.declared.name
                ))
            })
    }

    fn state_from(&self, method: &str, objects: &Arc<Objects>, w: wire::StateW, at: &str) -> Result<State, EnvError> {
        convert::state(&self.declared, objects, &w, at)
            .map(|mut s| {
                s.payload = Some(Arc::new(RemoteState::new(w.handle, w.fingerprint.as_deref())));
                s
            })
            .map_err(|(field, what)| self.record(self.error(method, Some(field), what, self.last_stderr())))
    }

    fn last_stderr(&self) -> String {
        self.child.lock().unwrap_or_else(|e| e.into_inner()).as_ref().map(Child::last_stderr).unwrap_or_default()
    }

    /// Keeps `e` as the fault and turns it into the trait's error.
    fn record(&self, e: ProtoError) -> EnvError {
        let mut f = self.fault.lock().unwrap_or_else(|e| e.into_inner());
        if f.is_none() {
            *f = Some(e.clone());
        }
        EnvError::Process(e.to_string())
    }

    /// The names of a call's objects; an id the state does not have (a damaged checkpoint's
    /// skill) is an error, not a panic.
    fn names(state: &State, args: &[ObjectId]) -> Result<Vec<String>, EnvError> {
        args.iter()
            .map(|&a| match a.index() < state.objects.len() {
                true => Ok(state.objects.name(a).to_string()),
                false => Err(EnvError::Skill(format!("the state has no object with id {}", a.0))),
            })
            .collect()
    }
}

fn describe_params(settings: &BTreeMap<String, String>) -> Value {
    json!({"protocol": PROTOCOL_VERSION, "settings": settings})
}

/// `v` as `T`, or the path of the field that is wrong and what is wrong with it.
fn from_value<T: DeserializeOwned>(v: Value) -> Result<T, (Option<String>, String)> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        let what = e.into_inner().to_string();
        let field = crate::server::field_of(&path, &what);
        ((field != "params").then_some(field), what)
    })
}

fn to_env(e: ProtoError) -> EnvError {
    EnvError::Process(e.to_string())
}

impl Environment for RemoteEnv {
    fn name(&self) -> &str {
        &self.declared.name
    }

    fn types(&self) -> Arc<TypeTable> {
        self.declared.types.clone()
    }

    fn skills(&self) -> &[SkillSpec] {
        &self.declared.skills
    }

    fn goal_predicates(&self) -> &PredicateTable {
        &self.declared.goal_preds
    }

    fn tasks(&self, split: Split, n: usize, seed: u64) -> Result<Vec<Task>, EnvError> {
        let got: wire::Tasks =
            self.call("tasks", json!({"split": split.name(), "n": n, "seed": seed})).map_err(to_env)?;
        if got.tasks.len() != n {
            let what = format!("{} tasks were asked for and {} sent", n, got.tasks.len());
            return Err(self.record(self.error("tasks", Some("tasks".into()), what, self.last_stderr())));
        }
        let mut out = Vec::with_capacity(n);
        for (i, t) in got.tasks.into_iter().enumerate() {
            let at = format!("tasks[{i}]");
            let objects = convert::objects(&self.declared, &t.objects, &at)
                .map_err(|(field, what)| self.record(self.error("tasks", Some(field), what, self.last_stderr())))?;
            let goal = convert::atoms(
                &self.declared.goal_preds,
                &self.declared.types,
                &objects,
                &t.goal,
                &format!("{at}.goal"),
            )
            .map_err(|(field, what)| self.record(self.error("tasks", Some(field), what, self.last_stderr())))?;
            let init = self.state_from("tasks", &objects, t.state, &format!("{at}.state"))?;
            let key = (init.fingerprint(), goal.clone());
            self.solvable.lock().unwrap_or_else(|e| e.into_inner()).insert(key, t.solvable);
            out.push(Task { init, goal });
        }
        Ok(out)
    }

    fn execute(&self, state: &State, skill: &GroundSkill) -> Result<SkillOutcome, EnvError> {
        let handle = self.handle(state)?;
        let params = json!({"state": handle, "skill": {"name": skill.name, "args": Self::names(state, &skill.args)?}});
        let got: wire::Executed = self.call("execute", params).map_err(to_env)?;
        match (got.success, got.state) {
            (true, Some(next)) => {
                Ok(SkillOutcome::Success(self.state_from("execute", &state.objects, next, "state")?))
            }
            (true, None) => Err(self.record(self.error(
                "execute",
                Some("state".into()),
                "a success must send the state".into(),
                self.last_stderr(),
            ))),
            (false, _) => Ok(SkillOutcome::Failure {
                reason: vispred_core::text::for_message(got.reason.as_deref().unwrap_or("(no reason given)"), 300),
            }),
        }
    }

    fn goal_holds(&self, state: &State, goal: &[GroundAtom]) -> bool {
        let Ok(handle) = self.handle(state) else { return false };
        let goal = convert::atoms_out(&self.declared.goal_preds, state, goal);
        // A fault is kept and ends the run; until then it reads as "not reached".
        self.call::<wire::Holds>("goal_holds", json!({"state": handle, "goal": goal})).is_ok_and(|h| h.holds)
    }

    fn describe(&self) -> EnvDescription {
        self.description.clone()
    }

    fn default_num_tasks(&self, split: Split) -> usize {
        match (self.declared.num_tasks, split) {
            (Some(n), Split::Train) => n.train,
            (Some(n), Split::Test) => n.test,
            (None, _) => 50,
        }
    }

    fn setting_defaults(&self) -> &[(&'static str, &'static str)] {
        &self.run_defaults
    }

    fn max_skill_calls(&self) -> Option<usize> {
        self.declared.max_skill_calls
    }

    fn render(&self, state: &State) -> Result<Observation, EnvError> {
        self.render_labelled(state).map(|(obs, _)| obs)
    }

    fn initial_model(&self) -> Option<&str> {
        self.declared.initial_model.as_deref()
    }

    fn classify_given(&self, state: &State, preds: &PredicateTable) -> Result<Vec<GroundAtom>, EnvError> {
        let handle = self.handle(state)?;
        let names: Vec<&str> = preds.iter().map(|(_, p)| p.name.as_str()).collect();
        let got: wire::Atoms =
            self.call("classify_given", json!({"state": handle, "predicates": names})).map_err(to_env)?;
        convert::atoms(preds, &state.types, &state.objects, &got.atoms, "atoms")
            .map_err(|(field, what)| self.record(self.error("classify_given", Some(field), what, self.last_stderr())))
    }
}

impl RemoteEnv {
    /// A state's render and the labels vispred drew on it.
    pub fn render_labelled(&self, state: &State) -> Result<(Observation, Vec<Label>), EnvError> {
        let handle = self.handle(state)?;
        let got: wire::RenderW = self.call("render", json!({"state": handle})).map_err(to_env)?;
        let frame = decode_frame(&got, state)
            .map_err(|(field, what)| self.record(self.error("render", Some(field), what, self.last_stderr())))?;
        let marks: Vec<Mark> = state
            .objects
            .iter()
            .map(|(id, o)| Mark {
                mask_value: id.0 as u16 + 1,
                text: o.name.clone(),
                offset: got.label_offsets.get(&o.name).copied().unwrap_or(0),
            })
            .collect();
        Ok(self.labeller.label(frame, &marks, state.objects.len()))
    }
}

/// The frame of a `render` result: image and mask decoded and checked against `state`.
fn decode_frame(r: &wire::RenderW, state: &State) -> Result<Frame, (String, String)> {
    let b64 = |field: &str, text: &str| {
        base64::engine::general_purpose::STANDARD
            .decode(text)
            .map_err(|e| (field.to_string(), format!("not base64: {e}")))
    };
    let (w, h, rgb) =
        vispred_marks::png::decode_rgb(&b64("image", &r.image)?).map_err(|e| ("image".into(), e.to_string()))?;
    if (w, h) != (r.width, r.height) {
        return Err(("image".into(), format!("the PNG is {w}×{h}, not the {}×{} the result says", r.width, r.height)));
    }
    let n = state.objects.len();
    let mask = match (&r.mask, &r.boxes) {
        (Some(m), _) => {
            let (mw, mh, mask) =
                vispred_marks::png::decode_mask(&b64("mask", m)?).map_err(|e| ("mask".into(), e.to_string()))?;
            if (mw, mh) != (w, h) {
                return Err(("mask".into(), format!("the mask is {mw}×{mh}, the image {w}×{h}")));
            }
            if let Some(bad) = mask.iter().find(|&&v| v as usize > n) {
                return Err(("mask".into(), format!("value {bad} names no object (the task has {n})")));
            }
            mask
        }
        (None, Some(boxes)) => mask_from_boxes(boxes, state, w, h)?,
        (None, None) => vec![0; (w * h) as usize],
    };
    let coverage = match &r.coverage {
        None => Vec::new(),
        Some(c) => {
            let mut out = vec![Coverage::default(); n];
            for (name, cov) in c {
                let id = state
                    .objects
                    .get(name)
                    .ok_or_else(|| (format!("coverage.{name}"), "no such object".to_string()))?;
                out[id.index()] = Coverage { visible: cov.visible, unoccluded: cov.unoccluded };
            }
            out
        }
    };
    if let Some(name) = r.label_offsets.keys().find(|k| state.objects.get(k).is_none()) {
        return Err((format!("label_offsets.{name}"), "no such object".into()));
    }
    if let Some((name, d)) = r.label_offsets.iter().find(|(_, d)| d.unsigned_abs() > h) {
        return Err((format!("label_offsets.{name}"), format!("{d} px is more than the image's height {h}")));
    }
    Ok(Frame { width: w, height: h, rgb, mask, coverage })
}

/// A mask painted from boxes in object order (a later object covers an earlier one).
fn mask_from_boxes(
    boxes: &BTreeMap<String, [u32; 4]>,
    state: &State,
    w: u32,
    h: u32,
) -> Result<Vec<u16>, (String, String)> {
    let mut mask = vec![0u16; (w * h) as usize];
    let mut placed: Vec<(ObjectId, [u32; 4])> = Vec::new();
    for (name, b) in boxes {
        let id = state.objects.get(name).ok_or_else(|| (format!("boxes.{name}"), "no such object".to_string()))?;
        let [l, lo, r, up] = *b;
        if l > r || lo > up || r >= w || up >= h {
            return Err((
                format!("boxes.{name}"),
                format!("[{l}, {lo}, {r}, {up}] is not a box inside the {w}×{h} image"),
            ));
        }
        placed.push((id, *b));
    }
    placed.sort_by_key(|(id, _)| *id);
    for (id, [l, lo, r, up]) in placed {
        for row in (h - 1 - up)..=(h - 1 - lo) {
            for col in l..=r {
                mask[(row * w + col) as usize] = id.0 as u16 + 1;
            }
        }
    }
    Ok(mask)
}

/// Simulated perception's judge for an environment that offers `perceive`: the questions of
/// one batch asked of the environment's truth in one call.
pub struct RemoteJudge(pub Arc<RemoteEnv>);

impl Judge for RemoteJudge {
    fn judge(&self, state: &State, query: &VisualQuery) -> Result<bool, JudgeError> {
        self.judge_all(state, std::slice::from_ref(query)).pop().unwrap_or_else(|| Err(JudgeError("no answer".into())))
    }

    fn judge_all(&self, state: &State, queries: &[VisualQuery]) -> Vec<Result<bool, JudgeError>> {
        if queries.is_empty() {
            return Vec::new();
        }
        let env = &self.0;
        let all = |e: String| vec![Err(JudgeError(e)); queries.len()];
        let handle = match env.handle(state) {
            Ok(h) => h,
            Err(e) => return all(e.to_string()),
        };
        let questions: Vec<wire::QuestionW> = queries.iter().map(|q| convert::question(q, state)).collect();
        let got: wire::Answers = match env.call("perceive", json!({"state": handle, "questions": questions})) {
            Ok(a) => a,
            Err(e) => return all(e.to_string()),
        };
        if got.answers.len() != queries.len() {
            let what = format!("{} questions were asked and {} answers sent", queries.len(), got.answers.len());
            let e = env.error("perceive", Some("answers".into()), what, env.last_stderr());
            return all(env.record(e).to_string());
        }
        got.answers
            .into_iter()
            .map(|a| match a {
                wire::AnswerW::Truth(t) => Ok(t),
                wire::AnswerW::Cannot { error } => Err(JudgeError(vispred_core::text::for_message(&error, 300))),
            })
            .collect()
    }
}
