//! What the emulator is set up with (its bounds, `EmulatorConfig`, the
//! scenario as the rig side runs it) and what it reports when it ends.

use serde::Serialize;

use crate::rig::faults::InjectedFault;
use crate::rig::link::Rejected;
use crate::scenario::{CommandReading, DriveMode, RigSpec, Scenario};
use crate::wire::auth::LinkKey;

/// A session ends when the host has sent nothing for this long, s, by
/// default ([`EmulatorConfig::idle`]).
pub const SESSION_IDLE: f64 = 1.0;

/// The longest watchdog the emulator grants a host, s (`--max-watchdog`):
/// a longer one asked for is held to this.
pub const MAX_WATCHDOG: f64 = 0.5;

/// The most damping the emulator's drives apply, N·m·s/rad: more asked
/// for is held to this (a rig's own maximum, as with the watchdog).
pub const MAX_DAMPING: f64 = 200.0;

/// How long the emulated exercise's τHR and τL take to fade once the
/// host's command says STOPPING, s: the shortest move of a controlled
/// stop (`testbed run` fades them over the stop's own move).
pub const STOP_FADE: f64 = 0.5;

/// What the emulator needs besides its plant and socket.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    /// The scenario's control period, s (the rig watchdog's default unit).
    pub period: f64,
    /// The plant's physics step, s: the emulator steps it in real time.
    pub physics_dt: f64,
    /// `[rig]` of the scenario (current mode, watchdog default).
    pub spec: RigSpec,
    /// Faults to inject.
    pub faults: Vec<InjectedFault>,
    /// The emulator stops after this long however things stand, s.
    pub duration: Option<f64>,
    /// The session ends when the host has sent nothing for this long, s
    /// ([`SESSION_IDLE`] by default), and not before the rig's watchdog
    /// has run out: a host that went silent with the drives on always
    /// sees the watchdog trip first.
    pub idle: f64,
    /// Seed of the packet-loss draws.
    pub seed: u64,
    /// The key shared with the host ([`crate::wire::auth`]).
    pub key: LinkKey,
    /// The longest watchdog granted, s ([`MAX_WATCHDOG`] by default): a
    /// host asking for more gets this.
    pub max_watchdog: f64,
}

/// What the emulator saw, printed when it ends.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EmulatorReport {
    /// Datagrams received from the host.
    pub received: u64,
    /// Commands accepted.
    pub accepted: u64,
    /// Rejected, by reason.
    pub rejected: Rejected,
    /// Datagrams from addresses other than the session's host.
    pub foreign: u64,
    /// Measurements sent.
    pub sent: u64,
    /// Datagrams dropped by `loss` (in + out).
    pub dropped: u64,
    /// Simulated time stepped, s.
    pub simulated: f64,
    /// Hellos whose tag verified but which were refused: replays (a nonce
    /// offered to another address or used already) or repeated too fast
    /// ([`crate::wire::handshake`]).
    pub hellos_refused: u64,
    /// Drives-off commands (ENABLE and REQUEST clear) accepted after the
    /// host had enabled the drives: the host's stop, [`crate::rig::udp::OFF_REPEATS`].
    pub drives_off_after_on: u64,
    /// The most the physics was behind real time when the emulator woke,
    /// s: about one physics step on an idle machine; tens of ms mean this
    /// process was not scheduled (a loaded machine), and its replies were
    /// late by as much.
    pub max_lag: f64,
    /// Why it ended.
    pub ended: String,
}

/// The scenario as the emulated rig's plant runs it: a rig that takes
/// winding voltages (`[rig] voltage`) puts the volts it receives on its
/// motors' windings as they are, whatever the scenario's `[actuator]`
/// command reading (that reading is the host's conversion).
pub fn rig_side(mut sc: Scenario) -> Scenario {
    if sc.rig.voltage {
        for a in [&mut sc.actuator.hip, &mut sc.actuator.knee] {
            a.drive = DriveMode::Voltage;
            a.command = CommandReading::Raw;
        }
    }
    sc
}

impl std::fmt::Display for EmulatorReport {
    /// The line `testbed rig-emulator` prints when it ends.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "emulator ended ({}): received {}, accepted {}, rejected {}, foreign {}, hellos refused {}, sent {}, dropped by loss {}, drives-off commands after the drives were on {}, simulated {:.3} s, physics lagged real time by at most {:.1} ms",
            self.ended,
            self.received,
            self.accepted,
            self.rejected.total(),
            self.foreign,
            self.hellos_refused,
            self.sent,
            self.dropped,
            self.drives_off_after_on,
            self.simulated,
            self.max_lag * 1e3
        )
    }
}
