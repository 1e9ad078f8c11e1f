//! A cell's claim on its run directory: an exclusive `flock` on `DIR/.lock`, held by the
//! sweep process while the cell's `vispred learn` child runs. Two sweeps on one database (or
//! on one runs folder) then split the grid: each cell runs once, in one process, and a sweep
//! killed with SIGKILL leaves no stale claim (the kernel drops the lock with the process), so
//! the next sweep resumes the cell from its checkpoint.

use std::fs::File;
use std::os::fd::AsRawFd;
use std::path::Path;

use crate::exit::Exit;

/// A held claim; dropping it (closing the file) releases the lock.
#[derive(Debug)]
pub struct CellLock {
    _file: File,
}

impl CellLock {
    /// Claims `dir` (created if needed) without waiting: `None` when another process holds it.
    pub fn try_claim(dir: &Path) -> Result<Option<CellLock>, Exit> {
        std::fs::create_dir_all(dir).map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
        let path = dir.join(".lock");
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| Exit::input(format!("cannot open {}: {e}", path.display())))?;
        // SAFETY: flock on a descriptor this function owns; no memory is shared.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
            return Ok(Some(CellLock { _file: file }));
        }
        let err = std::io::Error::last_os_error();
        if err.raw_os_error() == Some(libc::EWOULDBLOCK) {
            Ok(None)
        } else {
            Err(Exit::input(format!("cannot lock {}: {err}", path.display())))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_claim_excludes_a_second_until_it_is_dropped() {
        let dir = std::env::temp_dir().join(format!("vispred-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let first = CellLock::try_claim(&dir).unwrap().expect("a free directory is claimed");
        // flock locks belong to the open file, so a second open in this process is refused too.
        assert!(CellLock::try_claim(&dir).unwrap().is_none());
        drop(first);
        assert!(CellLock::try_claim(&dir).unwrap().is_some());
    }
}
