//! Sliding-mode control with a boundary layer (Slotine & Li, "Applied
//! Nonlinear Control", 1991, ch. 7), the family of the sliding-mode
//! controllers the paper cites for lower-limb rehabilitation robots
//! (Hernández et al. 2020; Zhang et al. 2020), in its conventional form:
//! the sliding surface s = ė + λe (e = θr − θ), and
//!
//!   τ = M̂(θ) (θ̈r + λ ė + k sat(s / φ)) + Ĉ(θ, θ̇) θ̇ + Ĝ(θ),
//!
//! sat the unit saturation, whose boundary layer φ keeps the switching term
//! from chattering at the 100 Hz loop. θ̇ is the encoder's backward
//! difference.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use exo_testbed::control::{saturate, BuildContext, Controller, EncoderVelocity};
use exo_testbed::model::{Dynamics, TwoLinkParams};
use exo_testbed::plant::Measurement;
use exo_testbed::reference::RefSample;
use exo_testbed::scenario::{check_pair, BadParam, ControllerParams, Lower, Tunable};

/// `[controller.sliding-mode]`, `[hip, knee]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// The surface's slope λ, 1/s.
    pub lambda: [f64; 2],
    /// The switching gain k, rad/s².
    pub k: [f64; 2],
    /// The boundary layer's half-width φ, rad/s.
    pub phi: [f64; 2],
}

impl Default for Params {
    /// The best of a 27-point sweep (λ 10/20/40, k 100/300/600, φ 1/3/6)
    /// on `scenarios/paper-sim-load-III.toml`: inside the layer a PD of
    /// Kp = λk/φ = 4000 1/s², Kd = λ + k/φ = 140 1/s. A narrower layer
    /// (k/φ much above 100) chatters at the 100 Hz loop: Kd·h must stay
    /// near 1.
    fn default() -> Self {
        Self {
            lambda: [40.0, 40.0],
            k: [300.0, 300.0],
            phi: [3.0, 3.0],
        }
    }
}

impl ControllerParams for Params {
    fn check(&self) -> Result<(), BadParam> {
        check_pair("lambda", self.lambda, (0.0, 1e3), Lower::Open, "1/s")?;
        check_pair("k", self.k, (0.0, 1e5), Lower::Closed, "rad/s²")?;
        check_pair("phi", self.phi, (0.0, 100.0), Lower::Open, "rad/s")
    }

    /// What `testbed tune` searches: λ, k and φ per joint, on log scales.
    fn tunables() -> Vec<Tunable> {
        [("lambda", 1.0, 500.0), ("k", 1.0, 1e4), ("phi", 0.1, 50.0)]
            .into_iter()
            .flat_map(|(key, lo, hi)| Tunable::pair(key, lo, hi, true))
            .collect()
    }
}

/// The controller.
pub struct SlidingMode {
    model: TwoLinkParams,
    effort: [f64; 2],
    params: Params,
    velocity: EncoderVelocity,
    held: Vector2<f64>,
}

/// The registry's constructor.
pub fn build(ctx: &BuildContext, params: Params) -> Result<Box<dyn Controller>, BadParam> {
    Ok(Box::new(SlidingMode {
        model: ctx.nominal,
        effort: ctx.effort_limits,
        params,
        velocity: EncoderVelocity::default(),
        held: Vector2::zeros(),
    }))
}

impl Controller for SlidingMode {
    fn name(&self) -> &str {
        "sliding-mode"
    }

    fn reset(&mut self) {
        self.velocity.reset();
        self.held = Vector2::zeros();
    }

    fn update(&mut self, dt: f64, r: &RefSample, m: &Measurement) -> Vector2<f64> {
        let qd = self.velocity.update(&m.theta, dt);
        let p = &self.params;
        let e = r.theta - m.theta;
        let e_dot = r.theta_dot - qd;
        let a = Vector2::from_fn(|i, _| {
            let s = e_dot[i] + p.lambda[i] * e[i];
            r.theta_ddot[i] + p.lambda[i] * e_dot[i] + p.k[i] * (s / p.phi[i]).clamp(-1.0, 1.0)
        });
        let tau = self.model.mass_matrix(&m.theta) * a
            + self.model.coriolis_times(&m.theta, &qd, &qd)
            + self.model.gravity(&m.theta);
        self.held = saturate(tau, &self.effort);
        self.held
    }

    fn predict(&mut self, dt: f64, _r: &RefSample) -> Vector2<f64> {
        self.velocity.skip(dt);
        self.held
    }
}
