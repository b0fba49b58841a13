//! The triple-step controller (TSC) baseline, eq. (28).

use super::gains::{InteractionTerm, TscGains};
use nalgebra::Vector2;

use super::pid::PidCore;
use super::{gains_of, saturate, Controller, ControllerInfo, Requirements};
use crate::model::{Dynamics, TwoLinkParams};
use crate::plant::Measurement;
use crate::reference::RefSample;

/// TSC, eq. (28):
/// τ = M̂(θ)(Kp e + Ki ∫e dt + Kd ė) + M̂(θ)θ̈r + Ĉ(θ,θ̇)θ̇ + Ĝ(θ) + τHR.
///
/// Sign of the interaction term: in this testbed τHR enters the plant as
/// part of T in eq. (1)-(2), M θ̈ + C θ̇ + G = τ − τHR − …, so the term that
/// cancels it is **+τHR**. Eq. (28) prints −τHR, which cancels only under the
/// opposite sign convention for τHR; `tests/it/controllers.rs` shows that +τHR
/// removes the interaction error and −τHR makes it worse than leaving it out.
///
/// θ̇ is the backward difference of the encoder angle; ė = θ̇r − θ̇.
#[derive(Debug, Clone)]
pub struct Tsc {
    model: TwoLinkParams,
    gains: TscGains,
    core: PidCore,
    effort: [f64; 2],
}

impl Tsc {
    /// A TSC with nominal model `model`, sample time `h` (s) and effort
    /// limits `effort` (N·m).
    pub fn new(model: TwoLinkParams, gains: TscGains, h: f64, effort: [f64; 2]) -> Self {
        Self {
            model,
            gains,
            core: PidCore::new(gains.pid(), h),
            effort,
        }
    }

    /// Eq. (28) at angle `theta` and velocity `theta_dot`, with the
    /// integral advanced by e·`dt`.
    fn law(
        &mut self,
        theta: &Vector2<f64>,
        theta_dot: &Vector2<f64>,
        r: &RefSample,
        tau_hr: Vector2<f64>,
        dt: f64,
    ) -> Vector2<f64> {
        let e = r.theta - theta;
        let (fb, before) = self.core.feedback(&e, &(r.theta_dot - theta_dot), dt);
        let mhat = self.model.mass_matrix(theta);
        let mut raw = mhat * (fb + r.theta_ddot)
            + self.model.coriolis_times(theta, theta_dot, theta_dot)
            + self.model.gravity(theta);
        match self.gains.interaction_term {
            InteractionTerm::Cancel => raw += tau_hr,
            InteractionTerm::None => {}
            InteractionTerm::AsPrinted => raw -= tau_hr,
        }
        let tau = saturate(raw, &self.effort);
        self.core.hold_integral(&before, &raw, &tau);
        self.core.set_applied(tau);
        tau
    }
}

impl Controller for Tsc {
    fn name(&self) -> &str {
        "tsc"
    }

    fn reset(&mut self) {
        self.core.reset();
    }

    fn update(&mut self, dt: f64, r: &RefSample, m: &Measurement) -> Vector2<f64> {
        let theta_dot = self.core.velocity(&m.theta, dt);
        self.law(&m.theta, &theta_dot, r, m.tau_hr, dt)
    }

    fn applied(&mut self, tau: Vector2<f64>) {
        self.core.applied(&tau);
    }

    /// The applied torque carried on along its last step (`PidCore::predict`).
    fn predict(&mut self, dt: f64, _r: &RefSample) -> Vector2<f64> {
        self.core.predict(dt, &self.effort)
    }

    fn requires(&self) -> Requirements {
        Requirements {
            interaction_torque: self.gains.interaction_term != InteractionTerm::None,
        }
    }

    fn info(&self) -> ControllerInfo {
        ControllerInfo {
            controller: self.name().to_string(),
            sample_time: Some(self.core.h()),
            effort_limits: Some(self.effort),
            gains: gains_of(&self.gains),
            nominal_model: Some(self.model),
        }
    }
}
