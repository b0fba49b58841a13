//! Plants: the [`Actuator`] trait that the control loop talks to, and its
//! simulated backends.
//!
//! A plant never sees a controller; it takes torque commands and reports
//! measurements.

mod analytic;
mod disturbance;
mod human;
mod rapier;
mod sensor;

use nalgebra::Vector2;
use thiserror::Error;

use crate::model::BodyPose;

pub use analytic::{AnalyticPlant, AnalyticPlantConfig, Friction};
pub use disturbance::{Disturbances, LoadCase, PairedSinusoid};
pub use human::{winter_segments, Attachment, HumanSpec, Segment};
pub use rapier::{AnkleSpec, ContactSpec, RapierPlant, RapierPlantConfig, GROUND_HALF_EXTENTS};
pub use sensor::{SensorConfig, SensorModel};

/// What a plant reports at one control sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Time of the sample, s.
    pub t: f64,
    /// Measured joint angles `[hip, knee]` (encoders), rad.
    pub theta: Vector2<f64>,
    /// Measured human-robot interaction torque τHR (force sensors), N·m, in
    /// the sign it enters the plant (see [`Disturbances`]).
    pub tau_hr: Vector2<f64>,
    /// Normal force of the ground on the exo foot, N (0 without contact).
    pub foot_normal_force: f64,
}

/// The drawn shape of a body, in the frame of that body's [`BodyPose`], m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A capsule: the segment between two points, swept by a radius.
    Capsule {
        /// One end of the axis.
        from: [f64; 3],
        /// The other end.
        to: [f64; 3],
        /// Radius.
        radius: f64,
    },
    /// A box centred on the body's origin, axis-aligned in its frame.
    Cuboid {
        /// Half the box's size along x, y and z.
        half_extents: [f64; 3],
    },
}

/// A body that a backend built besides the URDF's links (the subject's
/// segments, the ground), named as in [`Actuator::body_poses`].
#[derive(Debug, Clone, PartialEq)]
pub struct BodyShape {
    /// `human/<segment>` or `ground`.
    pub name: String,
    /// Its shape, as the backend built it.
    pub shape: Shape,
}

/// Why a plant stopped.
#[derive(Debug, Error)]
pub enum PlantError {
    /// The state became non-finite or left 10× the joint limits.
    #[error("plant diverged at t = {t:.3} s: {what}")]
    Diverged {
        /// Time, s.
        t: f64,
        /// Which state and its value.
        what: String,
    },
}

/// The divergence rule of every simulated plant: a non-finite state, or an
/// angle past 10× its joint limit, stops the run.
pub fn check_divergence(
    t: f64,
    theta: &Vector2<f64>,
    theta_dot: &Vector2<f64>,
    limits: &crate::model::JointLimits,
) -> Result<(), PlantError> {
    for i in 0..2 {
        let joint = ["hip", "knee"][i];
        let bound = 10.0 * limits.max_abs_angle(i);
        let (q, v) = (theta[i], theta_dot[i]);
        if !q.is_finite() || !v.is_finite() {
            return Err(PlantError::Diverged {
                t,
                what: format!("{joint} state is not finite (θ = {q}, θ̇ = {v})"),
            });
        }
        if q.abs() > bound {
            return Err(PlantError::Diverged {
                t,
                what: format!(
                    "{joint} angle {q:.3} rad is past 10× its joint limit ({bound:.3} rad)"
                ),
            });
        }
    }
    Ok(())
}

/// The one interface the control loop talks to, simulated or real.
///
/// Per control period the loop calls [`Actuator::measure`], then
/// [`Actuator::command`], then [`Actuator::advance`]. The command is held
/// (zero-order hold) until the next one.
pub trait Actuator {
    /// Short name of the backend, as in `summary.json` (`"analytic"`).
    fn name(&self) -> &'static str;
    /// Current time, s.
    fn time(&self) -> f64;
    /// Reads the sensors at the current time.
    fn measure(&mut self) -> Measurement;
    /// Sets the joint torque command `[hip, knee]`, N·m. The backend
    /// saturates it at its effort limits.
    fn command(&mut self, tau: Vector2<f64>);
    /// Advances by one control period (s).
    fn advance(&mut self, period: f64) -> Result<(), PlantError>;
    /// World poses of the backend's bodies at the current time, for
    /// recordings ([`BodyPose`] names: `exo/<urdf link>`, `human/<segment>`,
    /// `ground`). Backends that cannot see their bodies (a rig without
    /// motion capture) return none, the default.
    fn body_poses(&self) -> Vec<BodyPose> {
        Vec::new()
    }
    /// The shapes of the bodies in [`Actuator::body_poses`] that are not
    /// URDF links (those are drawn from the URDF itself), as built: what a
    /// recording draws. Default: none.
    fn body_shapes(&self) -> Vec<BodyShape> {
        Vec::new()
    }
}
