//! Ctrl-C and `SIGTERM` during a run: the first signal asks the run to stop after the scene in
//! flight (its results are kept, the run folder is written as a partial run that `--resume`
//! completes); a second signal ends the process at once with the conventional code 128 + signal.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// A stop request, shared between the signal handlers and the run.
#[derive(Clone, Debug, Default)]
pub struct StopFlag {
    requested: Arc<AtomicBool>,
    signal: Arc<AtomicUsize>,
}

impl StopFlag {
    /// A flag nothing sets but [`StopFlag::request`] (tests, library callers).
    pub fn new() -> Self {
        Self::default()
    }

    /// A flag set by `SIGINT` or `SIGTERM`; a second such signal exits the process (130 or 143).
    pub fn on_signals() -> std::io::Result<Self> {
        let flag = Self::new();
        for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // The shutdown is registered first: it acts only when an earlier signal set the flag.
            signal_hook::flag::register_conditional_shutdown(signal, 128 + signal, flag.requested.clone())?;
            signal_hook::flag::register_usize(signal, flag.signal.clone(), signal as usize)?;
            signal_hook::flag::register(signal, flag.requested.clone())?;
        }
        Ok(flag)
    }

    /// Asks the run to stop after the scene in flight (as a signal does; `signal` 0 for none).
    pub fn request(&self, signal: i32) {
        self.signal.store(signal.max(0) as usize, Ordering::SeqCst);
        self.requested.store(true, Ordering::SeqCst);
    }

    /// Whether a stop was asked for.
    pub fn is_set(&self) -> bool {
        self.requested.load(Ordering::SeqCst)
    }

    /// The signal's name (`SIGINT`, `SIGTERM`), or `stop requested` when none was recorded.
    pub fn cause(&self) -> String {
        match self.signal.load(Ordering::SeqCst) as i32 {
            signal_hook::consts::SIGINT => "SIGINT".into(),
            signal_hook::consts::SIGTERM => "SIGTERM".into(),
            0 => "stop requested".into(),
            n => format!("signal {n}"),
        }
    }

    /// The exit code of a run stopped by this flag: 128 + the signal (130 for Ctrl-C).
    pub fn exit_code(&self) -> u8 {
        match self.signal.load(Ordering::SeqCst) {
            0 => 130,
            n => (128 + n).min(255) as u8,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_is_seen_with_its_cause_and_code() {
        let flag = StopFlag::new();
        assert!(!flag.is_set());
        let shared = flag.clone();
        shared.request(signal_hook::consts::SIGTERM);
        assert!(flag.is_set());
        assert_eq!(flag.cause(), "SIGTERM");
        assert_eq!(flag.exit_code(), 143);
    }
}
