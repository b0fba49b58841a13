//! Weighted least squares on the stacked regressor, with standard errors,
//! the condition number and the direction a rank-deficient log leaves
//! unidentified.

use nalgebra::{DMatrix, DVector};

use crate::model::{BaseParams, BASE_MEANINGS, BASE_NAMES, BASE_PARAMS};

/// The fit of π to the stacked rows.
#[derive(Debug, Clone)]
pub struct Fit {
    /// π̂.
    pub estimate: BaseParams,
    /// The standard error of each estimate, from the weighted residuals'
    /// variance and (YᵀWY)⁻¹ (white residuals assumed: see docs/validation.md,
    /// identification section for what filtering does to that).
    pub se: BaseParams,
    /// cond(Y), columns scaled to unit norm.
    pub cond: f64,
    /// The residual torque RMS per joint, N·m.
    pub residual_rms: [f64; 2],
    /// The weight of each joint's rows, 1/σ (N·m)⁻¹.
    pub weights: [f64; 2],
}

/// What `wls` cannot do.
#[derive(Debug, Clone, PartialEq)]
pub enum Deficiency {
    /// cond(Y) above the limit; `direction` names the combination of
    /// parameters the data leave unidentified.
    Conditioning {
        /// cond(Y), columns scaled.
        cond: f64,
        /// The smallest singular direction, as "0.71·zz2 − 0.70·ja2 (...)".
        direction: String,
    },
}

/// Fits π to `y ≈ Y π`, rows alternating hip, knee: ordinary least squares
/// first, then each joint's rows weighted by the inverse of its residual
/// RMS. Refuses a Y whose scaled condition number exceeds `max_cond`.
pub fn wls(y_mat: &DMatrix<f64>, y: &DVector<f64>, max_cond: f64) -> Result<Fit, Deficiency> {
    let mut scaled = y_mat.clone();
    let mut scale = [0.0; BASE_PARAMS];
    for (j, mut c) in scaled.column_iter_mut().enumerate() {
        scale[j] = c.norm();
        if scale[j] > 0.0 {
            c /= scale[j];
        }
    }
    let svd = scaled.clone().svd(true, true);
    let s = &svd.singular_values;
    let (imax, imin) = (s.imax(), s.imin());
    let cond = if s[imin] > 0.0 {
        s[imax] / s[imin]
    } else {
        f64::INFINITY
    };
    if cond.is_nan() || cond > max_cond || scale.contains(&0.0) {
        let v_t = svd.v_t.as_ref().expect("asked for V");
        let dir: Vec<f64> = (0..BASE_PARAMS).map(|j| v_t[(imin, j)]).collect();
        return Err(Deficiency::Conditioning {
            cond,
            direction: direction(&dir),
        });
    }
    let solve = |a: &DMatrix<f64>, b: &DVector<f64>| {
        a.clone()
            .svd(true, true)
            .solve(b, 0.0)
            .expect("U and V were computed")
    };
    let ols = solve(&scaled, y);
    let r = y - &scaled * &ols;
    let rms = |j: usize| {
        let n = r.len() / 2;
        (r.iter().skip(j).step_by(2).map(|e| e * e).sum::<f64>() / n as f64).sqrt()
    };
    let sigma = [rms(0).max(1e-12), rms(1).max(1e-12)];
    let weights = [1.0 / sigma[0], 1.0 / sigma[1]];
    let mut wa = scaled;
    let mut wb = y.clone();
    for i in 0..wb.len() {
        let w = weights[i % 2];
        wa.row_mut(i).scale_mut(w);
        wb[i] *= w;
    }
    let x = solve(&wa, &wb);
    let rw = &wb - &wa * &x;
    let dof = (wb.len() - BASE_PARAMS) as f64;
    let s2 = rw.norm_squared() / dof;
    let ata = wa.transpose() * &wa;
    let cov = ata
        .try_inverse()
        .expect("full rank: the condition number was finite");
    let r =
        y - y_mat * DVector::from_iterator(BASE_PARAMS, (0..BASE_PARAMS).map(|j| x[j] / scale[j]));
    let residual = |j: usize| {
        let n = r.len() / 2;
        (r.iter().skip(j).step_by(2).map(|e| e * e).sum::<f64>() / n as f64).sqrt()
    };
    Ok(Fit {
        estimate: BaseParams::from_fn(|j, _| x[j] / scale[j]),
        se: BaseParams::from_fn(|j, _| (s2 * cov[(j, j)]).sqrt() / scale[j]),
        cond,
        residual_rms: [residual(0), residual(1)],
        weights,
    })
}

/// "0.71·zz2 − 0.70·ja2 (m2 d2^2 + I2, knee armature Ja2)": the
/// components of a unit direction above 0.2, largest first.
fn direction(v: &[f64]) -> String {
    let mut idx: Vec<usize> = (0..v.len()).filter(|&j| v[j].abs() > 0.2).collect();
    idx.sort_by(|&a, &b| v[b].abs().total_cmp(&v[a].abs()));
    let sign = if idx.first().is_some_and(|&j| v[j] < 0.0) {
        -1.0
    } else {
        1.0
    };
    let mut s = String::new();
    for (n, &j) in idx.iter().enumerate() {
        let c = sign * v[j];
        if n == 0 {
            s.push_str(&format!("{:.2}·{}", c, BASE_NAMES[j]));
        } else {
            let op = if c < 0.0 { '−' } else { '+' };
            s.push_str(&format!(" {op} {:.2}·{}", c.abs(), BASE_NAMES[j]));
        }
    }
    let meanings: Vec<&str> = idx.iter().map(|&j| BASE_MEANINGS[j]).collect();
    format!("{s} ({})", meanings.join("; "))
}
