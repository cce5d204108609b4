//! Child processes tied to the life of the thread that starts them.

use rustix::process::{Signal, getppid, set_parent_process_death_signal};
use std::os::unix::process::CommandExt;
use std::process::Command;

/// Arms `cmd` so that its process gets `signal` when the thread that spawns it dies, however it
/// dies (`PR_SET_PDEATHSIG`, so even on SIGKILL of this process), and is not started (the spawn
/// fails with `ESRCH`) if this process is already gone when the child starts. Spawn from a thread
/// that lives as long as the child should.
pub fn die_with_parent(cmd: &mut Command, signal: Signal) -> &mut Command {
    let parent = rustix::process::getpid();
    // SAFETY: between fork and exec the closure makes only two system calls (prctl and getppid,
    // through rustix, async-signal-safe) and allocates nothing: an `io::Error` from an errno does
    // not allocate.
    unsafe {
        cmd.pre_exec(move || {
            set_parent_process_death_signal(Some(signal))?;
            // The parent died before the signal was armed.
            if getppid() != Some(parent) {
                return Err(rustix::io::Errno::SRCH.into());
            }
            Ok(())
        })
    }
}
