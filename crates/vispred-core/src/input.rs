//! Reading files that come from outside: size caps checked before the whole file is read,
//! only regular files, and paths named inside a folder kept inside it.
//!
//! Every file vispred reads from a user, a model folder or a server goes through here, so
//! that a hostile or mistaken input (`/dev/zero`, a FIFO, a multi-gigabyte file, a model
//! whose `program` is `../../victim.txt`) ends in one clear error instead of unbounded
//! memory, a hang or a write outside the run directory. The caps are [`Cap`] constants,
//! listed by `vispred config keys` and in ARCHITECTURE.md ("Bounded input").

use std::io::Read;
use std::path::{Component, Path, PathBuf};

/// A size cap for one kind of input file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cap {
    /// What the file is, for the error message ("PDDL file", "perception program").
    pub what: &'static str,
    pub bytes: u64,
}

impl Cap {
    /// A PDDL domain or problem (the largest IPC 1998-2023 problem is well below this).
    pub const PDDL: Cap = Cap { what: "PDDL file", bytes: 64 << 20 };
    /// An IPC plan file.
    pub const PLAN: Cap = Cap { what: "plan file", bytes: 16 << 20 };
    /// A perception program (`.star`).
    pub const PROGRAM: Cap = Cap { what: "perception program", bytes: 1 << 20 };
    /// A perception profile (TOML).
    pub const PROFILE: Cap = Cap { what: "perception profile", bytes: 1 << 20 };
    /// An experiment config (TOML).
    pub const CONFIG: Cap = Cap { what: "config file", bytes: 1 << 20 };
    /// A model folder's `model.json`, a run's `results.json`, `checkpoint.json` or curve.
    pub const JSON: Cap = Cap { what: "JSON file", bytes: 64 << 20 };
    /// A task list for `bench plan --suite`.
    pub const SUITE: Cap = Cap { what: "suite file", bytes: 16 << 20 };

    /// Every cap, for documentation (`vispred config keys`).
    pub const ALL: [Cap; 7] = [Cap::PDDL, Cap::PLAN, Cap::PROGRAM, Cap::PROFILE, Cap::CONFIG, Cap::JSON, Cap::SUITE];
}

/// Why a file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("cannot read {}: no such file", path.display())]
    NotFound { path: PathBuf },
    #[error("cannot read {}: not a regular file ({kind})", path.display())]
    NotRegular { path: PathBuf, kind: &'static str },
    #[error("cannot read {}: larger than the {} cap for a {}", path.display(), human(cap.bytes), cap.what)]
    TooBig { path: PathBuf, cap: Cap },
    #[error("cannot read {}: not UTF-8 text", path.display())]
    NotUtf8 { path: PathBuf },
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: `{name}` {reason}", base.display())]
    Escapes { base: PathBuf, name: String, reason: &'static str },
}

/// `64 MiB`, `1 MiB`, `512 KiB`.
pub fn human(bytes: u64) -> String {
    if bytes >= 1 << 20 && bytes.is_multiple_of(1 << 20) {
        format!("{} MiB", bytes >> 20)
    } else if bytes >= 1 << 10 && bytes.is_multiple_of(1 << 10) {
        format!("{} KiB", bytes >> 10)
    } else {
        format!("{bytes} bytes")
    }
}

fn kind_of(ft: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "a FIFO";
        }
        if ft.is_char_device() {
            return "a character device";
        }
        if ft.is_block_device() {
            return "a block device";
        }
        if ft.is_socket() {
            return "a socket";
        }
    }
    if ft.is_dir() { "a directory" } else { "not a file" }
}

/// Reads a whole regular file of at most `cap` bytes. A FIFO, a device or a directory is
/// refused before it is opened (opening a FIFO would block), and the size is checked on the
/// opened file before reading, then enforced while reading (a file that grows, or a
/// `/proc` file that reports size 0, still stops at the cap).
pub fn read_bytes(path: &Path, cap: Cap) -> Result<Vec<u8>, InputError> {
    let io = |source: std::io::Error| {
        if source.kind() == std::io::ErrorKind::NotFound {
            InputError::NotFound { path: path.to_path_buf() }
        } else {
            InputError::Io { path: path.to_path_buf(), source }
        }
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(InputError::NotRegular { path: path.to_path_buf(), kind: kind_of(&meta.file_type()) });
    }
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        // Should the path be swapped for a FIFO between the check and the open, the open
        // returns at once instead of waiting for a writer; the check below then refuses it.
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(InputError::NotRegular { path: path.to_path_buf(), kind: kind_of(&meta.file_type()) });
    }
    if meta.len() > cap.bytes {
        return Err(InputError::TooBig { path: path.to_path_buf(), cap });
    }
    let mut buf = Vec::with_capacity(meta.len() as usize);
    file.take(cap.bytes + 1).read_to_end(&mut buf).map_err(io)?;
    if buf.len() as u64 > cap.bytes {
        return Err(InputError::TooBig { path: path.to_path_buf(), cap });
    }
    Ok(buf)
}

/// Reads a whole regular UTF-8 text file of at most `cap` bytes (see [`read_bytes`]).
pub fn read_text(path: &Path, cap: Cap) -> Result<String, InputError> {
    String::from_utf8(read_bytes(path, cap)?).map_err(|_| InputError::NotUtf8 { path: path.to_path_buf() })
}

/// Checks that `name`, a relative path read from a file in `base` (a model's `program`
/// entry, say), stays inside `base`: no absolute path, no `..`, no `.`, no empty part. It
/// says nothing about symlinks; [`resolve_within`] also follows them.
pub fn check_relative(base: &Path, name: &str) -> Result<PathBuf, InputError> {
    let escapes = |reason| InputError::Escapes { base: base.to_path_buf(), name: name.to_string(), reason };
    if name.is_empty() {
        return Err(escapes("is empty"));
    }
    if name.contains('\0') {
        return Err(escapes("contains a NUL byte"));
    }
    let rel = Path::new(name);
    if rel.is_absolute() || name.starts_with('/') || name.starts_with('\\') {
        return Err(escapes("is an absolute path; paths in a model are relative to its folder"));
    }
    for c in rel.components() {
        match c {
            Component::Normal(_) => {}
            Component::ParentDir => return Err(escapes("leaves the folder (`..`)")),
            Component::CurDir => return Err(escapes("has a `.` component")),
            Component::RootDir | Component::Prefix(_) => return Err(escapes("is an absolute path")),
        }
    }
    if name.split('/').any(str::is_empty) {
        return Err(escapes("has an empty path component"));
    }
    Ok(base.join(rel))
}

/// The path of `name` inside `base`, refused if it leaves `base` by its spelling
/// ([`check_relative`]) or through a symlink, or if it is not a regular file.
pub fn resolve_within(base: &Path, name: &str) -> Result<PathBuf, InputError> {
    let joined = check_relative(base, name)?;
    let io = |path: &Path, source: std::io::Error| {
        if source.kind() == std::io::ErrorKind::NotFound {
            InputError::NotFound { path: path.to_path_buf() }
        } else {
            InputError::Io { path: path.to_path_buf(), source }
        }
    };
    // A missing folder is reported as the file that was looked for in it.
    let real_base = std::fs::canonicalize(base).map_err(|e| io(&joined, e))?;
    let real = std::fs::canonicalize(&joined).map_err(|e| io(&joined, e))?;
    if !real.starts_with(&real_base) {
        return Err(InputError::Escapes {
            base: base.to_path_buf(),
            name: name.to_string(),
            reason: "is a symlink that leaves the folder",
        });
    }
    let meta = std::fs::metadata(&real).map_err(|e| io(&joined, e))?;
    if !meta.is_file() {
        return Err(InputError::NotRegular { path: joined, kind: kind_of(&meta.file_type()) });
    }
    Ok(joined)
}

/// Reads `name` inside `base` ([`resolve_within`], then [`read_text`]).
pub fn read_within(base: &Path, name: &str, cap: Cap) -> Result<String, InputError> {
    read_text(&resolve_within(base, name)?, cap)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("vispred-input-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_file_over_its_cap_is_refused_naming_file_and_cap() {
        let d = tmp("cap");
        let f = d.join("big.pddl");
        std::fs::write(&f, vec![b'x'; 2048]).unwrap();
        let cap = Cap { what: "PDDL file", bytes: 1024 };
        let e = read_text(&f, cap).unwrap_err().to_string();
        assert!(e.contains("big.pddl") && e.contains("1 KiB") && e.contains("PDDL file"), "{e}");
        assert_eq!(read_text(&f, Cap { what: "x", bytes: 2048 }).unwrap().len(), 2048);
    }

    #[test]
    fn devices_directories_and_fifos_are_refused_without_blocking() {
        assert!(matches!(read_text(Path::new("/dev/zero"), Cap::PDDL), Err(InputError::NotRegular { .. })));
        assert!(matches!(read_text(Path::new("/dev/urandom"), Cap::PDDL), Err(InputError::NotRegular { .. })));
        let d = tmp("fifo");
        assert!(matches!(read_text(&d, Cap::PDDL), Err(InputError::NotRegular { kind: "a directory", .. })));
        let fifo = d.join("pipe");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo with a NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let e = read_text(&fifo, Cap::PDDL).unwrap_err();
        assert!(matches!(e, InputError::NotRegular { kind: "a FIFO", .. }), "{e}");
    }

    #[test]
    fn missing_files_and_binary_files_say_so() {
        let d = tmp("missing");
        assert!(read_text(&d.join("nope"), Cap::PDDL).unwrap_err().to_string().ends_with("no such file"));
        std::fs::write(d.join("bin"), [0xff, 0xfe, 0x00]).unwrap();
        assert!(matches!(read_text(&d.join("bin"), Cap::PDDL), Err(InputError::NotUtf8 { .. })));
    }

    #[test]
    fn names_that_leave_their_folder_are_refused_in_every_form() {
        let root = tmp("within");
        let base = root.join("model");
        std::fs::create_dir_all(base.join("predicates")).unwrap();
        std::fs::write(base.join("predicates/ok.star"), "x").unwrap();
        std::fs::write(root.join("victim.txt"), "secret").unwrap();
        std::os::unix::fs::symlink(root.join("victim.txt"), base.join("predicates/link.star")).unwrap();
        std::os::unix::fs::symlink(base.join("predicates/ok.star"), base.join("predicates/inner.star")).unwrap();
        let pdir = base.join("predicates");
        assert_eq!(read_within(&pdir, "ok.star", Cap::PROGRAM).unwrap(), "x");
        assert_eq!(read_within(&pdir, "inner.star", Cap::PROGRAM).unwrap(), "x", "a symlink inside is fine");
        for bad in [
            "../../victim.txt",
            "../ok.star",
            "a/../../x",
            "/etc/passwd",
            root.join("victim.txt").to_str().unwrap(),
            "",
            "./ok.star",
            "a//b",
            "link.star",
            "x\0y",
        ] {
            let e = read_within(&pdir, bad, Cap::PROGRAM).unwrap_err();
            assert!(matches!(e, InputError::Escapes { .. }), "{bad:?}: {e}");
        }
        std::fs::create_dir_all(pdir.join("sub")).unwrap();
        assert!(matches!(read_within(&pdir, "sub", Cap::PROGRAM), Err(InputError::NotRegular { .. })));
    }
}
