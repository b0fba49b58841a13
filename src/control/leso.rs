//! Linear extended state observer on one joint's error system, eq. (12)-(15).

use super::gains::Discretisation;
use nalgebra::{Matrix3, Matrix3x2, Matrix5, Vector2, Vector3};

/// LESO of ë = d + b0·u with state o = [z1, z2, z3] = [ê, ė̂, d̂].
///
/// Observer gains L = [3ωo, 3ωo², ωo³] (ωo-optimisation, after eq. 14), so
/// all three poles of Ae = A − L C sit at −ωo.
///
/// Timing: [`Leso::update`] is called at sample k with the newest error
/// e_k and the input u_{k−1} that was held over the last interval; the
/// input vector u_c = [u, e] is held over that interval.
#[derive(Debug, Clone)]
pub struct Leso {
    phi: Matrix3<f64>,
    gamma: Matrix3x2<f64>,
    /// The open-loop model of ë = d + b0 u over one step (no output
    /// injection), for a period without a measurement.
    phi_open: Matrix3<f64>,
    gamma_open: Vector3<f64>,
    z: Vector3<f64>,
    started: bool,
    /// What `phi` and `gamma` were discretised for: ωo (rad/s), b0, the
    /// step h (s) and how; an interval other than h is discretised anew
    /// from them ([`Leso::update_over`]).
    omega_o: f64,
    b0: f64,
    h: f64,
    discretisation: Discretisation,
}

impl Leso {
    /// Observer gains [β1, β2, β3] = [3ωo, 3ωo², ωo³], eq. (14).
    ///
    /// ```
    /// use exo_testbed::control::Leso;
    /// let l = Leso::gains(60.0);
    /// assert_eq!([l[0], l[1], l[2]], [180.0, 10_800.0, 216_000.0]);
    /// ```
    pub fn gains(omega_o: f64) -> Vector3<f64> {
        Vector3::new(3.0 * omega_o, 3.0 * omega_o * omega_o, omega_o.powi(3))
    }

    /// Continuous matrices (Ae, [B L]) of eq. (15).
    pub fn continuous(omega_o: f64, b0: f64) -> (Matrix3<f64>, Matrix3x2<f64>) {
        let l = Self::gains(omega_o);
        let ae = Matrix3::new(-l[0], 1.0, 0.0, -l[1], 0.0, 1.0, -l[2], 0.0, 0.0);
        let bc = Matrix3x2::new(0.0, l[0], b0, l[1], 0.0, l[2]);
        (ae, bc)
    }

    /// An observer with bandwidth `omega_o` (rad/s), input gain `b0`, step
    /// `h` (s).
    pub fn new(omega_o: f64, b0: f64, h: f64, discretisation: Discretisation) -> Self {
        let mut l = Self::untuned(b0, h, discretisation);
        l.retune(omega_o, b0, h, discretisation);
        l
    }

    /// The open-loop model; `phi`, `gamma` still to set.
    fn untuned(b0: f64, h: f64, discretisation: Discretisation) -> Self {
        let (phi_open, gamma_open) = Self::open_loop(b0, h, discretisation);
        Self {
            phi: Matrix3::zeros(),
            gamma: Matrix3x2::zeros(),
            phi_open,
            gamma_open,
            z: Vector3::zeros(),
            started: false,
            omega_o: 0.0,
            b0,
            h,
            discretisation,
        }
    }

    /// The extended state's own dynamics z1' = z2, z2' = z3 + b0 u,
    /// z3' = 0 over `dt` s under a held u: (Φ, Γ) with z ← Φ z + Γ u.
    fn open_loop(b0: f64, dt: f64, discretisation: Discretisation) -> (Matrix3<f64>, Vector3<f64>) {
        let a = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
        let b = Vector3::new(0.0, b0, 0.0);
        match discretisation {
            Discretisation::Zoh => {
                // A is nilpotent (A³ = 0): e^{Ah} = I + Ah + A²h²/2, and
                // ∫₀ʰ e^{As} ds B = (Ih + Ah²/2) B.
                (
                    Matrix3::identity() + a * dt + a * a * (dt * dt / 2.0),
                    (Matrix3::identity() * dt + a * (dt * dt / 2.0)) * b,
                )
            }
            Discretisation::Euler => (Matrix3::identity() + a * dt, b * dt),
        }
    }

    /// The observer of eq. (15) over `dt` s with u_c = [u, e] held:
    /// (Φ, Γ) with z ← Φ z + Γ u_c (a 5×5 matrix exponential for ZOH).
    fn closed_loop(
        omega_o: f64,
        b0: f64,
        dt: f64,
        discretisation: Discretisation,
    ) -> (Matrix3<f64>, Matrix3x2<f64>) {
        let (ae, bc) = Self::continuous(omega_o, b0);
        match discretisation {
            Discretisation::Zoh => {
                let mut aug = Matrix5::zeros();
                aug.fixed_view_mut::<3, 3>(0, 0).copy_from(&(ae * dt));
                aug.fixed_view_mut::<3, 2>(0, 3).copy_from(&(bc * dt));
                let e = aug.exp();
                (
                    e.fixed_view::<3, 3>(0, 0).into_owned(),
                    e.fixed_view::<3, 2>(0, 3).into_owned(),
                )
            }
            Discretisation::Euler => (Matrix3::identity() + ae * dt, bc * dt),
        }
    }

    /// Sets the bandwidth to `omega_o` (rad/s), the estimate z kept: the
    /// observer matrices of eq. (15) discretised anew (a 5×5 matrix
    /// exponential for ZOH). For an observer whose bandwidth varies in
    /// time, see [`Leso::rate_bound`].
    pub fn retune(&mut self, omega_o: f64, b0: f64, h: f64, discretisation: Discretisation) {
        (self.phi, self.gamma) = Self::closed_loop(omega_o, b0, h, discretisation);
        if b0 != self.b0 || h != self.h || discretisation != self.discretisation {
            (self.phi_open, self.gamma_open) = Self::open_loop(b0, h, discretisation);
        }
        (self.omega_o, self.b0, self.h, self.discretisation) = (omega_o, b0, h, discretisation);
    }

    /// `dt` as steps to take: one under ZOH (exact for any interval); under
    /// Euler as many as keep each at most h, so that a long interval
    /// cannot make it unstable.
    fn steps(&self, dt: f64) -> (usize, f64) {
        match self.discretisation {
            Discretisation::Zoh => (1, dt),
            Discretisation::Euler => {
                // A whole number of steps h is that many (7·h/h is
                // 7.000000000000001 in floating point).
                let n = (dt / self.h - 1e-9).ceil().max(1.0);
                (n as usize, dt / n)
            }
        }
    }

    /// Whether `dt` is an interval to discretise for: finite and positive.
    fn usable(dt: f64) -> bool {
        dt.is_finite() && dt > 0.0
    }

    /// Whether `dt` is the step the observer was discretised for (within
    /// a nanosecond).
    fn on_grid(&self, dt: f64) -> bool {
        (dt - self.h).abs() <= 1e-9
    }

    /// The constant c of the rate bound |ω̇o| ≤ c ωo² under which the
    /// observer error stays exponentially stable while ωo varies
    /// (docs/controllers.md, "An observer bandwidth that adapts"): in the
    /// scaled error η = [ε1, ε2/ωo, ε3/ωo²] the error system is
    /// η̇ = ωo Ā η − (ω̇o/ωo) D η + [0, 0, ḋ/ωo²]ᵀ, with Ā the companion
    /// matrix of (s + 1)³ and D = diag(0, 1, 2); with V = ηᵀPη,
    /// ĀᵀP + PĀ = −I, V̇ ≤ −(ωo − |ω̇o| ‖PD + DP‖ / ωo) |η|² + …, so
    /// c = 1 / ‖PD + DP‖₂ (a sufficient condition: one quadratic Lyapunov
    /// function for all ωo, continuous time).
    ///
    /// ```
    /// let c = exo_testbed::control::Leso::rate_bound();
    /// assert!((c - 0.061).abs() < 0.001);
    /// ```
    pub fn rate_bound() -> f64 {
        use nalgebra::{DMatrix, DVector};
        let a = Matrix3::new(-3.0, 1.0, 0.0, -3.0, 0.0, 1.0, -1.0, 0.0, 0.0);
        // vec(AᵀP + PA) = (I ⊗ Aᵀ + Aᵀ ⊗ I) vec(P) = −vec(I).
        let at = a.transpose();
        let mut k = DMatrix::<f64>::zeros(9, 9);
        for i in 0..3 {
            for j in 0..3 {
                for r in 0..3 {
                    for c in 0..3 {
                        // (I ⊗ Aᵀ)[(i,r),(j,c)] = δij Aᵀ[r][c]; (Aᵀ ⊗ I) = Aᵀ[i][j] δrc.
                        let mut v = 0.0;
                        if i == j {
                            v += at[(r, c)];
                        }
                        if r == c {
                            v += at[(i, j)];
                        }
                        k[(3 * i + r, 3 * j + c)] = v;
                    }
                }
            }
        }
        let rhs = DVector::from_fn(9, |x, _| if x % 4 == 0 { -1.0 } else { 0.0 });
        let Some(p) = k.lu().solve(&rhs) else {
            return 0.0;
        };
        // Column-major vec: P[(r, i)] = p[3 i + r].
        let p = Matrix3::from_fn(|r, c| p[3 * c + r]);
        let p = (p + p.transpose()) / 2.0;
        let d = Matrix3::from_diagonal(&Vector3::new(0.0, 1.0, 2.0));
        let q = p * d + d * p;
        let norm = q
            .symmetric_eigenvalues()
            .iter()
            .fold(0.0f64, |m, x| m.max(x.abs()));
        1.0 / norm
    }

    /// Advances one sample with the held input `u` and the newest error `e`.
    /// The first call only initialises z = [e, 0, 0].
    #[inline]
    pub fn update(&mut self, u: f64, e: f64) {
        if self.started {
            self.z = self.phi * self.z + self.gamma * Vector2::new(u, e);
        } else {
            self.z = Vector3::new(e, 0.0, 0.0);
            self.started = true;
        }
    }

    /// Advances `dt` s with the held input `u` and the newest error `e`:
    /// [`Leso::update`] when `dt` is the observer's step h; else eq. (15)
    /// discretised for the interval that really passed (a late sample, a
    /// dropped tick: a longer step, never a stale one). For Euler the
    /// interval is cut into steps of at most h, each with `u` and `e`
    /// held, so that a long one cannot make it unstable. Allocates nothing.
    pub fn update_over(&mut self, dt: f64, u: f64, e: f64) {
        if !self.started || self.on_grid(dt) || !Self::usable(dt) {
            self.update(u, e);
            return;
        }
        let (steps, step) = self.steps(dt);
        let (phi, gamma) = Self::closed_loop(self.omega_o, self.b0, step, self.discretisation);
        for _ in 0..steps {
            self.z = phi * self.z + gamma * Vector2::new(u, e);
        }
    }

    /// Advances one sample with the held input `u` and no measurement (a
    /// lost or dropped period): the estimate follows the observer's own
    /// model, ê and ė̂ integrate, d̂ holds. Before the first
    /// [`Leso::update`], nothing happens.
    #[inline]
    pub fn predict(&mut self, u: f64) {
        if self.started {
            self.z = self.phi_open * self.z + self.gamma_open * u;
        }
    }

    /// [`Leso::predict`] over `dt` s (the open-loop model is exact for any
    /// interval under ZOH; Euler in steps of at most h).
    pub fn predict_over(&mut self, dt: f64, u: f64) {
        if self.on_grid(dt) || !Self::usable(dt) {
            self.predict(u);
        } else if self.started {
            let (steps, step) = self.steps(dt);
            let (phi, gamma) = Self::open_loop(self.b0, step, self.discretisation);
            for _ in 0..steps {
                self.z = phi * self.z + gamma * u;
            }
        }
    }

    /// [z1, z2, z3]: error, error rate and total disturbance estimates.
    #[inline]
    pub fn z(&self) -> Vector3<f64> {
        self.z
    }

    /// Back to the uninitialised state.
    pub fn reset(&mut self) {
        self.z = Vector3::zeros();
        self.started = false;
    }
}
