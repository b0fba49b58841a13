//! Mean, standard error and the paired t-test of the experiment study.

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Mean ± standard error of the mean.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanSe {
    /// Mean.
    pub mean: f64,
    /// Standard error, s / √n (s with n − 1).
    pub se: f64,
    /// Samples.
    pub n: usize,
}

/// Mean and standard error of `x`: both NaN for no samples (nothing to
/// show, not a mean of 0), the SE NaN for one (undefined).
pub fn mean_se(x: &[f64]) -> MeanSe {
    let n = x.len();
    if n == 0 {
        return MeanSe {
            mean: f64::NAN,
            se: f64::NAN,
            n,
        };
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let se = if n > 1 {
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        (var / n as f64).sqrt()
    } else {
        f64::NAN
    };
    MeanSe { mean, se, n }
}

/// A paired t-test of `a` against `b`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PairedT {
    /// Mean of the differences a − b.
    pub mean_difference: f64,
    /// t = mean(d) / (s_d / √n).
    pub t: f64,
    /// Degrees of freedom, n − 1.
    pub df: f64,
    /// Two-sided p-value, 2 (1 − F(|t|)) with F Student's t CDF (statrs).
    pub p: f64,
}

/// The paired t-test of `a` and `b` (same length ≥ 2). Differences that
/// are all equal give t = ±∞ (p = 0) or, all zero, t = 0 (p = 1).
pub fn paired_t(a: &[f64], b: &[f64]) -> Option<PairedT> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let m = mean_se(&d);
    let df = (d.len() - 1) as f64;
    let t = if m.se > 0.0 {
        m.mean / m.se
    } else if m.mean == 0.0 {
        0.0
    } else {
        m.mean.signum() * f64::INFINITY
    };
    let p = if t.is_infinite() {
        0.0
    } else {
        let dist = StudentsT::new(0.0, 1.0, df).ok()?;
        (2.0 * (1.0 - dist.cdf(t.abs()))).clamp(0.0, 1.0)
    };
    Some(PairedT {
        mean_difference: m.mean,
        t,
        df,
        p,
    })
}
