//! `testbed tune`: every controller tuned by the same optimiser (CMA-ES,
//! [`cmaes`]) on the same budget of evaluations and the same training
//! subjects of the virtual cohort, then scored on held-out subjects it
//! never saw, beside its shipped gains on both.
//!
//! One *evaluation* is one set of gains run on every training subject
//! (one 30 s run each on the scenario's plant); its cost is the mean of
//! the runs' costs ([`Weights::cost`]). The budget counts evaluations per
//! controller, the shipped gains' included (evaluation 0).

mod checkpoint;
pub mod cmaes;
pub mod output;
pub mod robust;
mod score;
mod setup;
pub mod space;
mod weights;

use crate::runtime::OperatorStop;

pub use crate::error::TuneError;
pub use checkpoint::{
    fingerprint, search_seed, Checkpoint, Evaluation, Search, DEFAULT_SEEDS, MAX_SEEDS,
    MAX_SUBJECTS, OBJECTIVE_VERSION, SIGMA0,
};
pub use cmaes::Cmaes;
pub use score::{score, Scored, SeedBest, Tuned};
pub use setup::Setup;
pub use space::{BoundArg, Space};
pub use weights::{torque_rate, Weights, COST_ERROR};

/// A new tune's checkpoint: each controller's space and shipped gains,
/// nothing evaluated.
pub fn start(
    setup: &Setup,
    spaces: Vec<Space>,
    (budget, seeds): (usize, usize),
    seed: u64,
    weights: Weights,
) -> Result<Checkpoint, TuneError> {
    let mut searches = Vec::with_capacity(spaces.len() * seeds);
    let tuned: Vec<&str> = spaces.iter().map(|s| s.controller.as_str()).collect();
    let fingerprint = fingerprint(setup.base, &tuned);
    for (i, space) in spaces.into_iter().enumerate() {
        let table = setup
            .base
            .controller
            .get(&space.controller)
            .cloned()
            .unwrap_or_default();
        let shipped = space.current(&table)?;
        for restart in 0..seeds {
            let es = Cmaes::new(
                space.unit_of_gains(&shipped),
                SIGMA0,
                search_seed(seed, i, restart),
            );
            searches.push(Search {
                space: space.clone(),
                restart,
                shipped: shipped.clone(),
                es,
                evaluations: Vec::new(),
            });
        }
    }
    Ok(Checkpoint {
        scenario: setup.base.name.clone(),
        fingerprint,
        budget,
        seed,
        seeds,
        weights,
        split: [setup.train.len(), setup.test.len()],
        searches,
        seconds: 0.0,
        objective: OBJECTIVE_VERSION.into(),
    })
}

/// Runs `cp` to its budget, generation by generation: `on_generation` is
/// called with the checkpoint after each (to write it). Stops between
/// generations once `operator` has a request; returns whether the budget
/// was spent.
pub fn run(
    setup: &Setup,
    cp: &mut Checkpoint,
    operator: &OperatorStop,
    mut on_generation: impl FnMut(&Checkpoint) -> Result<(), crate::error::Error>,
) -> Result<bool, crate::error::Error> {
    let pool = super::pool(setup.jobs)?;
    // A generation cut short by a smaller budget was run, never told: a
    // larger budget runs it whole, as a tune straight through would.
    for s in &mut cp.searches {
        let g = s.es.generation;
        s.evaluations.retain(|e| e.generation.is_none_or(|x| x < g));
    }
    let left: usize = cp
        .searches
        .iter()
        .map(|s| cp.budget - s.evaluations.len().min(cp.budget))
        .sum();
    let progress = super::progress::Progress::new(
        "tune",
        "evaluations",
        left,
        // No command counts a tune's runs overall.
        1,
    );
    let weights = cp.weights;
    let budget = cp.budget;
    for i in 0..cp.searches.len() {
        loop {
            if operator.request().is_some() {
                return Ok(false);
            }
            let clock = std::time::Instant::now();
            let search = &mut cp.searches[i];
            let done = search.evaluations.len();
            if done >= budget {
                break;
            }
            // The shipped gains first; then whole generations, the last
            // one cut to the budget (its candidates run, not told).
            let (candidates, generation, unit) = if done == 0 {
                (vec![search.shipped.clone()], None, None)
            } else {
                let unit = search.es.ask();
                let r = (budget - done).min(unit.len());
                let gains: Vec<Vec<f64>> = unit[..r]
                    .iter()
                    .map(|u| search.space.gains_of_unit(u))
                    .collect();
                let whole = r == unit.len();
                (gains, Some(search.es.generation), whole.then_some(unit))
            };
            let scored =
                pool.install(|| setup.evaluate(&search.space, &candidates, &weights, &progress));
            if let Some(unit) = unit {
                // Candidates outside the cube were run clamped; the
                // distance outside is added to their cost, so the
                // strategy learns the bounds (Hansen 2016, B.3).
                let fs: Vec<f64> = unit
                    .iter()
                    .zip(&scored)
                    .map(|(u, s)| {
                        s.0 + 1e3
                            * u.iter()
                                .map(|x| (x - x.clamp(0.0, 1.0)).powi(2))
                                .sum::<f64>()
                    })
                    .collect();
                search.es.tell(&unit, &fs);
            }
            for (k, (gains, (cost, costs, stopped))) in
                candidates.into_iter().zip(scored).enumerate()
            {
                search.evaluations.push(Evaluation {
                    index: done + k,
                    generation,
                    gains,
                    cost,
                    costs,
                    stopped,
                });
            }
            cp.seconds += clock.elapsed().as_secs_f64();
            // A checkpoint that cannot be written ends the tune at once.
            on_generation(cp)?;
        }
    }
    Ok(true)
}
