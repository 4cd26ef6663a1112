//! Stopping a run on a signal (docs/user-guide.md, "Signals, checkpoints and restart").
//!
//! SIGINT (Ctrl-C), SIGTERM and SIGHUP are taken by a thread of their own, not by the default
//! action: the first asks the run to stop ([`super::INTERRUPT_SIGNAL`]); the run finishes its
//! step, writes a checkpoint and an "interrupted" summary, and the process exits with 128 + that
//! signal. A second signal is absorbed: one stop is delivered twice in the ordinary course of
//! things (GNU `timeout` signals the child and then its process group, `kill PID; kill --
//! -PGID`, Ctrl-C pressed twice), and it must not cost the checkpoint. A third exits at once
//! with the same code, but never in the middle of a checkpoint or summary: it waits until the
//! file being written ([`Critical`]) is in place (they are written to a temporary file and
//! renamed, so the one on disk is always whole). Signals that arrive together, before the
//! thread takes them, are taken in the order of their numbers (SIGHUP, SIGINT, SIGTERM), and the
//! same signal twice may be taken as one.

use super::INTERRUPT_SIGNAL;
use std::sync::Once;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The stop signals seen so far.
static SEEN: AtomicUsize = AtomicUsize::new(0);

/// Checkpoints and summaries being written now (a third signal waits for them).
static WRITING: AtomicUsize = AtomicUsize::new(0);

/// Take SIGINT, SIGTERM and SIGHUP as described above (once per process; later calls do
/// nothing). Without it the signals keep their default action.
pub fn install() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
        let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
            crate::io::eprint_line(
                "warning: cannot take SIGINT/SIGTERM/SIGHUP: a signal stops the run without \
                 a checkpoint",
            );
            return;
        };
        let spawned = std::thread::Builder::new()
            .name("deltasph-signals".into())
            .spawn(move || {
                for sig in signals.forever() {
                    on_signal(sig);
                }
            });
        if spawned.is_err() {
            crate::io::eprint_line(
                "warning: cannot start the signal thread: a signal stops the run without a \
                 checkpoint",
            );
        }
    });
}

/// The name of a stop signal, for the messages.
pub fn name(sig: usize) -> &'static str {
    match sig {
        2 => "SIGINT",
        15 => "SIGTERM",
        1 => "SIGHUP",
        _ => "interrupt",
    }
}

fn on_signal(sig: i32) {
    let n = SEEN.fetch_add(1, Ordering::SeqCst) + 1;
    match n {
        1 => INTERRUPT_SIGNAL.store(sig as usize, Ordering::SeqCst),
        2 => crate::io::eprint_line(&format!(
            "{}: already stopping (finishing the step, then the checkpoint); a third signal \
             exits at once",
            name(sig as usize)
        )),
        _ => {
            while WRITING.load(Ordering::SeqCst) > 0 {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            let first = INTERRUPT_SIGNAL.load(Ordering::SeqCst);
            signal_hook::low_level::exit(128 + first as i32);
        }
    }
}

/// A checkpoint or summary being written: a third signal waits until it is dropped.
pub struct Critical(());

impl Critical {
    pub fn enter() -> Self {
        WRITING.fetch_add(1, Ordering::SeqCst);
        Critical(())
    }
}

impl Drop for Critical {
    fn drop(&mut self) {
        WRITING.fetch_sub(1, Ordering::SeqCst);
    }
}
