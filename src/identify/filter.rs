//! Zero-phase low-pass filtering and differentiation of logged signals.

use biquad::{Biquad, Coefficients, DirectForm2Transposed, ToHertz, Type, Q_BUTTERWORTH_F64};

/// `x` through a second-order Butterworth low-pass at `cutoff` Hz (sample
/// rate `rate` Hz), forwards and then backwards: no phase lag, gain
/// 1/(1 + (f/cutoff)⁴) (fourth order in amplitude). The ends are extended
/// by odd reflection over three time constants, as scipy's `filtfilt`
/// does, so that the filter starts settled. `cutoff` must be below half
/// the rate.
pub fn filtfilt(x: &[f64], rate: f64, cutoff: f64) -> Result<Vec<f64>, String> {
    let coeffs =
        Coefficients::<f64>::from_params(Type::LowPass, rate.hz(), cutoff.hz(), Q_BUTTERWORTH_F64)
            .map_err(|e| format!("a {cutoff} Hz low-pass at {rate} Hz: {e:?}"))?;
    let n = x.len();
    if n < 2 {
        return Ok(x.to_vec());
    }
    let pad = ((3.0 * rate / cutoff).ceil() as usize).min(n - 1);
    let mut ext = Vec::with_capacity(n + 2 * pad);
    ext.extend((1..=pad).rev().map(|i| 2.0 * x[0] - x[i]));
    ext.extend_from_slice(x);
    ext.extend((1..=pad).map(|i| 2.0 * x[n - 1] - x[n - 1 - i]));
    let pass = |v: &mut Vec<f64>| {
        let mut f = DirectForm2Transposed::<f64>::new(coeffs);
        // Start from the first value held forever (a settled filter).
        for _ in 0..pad {
            f.run(v[0]);
        }
        for s in v.iter_mut() {
            *s = f.run(*s);
        }
    };
    pass(&mut ext);
    ext.reverse();
    pass(&mut ext);
    ext.reverse();
    Ok(ext[pad..pad + n].to_vec())
}

/// Central differences of `x` sampled every `h` s: (ẋ, ẍ) at samples
/// 1..n−1, O(h²) (for a sinusoid of angular frequency ω the relative error
/// is (ωh)²/6 in ẋ and (ωh)²/12 in ẍ).
pub fn central_differences(x: &[f64], h: f64) -> (Vec<f64>, Vec<f64>) {
    x.windows(3)
        .map(|w| {
            (
                (w[2] - w[0]) / (2.0 * h),
                (w[2] - 2.0 * w[1] + w[0]) / (h * h),
            )
        })
        .unzip()
}
