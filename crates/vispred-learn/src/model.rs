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
    /// The environment it was learned on, as `model.json` records it.
    pub env: Option<String>,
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
    Ok(LearnedModel { domain, programs, predicates, env: None })
}

/// Writes `text` to `path` through a temporary file and a rename, so a crash never leaves
/// half a file.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), LearnError> {
    let tmp = path.with_extension(format!("{}.tmp", path.extension().and_then(|e| e.to_str()).unwrap_or("")));
    let io = |source: std::io::Error, p: &Path| LearnError::Write { path: p.to_path_buf(), source };
    {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp).map_err(|e| io(e, &tmp))?;
        f.write_all(text.as_bytes()).map_err(|e| io(e, &tmp))?;
        f.sync_all().map_err(|e| io(e, &tmp))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| io(e, path))
}

impl LearnedModel {
    /// Checks, before anything is written, that the model can be read back: every name keeps
    /// the identifier rule, every program's file is `NAME.star` of a predicate of the model
    /// (so no write leaves `predicates/`), and the domain's PDDL parses. Returns that PDDL.
    pub fn validate(&self) -> Result<String, LearnError> {
        for p in &self.predicates {
            check_entry(p, &self.domain)
                .map_err(|what| LearnError::Model(format!("predicate `{}`: {what}", shown(&p.name))))?;
        }
        for h in &self.domain.hlas {
            vispred_core::name::check_name(&h.name).map_err(|e| LearnError::Model(format!("HLA: {e}")))?;
        }
        for (file, _) in &self.programs {
            if !self.predicates.iter().any(|p| p.program.as_deref() == Some(file.as_str())) {
                return Err(LearnError::Model(format!("program `{}` belongs to no predicate", shown(file))));
            }
        }
        let text = vispred_plan::pddl::write_domain(&self.domain);
        vispred_plan::pddl::parse_domain(&text, "the model's domain.pddl")
            .map_err(|e| LearnError::Model(format!("the domain would not read back: {e}")))?;
        Ok(text)
    }

    /// Writes `dir/domain.pddl`, `dir/predicates/*.star` and `dir/model.json` (with `extra`
    /// merged into the JSON). Files are replaced atomically, programs no longer in the model
    /// are removed.
    pub fn write(&self, dir: &Path, extra: serde_json::Value) -> Result<(), LearnError> {
        let domain_text = self.validate()?;
        let pdir = dir.join("predicates");
        std::fs::create_dir_all(&pdir).map_err(|source| LearnError::Write { path: pdir.clone(), source })?;
        write_atomic(&dir.join("domain.pddl"), &domain_text)?;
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

/// The largest number of predicates a `model.json` may list.
pub const MAX_MODEL_PREDICATES: usize = 10_000;

/// Reads a model folder written by [`LearnedModel::write`]: `domain.pddl`, `model.json` (which
/// predicates are given, which have programs) and the programs under `predicates/`. A model
/// folder may come from anywhere, so everything is checked before anything is used: files are
/// read only inside the folder (no absolute path, no `..`, no symlink out of it, regular files
/// only, each under its size cap), every name keeps the identifier rule, and `model.json`
/// agrees with `domain.pddl` on each predicate's kind and parameter types. Errors name the file.
pub fn load_model(dir: &Path) -> Result<LearnedModel, LearnError> {
    use vispred_core::input::{Cap, read_within};
    let domain_path = dir.join("domain.pddl");
    let domain = vispred_plan::pddl::parse_domain(
        &read_within(dir, "domain.pddl", Cap::PDDL)?,
        &domain_path.display().to_string(),
    )
    .map_err(|e| LearnError::Model(e.to_string()))?;
    let json_path = dir.join("model.json");
    let bad = |what: String| LearnError::Model(format!("{}: {what}", json_path.display()));
    let json: serde_json::Value =
        serde_json::from_str(&read_within(dir, "model.json", Cap::JSON)?).map_err(|e| bad(e.to_string()))?;
    let predicates: Vec<PredicateInfo> =
        serde_json::from_value(json["predicates"].clone()).map_err(|e| bad(format!("`predicates`: {e}")))?;
    if predicates.len() > MAX_MODEL_PREDICATES {
        return Err(bad(format!("{} predicates; a model has at most {MAX_MODEL_PREDICATES}", predicates.len())));
    }
    let env = match &json["env"] {
        serde_json::Value::Null => None,
        serde_json::Value::String(e) => {
            vispred_core::name::check_name(e).map_err(|err| bad(format!("`env`: {err}")))?;
            Some(e.clone())
        }
        _ => return Err(bad("`env` is not a string".into())),
    };
    let pdir = dir.join("predicates");
    let mut programs = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for p in &predicates {
        check_entry(p, &domain).map_err(|what| bad(format!("predicate `{}`: {what}", shown(&p.name))))?;
        if !seen.insert(p.name.to_ascii_lowercase()) {
            return Err(bad(format!("predicate `{}` is listed twice", p.name)));
        }
        if let Some(file) = &p.program {
            programs.push((file.clone(), read_within(&pdir, file, Cap::PROGRAM)?));
        }
    }
    Ok(LearnedModel { domain, programs, predicates, env })
}

/// Outside text as a message may show it.
fn shown(name: &str) -> String {
    vispred_core::text::for_message(name, 64)
}

/// What is wrong with one `model.json` entry, checked against `domain.pddl`.
fn check_entry(p: &PredicateInfo, domain: &Domain) -> Result<(), String> {
    vispred_core::name::check_name(&p.name).map_err(|e| e.to_string())?;
    let Some(id) = domain.predicates.get(&p.name) else {
        return Err("is not in domain.pddl".into());
    };
    let pred = domain.predicates.pred(id);
    let declared: Vec<&str> = pred.params.iter().map(|&t| domain.types.name(t)).collect();
    let same =
        declared.len() == p.params.len() && declared.iter().zip(&p.params).all(|(a, b)| a.eq_ignore_ascii_case(b));
    if !same {
        return Err(format!(
            "`params` [{}] differ from domain.pddl's ({})",
            p.params.iter().map(|t| shown(t)).collect::<Vec<_>>().join(", "),
            declared.join(", ")
        ));
    }
    let derived = pred.kind == PredicateKind::Derived;
    match p.kind.as_str() {
        "given" | "primitive" if derived => return Err(format!("is `{}` here but derived in domain.pddl", p.kind)),
        "derived" if !derived => return Err("is `derived` here but has no :derived rule in domain.pddl".into()),
        "given" | "primitive" | "derived" => {}
        other => return Err(format!("`kind` is `{}`; it is one of given, primitive, derived", shown(other))),
    }
    match (&p.program, p.kind.as_str()) {
        (Some(file), "primitive") => check_program_file(file, &p.name),
        (None, "primitive") => Err("is a learned primitive without a `program`".into()),
        (Some(_), _) => Err(format!("is `{}` and so has no `program`", p.kind)),
        (None, _) => Ok(()),
    }
}

/// A program's file name is its predicate's name with `.star`: a plain file name, so writing
/// the model elsewhere can never reach outside `predicates/`.
fn check_program_file(file: &str, name: &str) -> Result<(), String> {
    match file.strip_suffix(".star") {
        Some(stem) if stem.eq_ignore_ascii_case(name) => Ok(()),
        _ => Err(format!("`program` is `{}`; it must be `{name}.star`", shown(file))),
    }
}
