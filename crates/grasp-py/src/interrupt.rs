//! Long native work that Python can interrupt and watch.
//!
//! An evaluation or a validation report runs for minutes in native code. Python runs its
//! signal handlers (Ctrl-C's `KeyboardInterrupt`, a SIGTERM handler) only on its main thread
//! and only between bytecodes, so a call that computes on the calling thread cannot be
//! interrupted until it returns. [`interruptible`] runs the work on a worker thread instead;
//! the calling thread waits for it without the GIL in slices of [`POLL`], and between
//! slices runs the signal handlers and reports the work's [`Progress`] to an optional Python
//! callback. When a handler or the callback raises, the work is cancelled, the worker
//! joined (it stops at its next check: a step of an episode, an object, a benchmark pass)
//! and the exception raised, with nothing of the work's result kept.

use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::Duration;

use grasp_core::progress::Progress;
use pyo3::prelude::*;

use crate::errors::panic_error;

/// How long the calling thread waits for the worker between two looks at Python's signals.
pub(crate) const POLL: Duration = Duration::from_millis(100);

/// Runs `work` on a worker thread without the GIL while the caller runs Python's signal
/// handlers and calls `on_progress(done, total)` (when given) every [`POLL`] (module docs).
///
/// The work receives the [`Progress`] to count its units in and to check between them. A
/// panic in the worker becomes `InternalError`, as in [`compute`](crate::errors::compute).
pub(crate) fn interruptible<T: Send>(
    py: Python<'_>,
    on_progress: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce(&Progress) -> PyResult<T> + Send,
) -> PyResult<T> {
    let progress = Progress::new();
    let finished = AtomicBool::new(false);
    let caller = thread::current();
    thread::scope(|scope| {
        let (progress, finished) = (&progress, &finished);
        let worker = scope.spawn(move || {
            // Raised when the work returns and when it panics, so the caller never waits
            // out a full slice for a worker that is done.
            struct Done<'a>(&'a AtomicBool, thread::Thread);
            impl Drop for Done<'_> {
                fn drop(&mut self) {
                    self.0.store(true, Ordering::SeqCst);
                    self.1.unpark();
                }
            }
            let _done = Done(finished, caller);
            work(progress)
        });
        let mut reported = None;
        while !finished.load(Ordering::SeqCst) {
            py.detach(|| thread::park_timeout(POLL));
            if finished.load(Ordering::SeqCst) {
                break;
            }
            let watched = py
                .check_signals()
                .and_then(|()| report(on_progress, progress, &mut reported));
            if let Err(interrupt) = watched {
                progress.cancel();
                // The result of the cancelled work, an error or a panic, is dropped: the
                // interrupt is what the caller sees.
                let _ = py.detach(|| worker.join());
                return Err(interrupt);
            }
        }
        let value = py
            .detach(|| worker.join())
            .unwrap_or_else(|panic| Err(panic_error(&panic)))?;
        report(on_progress, progress, &mut reported)?;
        Ok(value)
    })
}

/// Calls `on_progress(done, total)` when the counters changed since `reported`.
fn report(
    on_progress: Option<&Bound<'_, PyAny>>,
    progress: &Progress,
    reported: &mut Option<(u64, u64)>,
) -> PyResult<()> {
    let Some(callback) = on_progress else {
        return Ok(());
    };
    let now = (progress.done(), progress.total());
    if *reported != Some(now) {
        *reported = Some(now);
        callback.call1(now)?;
    }
    Ok(())
}
