//! `import` and `from ... import` lines. Starlark has neither: typing imports and imports of the
//! predicate API are dropped (the names are built in), `math` imports become assignments from
//! the built-in `math` module, and anything else is reported.

use super::lexer::{Kind, Tok};
use super::nav::{Nav, synth};
use crate::error::SourceProblem;

/// Modules whose imports only bring in annotation names.
const TYPING_MODULES: [&str; 5] = ["typing", "typing_extensions", "__future__", "collections.abc", "abc"];

/// Names the runtime provides without import (the state API and annotation names).
pub(crate) const PROVIDED_NAMES: [&str; 18] = [
    "State",
    "RawState",
    "Object",
    "Type",
    "Image",
    "Sequence",
    "List",
    "Set",
    "Dict",
    "Tuple",
    "Iterable",
    "Collection",
    "Optional",
    "Any",
    "Callable",
    "GroundAtom",
    "Predicate",
    "NSPredicate",
];

/// One parsed import statement: the module and `(name, alias)` pairs (empty for `import m`).
struct Import {
    from: Option<String>,
    modules: Vec<(String, Option<String>)>,
    names: Vec<(String, Option<String>)>,
    star: bool,
}

/// Replaces every import statement; returns the new tokens and the problems found.
pub(crate) fn rewrite_imports(toks: Vec<Tok>) -> (Vec<Tok>, Vec<SourceProblem>) {
    let nav = Nav::new(&toks);
    let mut out = Vec::with_capacity(toks.len());
    let mut problems = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        let t = &toks[i];
        let starts_statement = nav.depth[i] == 0
            && (t.is_name("import") || t.is_name("from"))
            && nav.prev(i).is_none_or(|p| toks[p].kind == Kind::Newline || toks[p].is_op(";"));
        if !starts_statement {
            out.push(t.clone());
            i += 1;
            continue;
        }
        let end = (i..toks.len()).find(|&j| nav.depth[j] == 0 && (toks[j].kind == Kind::Newline || toks[j].is_op(";")));
        let end = end.unwrap_or(toks.len());
        let stmt: Vec<&Tok> = (i..end).filter(|&j| !nav.insignificant(j)).map(|j| &toks[j]).collect();
        match parse_import(&stmt).and_then(|imp| replacement(&imp, t)) {
            Ok(text) if text.is_empty() => {
                // A dropped statement takes its `;` with it, so `import math; x = 1` stays valid.
                out.extend(nav.newlines_in(i..end));
                i = end;
                if toks.get(end).is_some_and(|t| t.is_op(";")) {
                    i = (end + 1..toks.len()).find(|&j| toks[j].kind != Kind::Space).unwrap_or(toks.len());
                }
                continue;
            }
            Ok(text) => out.push(synth(Kind::Name, &text, t)),
            Err(p) => {
                problems.push(p);
                out.extend_from_slice(&toks[i..end]);
                i = end;
                continue;
            }
        }
        out.extend(nav.newlines_in(i..end));
        i = end;
    }
    (out, problems)
}

fn parse_import(stmt: &[&Tok]) -> Result<Import, SourceProblem> {
    let at = stmt[0];
    let bad = || SourceProblem {
        line: at.line,
        col: at.col,
        message: "cannot read this import statement".into(),
        suggestion: Some("delete it: the predicate API, `math` and the annotation names are built in".into()),
    };
    let mut k = 0;
    let mut from = None;
    if stmt[0].is_name("from") {
        let (module, next) = dotted(stmt, 1).ok_or_else(bad)?;
        from = Some(module);
        k = next;
    }
    if !stmt.get(k).is_some_and(|t| t.is_name("import")) {
        return Err(bad());
    }
    let mut imp = Import { from, modules: Vec::new(), names: Vec::new(), star: false };
    k += 1;
    while k < stmt.len() {
        let t = stmt[k];
        if t.kind == Kind::Open || t.kind == Kind::Close || t.is_op(",") {
            k += 1;
        } else if t.is_op("*") {
            imp.star = true;
            k += 1;
        } else {
            let (name, next) = dotted(stmt, k).ok_or_else(bad)?;
            k = next;
            let alias = if stmt.get(k).is_some_and(|t| t.is_name("as")) {
                let a = stmt.get(k + 1).filter(|t| t.kind == Kind::Name).ok_or_else(bad)?;
                k += 2;
                Some(a.text.clone())
            } else {
                None
            };
            if imp.from.is_some() { imp.names.push((name, alias)) } else { imp.modules.push((name, alias)) }
        }
    }
    Ok(imp)
}

/// A dotted name starting at `k`, and the index after it.
fn dotted(stmt: &[&Tok], mut k: usize) -> Option<(String, usize)> {
    let mut name = stmt.get(k).filter(|t| t.kind == Kind::Name)?.text.clone();
    k += 1;
    while stmt.get(k).is_some_and(|t| t.is_op(".")) {
        name.push('.');
        name.push_str(&stmt.get(k + 1).filter(|t| t.kind == Kind::Name)?.text);
        k += 2;
    }
    Some((name, k))
}

/// The Starlark that replaces an import (possibly nothing).
fn replacement(imp: &Import, at: &Tok) -> Result<String, SourceProblem> {
    let unavailable = |module: &str| SourceProblem {
        line: at.line,
        col: at.col,
        message: format!("module `{module}` is not available to predicate programs"),
        suggestion: Some(
            "delete the import; use the built-in `math` module, plain lists and the state API".to_string(),
        ),
    };
    let mut assigns = Vec::new();
    match &imp.from {
        None => {
            for (module, alias) in &imp.modules {
                match (module.as_str(), alias) {
                    ("math", Some(a)) => assigns.push(format!("{a} = math")),
                    ("math", None) => {}
                    (m, _) if TYPING_MODULES.contains(&m) || m.starts_with("predicators") => {}
                    (m, _) => return Err(unavailable(m)),
                }
            }
        }
        Some(module) if module == "math" => {
            if imp.star {
                return Err(SourceProblem {
                    line: at.line,
                    col: at.col,
                    message: "`from math import *` cannot be rewritten".into(),
                    suggestion: Some("call functions as `math.sqrt(...)`, with no import".into()),
                });
            }
            for (name, alias) in &imp.names {
                assigns.push(format!("{} = math.{name}", alias.as_deref().unwrap_or(name)));
            }
        }
        Some(module) => {
            let api_only = imp.names.iter().all(|(n, _)| PROVIDED_NAMES.contains(&n.as_str()));
            let dropped = TYPING_MODULES.contains(&module.as_str()) || module.starts_with("predicators") || api_only;
            if !dropped {
                return Err(unavailable(module));
            }
        }
    }
    Ok(assigns.join("; "))
}

/// `typing.Sequence` → `Sequence` (the names are built in; Starlark's own `typing` module has
/// no `Sequence`), and `Optional[T]` → `None | T`.
pub(crate) fn rewrite_typing_names(toks: Vec<Tok>) -> Vec<Tok> {
    let nav = Nav::new(&toks);
    let mut drop = vec![false; toks.len()];
    let mut replace: Vec<Option<&str>> = vec![None; toks.len()];
    for i in 0..toks.len() {
        if toks[i].is_name("typing")
            && let Some(dot) = nav.next(i).filter(|&d| toks[d].is_op("."))
            && let Some(name) = nav.next(dot).filter(|&n| PROVIDED_NAMES.contains(&toks[n].text.as_str()))
        {
            drop[i..name].iter_mut().for_each(|d| *d = true);
        }
        if toks[i].is_name("Optional")
            && let Some(open) = nav.next(i).filter(|&o| toks[o].is(Kind::Open, "["))
            && let Some(close) = nav.partner(open)
        {
            drop[i + 1..=open].iter_mut().for_each(|d| *d = true);
            replace[i] = Some("None | ");
            drop[close] = true;
        }
    }
    toks.iter()
        .enumerate()
        .filter(|(i, _)| !drop[*i])
        .map(|(i, t)| match replace[i] {
            Some(r) => synth(Kind::Name, r, t),
            None => t.clone(),
        })
        .collect()
}
