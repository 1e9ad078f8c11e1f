//! ARCHITECTURE.md stays exact: every repository path it names exists.
//!
//! What counts as a path is a code span (`...`) outside fenced blocks that
//! - starts at the repository root (`crates/...`, `docs/...`, `scripts/...`, `benchmarks/...`,
//!   `examples/...`, `.ci/...`, or a file at the root such as `README.md`): it must exist
//!   there;
//! - ends in `.rs`, or holds a `/` and ends in a file extension: some file of the crate whose
//!   section (`## vispred-core`, ..., `## vispred (binary)`) names it must end with that path —
//!   outside a crate's section, some file of any crate;
//! - ends in `/` inside a crate's section: some folder of that crate must end with it.
//!
//! `<name>` and `*` stand for any one path segment, `{a,b}` for either. A few spans name the
//! files of run directories and model folders, not of the repository; they are listed in
//! `NOT_REPOSITORY_PATHS`.

use std::path::{Path, PathBuf};

/// Spans that look like paths but name what vispred writes (a learned model's folder).
const NOT_REPOSITORY_PATHS: &[&str] = &["predicates/*.star", "predicates/"];

/// Top-level folders whose paths are written from the root.
const ROOT_FOLDERS: &[&str] =
    &["crates/", "docs/", "scripts/", "benchmarks/", "examples/", "configs/", ".ci/", "python/"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every file and folder under `dir`, as paths relative to the root with `/`, folders ending
/// in `/`; build output and hidden folders are left out.
fn walk(root: &Path, dir: &Path, out: &mut Vec<String>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if name == "target" || name.starts_with('.') {
            continue;
        }
        let rel = path.strip_prefix(root).unwrap().to_string_lossy().replace('\\', "/");
        if path.is_dir() {
            out.push(format!("{rel}/"));
            walk(root, &path, out);
        } else {
            out.push(rel);
        }
    }
}

/// The code spans of `text` outside fenced blocks, with the heading of the section each is
/// in.
fn spans(text: &str) -> Vec<(String, String)> {
    let mut prose = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced {
            prose.push_str(line);
            prose.push('\n');
        }
    }
    let (mut out, mut section) = (Vec::new(), String::new());
    let mut rest = prose.as_str();
    while !rest.is_empty() {
        let tick = rest.find('`');
        let heading = rest.find("\n## ");
        match (tick, heading) {
            (_, Some(h)) if tick.is_none_or(|t| h < t) => {
                let line = &rest[h + 4..];
                section = line[..line.find('\n').unwrap_or(line.len())].trim().to_string();
                rest = &rest[h + 4..];
            }
            (Some(t), _) => {
                let after = &rest[t + 1..];
                let Some(end) = after.find('`') else { break };
                out.push((section.clone(), after[..end].to_string()));
                rest = &after[end + 1..];
            }
            _ => break,
        }
    }
    out
}

/// `{a,b}` alternatives spelled out.
fn expand(pattern: &str) -> Vec<String> {
    let (Some(open), Some(close)) = (pattern.find('{'), pattern.find('}')) else { return vec![pattern.to_string()] };
    pattern[open + 1..close]
        .split(',')
        .flat_map(|alt| expand(&format!("{}{alt}{}", &pattern[..open], &pattern[close + 1..])))
        .collect()
}

/// One segment against a pattern segment: `<name>` and `*` match any run of characters.
fn segment_matches(pattern: &str, name: &str) -> bool {
    let mut glob = String::new();
    let mut in_angle = false;
    for c in pattern.chars() {
        match c {
            '<' => in_angle = true,
            '>' => {
                in_angle = false;
                glob.push('*');
            }
            _ if in_angle => {}
            _ => glob.push(c),
        }
    }
    let parts: Vec<&str> = glob.split('*').collect();
    if parts.len() == 1 {
        return glob == name;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !name.starts_with(first) || !name[first.len()..].ends_with(last) || name.len() < first.len() + last.len() {
        return false;
    }
    let mut at = first.len();
    let end = name.len() - last.len();
    for part in &parts[1..parts.len() - 1] {
        match name[at..end].find(part) {
            Some(i) => at += i + part.len(),
            None => return false,
        }
    }
    true
}

/// Whether `path`'s last segments match `pattern`'s (all of them if `whole`).
fn path_matches(pattern: &str, path: &str, whole: bool) -> bool {
    let folder = pattern.ends_with('/');
    if folder != path.ends_with('/') {
        return false;
    }
    let want: Vec<&str> = pattern.trim_end_matches('/').split('/').collect();
    let have: Vec<&str> = path.trim_end_matches('/').split('/').collect();
    if have.len() < want.len() || (whole && have.len() != want.len()) {
        return false;
    }
    want.iter().rev().zip(have.iter().rev()).all(|(w, h)| segment_matches(w, h))
}

/// The crate folder a section heading is about (`vispred (binary)` is `crates/vispred`).
fn crate_of(section: &str) -> Option<String> {
    let name = section.split_whitespace().next()?;
    let dir = format!("crates/{name}/");
    root().join(&dir).is_dir().then_some(dir)
}

fn is_pathlike(span: &str) -> bool {
    !span.is_empty() && span.chars().all(|c| c.is_ascii_alphanumeric() || "_-./<>*{},".contains(c))
}

fn has_extension(span: &str) -> bool {
    let last = span.rsplit('/').next().unwrap_or("");
    last.rfind('.').is_some_and(|i| i > 0 && last[i + 1..].chars().all(|c| c.is_ascii_alphanumeric()))
}

/// Why `span` in `section` names no existing path, or `None` if it does or is not a path.
fn missing(section: &str, span: &str, all: &[String]) -> Option<String> {
    if !is_pathlike(span) || NOT_REPOSITORY_PATHS.contains(&span) {
        return None;
    }
    let at_root = ROOT_FOLDERS.iter().any(|f| span.starts_with(f))
        || (!span.contains('/') && span.ends_with(".md") && root().join(span).is_file());
    let scope = crate_of(section);
    let (whole, within) = if at_root {
        (true, String::new())
    } else if span.ends_with(".rs") || (span.contains('/') && has_extension(span)) {
        (false, scope.clone().unwrap_or_else(|| "crates/".into()))
    } else if span.ends_with('/') && scope.is_some() {
        (false, scope.clone().unwrap())
    } else {
        return None;
    };
    let found = expand(span).iter().all(|alt| {
        let alt = if at_root && root().join(alt.trim_end_matches('/')).is_dir() && !alt.ends_with('/') {
            format!("{alt}/")
        } else {
            alt.clone()
        };
        all.iter().any(|p| p.starts_with(&within) && path_matches(&alt, p, whole))
    });
    (!found).then(|| {
        let place = if at_root { "the repository root".to_string() } else { within };
        format!("[{section}] `{span}`: nothing under {place} matches")
    })
}

#[test]
fn every_path_architecture_md_names_exists() {
    let root = root();
    let text = std::fs::read_to_string(root.join("ARCHITECTURE.md")).unwrap();
    let mut all = Vec::new();
    walk(&root, &root, &mut all);
    all.extend([".ci/", ".ci/run"].iter().filter(|p| root.join(p).exists()).map(|p| p.to_string()));
    let spans = spans(&text);
    assert!(spans.len() > 100, "ARCHITECTURE.md read: {} code spans", spans.len());
    let stale: Vec<String> = spans.iter().filter_map(|(section, span)| missing(section, span, &all)).collect();
    assert!(stale.is_empty(), "ARCHITECTURE.md names paths that do not exist:\n{}", stale.join("\n"));
}

#[test]
fn no_path_is_split_across_lines() {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let split: Vec<String> = spans(&text)
        .into_iter()
        .filter(|(_, s)| s.contains('\n') && is_pathlike(&s.split_whitespace().collect::<String>()))
        .map(|(section, s)| format!("[{section}] `{}`", s.replace('\n', "⏎")))
        .collect();
    assert!(split.is_empty(), "a path split across lines is not checked: {split:?}");
}

#[test]
fn the_checker_finds_what_is_missing() {
    let all: Vec<String> = [
        "crates/",
        "crates/a/",
        "crates/a/src/",
        "crates/a/src/x.rs",
        "crates/a/src/envs/",
        "crates/a/src/envs/cover/",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    assert!(path_matches("x.rs", "crates/a/src/x.rs", false));
    assert!(path_matches("src/x.rs", "crates/a/src/x.rs", false));
    assert!(!path_matches("y/x.rs", "crates/a/src/x.rs", false));
    assert!(path_matches("envs/<env>/", "crates/a/src/envs/cover/", false));
    assert!(!path_matches("envs/<env>/", "crates/a/src/envs/", false));
    assert!(segment_matches("*.star", "on.star") && !segment_matches("*.star", "on.pddl"));
    assert_eq!(expand("m/{oracle,initial}/d.pddl"), ["m/oracle/d.pddl", "m/initial/d.pddl"]);
    assert!(missing("Elsewhere", "x.rs", &all).is_none());
    assert!(missing("Elsewhere", "gone.rs", &all).is_some());
    assert!(missing("Elsewhere", "Pool::add", &all).is_none());
    assert!(missing("Elsewhere", "model.json", &all).is_none());
}
