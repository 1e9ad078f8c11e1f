//! A loaded and validated predicate program: its header (name, typed parameters, meaning),
//! the normalised Starlark source, and what static checks can tell without running it.
//! Nothing here executes the program, so parsing untrusted programs is safe in the parent.

use std::path::Path;
use std::sync::Arc;

use starlark::syntax::{AstModule, Dialect, DialectTypes};
use vispred_core::error::chain;
use vispred_core::input::{Cap, InputError, human, read_text};
use vispred_core::name::{NameError, check_name};
use vispred_core::text::for_message;
use vispred_core::{Predicate, PredicateKind, TypeId, TypeTable};

use crate::base::on_big_stack;
use crate::error::{LoadError, LoadErrorKind};
use crate::header::{Header, find_header, misnamed};
use crate::limits::Limits;
use crate::normalise::lexer::{Kind, Tok, depths, lex};
use crate::normalise::normalise;
use crate::precheck::{check_nesting, check_size};

/// The language programs are written in: Python-like Starlark (types checked at run time,
/// f-strings, top-level statements).
pub(crate) fn dialect() -> Dialect {
    Dialect {
        enable_types: DialectTypes::Enable,
        enable_f_strings: true,
        enable_top_level_stmt: true,
        enable_keyword_only_arguments: true,
        enable_positional_only_arguments: true,
        ..Dialect::Standard
    }
}

/// A typed parameter of a predicate.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Param {
    pub var: String,
    pub ty: TypeId,
}

/// A primitive NSP, parsed and checked. Its identity (for caches and workers) is [`hash`](Self::hash).
#[derive(Clone, Debug)]
pub struct NspProgram {
    /// Where it came from: a file path or a name given by the caller.
    pub origin: String,
    pub name: String,
    pub params: Vec<Param>,
    pub meaning: String,
    /// The normalised Starlark text that runs.
    pub source: String,
    /// The text as written.
    pub original: String,
    /// Lines the normaliser changed.
    pub rewritten_lines: Vec<u32>,
    /// The function the runtime calls: `holds`, or `_<Name>_NSP_holds` as the paper writes it.
    pub entry: String,
    /// Predicates this one calls as `_<Name>_NSP_holds(state, objects)`, sorted.
    pub references: Vec<String>,
    /// A hash of the signature and normalised source.
    pub hash: [u8; 32],
    pub(crate) types: Arc<TypeTable>,
}

impl NspProgram {
    /// Reads a `.star` file; its stem must be the predicate's name.
    pub fn from_file(path: &Path, types: &Arc<TypeTable>, limits: &Limits) -> Result<Self, LoadError> {
        let origin = path.display().to_string();
        let text = read_text(path, Cap::PROGRAM).map_err(|e| LoadError::new(&origin, LoadErrorKind::Read(why(&e))))?;
        let program = Self::parse(&origin, &text, types, limits)?;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
        if stem != program.name {
            return Err(LoadError::new(
                &origin,
                LoadErrorKind::Header(format!(
                    "the header names `{}` but the file is `{}.star`",
                    program.name,
                    for_message(stem, 60)
                )),
            ));
        }
        Ok(program)
    }

    /// Parses, normalises and checks a program's text.
    pub fn parse(origin: &str, text: &str, types: &Arc<TypeTable>, limits: &Limits) -> Result<Self, LoadError> {
        check_size(origin, text, limits)?;
        // The name goes into a PDDL domain and a file name, so a bad one is refused before
        // any message can quote it whole.
        if let Some((line, col, e)) = misnamed(text) {
            return Err(LoadError::at(origin, line, col, LoadErrorKind::Name(format!("the predicate name {e}"))));
        }
        let raw_toks =
            lex(text).map_err(|p| LoadError::at(origin, p.line, p.col, LoadErrorKind::Unsupported(vec![p])))?;
        check_nesting(origin, &raw_toks, limits)?;
        let header = find_header(text).map_err(|e| LoadError::new(origin, LoadErrorKind::Header(e.to_string())))?;
        check_vars(origin, &header)?;
        let params = resolve_params(origin, &header, types)?;
        let normalised = normalise(text).map_err(|problems| {
            let (line, col) = (problems[0].line, problems[0].col);
            LoadError::at(origin, line, col, LoadErrorKind::Unsupported(problems))
        })?;
        let source = normalised.text;
        check_size(origin, &source, limits)?;
        let toks = lex(&source).map_err(|p| LoadError::at(origin, p.line, p.col, LoadErrorKind::Syntax(p.message)))?;
        check_nesting(origin, &toks, limits)?;
        syntax_check(origin, &source, &normalised.rewritten_lines, limits)?;
        let entry = find_entry(origin, &toks, &header.name)?;
        check_unpacking(origin, &toks, header.params.len())?;
        check_type_names(origin, &toks, types)?;
        let references = references(&toks, &header.name);
        let hash = program_hash(&header, &source);
        Ok(NspProgram {
            origin: origin.to_string(),
            name: header.name,
            params,
            meaning: header.meaning,
            source,
            original: text.to_string(),
            rewritten_lines: normalised.rewritten_lines,
            entry,
            references,
            hash,
            types: types.clone(),
        })
    }

    pub fn types(&self) -> &Arc<TypeTable> {
        &self.types
    }

    pub fn arity(&self) -> usize {
        self.params.len()
    }

    /// The predicate this program decides.
    pub fn predicate(&self) -> Predicate {
        Predicate {
            name: self.name.clone(),
            params: self.params.iter().map(|p| p.ty).collect(),
            param_names: self.params.iter().map(|p| format!("?{}", p.var)).collect(),
            kind: PredicateKind::Primitive,
        }
    }

    /// `Name(?a: t, ...)` as the header writes it.
    pub fn signature(&self) -> String {
        let params: Vec<String> =
            self.params.iter().map(|p| format!("?{}: {}", p.var, self.types.name(p.ty))).collect();
        format!("{}({})", self.name, params.join(", "))
    }
}

/// Why a file could not be read, without its path (the error names the file once).
fn why(e: &InputError) -> String {
    match e {
        InputError::NotFound { .. } => "no such file".into(),
        InputError::NotRegular { kind, .. } => format!("not a regular file ({kind})"),
        InputError::TooBig { cap, .. } => format!("larger than the {} cap for a {}", human(cap.bytes), cap.what),
        InputError::NotUtf8 { .. } => "not UTF-8 text".into(),
        other => other.to_string(),
    }
}

/// A header's variables are not names of the model, but a long one would fill every message
/// that quotes the header.
fn check_vars(origin: &str, header: &Header) -> Result<(), LoadError> {
    for p in &header.params {
        if let Err(e @ NameError::TooLong { .. }) = check_name(&p.var) {
            return Err(LoadError::at(origin, header.line, 0, LoadErrorKind::Name(format!("the parameter name {e}"))));
        }
    }
    Ok(())
}

fn resolve_params(origin: &str, header: &Header, types: &TypeTable) -> Result<Vec<Param>, LoadError> {
    let known = || types.ids().skip(1).map(|t| types.name(t).to_string()).collect::<Vec<_>>().join(", ");
    header
        .params
        .iter()
        .map(|p| match types.get(&p.ty) {
            Some(ty) => Ok(Param { var: p.var.clone(), ty }),
            None => Err(LoadError::at(
                origin,
                header.line,
                0,
                LoadErrorKind::UnknownType { ty: for_message(&p.ty, 60), known: known() },
            )),
        })
        .collect()
}

fn program_hash(header: &Header, source: &str) -> [u8; 32] {
    let mut h = blake3::Hasher::new();
    h.update(header.name.as_bytes());
    for p in &header.params {
        h.update(&[0]);
        h.update(p.ty.as_bytes());
    }
    h.update(&[1]);
    h.update(source.as_bytes());
    *h.finalize().as_bytes()
}

/// Parses with Starlark (on a big stack: the parser recurses) and refuses `load`.
fn syntax_check(origin: &str, source: &str, rewritten: &[u32], limits: &Limits) -> Result<(), LoadError> {
    let parsed = on_big_stack(limits.stack_bytes, || match AstModule::parse(origin, source.to_string(), &dialect()) {
        Ok(ast) => Ok(ast.loads().first().map(|l| l.span.resolve_span().begin)),
        Err(e) => Err((e.span().map(|s| s.resolve_span().begin), e.without_diagnostic().to_string())),
    });
    match parsed {
        Ok(Ok(None)) => Ok(()),
        Ok(Ok(Some(pos))) => {
            Err(LoadError::at(origin, pos.line as u32 + 1, pos.column as u32 + 1, LoadErrorKind::LoadStatement))
        }
        Ok(Err((pos, message))) => {
            let (line, col) = pos.map_or((0, 0), |p| (p.line as u32 + 1, p.column as u32 + 1));
            let mut message = message;
            if let Some(text) = source.lines().nth(line.saturating_sub(1) as usize).filter(|_| line > 0) {
                message.push_str(&format!("; the line reads `{}`", text.trim()));
                if rewritten.contains(&line) {
                    message.push_str(" (as rewritten by the normaliser)");
                }
            }
            Err(LoadError::at(origin, line, col, LoadErrorKind::Syntax(message)))
        }
        Err(e) => Err(LoadError::new(origin, LoadErrorKind::Syntax(format!("the parser failed: {}", chain(&e))))),
    }
}

/// Not layout: neither trivia nor a newline inside brackets.
fn significant(toks: &[Tok], depth: &[usize], i: usize) -> bool {
    !(toks[i].is_trivia() || (toks[i].kind == Kind::Newline && depth[i] > 0))
}

/// The top-level `def` the runtime calls, and a check of its parameters.
fn find_entry(origin: &str, toks: &[Tok], name: &str) -> Result<String, LoadError> {
    let alias = format!("_{name}_NSP_holds");
    let depth = depths(toks);
    let sig = |i: usize| (i..toks.len()).find(|&j| significant(toks, &depth, j));
    let mut found = None;
    for (i, t) in toks.iter().enumerate() {
        if !(t.is_name("def") && t.col == 1) {
            continue;
        }
        let Some(n) = sig(i + 1) else { continue };
        if toks[n].is_name("holds") || toks[n].is_name(&alias) {
            found = Some((toks[n].text.clone(), n));
            if toks[n].is_name("holds") {
                break;
            }
        }
    }
    let Some((entry, at)) = found else {
        return Err(LoadError::new(origin, LoadErrorKind::NoHolds));
    };
    let bad = |why: String| {
        Err(LoadError::at(
            origin,
            toks[at].line,
            toks[at].col,
            LoadErrorKind::HoldsSignature(format!("`{entry}` must be `def {entry}(state, objects)`: {why}")),
        ))
    };
    let Some(open) = sig(at + 1).filter(|&o| toks[o].is(Kind::Open, "(")) else {
        return bad("no parameter list".into());
    };
    let inner = depth[open] + 1;
    let mut params = 0;
    let mut current = false;
    for j in open + 1..toks.len() {
        let t = &toks[j];
        if t.kind == Kind::Close && depth[j] == depth[open] {
            break;
        }
        if depth[j] != inner || t.is_trivia() || t.kind == Kind::Newline {
            continue;
        }
        if t.is_op(",") {
            current = false;
        } else if (t.is_op("*") || t.is_op("**")) && !current {
            return bad("it takes `*args`/`**kwargs`".into());
        } else if !current {
            params += 1;
            current = true;
        }
    }
    if params != 2 {
        return bad(format!("it takes {params} parameter(s)"));
    }
    Ok(entry)
}

/// `a, b = objects` (the usual first line) must unpack as many objects as the header declares.
fn check_unpacking(origin: &str, toks: &[Tok], declared: usize) -> Result<(), LoadError> {
    let depth = depths(toks);
    let sig: Vec<usize> = (0..toks.len()).filter(|&i| significant(toks, &depth, i)).collect();
    for (k, &i) in sig.iter().enumerate() {
        let is_rhs = toks[i].is_name("objects")
            && sig.get(k + 1).is_none_or(|&n| toks[n].kind == Kind::Newline)
            && k >= 1
            && toks[sig[k - 1]].is_op("=");
        if !is_rhs {
            continue;
        }
        let start = sig[..k - 1].iter().rposition(|&j| toks[j].kind == Kind::Newline).map_or(0, |p| p + 1);
        let lhs: Vec<&Tok> = sig[start..k - 1]
            .iter()
            .map(|&j| &toks[j])
            .filter(|t| !matches!(t.kind, Kind::Open | Kind::Close))
            .collect();
        let names = lhs.iter().filter(|t| t.kind == Kind::Name).count();
        let only_names_and_commas = lhs.iter().all(|t| t.kind == Kind::Name || t.is_op(","));
        let is_tuple = lhs.iter().any(|t| t.is_op(","));
        if only_names_and_commas && is_tuple && names != declared {
            let at = lhs[0];
            return Err(LoadError::at(
                origin,
                at.line,
                at.col,
                LoadErrorKind::ArityMismatch { declared, unpacked: names },
            ));
        }
    }
    Ok(())
}

/// `_<type>_type` names must name existing types (unless the program defines them itself).
fn check_type_names(origin: &str, toks: &[Tok], types: &TypeTable) -> Result<(), LoadError> {
    let depth = depths(toks);
    let sig: Vec<&Tok> = (0..toks.len()).filter(|&i| significant(toks, &depth, i)).map(|i| &toks[i]).collect();
    let assigned = |name: &str| sig.windows(2).any(|w| w[0].is_name(name) && w[1].is_op("="));
    for t in toks.iter().filter(|t| t.kind == Kind::Name) {
        let Some(ty) = t.text.strip_prefix('_').and_then(|s| s.strip_suffix("_type")) else { continue };
        if !ty.is_empty() && types.get(ty).is_none() && !assigned(&t.text) {
            let known = types.ids().skip(1).map(|t| format!("_{}_type", types.name(t))).collect::<Vec<_>>().join(", ");
            return Err(LoadError::at(
                origin,
                t.line,
                t.col,
                LoadErrorKind::UnknownTypeName { name: t.text.clone(), ty: ty.to_string(), known },
            ));
        }
    }
    Ok(())
}

/// Other predicates called as `_<Name>_NSP_holds`.
fn references(toks: &[Tok], own: &str) -> Vec<String> {
    let mut refs: Vec<String> = toks
        .iter()
        .filter(|t| t.kind == Kind::Name)
        .filter_map(|t| t.text.strip_prefix('_').and_then(|s| s.strip_suffix("_NSP_holds")))
        .filter(|n| !n.is_empty() && *n != own)
        .map(str::to_string)
        .collect();
    refs.sort();
    refs.dedup();
    refs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn types() -> Arc<TypeTable> {
        let mut t = TypeTable::new();
        t.add("block", None).unwrap();
        Arc::new(t)
    }

    fn program(name: &str) -> String {
        format!(
            "# {name}(?b: block) — the block is up\ndef holds(state, objects):\n    b, = objects\n    return True\n"
        )
    }

    #[test]
    fn header_names_that_break_the_rule_are_refused_with_a_short_message() {
        let long = "x".repeat(10_000);
        for bad in ["and", "not", "exists", "Exists", "def", &long, "Is\u{1b}[31mRed", "a/b", "../x", "_x"] {
            let e = NspProgram::parse("p", &program(bad), &types(), &Limits::default()).unwrap_err();
            let m = e.to_string();
            assert!(matches!(e.kind, LoadErrorKind::Name(_)), "{bad:?}: {m}");
            assert!(m.starts_with("p:1:3: the predicate name `") && m.contains("a name is an ASCII letter"), "{m}");
            assert!(m.len() < 300 && !m.contains('\u{1b}'), "{m}");
        }
        assert!(NspProgram::parse("p", &program("Up-1"), &types(), &Limits::default()).is_ok());
        let var = program("Up").replace("?b: block", &format!("?{long}: block"));
        let e = NspProgram::parse("p", &var, &types(), &Limits::default()).unwrap_err();
        assert!(e.to_string().contains("the parameter name") && e.to_string().len() < 300, "{e}");
        let ty = program("Up").replace("?b: block", &format!("?b: {long}"));
        let e = NspProgram::parse("p", &ty, &types(), &Limits::default()).unwrap_err();
        assert!(matches!(e.kind, LoadErrorKind::UnknownType { .. }) && e.to_string().len() < 300, "{e}");
    }

    #[test]
    fn files_are_read_through_the_capped_reader() {
        let dir = std::env::temp_dir().join(format!("vispred-nsp-program-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ok = dir.join("Up.star");
        std::fs::write(&ok, program("Up")).unwrap();
        assert_eq!(NspProgram::from_file(&ok, &types(), &Limits::default()).unwrap().name, "Up");
        let big = dir.join("Big.star");
        std::fs::write(&big, vec![b'#'; (Cap::PROGRAM.bytes + 1) as usize]).unwrap();
        let e = NspProgram::from_file(&big, &types(), &Limits::default()).unwrap_err().to_string();
        assert!(e.contains("Big.star: cannot read the file: larger than the 1 MiB cap"), "{e}");
        let e = NspProgram::from_file(&dir, &types(), &Limits::default()).unwrap_err().to_string();
        assert!(e.contains("not a regular file (a directory)"), "{e}");
        #[cfg(unix)]
        {
            let fifo = dir.join("Fifo.star");
            let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
            // SAFETY: a valid NUL-terminated path; mkfifo only creates the file.
            assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
            let e = NspProgram::from_file(&fifo, &types(), &Limits::default()).unwrap_err().to_string();
            assert!(e.contains("not a regular file (a FIFO)"), "{e}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
