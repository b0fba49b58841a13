//! What the monitor holds a run to: the joints' limits widened by the
//! scenario's margins, and the reference checked against them before
//! anything moves.

use crate::scenario::{SafetySpec, JOINTS};

use serde::Serialize;

use crate::model::JointLimits;
use crate::reference::{GaitReference, ReferenceError};

/// The limits the monitor enforces, `[hip, knee]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SafetyLimits {
    /// Lowest angle, rad.
    pub lower: [f64; 2],
    /// Highest angle, rad.
    pub upper: [f64; 2],
    /// Largest |θ̇|, rad/s.
    pub velocity: [f64; 2],
    /// Largest |τ| a command may ask for, N·m.
    pub effort: [f64; 2],
}

impl SafetyLimits {
    /// The URDF's limits widened by the scenario's margins.
    pub fn new(limits: &JointLimits, spec: &SafetySpec) -> Self {
        Self {
            lower: limits.lower.map(|x| x - spec.angle_margin),
            upper: limits.upper.map(|x| x + spec.angle_margin),
            velocity: limits.velocity.map(|x| x + spec.velocity_margin),
            effort: limits.effort,
        }
    }
}

/// Checks, before anything moves, that the reference stays inside the joint
/// ranges of `limits` and under `speed_cap`, rad/s, sampled every
/// millisecond over its whole duration. `speed_cap` is the plan's: the
/// share of each joint's URDF velocity limit every planned motion keeps to
/// (`runtime::MOVE_SPEED_FRACTION`), the soft moves and the trajectory
/// alike, so that the rest of the limit, which the monitor checks the
/// measured speed against, is room for tracking error. The error names the
/// joint, the time, the value and the cap, and the absolute `--time-scale`
/// that would make the whole reference feasible.
pub fn check_reference(
    reference: &GaitReference,
    limits: &SafetyLimits,
    speed_cap: [f64; 2],
) -> Result<(), ReferenceError> {
    let source_name = reference.source_name();
    let n = (reference.duration() / 1e-3).ceil() as usize;
    let err = |message: String| ReferenceError {
        source_name: source_name.to_string(),
        line: None,
        message,
    };
    // The worst speed over the limit: (ratio, joint, t, value).
    let mut worst: Option<(f64, usize, f64, f64)> = None;
    for k in 0..=n {
        let t = (k as f64 * 1e-3).min(reference.duration());
        let r = reference.sample(t);
        for (i, joint) in JOINTS.iter().enumerate() {
            let (q, v) = (r.theta[i], r.theta_dot[i]);
            if q < limits.lower[i] || q > limits.upper[i] {
                let limit = if q < limits.lower[i] {
                    limits.lower[i]
                } else {
                    limits.upper[i]
                };
                return Err(err(format!(
                    "the {joint} reference {q:.4} rad at t = {t:.3} s is outside the joint range (limit {limit:.4} rad: URDF <limit> and [safety] angle_margin); check the columns' sign and units"
                )));
            }
            let ratio = v.abs() / speed_cap[i];
            if ratio > 1.0 && worst.is_none_or(|w| ratio > w.0) {
                worst = Some((ratio, i, t, v));
            }
        }
    }
    match worst {
        Some((ratio, i, t, v)) => Err(err(format!(
            "the {} reference speed {v:.3} rad/s at t = {t:.3} s is over {:.3} rad/s: every planned motion keeps under {:.0} % of the velocity limit {:.3} rad/s (URDF <limit velocity>), the rest is room for tracking error; slow it down: --time-scale {:.2} (or [reference] time_scale = {:.2}, or a longer period) makes the whole reference feasible",
            JOINTS[i],
            speed_cap[i],
            100.0 * speed_cap[i] / limits.velocity[i],
            limits.velocity[i],
            (reference.time_scale() * ratio * 100.0).ceil() / 100.0,
            (reference.time_scale() * ratio * 100.0).ceil() / 100.0
        ))),
        None => Ok(()),
    }
}
