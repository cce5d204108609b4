//! The process's heap policy: large blocks go back to the operating system when freed.
//!
//! glibc's `malloc` maps a block of at least `M_MMAP_THRESHOLD` bytes on its own (returned to the
//! system by `free`) and takes smaller ones from the heap, where a freed block stays resident. The
//! threshold starts at 128 KiB but rises to the size of every mapped block that is freed, up to
//! 32 MiB: a trial's growing buffers (the chunked grids grow by half, the scan history doubles)
//! raise it within seconds, and from then on every buffer they outgrow stays resident beside its
//! successor. Setting the threshold fixes it (glibc's `mallopt(3)`), so the resident size
//! follows what the trial holds: on `ipa_office_g` with SLAM, seed 2, peak RSS 120.3 → 108.9 MB
//! at 1 MiB, 107.7 MB at 128 KiB; the 23 trials of the trajectory check took 3 % and 8 % longer
//! (blocks between the threshold and a few MiB are mapped and unmapped each time).
//! A no-op on other C libraries.

/// Blocks of at least this many bytes are mapped on their own and unmapped when freed (see the
/// module docs for the measurements behind it).
pub const MMAP_THRESHOLD_BYTES: usize = 1 << 20;

/// Applies the policy to this process; returns whether the C library took it (`false` on C
/// libraries other than glibc). Call once, first thing in `main`.
pub fn return_large_blocks_to_os() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only sets an allocator parameter; it has no memory-safety
        // preconditions and is safe to call at any time.
        unsafe { libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES as libc::c_int) == 1 }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    #[test]
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn glibc_takes_the_threshold() {
        assert!(super::return_large_blocks_to_os(), "glibc refused M_MMAP_THRESHOLD");
    }
}
