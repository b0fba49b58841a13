//! `[plant]`, `[disturbance]`, `[initial_state]`, `[sensors]`, `[ankle]`, `[contact]`,
//! `[human]`: what the simulated plants are built from, and where a run starts.

use serde::{Deserialize, Serialize};

/// `[ankle]`: the passive ankle's spring (rapier's per-DoF multibody joint
/// spring) or a lock.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnkleSpec {
    /// Lock the ankle (a fixed joint), as the two-link model assumes.
    pub locked: bool,
    /// Spring stiffness, N·m/rad.
    pub stiffness: f64,
    /// Spring rest angle, rad (0: foot plate square to the shank). The
    /// default 0.15 rad of dorsiflexion lifts the toe in swing, as an
    /// ankle-foot orthosis's toe-lift spring does.
    pub rest_angle: f64,
}

impl Default for AnkleSpec {
    fn default() -> Self {
        Self {
            locked: false,
            stiffness: 20.0,
            rest_angle: 0.15,
        }
    }
}

/// `[contact]`: a treadmill-like ground plane under the foot.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSpec {
    /// Ground on or off.
    pub enabled: bool,
    /// Height of the ground surface in the world frame, m.
    pub ground_height: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Vertical stiffness of the treadmill deck, N/m; 0 makes the ground
    /// rigid. With the hip fixed to the frame, a rigid ground blocks the
    /// leg wherever the reference gait dips below it; a compliant deck
    /// (like a body-weight-supported treadmill) lets the foot load it.
    pub deck_stiffness: f64,
    /// Vertical damping of the deck, N·s/m.
    pub deck_damping: f64,
    /// Moving mass of the deck, kg.
    pub deck_mass: f64,
}

impl Default for ContactSpec {
    fn default() -> Self {
        Self {
            enabled: false,
            ground_height: 0.02,
            friction: 0.8,
            deck_stiffness: 3000.0,
            deck_damping: 150.0,
            deck_mass: 2.0,
        }
    }
}

/// Joint friction f(θ̇) = viscous·θ̇ + coulomb·tanh(θ̇ / 0.01 rad/s), N·m.
/// The tanh keeps RK4 smooth through θ̇ = 0.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Friction {
    /// Viscous coefficient `[hip, knee]`, N·m·s/rad.
    pub viscous: [f64; 2],
    /// Coulomb level `[hip, knee]`, N·m.
    pub coulomb: [f64; 2],
}

/// How a human segment is fixed to its exo link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Attachment {
    /// Rigidly: the segment's mass is added to the exo link.
    #[default]
    Rigid,
    /// Through a compliant strap (spring-damper in the sagittal plane).
    Strap,
}

/// `[human]` in a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct HumanSpec {
    /// Body mass, kg (paper cohort mean: 59.3).
    pub mass_kg: f64,
    /// Body height, m (paper cohort mean: 1.69).
    pub height_m: f64,
    /// Rigid or strap.
    pub attach: Attachment,
    /// Strap translational stiffness (x and z in the sagittal plane), N/m.
    pub strap_stiffness: f64,
    /// Strap rotational stiffness about the joint axis, N·m/rad.
    pub strap_rotational_stiffness: f64,
    /// Strap translational damping, N·s/m.
    pub strap_damping: f64,
    /// Strap rotational damping, N·m·s/rad. The strap is an explicit
    /// spring-damper on the exo's light foot plate: above about 1 N·m·s/rad
    /// it is unstable at a 1 ms physics step.
    pub strap_rotational_damping: f64,
    /// Whether the controllers' nominal model includes the limb. Off by
    /// default: the limb is then uncertainty the LESO must absorb.
    pub in_controller_model: bool,
}

impl Default for HumanSpec {
    fn default() -> Self {
        Self {
            mass_kg: 59.3,
            height_m: 1.69,
            attach: Attachment::Rigid,
            strap_stiffness: 20_000.0,
            strap_rotational_stiffness: 300.0,
            strap_damping: 100.0,
            strap_rotational_damping: 0.3,
            in_controller_model: false,
        }
    }
}

/// τ(t) = [A_hip cos(2πft); A_knee sin(2πft)], N·m.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PairedSinusoid {
    /// `[hip, knee]` amplitudes, N·m.
    pub amplitude: [f64; 2],
    /// Frequency f, Hz.
    pub frequency_hz: f64,
}

impl PairedSinusoid {
    /// No torque.
    pub const ZERO: Self = Self {
        amplitude: [0.0, 0.0],
        frequency_hz: 0.0,
    };

    /// The paper's τHR: amplitude 2 N·m, 0.1 Hz (0.2π rad/s).
    pub const PAPER_INTERACTION: Self = Self {
        amplitude: [2.0, 2.0],
        frequency_hz: 0.1,
    };
}

/// The paper's load cases: τL = A·[cos(0.4πt); sin(0.4πt)].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, clap::ValueEnum)]
pub enum LoadCase {
    /// No load.
    #[serde(rename = "none")]
    #[value(name = "none")]
    None,
    /// A = 5 N·m.
    #[value(name = "I")]
    I,
    /// A = 10 N·m.
    #[value(name = "II")]
    II,
    /// A = 15 N·m.
    #[value(name = "III")]
    III,
}

/// Sensor imperfections; all off by default (the paper's simulation).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Standard deviation of additive Gaussian angle noise `[hip, knee]`, rad.
    pub noise_std: [f64; 2],
    /// Encoder counts per joint revolution; 0 means no quantisation.
    pub counts_per_rev: u32,
    /// Seed of the noise generator; the same seed gives the same noise.
    pub seed: u64,
}

impl LoadCase {
    /// The load torque profile.
    pub fn torque(self) -> PairedSinusoid {
        let a = match self {
            LoadCase::None => 0.0,
            LoadCase::I => 5.0,
            LoadCase::II => 10.0,
            LoadCase::III => 15.0,
        };
        PairedSinusoid {
            amplitude: [a, a],
            frequency_hz: 0.2,
        }
    }

    /// "none", "I", "II" or "III".
    pub fn name(self) -> &'static str {
        match self {
            LoadCase::None => "none",
            LoadCase::I => "I",
            LoadCase::II => "II",
            LoadCase::III => "III",
        }
    }
}

/// Which plant backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum PlantKind {
    /// The two-link model of eq. (1)-(5), RK4.
    #[default]
    Analytic,
    /// The URDF in rapier multibody joints: passive ankle, limb, contact.
    Rapier,
}

impl PlantKind {
    /// Name as in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Analytic => "analytic",
            PlantKind::Rapier => "rapier",
        }
    }
}

/// `[plant]`
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSpec {
    /// Backend.
    pub kind: PlantKind,
    /// Physics step, s; must divide the sample time.
    pub physics_dt: f64,
    /// "Actual" masses = nominal × this, `[thigh, shank]` (paper: 1.2).
    pub mass_scale: [f64; 2],
    /// "Actual" inertias I1, I2 = nominal × this (paper: masses only, 1.0).
    pub inertia_scale: [f64; 2],
    /// Joint friction (paper: none).
    pub friction: Friction,
    /// Rapier solver iterations (substeps) per physics step (rapier plant
    /// only). 1 gives the same tracking figures as rapier's default 4 to
    /// within 2e-4 rad here, at under half the cost.
    pub solver_iterations: usize,
    /// Rotor inertia reflected to each joint `[hip, knee]` beyond any
    /// `[actuator]` drive train's, kg·m² (on M's diagonal; rapier's
    /// per-DoF armature). Paper: none.
    #[serde(skip_serializing_if = "is_zero_pair")]
    pub armature: [f64; 2],
}

fn is_zero_pair(a: &[f64; 2]) -> bool {
    *a == [0.0, 0.0]
}

impl Default for PlantSpec {
    fn default() -> Self {
        Self {
            kind: PlantKind::Analytic,
            physics_dt: 0.001,
            mass_scale: [1.2, 1.2],
            inertia_scale: [1.0, 1.0],
            friction: Friction::default(),
            solver_iterations: 1,
            armature: [0.0, 0.0],
        }
    }
}

/// `[disturbance]`
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceSpec {
    /// Load case: "none", "I", "II", "III".
    pub load: LoadCase,
    /// τHR (paper: amplitude [2, 2] N·m at 0.1 Hz).
    pub interaction: PairedSinusoid,
}

impl Default for DisturbanceSpec {
    fn default() -> Self {
        Self {
            load: LoadCase::None,
            interaction: PairedSinusoid::PAPER_INTERACTION,
        }
    }
}

/// `[initial_state]`: where the run starts.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InitialState {
    /// Hip and knee angles, rad.
    pub theta: [f64; 2],
    /// Hip and knee velocities, rad/s.
    #[serde(default)]
    pub theta_dot: [f64; 2],
}
