//! How a replay ends: it runs to the end of the log, or a signal (SIGINT, SIGTERM, SIGHUP)
//! asks it to stop reading, after which it still scores, summarises and renames a complete
//! output. The request travels in a [`Stop`] the caller hands in; the result is an [`Outcome`].

use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::Arc;

/// A stop request shared with whoever receives the signals: the signal's number, 0 for none.
#[derive(Clone, Default)]
pub struct Stop(Arc<AtomicI32>);

impl Stop {
    /// A stop nobody requests (library callers, tests).
    pub fn never() -> Self {
        Stop::default()
    }

    /// First SIGINT, SIGTERM or SIGHUP: ask replay to stop reading; a second one quits at once
    /// (the temporary file is left, the destination untouched) with status 128 + the signal's
    /// number, as shells report a signal. Without handlers (cannot register) the default
    /// action applies: no output, no damage.
    pub fn on_signals() -> Self {
        use signal_hook::consts::{SIGINT, SIGTERM};
        #[cfg(unix)]
        let signals = [SIGINT, SIGTERM, signal_hook::consts::SIGHUP];
        #[cfg(not(unix))]
        let signals = [SIGINT, SIGTERM];
        let stop = Stop::default();
        let Ok(mut signals) = signal_hook::iterator::Signals::new(signals) else {
            return stop;
        };
        let flag = stop.0.clone();
        std::thread::spawn(move || {
            for signal in signals.forever() {
                if flag.swap(signal, Ordering::SeqCst) != 0 {
                    std::process::exit(128 + signal);
                }
            }
        });
        stop
    }

    /// Ask the replay to stop as if `signal` had arrived.
    pub fn request(&self, signal: i32) {
        self.0.store(signal, Ordering::SeqCst);
    }

    /// The signal that asked to stop, if one did.
    pub fn requested(&self) -> Option<Outcome> {
        match self.0.load(Ordering::SeqCst) {
            0 => None,
            signal => Some(Outcome::Interrupted { signal }),
        }
    }
}

/// How a replay that wrote its output ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The whole log was read.
    Completed,
    /// A signal stopped the reading; the output holds everything up to there.
    Interrupted { signal: i32 },
}

impl Outcome {
    /// The signal's name as the summary writes it; `None` when completed.
    pub fn signal_name(self) -> Option<&'static str> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        match self {
            Outcome::Completed => None,
            Outcome::Interrupted { signal: SIGINT } => Some("SIGINT"),
            Outcome::Interrupted { signal: SIGTERM } => Some("SIGTERM"),
            #[cfg(unix)]
            Outcome::Interrupted {
                signal: signal_hook::consts::SIGHUP,
            } => Some("SIGHUP"),
            Outcome::Interrupted { .. } => Some("a signal"),
        }
    }

    /// The process exit status: 0, or 128 + the signal's number.
    pub fn exit_status(self) -> u8 {
        match self {
            Outcome::Completed => 0,
            Outcome::Interrupted { signal } => u8::try_from(128 + signal).unwrap_or(1),
        }
    }
}
