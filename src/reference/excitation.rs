//! Excitation trajectories for identification: a finite Fourier series per
//! joint (Swevers, Ganseman, Tükel, De Schutter & Van Brussel 1997, IEEE
//! T-RA 13(5)), periodic so that its derivatives are exact and noise can be
//! averaged over periods, kept inside the joints' ranges and under a
//! velocity bound, shaped by a Nelder–Mead search (argmin) for the best
//! conditioned regressor Y of [`crate::model::regressor`].

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use nalgebra::{DMatrix, Vector2};

use crate::model::{base_params, regressor, scaled_cond, TwoLinkParams, BASE_PARAMS};
use crate::scenario::Friction;

/// What an excitation must respect and how it is searched for.
#[derive(Debug, Clone)]
pub struct ExcitationSpec {
    /// Period of the series, s (its fundamental is 1/period).
    pub period: f64,
    /// Harmonics per joint.
    pub harmonics: usize,
    /// Lowest angle per joint `[hip, knee]`, rad.
    pub lower: [f64; 2],
    /// Highest angle per joint, rad.
    pub upper: [f64; 2],
    /// Largest |θ̇| per joint, rad/s.
    pub max_velocity: [f64; 2],
    /// Largest |τ| per joint the model may need to follow it, N·m.
    pub max_torque: [f64; 2],
    /// The model whose regressor is conditioned and whose torques are
    /// bounded (its l1 and g enter Y).
    pub params: TwoLinkParams,
    /// Nelder–Mead iterations.
    pub iterations: u64,
}

/// A designed excitation: θi(t) = q0i + Σl (ai,l sin(l ω t) + bi,l cos(l ω t)),
/// ω = 2π / period.
#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    /// Period, s.
    pub period: f64,
    /// Offsets `[hip, knee]`, rad.
    pub q0: [f64; 2],
    /// Sine amplitudes, `a[joint][l - 1]`, rad.
    pub a: [Vec<f64>; 2],
    /// Cosine amplitudes, rad.
    pub b: [Vec<f64>; 2],
    /// The condition number of Y over one period (columns scaled to unit
    /// norm, so that units do not enter it).
    pub cond: f64,
    /// The largest |θ̇| per joint, rad/s.
    pub peak_velocity: [f64; 2],
    /// The largest |τ| per joint the model needs, N·m.
    pub peak_torque: [f64; 2],
}

/// Points per period where the search evaluates the objective and the
/// bounds.
const GRID: usize = 400;

/// Points per period for the result's bounds: 200 per period of a 20th
/// harmonic, so that an extreme between two points exceeds them by less
/// than 1.3e-4 of its harmonic's amplitude.
const FINE_GRID: usize = 4000;

impl Excitation {
    /// θ, θ̇, θ̈ at time `t`, rad, rad/s, rad/s².
    pub fn sample(&self, t: f64) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>) {
        let w = std::f64::consts::TAU / self.period;
        self.series(|l| (w * (l + 1) as f64 * t).sin_cos())
    }

    /// The series at `t`, given (sin, cos) of (l + 1) ω t for harmonic
    /// index `l`: [`Self::sample`] computes them, the search reads them
    /// from its grid's table (the same values, so the same sums).
    fn series(
        &self,
        sin_cos: impl Fn(usize) -> (f64, f64),
    ) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>) {
        let w = std::f64::consts::TAU / self.period;
        let mut q = Vector2::from(self.q0);
        let mut qd = Vector2::zeros();
        let mut qdd = Vector2::zeros();
        for j in 0..2 {
            for (l, (a, b)) in self.a[j].iter().zip(&self.b[j]).enumerate() {
                let wl = w * (l + 1) as f64;
                let (s, c) = sin_cos(l);
                q[j] += a * s + b * c;
                qd[j] += wl * (a * c - b * s);
                qdd[j] -= wl * wl * (a * s + b * c);
            }
        }
        (q, qd, qdd)
    }

    /// One period as a reference CSV (`time`, `hip_flexion_r`,
    /// `knee_angle_r`, radians), every `dt` seconds, its last row the first
    /// one again (a periodic fit sees a closed cycle).
    pub fn csv(&self, dt: f64) -> String {
        let n = (self.period / dt).round() as usize;
        let mut s = String::from("time,hip_flexion_r,knee_angle_r\n");
        for k in 0..=n {
            let t = self.period * k as f64 / n as f64;
            let (q, _, _) = self.sample(t);
            s.push_str(&format!("{t:.4},{:.8},{:.8}\n", q[0], q[1]));
        }
        s
    }

    /// The best excitation the search finds for `spec`, deterministic.
    pub fn design(spec: &ExcitationSpec) -> Result<Self, String> {
        for j in 0..2 {
            let range = spec.upper[j] - spec.lower[j];
            if range.is_nan()
                || range <= 0.0
                || spec.max_velocity[j].is_nan()
                || spec.max_velocity[j] <= 0.0
            {
                return Err(format!(
                    "joint {j}: needs a range (lower {} < upper {}) and a velocity bound > 0",
                    spec.lower[j], spec.upper[j]
                ));
            }
        }
        if spec.harmonics == 0 || spec.period.is_nan() || spec.period <= 0.0 {
            return Err("needs at least one harmonic and a period > 0".into());
        }
        let dim = 4 * spec.harmonics;
        // A start that moves both joints at every harmonic, amplitudes
        // falling as 1/l (so no harmonic dominates the velocity bound).
        let start: Vec<f64> = (0..dim)
            .map(|i| {
                let l = (i / 4 + 1) as f64;
                let sign = if (i * 7 + 3) % 5 < 2 { -1.0 } else { 1.0 };
                sign * (0.5 + 0.1 * (i % 4) as f64) / l
            })
            .collect();
        let simplex: Vec<Vec<f64>> = std::iter::once(start.clone())
            .chain((0..dim).map(|i| {
                let mut v = start.clone();
                v[i] += 0.25;
                v
            }))
            .collect();
        let problem = Objective::new(spec);
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(1e-6)
            .map_err(|e| e.to_string())?;
        let result = Executor::new(problem, solver)
            .configure(|s| s.max_iters(spec.iterations))
            .run()
            .map_err(|e| e.to_string())?;
        let best = result.state().get_best_param().cloned().unwrap_or(start);
        Ok(Objective::new(spec).excitation(&best, FINE_GRID))
    }
}

struct Objective<'a> {
    spec: &'a ExcitationSpec,
    /// (sin, cos) of (l + 1) ω t on the search's grid, `[k * harmonics + l]`:
    /// every evaluation samples the same instants.
    grid_trig: Vec<(f64, f64)>,
}

/// (sin, cos) of (l + 1) ω tk at `points` instants tk over one period of
/// `spec`, `[k * harmonics + l]`, as [`Excitation::sample`] computes them.
fn trig_table(spec: &ExcitationSpec, points: usize) -> Vec<(f64, f64)> {
    let w = std::f64::consts::TAU / spec.period;
    (0..points)
        .flat_map(|k| {
            let t = spec.period * k as f64 / points as f64;
            (0..spec.harmonics).map(move |l| (w * (l + 1) as f64 * t).sin_cos())
        })
        .collect()
}

impl<'a> Objective<'a> {
    fn new(spec: &'a ExcitationSpec) -> Self {
        Objective {
            spec,
            grid_trig: trig_table(spec, GRID),
        }
    }

    /// The feasible excitation of shape `x`: each joint's series centred
    /// in its range and scaled to the largest amplitude the range, the
    /// velocity bound and the torque bound allow.
    fn excitation(&self, x: &[f64], points: usize) -> Excitation {
        let sp = self.spec;
        let h = sp.harmonics;
        let split = |j: usize, k: usize| (0..h).map(|l| x[4 * l + 2 * j + k]).collect::<Vec<_>>();
        let mut e = Excitation {
            period: sp.period,
            q0: [0.0; 2],
            a: [split(0, 0), split(1, 0)],
            b: [split(0, 1), split(1, 1)],
            cond: f64::INFINITY,
            peak_velocity: [0.0; 2],
            peak_torque: [0.0; 2],
        };
        let fine;
        let trig = if points == GRID {
            &self.grid_trig
        } else {
            fine = trig_table(sp, points);
            &fine
        };
        let grid = |e: &Excitation| {
            (0..points)
                .map(|k| e.series(|l| trig[k * h + l]))
                .collect::<Vec<_>>()
        };
        let g = grid(&e);
        for j in 0..2 {
            let (lo, hi, vmax) = g
                .iter()
                .fold((f64::MAX, f64::MIN, 0.0f64), |(lo, hi, v), s| {
                    (lo.min(s.0[j]), hi.max(s.0[j]), v.max(s.1[j].abs()))
                });
            let scale = ((sp.upper[j] - sp.lower[j]) / (hi - lo).max(1e-12))
                .min(sp.max_velocity[j] / vmax.max(1e-12));
            e.a[j].iter_mut().for_each(|a| *a *= scale);
            e.b[j].iter_mut().for_each(|b| *b *= scale);
            e.q0[j] = 0.5 * (sp.upper[j] + sp.lower[j]) - scale * 0.5 * (hi + lo);
        }
        let pi = base_params(&sp.params, &Friction::default());
        // Shrink about the range's middle until the model's torques fit.
        for _ in 0..60 {
            let g = grid(&e);
            let mut torque = [0.0f64; 2];
            let mut velocity = [0.0f64; 2];
            for (q, qd, qdd) in &g {
                let tau = regressor(sp.params.l1, sp.params.g, q, qd, qdd) * pi;
                for j in 0..2 {
                    torque[j] = torque[j].max(tau[j].abs());
                    velocity[j] = velocity[j].max(qd[j].abs());
                }
            }
            e.peak_torque = torque;
            e.peak_velocity = velocity;
            if (0..2).all(|j| torque[j] <= sp.max_torque[j]) {
                e.cond = cond(&g, &sp.params);
                return e;
            }
            for j in 0..2 {
                let mid = 0.5 * (sp.upper[j] + sp.lower[j]);
                e.q0[j] = mid + 0.9 * (e.q0[j] - mid);
                e.a[j].iter_mut().for_each(|a| *a *= 0.9);
                e.b[j].iter_mut().for_each(|b| *b *= 0.9);
            }
        }
        e
    }
}

impl CostFunction for Objective<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Self::Param) -> Result<f64, argmin::core::Error> {
        let c = self.excitation(x, GRID).cond;
        Ok(if c.is_finite() { c.ln() } else { 1e6 })
    }
}

/// The condition number of Y over `samples`, columns scaled to unit norm.
fn cond(samples: &[(Vector2<f64>, Vector2<f64>, Vector2<f64>)], params: &TwoLinkParams) -> f64 {
    let mut y = DMatrix::zeros(2 * samples.len(), BASE_PARAMS);
    for (k, (q, qd, qdd)) in samples.iter().enumerate() {
        let r = regressor(params.l1, params.g, q, qd, qdd);
        y.view_mut((2 * k, 0), (2, BASE_PARAMS)).copy_from(&r);
    }
    scaled_cond(&mut y)
}
