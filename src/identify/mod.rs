//! Identification of the two-link model from logged runs: the base
//! parameters of [`crate::model::regressor`] (inertial, knee armature,
//! friction) by weighted least squares on zero-phase filtered and
//! differentiated angles, with standard errors, the condition number and
//! the residual torque.
//!
//! Each log's evenly spaced stretches are filtered on their own
//! ([`filter::filtfilt`], the angles and the torques alike: the torques
//! pass the same filter as the angles whose derivatives they are matched
//! with, so the filter's attenuation cancels in the linear terms). The
//! torque a sample's central-difference acceleration sees is the mean of
//! the two held torques around it, (τk−1 + τk)/2 (exact for a double
//! integrator under a zero-order hold), minus the measured τHR.

mod filter;
mod log;
mod output;
mod wls;

use nalgebra::{DMatrix, DVector, Vector2};
use thiserror::Error;

pub use filter::{central_differences, filtfilt};
pub use log::RunLog;
pub use wls::{wls, Deficiency, Fit};

use crate::model::{
    base_params, consistent_params, regressor, BaseParams, RegressorRow, TwoLinkParams, BASE_PARAMS,
};
use crate::scenario::Friction;

/// Why a set of logs cannot be identified from.
#[derive(Debug, Error)]
pub enum IdentifyError {
    /// A log that cannot be read.
    #[error("{file}{}: {message}", .line.map(|l| format!(":{l}")).unwrap_or_default())]
    Log {
        /// File.
        file: String,
        /// 1-based line, where known.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// Too few samples for the parameters.
    #[error("{logs}: too short: {samples} usable samples after filtering, {needed} needed for {BASE_PARAMS} parameters ({edge} s dropped at each end of every stretch)")]
    TooShort {
        /// The log files, comma-separated.
        logs: String,
        /// Samples left.
        samples: usize,
        /// Samples needed.
        needed: usize,
        /// Seconds dropped at each end of a stretch.
        edge: f64,
    },
    /// The logs do not excite the parameters.
    #[error("not exciting: cond(Y) = {cond:.3e} > {max_cond:.0e} (columns scaled to unit norm); the logs cannot tell apart {direction}. An excitation trajectory (testbed excite) moves both joints at several frequencies")]
    NotExciting {
        /// cond(Y).
        cond: f64,
        /// The limit.
        max_cond: f64,
        /// The unidentified combination.
        direction: String,
    },
    /// A joint that does not move.
    #[error("not exciting: the {joint} does not move (RMS velocity {rms:.1e} rad/s < {MIN_SPEED}): {params} cannot be identified. An excitation trajectory (testbed excite) moves both joints")]
    Still {
        /// "hip" or "knee".
        joint: &'static str,
        /// Its RMS velocity over the samples used, rad/s.
        rms: f64,
        /// The parameters that need its motion.
        params: &'static str,
    },
    /// A setting that cannot be used with these logs.
    #[error("{0}")]
    Setting(String),
    /// The fit, made a body's parameter set, is not a body's.
    #[error("not physical: the identified {field} {message}; the logs do not support a physical two-link model (a heavier or differently shaped leg than the prior's d1, d2 allow?)")]
    NotPhysical {
        /// The parameter file's field.
        field: String,
        /// What is wrong with it.
        message: String,
    },
}

/// How the logs are read.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Low-pass cutoff of the zero-phase filter, Hz.
    pub cutoff: f64,
    /// Seconds dropped at each end of every evenly spaced stretch (the
    /// filter's and the differences' edges).
    pub edge: f64,
    /// The largest cond(Y) (columns scaled) identified from.
    pub max_cond: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            cutoff: 5.0,
            edge: 0.5,
            max_cond: 1.0e3,
        }
    }
}

/// The Coulomb columns of Y (`fc1`, `fc2`).
const COULOMB_COLUMNS: [usize; 2] = [8, 10];

/// The slowest RMS joint velocity identified from, rad/s.
pub const MIN_SPEED: f64 = 0.01;

/// The fewest samples per parameter.
pub const SAMPLES_PER_PARAM: usize = 20;

/// The stacked regressor of some logs.
#[derive(Debug, Clone, Default)]
pub struct Regression {
    /// Loop time of each row pair, s.
    pub t: Vec<f64>,
    /// Which log each row pair is from.
    pub log: Vec<usize>,
    /// Y, rows hip, knee, hip, knee ...
    pub y_mat: Vec<nalgebra::SMatrix<f64, 2, BASE_PARAMS>>,
    /// The joint torque each row pair must explain, N·m.
    pub torque: Vec<Vector2<f64>>,
}

impl Regression {
    /// Builds the rows of `logs` with thigh length `l1` (m) and gravity `g`.
    pub fn of(logs: &[RunLog], l1: f64, g: f64, opts: &Options) -> Result<Self, IdentifyError> {
        let mut out = Self::default();
        for (n, log) in logs.iter().enumerate() {
            let h = log.sample_time().ok_or_else(|| IdentifyError::Log {
                file: log.source.clone(),
                line: None,
                message: "fewer than 2 samples".into(),
            })?;
            let rate = 1.0 / h;
            if opts.cutoff >= 0.5 * rate {
                return Err(IdentifyError::Setting(format!(
                    "{}: a {} Hz cutoff is not below half its {rate:.0} Hz sample rate",
                    log.source, opts.cutoff
                )));
            }
            let edge = (opts.edge / h).ceil() as usize + 1;
            for seg in log.segments(h) {
                if seg.len() < 2 * edge + 3 {
                    continue;
                }
                let part = |f: &dyn Fn(usize) -> f64| -> Result<Vec<f64>, IdentifyError> {
                    filtfilt(&seg.clone().map(f).collect::<Vec<_>>(), rate, opts.cutoff)
                        .map_err(IdentifyError::Setting)
                };
                let q = [part(&|k| log.theta[k][0])?, part(&|k| log.theta[k][1])?];
                let held = |j: usize| {
                    move |k: usize| {
                        let prev = log.tau[k.saturating_sub(1).max(seg.start)][j];
                        0.5 * (prev + log.tau[k][j]) - log.tau_hr[k][j]
                    }
                };
                // Twice through the filter: Y below is built from filtered
                // angles and then filtered itself, and its linear columns
                // (θ̈) have passed the filter twice.
                let twice =
                    |x: Vec<f64>| filtfilt(&x, rate, opts.cutoff).map_err(IdentifyError::Setting);
                let u = [twice(part(&held(0))?)?, twice(part(&held(1))?)?];
                let d = [central_differences(&q[0], h), central_differences(&q[1], h)];
                // Y at the interior samples, then each of its entries
                // through the same filter as the torques: the friction
                // columns switch as sharply as the torque they explain.
                let rows: Vec<RegressorRow> = (1..seg.len() - 1)
                    .map(|i| {
                        regressor(
                            l1,
                            g,
                            &Vector2::new(q[0][i], q[1][i]),
                            &Vector2::new(d[0].0[i - 1], d[1].0[i - 1]),
                            &Vector2::new(d[0].1[i - 1], d[1].1[i - 1]),
                        )
                    })
                    .collect();
                let mut filtered = rows.clone();
                for r in 0..2 {
                    for c in 0..BASE_PARAMS {
                        let x: Vec<f64> = rows.iter().map(|y| y[(r, c)]).collect();
                        let mut f =
                            filtfilt(&x, rate, opts.cutoff).map_err(IdentifyError::Setting)?;
                        if COULOMB_COLUMNS.contains(&c) {
                            // sgn θ̇ steps whether θ̇ was filtered or not:
                            // once more, to have passed the filter twice
                            // as the torque has.
                            f = twice(f)?;
                        }
                        for (y, v) in filtered.iter_mut().zip(f) {
                            y[(r, c)] = v;
                        }
                    }
                }
                for i in edge..seg.len() - edge {
                    out.t.push(log.t[seg.start + i]);
                    out.log.push(n);
                    out.y_mat.push(filtered[i - 1]);
                    out.torque.push(Vector2::new(u[0][i], u[1][i]));
                }
            }
        }
        let needed = SAMPLES_PER_PARAM * BASE_PARAMS;
        if out.t.len() < needed {
            return Err(IdentifyError::TooShort {
                logs: logs
                    .iter()
                    .map(|l| l.source.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                samples: out.t.len(),
                needed,
                edge: opts.edge,
            });
        }
        // A joint at rest leaves its columns at rounding noise, which the
        // scaled condition number cannot see.
        for (j, joint, col, params) in [
            (0, "hip", 7, "zz1, mx1, my1, fv1, fc1"),
            (1, "knee", 9, "ja2, fv2, fc2, mx2, my2"),
        ] {
            let rms = (out.y_mat.iter().map(|y| y[(j, col)].powi(2)).sum::<f64>()
                / out.y_mat.len() as f64)
                .sqrt();
            if rms.is_nan() || rms < MIN_SPEED {
                return Err(IdentifyError::Still { joint, rms, params });
            }
        }
        Ok(out)
    }

    /// The stacked matrix and vector.
    pub fn stacked(&self) -> (DMatrix<f64>, DVector<f64>) {
        let n = self.t.len();
        let mut a = DMatrix::zeros(2 * n, BASE_PARAMS);
        let mut b = DVector::zeros(2 * n);
        for (k, (y, u)) in self.y_mat.iter().zip(&self.torque).enumerate() {
            a.view_mut((2 * k, 0), (2, BASE_PARAMS)).copy_from(y);
            b[2 * k] = u[0];
            b[2 * k + 1] = u[1];
        }
        (a, b)
    }
}

/// What `identify` found.
#[derive(Debug, Clone)]
pub struct Identification {
    /// The logs, as named.
    pub logs: Vec<String>,
    /// Row pairs (samples) fitted.
    pub samples: usize,
    /// The logs' sample time, s (the first log's).
    pub sample_time: f64,
    /// How they were read.
    pub options: Options,
    /// The fit.
    pub fit: Fit,
    /// The prior's base parameters (the URDF's, no friction), for comparison.
    pub prior: BaseParams,
    /// Where the prior came from.
    pub prior_source: String,
    /// A consistent parameter set reproducing the estimate.
    pub params: TwoLinkParams,
    /// The identified friction.
    pub friction: Friction,
    /// Centres of mass moved from the prior's to keep an inertia ≥ 0.
    pub moved: Vec<&'static str>,
    /// Per sample of the first log: t, measured and predicted torque.
    pub series: Vec<(f64, Vector2<f64>, Vector2<f64>)>,
}

impl Identification {
    /// How far estimate `j` of a correct log may be from a known `truth`,
    /// derived (docs/validation.md, "Identification"): the filtered residuals are
    /// correlated over about fs / (2 fc) samples, so the least-squares SE
    /// is too small by √(fs / (2 fc)); three of those, plus the bias a
    /// correct log still has: on the inertial parameters the model error
    /// of rapier against the two-link model (1.2e-4, `validate`'s M and G
    /// bound) and of the differences ((ωh)²/12 = 8e-5 at a 0.5 Hz
    /// harmonic), 2e-4 of the value; on the friction 2 % (the Coulomb
    /// term's stiff transition at a reversal, which the filter does not
    /// resolve: 1.3 % on a noise-free analytic log).
    pub fn tolerance(&self, j: usize, truth: f64) -> f64 {
        let correlated = (1.0 / self.sample_time / (2.0 * self.options.cutoff)).sqrt();
        let bias = if j >= FRICTION_FROM { 0.02 } else { 2e-4 };
        3.0 * correlated * self.fit.se[j] + bias * truth.abs()
    }
}

/// The first friction column of Y (`fv1`).
const FRICTION_FROM: usize = 7;

/// Identifies π from `logs`, the lengths and gravity (and, for the
/// consistent set, the centres of mass) taken from `prior`.
pub fn identify(
    logs: &[RunLog],
    prior: &TwoLinkParams,
    prior_source: &str,
    opts: &Options,
) -> Result<Identification, IdentifyError> {
    let reg = Regression::of(logs, prior.l1, prior.g, opts)?;
    let (a, b) = reg.stacked();
    let fit = wls(&a, &b, opts.max_cond).map_err(|d| match d {
        Deficiency::Conditioning { cond, direction } => IdentifyError::NotExciting {
            cond,
            max_cond: opts.max_cond,
            direction,
        },
    })?;
    let (params, friction, moved) = consistent_params(&fit.estimate, prior);
    // What identify writes must read back (`--params`, `[model] params`).
    crate::model::check_physical(&params, &friction)
        .map_err(|(field, message)| IdentifyError::NotPhysical { field, message })?;
    let series = (0..reg.t.len())
        .filter(|&k| reg.log[k] == 0)
        .map(|k| (reg.t[k], reg.torque[k], reg.y_mat[k] * fit.estimate))
        .collect();
    Ok(Identification {
        logs: logs.iter().map(|l| l.source.clone()).collect(),
        samples: reg.t.len(),
        sample_time: logs[0].sample_time().unwrap_or(f64::NAN),
        options: *opts,
        prior: base_params(prior, &Friction::default()),
        prior_source: prior_source.to_string(),
        params,
        friction,
        moved,
        fit,
        series,
    })
}
