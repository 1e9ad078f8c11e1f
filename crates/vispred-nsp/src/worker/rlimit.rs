//! OS resource limits for worker processes (Linux `setrlimit`).

use std::io;

fn set(resource: libc::__rlimit_resource_t, soft: u64, hard: u64) -> io::Result<()> {
    let lim = libc::rlimit { rlim_cur: soft as libc::rlim_t, rlim_max: hard as libc::rlim_t };
    // SAFETY: setrlimit reads a valid rlimit struct; it is async-signal-safe, so it may run
    // between fork and exec.
    if unsafe { libc::setrlimit(resource, &lim) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

/// Applied in the child before `exec`: address space, a lifetime CPU cap (the worker lowers
/// its soft limit per batch, see [`set_cpu_budget`]), and no core dumps when a limit kills it.
pub(crate) fn apply_child_limits(address_space: u64, cpu_lifetime_s: u64) -> io::Result<()> {
    set(libc::RLIMIT_AS, address_space, address_space)?;
    set(libc::RLIMIT_CPU, cpu_lifetime_s, cpu_lifetime_s)?;
    set(libc::RLIMIT_CORE, 0, 0)
}

/// CPU time this process has used, in milliseconds.
pub(crate) fn cpu_used_ms() -> u64 {
    // SAFETY: getrusage fills the zeroed struct it is given.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) } != 0 {
        return 0;
    }
    let ms = |t: libc::timeval| t.tv_sec as u64 * 1000 + t.tv_usec as u64 / 1000;
    ms(usage.ru_utime) + ms(usage.ru_stime)
}

/// Lets the coming batch use `budget_s` more seconds of CPU: the soft limit becomes the whole
/// seconds used so far plus the budget (SIGXCPU kills the process past it), never above the
/// hard cap. `RLIMIT_CPU` counts whole seconds, so the batch gets between `budget_s - 1` and
/// `budget_s` seconds.
pub(crate) fn set_cpu_budget(budget_s: u64) -> io::Result<()> {
    let mut lim = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit fills the struct it is given.
    if unsafe { libc::getrlimit(libc::RLIMIT_CPU, &mut lim) } != 0 {
        return Err(io::Error::last_os_error());
    }
    let used_s = cpu_used_ms() / 1000;
    let hard = lim.rlim_max;
    set(libc::RLIMIT_CPU, (used_s + budget_s).min(hard), hard)
}
