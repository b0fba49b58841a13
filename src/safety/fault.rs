//! A latched stop: what tripped the monitor, and the fault that says when,
//! which joint, what, the value and the limit.

use std::fmt;

use serde::Serialize;

/// What tripped the monitor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Trigger {
    /// A joint angle left its range.
    Angle,
    /// A joint speed exceeded its limit.
    Velocity,
    /// The controller asked for more than the effort limit.
    Torque,
    /// A sensor reported NaN or infinity.
    NonFiniteSensor,
    /// The controller returned NaN or infinity.
    NonFiniteCommand,
    /// A sensor reported itself invalid.
    InvalidSensor,
    /// A drive reported a fault.
    DriveFault,
    /// The e-stop bit was set.
    EStop,
    /// An encoder's reading stayed within one count for the frozen-encoder
    /// window ([`crate::safety::SafetyMonitor::frozen_window`]) while the
    /// backend's own velocity sensor said the joint moved faster than
    /// [`FROZEN_SPEED`].
    FrozenEncoder,
    /// The backend's velocity sensor disagreed with its encoder's motion
    /// over the period by more than
    /// [`crate::safety::SafetyMonitor::velocity_bound`], two samples in a
    /// row: one of the two sensors lies.
    VelocityMismatch,
    /// The controller could not give a command: it failed
    /// ([`crate::control::Controller::failure`]; a Python controller's
    /// exception, a malformed return), said in [`Fault::detail`].
    Controller,
}

/// Speed above which an unchanging encoder reading is implausible, rad/s.
pub const FROZEN_SPEED: f64 = 0.5;
/// The shortest time an encoder must read the same (within one count)
/// while the joint moves faster than [`FROZEN_SPEED`] to trip
/// [`Trigger::FrozenEncoder`], s: 3 periods at 100 Hz, 30 at 1 kHz. In it
/// the joint moves at least 15 mrad, ten counts of a 12-bit encoder.
pub const FROZEN_WINDOW: f64 = 0.03;
/// Encoder counts a joint at [`FROZEN_SPEED`] must cross within the window:
/// a coarse encoder lengthens the window to this many counts' worth of
/// motion, so a slow but moving joint is never taken for a frozen one.
pub const FROZEN_COUNTS: f64 = 3.0;

/// A latched stop: when, which joint, what, the value and the limit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fault {
    /// Time of the measurement or command that tripped it, s.
    pub t: f64,
    /// The joint, where one is to blame.
    pub joint: Option<&'static str>,
    /// What tripped.
    pub trigger: Trigger,
    /// The offending value (rad, rad/s or N·m; NaN for status bits).
    pub value: f64,
    /// The limit it broke (NaN for status bits).
    pub limit: f64,
    /// What the controller said of its failure ([`Trigger::Controller`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let j = self.joint.unwrap_or("");
        write!(f, "safety stop at t = {:.3} s: ", self.t)?;
        match self.trigger {
            Trigger::Angle => write!(
                f,
                "{j} angle {:.4} rad outside its limit {:.4} rad",
                self.value, self.limit
            ),
            Trigger::Velocity => write!(
                f,
                "{j} speed {:.3} rad/s over its limit {:.3} rad/s",
                self.value, self.limit
            ),
            Trigger::Torque => write!(
                f,
                "{j} torque command {:.2} N·m over its limit {:.2} N·m",
                self.value, self.limit
            ),
            Trigger::NonFiniteSensor => write!(f, "{j} sensor reads {}", self.value),
            Trigger::NonFiniteCommand => write!(f, "{j} torque command is {}", self.value),
            Trigger::InvalidSensor => write!(f, "a sensor reports itself invalid"),
            Trigger::DriveFault => write!(f, "a drive reports a fault"),
            Trigger::EStop => write!(f, "e-stop pressed"),
            Trigger::FrozenEncoder => write!(
                f,
                "{j} encoder frozen: the same angle (within one count) for {FROZEN_WINDOW} s or more while the measured speed is {:.3} rad/s (> {:.1})",
                self.value, self.limit
            ),
            Trigger::Controller => write!(
                f,
                "the controller failed: {}",
                self.detail.as_deref().unwrap_or("(no reason given)")
            ),
            Trigger::VelocityMismatch => write!(
                f,
                "{j} velocity sensor disagrees with the encoder's motion by {:.3} rad/s (at most {:.3} rad/s allowed) two samples in a row: a sensor fault",
                self.value, self.limit
            ),
        }
    }
}
