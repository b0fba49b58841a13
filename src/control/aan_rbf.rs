//! `tsc-aan-rbf`: assist-as-needed after Wolbrecht, Chan, Reinkensmeyer &
//! Bobrow (2008): the TSC's model terms with a compliant PD, and an
//! adaptive model of the assistance the person needs, radial basis
//! functions over the joint space whose weights learn from the tracking
//! error and forget where it is small.
//!
//! τ = M̂(θ)(θ̈r + Kp e + Kd ė) + Ĉ(θ, θ̇)θ̇ + Ĝ(θ) + Φ(θr)ᵀ â,
//!
//! â̇ = γ Φ(θr) s − â / τf,  s = ė + Λ e  (e = θr − θ, per joint),
//!
//! Φ the normalised Gaussians on a grid over the hip and knee angles
//! ([`GRID`]). The first term of the law learns the torque the person
//! does not give (a weak patient's deficit, the limb the nominal model
//! leaves out); the second, Wolbrecht's force-reducing term, lets it decay
//! with time constant τf where the error stays small, so that a person who
//! can move on their own is left to. Its weights stay bounded: |â| ≤ γ
//! max |s| h / (1 − e^(−h/τf)) ≈ γ (τf + h/2) max |s| (the decay is exact
//! over each sample h). θ̇ is the encoder's backward difference.
//!
//! Its parameters and their defaults are its own (`[controller.tsc-aan-rbf]`).

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::{carried_on, gains_of, saturate, Controller, ControllerInfo, EncoderVelocity};
use crate::model::{Dynamics, TwoLinkParams};
use crate::plant::Measurement;
use crate::reference::RefSample;
use crate::scenario::{check_pair, BadParam, ControllerParams, Lower};

/// The basis's centres: `GRID` × `GRID` over hip [−0.6, 0.8] rad and knee
/// [−1.4, 0.2] rad (the gait's angles with a margin), each Gaussian as
/// wide as the grid's spacing.
pub const GRID: usize = 7;
const HIP: (f64, f64) = (-0.6, 0.8);
const KNEE: (f64, f64) = (-1.4, 0.2);

/// `[controller.tsc-aan-rbf]`, `[hip, knee]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AanRbfParams {
    /// Kp, 1/s² (through M̂).
    pub kp: [f64; 2],
    /// Kd, 1/s (through M̂).
    pub kd: [f64; 2],
    /// Λ, the sliding error's slope s = ė + Λ e, 1/s.
    pub lambda: [f64; 2],
    /// γ, how fast the weights learn, N·m per rad of s·s (N·m/rad).
    pub gain: [f64; 2],
    /// τf, the forgetting time, s.
    pub forgetting_time: [f64; 2],
}

impl Default for AanRbfParams {
    /// A compliant PD (ωn = 20 rad/s, ζ = 1: Kp 400, Kd 40), Λ = 10 1/s,
    /// γ = 150 N·m/rad, τf = 2 s (the adaptive bandwidth's forgetting
    /// time). Assumed, as the study's: Wolbrecht et al. tuned theirs to a
    /// planar arm robot.
    fn default() -> Self {
        Self {
            kp: [400.0, 400.0],
            kd: [40.0, 40.0],
            lambda: [10.0, 10.0],
            gain: [150.0, 150.0],
            forgetting_time: [2.0, 2.0],
        }
    }
}

impl ControllerParams for AanRbfParams {
    fn check(&self) -> Result<(), BadParam> {
        check_pair("kp", self.kp, (0.0, 1e5), Lower::Closed, "1/s²")?;
        check_pair("kd", self.kd, (0.0, 1e3), Lower::Closed, "1/s")?;
        check_pair("lambda", self.lambda, (0.0, 1e3), Lower::Closed, "1/s")?;
        check_pair("gain", self.gain, (0.0, 1e4), Lower::Closed, "N·m/rad")?;
        check_pair(
            "forgetting_time",
            self.forgetting_time,
            (0.0, 1e4),
            Lower::Open,
            "s",
        )
    }
}

/// The normalised basis at `theta` (rad): Σ φ = 1.
fn basis(theta: &Vector2<f64>, phi: &mut [f64; GRID * GRID]) {
    let step = |(lo, hi): (f64, f64)| (hi - lo) / (GRID - 1) as f64;
    let (sh, sk) = (step(HIP), step(KNEE));
    let mut sum = 0.0;
    for (n, p) in phi.iter_mut().enumerate() {
        let (a, b) = (n / GRID, n % GRID);
        let dh = (theta[0] - (HIP.0 + a as f64 * sh)) / sh;
        let dk = (theta[1] - (KNEE.0 + b as f64 * sk)) / sk;
        *p = (-0.5 * (dh * dh + dk * dk)).exp();
        sum += *p;
    }
    // Far outside the grid every Gaussian underflows: no assistance there.
    let scale = if sum > 1e-300 { 1.0 / sum } else { 0.0 };
    phi.iter_mut().for_each(|p| *p *= scale);
}

/// The controller.
#[derive(Debug, Clone)]
pub struct TscAanRbf {
    model: TwoLinkParams,
    params: AanRbfParams,
    h: f64,
    effort: [f64; 2],
    velocity: EncoderVelocity,
    /// â, per joint, one weight per basis function, N·m.
    weights: [[f64; GRID * GRID]; 2],
    phi: [f64; GRID * GRID],
    /// The torque applied after the last sample, and the one before it.
    held: Option<Vector2<f64>>,
    held_before: Option<Vector2<f64>>,
}

impl TscAanRbf {
    /// On nominal model `model`, sample time `h` (s), effort limits
    /// `effort` (N·m).
    pub fn new(model: TwoLinkParams, params: AanRbfParams, h: f64, effort: [f64; 2]) -> Self {
        Self {
            model,
            params,
            h,
            effort,
            velocity: EncoderVelocity::default(),
            weights: [[0.0; GRID * GRID]; 2],
            phi: [0.0; GRID * GRID],
            held: None,
            held_before: None,
        }
    }

    /// The learned assistance Φ(θr)ᵀ â `[hip, knee]`, N·m, at the last
    /// update's reference.
    pub fn assistance(&self) -> Vector2<f64> {
        Vector2::from_fn(|i, _| {
            self.weights[i]
                .iter()
                .zip(&self.phi)
                .map(|(w, p)| w * p)
                .sum()
        })
    }
}

impl Controller for TscAanRbf {
    fn name(&self) -> &str {
        "tsc-aan-rbf"
    }

    fn reset(&mut self) {
        self.velocity.reset();
        self.weights = [[0.0; GRID * GRID]; 2];
        self.held = None;
        self.held_before = None;
    }

    fn update(&mut self, dt: f64, r: &RefSample, m: &Measurement) -> Vector2<f64> {
        let qd = self.velocity.update(&m.theta, dt);
        let p = self.params;
        let e = r.theta - m.theta;
        let e_dot = r.theta_dot - qd;
        basis(&r.theta, &mut self.phi);
        if e.iter().chain(e_dot.iter()).all(|x| x.is_finite()) {
            let dt = dt.max(self.h);
            for i in 0..2 {
                let s = e_dot[i] + p.lambda[i] * e[i];
                // Exact decay over dt, then the learning term.
                let keep = (-dt / p.forgetting_time[i]).exp();
                for (w, phi) in self.weights[i].iter_mut().zip(&self.phi) {
                    *w = *w * keep + p.gain[i] * phi * s * dt;
                }
            }
        }
        let a = r.theta_ddot + Vector2::from_fn(|i, _| p.kp[i] * e[i] + p.kd[i] * e_dot[i]);
        let tau = self.model.mass_matrix(&m.theta) * a
            + self.model.coriolis_times(&m.theta, &qd, &qd)
            + self.model.gravity(&m.theta)
            + self.assistance();
        let tau = saturate(tau, &self.effort);
        self.held_before = self.held;
        self.held = Some(tau);
        tau
    }

    fn applied(&mut self, tau: Vector2<f64>) {
        self.held = Some(tau);
    }

    /// The applied torque carried on along its last step, as the PIDs
    /// carry theirs (the assistance model learns nothing without a
    /// measurement); the velocity estimate spans the gap.
    fn predict(&mut self, dt: f64, _r: &RefSample) -> Vector2<f64> {
        self.velocity.skip(dt);
        let tau = saturate(carried_on(self.held, self.held_before), &self.effort);
        self.held_before = self.held;
        self.held = Some(tau);
        tau
    }

    fn info(&self) -> ControllerInfo {
        ControllerInfo {
            controller: self.name().to_string(),
            sample_time: Some(self.h),
            effort_limits: Some(self.effort),
            gains: gains_of(&self.params),
            nominal_model: Some(self.model),
        }
    }
}
