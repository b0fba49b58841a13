//! What the patient study crosses (grades, efforts, subjects) and what one
//! cell of it holds: each controller's outcome for one subject.

use crate::metrics::{PatientFigures, PersonFigures};
use crate::runtime::RunResult;
use crate::scenario::ControllerName;
use crate::study::cohort::Trial;
use serde::Serialize;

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
    pub(super) fn of(run: &RunResult, cycles: f64) -> Self {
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
