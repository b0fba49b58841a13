//! Computed-torque PD control (Craig; Spong & Vidyasagar): the inverse
//! dynamics of the nominal two-link model, eq. (3)-(5), with a PD on the
//! error e = θr − θ:
//!
//!   τ = M̂(θ) (θ̈r + Kp e + Kd ė) + Ĉ(θ, θ̇) θ̇ + Ĝ(θ).
//!
//! θ̇ is the encoder's backward difference.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use exo_testbed::control::{
    gains_of, saturate, BuildContext, Controller, ControllerInfo, EncoderVelocity,
};
use exo_testbed::model::{Dynamics, TwoLinkParams};
use exo_testbed::plant::Measurement;
use exo_testbed::reference::RefSample;
use exo_testbed::scenario::{check_pair, BadParam, ControllerParams, Lower, Tunable};

/// `[controller.computed-torque]`, `[hip, knee]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Proportional gain Kp, 1/s².
    pub kp: [f64; 2],
    /// Derivative gain Kd, 1/s.
    pub kd: [f64; 2],
}

impl Default for Params {
    /// TSC's proportional and derivative gains of the paper's simulation
    /// (no integral, no τHR term).
    fn default() -> Self {
        Self {
            kp: [950.0, 1020.0],
            kd: [110.0, 130.0],
        }
    }
}

impl ControllerParams for Params {
    fn check(&self) -> Result<(), BadParam> {
        check_pair("kp", self.kp, (0.0, 1e6), Lower::Closed, "1/s²")?;
        check_pair("kd", self.kd, (0.0, 1e4), Lower::Closed, "1/s")
    }

    /// What `testbed tune` searches: Kp and Kd per joint, on log scales.
    fn tunables() -> Vec<Tunable> {
        let mut t = Tunable::pair("kp", 1.0, 1e5, true).to_vec();
        t.extend(Tunable::pair("kd", 0.1, 1e3, true));
        t
    }
}

/// The controller.
pub struct ComputedTorque {
    model: TwoLinkParams,
    effort: [f64; 2],
    params: Params,
    velocity: EncoderVelocity,
    held: Vector2<f64>,
}

/// The registry's constructor.
pub fn build(ctx: &BuildContext, params: Params) -> Result<Box<dyn Controller>, BadParam> {
    Ok(Box::new(ComputedTorque {
        model: ctx.nominal,
        effort: ctx.effort_limits,
        params,
        velocity: EncoderVelocity::default(),
        held: Vector2::zeros(),
    }))
}

impl Controller for ComputedTorque {
    fn name(&self) -> &str {
        "computed-torque"
    }

    fn reset(&mut self) {
        self.velocity.reset();
        self.held = Vector2::zeros();
    }

    fn update(&mut self, dt: f64, r: &RefSample, m: &Measurement) -> Vector2<f64> {
        let qd = self.velocity.update(&m.theta, dt);
        let (kp, kd) = (Vector2::from(self.params.kp), Vector2::from(self.params.kd));
        let e = r.theta - m.theta;
        let e_dot = r.theta_dot - qd;
        let a = r.theta_ddot + kp.component_mul(&e) + kd.component_mul(&e_dot);
        let tau = self.model.mass_matrix(&m.theta) * a
            + self.model.coriolis_times(&m.theta, &qd, &qd)
            + self.model.gravity(&m.theta);
        self.held = saturate(tau, &self.effort);
        self.held
    }

    // A lost measurement: the last command is held, and the next velocity
    // spans both periods.
    fn predict(&mut self, dt: f64, _r: &RefSample) -> Vector2<f64> {
        self.velocity.skip(dt);
        self.held
    }

    // Its gains as a table of its parameters' keys (the recording's
    // `info/controller` shows them), as the shipped controllers do.
    fn info(&self) -> ControllerInfo {
        ControllerInfo {
            effort_limits: Some(self.effort),
            gains: gains_of(&self.params),
            ..ControllerInfo::named(self.name())
        }
    }
}
