//! What makes a tune's gains hold on every subject: a training set that
//! spans the cohort's ranges, and the tuned gains run again over encoder
//! noise up to past the cohort's largest.

use rayon::prelude::*;
use serde::Serialize;

use super::setup::Setup;
use super::space::Space;
use super::weights::torque_rate;
use crate::scenario::CohortSpec;
use crate::study::cohort::Trial;

/// The training subjects spread over the cohort's uniform ranges (encoder
/// noise, viscous friction, strap stiffness, a patient's tone): for `n`
/// subjects, each range's values at its quantiles i/(n − 1), both ends
/// included (the middle for one subject), dealt to the subjects in an
/// order of their own per range (a seeded shuffle, so that the ranges are
/// not walked together). Mass, height, seeds and effort stay as drawn.
/// Drawn at random, the first three subjects of the default cohort had
/// encoder noise 0.014, 0.073 and 0.188 mrad of its [0, 1]: gains tuned on
/// them stopped from 0.5 mrad on.
pub fn stratified(mut train: Vec<Trial>, spec: &CohortSpec) -> Vec<Trial> {
    let n = train.len();
    if n == 0 {
        return train;
    }
    let at = |[lo, hi]: [f64; 2], i: usize| {
        let q = if n == 1 {
            0.5
        } else {
            i as f64 / (n - 1) as f64
        };
        lo + (hi - lo) * q
    };
    let mut order = Shuffle(spec.seed ^ 0x5eed_57a7);
    type Setter = fn(&mut Trial, f64);
    let setters: [(Setter, [f64; 2]); 4] = [
        (|t, x| t.noise_std = x, spec.noise_std),
        (|t, x| t.viscous_friction = x, spec.viscous_friction),
        (
            |t, x| t.strap_stiffness_scale = x,
            spec.strap_stiffness_scale,
        ),
        (|t, x| t.tone_scale = x, spec.tone_scale),
    ];
    for (set, range) in setters {
        for (i, k) in order.permutation(n).into_iter().enumerate() {
            set(&mut train[k], at(range, i));
        }
    }
    train
}

/// A small seeded shuffle (splitmix64): the training set's order per range.
struct Shuffle(u64);

impl Shuffle {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// 0..n in a shuffled order (Fisher–Yates).
    fn permutation(&mut self, n: usize) -> Vec<usize> {
        let mut p: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = (self.next() % (i as u64 + 1)) as usize;
            p.swap(i, j);
        }
        p
    }
}

/// The encoder noise levels of the robustness sweep, as shares of the
/// cohort's largest: up to 1.5 times it.
pub const NOISE_SHARES: [f64; 7] = [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5];

/// Seeds per noise level of the sweep.
pub const NOISE_SEEDS: usize = 2;

/// One set of gains over the noise sweep ([`noise_sweep`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseSweep {
    /// Encoder noise σ of each level, rad.
    pub noise_std: Vec<f64>,
    /// Runs that completed at each level, of [`NOISE_SEEDS`].
    pub complete: Vec<usize>,
    /// Mean RMSE hip / knee over the completed runs at each level, rad
    /// (`null` where none completed).
    pub rmse: Vec<Option<[f64; 2]>>,
    /// Mean RMS change of the commanded torque between samples over the
    /// completed runs at each level, N·m (the chatter a drive and a person
    /// feel), hip and knee.
    pub torque_rate: Vec<Option<[f64; 2]>>,
}

impl NoiseSweep {
    /// The lowest noise at which a run stopped, rad, if one did.
    pub fn first_stop(&self) -> Option<f64> {
        self.noise_std
            .iter()
            .zip(&self.complete)
            .find(|(_, c)| **c < NOISE_SEEDS)
            .map(|(x, _)| *x)
    }
}

/// A completed run's RMSE hip / knee (rad) and torque rate hip / knee (N·m).
type Figures = ([f64; 2], [f64; 2]);

/// `gains` of `space` on the first held-out subject at each noise level of
/// [`NOISE_SHARES`] × the cohort's largest noise, [`NOISE_SEEDS`] seeds
/// each (its other draws kept), all runs in parallel.
pub fn noise_sweep(setup: &Setup, space: &Space, gains: &[f64]) -> NoiseSweep {
    let top = setup.base.cohort.noise_std[1].max(setup.base.cohort.noise_std[0]);
    let Some(subject) = setup.test.first().or(setup.train.first()) else {
        return NoiseSweep {
            noise_std: vec![],
            complete: vec![],
            rmse: vec![],
            torque_rate: vec![],
        };
    };
    let levels: Vec<f64> = NOISE_SHARES.iter().map(|s| s * top).collect();
    let jobs: Vec<(usize, usize)> = (0..levels.len())
        .flat_map(|l| (0..NOISE_SEEDS).map(move |k| (l, k)))
        .collect();
    let runs: Vec<Option<Figures>> = jobs
        .par_iter()
        .map(|&(l, k)| {
            let trial = Trial {
                noise_std: levels[l],
                seed: subject.seed.wrapping_add(1 + k as u64) >> 1,
                ..*subject
            };
            let r = setup.run(space, gains, &trial)?;
            let m = r.metrics.as_ref().filter(|_| r.stop.is_none())?;
            Some(([m.joints[0].rmse, m.joints[1].rmse], torque_rate(&r.trace)))
        })
        .collect();
    let mut out = NoiseSweep {
        noise_std: levels.clone(),
        complete: vec![],
        rmse: vec![],
        torque_rate: vec![],
    };
    for l in 0..levels.len() {
        let done: Vec<&Figures> = runs[l * NOISE_SEEDS..(l + 1) * NOISE_SEEDS]
            .iter()
            .flatten()
            .collect();
        let mean = |f: &dyn Fn(&Figures) -> [f64; 2]| {
            (!done.is_empty()).then(|| {
                let s = done.iter().fold([0.0, 0.0], |a, d| {
                    let x = f(d);
                    [a[0] + x[0], a[1] + x[1]]
                });
                [s[0] / done.len() as f64, s[1] / done.len() as f64]
            })
        };
        out.complete.push(done.len());
        out.rmse.push(mean(&|d| d.0));
        out.torque_rate.push(mean(&|d| d.1));
    }
    out
}
