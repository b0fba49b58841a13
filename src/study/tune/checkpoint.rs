//! A tune's checkpoint: each controller's search (its space, CMA-ES state
//! and evaluations) and what fixes the objective, checked when resumed;
//! the seeds and the scenario's fingerprint.

use serde::{Deserialize, Serialize};

use super::cmaes::Cmaes;
use super::space::Space;
use super::weights::Weights;
use crate::scenario::Scenario;

/// One evaluation: a set of gains on the training subjects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// From 0 (the shipped gains) to budget − 1.
    pub index: usize,
    /// The CMA-ES generation it was drawn in (`None`: the shipped gains).
    pub generation: Option<u64>,
    /// The gains, in the space's order.
    pub gains: Vec<f64>,
    /// Its cost: the worst over the training subjects.
    pub cost: f64,
    /// Each training subject's cost.
    pub costs: Vec<f64>,
    /// Training runs that stopped.
    pub stopped: usize,
}

/// One controller's search from one optimiser seed, as the checkpoint
/// keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Search {
    /// The space.
    pub space: Space,
    /// Which of the controller's optimiser seeds (0 to `seeds` − 1; its
    /// strategy's seed is [`search_seed`]).
    #[serde(default)]
    pub restart: usize,
    /// The scenario's gains, where the search starts.
    pub shipped: Vec<f64>,
    /// The strategy (in the unit cube).
    pub es: Cmaes,
    /// Every evaluation so far, in order.
    pub evaluations: Vec<Evaluation>,
}

impl Search {
    /// The best evaluation so far (the earliest of equals).
    pub fn best(&self) -> Option<&Evaluation> {
        self.evaluations
            .iter()
            .fold(None, |b: Option<&Evaluation>, e| match b {
                Some(b) if b.cost <= e.cost => Some(b),
                _ => Some(e),
            })
    }
}

/// The initial step size of every search, in the unit cube: a fifth of
/// each bound's width (of its log for log-scaled tunables).
pub const SIGMA0: f64 = 0.2;

/// The whole state of a tune between generations: `checkpoint.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The scenario's name.
    pub scenario: String,
    /// A fingerprint of the resolved scenario: a resume must be of the same.
    pub fingerprint: String,
    /// Evaluations per controller.
    pub budget: usize,
    /// The seed of every draw.
    pub seed: u64,
    /// Optimiser seeds per controller: independent searches, each of
    /// `budget` evaluations (1 in a checkpoint from before `--seeds`).
    #[serde(default = "one_seed")]
    pub seeds: usize,
    /// The objective.
    pub weights: Weights,
    /// Training and held-out subjects.
    pub split: [usize; 2],
    /// `seeds` searches per controller, in the order given (a
    /// controller's seeds together, by `restart`).
    pub searches: Vec<Search>,
    /// Seconds spent so far (over every session of this tune).
    pub seconds: f64,
    /// The objective the costs were computed with ([`OBJECTIVE_VERSION`];
    /// empty in a checkpoint of the earlier objective, the mean over the
    /// subjects): a resume must be of the same.
    #[serde(default)]
    pub objective: String,
}

/// The objective's version a checkpoint records: the worst training
/// subject's cost.
pub const OBJECTIVE_VERSION: &str = "worst-subject-torque-rate";

/// The most training plus held-out subjects a tune draws.
pub const MAX_SUBJECTS: usize = 1000;

/// Optimiser seeds per controller by default: five independent CMA-ES
/// searches, the best on the training subjects kept (issue 44: one seed's
/// result is a draw of the optimiser; five show its spread).
pub const DEFAULT_SEEDS: usize = 5;

/// The most optimiser seeds a tune runs per controller.
pub const MAX_SEEDS: usize = 100;

fn one_seed() -> usize {
    1
}

/// The strategy's seed of controller `controller`'s search `restart`
/// under the tune's `seed`: restart 0's is the seed a tune of one search
/// had before `--seeds`.
pub fn search_seed(seed: u64, controller: usize, restart: usize) -> u64 {
    seed.wrapping_add((controller as u64).wrapping_mul(0xA076_1D64_78BD_642F))
        .wrapping_add((restart as u64).wrapping_mul(0xE703_7ED1_A0B4_28DB))
}

impl Checkpoint {
    /// Checks the whole checkpoint before anything uses it: the split
    /// (each at least 1, together at most [`MAX_SUBJECTS`]), the budget,
    /// finite weights and seconds, and each search's sizes (the shipped
    /// gains, the strategy's mean, paths and n × n covariance, every
    /// evaluation's gains and costs of its space's dimension n and the
    /// split) and values (finite; σ > 0; the covariance symmetric
    /// positive definite; at most `budget` evaluations, numbered in
    /// order). `Err` names the field and what is wrong.
    pub fn check(&self) -> Result<(), (String, String)> {
        let bad = |field: &str, m: String| Err((field.to_string(), m));
        let [train, test] = self.split;
        if train == 0 || test == 0 || train.checked_add(test).is_none_or(|n| n > MAX_SUBJECTS) {
            return bad(
                "split",
                format!("{train}/{test}: two counts from 1, at most {MAX_SUBJECTS} together"),
            );
        }
        if self.budget == 0 || self.budget > 100_000 {
            return bad("budget", format!("{}: from 1 to 100000", self.budget));
        }
        let w = &self.weights;
        if ![w.hip, w.knee, w.energy, w.torque_rate]
            .iter()
            .all(|x| x.is_finite() && *x >= 0.0)
        {
            return bad("weights", "finite and not negative".into());
        }
        if !(self.seconds.is_finite() && self.seconds >= 0.0) {
            return bad("seconds", format!("{}: finite, not negative", self.seconds));
        }
        if self.searches.is_empty() {
            return bad("searches", "none".into());
        }
        if self.seeds == 0
            || self.seeds > MAX_SEEDS
            || !self.searches.len().is_multiple_of(self.seeds)
        {
            return bad(
                "seeds",
                format!(
                    "{}: from 1 to {MAX_SEEDS}, dividing the {} searches",
                    self.seeds,
                    self.searches.len()
                ),
            );
        }
        for (i, s) in self.searches.iter().enumerate() {
            let first = &self.searches[i - i % self.seeds];
            if s.restart != i % self.seeds || s.space != first.space {
                return bad(
                    &format!("searches[{i}].restart"),
                    format!(
                        "{} of {}: each controller's {} seeds together, in order",
                        s.restart, s.space.controller, self.seeds
                    ),
                );
            }
        }
        if self.objective != OBJECTIVE_VERSION {
            return bad(
                "objective",
                format!(
                    "{:?}: a tune of another objective (the earlier one took the mean over the subjects as the training cost; this one takes the worst subject's, {OBJECTIVE_VERSION:?}): start a new tune",
                    self.objective
                ),
            );
        }
        for (i, s) in self.searches.iter().enumerate() {
            s.check(self.budget, train)
                .map_err(|(f, m)| (format!("searches[{i}].{f}"), m))?;
        }
        Ok(())
    }
}

impl Search {
    /// [`Checkpoint::check`] of one search, `train` training subjects.
    fn check(&self, budget: usize, train: usize) -> Result<(), (String, String)> {
        let n = self.space.dims.len();
        let bad = |field: &str, m: String| Err((field.to_string(), m));
        let sized = |field: &str, v: &[f64], len: usize| -> Result<(), (String, String)> {
            if v.len() != len {
                return bad(field, format!("{} entries, not {len}", v.len()));
            }
            if !v.iter().all(|x| x.is_finite()) {
                return bad(field, "an entry that is not finite".into());
            }
            Ok(())
        };
        if n == 0 {
            return bad("space.dims", "none".into());
        }
        for d in &self.space.dims {
            if !(d.lo.is_finite() && d.hi.is_finite() && d.lo < d.hi) {
                return bad(
                    "space.dims",
                    format!("{}: bounds {} to {}", d.label(), d.lo, d.hi),
                );
            }
        }
        sized("shipped", &self.shipped, n)?;
        let es = &self.es;
        sized("es.mean", &es.mean, n)?;
        sized("es.cov", &es.cov, n * n)?;
        sized("es.pc", &es.pc, n)?;
        sized("es.ps", &es.ps, n)?;
        if !(es.sigma.is_finite() && es.sigma > 0.0) {
            return bad("es.sigma", format!("{}: finite and above 0", es.sigma));
        }
        let c = nalgebra::DMatrix::from_row_slice(n, n, &es.cov);
        if (&c - c.transpose()).amax() > 1e-9 * c.amax().max(1.0) || c.cholesky().is_none() {
            return bad("es.cov", "not symmetric positive definite".into());
        }
        if self.evaluations.len() > budget {
            return bad(
                "evaluations",
                format!("{} of a budget of {budget}", self.evaluations.len()),
            );
        }
        for (k, e) in self.evaluations.iter().enumerate() {
            let field = format!("evaluations[{k}]");
            if e.index != k {
                return bad(&field, format!("index {}, not {k}", e.index));
            }
            sized(&format!("{field}.gains"), &e.gains, n)?;
            if e.costs.len() != train || e.cost.is_nan() || e.stopped > train {
                return bad(
                    &field,
                    format!("costs of {} subjects, not {train}", e.costs.len()),
                );
            }
        }
        Ok(())
    }
}

/// FNV-1a of the resolved scenario's JSON with the `[controller.NAME]`
/// tables of the `tuned` controllers only: equal for the same scenario and
/// the same starting gains, whatever other controllers are registered
/// (each fills a table of its own in a resolved scenario).
pub fn fingerprint(sc: &Scenario, tuned: &[&str]) -> String {
    let mut sc = sc.clone();
    sc.controller
        .retain(|name, _| tuned.contains(&name.as_str()));
    let text = serde_json::to_string(&sc).unwrap_or_default();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}
