//! Ending `vbi` on SIGINT, SIGTERM or SIGHUP — Ctrl-C, `kill`, a Slurm job's
//! time limit or `scancel` — without leaving shared memory behind.
//!
//! The default action of those signals ends the process at once: its runs'
//! iceoryx2 files in `/dev/shm` (memory, not disk: tens of MB for a batch)
//! stay until a later `vbi` finds them dead ([`crate::transport::shm::cleanup_stale_runs`]),
//! which on a cluster node may be never. Here a thread waits for the signal,
//! kills the slave processes it started (they may be deep in a model's
//! set-up, not reading their stdin), removes this process's run files, says
//! so, and exits with 128 + the signal's number (the shell's convention). A sweep loses
//! nothing finished: every finished run is a complete line of results.csv
//! already, and the same command resumes it. SIGKILL cannot be caught: the
//! next `vbi` on the machine removes what such a run left.
//!
//! Only the `vbi` binary installs this (a host such as the Python package
//! keeps its own signal handling).

use std::time::Duration;

use signal_hook::consts::signal::{SIGHUP, SIGINT, SIGTERM};
use signal_hook::iterator::Signals;

/// Starts the thread that ends this process cleanly on SIGINT, SIGTERM or
/// SIGHUP.
///
/// # Errors
/// The signal handlers or the thread could not be set up.
pub fn end_cleanly_on_signals() -> std::io::Result<()> {
    let mut signals = Signals::new([SIGINT, SIGTERM, SIGHUP])?;
    std::thread::Builder::new()
        .name("vbi-signals".into())
        .spawn(move || {
            if let Some(signal) = signals.forever().next() {
                // The slaves first, so that none makes new files meanwhile.
                let killed = crate::transport::shm::kill_own_children(Duration::from_secs(1));
                let removed = crate::transport::shm::remove_own_runs();
                let cleaned = if killed + removed > 0 {
                    format!(
                        "; ended {killed} slave process(es), removed {removed} shared-memory \
                         file(s) of its runs"
                    )
                } else {
                    String::new()
                };
                eprintln!(
                    "vbi: stopped by {}{cleaned} (a sweep's finished runs are in its \
                     results.csv: the same command resumes it)",
                    name(signal)
                );
                std::process::exit(128 + signal);
            }
        })?;
    Ok(())
}

fn name(signal: i32) -> &'static str {
    match signal {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}
