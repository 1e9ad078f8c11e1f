//! Prompt templates: text files under version control with `{{name}}` fields.

/// Why a template and its values do not fit together.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum TemplateError {
    /// A `{{` without its `}}`; `near` is the template from there (20 bytes at most).
    #[error("unclosed field near `{near}`")]
    Unclosed { near: String },
    /// The template has a field no value was given for.
    #[error("no value for field `{{{{{field}}}}}`")]
    NoValue { field: String },
    /// A value was given for a field the template does not have.
    #[error("the template has no field `{{{{{field}}}}}`")]
    NoField { field: String },
}

/// Fills `{{name}}` fields. Every field must be given a value and every value must
/// be used, so a template and its caller cannot drift apart silently.
pub fn render(template: &str, values: &[(&str, &str)]) -> Result<String, TemplateError> {
    let mut out = String::with_capacity(template.len() + 256);
    let mut used = vec![false; values.len()];
    let mut rest = template;
    while let Some(start) = rest.find("{{") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let end =
            after.find("}}").ok_or_else(|| TemplateError::Unclosed { near: prefix(&rest[start..], 20).to_string() })?;
        let name = after[..end].trim();
        let (i, (_, v)) = values
            .iter()
            .enumerate()
            .find(|(_, (k, _))| *k == name)
            .ok_or_else(|| TemplateError::NoValue { field: name.to_string() })?;
        used[i] = true;
        out.push_str(v);
        rest = &after[end + 2..];
    }
    out.push_str(rest);
    if let Some(i) = used.iter().position(|u| !u) {
        return Err(TemplateError::NoField { field: values[i].0.to_string() });
    }
    Ok(out)
}

/// The longest start of `s` of at most `max` bytes that ends on a character boundary.
fn prefix(s: &str, max: usize) -> &str {
    let end = (0..=max.min(s.len())).rev().find(|&i| s.is_char_boundary(i)).unwrap_or(0);
    &s[..end]
}

#[cfg(test)]
mod tests {
    use super::{TemplateError, render};

    #[test]
    fn fills_and_checks_fields() {
        assert_eq!(render("a {{x}} b {{ y }}", &[("x", "1"), ("y", "2")]).unwrap(), "a 1 b 2");
        let e = render("a {{x}}", &[]).unwrap_err();
        assert_eq!(e, TemplateError::NoValue { field: "x".into() });
        assert!(e.to_string().contains("no value for field `{{x}}`"), "{e}");
        let e = render("a", &[("x", "1")]).unwrap_err();
        assert_eq!(e, TemplateError::NoField { field: "x".into() });
        assert!(e.to_string().contains("no field `{{x}}`"), "{e}");
        let e = render("a {{x", &[("x", "1")]).unwrap_err();
        assert_eq!(e, TemplateError::Unclosed { near: "{{x".into() });
        assert!(e.to_string().contains("unclosed"), "{e}");
        // The quoted part never cuts a character in two.
        let e = render("{{ ééééééééééééééééé", &[]).unwrap_err();
        assert_eq!(e, TemplateError::Unclosed { near: format!("{{{{ {}", "é".repeat(8)) });
    }
}
