//! Truncated Fourier series over one cycle, fitted by least squares.

use nalgebra::{DMatrix, DVector};
use std::f64::consts::TAU;

/// x(φ) = a0 + Σₖ aₖ cos(2πkφ) + bₖ sin(2πkφ), φ the cycle phase in [0, 1).
#[derive(Debug, Clone)]
pub struct FourierSeries {
    a0: f64,
    a: Vec<f64>,
    b: Vec<f64>,
}

impl FourierSeries {
    /// Least-squares fit of `harmonics` harmonics to samples `(phase, x)`.
    /// Needs `phase.len() >= 2·harmonics + 1`.
    pub fn fit(phase: &[f64], x: &[f64], harmonics: usize) -> Self {
        let cols = 2 * harmonics + 1;
        let a = DMatrix::from_fn(phase.len(), cols, |r, c| {
            if c == 0 {
                1.0
            } else {
                let k = c.div_ceil(2) as f64;
                let arg = TAU * k * phase[r];
                if c % 2 == 1 {
                    arg.cos()
                } else {
                    arg.sin()
                }
            }
        });
        let y = DVector::from_column_slice(x);
        let coef = a
            .svd(true, true)
            .solve(&y, 1e-12)
            .expect("SVD with both U and V computed always solves");
        Self {
            a0: coef[0],
            a: (0..harmonics).map(|k| coef[2 * k + 1]).collect(),
            b: (0..harmonics).map(|k| coef[2 * k + 2]).collect(),
        }
    }

    /// (x, dx/dφ, d²x/dφ²) at phase `phase`.
    #[inline]
    pub fn eval(&self, phase: f64) -> (f64, f64, f64) {
        let (s1, c1) = (TAU * phase).sin_cos();
        let (mut s, mut c) = (s1, c1);
        let (mut x, mut dx, mut ddx) = (self.a0, 0.0, 0.0);
        for (k, (ak, bk)) in self.a.iter().zip(&self.b).enumerate() {
            let w = TAU * (k + 1) as f64;
            x += ak * c + bk * s;
            dx += w * (bk * c - ak * s);
            ddx -= w * w * (ak * c + bk * s);
            // cos/sin((k+2)x) from the angle-sum recurrence.
            let (sn, cn) = (s * c1 + c * s1, c * c1 - s * s1);
            s = sn;
            c = cn;
        }
        (x, dx, ddx)
    }

    /// RMS of the fit residual at the samples.
    pub fn rms_residual(&self, phase: &[f64], x: &[f64]) -> f64 {
        let ss: f64 = phase
            .iter()
            .zip(x)
            .map(|(p, v)| (self.eval(*p).0 - v).powi(2))
            .sum();
        (ss / x.len() as f64).sqrt()
    }
}
