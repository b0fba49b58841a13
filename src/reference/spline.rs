//! Natural cubic spline: C² interpolation of a non-periodic recording.

/// Piecewise cubic through `(t, x)`, second derivative zero at both ends.
/// Outside the knots it is evaluated at the nearest end knot.
#[derive(Debug, Clone)]
pub struct CubicSpline {
    t: Vec<f64>,
    x: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

impl CubicSpline {
    /// Interpolates strictly increasing `t` (at least 3 knots).
    pub fn natural(t: &[f64], x: &[f64]) -> Self {
        let n = t.len();
        let mut m = vec![0.0; n];
        // Tridiagonal system for the interior second derivatives (Thomas).
        let mut c_prime = vec![0.0; n];
        let mut d_prime = vec![0.0; n];
        for i in 1..n - 1 {
            let h0 = t[i] - t[i - 1];
            let h1 = t[i + 1] - t[i];
            let a = h0 / 6.0;
            let b = (h0 + h1) / 3.0;
            let c = h1 / 6.0;
            let d = (x[i + 1] - x[i]) / h1 - (x[i] - x[i - 1]) / h0;
            let denom = b - a * c_prime[i - 1];
            c_prime[i] = c / denom;
            d_prime[i] = (d - a * d_prime[i - 1]) / denom;
        }
        for i in (1..n - 1).rev() {
            m[i] = d_prime[i] - c_prime[i] * m[i + 1];
        }
        Self {
            t: t.to_vec(),
            x: x.to_vec(),
            m,
        }
    }

    /// (x, dx/dt, d²x/dt²) at `t`.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let n = self.t.len();
        let t = t.clamp(self.t[0], self.t[n - 1]);
        let i = self
            .t
            .partition_point(|&k| k <= t)
            .saturating_sub(1)
            .min(n - 2);
        let h = self.t[i + 1] - self.t[i];
        let a = (self.t[i + 1] - t) / h;
        let b = (t - self.t[i]) / h;
        let (m0, m1) = (self.m[i], self.m[i + 1]);
        let (x0, x1) = (self.x[i], self.x[i + 1]);
        let x = a * x0 + b * x1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let dx =
            (x1 - x0) / h - (3.0 * a * a - 1.0) / 6.0 * h * m0 + (3.0 * b * b - 1.0) / 6.0 * h * m1;
        let ddx = a * m0 + b * m1;
        (x, dx, ddx)
    }
}
