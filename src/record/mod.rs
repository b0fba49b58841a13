//! Rerun recordings: every run as an offscreen `.rrd` file (3D scene and
//! time series), and `testbed inspect`, which reads one back with rerun's
//! own decoder.
//!
//! One recording per controller. Application id [`APPLICATION_ID`]; the
//! entity paths are the constants below (also in docs/recordings.md). Frames: the
//! URDF world frame, x forward, y left, z up, metres; times on the
//! [`TIMELINE`] timeline in seconds of simulated time.

mod blueprint;
mod inspect;
mod muscles;
mod scene;
mod stream;
mod write;

pub use crate::error::RecordError;
pub use blueprint::{EYE_POSITION, EYE_TARGET, LEGEND_HEADROOM};
pub use inspect::{
    blueprint_views, inspect, transform_rows, BlueprintView, EntitySummary, Inspection,
    TransformRow,
};
pub use write::{record_every, reference_tree, write_run, RunRecording};

/// The application id of every recording.
pub const APPLICATION_ID: &str = "exo-testbed";
/// The timeline of all temporal data: the loop's time, k · h, s (the
/// plan's and every fault's clock).
pub const TIMELINE: &str = "sim_time";
/// A second timeline on the joint and contact series: the backend's own
/// timestamp of each sample ([`crate::trace::Trace::t_backend`]), s; a
/// rig's starts when its session does.
pub const BACKEND_TIMELINE: &str = "backend_time";
/// Root of the 3D scene (view coordinates FLU: x forward, y left, z up).
pub const WORLD: &str = "world";
/// The reference ("ghost") leg: the exo's links at θr(t), translucent,
/// `world/reference/<link>`; hide it by hiding this subtree.
pub const REFERENCE_ROOT: &str = "world/reference";
/// Static text documents: `info/scenario` (TOML), `info/controller`
/// (TOML), `info/summary` (JSON, the `summary.json` schema).
pub const INFO_SCENARIO: &str = "info/scenario";
/// The controller's gains and nominal model, TOML.
pub const INFO_CONTROLLER: &str = "info/controller";
/// The run's summary, JSON with the `summary.json` schema.
pub const INFO_SUMMARY: &str = "info/summary";
/// The run's safety outcome, text: complete, or why and when it stopped.
pub const INFO_SAFETY: &str = "info/safety";
/// The torque envelope (soft start and stop), 0..1, as a scalar.
pub const TORQUE_SCALE: &str = "safety/torque_scale";
/// Foot contact: the normal force as a 3D arrow at the sole.
pub const FOOT_FORCE_ARROW: &str = "world/foot_force";
/// Foot contact: the normal force, N, as a scalar.
pub const FOOT_FORCE_SCALAR: &str = "contact/foot_normal_force";
/// Length of the foot-force arrow per newton, m/N.
pub const ARROW_M_PER_N: f64 = 0.01;
/// Per-joint scalar series, under `joints/<hip|knee>/`.
pub const JOINT_SERIES: [&str; 5] = ["angle/reference", "angle/measured", "error", "torque", "z3"];

/// The root of the muscles' series: `muscles/activation/<name>` (0..1)
/// and `muscles/force/<name>` (N).
pub(crate) const MUSCLES: &str = "muscles";

/// Whether a pair series has a finite sample: a patient's torque, an
/// adapting ωo.
pub(crate) fn has_any(series: &[[f64; 2]]) -> bool {
    series.iter().any(|x| x[0].is_finite() || x[1].is_finite())
}
