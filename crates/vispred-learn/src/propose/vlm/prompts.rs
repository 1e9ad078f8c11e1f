//! The proposer's prompts (docs/design.md §3.3), one template file each under `prompts/`, filled by
//! [`vispred_perception::vlm::template::render`] (strict both ways: every field filled,
//! every value used). A prompt keeps its template's name for the provenance of what it made.

use vispred_core::TypeTable;
use vispred_perception::vlm::template::{TemplateError, render};

/// A prompt that could not be filled: a template missing, or one whose fields and values
/// disagree (a bug in the code or the template file, never in outside input).
#[derive(Debug, thiserror::Error)]
pub enum PromptError {
    #[error("no prompt template `{0}`")]
    Missing(&'static str),
    #[error("prompt template `{name}`")]
    Render {
        name: &'static str,
        #[source]
        source: TemplateError,
    },
}

/// A filled prompt and the template it came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Prompt {
    pub template: &'static str,
    pub text: String,
}

/// Each template: its name and text.
pub const TEMPLATES: [(&str, &str); 8] = [
    ("s1_properties", include_str!("../../../prompts/s1_properties.txt")),
    ("s1_specs", include_str!("../../../prompts/s1_specs.txt")),
    ("s2_specs", include_str!("../../../prompts/s2_specs.txt")),
    ("s3_specs", include_str!("../../../prompts/s3_specs.txt")),
    ("code", include_str!("../../../prompts/code.txt")),
    ("rules", include_str!("../../../prompts/rules.txt")),
    ("repair", include_str!("../../../prompts/repair.txt")),
    ("repair_specs", include_str!("../../../prompts/repair_specs.txt")),
];

fn fill(name: &'static str, values: &[(&str, &str)]) -> Result<Prompt, PromptError> {
    let (_, text) = TEMPLATES.iter().find(|(n, _)| *n == name).ok_or(PromptError::Missing(name))?;
    let text = render(text, values).map_err(|source| PromptError::Render { name, source })?;
    Ok(Prompt { template: name, text })
}

/// S1 step 0: properties that tell successes from failures (sent with the block's images).
pub fn s1_properties(types: &TypeTable, performance: &str) -> Result<Prompt, PromptError> {
    fill("s1_properties", &[("types", &type_names(types)), ("performance", performance)])
}

/// S1 step 1, in the same chat: the properties as predicate specs.
pub fn s1_specs(types: &TypeTable) -> Result<Prompt, PromptError> {
    fill("s1_specs", &[("types", &type_names(types))])
}

/// S2: specs of preconditions and effects from before/after states; `predicates` are the
/// selected predicates' signatures.
pub fn s2_specs(types: &TypeTable, predicates: &[String], performance: &str) -> Result<Prompt, PromptError> {
    fill(
        "s2_specs",
        &[("predicates", &predicates.join(", ")), ("types", &type_names(types)), ("performance", performance)],
    )
}

/// S3: logical concepts over `predicates` (each `Signature: meaning`), text only.
pub fn s3_specs(types: &TypeTable, predicates: &[String]) -> Result<Prompt, PromptError> {
    fill("s3_specs", &[("predicates", &predicates.join("\n")), ("types", &type_names(types))])
}

/// What code synthesis is given besides the specs.
pub struct CodeContext<'a> {
    /// Signatures of the predicates the robot has.
    pub predicates: &'a [String],
    /// Full programs of some of them, as examples (a program cannot call another).
    pub examples: &'a [String],
    /// The states the block showed, as written there.
    pub states: &'a [String],
}

/// Step 2: a program per spec.
pub fn code(types: &TypeTable, ctx: &CodeContext<'_>, specs: &[String]) -> Result<Prompt, PromptError> {
    let examples = if ctx.examples.is_empty() {
        String::new()
    } else {
        let blocks: Vec<String> = ctx.examples.iter().map(|p| format!("```python\n{}```", ensure_newline(p))).collect();
        format!("Programs the robot already has, as examples:\n\n{}", blocks.join("\n\n"))
    };
    fill(
        "code",
        &[
            ("types", &type_features(types)),
            ("predicates", &ctx.predicates.join("\n")),
            ("examples", &examples),
            ("states", &ctx.states.join("\n")),
            ("specs", &specs.join("\n")),
        ],
    )
}

/// Step 3: specs of derived predicates as `:derived` rules over `predicates` (signatures).
pub fn rules(types: &TypeTable, predicates: &[String], specs: &[String]) -> Result<Prompt, PromptError> {
    fill(
        "rules",
        &[("predicates", &predicates.join("\n")), ("types", &type_names(types)), ("specs", &specs.join("\n"))],
    )
}

/// The repair round: each problem on its own line.
pub fn repair(errors: &[String]) -> Result<Prompt, PromptError> {
    let list: Vec<String> = errors.iter().map(|e| format!("- {e}")).collect();
    fill("repair", &[("errors", &list.join("\n"))])
}

/// The spec repair round: each unusable spec line with why.
pub fn repair_specs(problems: &[String]) -> Result<Prompt, PromptError> {
    let list: Vec<String> = problems.iter().map(|e| format!("- {e}")).collect();
    fill("repair_specs", &[("errors", &list.join("\n"))])
}

/// The type names, comma-separated (`object` left out).
pub fn type_names(types: &TypeTable) -> String {
    types.ids().map(|t| types.name(t)).filter(|n| *n != "object").collect::<Vec<_>>().join(", ")
}

/// Each type with its learner-visible features, one per line.
pub fn type_features(types: &TypeTable) -> String {
    types
        .ids()
        .filter(|&t| types.name(t) != "object")
        .map(|t| {
            let ty = types.ty(t);
            let features: Vec<&str> = ty.features.iter().filter(|f| f.visible).map(|f| f.name.as_str()).collect();
            let parent = ty.parent.map(|p| types.name(p)).filter(|p| *p != "object");
            let kind = parent.map_or(String::new(), |p| format!(" (a kind of {p})"));
            if features.is_empty() {
                format!("- {}{kind}: no features", ty.name)
            } else {
                format!("- {}{kind}: {}", ty.name, features.join(", "))
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn ensure_newline(s: &str) -> String {
    if s.ends_with('\n') { s.to_string() } else { format!("{s}\n") }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn types() -> TypeTable {
        super::super::tests::blocks_types()
    }

    #[test]
    fn every_template_fills_and_keeps_its_name() {
        let t = types();
        let sigs = vec!["Atop(?a: block, ?b: block)".to_string()];
        let prompts = [
            s1_properties(&t, "Skill Pick: ...").unwrap(),
            s1_specs(&t).unwrap(),
            s2_specs(&t, &sigs, "Skill Pick: ...").unwrap(),
            s3_specs(&t, &["Atop(?a: block, ?b: block): a is directly on b".into()]).unwrap(),
            code(&t, &CodeContext { predicates: &sigs, examples: &[], states: &[] }, &["Bare(?b: block): x".into()])
                .unwrap(),
            rules(&t, &sigs, &["Above(?a: block, ?b: block): on, or above what a is on".into()]).unwrap(),
            repair(&["proposal:3:5: syntax error".into()]).unwrap(),
            repair_specs(&["line 2 `IsRed(?c: colour)`: type `colour` does not exist".into()]).unwrap(),
        ];
        let names: Vec<&str> = prompts.iter().map(|p| p.template).collect();
        assert_eq!(names, TEMPLATES.map(|(n, _)| n));
        for p in &prompts {
            assert!(!p.text.contains("{{"), "{} left a field: {}", p.template, p.text);
        }
        assert!(prompts[6].text.contains("- proposal:3:5: syntax error"));
    }

    /// The examples the prompts teach with are code our runtime loads.
    #[test]
    fn the_prompts_examples_are_valid_programs_and_rules() {
        use crate::propose::vlm::reply::{Piece, extract};
        let mut types = TypeTable::new();
        types.add_with_features("crane", None, vec![vispred_core::Feature::visible("hook_height")]).unwrap();
        let crate_ty = types.add_with_features("crate", None, vec![]).unwrap();
        let mut given = vispred_core::PredicateTable::new();
        let resting = vispred_core::Predicate {
            name: "Resting".into(),
            params: vec![crate_ty, crate_ty],
            param_names: Vec::new(),
            kind: vispred_core::PredicateKind::Primitive,
        };
        given.add(resting).unwrap();
        let mut pool = crate::candidate::Pool::new(std::sync::Arc::new(types), &given);
        let code = extract(TEMPLATES[4].1);
        let [Piece::Program(program), Piece::Rule(rule)] = &code.pieces[..] else { panic!("{:?}", code.pieces) };
        crate::propose::vlm::check::check_program(program, &pool, &vispred_nsp::Limits::default()).unwrap();
        crate::propose::vlm::check::check_rule(rule, &pool).unwrap();
        let rules = extract(TEMPLATES[5].1);
        assert_eq!(rules.pieces.len(), 2, "{:?}", rules.pieces);
        for piece in &rules.pieces {
            let Piece::Rule(rule) = piece else { panic!("{piece:?}") };
            let checked = crate::propose::vlm::check::check_rule(rule, &pool).unwrap();
            pool.add(crate::candidate::Candidate {
                name: checked.name,
                params: checked.params,
                template: checked.template,
                cost: 1.0,
                provenance: crate::candidate::Provenance { origin: "test".into(), ..Default::default() },
            })
            .unwrap();
        }
    }

    #[test]
    fn code_synthesis_documents_the_api_and_shows_only_visible_features() {
        let t = types();
        let example = "# Atop(?a: block, ?b: block) — a on b\ndef holds(state, objects):\n    return True";
        let p = code(
            &t,
            &CodeContext {
                predicates: &["Atop(?a: block, ?b: block)".into()],
                examples: &[example.into()],
                states: &[],
            },
            &["Bare(?b: block): nothing is on the block".into()],
        )
        .unwrap();
        for api in ["state.get(", "state.get_objects(", "state.crop_to_objects(", "state.evaluate_simple_assertion("] {
            assert!(p.text.contains(api), "{api} is documented");
        }
        assert!(p.text.contains("- block: pose_z") && !p.text.contains("colour"), "{}", p.text);
        assert!(p.text.contains("```python\n# Atop(?a: block, ?b: block) — a on b\n"), "{}", p.text);
        assert!(p.text.contains("Bare(?b: block): nothing is on the block"));
    }
}
