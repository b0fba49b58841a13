//! The shipped controllers' parameters (`[controller.tsc-ladrc]`,
//! `[controller.tsc-ladrc-aan]`, `[controller.tsc]`, `[controller.pid]`),
//! each with its defaults (the paper's simulation, Section 4), its checks
//! and what `testbed tune` searches. What every controller's parameters
//! are held to is the spec layer's ([`ControllerParams`]).

use serde::{Deserialize, Serialize};

use crate::scenario::{check_pair, check_range, BadParam, ControllerParams, Lower, Tunable};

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

/// `tsc-ladrc-aan`: TSC-LADRC whose observer bandwidth ωo adapts per
/// joint, assist-as-needed (docs/controllers.md): ω̇o = γ |e| / e_s −
/// (ωo − ωmin) / τf, rate-limited to `rate_limit`, kept in [ωmin, ωmax].
/// `[hip, knee]` pairs.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AanGains {
    /// ωo at the start, rad/s (the paper's 60).
    pub omega_o: [f64; 2],
    /// Lowest ωo, rad/s (> 0).
    pub omega_min: [f64; 2],
    /// Highest ωo, rad/s (≥ omega_min).
    pub omega_max: [f64; 2],
    /// ωc = this × ωo (the paper's 1/3), kLp = ωc², kLd = 2ωc.
    pub omega_c_ratio: f64,
    /// γ: how fast ωo rises with the error, rad/s² at |e| = `error_scale`.
    pub gain: [f64; 2],
    /// The error that counts as one unit of need, rad (the paper's bounds,
    /// 0.02 hip and 0.04 knee).
    pub error_scale: [f64; 2],
    /// τf: the forgetting time, s: with no error ωo decays to ωmin with
    /// this time constant (Wolbrecht et al. 2008's force-reducing term).
    pub forgetting_time: [f64; 2],
    /// |ω̇o| at most this, rad/s²; at most c·ωmin² (c = 0.061, the LESO's
    /// stability bound, docs/controllers.md).
    pub rate_limit: [f64; 2],
    /// b, eq. (10).
    pub b: [f64; 2],
    /// b0, eq. (10)-(12).
    pub b0: [f64; 2],
    /// LESO discretisation.
    pub discretisation: Discretisation,
    /// Source of θ̇ for the Coriolis term.
    pub velocity_source: VelocitySource,
}

impl Default for AanGains {
    /// Starts at the paper's ωo = 60, ωc = ωo/3, b = 10, b0 = 5; ωo in
    /// [20, 80] rad/s, γ = 30 rad/s² (|e| at the paper's bound holds ωo at
    /// ωmin + γ τf = 80), τf = 2 s, |ω̇o| ≤ 20 rad/s² (the bound at
    /// ωmin = 20 is 24.4).
    fn default() -> Self {
        Self {
            omega_o: [60.0, 60.0],
            omega_min: [20.0, 20.0],
            omega_max: [80.0, 80.0],
            omega_c_ratio: 1.0 / 3.0,
            gain: [30.0, 30.0],
            error_scale: [0.02, 0.04],
            forgetting_time: [2.0, 2.0],
            rate_limit: [20.0, 20.0],
            b: [10.0, 10.0],
            b0: [5.0, 5.0],
            discretisation: Discretisation::Zoh,
            velocity_source: VelocitySource::Observer,
        }
    }
}

impl AanGains {
    /// The TSC-LADRC gains it starts from.
    pub fn ladrc(&self) -> LadrcGains {
        LadrcGains {
            omega_o: self.omega_o,
            omega_c: self.omega_o.map(|w| w * self.omega_c_ratio),
            b: self.b,
            b0: self.b0,
            discretisation: self.discretisation,
            velocity_source: self.velocity_source,
        }
    }
}

impl ControllerParams for AanGains {
    fn check(&self) -> Result<(), BadParam> {
        check_pair(
            "omega_min",
            self.omega_min,
            (0.0, 1e4),
            Lower::Open,
            "rad/s",
        )?;
        check_pair(
            "omega_max",
            self.omega_max,
            (0.0, 1e4),
            Lower::Open,
            "rad/s",
        )?;
        for i in 0..2 {
            let (lo, hi) = (self.omega_min[i], self.omega_max[i]);
            check_range(
                &format!("omega_max[{i}]"),
                hi,
                (lo, 1e4),
                Lower::Closed,
                "rad/s",
            )?;
            check_range(
                &format!("omega_o[{i}]"),
                self.omega_o[i],
                (lo, hi),
                Lower::Closed,
                "rad/s",
            )?;
        }
        check_range(
            "omega_c_ratio",
            self.omega_c_ratio,
            (0.0, 10.0),
            Lower::Open,
            "",
        )?;
        check_pair("gain", self.gain, (0.0, 1e5), Lower::Closed, "rad/s²")?;
        check_pair(
            "error_scale",
            self.error_scale,
            (0.0, 10.0),
            Lower::Open,
            "rad",
        )?;
        check_pair(
            "forgetting_time",
            self.forgetting_time,
            (0.0, 1e4),
            Lower::Open,
            "s",
        )?;
        check_pair(
            "rate_limit",
            self.rate_limit,
            (0.0, 1e6),
            Lower::Open,
            "rad/s²",
        )?;
        check_pair("b", self.b, (0.0, 1e6), Lower::Open, "")?;
        check_pair("b0", self.b0, (0.0, 1e6), Lower::Open, "")
    }

    /// γ and τf per joint, log scales: γ 1–1000 rad/s², τf 0.1–30 s.
    fn tunables() -> Vec<Tunable> {
        log_pairs(&[("gain", 1.0, 1000.0), ("forgetting_time", 0.1, 30.0)])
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

/// [`log_pairs`] with each pair's rate order ([`Tunable::per_sample`];
/// 0: not a rate).
fn rate_pairs(keys: &[(&str, f64, f64, u8)]) -> Vec<Tunable> {
    keys.iter()
        .flat_map(|&(k, lo, hi, n)| Tunable::pair(k, lo, hi, true).map(|t| t.per_sample(n)))
        .collect()
}

/// The pairs `keys`, each with its `[lo, hi]` on a log scale.
fn log_pairs(keys: &[(&str, f64, f64)]) -> Vec<Tunable> {
    keys.iter()
        .flat_map(|(k, lo, hi)| Tunable::pair(k, *lo, *hi, true))
        .collect()
}

impl ControllerParams for LadrcGains {
    fn check(&self) -> Result<(), BadParam> {
        check_pair("omega_o", self.omega_o, (0.0, 1e4), Lower::Open, "rad/s")?;
        check_pair("omega_c", self.omega_c, (0.0, 1e4), Lower::Open, "rad/s")?;
        check_pair("b", self.b, (0.0, 1e6), Lower::Open, "")?;
        check_pair("b0", self.b0, (0.0, 1e6), Lower::Open, "")
    }

    /// ωo, ωc and b0 per joint (ωc free of the paper's ωo/3 tie; b, the
    /// plant's own characteristic, stays), on log scales: ωo 5–300 rad/s,
    /// ωc 1–100 rad/s, b0 0.1–100; both bandwidths capped at 1/h
    /// ([`Tunable::per_sample`]: 100 rad/s at h = 0.01 s).
    fn tunables() -> Vec<Tunable> {
        rate_pairs(&[
            ("omega_o", 5.0, 300.0, 1),
            ("omega_c", 1.0, 100.0, 1),
            ("b0", 0.1, 100.0, 0),
        ])
    }
}

impl ControllerParams for PidGains {
    fn check(&self) -> Result<(), BadParam> {
        check_pair("kp", self.kp, (0.0, 1e6), Lower::Closed, "")?;
        check_pair("ki", self.ki, (0.0, 1e6), Lower::Closed, "")?;
        check_pair("kd", self.kd, (0.0, 1e6), Lower::Closed, "")?;
        check_pair(
            "integral_limit",
            self.integral_limit,
            (0.0, 100.0),
            Lower::Closed,
            "rad·s",
        )
    }

    /// Kp, Ki, Kd per joint on log scales: Kp 1–10⁴ 1/s², Ki 0.1–10⁴
    /// 1/s³, Kd 0.1–10³ 1/s.
    fn tunables() -> Vec<Tunable> {
        pid_tunables()
    }
}

/// The PID gains' tunables, shared by `pid` and `tsc`: Kp capped at
/// 1/h² and Ki at 1/h³ ([`Tunable::per_sample`]: 10⁴ and 10⁶ at
/// h = 0.01 s, so at that rate Kp's declared 10⁴ is the cap). Kd is not
/// capped by h: its loop gain is Kd·M̂/(M̂ + J), and a geared plant's
/// reflected inertia J (3.06 kg·m² on the EC 90 flat at 100:1) makes a
/// Kd of several 1/h the one that tracks there.
fn pid_tunables() -> Vec<Tunable> {
    rate_pairs(&[
        ("kp", 1.0, 1e4, 2),
        ("ki", 0.1, 1e4, 3),
        ("kd", 0.1, 1e3, 0),
    ])
}

impl ControllerParams for TscGains {
    fn check(&self) -> Result<(), BadParam> {
        self.pid().check()
    }

    /// As `pid`'s.
    fn tunables() -> Vec<Tunable> {
        pid_tunables()
    }
}
