//! Prompt templates: text files under version control with `{{name}}` fields.

/// Fills `{{name}}` fields. Every field must be given a value and every value must
/// be used, so a template and its caller cannot drift apart silently.
pub fn render(template: &str, values: &[(&str, &str)]) -> Result<String, String> {
    let mut out = String::with_capacity(template.len() + 256);
    let mut used = vec![false; values.len()];
    let mut rest = template;
    while let Some(start) = rest.find("{{") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let end = after
            .find("}}")
            .ok_or_else(|| format!("unclosed field near `{}`", &rest[start..(start + 20).min(rest.len())]))?;
        let name = after[..end].trim();
        let (i, (_, v)) = values
            .iter()
            .enumerate()
            .find(|(_, (k, _))| *k == name)
            .ok_or_else(|| format!("no value for field `{{{{{name}}}}}`"))?;
        used[i] = true;
        out.push_str(v);
        rest = &after[end + 2..];
    }
    out.push_str(rest);
    if let Some(i) = used.iter().position(|u| !u) {
        return Err(format!("the template has no field `{{{{{}}}}}`", values[i].0));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::render;

    #[test]
    fn fills_and_checks_fields() {
        assert_eq!(render("a {{x}} b {{ y }}", &[("x", "1"), ("y", "2")]).unwrap(), "a 1 b 2");
        assert!(render("a {{x}}", &[]).unwrap_err().contains("no value for field `{{x}}`"));
        assert!(render("a", &[("x", "1")]).unwrap_err().contains("no field `{{x}}`"));
        assert!(render("a {{x", &[("x", "1")]).unwrap_err().contains("unclosed"));
    }
}
