//! The compliant hold of a controlled stop: what commands the drives,
//! instead of the controller, while the person pushes on the straps past
//! `[safety] interaction_limit` (a spasm, a patient fighting the motion).
//!
//! The leg goes where the person takes it, inside its range and under its
//! speed limit. Joint coordinates, N·m, each joint within its URDF effort
//! limit:
//! - from the host, every sample: τ = Ĝ(θ) + τ_wall(θ);
//! - on the drives, at their own rate ([`crate::plant::Command::damping`]):
//!   − D θ̇.
//!
//! - Ĝ(θ), eq. (5), of the controllers' nominal model: the exo's weight
//!   (and the limb's, when it is in that model) is carried, so the leg
//!   neither falls nor is held against the person.
//! - D: a damper so that the effort limit alone drives a joint at most
//!   [`SPEED_SHARE`] of its URDF velocity limit (D = effort / (share ·
//!   v_max), 38.7 N·m·s/rad for the shipped URDF). On the host it could not
//!   be: held over a 10 ms sample, a damper overshoots once h λmax(M⁻¹D)
//!   passes 1, and the bare exo's coupled mode (the thigh against the
//!   shank, 0.065 kg·m²) puts that at 5.8 for this D; at a 1 ms physics
//!   step (a drive's velocity loop is faster still) it is 0.58.
//! - τ_wall: a spring from [`WALL_BAND`] rad inside each end of the URDF
//!   range, reaching the effort limit at the end itself (stable from the
//!   host: against D it relaxes in D / K = 32 ms, over 3 samples); the
//!   joint's range is the person's too.
//!
//! A law of the sample's measurement alone: no state.

use nalgebra::Vector2;

use crate::model::{Dynamics, JointLimits, TwoLinkParams};

/// The share of the URDF velocity limit the effort limit can drive a
/// joint to against the hold's damper.
pub const SPEED_SHARE: f64 = 0.5;

/// How far inside each end of the joint range the hold's walls begin, rad.
pub const WALL_BAND: f64 = 0.05;

/// The compliant hold's law: τ = Ĝ(θ) + τ_wall(θ) from the host, −D θ̇ on
/// the drives at their own rate (docs/patients.md, "A spasm").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compliance {
    gravity: TwoLinkParams,
    /// D per joint, N·m·s/rad: the drives' damping in the hold.
    pub damping: [f64; 2],
    /// The walls' stiffness per joint, N·m/rad.
    pub wall_stiffness: [f64; 2],
    limits: JointLimits,
}

impl Compliance {
    /// The hold for a leg of nominal model `gravity` (what Ĝ carries)
    /// inside `limits`.
    pub fn new(gravity: TwoLinkParams, limits: JointLimits) -> Self {
        Self {
            gravity,
            damping: [0, 1].map(|i| limits.effort[i] / (SPEED_SHARE * limits.velocity[i])),
            wall_stiffness: limits.effort.map(|e| e / WALL_BAND),
            limits,
        }
    }

    /// The host's part of the hold at joint angles `theta` (rad): Ĝ and
    /// the walls, each joint within its effort limit, N·m (zero where the
    /// sum is not finite).
    pub fn torque(&self, theta: &Vector2<f64>) -> Vector2<f64> {
        let g = self.gravity.gravity(theta);
        Vector2::from_fn(|i, _| {
            let (lo, hi) = (self.limits.lower[i], self.limits.upper[i]);
            let q = theta[i];
            let wall = if q < lo + WALL_BAND {
                self.wall_stiffness[i] * (lo + WALL_BAND - q)
            } else if q > hi - WALL_BAND {
                -self.wall_stiffness[i] * (q - (hi - WALL_BAND))
            } else {
                0.0
            };
            let tau = g[i] + wall;
            let e = self.limits.effort[i];
            if tau.is_finite() {
                tau.clamp(-e, e)
            } else {
                0.0
            }
        })
    }
}
