//! The holds of an interaction stop: while the person pushes on the straps
//! past `[safety] interaction_limit`, the drives follow the
//! [`Compliance`] law instead of the controller; once the interaction
//! torque has stayed under its limit for [`QUIET`], the stop's move to
//! rest is planned again from where the leg is, and the controller, reset,
//! brings it there ([`super::run_loop`]).

use nalgebra::Vector2;

use super::Compliance;
use crate::plant::{Command, Measurement};
use crate::reference::RefSample;
use crate::safety::SafetyMonitor;

/// How long the interaction torque must stay under its limit before a
/// hold ends, s.
pub const QUIET: f64 = 0.3;

/// The most holds one stop has: a spasm that comes back a fourth time
/// meets the controller's move to rest.
pub const MAX_HOLDS: usize = 3;

/// The most time one stop holds in all, s: a person who does not relax
/// within it is brought to rest by the controller (the envelope lowered).
pub const MAX_HOLD: f64 = 5.0;

/// A hold under way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Hold {
    /// The torque envelope over the hold (the stop's at its start).
    pub envelope: f64,
    /// Samples in a row with the interaction torque under its limit.
    pub quiet: usize,
    /// The last torque the hold asked for, N·m (held for a lost sample).
    asked: Vector2<f64>,
}

/// The holds of one controlled stop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Holds {
    /// The hold under way, if any.
    pub active: Option<Hold>,
    /// Holds begun.
    pub count: usize,
    /// Samples held, all holds.
    pub samples: usize,
}

impl Holds {
    /// Whether another hold may begin, at period `h`.
    pub fn may_hold(&self, h: f64) -> bool {
        self.count < MAX_HOLDS && (self.samples as f64) * h < MAX_HOLD
    }

    /// A hold begins, at torque envelope `envelope`.
    pub fn begin(&mut self, envelope: f64) {
        self.count += 1;
        self.active = Some(Hold {
            envelope,
            quiet: 0,
            asked: Vector2::zeros(),
        });
    }

    /// The sample just taken was held: `over` whether its interaction
    /// torque was over the limit. `true` when the hold ends here (quiet
    /// for [`QUIET`], or [`MAX_HOLD`] spent).
    pub fn held(&mut self, over: bool, h: f64) -> bool {
        let Some(hold) = self.active.as_mut() else {
            return false;
        };
        self.samples += 1;
        hold.quiet = if over { 0 } else { hold.quiet + 1 };
        let quiet = hold.quiet as f64 * h >= QUIET - 1e-9;
        let spent = self.samples as f64 * h >= MAX_HOLD - 1e-9;
        if quiet || spent {
            self.active = None;
            true
        } else {
            false
        }
    }

    /// Time held, s, at period `h`.
    pub fn seconds(&self, h: f64) -> f64 {
        // To the microsecond: 57 samples of 0.01 s are 0.57 s, not
        // 0.5700000000000001.
        (self.samples as f64 * h * 1e6).round() / 1e6
    }
}

impl Hold {
    /// The held sample's command at loop time `t`: zero torque, drives
    /// off once the monitor objects to the measurement; else the law's
    /// torque within the monitor's envelope and torque-rate limit (for a
    /// lost sample the last one asked), its damping on the drives. With
    /// the reference recorded for it: the measured pose, at rest.
    pub fn command(
        &mut self,
        law: &Compliance,
        monitor: &mut SafetyMonitor,
        m: &Measurement,
        t: f64,
    ) -> (Command, RefSample) {
        let r = RefSample {
            theta: m.theta,
            theta_dot: Vector2::zeros(),
            theta_ddot: Vector2::zeros(),
        };
        if monitor.check_measurement(t, m).is_some() {
            return (Command::OFF, r);
        }
        if m.fresh {
            self.asked = law.torque(&m.theta);
        }
        let mut command = monitor.command(t, self.asked, self.envelope);
        if command.enable {
            command.damping = Vector2::from(law.damping);
        }
        (command, r)
    }
}
