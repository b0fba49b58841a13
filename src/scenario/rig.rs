//! `[rig]`: how `testbed deploy` talks to a rig, and how the rig emulator
//! answers.

use serde::{Deserialize, Serialize};

/// `[rig]`. The control period is the scenario's `time.sample_time`
/// (0.001–0.1 s for a rig).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RigSpec {
    /// How long the host waits in each period for the rig's reply to its
    /// poll, as a fraction of the period (0 < x ≤ 0.8).
    pub reply_timeout: f64,
    /// Polls re-sent within that window when no reply came (a lost
    /// datagram costs a retry, not the sample).
    pub retries: u32,
    /// The host's watchdog: this many consecutive periods without a valid
    /// measurement → zero torque, drives off, latched `link-lost` fault.
    pub watchdog_periods: u32,
    /// The rig's own watchdog, sent in every command: it disables its
    /// drives when no valid command arrives for this many periods.
    pub rig_watchdog_periods: u32,
    /// SCHED_FIFO priority asked for the control loop's thread (1–99; 0:
    /// do not ask). ros2_control's controller manager asks for 50.
    pub priority: i32,
    /// Lock the process's memory (`mlockall`), so the loop never waits on a
    /// page fault.
    pub lock_memory: bool,
    /// Command motor currents instead of joint torques: `[rig.current]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub current: Option<CurrentSpec>,
    /// Command winding voltages, V, instead of joint torques: the host
    /// converts each torque through the scenario's `[actuator]` drive model
    /// (V = R τ / (η N k_t) + k_e N θ̇, θ̇ the rig's measured velocity), the
    /// same code as the simulated voltage drive; both joints need
    /// `kind = "motor"`.
    pub voltage: bool,
    /// World z of the surface the rig's foot moves over (a treadmill
    /// deck), m, in the URDF's world frame (the hip joint at the base
    /// link's height): `deploy`'s soft moves lift the foot 5 mm clear of
    /// it. Absent: the rig has no deck under the foot and the moves are
    /// not lifted. A setting of the rig's own: the simulated plant's
    /// `[contact]` never shapes what the real rig is told.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deck_height: Option<f64>,
    /// The file holding the key shared with the rig (64 hex digits, mode
    /// 0600: `testbed rig-keygen FILE`), relative to the scenario's
    /// directory; `deploy --key-file` overrides it. Never printed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub key_file: Option<std::path::PathBuf>,
}

impl Default for RigSpec {
    fn default() -> Self {
        Self {
            reply_timeout: 0.3,
            retries: 3,
            watchdog_periods: 2,
            rig_watchdog_periods: 5,
            priority: 50,
            lock_memory: true,
            current: None,
            voltage: false,
            deck_height: None,
            key_file: None,
        }
    }
}

/// `[rig.current]`: the drives take motor current, i = τ / (k_t · N).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentSpec {
    /// Motor torque constant k_t `[hip, knee]`, N·m/A (the motor's data
    /// sheet).
    pub torque_constant: [f64; 2],
    /// Gear ratio N `[hip, knee]`, motor turns per joint turn (efficiency
    /// folded in, if the rig's identification did).
    pub gear_ratio: [f64; 2],
}

impl CurrentSpec {
    /// Joint torque `tau` (N·m) of joint `i` as motor current, A.
    pub fn current(&self, i: usize, tau: f64) -> f64 {
        tau / (self.torque_constant[i] * self.gear_ratio[i])
    }

    /// Motor current `amps` (A) of joint `i` as joint torque, N·m.
    pub fn torque(&self, i: usize, amps: f64) -> f64 {
        amps * self.torque_constant[i] * self.gear_ratio[i]
    }
}
