//! SIGINT and SIGTERM: an interrupted run leaves the outputs it had not finished as they were
//! (their partials removed) and exits with 128 + the signal's number; a streamed run
//! ([`finish_gracefully`]) instead stops after the row it is writing and puts what it wrote in
//! place; one that waits on its input (a stalled pipe) is finished by the handler after
//! [`GRACE`]: the whole lines it wrote are renamed into place. A second signal always stops at
//! once.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

/// Whether the run finishes gracefully on a signal (a streamed run) instead of stopping.
static GRACEFUL: AtomicBool = AtomicBool::new(false);
/// Whether a signal asked a graceful run to stop.
static REQUESTED: AtomicBool = AtomicBool::new(false);
/// The signal that did.
static SIGNAL: AtomicI32 = AtomicI32::new(0);

/// How long a graceful run has to finish by itself after a signal.
const GRACE: std::time::Duration = std::time::Duration::from_secs(2);

/// Watch for SIGINT and SIGTERM on a thread of their own (nothing runs in the handler itself).
pub fn install() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return; // the default action stays: the run stops, and the next run removes partials
    };
    std::thread::spawn(move || {
        for signal in signals.forever() {
            SIGNAL.store(signal, Ordering::SeqCst);
            if GRACEFUL.load(Ordering::SeqCst) && !REQUESTED.swap(true, Ordering::SeqCst) {
                eprintln!(
                    "raig: interrupted; finishing the row being written (a second signal stops at once)"
                );
                std::thread::spawn(|| {
                    std::thread::sleep(GRACE);
                    // Still running: the run waits on its input. A streamed output holds only
                    // whole lines on disk (rows are written whole), so it is put in place.
                    for path in raig_io::atomic::persist_live_partials() {
                        eprintln!(
                            "raig: interrupted while waiting for input; the estimates written so far are in {} (whole lines)",
                            path.display()
                        );
                    }
                    std::process::exit(exit_code());
                });
                continue;
            }
            for path in raig_io::atomic::remove_live_partials() {
                eprintln!(
                    "raig: interrupted; removed the unfinished {} (the old output, if any, is as it was)",
                    path.display()
                );
            }
            std::process::exit(exit_code());
        }
    });
}

/// From now on, a signal asks the run to stop gracefully ([`requested`]).
pub fn finish_gracefully() {
    GRACEFUL.store(true, Ordering::SeqCst);
}

/// Whether a signal asked the run to stop.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// The exit code of a run stopped by the last signal: 128 + its number (130 for SIGINT).
pub fn exit_code() -> i32 {
    128 + SIGNAL.load(Ordering::SeqCst)
}
