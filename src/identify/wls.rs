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
    /// The parameters held at their bound 0 (`NON_NEGATIVE`), each with
    /// the estimate the unconstrained fit gave it: empty when that fit was
    /// physical already.
    pub at_bound: Vec<(usize, f64)>,
    /// The residual torque RMS per joint of the unconstrained fit, N·m:
    /// what holding `at_bound` at 0 costs is `residual_rms` minus this.
    pub unconstrained_residual_rms: [f64; 2],
}

/// The base parameters that cannot be negative: the knee's armature and
/// the four friction coefficients (columns of [`BASE_NAMES`]).
pub const NON_NEGATIVE: [usize; 5] = [6, 7, 8, 9, 10];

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
/// RMS, with `NON_NEGATIVE` held ≥ 0 (a convex quadratic program, solved
/// exactly: the best of the least-squares fits with each subset of those
/// held at 0 that leaves the others ≥ 0). Refuses a Y whose scaled
/// condition number exceeds `max_cond`.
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
    let unconstrained = solve(&wa, &wb);
    let residual_of = |x: &DVector<f64>| {
        let r = y - y_mat
            * DVector::from_iterator(BASE_PARAMS, (0..BASE_PARAMS).map(|j| x[j] / scale[j]));
        let rms = |j: usize| {
            let n = r.len() / 2;
            (r.iter().skip(j).step_by(2).map(|e| e * e).sum::<f64>() / n as f64).sqrt()
        };
        [rms(0), rms(1)]
    };
    let (x, held) = if NON_NEGATIVE.iter().all(|&j| unconstrained[j] >= 0.0) {
        (unconstrained.clone(), Vec::new())
    } else {
        non_negative_fit(&wa, &wb)
    };
    // The standard errors of the free parameters, from the system without
    // the held columns; a held one has none (0).
    let free: Vec<usize> = (0..BASE_PARAMS).filter(|j| !held.contains(j)).collect();
    let reduced = wa.select_columns(free.iter());
    let rw = &wb - &wa * &x;
    let dof = (wb.len() - free.len()) as f64;
    let s2 = rw.norm_squared() / dof;
    let cov = (reduced.transpose() * &reduced)
        .try_inverse()
        .expect("full rank: the condition number was finite");
    let mut se = BaseParams::zeros();
    for (a, &j) in free.iter().enumerate() {
        se[j] = (s2 * cov[(a, a)]).sqrt() / scale[j];
    }
    Ok(Fit {
        estimate: BaseParams::from_fn(|j, _| x[j] / scale[j]),
        se,
        cond,
        residual_rms: residual_of(&x),
        weights,
        at_bound: held
            .iter()
            .map(|&j| (j, unconstrained[j] / scale[j]))
            .collect(),
        unconstrained_residual_rms: residual_of(&unconstrained),
    })
}

/// The least-squares fit of `a x ≈ b` with `NON_NEGATIVE` ≥ 0, exactly:
/// for each of the 2⁵ subsets of them held at 0, the fit of the other
/// columns; of those that leave every `NON_NEGATIVE` ≥ 0, the one of
/// least residual (the optimum of a convex problem is one of them). The
/// solution and the held columns.
fn non_negative_fit(a: &DMatrix<f64>, b: &DVector<f64>) -> (DVector<f64>, Vec<usize>) {
    let mut best: Option<(f64, DVector<f64>, Vec<usize>)> = None;
    for mask in 0u32..(1 << NON_NEGATIVE.len()) {
        let held: Vec<usize> = NON_NEGATIVE
            .iter()
            .enumerate()
            .filter(|(i, _)| mask & (1 << i) != 0)
            .map(|(_, &j)| j)
            .collect();
        let free: Vec<usize> = (0..BASE_PARAMS).filter(|j| !held.contains(j)).collect();
        let sub = a.select_columns(free.iter());
        let xf = sub
            .svd(true, true)
            .solve(b, 0.0)
            .expect("U and V were computed");
        let mut x = DVector::zeros(BASE_PARAMS);
        for (k, &j) in free.iter().enumerate() {
            x[j] = xf[k];
        }
        if NON_NEGATIVE.iter().any(|&j| x[j] < 0.0) {
            continue;
        }
        let cost = (b - a * &x).norm_squared();
        if best.as_ref().is_none_or(|(c, _, _)| cost < *c) {
            best = Some((cost, x, held));
        }
    }
    // Holding all of them at 0 is always feasible.
    let (_, x, held) = best.expect("the all-held fit is feasible");
    (x, held)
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
