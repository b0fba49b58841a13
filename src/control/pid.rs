//! PID on the joint error: the plain baseline, and the feedback core of TSC.

use super::gains::PidGains;
use nalgebra::Vector2;

use super::{carried_on, gains_of, saturate, Controller, ControllerInfo, EncoderVelocity};
use crate::plant::Measurement;
use crate::reference::RefSample;

/// PID state: discrete integral with clamp, backward-difference velocity
/// over the real time between the angles it differences ([`EncoderVelocity`]).
#[derive(Debug, Clone)]
pub(super) struct PidCore {
    pub gains: PidGains,
    h: f64,
    integral: Vector2<f64>,
    velocity: EncoderVelocity,
    /// The last step's integral before it and its unsaturated output, for
    /// [`PidCore::hold_integral`] when less torque was applied.
    last: Option<(Vector2<f64>, Vector2<f64>)>,
    /// The torque applied in the last period and the one before, N·m:
    /// what a period without a measurement carries on ([`PidCore::predict`]).
    held: Option<Vector2<f64>>,
    held_before: Option<Vector2<f64>>,
}

impl PidCore {
    pub fn new(gains: PidGains, h: f64) -> Self {
        Self {
            gains,
            h,
            integral: Vector2::zeros(),
            velocity: EncoderVelocity::default(),
            last: None,
            held: None,
            held_before: None,
        }
    }

    /// Sample time, s.
    pub fn h(&self) -> f64 {
        self.h
    }

    pub fn reset(&mut self) {
        self.integral = Vector2::zeros();
        self.velocity.reset();
        self.last = None;
        self.held = None;
        self.held_before = None;
    }

    /// The command for a period of `dt` s with no measurement: the
    /// applied torque carried on along its last step (τ_{k-1} + (τ_{k-1} −
    /// τ_{k-2}); held if only one is known; zero before any), saturated at
    /// `effort` and recorded as applied; the integral unchanged, the next
    /// velocity spanning this period too. A PID has no model to predict
    /// the leg with: extrapolating its encoder difference and the strap
    /// torque through the law moved τ by up to 25 N·m from the lossless
    /// run's at a lost sample (TSC in the soft start's move), and holding
    /// the command doubled the step after it (the PID's, 9.6 against 5.3
    /// N·m), where the command's own trend is one step off (issue 22 §3).
    pub fn predict(&mut self, dt: f64, effort: &[f64; 2]) -> Vector2<f64> {
        self.velocity.skip(dt);
        let tau = saturate(carried_on(self.held, self.held_before), effort);
        self.set_applied(tau);
        tau
    }

    /// Records `tau` as this period's applied torque (what
    /// [`PidCore::predict`] carries on).
    pub fn set_applied(&mut self, tau: Vector2<f64>) {
        self.held_before = self.held;
        self.held = Some(tau);
    }

    /// Encoder velocity over the real time since the last angle
    /// ([`EncoderVelocity::update`]).
    pub fn velocity(&mut self, theta: &Vector2<f64>, dt: f64) -> Vector2<f64> {
        self.velocity.update(theta, dt)
    }

    /// Kp e + Ki ∫e + Kd ė, with the integral advanced by e·dt (clamped).
    /// Returns the feedback and the integral before this step, so the caller
    /// can undo the step (anti-windup) with [`PidCore::hold_integral`].
    pub fn feedback(
        &mut self,
        e: &Vector2<f64>,
        e_dot: &Vector2<f64>,
        dt: f64,
    ) -> (Vector2<f64>, Vector2<f64>) {
        let before = self.integral;
        let g = &self.gains;
        for i in 0..2 {
            self.integral[i] =
                (self.integral[i] + e[i] * dt).clamp(-g.integral_limit[i], g.integral_limit[i]);
        }
        let fb = Vector2::new(
            g.kp[0] * e[0] + g.ki[0] * self.integral[0] + g.kd[0] * e_dot[0],
            g.kp[1] * e[1] + g.ki[1] * self.integral[1] + g.kd[1] * e_dot[1],
        );
        (fb, before)
    }

    /// Anti-windup by conditional integration: for each joint whose output
    /// saturated, the integral is put back to `before`.
    pub fn hold_integral(&mut self, before: &Vector2<f64>, raw: &Vector2<f64>, sat: &Vector2<f64>) {
        self.last = Some((*before, *raw));
        for i in 0..2 {
            if raw[i] != sat[i] {
                self.integral[i] = before[i];
            }
        }
    }

    /// The same anti-windup for the torque really applied ([`Controller::applied`]).
    pub fn applied(&mut self, tau: &Vector2<f64>) {
        if let Some((before, raw)) = self.last {
            self.hold_integral(&before, &raw, tau);
        }
        self.held = Some(*tau);
    }
}

/// Plain joint PID: τ = Kp e + Ki ∫e dt + Kd ė, no model terms.
#[derive(Debug, Clone)]
pub struct Pid {
    core: PidCore,
    effort: [f64; 2],
}

impl Pid {
    /// A PID at sample time `h` (s), saturating at `effort` (N·m).
    pub fn new(gains: PidGains, h: f64, effort: [f64; 2]) -> Self {
        Self {
            core: PidCore::new(gains, h),
            effort,
        }
    }
}

impl Controller for Pid {
    fn name(&self) -> &str {
        "pid"
    }

    fn reset(&mut self) {
        self.core.reset();
    }

    fn update(&mut self, dt: f64, r: &RefSample, m: &Measurement) -> Vector2<f64> {
        let e = r.theta - m.theta;
        let theta_dot = self.core.velocity(&m.theta, dt);
        let (raw, before) = self.core.feedback(&e, &(r.theta_dot - theta_dot), dt);
        let tau = saturate(raw, &self.effort);
        self.core.hold_integral(&before, &raw, &tau);
        self.core.set_applied(tau);
        tau
    }

    fn applied(&mut self, tau: Vector2<f64>) {
        self.core.applied(&tau);
    }

    /// The applied torque carried on along its last step (`PidCore::predict`).
    fn predict(&mut self, dt: f64, _r: &RefSample) -> Vector2<f64> {
        self.core.predict(dt, &self.effort)
    }

    fn info(&self) -> ControllerInfo {
        ControllerInfo {
            controller: self.name().to_string(),
            sample_time: Some(self.core.h()),
            effort_limits: Some(self.effort),
            gains: gains_of(&self.core.gains),
            nominal_model: None,
        }
    }
}
