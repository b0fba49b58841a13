//! `[safety]`: the safety monitor's margins, the soft start and stop.

use serde::{Deserialize, Serialize};

/// `[safety]` in a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetySpec {
    /// Monitor on. Every shipped scenario has it on except the paper's own
    /// simulation, which had no monitor.
    pub enabled: bool,
    /// How far past the URDF angle limits a joint may go before the stop,
    /// rad.
    pub angle_margin: f64,
    /// How far past the URDF velocity limit a joint may go, rad/s.
    pub velocity_margin: f64,
    /// Before the trajectory, s: over its first half the torque limit ramps
    /// from 0 to full with `rest` held, over its second (lengthened to keep
    /// every joint under half its velocity limit) the leg moves at full
    /// torque from `rest` to the reference's first pose.
    pub soft_start: f64,
    /// After it: the torque limit ramps from full to 0 over this long
    /// while the reference returns to `rest`, s.
    pub soft_stop: f64,
    /// The pose `[hip, knee]` the leg rests in when the drives are off:
    /// where a run with a soft start begins and where its soft stop ends,
    /// rad (default hanging straight, θ = 0, where gravity needs no torque).
    /// Finite and inside the URDF joint range.
    pub rest: [f64; 2],
    /// `testbed deploy` reads the rig once before enabling its drives and
    /// refuses to start unless each joint is within this of `rest`, rad
    /// (0 < x ≤ 0.35; default 0.1, about 6°).
    pub rest_tolerance: f64,
    /// `[hip, knee]`, N·m: a measured interaction torque |τHR| over this (a
    /// spasm, a patient fighting the robot) begins the controlled stop
    /// (category 1): from that sample's reference, the torque envelope lowered to
    /// `runtime::INTERACTION_ENVELOPE` of what it was, then ramped to zero.
    /// Absent: not watched. Each > 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interaction_limit: Option<[f64; 2]>,
    /// `[hip, knee]`, N·m/s: the fastest the commanded torque may change,
    /// the last line behind every controller (a Python one too). The
    /// monitor holds each sample's command within `torque_rate` × the
    /// sample time of the previous one (a stall never earns a larger
    /// step), and counts the samples it clamped (`summary.json`'s
    /// `rate_limited`). Absent: [`DEFAULT_TORQUE_RISE`] from zero to the
    /// joint's effort limit. Each > 0. Only with the monitor on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_rate: Option<[f64; 2]>,
    /// Run a trajectory a drive cannot carry, one a joint needs more than
    /// its URDF effort limit for (`setup::torque_need`): refused unless
    /// this is true (a study of saturating drives); `testbed deploy`
    /// refuses it always.
    pub allow_saturation: bool,
}

/// The default `[safety] torque_rate` takes this long, s, to bring a
/// joint's command from zero to its URDF effort limit: a drive's
/// full-scale rise, two samples at 100 Hz. With the URDF's 60 N·m that is
/// 3000 N·m/s, 30 N·m a sample at h = 0.01 s; the largest step of a
/// shipped scenario's clean run that keeps it is 25.7 N·m (TSC on
/// `human-strap.toml`; tests/it/stall.rs checks that none is clamped).
pub const DEFAULT_TORQUE_RISE: f64 = 0.02;

impl Default for SafetySpec {
    fn default() -> Self {
        Self {
            enabled: true,
            // A joint resting on its mechanical stop is inside its range, but
            // rapier's limit constraint is solved in f32 and reads it up to
            // ~1e-4 rad past the stop; 0.005 rad (0.3°) past it is an overrun.
            angle_margin: 0.005,
            velocity_margin: 0.0,
            soft_start: 1.0,
            soft_stop: 1.0,
            rest: [0.0, 0.0],
            rest_tolerance: 0.1,
            interaction_limit: None,
            torque_rate: None,
            allow_saturation: false,
        }
    }
}
