//! The operator's stop: a signal (Ctrl-C, `kill`, a closed terminal) seen
//! by the loop at its next sample, as any other stop.
//!
//! The signal handler only stores into an atomic ([`OperatorStop::raise`]:
//! no allocation, no lock); the loop reads it once per sample
//! ([`OperatorStop::request`]). The first SIGINT asks for a controlled
//! stop (IEC 60204-1 stop category 1: the soft stop planned from where the
//! leg is, the torque ramped down, then the drives off); a second SIGINT,
//! or SIGTERM or SIGHUP, stops at once (category 0: zero torque, drives
//! off).

use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::Arc;

/// Which signal: what `summary.json`'s stop message and the exit code say.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// Ctrl-C in the terminal.
    Int,
    /// `kill` (a service manager's stop).
    Term,
    /// The terminal closed.
    Hup,
}

impl Signal {
    /// `SIGINT`, `SIGTERM`, `SIGHUP`.
    pub fn name(self) -> &'static str {
        match self {
            Signal::Int => "SIGINT",
            Signal::Term => "SIGTERM",
            Signal::Hup => "SIGHUP",
        }
    }

    /// Its number on Linux: a command stopped by it exits 128 + this.
    pub fn number(self) -> i32 {
        match self {
            Signal::Int => 2,
            Signal::Term => 15,
            Signal::Hup => 1,
        }
    }

    fn bit(self) -> u32 {
        match self {
            Signal::Int => 0,
            Signal::Term => 1,
            Signal::Hup => 2,
        }
    }
}

/// What the operator asked for, as the loop reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Request {
    /// The signal that decided it (the immediate one where there is one).
    pub signal: Signal,
    /// Stop at once (category 0) rather than with a soft stop (category 1).
    pub immediate: bool,
}

/// A stop flag shared by signal handlers and the loop. Clones share it.
/// Layout: bits 0-2 which signals came (SIGINT, SIGTERM, SIGHUP), bits
/// 8 and up how many SIGINTs.
#[derive(Debug, Clone, Default)]
pub struct OperatorStop(Arc<AtomicU32>);

impl OperatorStop {
    /// A flag no signal has set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records `signal`. Async-signal-safe: atomics only.
    pub fn raise(&self, signal: Signal) {
        let add = if signal == Signal::Int { 1 << 8 } else { 0 };
        self.0.fetch_add(add, Ordering::SeqCst);
        self.0.fetch_or(1 << signal.bit(), Ordering::SeqCst);
    }

    /// What has been asked so far, if anything.
    pub fn request(&self) -> Option<Request> {
        let v = self.0.load(Ordering::SeqCst);
        let ints = v >> 8;
        for s in [Signal::Term, Signal::Hup] {
            if v & (1 << s.bit()) != 0 {
                return Some(Request {
                    signal: s,
                    immediate: true,
                });
            }
        }
        (ints > 0).then_some(Request {
            signal: Signal::Int,
            immediate: ints > 1,
        })
    }

    /// Routes SIGINT, SIGTERM and SIGHUP of this process to this flag
    /// (signal-hook's handlers: they only call [`OperatorStop::raise`]).
    /// Once registered, these signals no longer end the process: the
    /// command must look at the flag.
    pub fn register_signals(&self) -> std::io::Result<()> {
        use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
        for (number, signal) in [
            (SIGINT, Signal::Int),
            (SIGTERM, Signal::Term),
            (SIGHUP, Signal::Hup),
        ] {
            let flag = self.clone();
            // SAFETY: the handler touches nothing but an atomic integer
            // (no allocation, no lock): async-signal-safe.
            unsafe {
                signal_hook::low_level::register(number, move || flag.raise(signal))?;
            }
        }
        Ok(())
    }
}
