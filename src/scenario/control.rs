//! `[tsc_ladrc]`, `[tsc]`, `[pid]`: the controllers and their gains.

use serde::{Deserialize, Serialize};

/// The controllers the testbed knows, by CLI name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// TSC-LADRC, eq. (20).
    TscLadrc,
    /// Triple-step controller with PID feedback, eq. (28).
    Tsc,
    /// Plain joint PID, no model terms.
    Pid,
    /// Zero torque: the passive leg (for validation runs).
    Zero,
}

/// TSC-LADRC parameters, `[hip, knee]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LadrcGains {
    /// Observer bandwidth ωo, rad/s.
    pub omega_o: [f64; 2],
    /// Controller bandwidth ωc, rad/s (kLp = ωc², kLd = 2ωc, eq. 16-17).
    pub omega_c: [f64; 2],
    /// Dynamic characteristic b of the error auxiliary system, eq. (10).
    pub b: [f64; 2],
    /// Its preset value b0, eq. (10)-(12).
    pub b0: [f64; 2],
    /// LESO discretisation.
    pub discretisation: Discretisation,
    /// Source of θ̇ for the Coriolis term.
    pub velocity_source: VelocitySource,
}

impl Default for LadrcGains {
    /// The paper's simulation values: ωo = 60, ωc = ωo/3, b = 10, b0 = 5.
    fn default() -> Self {
        Self {
            omega_o: [60.0, 60.0],
            omega_c: [20.0, 20.0],
            b: [10.0, 10.0],
            b0: [5.0, 5.0],
            discretisation: Discretisation::Zoh,
            velocity_source: VelocitySource::Observer,
        }
    }
}

/// TSC gains, `[hip, knee]`, and the interaction-torque compensation.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TscGains {
    /// Proportional gain Kp, 1/s².
    pub kp: [f64; 2],
    /// Integral gain Ki, 1/s³.
    pub ki: [f64; 2],
    /// Derivative gain Kd, 1/s.
    pub kd: [f64; 2],
    /// Anti-windup clamp on ∫e dt, rad·s.
    pub integral_limit: [f64; 2],
    /// The interaction-torque term (see [`Tsc`](crate::control::Tsc) for the sign).
    pub interaction_term: InteractionTerm,
}

impl Default for TscGains {
    /// The paper's simulation gains (Section "Simulation setup").
    fn default() -> Self {
        Self {
            kp: [950.0, 1020.0],
            ki: [80.0, 90.0],
            kd: [110.0, 130.0],
            integral_limit: [0.5, 0.5],
            interaction_term: InteractionTerm::Cancel,
        }
    }
}

/// Per-joint PID gains, `[hip, knee]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidGains {
    /// Proportional gain.
    pub kp: [f64; 2],
    /// Integral gain.
    pub ki: [f64; 2],
    /// Derivative gain.
    pub kd: [f64; 2],
    /// Anti-windup clamp on ∫e dt, rad·s.
    pub integral_limit: [f64; 2],
}

impl Default for PidGains {
    /// The plain PID baseline's gains, N·m/rad, N·m/(rad·s), N·m·s/rad (not
    /// from the paper, which has no such baseline). Hand-tuned on the 120 %
    /// plant at load III: the knee's effective inertia with the hip moving is
    /// only about 0.05 kg·m², so a derivative gain much above 5 N·m·s/rad
    /// makes the 100 Hz loop chatter at the torque limit.
    fn default() -> Self {
        Self {
            kp: [400.0, 150.0],
            ki: [200.0, 80.0],
            kd: [15.0, 5.0],
            integral_limit: [0.2, 0.2],
        }
    }
}

impl ControllerKind {
    /// Every tracking controller, in table order (`--controller all`).
    pub const ALL: [ControllerKind; 3] = [
        ControllerKind::TscLadrc,
        ControllerKind::Tsc,
        ControllerKind::Pid,
    ];

    /// CLI / JSON name.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::TscLadrc => "tsc-ladrc",
            ControllerKind::Tsc => "tsc",
            ControllerKind::Pid => "pid",
            ControllerKind::Zero => "zero",
        }
    }
}

/// What TSC does with the measured interaction torque τHR.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum InteractionTerm {
    /// Add +τHR, which cancels τHR as it enters the plant here.
    #[default]
    Cancel,
    /// Leave τHR out.
    None,
    /// Add −τHR, the sign printed in eq. (28); under this testbed's
    /// convention it doubles the disturbance.
    AsPrinted,
}

/// Where the θ̇ in Ĉ(θ,θ̇)θ̇ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum VelocitySource {
    /// θ̇ = θ̇r − z2, from the LESO's error-rate estimate.
    #[default]
    Observer,
    /// Backward difference of the encoder angle.
    Encoder,
}

/// How the continuous observer (14) is turned into a difference equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Discretisation {
    /// Exact zero-order-hold: o⁺ = e^{Ae h} o + ∫₀ʰ e^{Ae s} ds [B L] u_c,
    /// by one 5×5 matrix exponential.
    #[default]
    Zoh,
    /// Forward Euler: o⁺ = o + h (Ae o + [B L] u_c).
    Euler,
}

impl TscGains {
    /// The PID part of the gains.
    pub fn pid(&self) -> PidGains {
        PidGains {
            kp: self.kp,
            ki: self.ki,
            kd: self.kd,
            integral_limit: self.integral_limit,
        }
    }
}
