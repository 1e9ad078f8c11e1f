//! Resource limits of grounding and search: a deadline and a memory budget, checked at regular
//! intervals inside their loops. Fast Downward's driver runs its translator and search under
//! such limits and reports hitting them with exit codes 23 (time) and 22 (memory); here the
//! planner checks them itself, so that it stops cleanly with an error instead of being killed
//! (or taking the machine down: one 6-parameter action over 100 objects is 10^12 instances).
//!
//! Memory is the process's resident set (`VmRSS` of `/proc/self/status`, Linux): what the
//! out-of-memory killer and a cgroup limit count. Where it cannot be read, the grounder's own
//! count of the bytes it built stands in for it.

use std::cell::Cell;
use std::fmt;
use std::time::{Duration, Instant};

use crate::error::{Phase, PlanError};

/// What grounding (and, through [`crate::search::search_within`] and
/// [`crate::PlanStream::with_memory_limit`], search) may spend.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Budget {
    /// Stop with [`PlanError::Timeout`] once this instant has passed.
    pub deadline: Option<Instant>,
    /// Stop with [`PlanError::OutOfMemory`] once the process's resident memory exceeds this
    /// many bytes.
    pub memory: Option<u64>,
}

impl Budget {
    /// No limits: what [`crate::ground_with`] grounds under.
    pub fn unlimited() -> Self {
        Budget::default()
    }

    /// A deadline `secs` from now. A deadline too far to represent is none, and a negative or
    /// NaN one has passed already.
    pub fn with_timeout(self, secs: f64) -> Self {
        Budget { deadline: deadline_in(secs), ..self }
    }

    pub fn with_memory(self, bytes: u64) -> Self {
        Budget { memory: Some(bytes), ..self }
    }

    /// Whether the budget still holds now: the checks grounding and search make as they go,
    /// for what a caller does between them.
    pub fn check(&self, phase: Phase) -> Result<(), PlanError> {
        Meter::new(self, phase).check()
    }
}

/// The instant `secs` from now; `None` when it is too far to represent (no deadline).
pub(crate) fn deadline_in(secs: f64) -> Option<Instant> {
    let now = Instant::now();
    if secs.is_nan() || secs <= 0.0 {
        return Some(now);
    }
    Duration::try_from_secs_f64(secs).ok().and_then(|d| now.checked_add(d))
}

/// Work units between two looks at the clock. A unit is one fact visited, one binding
/// enumerated or one instance built: well under a microsecond each, so the clock is read
/// about every 100 µs at most and costs nothing measurable.
const TICKS_PER_CHECK: u32 = 1024;

/// The resident size is read at most this often: a read costs some 20 µs, and at the
/// grounder's worst growth (about 1.5 GB/s) 2 ms is 3 MB past the budget.
const MEMORY_CHECK_EVERY: Duration = Duration::from_millis(2);

/// Counts work in a loop and checks a [`Budget`] every [`TICKS_PER_CHECK`] units.
pub(crate) struct Meter {
    budget: Budget,
    phase: Phase,
    ticks: u32,
    next_memory_check: Cell<Option<Instant>>,
    /// Bytes the caller reported building: the stand-in for the resident size without /proc.
    counted: u64,
}

impl Meter {
    pub fn new(budget: &Budget, phase: Phase) -> Self {
        Meter { budget: *budget, phase, ticks: 0, next_memory_check: Cell::new(None), counted: 0 }
    }

    /// One unit of work; every [`TICKS_PER_CHECK`] units, the budget is checked.
    #[inline]
    pub fn tick(&mut self) -> Result<(), PlanError> {
        self.ticks = self.ticks.wrapping_add(1);
        if self.ticks.is_multiple_of(TICKS_PER_CHECK) { self.check() } else { Ok(()) }
    }

    /// Records `bytes` built (counted towards the budget only where /proc is absent).
    #[inline]
    pub fn grow(&mut self, bytes: usize) {
        self.counted = self.counted.saturating_add(bytes as u64);
    }

    /// Checks the budget now.
    pub fn check(&self) -> Result<(), PlanError> {
        if self.budget.deadline.is_none() && self.budget.memory.is_none() {
            return Ok(());
        }
        let now = Instant::now();
        if self.budget.deadline.is_some_and(|d| now >= d) {
            return Err(PlanError::Timeout { phase: self.phase });
        }
        self.check_memory(now)
    }

    fn check_memory(&self, now: Instant) -> Result<(), PlanError> {
        let Some(limit) = self.budget.memory else { return Ok(()) };
        if self.next_memory_check.get().is_some_and(|t| now < t) {
            return Ok(());
        }
        self.next_memory_check.set(Some(now + MEMORY_CHECK_EVERY));
        let used = resident_memory().unwrap_or(self.counted);
        if used > limit {
            return Err(PlanError::OutOfMemory { phase: self.phase, limit, used });
        }
        Ok(())
    }
}

/// The process's resident memory in bytes (`VmRSS`), where /proc is there to say.
pub fn resident_memory() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find_map(|l| l.strip_prefix("VmRSS:"))?;
    let kb: u64 = line.trim().strip_suffix("kB")?.trim().parse().ok()?;
    Some(kb * 1024)
}

/// The memory this process may use on this machine: `MemTotal` of `/proc/meminfo`, or the
/// memory limit of the process's cgroup (or of one above it) when that is lower.
pub fn machine_memory() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kb: u64 =
        meminfo.lines().find_map(|l| l.strip_prefix("MemTotal:"))?.trim().strip_suffix("kB")?.trim().parse().ok()?;
    Some(cgroup_limit().map_or(kb * 1024, |c| c.min(kb * 1024)))
}

/// The lowest memory limit on the way from the process's cgroup up to the root (v2
/// `memory.max`, v1 `memory.limit_in_bytes`).
fn cgroup_limit() -> Option<u64> {
    let cgroups = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let mut lowest: Option<u64> = None;
    for line in cgroups.lines() {
        let mut parts = line.splitn(3, ':');
        let (Some(_), Some(controllers), Some(path)) = (parts.next(), parts.next(), parts.next()) else { continue };
        let (root, file) = if controllers.is_empty() {
            ("/sys/fs/cgroup", "memory.max")
        } else if controllers.split(',').any(|c| c == "memory") {
            ("/sys/fs/cgroup/memory", "memory.limit_in_bytes")
        } else {
            continue;
        };
        let mut dir = std::path::PathBuf::from(root).join(path.trim_start_matches('/'));
        loop {
            let value = std::fs::read_to_string(dir.join(file)).ok();
            if let Some(v) = value.and_then(|v| v.trim().parse::<u64>().ok()) {
                lowest = Some(lowest.map_or(v, |l| l.min(v)));
            }
            if dir.as_os_str() == root || !dir.pop() {
                break;
            }
        }
    }
    lowest
}

/// The share of the machine's memory (see [`machine_memory`]) that `vispred plan` may use
/// unless told otherwise: the rest is the system's and other processes'.
pub const DEFAULT_MEMORY_SHARE: f64 = 0.75;

/// The default memory budget when the machine's memory cannot be read.
pub const FALLBACK_MEMORY_LIMIT: u64 = 8 << 30;

/// [`DEFAULT_MEMORY_SHARE`] of [`machine_memory`], or [`FALLBACK_MEMORY_LIMIT`].
pub fn default_memory_limit() -> u64 {
    machine_memory().map_or(FALLBACK_MEMORY_LIMIT, |m| (m as f64 * DEFAULT_MEMORY_SHARE) as u64)
}

/// A byte count for people: `200 MiB`, `1.5 GiB`.
#[derive(Clone, Copy, Debug)]
pub struct Bytes(pub u64);

impl fmt::Display for Bytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
        let mut v = self.0 as f64;
        let mut u = 0;
        while v >= 1024.0 && u + 1 < UNITS.len() {
            v /= 1024.0;
            u += 1;
        }
        if u == 0 || v.fract() == 0.0 { write!(f, "{v} {}", UNITS[u]) } else { write!(f, "{v:.1} {}", UNITS[u]) }
    }
}

/// Reads a memory size as Fast Downward's driver does: a number of bytes, or a number with a
/// binary unit `K`, `M`, `G` or `T` (optionally followed by `iB` or `B`): `200M`, `1.5G`, `8GiB`.
pub fn parse_memory_size(s: &str) -> Option<u64> {
    let t = s.trim();
    let digits_end = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (number, unit) = t.split_at(digits_end);
    let value: f64 = number.parse().ok()?;
    let shift = match unit.trim().to_ascii_lowercase().trim_end_matches("ib").trim_end_matches('b') {
        "" => 0,
        "k" => 10,
        "m" => 20,
        "g" => 30,
        "t" => 40,
        _ => return None,
    };
    let bytes = value * (1u64 << shift) as f64;
    (bytes.is_finite() && bytes >= 1.0 && bytes < u64::MAX as f64).then_some(bytes as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_sizes_read_as_fast_downwards_driver_reads_them() {
        assert_eq!(parse_memory_size("200M"), Some(200 << 20));
        assert_eq!(parse_memory_size("8GiB"), Some(8 << 30));
        assert_eq!(parse_memory_size("1.5G"), Some(3 << 29));
        assert_eq!(parse_memory_size("4096"), Some(4096));
        assert_eq!(parse_memory_size("64 kB"), Some(64 << 10));
        for bad in ["", "M", "-1G", "0", "1e30", "3X", "NaN", "1.2.3M"] {
            assert_eq!(parse_memory_size(bad), None, "{bad}");
        }
        assert_eq!(Bytes(200 << 20).to_string(), "200 MiB");
        assert_eq!(Bytes(3 << 29).to_string(), "1.5 GiB");
    }

    #[test]
    fn deadlines_beyond_what_an_instant_holds_are_none() {
        assert_eq!(Budget::unlimited().with_timeout(1e20).deadline, None);
        assert!(Budget::unlimited().with_timeout(f64::NAN).deadline.is_some_and(|d| d <= Instant::now()));
        assert!(Budget::unlimited().with_timeout(-1.0).deadline.is_some_and(|d| d <= Instant::now()));
    }

    #[test]
    fn a_passed_deadline_stops_the_meter_at_its_next_check() {
        let budget = Budget::unlimited().with_timeout(-1.0);
        let mut m = Meter::new(&budget, Phase::Grounding);
        let stopped = (0..TICKS_PER_CHECK).map(|_| m.tick()).position(|r| r.is_err());
        assert_eq!(stopped, Some(TICKS_PER_CHECK as usize - 1));
        assert!(matches!(m.check(), Err(PlanError::Timeout { phase: Phase::Grounding })));
    }

    #[test]
    fn a_budget_below_what_the_process_holds_is_out_of_memory() {
        let budget = Budget::unlimited().with_memory(1);
        let mut m = Meter::new(&budget, Phase::Grounding);
        m.grow(4096); // counts only where /proc is absent
        match m.check() {
            Err(PlanError::OutOfMemory { limit: 1, used, phase: Phase::Grounding }) => assert!(used > 1),
            other => panic!("{other:?}"),
        }
        assert!(Meter::new(&Budget::unlimited().with_memory(u64::MAX), Phase::Grounding).check().is_ok());
    }

    #[test]
    fn the_machine_has_memory_and_the_default_budget_is_a_share_of_it() {
        if let Some(m) = machine_memory() {
            assert!(m > 0);
            assert_eq!(default_memory_limit(), (m as f64 * DEFAULT_MEMORY_SHARE) as u64);
            assert!(resident_memory().is_some_and(|r| r > 0 && r < m));
        } else {
            assert_eq!(default_memory_limit(), FALLBACK_MEMORY_LIMIT);
        }
    }
}
