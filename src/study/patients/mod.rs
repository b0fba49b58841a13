//! `testbed study patients`: the study the paper left as future work. The
//! fixed observer bandwidth, the adaptive law (`tsc-ladrc-aan`) and TSC
//! on a virtual patient cohort, across spasticity grades × effort levels,
//! paired over the same subjects: who does the work, how well the leg
//! tracks, and what the straps feel.

mod grid;
mod output;
mod summary;

use rayon::prelude::*;

use super::cohort::{draw, trial_scenario};
use crate::error::Error;
use crate::model::ExoModel;
use crate::runtime::OperatorStop;
use crate::scenario::{PatientSpec, Scenario};
use crate::setup::run_scenario;
pub use grid::{Cell, Grid, PatientOutcome, BOUNDS, MIN_ASSISTANCE_DROP};
pub use output::{assistance_png, claim_lines, csv, person_lines, table};
pub use summary::{summarize, GradeClaim, PatientStudy, PersonClaim, Row};

/// `scenarios/study-patients.toml`, embedded: the study's default.
pub const EMBEDDED: &str = include_str!("../../../scenarios/study-patients.toml");

/// [`EMBEDDED`], parsed.
pub fn embedded_scenario() -> Result<Scenario, crate::scenario::ScenarioError> {
    Scenario::from_toml(
        EMBEDDED,
        "embedded:scenarios/study-patients.toml",
        None,
        "study-patients",
    )
}

/// The base scenario at `grade` and `effort`: the preset over the base's
/// `[patient]` (its effort's delay, fatigue and variability, and its
/// spasm, kept).
pub fn graded(base: &Scenario, grade: &str, effort: f64) -> Result<Scenario, Error> {
    let mut p = PatientSpec::regraded(grade, base.patient.as_ref())
        .map_err(|e| Error::Usage(format!("--grades {grade}: {e}")))?;
    p.effort.level = effort;
    let mut sc = base.clone();
    sc.patient = Some(p);
    Ok(sc)
}

/// Runs the grid on `jobs` threads until the operator stops it: the cells
/// that finished (grade, effort, subject order) and how many never began.
pub fn run_until(
    base: &Scenario,
    model: &ExoModel,
    grid: &Grid,
    jobs: usize,
    operator: &OperatorStop,
) -> Result<(Vec<Cell>, usize), Error> {
    let trials = draw(&base.cohort, grid.subjects, 1);
    let mut jobs_list = Vec::new();
    for g in &grid.grades {
        for &e in &grid.efforts {
            let sc = graded(base, g, e)?;
            for t in &trials {
                jobs_list.push((g.clone(), e, trial_scenario(&sc, t), *t));
            }
        }
    }
    let (_, reference) = base.load_reference(None)?;
    let cycle = base.reference.period * base.reference.time_scale;
    let pool = super::pool(jobs)?;
    let progress = super::progress::Progress::new(
        "study",
        "subject × grade runs",
        jobs_list.len(),
        grid.controllers.len(),
    );
    let out: Vec<Result<Result<Cell, ()>, Error>> = pool.install(|| {
        jobs_list
            .into_par_iter()
            .map(|(grade, effort, sc, trial)| {
                if operator.request().is_some() {
                    return Ok(Err(()));
                }
                let runs = run_scenario(&sc, model, &reference, &grid.controllers)?;
                let h = sc.time.sample_time;
                let cycles = runs.first().map_or(1.0, |r| {
                    (r.trace.planned_window as f64 * h / cycle).max(1e-9)
                });

                progress
                    .finished(|| format!("{grade}, effort {effort}, subject {}", trial.subject));
                Ok(Ok(Cell {
                    outcomes: runs.iter().map(|r| PatientOutcome::of(r, cycles)).collect(),
                    grade,
                    effort,
                    trial,
                }))
            })
            .collect()
    });
    let (done, not_run) = super::finished_and_not_run(out)?;
    Ok((done, not_run.len()))
}
