//! Child processes as the supervisor (each attempt an `explore trial`) and the launcher (the four
//! `explore-<node>` processes) run them: started tied to the life of the thread that starts them
//! (a death signal), waited for with a timeout (on a pidfd: the exit is seen at once, without
//! polling), terminated (SIGTERM, a grace, SIGKILL), and always reaped, on drop too.

use rustix::fd::OwnedFd;
use rustix::process::{Pid, PidfdFlags, Signal, getppid, pidfd_open, set_parent_process_death_signal};
use std::io;
use std::os::unix::process::CommandExt;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

/// How often a wait looks again where the kernel gives no pidfd (Linux before 5.3).
const NO_PIDFD_STEP: Duration = Duration::from_millis(10);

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

/// A child process of ours, reaped before it is dropped (killed first if it still runs).
pub struct ChildProcess {
    child: Child,
    /// Readable once the process has exited; `None` where the kernel has no pidfds.
    pidfd: Option<OwnedFd>,
    status: Option<ExitStatus>,
}

impl ChildProcess {
    /// Starts `cmd`, which gets `death_signal` when the calling thread dies ([`die_with_parent`]).
    pub fn spawn(cmd: &mut Command, death_signal: Signal) -> io::Result<Self> {
        let child = die_with_parent(cmd, death_signal).spawn()?;
        // The child is ours and not yet reaped, so its pid names it.
        let pidfd =
            Pid::from_raw(child.id() as i32).and_then(|pid| pidfd_open(pid, PidfdFlags::empty()).ok());
        Ok(Self { child, pidfd, status: None })
    }

    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// Its exit status if it has exited (and is now reaped), without waiting.
    pub fn try_wait(&mut self) -> io::Result<Option<ExitStatus>> {
        if self.status.is_none() {
            self.status = self.child.try_wait()?;
        }
        Ok(self.status)
    }

    /// Waits up to `timeout` for it to exit; its status, or `None` if it still runs.
    pub fn wait_timeout(&mut self, timeout: Duration) -> io::Result<Option<ExitStatus>> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.try_wait()? {
                return Ok(Some(status));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            match &self.pidfd {
                Some(fd) => wait_readable(fd, left)?,
                None => std::thread::sleep(left.min(NO_PIDFD_STEP)),
            }
        }
    }

    /// Sends it `signal` unless it has been reaped (an exit the signal races is no error).
    pub fn signal(&mut self, signal: Signal) {
        if self.status.is_none()
            && let Some(pid) = Pid::from_raw(self.child.id() as i32)
        {
            let _ = rustix::process::kill_process(pid, signal);
        }
    }

    /// Kills it if it still runs and reaps it.
    pub fn kill(&mut self) -> io::Result<ExitStatus> {
        if let Some(status) = self.try_wait()? {
            return Ok(status);
        }
        let _ = self.child.kill();
        let status = self.child.wait()?;
        self.status = Some(status);
        Ok(status)
    }

    /// Asks it to stop (SIGTERM), gives it `grace`, then kills it; reaps it either way.
    pub fn terminate(&mut self, grace: Duration) -> io::Result<ExitStatus> {
        self.signal(Signal::TERM);
        match self.wait_timeout(grace)? {
            Some(status) => Ok(status),
            None => self.kill(),
        }
    }
}

impl Drop for ChildProcess {
    fn drop(&mut self) {
        let _ = self.kill();
    }
}

/// Waits until `fd` is readable or `timeout` has passed (an interrupted wait returns early: the
/// caller looks again).
fn wait_readable(fd: &OwnedFd, timeout: Duration) -> io::Result<()> {
    use rustix::event::{PollFd, PollFlags, Timespec, poll};
    // A timeout beyond what a timespec holds (about 292 billion years) waits without one.
    let timeout = Timespec::try_from(timeout).ok();
    let mut fds = [PollFd::new(fd, PollFlags::IN)];
    match poll(&mut fds, timeout.as_ref()) {
        Ok(_) | Err(rustix::io::Errno::INTR) => Ok(()),
        Err(e) => Err(e.into()),
    }
}

/// What [`reap_all`] had to do.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Reaped {
    /// Children still running after the grace, sent SIGTERM.
    pub signalled: usize,
    /// Of those, the ones still running after the SIGTERM's grace, killed.
    pub killed: usize,
}

/// Waits up to `grace` for every one of `children` to exit, then terminates those left (SIGTERM
/// to all at once, `term_grace`, SIGKILL); all are reaped when it returns.
pub fn reap_all<'a>(
    children: impl IntoIterator<Item = &'a mut ChildProcess>,
    grace: Duration,
    term_grace: Duration,
) -> Reaped {
    let mut children: Vec<&mut ChildProcess> = children.into_iter().collect();
    let wait_all = |children: &mut Vec<&mut ChildProcess>, limit: Duration| {
        let deadline = Instant::now() + limit;
        children.retain_mut(|c| {
            let left = deadline.saturating_duration_since(Instant::now());
            !matches!(c.wait_timeout(left), Ok(Some(_)))
        });
    };
    wait_all(&mut children, grace);
    let signalled = children.len();
    children.iter_mut().for_each(|c| c.signal(Signal::TERM));
    wait_all(&mut children, term_grace);
    let killed = children.len();
    for c in children {
        let _ = c.kill();
    }
    Reaped { signalled, killed }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(script: &str) -> Command {
        let mut cmd = Command::new("sh");
        cmd.args(["-c", script]);
        cmd
    }

    #[test]
    fn an_exit_is_seen_when_it_happens_and_a_running_child_is_waited_for_no_longer_than_asked() {
        let mut quick = ChildProcess::spawn(&mut sh("exit 3"), Signal::KILL).expect("sh starts");
        let t0 = Instant::now();
        let status = quick.wait_timeout(Duration::from_secs(30)).expect("wait").expect("it exited");
        assert_eq!(status.code(), Some(3));
        assert!(t0.elapsed() < Duration::from_secs(10), "{:?}", t0.elapsed());
        assert_eq!(quick.try_wait().expect("again").and_then(|s| s.code()), Some(3), "the status is kept");

        let mut slow = ChildProcess::spawn(&mut sh("sleep 30"), Signal::KILL).expect("sh starts");
        let t0 = Instant::now();
        assert_eq!(slow.wait_timeout(Duration::from_millis(100)).expect("wait"), None);
        assert!(t0.elapsed() >= Duration::from_millis(100));
        let killed = slow.kill().expect("killed");
        assert!(!killed.success());
    }

    #[test]
    fn terminate_asks_first_and_kills_a_child_that_ignores_it() {
        use std::os::unix::process::ExitStatusExt;
        let mut polite = ChildProcess::spawn(&mut sh("sleep 30"), Signal::KILL).expect("sh starts");
        let status = polite.terminate(Duration::from_secs(10)).expect("terminated");
        assert_eq!(status.signal(), Some(15), "SIGTERM was enough");
        // The shell ignores SIGTERM, and so does its sleep, which inherits that.
        let mut stubborn =
            ChildProcess::spawn(&mut sh("trap '' TERM; sleep 30"), Signal::KILL).expect("sh starts");
        std::thread::sleep(Duration::from_millis(200));
        let status = stubborn.terminate(Duration::from_millis(300)).expect("killed");
        assert_eq!(status.signal(), Some(9), "SIGKILL after the grace");
    }

    #[test]
    fn reap_all_signals_only_the_children_still_running() {
        let mut children: Vec<ChildProcess> = ["exit 0", "sleep 30", "exit 1"]
            .iter()
            .map(|s| ChildProcess::spawn(&mut sh(s), Signal::KILL).expect("sh starts"))
            .collect();
        let reaped = reap_all(&mut children, Duration::from_millis(500), Duration::from_secs(5));
        assert_eq!(reaped, Reaped { signalled: 1, killed: 0 });
        assert!(children.iter_mut().all(|c| c.try_wait().expect("status").is_some()), "all reaped");
    }
}
