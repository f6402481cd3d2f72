//! The machine a report ran on: CPU model, cores, load average (Linux
//! `/proc`; "unknown" elsewhere), and the crate's version.

use std::fmt::Write as _;

/// The CPU model name (first `model name` of `/proc/cpuinfo`).
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// The 1-, 5- and 15-minute load averages (`/proc/loadavg`).
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|| "unknown".into())
}

/// The header line of a report: machine, cores, version, load before
/// (`load_before`) and now.
pub fn header(load_before: &str) -> String {
    let mut s = String::new();
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let _ = write!(
        s,
        "Machine: {} ({cores} cores available); phasespace {}; load average (1, 5, 15 min) {load_before} at the start, {} at the end.",
        cpu_model(),
        env!("CARGO_PKG_VERSION"),
        load_average()
    );
    s
}
