//! [`WorkQueue`]: the supervisor's thread-safe queue of trial attempts waiting and under way, each handed
//! out as a [`Lease`] that only its holder can complete.

use std::collections::{HashMap, VecDeque};
use std::sync::{Condvar, Mutex};

/// A trial handed out for one attempt. Only the holder of the lease can complete it; a lease
/// that was given up (its trial handed out again) no longer completes anything.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lease {
    pub index: usize,
    /// 1-based.
    pub attempt: u32,
    id: u64,
}

#[derive(Default)]
struct QueueState {
    pending: VecDeque<(usize, u32)>,
    active: HashMap<u64, (usize, u32)>,
    next_id: u64,
    closed: bool,
}

/// The trials waiting to run and the attempts under way. Whoever runs trials pulls from it (local
/// worker threads that start child processes, or a bridge to remote workers) and hands the lease
/// back with its outcome; the supervisor decides about retries. Thread-safe.
#[derive(Default)]
pub struct WorkQueue {
    state: Mutex<QueueState>,
    ready: Condvar,
}

impl WorkQueue {
    /// A queue holding the first attempt of each trial in `indices`, in that order.
    pub fn new(indices: impl IntoIterator<Item = usize>) -> Self {
        let q = Self::default();
        q.lock().pending = indices.into_iter().map(|i| (i, 1)).collect();
        q
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, QueueState> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The next attempt to run, waiting while none is pending; `None` once the queue is closed.
    pub fn take(&self) -> Option<Lease> {
        let mut s = self.lock();
        loop {
            if s.closed {
                return None;
            }
            if let Some(lease) = Self::pop(&mut s) {
                return Some(lease);
            }
            s = self.ready.wait(s).unwrap_or_else(|p| p.into_inner());
        }
    }

    /// The next attempt to run, if one is pending now.
    pub fn try_take(&self) -> Option<Lease> {
        let mut s = self.lock();
        if s.closed { None } else { Self::pop(&mut s) }
    }

    fn pop(s: &mut QueueState) -> Option<Lease> {
        let (index, attempt) = s.pending.pop_front()?;
        let id = s.next_id;
        s.next_id += 1;
        s.active.insert(id, (index, attempt));
        Some(Lease { index, attempt, id })
    }

    /// Ends `lease`; `false` if it was not an active lease (never given out, or already ended),
    /// in which case its outcome must be rejected.
    pub fn complete(&self, lease: &Lease) -> bool {
        let mut s = self.lock();
        if s.active.get(&lease.id) != Some(&(lease.index, lease.attempt)) {
            return false;
        }
        s.active.remove(&lease.id);
        true
    }

    /// Puts trial `index` back for attempt `attempt`, at the front (retries run first).
    pub fn requeue(&self, index: usize, attempt: u32) {
        self.lock().pending.push_front((index, attempt));
        self.ready.notify_one();
    }

    /// Attempts under way.
    pub fn running(&self) -> usize {
        self.lock().active.len()
    }

    /// Attempts waiting to be handed out.
    pub fn pending(&self) -> usize {
        self.lock().pending.len()
    }

    /// No more work: every [`Self::take`] returns `None`.
    pub fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leases_complete_once_and_retries_go_first() {
        let q = WorkQueue::new([4, 5]);
        let a = q.take().unwrap();
        assert_eq!((a.index, a.attempt), (4, 1));
        assert!(q.complete(&a));
        assert!(!q.complete(&a), "a lease completes once");
        q.requeue(4, 2);
        let b = q.take().unwrap();
        assert_eq!((b.index, b.attempt), (4, 2));
        let forged = Lease { index: 9, attempt: 1, id: b.id };
        assert!(!q.complete(&forged), "a result for a trial that was not given is rejected");
        assert_eq!(q.running(), 1);
        q.close();
        assert_eq!(q.take(), None);
    }
}
