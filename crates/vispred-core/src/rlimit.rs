//! OS resource limits (Linux `setrlimit`) for the child processes vispred starts — sandboxed
//! predicate workers and benchmark planners — and the CPU accounting a worker does on itself.
//!
//! [`ChildLimits::apply`] is meant for `CommandExt::pre_exec`: between `fork` and `exec` only
//! async-signal-safe calls are allowed, so that path calls nothing but `getrlimit` and
//! `setrlimit`, allocates nothing and takes no lock (an `io::Error` from the OS error code is
//! a plain integer).

use std::io;

/// The limits a child process starts with. `None` / `false` leaves a limit as inherited.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ChildLimits {
    /// `RLIMIT_AS`, soft and hard, in bytes: an allocation past it fails instead of swapping
    /// the machine.
    pub address_space_bytes: Option<u64>,
    /// `RLIMIT_CPU` as `(soft, hard)` seconds: SIGXCPU at the soft limit, SIGKILL at the hard.
    pub cpu_seconds: Option<(u64, u64)>,
    /// `RLIMIT_CORE` 0: a process killed by a limit leaves no (possibly multi-GiB) core file.
    pub no_core_dumps: bool,
    /// Lower each requested limit to the hard limit this process already has, instead of
    /// failing: raising a hard limit fails without privileges (e.g. under a batch system's
    /// caps), and would fail every start.
    pub within_current: bool,
}

impl ChildLimits {
    /// Applies the limits to the calling process, in the order address space, CPU, core;
    /// the first failure is returned and the later limits are not set. Async-signal-safe: may
    /// run between `fork` and `exec`.
    pub fn apply(&self) -> io::Result<()> {
        if let Some(bytes) = self.address_space_bytes {
            self.set(libc::RLIMIT_AS, bytes, bytes)?;
        }
        if let Some((soft, hard)) = self.cpu_seconds {
            self.set(libc::RLIMIT_CPU, soft, hard)?;
        }
        if self.no_core_dumps {
            self.set(libc::RLIMIT_CORE, 0, 0)?;
        }
        Ok(())
    }

    fn set(&self, resource: libc::__rlimit_resource_t, soft: u64, hard: u64) -> io::Result<()> {
        if self.within_current {
            let hard = hard.min(get(resource)?.rlim_max as u64);
            set(resource, soft.min(hard), hard)
        } else {
            set(resource, soft, hard)
        }
    }
}

fn get(resource: libc::__rlimit_resource_t) -> io::Result<libc::rlimit> {
    let mut lim = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit fills the struct it is given; it is async-signal-safe.
    if unsafe { libc::getrlimit(resource, &mut lim) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(lim)
}

fn set(resource: libc::__rlimit_resource_t, soft: u64, hard: u64) -> io::Result<()> {
    let lim = libc::rlimit { rlim_cur: soft as libc::rlim_t, rlim_max: hard as libc::rlim_t };
    // SAFETY: setrlimit reads a valid rlimit struct; it is async-signal-safe.
    if unsafe { libc::setrlimit(resource, &lim) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

/// CPU time this process has used (user plus system), in milliseconds; 0 if the OS does not
/// say.
pub fn cpu_used_ms() -> u64 {
    // SAFETY: getrusage fills the zeroed struct it is given.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) } != 0 {
        return 0;
    }
    let ms = |t: libc::timeval| t.tv_sec as u64 * 1000 + t.tv_usec as u64 / 1000;
    ms(usage.ru_utime) + ms(usage.ru_stime)
}

/// Lets this process use `budget_s` more seconds of CPU: the soft `RLIMIT_CPU` becomes the
/// whole seconds used so far plus the budget (SIGXCPU kills the process past it), never above
/// the hard limit. `RLIMIT_CPU` counts whole seconds, so the process gets between
/// `budget_s - 1` and `budget_s` more seconds.
pub fn set_cpu_budget(budget_s: u64) -> io::Result<()> {
    let hard = get(libc::RLIMIT_CPU)?.rlim_max;
    let used_s = cpu_used_ms() / 1000;
    set(libc::RLIMIT_CPU, (used_s + budget_s).min(hard), hard)
}

#[cfg(test)]
mod tests {
    use std::os::unix::process::CommandExt;
    use std::process::Command;

    use super::*;

    /// What a shell started after `setup` ran in the child reports: `ulimit -v` (KiB), `-t`
    /// (soft CPU seconds), `-Ht` (hard CPU seconds), `-c`. `None` if the start failed.
    fn child_ulimits(setup: impl FnMut() -> io::Result<()> + Send + Sync + 'static) -> Option<Vec<String>> {
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "ulimit -v; ulimit -t; ulimit -Ht; ulimit -c"]);
        // SAFETY: every `setup` below only calls getrlimit, setrlimit and getrusage.
        unsafe {
            cmd.pre_exec(setup);
        }
        let out = cmd.output().ok()?;
        Some(String::from_utf8_lossy(&out.stdout).lines().map(str::to_string).collect())
    }

    fn inherited() -> Vec<String> {
        child_ulimits(|| Ok(())).unwrap()
    }

    #[test]
    fn a_child_starts_with_the_limits() {
        let limits = ChildLimits {
            address_space_bytes: Some(1 << 30),
            cpu_seconds: Some((100, 120)),
            no_core_dumps: true,
            within_current: false,
        };
        assert_eq!(child_ulimits(move || limits.apply()).unwrap(), ["1048576", "100", "120", "0"]);
    }

    #[test]
    fn a_limit_left_out_is_inherited() {
        let limits = ChildLimits { cpu_seconds: Some((50, 60)), ..ChildLimits::default() };
        let (inherited, got) = (inherited(), child_ulimits(move || limits.apply()).unwrap());
        assert_eq!(got[0], inherited[0]);
        assert_eq!(got[1..3], ["50", "60"]);
        assert_eq!(got[3], inherited[3]);
    }

    /// Lowers the hard CPU limit to 300 s, then asks for more.
    fn above_a_hard_limit(within_current: bool) -> Option<Vec<String>> {
        child_ulimits(move || {
            ChildLimits { cpu_seconds: Some((300, 300)), ..ChildLimits::default() }.apply()?;
            ChildLimits { cpu_seconds: Some((400, 500)), within_current, ..ChildLimits::default() }.apply()
        })
    }

    #[test]
    fn within_current_lowers_a_request_to_the_hard_limit() {
        assert_eq!(above_a_hard_limit(true).unwrap()[1..3], ["300", "300"]);
    }

    #[test]
    fn raising_a_hard_limit_fails_the_start() {
        // Root may raise hard limits; then there is nothing to check.
        if unsafe { libc::geteuid() } != 0 {
            assert_eq!(above_a_hard_limit(false), None);
        }
    }

    #[test]
    fn a_cpu_budget_counts_from_the_time_used() {
        let got = child_ulimits(|| {
            ChildLimits { cpu_seconds: Some((100, 200)), ..ChildLimits::default() }.apply()?;
            set_cpu_budget(7)
        })
        .unwrap();
        // A child that just started has used less than a second.
        assert_eq!(got[1..3], ["7", "200"]);
    }

    #[test]
    fn a_cpu_budget_stays_below_the_hard_limit() {
        let got = child_ulimits(|| {
            ChildLimits { cpu_seconds: Some((5, 10)), ..ChildLimits::default() }.apply()?;
            set_cpu_budget(60)
        })
        .unwrap();
        assert_eq!(got[1..3], ["10", "10"]);
    }
}
