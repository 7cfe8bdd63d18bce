//! Special files for the readers' tests (a FIFO, a link to /dev/zero) and a watchdog that
//! keeps a reader that blocks from hanging the suite.

#![allow(dead_code)]

use std::path::Path;
use std::sync::mpsc;
use std::time::Duration;

/// How long a reader may take to refuse a special file before the test calls it a hang.
pub const HANG: Duration = Duration::from_secs(10);

/// Makes a FIFO at `path`.
pub fn mkfifo(path: &Path) {
    let status = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .expect("run mkfifo");
    assert!(status.success(), "mkfifo {}", path.display());
}

/// Runs `read` on a thread and returns its result, or panics naming `what` when it has not
/// returned within [`HANG`]. A reader stuck opening the FIFO `fifo` is released afterwards
/// (a writer opens and closes it), so the thread does not outlive the test.
pub fn within_deadline<T: Send + 'static>(
    what: &str,
    fifo: Option<&Path>,
    read: impl FnOnce() -> T + Send + 'static,
) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(read());
    });
    match rx.recv_timeout(HANG) {
        Ok(value) => value,
        Err(_) => {
            if let Some(fifo) = fifo {
                // Opening for writing unblocks a reader waiting in open(); closing ends its read.
                let _ = std::fs::OpenOptions::new().write(true).open(fifo);
            }
            panic!("{what} did not return within {HANG:?} (it blocks on a special file)");
        }
    }
}
