//! The pass/fail bounds of `testbed validate`, each from the f32 physics and
//! the comparison's integrators, and `--tolerance NAME=VALUE`.

use serde::Serialize;
use thiserror::Error;

/// Pass/fail bounds of the checks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tolerances {
    /// Max relative error of any M entry.
    pub mass_matrix: f64,
    /// Max |ΔG| over the largest |G| on the grid.
    pub gravity: f64,
    /// Max |Δ(Cθ̇)| over the largest |Cθ̇| on the grid.
    pub coriolis: f64,
    /// Max angle difference of the 2 s passive swing, rad.
    pub passive_swing: f64,
    /// Max angle difference of the 2 s multi-sine drive, rad.
    pub multisine: f64,
    /// |RMSE rapier − RMSE analytic| of TSC-LADRC at load I, rad.
    pub closed_loop: f64,
    /// `--against`: the largest RMS replay angle error per joint, rad.
    pub replay_angle: f64,
    /// `--against`: the largest RMS inverse-model torque residual per
    /// joint, N·m.
    pub inverse_torque: f64,
}

/// f32's machine epsilon, the relative rounding of rapier's physics.
const EPS_F32: f64 = f32::EPSILON as f64;

/// Rapier's substep in the open-loop comparison, s (1 ms / [`SUBSTEPS`]).
const SUBSTEP: f64 = 1e-3 / SUBSTEPS as f64;

/// Length of the open-loop runs, s.
const OPEN_LOOP_T: f64 = 2.0;

/// A bound on |θ̈| in the open-loop runs, rad/s²: unforced, a link whose
/// centre of mass sits d below its joint accelerates at most at g / d;
/// the shipped URDF's smallest d is 0.33 m, so g / d < 30 rad/s². The
/// multi-sine drive adds at most 2-3 N·m about the holding torque.
const OPEN_LOOP_ACC: f64 = 30.0;

impl Default for Tolerances {
    /// Each bound is derived from what limits the agreement of two correct
    /// models, not from one measurement, so that a rapier release that
    /// rounds differently still passes while a wrong model still fails.
    fn default() -> Self {
        Self {
            // f32 geometry and inertias through rapier's articulated-body
            // recursion and one probe step: a few hundred roundings of
            // ε = 1.2e-7 at most; 1000 ε = 1.2e-4. A 1 % error in a link
            // mass moves M and G by 2e-3, 15× more.
            mass_matrix: 1e3 * EPS_F32,
            gravity: 1e3 * EPS_F32,
            // Cθ̇ is resolved out of rapier's whole f32 acceleration, in
            // which it is about a tenth of the gravity term at the URDF
            // velocity limits: 10× the M and G bound.
            coriolis: 1e4 * EPS_F32,
            // Rapier integrates with a first-order (semi-implicit Euler)
            // scheme at SUBSTEP = 0.25 ms against RK4 at 1 ms (error
            // O(h⁴), negligible): its global error over T is at most about
            // (SUBSTEP / 2)·max|θ̈|·T = 1.25e-4 s × 30 rad/s² × 2 s = 7.5e-3 rad.
            passive_swing: SUBSTEP / 2.0 * OPEN_LOOP_ACC * OPEN_LOOP_T,
            multisine: SUBSTEP / 2.0 * OPEN_LOOP_ACC * OPEN_LOOP_T,
            // The tracking figures (docs/paper.md) are reported to 1e-5 rad: both
            // plants must give the same RMSE at that resolution; feedback
            // keeps the integrators' drift far below it.
            closed_loop: 1e-5,
            // `--against` (docs/validation.md, "Identification"), measured on
            // `identify-rapier`'s log: its own plant replays to 1.9e-3 /
            // 1.7e-3 rad RMS in 2 s windows (the estimated start
            // velocity's error and the 2e-4 rad noise, carried over the
            // window) and leaves 0.045 / 0.020 N·m of torque (noise
            // through the differences); a plant with a 10 % heavier thigh,
            // 1.7e-2 / 2.1e-2 rad and 0.33 N·m at the hip. Not derived:
            // the bounds sit between, about 3× from each, and a user's rig
            // (its noise, its log rate) may need its own.
            replay_angle: 5e-3,
            inverse_torque: 0.15,
        }
    }
}

/// A bad `--tolerance NAME=VALUE`.
#[derive(Debug, Error)]
#[error("--tolerance {0}")]
pub struct ToleranceError(pub String);

impl Tolerances {
    /// Applies `NAME=VALUE` (names as in [`Tolerances`]' fields).
    pub fn set(&mut self, spec: &str) -> Result<(), ToleranceError> {
        let (name, value) = spec
            .split_once('=')
            .ok_or_else(|| ToleranceError(format!("`{spec}`: expected NAME=VALUE")))?;
        let v: f64 = value
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| ToleranceError(format!("`{spec}`: `{value}` is not a number >= 0")))?;
        let slot = match name.trim() {
            "mass_matrix" => &mut self.mass_matrix,
            "gravity" => &mut self.gravity,
            "coriolis" => &mut self.coriolis,
            "passive_swing" => &mut self.passive_swing,
            "multisine" => &mut self.multisine,
            "closed_loop" => &mut self.closed_loop,
            "replay_angle" => &mut self.replay_angle,
            "inverse_torque" => &mut self.inverse_torque,
            other => {
                return Err(ToleranceError(format!(
                    "`{other}`: unknown check, expected one of mass_matrix, gravity, coriolis, passive_swing, multisine, closed_loop, replay_angle, inverse_torque"
                )))
            }
        };
        *slot = v;
        Ok(())
    }
}

/// Rapier substeps per 1 ms step in the comparison. With 1 (the testbed's
/// default) the first-order integrator's phase drift makes the energetic
/// 2 s passive swing differ by 0.015 rad; 4 brings it to the value in
/// docs/validation.md.
pub(super) const SUBSTEPS: usize = 4;
