//! Environment settings: `--set env.KEY=VALUE` overrides collected in an [`EnvConfig`], and the
//! reader each environment uses to take its keys, check their values and refuse the rest.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

use vispred_core::SettingInfo;

/// Every environment setting starts with this.
pub const PREFIX: &str = "env.";

/// A setting's value as written: `5`, `0.5`, `true`, `[10, 12]`, or a bare word.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Int(i64),
    Float(f64),
    Bool(bool),
    Str(String),
    List(Vec<Value>),
}

/// Why a setting's text is not a [`Value`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ValueError {
    #[error("empty value")]
    Empty,
    #[error("`{text}`: a list must end with `]`")]
    UnclosedList { text: String },
    #[error("`{text}`: lists cannot be nested")]
    NestedList { text: String },
    #[error("`{text}` is not a finite number")]
    NotFinite { text: String },
}

impl Value {
    /// Parses one value. Lists are flat (`[1, 2]`); brackets may be omitted for one number.
    pub fn parse(text: &str) -> Result<Value, ValueError> {
        let t = text.trim();
        if let Some(inner) = t.strip_prefix('[') {
            let inner = inner.strip_suffix(']').ok_or_else(|| ValueError::UnclosedList { text: t.to_string() })?;
            if inner.trim().is_empty() {
                return Ok(Value::List(Vec::new()));
            }
            let items = inner.split(',').map(|s| Value::parse_scalar(s.trim())).collect::<Result<Vec<_>, _>>()?;
            return Ok(Value::List(items));
        }
        Value::parse_scalar(t)
    }

    fn parse_scalar(t: &str) -> Result<Value, ValueError> {
        if t.is_empty() {
            return Err(ValueError::Empty);
        }
        if t.contains(['[', ']']) {
            return Err(ValueError::NestedList { text: t.to_string() });
        }
        if let Ok(i) = t.parse::<i64>() {
            return Ok(Value::Int(i));
        }
        if let Ok(f) = t.parse::<f64>() {
            if !f.is_finite() {
                return Err(ValueError::NotFinite { text: t.to_string() });
            }
            return Ok(Value::Float(f));
        }
        match t {
            "true" => Ok(Value::Bool(true)),
            "false" => Ok(Value::Bool(false)),
            _ => Ok(Value::Str(t.trim_matches('"').to_string())),
        }
    }

    fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            _ => None,
        }
    }

    /// The value as a list of numbers (a single number counts as a list of one).
    fn as_f64_list(&self) -> Option<Vec<f64>> {
        match self {
            Value::List(items) => items.iter().map(Value::as_f64).collect(),
            v => v.as_f64().map(|x| vec![x]),
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Int(i) => write!(f, "{i}"),
            Value::Float(x) => write!(f, "{x}"),
            Value::Bool(b) => write!(f, "{b}"),
            Value::Str(s) => write!(f, "{s}"),
            Value::List(items) => {
                write!(f, "[")?;
                for (i, v) in items.iter().enumerate() {
                    if i > 0 {
                        write!(f, ", ")?;
                    }
                    write!(f, "{v}")?;
                }
                write!(f, "]")
            }
        }
    }
}

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ConfigError {
    #[error("unknown environment `{name}` (known: {known})")]
    UnknownEnv { name: String, known: String },
    #[error("`{key}` is not an environment setting (environment settings start with `env.`)")]
    NotEnvKey { key: String },
    #[error("environment `{env}` has no setting `{key}` (its settings: {allowed})")]
    UnknownKey { env: String, key: String, allowed: String },
    #[error("bad value `{value}` for `{key}`: expected {expected}")]
    BadValue { key: String, value: String, expected: String },
    /// A setting that is not `KEY=VALUE`.
    #[error("bad setting `{text}`: expected KEY=VALUE")]
    NoAssignment { text: String },
    /// A `KEY=VALUE` whose value does not parse.
    #[error("bad setting `{text}`: {source}")]
    Syntax {
        text: String,
        #[source]
        source: ValueError,
    },
}

/// The environment settings of a run: `env.*` keys with parsed values. Which keys exist and
/// what they accept is up to the environment ([`crate::make_env`] checks).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EnvConfig {
    settings: BTreeMap<String, Value>,
}

impl EnvConfig {
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets `key` (which must start with `env.`) from its text form.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), ConfigError> {
        let v = Value::parse(value).map_err(|source| ConfigError::Syntax { text: format!("{key}={value}"), source })?;
        self.set_value(key, v)
    }

    pub fn set_value(&mut self, key: &str, value: Value) -> Result<(), ConfigError> {
        let key = key.trim();
        if !key.starts_with(PREFIX) || key.len() == PREFIX.len() {
            return Err(ConfigError::NotEnvKey { key: key.to_string() });
        }
        self.settings.insert(key.to_string(), value);
        Ok(())
    }

    /// Applies one `KEY=VALUE` assignment, as `--set` passes it.
    pub fn assign(&mut self, assignment: &str) -> Result<(), ConfigError> {
        let (k, v) =
            assignment.split_once('=').ok_or_else(|| ConfigError::NoAssignment { text: assignment.to_string() })?;
        self.set(k, v)
    }

    pub fn from_assignments<'s>(assignments: impl IntoIterator<Item = &'s str>) -> Result<Self, ConfigError> {
        let mut c = EnvConfig::new();
        for a in assignments {
            c.assign(a)?;
        }
        Ok(c)
    }

    /// These settings but `key`.
    pub fn without(&self, key: &str) -> EnvConfig {
        let mut out = self.clone();
        out.settings.remove(key);
        out
    }

    pub fn get(&self, key: &str) -> Option<&Value> {
        self.settings.get(key)
    }

    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.settings.keys().map(String::as_str)
    }
}

/// Which object counts an environment accepts.
#[derive(Clone, Copy, Debug)]
pub struct CountRule {
    pub min: usize,
    pub max: usize,
    pub even: bool,
    /// What the count counts, for messages ("blocks", "cups").
    pub what: &'static str,
}

/// Takes an environment's keys from an [`EnvConfig`], checking each value, and records every
/// setting with its resolved value for `describe`.
pub struct SettingsReader<'a> {
    config: &'a EnvConfig,
    env: &'a str,
    used: BTreeSet<String>,
    infos: Vec<SettingInfo>,
}

impl<'a> SettingsReader<'a> {
    pub fn new(config: &'a EnvConfig, env: &'a str) -> Self {
        SettingsReader { config, env, used: BTreeSet::new(), infos: Vec::new() }
    }

    fn take(&mut self, key: &str) -> Option<&'a Value> {
        self.used.insert(key.to_string());
        self.config.get(key)
    }

    fn bad(key: &str, v: &Value, expected: impl Into<String>) -> ConfigError {
        ConfigError::BadValue { key: key.to_string(), value: v.to_string(), expected: expected.into() }
    }

    fn record(&mut self, key: &str, value: String, doc: &str) {
        self.infos.push(SettingInfo { key: key.to_string(), value, doc: doc.to_string() });
    }

    /// A non-empty list of allowed object counts.
    pub fn counts(
        &mut self,
        key: &str,
        default: &[usize],
        rule: CountRule,
        doc: &str,
    ) -> Result<Vec<usize>, ConfigError> {
        let out = match self.take(key) {
            None => default.to_vec(),
            Some(v) => {
                let mut example: Vec<usize> = default.iter().map(|&c| (2 * c).min(rule.max)).collect();
                example.dedup();
                let expected = format!(
                    "a list of counts of {} from {} to {}{}, e.g. {example:?}",
                    rule.what,
                    rule.min,
                    rule.max,
                    if rule.even { ", even only" } else { "" },
                );
                let nums = v.as_f64_list().filter(|l| !l.is_empty()).ok_or_else(|| Self::bad(key, v, &expected))?;
                let mut counts = Vec::with_capacity(nums.len());
                for x in nums {
                    let ok = x.fract() == 0.0 && x >= rule.min as f64 && x <= rule.max as f64;
                    if !ok || (rule.even && (x as usize) % 2 == 1) {
                        return Err(Self::bad(key, v, &expected));
                    }
                    counts.push(x as usize);
                }
                counts
            }
        };
        self.record(key, format!("{out:?}"), doc);
        Ok(out)
    }

    /// Sampling weights for `n` counts. Unset: `paper` when the counts are the defaults (so
    /// Balance keeps its 0.3/0.7 mix), otherwise uniform.
    pub fn weights(
        &mut self,
        key: &str,
        n: usize,
        paper: Option<&[f64]>,
        counts_are_default: bool,
        doc: &str,
    ) -> Result<Vec<f64>, ConfigError> {
        let out = match self.take(key) {
            None => match paper {
                Some(p) if counts_are_default => p.to_vec(),
                _ => vec![1.0 / n as f64; n],
            },
            Some(v) => {
                let expected = format!("a list of {n} non-negative weights, one per count, not all 0");
                let w = v.as_f64_list().ok_or_else(|| Self::bad(key, v, &expected))?;
                if w.len() != n || w.iter().any(|x| *x < 0.0) || w.iter().sum::<f64>() <= 0.0 {
                    return Err(Self::bad(key, v, expected));
                }
                w
            }
        };
        self.record(key, format!("{out:?}"), doc);
        Ok(out)
    }

    /// A probability in [0, 1].
    pub fn probability(&mut self, key: &str, default: f64, doc: &str) -> Result<f64, ConfigError> {
        let out = match self.take(key) {
            None => default,
            Some(v) => v
                .as_f64()
                .filter(|p| (0.0..=1.0).contains(p))
                .ok_or_else(|| Self::bad(key, v, "a probability from 0 to 1"))?,
        };
        self.record(key, out.to_string(), doc);
        Ok(out)
    }

    /// A whole number of at least `min`.
    pub fn integer(&mut self, key: &str, default: usize, min: usize, doc: &str) -> Result<usize, ConfigError> {
        let out = match self.take(key) {
            None => default,
            Some(v) => match v {
                Value::Int(i) if *i >= min as i64 => *i as usize,
                _ => return Err(Self::bad(key, v, format!("a whole number of at least {min}"))),
            },
        };
        self.record(key, out.to_string(), doc);
        Ok(out)
    }

    /// Errors on any key of the config this environment did not take; returns the settings.
    pub fn finish(self) -> Result<Vec<SettingInfo>, ConfigError> {
        if let Some(key) = self.config.keys().find(|k| !self.used.contains(*k)) {
            let allowed = self.used.iter().cloned().collect::<Vec<_>>().join(", ");
            return Err(ConfigError::UnknownKey { env: self.env.to_string(), key: key.to_string(), allowed });
        }
        Ok(self.infos)
    }
}

/// The settings every environment has: object counts per split (with weights), how many tasks
/// an experiment uses, and the per-episode cap on skill calls.
#[derive(Clone, Debug, PartialEq)]
pub struct CommonSettings {
    pub train_objects: Vec<usize>,
    pub test_objects: Vec<usize>,
    pub train_weights: Vec<f64>,
    pub test_weights: Vec<f64>,
    pub num_train_tasks: usize,
    pub num_test_tasks: usize,
    pub max_skill_calls: usize,
}

/// The paper's defaults for [`CommonSettings`].
pub struct CommonDefaults<'d> {
    pub train_objects: &'d [usize],
    pub test_objects: &'d [usize],
    /// Non-uniform count weights of the paper (Balance's 0.3/0.7), for both splits.
    pub weights: Option<&'d [f64]>,
    pub num_train_tasks: usize,
    pub rule: CountRule,
}

/// The default cap on skill calls per episode: far above any plan the tasks need (Blocks with
/// 12 blocks needs under 50), far below a runaway loop.
pub const DEFAULT_MAX_SKILL_CALLS: usize = 200;

impl CommonSettings {
    pub fn read(r: &mut SettingsReader<'_>, d: &CommonDefaults<'_>) -> Result<Self, ConfigError> {
        let what = d.rule.what;
        let train_objects = r.counts(
            "env.train_objects",
            d.train_objects,
            d.rule,
            &format!("allowed numbers of {what} in training tasks"),
        )?;
        let test_objects =
            r.counts("env.test_objects", d.test_objects, d.rule, &format!("allowed numbers of {what} in test tasks"))?;
        let train_weights = r.weights(
            "env.train_objects_weights",
            train_objects.len(),
            d.weights,
            train_objects == d.train_objects,
            "sampling weights of the training counts",
        )?;
        let test_weights = r.weights(
            "env.test_objects_weights",
            test_objects.len(),
            d.weights,
            test_objects == d.test_objects,
            "sampling weights of the test counts",
        )?;
        let num_train_tasks = r.integer("env.num_train_tasks", d.num_train_tasks, 1, "training tasks per run")?;
        let num_test_tasks = r.integer("env.num_test_tasks", 50, 1, "test tasks per run")?;
        let max_skill_calls = r.integer(
            "env.max_skill_calls",
            DEFAULT_MAX_SKILL_CALLS,
            1,
            "cap on skill calls in one episode (one run from a task's initial state)",
        )?;
        Ok(CommonSettings {
            train_objects,
            test_objects,
            train_weights,
            test_weights,
            num_train_tasks,
            num_test_tasks,
            max_skill_calls,
        })
    }

    /// The counts and weights of a split.
    pub fn counts(&self, split: vispred_core::Split) -> (&[usize], &[f64]) {
        match split {
            vispred_core::Split::Train => (&self.train_objects, &self.train_weights),
            vispred_core::Split::Test => (&self.test_objects, &self.test_weights),
        }
    }

    /// The largest count either split may draw (fixed object ids are laid out for it).
    pub fn max_objects(&self) -> usize {
        self.train_objects.iter().chain(&self.test_objects).copied().max().unwrap_or(0)
    }

    pub fn num_tasks(&self, split: vispred_core::Split) -> usize {
        match split {
            vispred_core::Split::Train => self.num_train_tasks,
            vispred_core::Split::Test => self.num_test_tasks,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULE: CountRule = CountRule { min: 1, max: 20, even: false, what: "blocks" };

    #[test]
    fn values_parse() {
        assert_eq!(Value::parse("[10, 12]"), Ok(Value::List(vec![Value::Int(10), Value::Int(12)])));
        assert_eq!(Value::parse("0.5"), Ok(Value::Float(0.5)));
        assert_eq!(Value::parse("true"), Ok(Value::Bool(true)));
        assert_eq!(Value::parse("[1, 2"), Err(ValueError::UnclosedList { text: "[1, 2".into() }));
        assert_eq!(Value::parse("[[1]]"), Err(ValueError::NestedList { text: "[1]".into() }));
        assert_eq!(Value::parse("inf"), Err(ValueError::NotFinite { text: "inf".into() }));
        assert_eq!(Value::parse("[1,,2]"), Err(ValueError::Empty));
    }

    #[test]
    fn reader_checks_keys_and_values() {
        let c = EnvConfig::from_assignments(["env.train_objects=[10,12]"]).unwrap();
        let mut r = SettingsReader::new(&c, "blocks");
        assert_eq!(r.counts("env.train_objects", &[3, 4], RULE, "").unwrap(), vec![10, 12]);
        assert!(r.finish().is_ok());

        let c = EnvConfig::from_assignments(["env.train_objects=[0]"]).unwrap();
        let mut r = SettingsReader::new(&c, "blocks");
        let e = r.counts("env.train_objects", &[3, 4], RULE, "").unwrap_err();
        assert!(matches!(e, ConfigError::BadValue { .. }), "{e}");
        assert!(e.to_string().starts_with("bad value `[0]` for `env.train_objects`: expected a list of counts"), "{e}");

        let c = EnvConfig::from_assignments(["env.colour=red"]).unwrap();
        let r = SettingsReader::new(&c, "blocks");
        let e = r.finish().unwrap_err();
        assert!(e.to_string().contains("env.colour"), "{e}");

        assert!(matches!(EnvConfig::new().set("planner.k", "1"), Err(ConfigError::NotEnvKey { .. })));
        assert!(matches!(EnvConfig::new().assign("env.x"), Err(ConfigError::NoAssignment { .. })));
        let e = EnvConfig::new().assign("env.x=[1").unwrap_err();
        assert!(matches!(&e, ConfigError::Syntax { source: ValueError::UnclosedList { .. }, .. }), "{e:?}");
        assert!(e.to_string().contains("env.x=[1") && e.to_string().contains("must end with `]`"), "{e}");
    }

    #[test]
    fn weights_follow_the_paper_only_for_default_counts() {
        let c = EnvConfig::new();
        let mut r = SettingsReader::new(&c, "balance");
        assert_eq!(r.weights("w", 2, Some(&[0.3, 0.7]), true, "").unwrap(), vec![0.3, 0.7]);
        assert_eq!(r.weights("w2", 2, Some(&[0.3, 0.7]), false, "").unwrap(), vec![0.5, 0.5]);
        let c = EnvConfig::from_assignments(["env.w=[1]"]).unwrap();
        let mut r = SettingsReader::new(&c, "balance");
        assert!(r.weights("env.w", 2, None, true, "").is_err());
    }
}
