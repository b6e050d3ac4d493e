//! How much memory this process may still use, so that programs refuse work that cannot fit
//! before they start it (a rollout's observations, a picture's pixels).

use std::fs;

/// The memory this process may still use, as far as Linux says: the least of the
/// available memory, the address-space limit and the control group's limit (`None`
/// elsewhere).
pub fn available() -> Option<u64> {
    let read = |path: &str| fs::read_to_string(path).ok();
    let meminfo = read("/proc/meminfo").and_then(|text| {
        let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
        let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kb * 1024)
    });
    let rlimit = read("/proc/self/limits").and_then(|text| {
        let line = text.lines().find(|l| l.starts_with("Max address space"))?;
        line.split_whitespace().nth(3)?.parse().ok()
    });
    let cgroup = read("/sys/fs/cgroup/memory.max").and_then(|t| t.trim().parse().ok());
    [meminfo, rlimit, cgroup].into_iter().flatten().min()
}

/// `bytes` in gigabytes, for messages.
pub fn gb(bytes: u64) -> f64 {
    bytes as f64 / 1e9
}
