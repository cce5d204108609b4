//! [`ProcessMemory`]: this process's resident memory now and at its peak, from Linux's
//! `/proc/self/status` (`VmRSS`, `VmHWM`). A reporting figure only (result lines, node reports,
//! the scaling benchmark), never read by a trial.

/// Resident memory of this process, KiB.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ProcessMemory {
    /// `VmRSS`: resident now.
    pub resident_kib: u64,
    /// `VmHWM`: the most resident so far.
    pub peak_resident_kib: u64,
}

impl ProcessMemory {
    /// Now; `None` where `/proc/self/status` cannot be read or lacks either field (not Linux).
    pub fn now() -> Option<Self> {
        Self::parse(&std::fs::read_to_string("/proc/self/status").ok()?)
    }

    /// The two fields of a `/proc/<pid>/status` text (`VmRSS:   1234 kB`).
    fn parse(status: &str) -> Option<Self> {
        let field = |name: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(name))
                .and_then(|rest| rest.trim().trim_end_matches("kB").trim().parse().ok())
        };
        Some(Self { resident_kib: field("VmRSS:")?, peak_resident_kib: field("VmHWM:")? })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_two_fields_of_a_status_text() {
        let status =
            "Name:\texplore\nVmPeak:\t  900 kB\nVmHWM:\t   52340 kB\nVmRSS:\t   40112 kB\nThreads:\t3\n";
        assert_eq!(
            ProcessMemory::parse(status),
            Some(ProcessMemory { resident_kib: 40112, peak_resident_kib: 52340 })
        );
        assert_eq!(ProcessMemory::parse("Name:\tx\nVmRSS:\t1 kB\n"), None, "no VmHWM");
        assert_eq!(ProcessMemory::parse("VmRSS:\tlots kB\nVmHWM:\t2 kB\n"), None, "not a number");
        // This process, on Linux: resident memory never exceeds its own peak.
        let m = ProcessMemory::now().expect("/proc/self/status on Linux");
        assert!(0 < m.resident_kib && m.resident_kib <= m.peak_resident_kib, "{m:?}");
    }
}
