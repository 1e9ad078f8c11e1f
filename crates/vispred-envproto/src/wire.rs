//! The protocol's messages as JSON (docs/env-protocol.md §2–§3), one struct per shape. Fields
//! a later version may add are ignored; optional fields have their documented defaults.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The protocol version this crate speaks.
pub const PROTOCOL_VERSION: u32 = 1;

/// JSON-RPC error codes (docs/env-protocol.md §1).
pub mod code {
    pub const PARSE: i64 = -32700;
    pub const INVALID_REQUEST: i64 = -32600;
    pub const NO_METHOD: i64 = -32601;
    pub const INVALID_PARAMS: i64 = -32602;
    pub const BAD_STATE: i64 = -32000;
    pub const VERSION: i64 = -32001;
    pub const INTERNAL: i64 = -32002;
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Describe {
    pub protocol: u32,
    pub name: String,
    #[serde(default)]
    pub summary: String,
    pub types: Vec<TypeW>,
    pub skills: Vec<Signature>,
    pub goal_predicates: Vec<Signature>,
    #[serde(default)]
    pub initial_model: Option<String>,
    #[serde(default)]
    pub settings: Vec<SettingW>,
    #[serde(default)]
    pub run_defaults: Vec<KeyValue>,
    #[serde(default)]
    pub max_skill_calls: Option<usize>,
    #[serde(default)]
    pub num_tasks: Option<NumTasks>,
    #[serde(default)]
    pub perceive: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TypeW {
    pub name: String,
    #[serde(default)]
    pub parent: Option<String>,
    #[serde(default)]
    pub features: Vec<FeatureW>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeatureW {
    pub name: String,
    pub visible: bool,
}

/// A skill's or a predicate's name and parameter types.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Signature {
    pub name: String,
    pub params: Vec<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SettingW {
    pub key: String,
    pub value: String,
    #[serde(default)]
    pub doc: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NumTasks {
    pub train: usize,
    pub test: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tasks {
    pub tasks: Vec<TaskW>,
}

fn yes() -> bool {
    true
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskW {
    pub objects: Vec<ObjectW>,
    pub state: StateW,
    pub goal: Vec<AtomW>,
    #[serde(default = "yes")]
    pub solvable: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectW {
    pub name: String,
    #[serde(rename = "type")]
    pub ty: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<u32>,
}

/// Per object name, per feature name, a value.
pub type Features = BTreeMap<String, BTreeMap<String, f64>>;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateW {
    pub handle: String,
    pub features: Features,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct AtomW {
    pub predicate: String,
    pub args: Vec<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkillW {
    pub name: String,
    pub args: Vec<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Executed {
    pub success: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<StateW>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CoverageW {
    pub visible: u32,
    pub unoccluded: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RenderW {
    pub width: u32,
    pub height: u32,
    /// Base64 PNG.
    pub image: String,
    /// Base64 grayscale PNG: 0 or 1 + the object's position.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask: Option<String>,
    /// Per object: [left, lower, right, upper], origin bottom-left, inclusive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boxes: Option<BTreeMap<String, [u32; 4]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coverage: Option<BTreeMap<String, CoverageW>>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub label_offsets: BTreeMap<String, i32>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Holds {
    pub holds: bool,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Atoms {
    pub atoms: Vec<AtomW>,
}

/// A question of the visual vocabulary: exactly one of `relation` and `property`; `colour`
/// with the property `colour` only.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct QuestionW {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relation: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub property: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub colour: Option<String>,
    pub args: Vec<String>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AnswerW {
    Truth(bool),
    Cannot { error: String },
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Answers {
    pub answers: Vec<AnswerW>,
}
