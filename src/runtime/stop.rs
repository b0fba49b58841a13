//! Why a run ended ([`Stop`]), the controlled stop under way while it
//! runs (`Stopping`: its plan, its cause, its holds), and what the loop
//! returns ([`LoopOutcome`]).

use super::hold::Holds;
use super::operator::Signal;
use super::stop_plan::StopPlan;
use crate::plant::ActuatorError;
use crate::safety::{Fault, InteractionExceeded};
use crate::trace::Trace;

/// Why a run ended before its plan did.
#[derive(Debug, Clone, PartialEq)]
pub enum Stop {
    /// The safety monitor latched a fault.
    Safety(Fault),
    /// The backend failed to read, write or advance.
    Backend(ActuatorError),
    /// The operator stopped the run with a signal, at loop time `t` s:
    /// `controlled`, the first SIGINT's soft stop from where the leg was
    /// (stop category 1, played to its end); else at once (category 0:
    /// zero torque, drives off).
    Operator {
        /// The signal.
        signal: Signal,
        /// Category 1 (a soft stop) rather than 0.
        controlled: bool,
        /// When the loop saw it, s.
        t: f64,
        /// It came before the drives were enabled (during the checks or
        /// the enabling): they never went on.
        before_enable: bool,
    },
    /// The measured interaction torque crossed `[safety]
    /// interaction_limit` (a spasm, a patient fighting the motion): the
    /// controlled stop from that sample's reference, the torque envelope lowered
    /// to [`INTERACTION_ENVELOPE`] of what it was, played to its end (stop
    /// category 1), then drives off.
    Interaction {
        /// What crossed which limit, and when.
        exceeded: InteractionExceeded,
        /// When the controlled stop ended, s.
        t: f64,
        /// How long the leg was held compliant in all
        /// ([`super::Compliance`]), s; 0 on a plan without the law.
        held: f64,
    },
}

/// The share of the torque envelope an interaction stop keeps
/// ([`Stop::Interaction`]): the envelope is lowered to this much of what
/// it was, by at most [`super::ENVELOPE_LOWERING_STEP`] a sample, while
/// the leg is brought to rest, then it ramps to zero.
pub const INTERACTION_ENVELOPE: f64 = 0.5;

/// A controlled stop under way: its plan, why, and its compliant holds
/// (an interaction stop's, [`super::hold`]).
pub(super) struct Stopping {
    pub(super) plan: StopPlan,
    pub(super) cause: Cause,
    pub(super) holds: Holds,
}

/// Why a controlled stop (category 1) is under way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Cause {
    /// The operator's first SIGINT, seen at loop time `t` s.
    Operator(Signal, f64),
    /// The interaction torque over its limit.
    Interaction(InteractionExceeded),
}

impl Stop {
    /// Short reason, as in `summary.json`: `safety`, `diverged`,
    /// `link-lost`, `drive-fault`, `e-stop`, `invalid-measurement`,
    /// `operator`, `interaction`.
    pub fn reason(&self) -> &'static str {
        match self {
            Stop::Safety(_) => "safety",
            Stop::Operator { .. } => "operator",
            Stop::Interaction { .. } => "interaction",
            Stop::Backend(e) => match e {
                ActuatorError::Diverged { .. } => "diverged",
                ActuatorError::LinkLost { .. } => "link-lost",
                ActuatorError::DriveFault { .. } => "drive-fault",
                ActuatorError::EStop { .. } => "e-stop",
                ActuatorError::InvalidMeasurement { .. } => "invalid-measurement",
            },
        }
    }

    /// The latched safety fault, if that is why.
    pub fn fault(&self) -> Option<&Fault> {
        match self {
            Stop::Safety(f) => Some(f),
            _ => None,
        }
    }
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stop::Safety(fault) => write!(f, "{fault}"),
            Stop::Backend(e) => write!(f, "{e}"),
            Stop::Operator {
                signal,
                before_enable: true,
                ..
            } => write!(
                f,
                "operator stop before the drives were enabled: {} (the drives never went on)",
                signal.name()
            ),
            Stop::Operator {
                signal,
                controlled,
                t,
                ..
            } => write!(
                f,
                "operator stop at t = {t:.3} s: {} ({})",
                signal.name(),
                if *controlled {
                    "controlled: soft stop from where the leg was, then drives off; stop category 1"
                } else {
                    "at once: zero torque, drives off; stop category 0"
                }
            ),
            Stop::Interaction {
                exceeded: x,
                t,
                held,
            } if *held > 0.0 => write!(
                f,
                "interaction stop at t = {:.3} s: {} interaction torque {:.2} N·m over its limit {:.2} N·m; controlled: the leg held compliant for {held:.2} s (its weight carried, the drives damping, inside its range; a hold ends {:.1} s under the limit), then the soft stop from where it was with the torque envelope lowered to {:.0} %, ended at t = {t:.3} s, then drives off; stop category 1",
                x.t,
                x.joint,
                x.torque,
                x.limit,
                super::QUIET,
                INTERACTION_ENVELOPE * 100.0
            ),
            Stop::Interaction { exceeded: x, t, .. } => write!(
                f,
                "interaction stop at t = {:.3} s: {} interaction torque {:.2} N·m over its limit {:.2} N·m; controlled: soft stop from that sample's reference with the torque envelope lowered to {:.0} %, ended at t = {t:.3} s, then drives off; stop category 1",
                x.t,
                x.joint,
                x.torque,
                x.limit,
                INTERACTION_ENVELOPE * 100.0
            ),
        }
    }
}

/// What [`super::run_loop`] returns: the samples up to the end or the stop.
#[derive(Debug, Clone)]
pub struct LoopOutcome {
    /// The time series (complete, or up to and including the stop's sample).
    pub trace: Trace,
    /// Why it ended early, if it did.
    pub stop: Option<Stop>,
    /// The controlled stop that was under way when `stop` (something
    /// else: a fault, a lost link, an immediate signal) ended the run:
    /// its trigger, kept beside the last one.
    pub during: Option<StopTrigger>,
}

/// What began a stop, or a controlled stop (category 1) that something
/// else then ended ([`LoopOutcome::during`]); `summary.json`'s
/// `stop.triggers` entries. (Not [`crate::safety::Trigger`], a fault's
/// kind.)
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StopTrigger {
    /// `operator` or `interaction`, as [`Stop::reason`].
    pub reason: &'static str,
    /// When the controlled stop began, s: the sample whose interaction
    /// torque crossed the limit, or the loop time the operator's signal
    /// was seen.
    pub t: f64,
    /// One line, as printed.
    pub message: String,
}

impl Cause {
    /// The trigger, as kept when something else ends the stop.
    pub(super) fn trigger(&self) -> StopTrigger {
        match self {
            Cause::Operator(signal, t) => StopTrigger {
                reason: "operator",
                t: *t,
                message: format!(
                    "operator stop begun at t = {t:.3} s: {} (controlled: soft stop from where the leg was)",
                    signal.name()
                ),
            },
            Cause::Interaction(x) => StopTrigger {
                reason: "interaction",
                t: x.t,
                message: format!(
                    "interaction stop begun at t = {:.3} s: {} interaction torque {:.2} N·m over its limit {:.2} N·m",
                    x.t, x.joint, x.torque, x.limit
                ),
            },
        }
    }
}

impl LoopOutcome {
    /// What ended with `stop`, the controlled stop `stopping` under way, if
    /// any (its trigger kept when something other than its own end
    /// stopped the run).
    pub(super) fn of(trace: Trace, stop: Option<Stop>, stopping: &Option<Stopping>) -> Self {
        let during = interrupted(stopping, &stop);
        Self {
            trace,
            stop,
            during,
        }
    }
}

/// The trigger of the controlled stop under way, if something other than
/// its own end (`stop`) ended the run.
fn interrupted(stopping: &Option<Stopping>, stop: &Option<Stop>) -> Option<StopTrigger> {
    let played = matches!(
        stop,
        Some(
            Stop::Interaction { .. }
                | Stop::Operator {
                    controlled: true,
                    ..
                }
        )
    );
    stopping
        .as_ref()
        .filter(|_| stop.is_some() && !played)
        .map(|s| s.cause.trigger())
}
