//! The time series of one run, as the control loop records it; what the
//! metrics, reports and recordings read.

use nalgebra::Vector2;

use crate::model::BodyPose;
use crate::plant::{Command, Measurement};
use crate::reference::RefSample;

/// Time series of one run at the control sample rate.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Sample time h, s.
    pub sample_time: f64,
    /// Sample times on the loop's clock, s: h × (samples run + ticks the
    /// clock dropped before them), from 0 at the first sample.
    pub t: Vec<f64>,
    /// The backend's own timestamp of each sample ([`Measurement::t`]), s:
    /// for logs only (a rig's clock starts when it likes).
    pub t_backend: Vec<f64>,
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
    /// Every `pose_every`-th sample's body poses ([`crate::plant::Simulation::body_poses`]),
    /// from sample 0: `poses[j]` is at `t[j * pose_every]`. Empty unless
    /// asked for (`pose_every` of [`crate::runtime::run_loop`]).
    pub poses: Vec<Vec<BodyPose>>,
    /// The decimation of `poses` (0: none taken).
    pub pose_every: usize,
    /// Whether each sample's measurement was new ([`Measurement::fresh`]):
    /// false where a rig's reply was lost and the last one repeated.
    pub fresh: Vec<bool>,
    /// The torque envelope at each sample, 0..1 (soft start and stop).
    pub torque_scale: Vec<f64>,
    /// How late each tick after a sample began, s (0 on a simulated clock).
    pub lateness: Vec<f64>,
    /// The samples of the trajectory itself (not the soft start or stop),
    /// over which the metrics are taken; cut short if the run stopped.
    pub window: std::ops::Range<usize>,
    /// The length of the trajectory window the plan had, samples (what
    /// `window` is when the run completes).
    pub planned_window: usize,
    /// The drive train's electrical energy over the trajectory window,
    /// ∫ V i dt per joint, J; `None` without a drive train (or for a run
    /// that stopped).
    pub electrical_energy: Option<[f64; 2]>,
}

impl Trace {
    /// An empty trace with room for `n` samples at period `h`, body poses
    /// every `pose_every`-th sample, metrics over `window`.
    pub fn with_capacity(
        h: f64,
        n: usize,
        pose_every: usize,
        window: std::ops::Range<usize>,
    ) -> Self {
        Self {
            sample_time: h,
            t: Vec::with_capacity(n),
            t_backend: Vec::with_capacity(n),
            theta_r: Vec::with_capacity(n),
            theta: Vec::with_capacity(n),
            e: Vec::with_capacity(n),
            tau: Vec::with_capacity(n),
            dhat: Vec::with_capacity(n),
            tau_hr: Vec::with_capacity(n),
            foot_force: Vec::with_capacity(n),
            poses: Vec::new(),
            pose_every,
            fresh: Vec::with_capacity(n),
            torque_scale: Vec::with_capacity(n),
            lateness: Vec::with_capacity(n),
            planned_window: window.len(),
            window,
            electrical_energy: None,
        }
    }

    /// Records one sample at loop time `t`: the reference, the
    /// measurement, the command written, the disturbance estimate and the
    /// torque envelope.
    pub fn push(
        &mut self,
        t: f64,
        r: &RefSample,
        m: &Measurement,
        command: &Command,
        dhat: Option<Vector2<f64>>,
        envelope: f64,
    ) {
        self.t.push(t);
        self.t_backend.push(m.t);
        self.theta_r.push(r.theta.into());
        self.theta.push(m.theta.into());
        self.e.push((r.theta - m.theta).into());
        self.tau.push(command.applied().into());
        self.dhat.push(dhat.map(Into::into));
        self.tau_hr.push(m.tau_hr.into());
        self.foot_force.push(m.foot_normal_force);
        self.fresh.push(m.fresh);
        self.torque_scale.push(envelope);
    }
}
