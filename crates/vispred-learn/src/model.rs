//! A learned model: a PDDL domain (the given and selected predicates, the derived rules, the
//! HLAs) plus a perception program per learned primitive, with each predicate's provenance.
//! It is written as a folder — `domain.pddl`, `predicates/*.star`, `model.json` — that
//! `vispred plan` and `vispred eval --model` read back.

use std::path::Path;

use serde::{Deserialize, Serialize};
use vispred_core::{Domain, Objects, Predicate, PredicateId, PredicateKind, PredicateTable};

use crate::candidate::{CandId, Pool, Template};
use crate::error::LearnError;
use crate::hla::LearnedHla;

/// The model's predicates: `set` with its dependencies and every predicate an HLA uses, in
/// pool order.
pub fn model_predicates(pool: &Pool, set: &[CandId], hlas: &[LearnedHla]) -> Vec<CandId> {
    let mut preds: Vec<CandId> = set.to_vec();
    for h in hlas {
        preds.extend(h.pre.iter().chain(&h.add).chain(&h.del).map(|a| a.pred.0));
    }
    pool.closure(&preds)
}

/// A PDDL domain for `set` and `hlas`, and the map from pool predicate ids to its ids.
pub fn model_domain(
    pool: &Pool,
    set: &[CandId],
    hlas: &[LearnedHla],
) -> Result<(Domain, impl Fn(PredicateId) -> Option<PredicateId> + use<>), LearnError> {
    let preds = model_predicates(pool, set, hlas);
    let mut table = PredicateTable::new();
    let mut map = vec![None; pool.len()];
    for &c in &preds {
        let cand = pool.get(c);
        let kind = if cand.template.is_derived() { PredicateKind::Derived } else { PredicateKind::Primitive };
        let id = table
            .add(Predicate { name: cand.name.clone(), params: cand.params.clone(), param_names: Vec::new(), kind })
            .map_err(|e| LearnError::Model(e.to_string()))?;
        map[c as usize] = Some(id);
    }
    let types = (**pool.types()).clone();
    let mut rules = Vec::new();
    for &c in &preds {
        if let Template::Derived { rule, .. } = &pool.get(c).template {
            let source = pool.get(c).name.clone();
            let (forms, _) =
                vispred_core::sexpr::parse_all(rule, &source).map_err(|e| LearnError::Model(e.to_string()))?;
            let form = forms.first().ok_or_else(|| LearnError::Model(format!("`{source}` has an empty rule")))?;
            let r = vispred_core::derived::parse_derived_form(form, &source, &types, &table, &Objects::new())
                .map_err(|e| LearnError::Model(e.to_string()))?;
            rules.push(r);
        }
    }
    let derived = vispred_core::DerivedSet::new(rules, &table).map_err(|e| LearnError::Model(e.to_string()))?;
    let to_model = move |p: PredicateId| map.get(p.index()).copied().flatten();
    let mut names: Vec<String> = Vec::new();
    let mut out_hlas = Vec::new();
    for h in hlas {
        let k = names.iter().filter(|n| **n == h.skill).count();
        names.push(h.skill.clone());
        let name = format!("{}{k}", h.skill);
        let hla = h
            .to_hla(&name, &types, &to_model)
            .ok_or_else(|| LearnError::Model(format!("HLA {name} uses a predicate outside the model")))?;
        out_hlas.push(hla);
    }
    let mut domain = Domain {
        name: "learned".into(),
        requirements: Vec::new(),
        types,
        constants: Objects::new(),
        predicates: table,
        derived,
        hlas: out_hlas,
        functions: Vec::new(),
    };
    domain.requirements = vispred_plan::pddl::needed_requirements(&domain);
    Ok((domain, to_model))
}

/// What `model.json` says of one predicate.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PredicateInfo {
    pub name: String,
    pub params: Vec<String>,
    /// `given`, `primitive` or `derived`.
    pub kind: String,
    pub origin: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strategy: Option<String>,
    pub iteration: usize,
    /// For a model's proposal: the prompt template and the reply's hash (its transcript entry).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prompt: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reply: Option<String>,
    pub cost: f64,
    /// The perception program's file under `predicates/`, for learned primitives.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub program: Option<String>,
    /// The `:derived` rule, for derived predicates.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rule: Option<String>,
    /// Whether selection chose it (otherwise an HLA or a rule needs it).
    pub selected: bool,
}

/// A learned model ready to be written.
#[derive(Clone, Debug)]
pub struct LearnedModel {
    pub domain: Domain,
    /// (file name, source) of every learned primitive's program.
    pub programs: Vec<(String, String)>,
    pub predicates: Vec<PredicateInfo>,
}

/// The model of `set` and `hlas`, named `name`.
pub fn build_model(pool: &Pool, set: &[CandId], hlas: &[LearnedHla], name: &str) -> Result<LearnedModel, LearnError> {
    let (mut domain, _) = model_domain(pool, set, hlas)?;
    domain.name = name.to_string();
    let types = pool.types();
    let mut programs = Vec::new();
    let mut predicates = Vec::new();
    for c in model_predicates(pool, set, hlas) {
        let cand = pool.get(c);
        let (kind, program, rule) = match &cand.template {
            Template::Given => ("given", None, None),
            Template::Derived { rule, .. } => ("derived", None, Some(rule.clone())),
            _ => {
                let file = format!("{}.star", cand.name);
                if let Some(src) = cand.star_source(types) {
                    programs.push((file.clone(), src));
                }
                ("primitive", Some(file), None)
            }
        };
        predicates.push(PredicateInfo {
            name: cand.name.clone(),
            params: cand.params.iter().map(|&t| types.name(t).to_string()).collect(),
            kind: kind.into(),
            origin: cand.provenance.origin.clone(),
            strategy: cand.provenance.strategy.clone(),
            iteration: cand.provenance.iteration,
            prompt: cand.provenance.prompt.clone(),
            reply: cand.provenance.reply.clone(),
            cost: cand.cost,
            program,
            rule,
            selected: set.contains(&c),
        });
    }
    Ok(LearnedModel { domain, programs, predicates })
}

/// Writes `text` to `path` through a temporary file and a rename, so a crash never leaves
/// half a file.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), LearnError> {
    let tmp = path.with_extension(format!("{}.tmp", path.extension().and_then(|e| e.to_str()).unwrap_or("")));
    let io = |e: std::io::Error, p: &Path| LearnError::Io(format!("cannot write {}: {e}", p.display()));
    {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp).map_err(|e| io(e, &tmp))?;
        f.write_all(text.as_bytes()).map_err(|e| io(e, &tmp))?;
        f.sync_all().map_err(|e| io(e, &tmp))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| io(e, path))
}

impl LearnedModel {
    /// Writes `dir/domain.pddl`, `dir/predicates/*.star` and `dir/model.json` (with `extra`
    /// merged into the JSON). Files are replaced atomically, programs no longer in the model
    /// are removed.
    pub fn write(&self, dir: &Path, extra: serde_json::Value) -> Result<(), LearnError> {
        let pdir = dir.join("predicates");
        std::fs::create_dir_all(&pdir).map_err(|e| LearnError::Io(format!("cannot create {}: {e}", pdir.display())))?;
        write_atomic(&dir.join("domain.pddl"), &vispred_plan::pddl::write_domain(&self.domain))?;
        for (file, src) in &self.programs {
            write_atomic(&pdir.join(file), src)?;
        }
        if let Ok(entries) = std::fs::read_dir(&pdir) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().to_string();
                if name.ends_with(".star") && !self.programs.iter().any(|(f, _)| *f == name) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
        let mut json = serde_json::json!({
            "domain": "domain.pddl",
            "predicates": self.predicates,
            "hlas": self.domain.hlas.iter().map(|h| h.name.clone()).collect::<Vec<_>>(),
        });
        if let (Some(obj), serde_json::Value::Object(more)) = (json.as_object_mut(), extra) {
            obj.extend(more);
        }
        write_atomic(&dir.join("model.json"), &serde_json::to_string_pretty(&json).expect("JSON values serialise"))
    }
}

/// Reads a model folder written by [`LearnedModel::write`]: `domain.pddl`, `model.json` (which
/// predicates are given, which have programs) and the programs under `predicates/`. Errors
/// name the file.
pub fn load_model(dir: &Path) -> Result<LearnedModel, LearnError> {
    let read =
        |p: &Path| std::fs::read_to_string(p).map_err(|e| LearnError::Io(format!("cannot read {}: {e}", p.display())));
    let domain_path = dir.join("domain.pddl");
    let domain = vispred_plan::pddl::parse_domain(&read(&domain_path)?, &domain_path.display().to_string())
        .map_err(|e| LearnError::Model(e.to_string()))?;
    let json_path = dir.join("model.json");
    let json: serde_json::Value = serde_json::from_str(&read(&json_path)?)
        .map_err(|e| LearnError::Model(format!("{}: {e}", json_path.display())))?;
    let predicates: Vec<PredicateInfo> = serde_json::from_value(json["predicates"].clone())
        .map_err(|e| LearnError::Model(format!("{}: `predicates`: {e}", json_path.display())))?;
    let mut programs = Vec::new();
    for p in &predicates {
        if domain.predicates.get(&p.name).is_none() {
            return Err(LearnError::Model(format!(
                "{}: predicate `{}` is not in {}",
                json_path.display(),
                p.name,
                domain_path.display()
            )));
        }
        if let Some(file) = &p.program {
            let path = dir.join("predicates").join(file);
            programs.push((file.clone(), read(&path)?));
        }
    }
    Ok(LearnedModel { domain, programs, predicates })
}
