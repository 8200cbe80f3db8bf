//! The machine a study's times were measured on, as far as the system
//! tells without privileges: OS, architecture, the processor's model name
//! (Linux's `/proc/cpuinfo`), the logical CPUs, the worker threads and the
//! host name. Two shards whose machines differ in any of these have times
//! that do not compare (`compare study merge` warns).

use crate::compare::Machine;

/// This machine, running `threads` worker threads.
pub(super) fn this_machine(threads: usize) -> Machine {
    let unknown = || "unknown".to_string();
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name") || l.starts_with("Model"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .filter(|s| !s.is_empty())
        .unwrap_or_else(unknown);
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .or_else(|| std::env::var("COMPUTERNAME").ok())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(unknown);
    Machine {
        os: std::env::consts::OS.into(),
        arch: std::env::consts::ARCH.into(),
        cpu,
        logical_cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
        threads,
        host,
    }
}
