//! Two-link parameters (paper notation) and joint limits.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Parameters of the two-link model, eq. (3)-(5). SI units.
///
/// `i1`, `i2` are the links' moments of inertia about their own centre of
/// mass, about the joint axis (kg·m²).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwoLinkParams {
    /// Thigh mass m1, kg.
    pub m1: f64,
    /// Shank mass m2 (foot lumped in), kg.
    pub m2: f64,
    /// Thigh length l1 (hip to knee), m.
    pub l1: f64,
    /// Shank length l2 (knee to ankle), m.
    pub l2: f64,
    /// Hip to thigh centre of mass d1, m.
    pub d1: f64,
    /// Knee to shank centre of mass d2, m.
    pub d2: f64,
    /// Thigh centre of mass forward of the hip–knee line e1, m, in the
    /// thigh's frame (x forward when it hangs): 0 in the paper's model,
    /// eq. (3)-(5), which puts every centre of mass on its link's line;
    /// `testbed identify` sets it from `my1` = m1 e1.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub e1: f64,
    /// Shank centre of mass forward of the knee–ankle line e2, m (a foot
    /// forward of the ankle); 0 in the paper's model; `my2` = m2 e2.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub e2: f64,
    /// Thigh inertia about its centre of mass I1, kg·m².
    pub i1: f64,
    /// Shank inertia about its centre of mass I2, kg·m².
    pub i2: f64,
    /// Gravity, m/s² (default 9.81 when read from a file).
    #[serde(default = "default_gravity")]
    pub g: f64,
    /// Reflected rotor inertia `[hip, knee]` on M's diagonal, kg·m²: a
    /// motor's N² J_r behind its gear (MuJoCo's and rapier's armature);
    /// 0 for the bare links (the paper's model).
    #[serde(default, skip_serializing_if = "is_zero_pair")]
    pub armature: [f64; 2],
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn is_zero_pair(a: &[f64; 2]) -> bool {
    *a == [0.0, 0.0]
}

fn default_gravity() -> f64 {
    super::GRAVITY
}

impl TwoLinkParams {
    /// Every scalar in the paper's keys, in the file order `m1 m2 l1 l2 d1
    /// d2 i1 i2 g`.
    pub fn keys(&self) -> [(&'static str, f64); 9] {
        [
            ("m1", self.m1),
            ("m2", self.m2),
            ("l1", self.l1),
            ("l2", self.l2),
            ("d1", self.d1),
            ("d2", self.d2),
            ("i1", self.i1),
            ("i2", self.i2),
            ("g", self.g),
        ]
    }

    /// The parameters with masses and inertias multiplied per link.
    ///
    /// The paper's "actual" plant is `scaled([1.2, 1.2], [1.0, 1.0])`: 120 %
    /// of the nominal masses (Section "Simulation setup").
    ///
    /// ```
    /// use exo_testbed::model::ExoModel;
    /// let nominal = ExoModel::embedded().unwrap().params;
    /// let actual = nominal.scaled([1.2, 1.2], [1.0, 1.0]);
    /// assert!((actual.m1 - 1.2 * 2.582).abs() < 1e-12);
    /// assert_eq!(actual.l1, nominal.l1);
    /// ```
    pub fn scaled(&self, mass_scale: [f64; 2], inertia_scale: [f64; 2]) -> Self {
        Self {
            m1: self.m1 * mass_scale[0],
            m2: self.m2 * mass_scale[1],
            i1: self.i1 * inertia_scale[0],
            i2: self.i2 * inertia_scale[1],
            ..*self
        }
    }
}

/// Limits of the two driven joints, `[hip, knee]`, from the URDF `<limit>`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointLimits {
    /// Lower angle limit, rad.
    pub lower: [f64; 2],
    /// Upper angle limit, rad.
    pub upper: [f64; 2],
    /// Effort (torque) limit, N·m. Every controller saturates here.
    pub effort: [f64; 2],
    /// Velocity limit, rad/s.
    pub velocity: [f64; 2],
}

impl JointLimits {
    /// The largest |angle| allowed by the limits of joint `i`, rad.
    pub fn max_abs_angle(&self, i: usize) -> f64 {
        self.lower[i].abs().max(self.upper[i].abs())
    }
}

/// Clamps each torque to ±`effort` (N·m).
#[inline]
pub fn saturate(tau: Vector2<f64>, effort: &[f64; 2]) -> Vector2<f64> {
    Vector2::new(
        tau[0].clamp(-effort[0], effort[0]),
        tau[1].clamp(-effort[1], effort[1]),
    )
}
