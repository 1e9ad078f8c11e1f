//! The simulated environments of vispred: the five worlds of the VisualPredicator paper —
//! Cover, Cover Heavy, Blocks, Coffee and Balance — behind [`vispred_core::Environment`].
//!
//! * [`world`]: kinematic 3D scenes (bodies with poses, a two-finger gripper on a stylised
//!   arm, attachments of held objects);
//! * [`render`]: a deterministic z-buffer rasterizer with Lambert shading and the reference's
//!   cameras, giving RGB, an exact per-object id mask, mask boxes, set-of-marks labels and PNG;
//! * [`envs`]: per environment its types (learner-visible and hidden features), skills as
//!   atomic transitions with the reference's success and failure rules and quirks, train/test
//!   task generators, a judge of the generic visual vocabulary, and ground truth ([`truth`])
//!   for every oracle predicate;
//! * the oracle and the paper's initial models as PDDL files (`models/<env>/{oracle,initial}`)
//!   and the oracle's perception programs (`models/<env>/oracle/predicates/*.star`), served as
//!   text by [`SimEnvironment::models`];
//! * [`make_env`]: the registry, configured by `env.*` settings ([`EnvConfig`]);
//! * [`LearnerView`]: an environment as a learner may see it — hidden features masked, the
//!   truth an opaque payload ([`reveal`] opens it for simulated perception's judge).
//!
//! Everything is deterministic: task generators and samplers draw from a seeded [`rng::Rng`],
//! and renders are byte-identical for equal states.

pub mod config;
pub mod envs;
pub mod render;
pub use vispred_core::rng;
pub mod truth;
pub mod view;
pub mod world;

pub use config::{ConfigError, EnvConfig, Value, ValueError};
pub use envs::{Models, Sim, SimEnvironment, World};
pub use truth::{GroundTruth, TruthClassifier, TruthError, TruthPredicate};
pub use view::{LearnerView, reveal};

/// The environment names in the paper's order (its tables list Cover, Blocks, Coffee, Cover
/// Heavy, Balance), which `vispred envs list`, sweeps and reports follow.
pub const ENV_NAMES: [&str; 5] = ["cover", "blocks", "coffee", "cover-heavy", "balance"];

pub type CoverEnv = Sim<envs::cover::Cover>;
pub type BlocksEnv = Sim<envs::blocks::BlocksWorld>;
pub type CoffeeEnv = Sim<envs::coffee::Coffee>;
pub type BalanceEnv = Sim<envs::balance::Balance>;

/// Builds environment `name` with `config`'s settings; unknown names, keys and bad values are
/// errors that say what is allowed.
pub fn make_env(name: &str, config: &EnvConfig) -> Result<Box<dyn SimEnvironment>, ConfigError> {
    use envs::cover::{Cover, Variant};
    Ok(match name {
        "cover" => Box::new(Sim::new(Cover::new(Variant::Cover, config)?)),
        "cover-heavy" => Box::new(Sim::new(Cover::new(Variant::Heavy, config)?)),
        "blocks" => Box::new(Sim::new(envs::blocks::BlocksWorld::new(config)?)),
        "coffee" => Box::new(Sim::new(envs::coffee::Coffee::new(config)?)),
        "balance" => Box::new(Sim::new(envs::balance::Balance::new(config)?)),
        _ => return Err(ConfigError::UnknownEnv { name: name.to_string(), known: ENV_NAMES.join(", ") }),
    })
}

/// The text of `vispred envs describe`: summary, types with their learner-visible and hidden
/// features, skills, and settings with their current values.
pub fn describe_text(env: &dyn vispred_core::Environment) -> String {
    use std::fmt::Write;
    let d = env.describe();
    let types = env.types();
    let mut out =
        format!("{}\n\n{}\n\ntypes (features the learner may read; hidden ones in brackets):\n", env.name(), d.summary);
    for t in types.ids().skip(1) {
        let feats: Vec<String> = types
            .ty(t)
            .features
            .iter()
            .map(|f| if f.visible { f.name.clone() } else { format!("[{}]", f.name) })
            .collect();
        let _ = writeln!(out, "  {}: {}", types.name(t), feats.join(", "));
    }
    out.push_str("skills:\n");
    for s in env.skills() {
        let params: Vec<&str> = s.params.iter().map(|&p| types.name(p)).collect();
        let _ = writeln!(out, "  {}({})", s.name, params.join(", "));
    }
    out.push_str("settings (--set KEY=VALUE):\n");
    for s in &d.settings {
        let _ = writeln!(out, "  {} = {}  ({})", s.key, s.value, s.doc);
    }
    out
}

/// One line per environment for `vispred envs list`.
pub fn env_summaries() -> Vec<(&'static str, String)> {
    ENV_NAMES
        .iter()
        .map(|&n| {
            // Every listed name builds with the default settings.
            let env = make_env(n, &EnvConfig::new()).expect("default settings are valid");
            let summary = env.describe().summary;
            let first = summary.split(". ").next().unwrap_or_default().trim_end_matches('.').to_string();
            (n, first)
        })
        .collect()
}
