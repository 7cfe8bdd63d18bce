//! Progress of long native work and the request to stop it.
//!
//! An evaluation, a validation report or a benchmark runs for as long as its caller asked,
//! on worker threads the caller cannot interrupt. A [`Progress`] is shared between the two:
//! the work adds what it will do to [`total`](Progress::total), counts what it has done in
//! [`done`](Progress::done) and checks [`is_cancelled`](Progress::is_cancelled) between its
//! units (episodes, objects, repeats); the caller reads the counters to show progress and
//! calls [`cancel`](Progress::cancel) to stop the work at its next check (Ctrl-C in the
//! command line). Work that was stopped returns [`Cancelled`] instead of a partial result.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

/// The shared counters and stop request of one piece of long work (see the module docs).
///
/// A handle: its clones share the same counters and the same request, so that the thread
/// that runs the work, the environments it steps and the thread that watches it each hold
/// one. Every method takes `&self`.
#[derive(Debug, Clone, Default)]
pub struct Progress {
    shared: Arc<Shared>,
}

#[derive(Debug, Default)]
struct Shared {
    cancelled: AtomicBool,
    done: AtomicU64,
    total: AtomicU64,
}

/// The work was stopped by [`Progress::cancel`] before it finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("cancelled after {done} of {total} units of work")]
pub struct Cancelled {
    /// Units done when the work stopped.
    pub done: u64,
    /// Units the work had announced.
    pub total: u64,
}

impl Progress {
    /// No work announced, none done, not cancelled.
    pub fn new() -> Self {
        Progress::default()
    }

    /// Asks the work to stop at its next check; the work then returns [`Cancelled`].
    pub fn cancel(&self) {
        self.shared.cancelled.store(true, Ordering::SeqCst);
    }

    /// Whether [`cancel`](Self::cancel) was called.
    pub fn is_cancelled(&self) -> bool {
        self.shared.cancelled.load(Ordering::SeqCst)
    }

    /// `Err(Cancelled)` once [`cancel`](Self::cancel) was called: the check the work makes
    /// between its units.
    pub fn check(&self) -> Result<(), Cancelled> {
        if self.is_cancelled() {
            Err(Cancelled {
                done: self.done(),
                total: self.total(),
            })
        } else {
            Ok(())
        }
    }

    /// Announces `units` more units of work.
    pub fn add_total(&self, units: u64) {
        self.shared.total.fetch_add(units, Ordering::Relaxed);
    }

    /// Counts `units` units as done.
    pub fn advance(&self, units: u64) {
        self.shared.done.fetch_add(units, Ordering::Relaxed);
    }

    /// Units done so far.
    pub fn done(&self) -> u64 {
        self.shared.done.load(Ordering::Relaxed)
    }

    /// Units announced so far (work made of several stages announces each as it starts).
    pub fn total(&self) -> u64 {
        self.shared.total.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_cancels() {
        let p = Progress::new();
        p.add_total(10);
        p.advance(3);
        assert_eq!((p.done(), p.total()), (3, 10));
        assert_eq!(p.check(), Ok(()));
        p.clone().cancel();
        assert!(p.is_cancelled());
        assert_eq!(p.check(), Err(Cancelled { done: 3, total: 10 }));
        let clone = p.clone();
        clone.advance(1);
        assert_eq!(p.done(), 4);
        assert_eq!(
            Cancelled { done: 3, total: 10 }.to_string(),
            "cancelled after 3 of 10 units of work"
        );
    }
}
