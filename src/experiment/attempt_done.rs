//! [`AttemptDone`]: where one attempt's outcome goes, handed to the executor with the attempt. An
//! executor that runs attempts on the calling thread finishes it before it returns; one that hands
//! them elsewhere (remote workers) keeps it and finishes it when the outcome arrives, so no thread
//! waits for it.

use super::attempt_failure::AttemptFailure;
use super::supervisor::AttemptOutcome;

/// The one use of an attempt's outcome. Dropped unfinished, it reports the attempt as
/// [`AttemptFailure::Panicked`] while the thread unwinds, else as [`AttemptFailure::Cancelled`],
/// so that the supervisor never waits for an outcome that cannot come.
pub struct AttemptDone {
    send: Option<Box<dyn FnOnce(AttemptOutcome) + Send>>,
}

impl AttemptDone {
    pub fn new(send: impl FnOnce(AttemptOutcome) + Send + 'static) -> Self {
        Self { send: Some(Box::new(send)) }
    }

    /// Hands `outcome` on.
    pub fn finish(mut self, outcome: AttemptOutcome) {
        if let Some(send) = self.send.take() {
            send(outcome);
        }
    }
}

impl Drop for AttemptDone {
    fn drop(&mut self) {
        if let Some(send) = self.send.take() {
            let failure =
                if std::thread::panicking() { AttemptFailure::Panicked } else { AttemptFailure::Cancelled };
            send(AttemptOutcome::Failed(failure));
        }
    }
}

impl std::fmt::Debug for AttemptDone {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AttemptDone").field("finished", &self.send.is_none()).finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    #[test]
    fn an_outcome_is_handed_on_once_and_a_dropped_attempt_is_not_lost() {
        let (tx, rx) = mpsc::channel();
        let sender = |tx: &mpsc::Sender<AttemptOutcome>| {
            let tx = tx.clone();
            AttemptDone::new(move |o| tx.send(o).expect("receiver"))
        };
        sender(&tx).finish(AttemptOutcome::Failed(AttemptFailure::Panicked));
        assert_eq!(rx.try_recv(), Ok(AttemptOutcome::Failed(AttemptFailure::Panicked)));
        drop(sender(&tx));
        assert_eq!(rx.try_recv(), Ok(AttemptOutcome::Failed(AttemptFailure::Cancelled)));
        let done = sender(&tx);
        let unwound = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || {
            let _held = done;
            panic!("an executor that panics holding the attempt");
        }));
        assert!(unwound.is_err());
        assert_eq!(rx.try_recv(), Ok(AttemptOutcome::Failed(AttemptFailure::Panicked)));
        assert!(rx.try_recv().is_err(), "one outcome per attempt");
    }
}
