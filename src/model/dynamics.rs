//! M(θ), C(θ,θ̇), G(θ) and forward dynamics, eq. (1)-(5).

use nalgebra::{Matrix2, Vector2};

use super::TwoLinkParams;

/// The dynamics terms of eq. (3)-(5) for one parameter set.
///
/// Angles follow the convention in [`crate::model`]. Torques in N·m.
pub trait Dynamics {
    /// Inertia matrix M(θ), eq. (3), kg·m².
    fn mass_matrix(&self, theta: &Vector2<f64>) -> Matrix2<f64>;
    /// Centripetal/Coriolis matrix C(θ,θ̇), eq. (4).
    ///
    /// This is the paper's factorisation: C θ̇ is the correct velocity
    /// product term, but C is not the Christoffel one, so Ṁ − 2C is not
    /// skew-symmetric (θ̇ᵀ(Ṁ − 2C)θ̇ = 0 still holds).
    fn coriolis_matrix(&self, theta: &Vector2<f64>, theta_dot: &Vector2<f64>) -> Matrix2<f64>;
    /// The product C(θ,θ̇)·v, N·m.
    fn coriolis_times(
        &self,
        theta: &Vector2<f64>,
        theta_dot: &Vector2<f64>,
        v: &Vector2<f64>,
    ) -> Vector2<f64>;
    /// Gravity vector G(θ), eq. (5), N·m.
    fn gravity(&self, theta: &Vector2<f64>) -> Vector2<f64>;
    /// Forward dynamics θ̈ = M⁻¹(τ − Cθ̇ − G − T), from eq. (1); `tau_minus_t`
    /// is τ − T, rad/s².
    fn forward_dynamics(
        &self,
        theta: &Vector2<f64>,
        theta_dot: &Vector2<f64>,
        tau_minus_t: &Vector2<f64>,
    ) -> Vector2<f64>;
    /// Kinetic energy ½θ̇ᵀMθ̇, J.
    fn kinetic_energy(&self, theta: &Vector2<f64>, theta_dot: &Vector2<f64>) -> f64;
    /// Potential energy with zero at the hanging pose, J; G = ∂V/∂θ.
    fn potential_energy(&self, theta: &Vector2<f64>) -> f64;
}

impl TwoLinkParams {
    /// m2·l1·d2, the coupling coefficient of eq. (3)-(4).
    #[inline]
    fn h(&self) -> f64 {
        self.m2 * self.l1 * self.d2
    }

    /// m2·l1·e2: the coupling of a shank centre of mass off its line (0 in
    /// the paper's model, and every term it enters then adds exactly 0).
    #[inline]
    fn h_e(&self) -> f64 {
        self.m2 * self.l1 * self.e2
    }

    /// Whether a centre of mass sits off its link's line (e1 or e2 ≠ 0).
    /// Without, the offsets' terms are skipped: the paper's model is
    /// computed as eq. (3)-(5) write it, no slower and to the same bits.
    #[inline]
    fn off_line(&self) -> bool {
        self.e1 != 0.0 || self.e2 != 0.0
    }

    /// The coupling of M12, m2·l1·(d2 cos θ2 − e2 sin θ2).
    #[inline]
    fn coupling(&self, s2: f64, c2: f64) -> f64 {
        if self.off_line() {
            self.h() * c2 - self.h_e() * s2
        } else {
            self.h() * c2
        }
    }

    /// Minus its derivative in θ2, m2·l1·(d2 sin θ2 + e2 cos θ2): the
    /// Coriolis coefficient.
    #[inline]
    fn coupling_rate(&self, s2: f64, c2: f64) -> f64 {
        if self.off_line() {
            self.h() * s2 + self.h_e() * c2
        } else {
            self.h() * s2
        }
    }

    /// G(θ) from the angles' sines and cosines (`c1`, `c12` read only for
    /// a centre of mass off its line).
    #[inline]
    fn gravity_sc(&self, s1: f64, c1: f64, s12: f64, c12: f64) -> Vector2<f64> {
        let mut g2 = self.m2 * self.g * self.d2 * s12;
        let mut g1 = (self.m1 * self.d1 + self.m2 * self.l1) * self.g * s1;
        if self.off_line() {
            g2 += self.m2 * self.g * self.e2 * c12;
            g1 += self.m1 * self.g * self.e1 * c1;
        }
        Vector2::new(g1 + g2, g2)
    }

    #[inline]
    fn mass_matrix_sc(&self, s2: f64, c2: f64) -> Matrix2<f64> {
        let mut m22 = self.m2 * self.d2 * self.d2 + self.i2;
        let mut e1_sq = 0.0;
        if self.off_line() {
            m22 += self.m2 * self.e2 * self.e2;
            e1_sq = self.m1 * self.e1 * self.e1;
        }
        let k = self.coupling(s2, c2);
        let m12 = m22 + k;
        let m11 = self.m1 * self.d1 * self.d1
            + self.m2 * self.l1 * self.l1
            + m22
            + 2.0 * k
            + self.i1
            + e1_sq;
        // The armature adds to the diagonal only (+ 0.0 for the bare links:
        // the same numbers as without it).
        Matrix2::new(m11 + self.armature[0], m12, m12, m22 + self.armature[1])
    }
}

impl Dynamics for TwoLinkParams {
    #[inline]
    fn mass_matrix(&self, theta: &Vector2<f64>) -> Matrix2<f64> {
        let (s2, c2) = theta[1].sin_cos();
        self.mass_matrix_sc(s2, c2)
    }

    fn coriolis_matrix(&self, theta: &Vector2<f64>, theta_dot: &Vector2<f64>) -> Matrix2<f64> {
        let (s2, c2) = theta[1].sin_cos();
        let hs = self.coupling_rate(s2, c2);
        Matrix2::new(
            -2.0 * hs * theta_dot[1],
            -hs * theta_dot[1],
            hs * theta_dot[0],
            0.0,
        )
    }

    #[inline]
    fn coriolis_times(
        &self,
        theta: &Vector2<f64>,
        theta_dot: &Vector2<f64>,
        v: &Vector2<f64>,
    ) -> Vector2<f64> {
        let (s2, c2) = theta[1].sin_cos();
        let hs = self.coupling_rate(s2, c2);
        Vector2::new(
            -hs * theta_dot[1] * (2.0 * v[0] + v[1]),
            hs * theta_dot[0] * v[0],
        )
    }

    #[inline]
    fn gravity(&self, theta: &Vector2<f64>) -> Vector2<f64> {
        let (s12, c12) = (theta[0] + theta[1]).sin_cos();
        let (s1, c1) = theta[0].sin_cos();
        let mut g2 = self.m2 * self.g * self.d2 * s12;
        let mut g1 = (self.m1 * self.g * self.d1 + self.m2 * self.g * self.l1) * s1;
        if self.off_line() {
            g2 += self.m2 * self.g * self.e2 * c12;
            g1 += self.m1 * self.g * self.e1 * c1;
        }
        Vector2::new(g1 + g2, g2)
    }

    #[inline]
    fn forward_dynamics(
        &self,
        theta: &Vector2<f64>,
        theta_dot: &Vector2<f64>,
        tau_minus_t: &Vector2<f64>,
    ) -> Vector2<f64> {
        // One sin_cos per angle: sin(θ1+θ2) from the sum formula.
        let (s1, c1) = theta[0].sin_cos();
        let (s2, c2) = theta[1].sin_cos();
        let s12 = s1 * c2 + c1 * s2;
        let c12 = if self.off_line() {
            c1 * c2 - s1 * s2
        } else {
            0.0
        };
        let m = self.mass_matrix_sc(s2, c2);
        let hs = self.coupling_rate(s2, c2);
        let cqd = Vector2::new(
            -hs * theta_dot[1] * (2.0 * theta_dot[0] + theta_dot[1]),
            hs * theta_dot[0] * theta_dot[0],
        );
        let g = self.gravity_sc(s1, c1, s12, c12);
        let rhs = tau_minus_t - cqd - g;
        // 2x2 inverse by hand: M is symmetric positive-definite, det > 0.
        let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
        Vector2::new(
            (m[(1, 1)] * rhs[0] - m[(0, 1)] * rhs[1]) / det,
            (m[(0, 0)] * rhs[1] - m[(1, 0)] * rhs[0]) / det,
        )
    }

    fn kinetic_energy(&self, theta: &Vector2<f64>, theta_dot: &Vector2<f64>) -> f64 {
        0.5 * theta_dot.dot(&(self.mass_matrix(theta) * theta_dot))
    }

    fn potential_energy(&self, theta: &Vector2<f64>) -> f64 {
        let g = self.g;
        (self.m1 * self.d1 + self.m2 * self.l1) * g * (1.0 - theta[0].cos())
            + self.m2 * g * self.d2 * (1.0 - (theta[0] + theta[1]).cos())
            + self.m1 * g * self.e1 * theta[0].sin()
            + self.m2 * g * self.e2 * (theta[0] + theta[1]).sin()
    }
}
