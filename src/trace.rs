//! The time series of one run, as the control loop records it; what the
//! metrics, reports and recordings read.

use crate::model::BodyPose;

/// Time series of one run at the control sample rate.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Sample time h, s.
    pub sample_time: f64,
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Reference angles θr `[hip, knee]`, rad.
    pub theta_r: Vec<[f64; 2]>,
    /// Measured angles θ, rad.
    pub theta: Vec<[f64; 2]>,
    /// Errors e = θr − θ, rad.
    pub e: Vec<[f64; 2]>,
    /// Commanded (saturated) torques τ, N·m, held until the next sample.
    pub tau: Vec<[f64; 2]>,
    /// LESO disturbance estimates z3, rad/s² (None for controllers without).
    pub dhat: Vec<Option<[f64; 2]>>,
    /// Measured interaction torque τHR (injected + straps), N·m.
    pub tau_hr: Vec<[f64; 2]>,
    /// Normal force of the ground on the foot, N.
    pub foot_force: Vec<f64>,
    /// Every `pose_every`-th sample's body poses ([`crate::plant::Actuator::body_poses`]),
    /// from sample 0: `poses[j]` is at `t[j * pose_every]`. Empty unless
    /// asked for (`pose_every` of [`crate::experiment::run_loop`]).
    pub poses: Vec<Vec<BodyPose>>,
    /// The decimation of `poses` (0: none taken).
    pub pose_every: usize,
    /// The torque envelope at each sample, 0..1 (soft start and stop).
    pub torque_scale: Vec<f64>,
    /// How late each tick after a sample began, s (0 on a simulated clock).
    pub lateness: Vec<f64>,
    /// The samples of the trajectory itself (not the soft start or stop),
    /// over which the metrics are taken; cut short if the run stopped.
    pub window: std::ops::Range<usize>,
}
