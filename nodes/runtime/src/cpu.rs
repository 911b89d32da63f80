//! Which CPUs this process may run on, for benchmarks that pin node processes with
//! `taskset -c N` (one core beats two for a chain of wake-ups on a virtual machine).

/// The first CPU this process may run on (from `Cpus_allowed_list` in /proc/self/status),
/// or `None` where that is not readable.
pub fn first_allowed_cpu() -> Option<u32> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let list = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))?;
    list.trim()
        .split([',', '-'])
        .next()
        .and_then(|c| c.trim().parse().ok())
}
