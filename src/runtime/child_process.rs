//! Child processes tied to the life of the thread that starts them.

use std::os::unix::process::CommandExt;
use std::process::Command;

/// Arms `cmd` so that its process gets `signal` when the thread that spawns it dies, however it
/// dies (`PR_SET_PDEATHSIG`, so even on SIGKILL of this process), and exits at once with status
/// 1 if this process is already gone when the child starts. Spawn from a thread that lives as
/// long as the child should.
pub fn die_with_parent(cmd: &mut Command, signal: libc::c_int) -> &mut Command {
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: between fork and exec the closure calls only async-signal-safe functions (prctl,
    // getppid, _exit) and allocates nothing.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, signal as libc::c_ulong) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent died before the signal was armed.
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        })
    }
}
