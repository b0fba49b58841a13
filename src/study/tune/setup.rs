//! What a tune runs on (the scenario, the exo, the training and held-out
//! subjects) and one set of gains run on a subject, or evaluated on all.

use rayon::prelude::*;

use super::space::Space;
use super::weights::{Weights, COST_ERROR};
use crate::model::ExoModel;
use crate::reference::GaitReference;
use crate::runtime::RunResult;
use crate::scenario::{ControllerName, PlantKind, Scenario};
use crate::setup::run_scenario;
use crate::study::cohort::{trial_scenario, Trial};

/// What a tune runs on.
pub struct Setup<'a> {
    /// The scenario (resolved: every controller's table complete).
    pub base: &'a Scenario,
    /// The exo.
    pub model: &'a ExoModel,
    /// Its reference.
    pub reference: &'a GaitReference,
    /// The training subjects.
    pub train: Vec<Trial>,
    /// The held-out subjects.
    pub test: Vec<Trial>,
    /// Threads (0: one per core).
    pub jobs: usize,
}

impl Setup<'_> {
    /// The scenario of `subject` with `name`'s table set to `gains` of
    /// `space`. On the analytic plant a subject is its encoder noise,
    /// friction and seed (that plant has no limb); on rapier also the limb
    /// strapped in.
    fn subject_scenario(&self, space: &Space, gains: &[f64], subject: &Trial) -> Scenario {
        let mut sc = trial_scenario(self.base, subject);
        if sc.plant.kind == PlantKind::Analytic {
            sc.human = self.base.human;
        }
        let table = sc
            .controller
            .get(&space.controller)
            .cloned()
            .unwrap_or_default();
        sc.controller
            .insert(space.controller.clone(), space.apply(&table, gains));
        sc
    }

    /// The run of `gains` on `subject` (`None`: it could not be built or
    /// run).
    pub(super) fn run(&self, space: &Space, gains: &[f64], subject: &Trial) -> Option<RunResult> {
        let name = ControllerName::new(&space.controller)?;
        let sc = self.subject_scenario(space, gains, subject);
        run_scenario(&sc, self.model, self.reference, std::slice::from_ref(&name))
            .ok()?
            .pop()
    }

    /// Evaluates each of `candidates` on the training subjects, all runs
    /// in parallel, results in order.
    pub(super) fn evaluate(
        &self,
        space: &Space,
        candidates: &[Vec<f64>],
        weights: &Weights,
        progress: &crate::study::progress::Progress,
    ) -> Vec<(f64, Vec<f64>, usize)> {
        let jobs: Vec<(usize, usize)> = (0..candidates.len())
            .flat_map(|c| (0..self.train.len()).map(move |s| (c, s)))
            .collect();
        let costs: Vec<(f64, bool)> = jobs
            .par_iter()
            .map(
                |&(c, s)| match self.run(space, &candidates[c], &self.train[s]) {
                    Some(r) => (weights.cost(&r), r.stop.is_some()),
                    None => (COST_ERROR, true),
                },
            )
            .collect();
        costs
            .chunks(self.train.len())
            .map(|ch| {
                progress.finished(|| space.controller.clone());
                let per: Vec<f64> = ch.iter().map(|c| c.0).collect();
                // The worst subject's: gains are as good as the subject
                // they serve worst (a mean let quiet subjects buy gains
                // that a noisy one could not hold).
                let worst = per.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                (worst, per, ch.iter().filter(|c| c.1).count())
            })
            .collect()
    }
}
