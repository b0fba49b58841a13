//! `testbed study patients`: the study the paper left as future work. The
//! fixed observer bandwidth, the adaptive law (`tsc-ladrc-aan`) and TSC
//! on a virtual patient cohort, across spasticity grades × effort levels,
//! paired over the same subjects: who does the work, how well the leg
//! tracks, and what the straps feel.

mod output;
mod summary;

use rayon::prelude::*;
use serde::Serialize;

use super::cohort::{draw, trial_scenario, Trial};
use crate::error::Error;
use crate::metrics::{PatientFigures, PersonFigures};
use crate::model::ExoModel;
use crate::runtime::{OperatorStop, RunResult};
use crate::scenario::{ControllerName, PatientSpec, Scenario};
use crate::setup::run_scenario;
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

/// The tracking bounds of the paper's headline, `[hip, knee]`, rad.
pub const BOUNDS: [f64; 2] = [0.02, 0.04];

/// The smallest drop in assistance (robot / (robot + patient) positive
/// work) that counts as lowering it: one percentage point. A smaller
/// difference can be significant over many pairs and still be no change a
/// therapist or a patient would notice.
pub const MIN_ASSISTANCE_DROP: f64 = 0.01;

/// What the study crosses.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grid {
    /// Patient presets (`[patient] preset`).
    pub grades: Vec<String>,
    /// Effort levels (`[patient.effort] level`).
    pub efforts: Vec<f64>,
    /// Subjects drawn from `[cohort]`, one trial each.
    pub subjects: usize,
    /// The controllers, each on every subject: the first is the fixed
    /// bandwidth, the second the adaptive law (the claims compare them).
    pub controllers: Vec<ControllerName>,
}

impl Grid {
    /// Every grade, efforts 0, 0.3 and 0.6, 6 subjects, TSC-LADRC (ωo = 60),
    /// TSC-LADRC-AAN and TSC.
    pub fn full() -> Self {
        Self {
            grades: crate::scenario::PATIENT_PRESETS.map(String::from).to_vec(),
            efforts: vec![0.0, 0.3, 0.6],
            subjects: 6,
            controllers: vec![
                ControllerName::TSC_LADRC,
                ControllerName::TSC_LADRC_AAN,
                ControllerName::TSC,
            ],
        }
    }
}

/// One run's figures.
#[derive(Debug, Clone, Serialize)]
pub struct PatientOutcome {
    /// It went through without a stop.
    pub complete: bool,
    /// RMSE `[hip, knee]`, rad.
    pub rmse: [f64; 2],
    /// max |e| after the settling window `[hip, knee]`, rad.
    pub max_abs_error: [f64; 2],
    /// The robot's positive work per gait cycle, J.
    pub robot_work: f64,
    /// The patient's positive work per gait cycle, J.
    pub patient_work: f64,
    /// robot / (robot + patient) positive work.
    pub assistance: f64,
    /// RMS interaction torque `[hip, knee]`, N·m.
    pub rms_interaction: [f64; 2],
    /// The robot's positive work into the person per gait cycle, J
    /// ([`PersonFigures`]).
    pub strap_work: f64,
    /// The person's voluntary positive work per cycle, J.
    pub voluntary_work: f64,
    /// Of the first whole cycle clear of the effort's ramps (`clear`), J.
    pub voluntary_work_first: f64,
    /// Of the last one clear of them, J.
    pub voluntary_work_last: f64,
    /// strap / (strap + voluntary) positive work: 1 at effort 0.
    pub person_assistance: f64,
    /// The effort level over the last whole cycle clear of the ramps
    /// (slacking moves it).
    pub effort_level_last: f64,
    /// The trajectory's whole gait cycles (0 where there are no person's
    /// figures).
    pub whole_cycles: usize,
    /// Why it stopped (empty when complete).
    pub stop: String,
}

impl PatientOutcome {
    /// Of `run`, `cycles` gait cycles long: a stopped run's figures are
    /// NaN.
    fn of(run: &RunResult, cycles: f64) -> Self {
        let m = run.metrics.as_ref();
        let p = m.and_then(|m| PatientFigures::of(m, &run.trace));
        let person = m
            .and(run.trace.cycle_samples())
            .and_then(|n| PersonFigures::of(&run.trace, n));
        let nan = f64::NAN;
        let of_person =
            |f: &dyn Fn(&PersonFigures) -> Option<f64>| person.as_ref().and_then(f).unwrap_or(nan);
        Self {
            complete: run.stop.is_none(),
            rmse: m.map_or([nan; 2], |m| [m.joints[0].rmse, m.joints[1].rmse]),
            max_abs_error: m.map_or([nan; 2], |m| {
                [
                    m.joints[0].max_abs_error_settled,
                    m.joints[1].max_abs_error_settled,
                ]
            }),
            robot_work: p.map_or(nan, |p| p.robot_positive_work / cycles),
            patient_work: p.map_or(nan, |p| p.patient_positive_work / cycles),
            assistance: p.map_or(nan, |p| p.assistance),
            rms_interaction: p.map_or([nan; 2], |p| p.rms_interaction_torque),
            strap_work: of_person(&|p| Some(p.strap_positive_work)),
            voluntary_work: of_person(&|p| Some(p.voluntary_positive_work)),
            voluntary_work_first: of_person(&|p| {
                clear(p, false).map(|c| c.voluntary_positive_work)
            }),
            voluntary_work_last: of_person(&|p| clear(p, true).map(|c| c.voluntary_positive_work)),
            person_assistance: of_person(&|p| Some(p.assistance)),
            effort_level_last: of_person(&|p| clear(p, true).map(|c| c.effort_level)),
            whole_cycles: person.as_ref().map_or(0, |p| p.cycles.len()),
            stop: run.stop.as_ref().map_or(String::new(), |s| s.to_string()),
        }
    }
}

/// The first (`last` false) or the last whole gait cycle clear of the
/// effort's ramps in and out (`plant::patient::EFFORT_RAMP`, 0.5 s): the
/// second and the one before last when there are 3 or more (with 3, both
/// the middle one), else the first and the last.
fn clear(p: &PersonFigures, last: bool) -> Option<&crate::metrics::CycleFigures> {
    let n = p.cycles.len();
    match (n >= 3, last) {
        (true, false) => p.cycles.get(1),
        (true, true) => p.cycles.get(n - 2),
        (false, false) => p.cycles.first(),
        (false, true) => p.cycles.last(),
    }
}

/// One subject at one grade and effort: every controller's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// The grade.
    pub grade: String,
    /// The effort level asked (each trial draws around it).
    pub effort: f64,
    /// What was drawn.
    pub trial: Trial,
    /// Per controller, in the grid's order.
    pub outcomes: Vec<PatientOutcome>,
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
