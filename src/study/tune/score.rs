//! The tuned gains scored beside the shipped ones on the held-out
//! subjects, with the paired t-tests and the failures that say a tune
//! did not generalise.

use rayon::prelude::*;
use serde::Serialize;

use super::checkpoint::{search_seed, Checkpoint, Evaluation, Search};
use super::robust;
use super::setup::Setup;
use super::weights::{Weights, COST_ERROR};
use crate::runtime::RunResult;
use crate::study::stats::{paired_t, PairedT};

/// One set of gains scored on the held-out subjects.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scored {
    /// The gains, in the space's order.
    pub gains: Vec<f64>,
    /// Its cost on the training subjects (the evaluation's).
    pub train_cost: f64,
    /// Its mean cost on the held-out subjects.
    pub test_cost: f64,
    /// Each held-out subject's cost.
    pub test_costs: Vec<f64>,
    /// Held-out runs that stopped.
    pub test_stopped: usize,
    /// Mean RMSE hip over the held-out runs that completed, rad.
    pub test_rmse_hip: Option<f64>,
    /// Mean RMSE knee over them, rad.
    pub test_rmse_knee: Option<f64>,
    /// Mean E over them, N·m·s.
    pub test_energy: Option<f64>,
}

/// One controller's tune: the shipped and the tuned gains, both scored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tuned {
    /// The controller.
    pub controller: String,
    /// The tunables, `omega_o[0]`, … in the gains' order.
    pub tunables: Vec<String>,
    /// Their bounds `[lo, hi]`.
    pub bounds: Vec<[f64; 2]>,
    /// The scenario's gains.
    pub shipped: Scored,
    /// The best evaluation's gains.
    pub tuned: Scored,
    /// Which evaluation that was.
    pub best_evaluation: usize,
    /// Of which optimiser seed's search (its `restart`).
    pub best_seed: usize,
    /// Each optimiser seed's best on the training subjects: the spread of
    /// what one search finds (only the best of all is judged on the
    /// held-out subjects).
    pub seeds: Vec<SeedBest>,
    /// Evaluations spent, over every seed.
    pub evaluations: usize,
    /// Evaluations with a training run that stopped.
    pub failed_evaluations: usize,
    /// Paired t-test of tuned − shipped held-out costs over the subjects
    /// (negative t: the tuned gains cost less).
    pub test_t: Option<PairedT>,
    /// Why the tuned gains failed their held-out check, if they did
    /// ([`Tuned::held_out_failure`], [`Tuned::noise_failure`]); `null`
    /// when they passed.
    pub warning: Option<String>,
    /// The shipped gains over the noise sweep ([`robust::noise_sweep`]).
    pub shipped_noise: robust::NoiseSweep,
    /// The tuned gains over it.
    pub tuned_noise: robust::NoiseSweep,
}

/// One optimiser seed's search at its best on the training subjects.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedBest {
    /// The search's `restart`, 0 to `seeds` − 1.
    pub restart: usize,
    /// Its strategy's seed ([`search_seed`]).
    pub seed: u64,
    /// Its best evaluation.
    pub best_evaluation: usize,
    /// That evaluation's training cost.
    pub train_cost: f64,
    /// Its gains, in the space's order.
    pub gains: Vec<f64>,
}

impl Tuned {
    /// The tuned gains failed the held-out check: a held-out run stopped,
    /// or their held-out cost is above the shipped gains' (or not a
    /// number). What `tune` then says in its output, `tune.json` and
    /// `tuned.toml`.
    pub fn held_out_failure(shipped: &Scored, tuned: &Scored) -> Option<String> {
        let mut why = vec![];
        if tuned.test_stopped > 0 {
            why.push(format!(
                "{} of {} held-out runs stopped",
                tuned.test_stopped,
                tuned.test_costs.len()
            ));
        }
        if tuned.test_cost.is_nan() || tuned.test_cost > shipped.test_cost {
            why.push(format!(
                "the held-out cost {:.4} is above the shipped gains' {:.4}",
                tuned.test_cost, shipped.test_cost
            ));
        }
        (!why.is_empty()).then(|| {
            format!(
                "the tuned gains failed their held-out check: {}; keep the shipped gains",
                why.join(", and ")
            )
        })
    }

    /// The tuned gains stopped in the noise sweep (where the shipped ones
    /// did not stop at that noise or below): the noise at which.
    pub fn noise_failure(
        shipped: &robust::NoiseSweep,
        tuned: &robust::NoiseSweep,
    ) -> Option<String> {
        let at = tuned.first_stop()?;
        if shipped.first_stop().is_some_and(|s| s <= at) {
            return None;
        }
        Some(format!(
            "the tuned gains stop at {:.2} mrad of encoder noise (the sweep reaches {:.2} mrad, 1.5 times the cohort's largest); the shipped gains do not",
            at * 1e3,
            tuned.noise_std.last().copied().unwrap_or(0.0) * 1e3
        ))
    }
}

/// Scores the shipped gains of each controller and the best of its
/// searches over every optimiser seed (the lowest training cost, the
/// earliest seed and evaluation of equals) on the held-out subjects,
/// once.
pub fn score(setup: &Setup, cp: &Checkpoint) -> Result<Vec<Tuned>, crate::error::Error> {
    let pool = crate::study::pool(setup.jobs)?;
    let w = cp.weights;
    let per = cp.seeds.max(1);
    pool.install(|| {
        cp.searches
            .chunks(per)
            .enumerate()
            .filter_map(|(ci, group)| {
                let bests: Vec<(&Search, &Evaluation)> =
                    group.iter().filter_map(|s| Some((s, s.best()?))).collect();
                let seeds: Vec<SeedBest> = bests
                    .iter()
                    .map(|(s, b)| SeedBest {
                        restart: s.restart,
                        seed: search_seed(cp.seed, ci, s.restart),
                        best_evaluation: b.index,
                        train_cost: b.cost,
                        gains: b.gains.clone(),
                    })
                    .collect();
                // The lowest training cost, the earliest seed of equals
                // (costs are never NaN: the checkpoint's check).
                let &(s, best) = bests.iter().min_by(|a, b| a.1.cost.total_cmp(&b.1.cost))?;
                Some((group, s, best, seeds))
            })
            .map(|(group, s, best, seeds)| {
                let shipped_eval = &s.evaluations[0];
                let [shipped, tuned] =
                    [(&s.shipped, shipped_eval), (&best.gains, best)].map(|(gains, eval)| {
                        let runs: Vec<Option<RunResult>> = setup
                            .test
                            .par_iter()
                            .map(|t| setup.run(&s.space, gains, t))
                            .collect();
                        scored(gains, eval.cost, &runs, &w)
                    });
                let shipped_noise = robust::noise_sweep(setup, &s.space, &shipped.gains);
                let tuned_noise = robust::noise_sweep(setup, &s.space, &tuned.gains);
                let warning = [
                    Tuned::held_out_failure(&shipped, &tuned),
                    Tuned::noise_failure(&shipped_noise, &tuned_noise),
                ]
                .into_iter()
                .flatten()
                .reduce(|a, b| format!("{a}; {b}"));
                let all = group.iter().flat_map(|g| &g.evaluations);
                Ok(Tuned {
                    warning,
                    shipped_noise,
                    tuned_noise,
                    controller: s.space.controller.clone(),
                    tunables: s.space.dims.iter().map(|d| d.label()).collect(),
                    bounds: s.space.dims.iter().map(|d| [d.lo, d.hi]).collect(),
                    test_t: paired_t(&tuned.test_costs, &shipped.test_costs),
                    shipped,
                    tuned,
                    best_evaluation: best.index,
                    best_seed: s.restart,
                    seeds,
                    evaluations: all.clone().count(),
                    failed_evaluations: all.filter(|e| e.stopped > 0).count(),
                })
            })
            .collect()
    })
}

fn scored(gains: &[f64], train_cost: f64, runs: &[Option<RunResult>], w: &Weights) -> Scored {
    let test_costs: Vec<f64> = runs
        .iter()
        .map(|r| r.as_ref().map_or(COST_ERROR, |r| w.cost(r)))
        .collect();
    let complete: Vec<&crate::metrics::RunMetrics> = runs
        .iter()
        .flatten()
        .filter(|r| r.stop.is_none())
        .filter_map(|r| r.metrics.as_ref())
        .collect();
    let mean = |f: fn(&crate::metrics::RunMetrics) -> f64| {
        (!complete.is_empty())
            .then(|| complete.iter().map(|m| f(m)).sum::<f64>() / complete.len() as f64)
    };
    Scored {
        gains: gains.to_vec(),
        train_cost,
        test_cost: test_costs.iter().sum::<f64>() / test_costs.len().max(1) as f64,
        test_stopped: runs.len() - complete.len(),
        test_rmse_hip: mean(|m| m.joints[0].rmse),
        test_rmse_knee: mean(|m| m.joints[1].rmse),
        test_energy: mean(|m| m.energy),
        test_costs,
    }
}
