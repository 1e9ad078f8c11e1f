//! [`Settings`]: everything a run is configured with, held in the library config structs that
//! use it (`InventConfig`, `ExecConfig`, `MapleConfig`, the VLM configs) plus the few options
//! that are the binary's own. Every key of [`super::table`] reads and writes a field here, so
//! a setting's default is the one its library struct's `Default` gives.
//!
//! Resolution order: the defaults here < the environment's
//! ([`vispred_core::Environment::setting_defaults`]) < a config file < `--set`.

use std::time::Duration;

use vispred_learn::abstraction::Reask;
use vispred_learn::invent::InventConfig;
use vispred_learn::maple::MapleConfig;
use vispred_learn::propose::vlm::round::VlmConfig;
use vispred_learn::{ExecConfig, ExecMode};
use vispred_perception::vlm::ClientConfig;
use vispred_plan::{HeuristicKind, SearchKind};

use super::experiment::Experiment;
use super::keys::{self, Key};

/// How test tasks are planned (`plan.protocol`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Protocol {
    /// A lazy GBFS plan with hFF first, then the plan stream with hFF.
    #[default]
    Ours,
    /// The paper's reference: only the stream, A* with `plan.paper_heuristic`, ties broken at
    /// random from the seed, `plan.paper_timeout` per task.
    Paper,
}

/// The binary's own planning options: the protocol and what the paper's uses.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanOptions {
    pub protocol: Protocol,
    /// The paper protocol's heuristic unless `plan.heuristic` is set (environments whose
    /// models have derived predicates use goal-count).
    pub paper_heuristic: HeuristicKind,
    /// The paper protocol's planning time per task unless `plan.timeout` is set.
    pub paper_timeout: Duration,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            protocol: Protocol::Ours,
            paper_heuristic: HeuristicKind::LmCut,
            paper_timeout: Duration::from_secs(300),
        }
    }
}

/// Every setting of a run.
#[derive(Clone, Debug)]
pub struct Settings {
    /// `learn.*`, and exploration's share of `plan.*`.
    pub invent: InventConfig,
    /// How evaluation plans in the `ours` protocol (`plan.*`); [`Settings::exec_config`]
    /// gives the protocol's.
    pub exec: ExecConfig,
    pub plan: PlanOptions,
    /// `maple.*`.
    pub maple: MapleConfig,
    /// `vlm.*` of the VLM proposer.
    pub vlm: VlmConfig,
    /// `vlm.*` of the VLM client.
    pub client: ClientConfig,
    /// `learn.train_tasks`; `None`: the environment's count (MAPLE: 1000).
    pub train_tasks: Option<usize>,
    pub experiment: Experiment,
    /// The keys a config file or `--set` gave (not defaults, the environment's included).
    given: Vec<&'static str>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            invent: InventConfig::default(),
            // Evaluation's own protocol: a satisficing plan first, then the plan stream, run
            // closed loop, unsure answers asked again (docs/design.md §7).
            exec: ExecConfig {
                heuristic: HeuristicKind::Ff,
                first_plan: Some((SearchKind::LazyGbfs, HeuristicKind::Ff)),
                mode: ExecMode::ClosedLoop,
                reask: Reask { below: 0.8, max: 2 },
                ..ExecConfig::default()
            },
            plan: PlanOptions::default(),
            maple: MapleConfig::default(),
            vlm: VlmConfig::default(),
            client: ClientConfig::default(),
            train_tasks: None,
            experiment: Experiment::default(),
            given: Vec::new(),
        }
    }
}

impl Settings {
    /// The defaults with the environment `env`'s own defaults on top (none for an unknown
    /// environment, which is refused where it is built).
    pub(crate) fn for_env(env: Option<&str>) -> Result<Settings, String> {
        let mut s = Settings::default();
        let Some(name) = env else { return Ok(s) };
        for &(key, value) in &env_defaults(name) {
            let k = keys::find(key).ok_or_else(|| format!("environment `{name}` sets unknown setting `{key}`"))?;
            k.set(&mut s, value).map_err(|e| format!("environment `{name}`'s default `{key} = {value}`: {e}"))?;
        }
        Ok(s)
    }

    /// Sets `key` from a config file or `--set`.
    pub(crate) fn set_given(&mut self, key: &'static Key, value: &str) -> Result<(), String> {
        key.set(self, value)?;
        if !self.given.contains(&key.name) {
            self.given.push(key.name);
        }
        Ok(())
    }

    /// Whether a config file or `--set` gave `key`.
    pub fn given(&self, key: &str) -> bool {
        self.given.contains(&key)
    }

    /// How evaluation plans: [`Settings::exec`], or the paper's protocol (only the stream,
    /// ties broken at random from `seed`, its heuristic and timeout unless set, every plan
    /// from the initial state).
    pub fn exec_config(&self, observe: bool, seed: u64) -> ExecConfig {
        let mut cfg = ExecConfig { observe, ..self.exec.clone() };
        if self.plan.protocol == Protocol::Paper {
            cfg.mode = ExecMode::Reset;
            cfg.first_plan = None;
            cfg.random_ties = Some(seed);
            if !self.given("plan.heuristic") {
                cfg.heuristic = self.plan.paper_heuristic;
            }
            if !self.given("plan.timeout") {
                cfg.plan_timeout = self.plan.paper_timeout;
            }
        }
        cfg
    }

    /// MAPLE's settings, seeded.
    pub fn maple_config(&self, seed: u64) -> MapleConfig {
        let mut cfg = self.maple.clone();
        cfg.seed = seed;
        cfg.fit.seed = seed;
        cfg
    }

    /// The VLM proposer's settings, seeded.
    pub fn vlm_config(&self, seed: u64) -> VlmConfig {
        VlmConfig { seed, ..self.vlm.clone() }
    }
}

/// The settings environment `name` gives other defaults, as (key, value).
pub fn env_defaults(name: &str) -> Vec<(&'static str, &'static str)> {
    match vispred_sim::make_env(name, &vispred_sim::EnvConfig::new()) {
        Ok(env) => env.setting_defaults().to_vec(),
        Err(_) => Vec::new(),
    }
}
