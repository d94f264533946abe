//! Stopping a campaign cleanly. SIGINT or SIGTERM sets a flag; the queue stops
//! starting tasks and the executor ends the running ones (none is left orphaned), what finished is
//! kept (and cached), and `bench` writes a report of the finished runs marked as stopped
//! — or, stopped before any test run, says why there is none — and exits 130. `bench
//! --resume` carries on from what is on disk.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

/// The exit status of a stopped run (128 + SIGINT, as shells report it).
pub const EXIT_STATUS: u8 = 130;

/// Turns SIGINT and SIGTERM into a stop request (once per process).
pub fn install() -> anyhow::Result<()> {
    static INSTALLED: std::sync::Once = std::sync::Once::new();
    let mut result = Ok(());
    INSTALLED.call_once(|| {
        result = ctrlc::set_handler(|| {
            if !STOP.swap(true, Ordering::SeqCst) {
                eprintln!(
                    "stopping: no new workers; the running ones are ended, what finished is kept"
                );
            }
        })
        .map_err(|e| anyhow::anyhow!("cannot handle SIGINT and SIGTERM: {e}"));
    });
    result
}

/// Whether a stop was asked for.
pub fn requested() -> bool {
    STOP.load(Ordering::SeqCst)
}
