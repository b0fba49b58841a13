//! The study summarised: each controller's row per grade and effort, and
//! the claims per grade and per person, with their paired tests.

use serde::Serialize;

use super::grid::{Cell, Grid, PatientOutcome, BOUNDS, MIN_ASSISTANCE_DROP};
use crate::study::stats::{mean_se, paired_t, MeanSe, PairedT};

/// One controller at one grade and effort, over the subjects.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The grade.
    pub grade: String,
    /// The effort level.
    pub effort: f64,
    /// The controller.
    pub controller: String,
    /// Runs that stopped, of `subjects`.
    pub stops: usize,
    /// Subjects.
    pub subjects: usize,
    /// RMSE hip, knee (complete runs), rad.
    pub rmse: [MeanSe; 2],
    /// The largest settled max |e| of any complete run `[hip, knee]`, rad.
    pub worst_max_abs_error: [f64; 2],
    /// The robot's positive work per cycle, J.
    pub robot_work: MeanSe,
    /// The patient's, J.
    pub patient_work: MeanSe,
    /// robot / (robot + patient).
    pub assistance: MeanSe,
    /// RMS interaction torque hip, knee, N·m.
    pub rms_interaction: [MeanSe; 2],
    /// The robot's positive work into the person per cycle, J.
    pub strap_work: MeanSe,
    /// The person's voluntary positive work in the first and the last
    /// whole cycle, J.
    pub voluntary_work: [MeanSe; 2],
    /// strap / (strap + voluntary) positive work.
    pub person_assistance: MeanSe,
}

/// The adaptive law against the fixed bandwidth at one grade (every effort
/// pooled, paired per subject and effort).
#[derive(Debug, Clone, Serialize)]
pub struct GradeClaim {
    /// The grade.
    pub grade: String,
    /// Mean assistance over the subjects, fixed and adaptive.
    pub assistance: [f64; 2],
    /// Paired t-test of adaptive − fixed assistance over the subjects
    /// (each subject's mean over the efforts); `None` with fewer than 2.
    pub test: Option<PairedT>,
    /// The adaptive law's worst settled max |e| `[hip, knee]`, rad.
    pub worst_max_abs_error: [f64; 2],
    /// Adaptive runs that stopped.
    pub stops: usize,
    /// Assistance lower by at least [`MIN_ASSISTANCE_DROP`] with p < 0.05,
    /// tracking within [`BOUNDS`], no stop.
    pub holds: bool,
}

/// Who does the work at one grade by the person's own measures
/// ([`PersonFigures`](crate::metrics::PersonFigures)): the assistance at effort 0, and whether the
/// person's voluntary work decays from the first whole gait cycle to the
/// last (slacking) under the fixed bandwidth and under the adaptive law.
/// Efforts above 0 pooled, each subject the mean over them, paired over
/// the subjects.
#[derive(Debug, Clone, Serialize)]
pub struct PersonClaim {
    /// The grade.
    pub grade: String,
    /// The person's assistance at effort 0, the smallest and the largest
    /// over every controller's complete runs (NaN without effort 0).
    pub effort0_assistance: [f64; 2],
    /// Voluntary positive work in the first and the last whole cycle, J,
    /// the mean over the subjects: the fixed bandwidth's, then the
    /// adaptive law's.
    pub voluntary_work: [[f64; 2]; 2],
    /// The fixed bandwidth's last − first cycle (slacking: below 0);
    /// `None` with fewer than 4 whole cycles (the two are one).
    pub slacking: Option<PairedT>,
    /// The adaptive law's last − first cycle.
    pub adaptive_slacking: Option<PairedT>,
    /// Adaptive − fixed at the last cycle: the adaptive law keeps the
    /// person's work up where this is above 0.
    pub kept_up: Option<PairedT>,
}

/// The study's table rows and its claims.
#[derive(Debug, Clone, Serialize)]
pub struct PatientStudy {
    /// What was crossed.
    pub grid: Grid,
    /// Per grade, effort and controller.
    pub rows: Vec<Row>,
    /// Per grade (needs the grid's first two controllers).
    pub claims: Vec<GradeClaim>,
    /// Per grade, by the person's measures (needs the grid's first two
    /// controllers).
    pub person: Vec<PersonClaim>,
}

/// The person's claim at grade `g` (see [`PersonClaim`]).
fn person_claim(g: &str, cells: &[Cell]) -> PersonClaim {
    let these: Vec<&Cell> = cells.iter().filter(|c| c.grade == g).collect();
    let effort0: Vec<f64> = these
        .iter()
        .filter(|c| c.effort == 0.0)
        .flat_map(|c| c.outcomes.iter().filter(|o| o.complete))
        .map(|o| o.person_assistance)
        .collect();
    let range = [
        effort0.iter().copied().fold(f64::NAN, f64::min),
        effort0.iter().copied().fold(f64::NAN, f64::max),
    ];
    let subjects = subjects_of(&these);
    // Per subject: [controller][first, last], the mean over its efforts
    // above 0 (a subject with a missing figure left out).
    let per_subject: Vec<[[f64; 2]; 2]> = subjects
        .iter()
        .filter_map(|s| {
            let mine: Vec<&&Cell> = these
                .iter()
                .filter(|c| c.trial.subject == *s && c.effort > 0.0)
                .collect();
            let n = mine.len() as f64;
            let mean = |ci: usize, last: bool| {
                mine.iter()
                    .map(|c| {
                        let o = &c.outcomes[ci];
                        if last {
                            o.voluntary_work_last
                        } else {
                            o.voluntary_work_first
                        }
                    })
                    .sum::<f64>()
                    / n
            };
            let w = [0, 1].map(|ci| [mean(ci, false), mean(ci, true)]);
            (n > 0.0 && w.iter().flatten().all(|x| x.is_finite())).then_some(w)
        })
        .collect();
    let col = |ci: usize, k: usize| -> Vec<f64> { per_subject.iter().map(|w| w[ci][k]).collect() };
    let avg = |v: Vec<f64>| mean_se(&v).mean;
    // With fewer than 4 whole cycles the two compared are one (`clear`):
    // no change to test.
    let apart = these
        .iter()
        .flat_map(|c| c.outcomes.iter().filter(|o| o.complete))
        .all(|o| o.whole_cycles >= 4);
    let over_cycles = |ci: usize| apart.then(|| paired_t(&col(ci, 1), &col(ci, 0))).flatten();
    PersonClaim {
        grade: g.to_string(),
        effort0_assistance: range,
        voluntary_work: [0, 1].map(|ci| [avg(col(ci, 0)), avg(col(ci, 1))]),
        slacking: over_cycles(0),
        adaptive_slacking: over_cycles(1),
        kept_up: paired_t(&col(1, 1), &col(0, 1)),
    }
}

fn finite(x: impl Iterator<Item = f64>) -> Vec<f64> {
    x.filter(|v| v.is_finite()).collect()
}

/// The rows and claims of `cells`.
pub fn summarize(grid: &Grid, cells: &[Cell]) -> PatientStudy {
    let mut rows = Vec::new();
    for g in &grid.grades {
        for &e in &grid.efforts {
            let these: Vec<&Cell> = cells
                .iter()
                .filter(|c| &c.grade == g && c.effort == e)
                .collect();
            for (ci, c) in grid.controllers.iter().enumerate() {
                let o: Vec<&PatientOutcome> = these.iter().map(|c| &c.outcomes[ci]).collect();
                let col =
                    |f: &dyn Fn(&PatientOutcome) -> f64| mean_se(&finite(o.iter().map(|x| f(x))));
                let worst = |j: usize| {
                    o.iter()
                        .filter(|x| x.complete)
                        .map(|x| x.max_abs_error[j])
                        .fold(f64::NAN, f64::max)
                };
                rows.push(Row {
                    grade: g.clone(),
                    effort: e,
                    controller: c.to_string(),
                    stops: o.iter().filter(|x| !x.complete).count(),
                    subjects: o.len(),
                    rmse: [col(&|x| x.rmse[0]), col(&|x| x.rmse[1])],
                    worst_max_abs_error: [worst(0), worst(1)],
                    robot_work: col(&|x| x.robot_work),
                    patient_work: col(&|x| x.patient_work),
                    assistance: col(&|x| x.assistance),
                    rms_interaction: [
                        col(&|x| x.rms_interaction[0]),
                        col(&|x| x.rms_interaction[1]),
                    ],
                    strap_work: col(&|x| x.strap_work),
                    voluntary_work: [
                        col(&|x| x.voluntary_work_first),
                        col(&|x| x.voluntary_work_last),
                    ],
                    person_assistance: col(&|x| x.person_assistance),
                });
            }
        }
    }
    // Both sets of claims compare the grid's first two controllers.
    let (claims, person) = if grid.controllers.len() >= 2 {
        let adaptive = grid.controllers[1].to_string();
        let rows_of = |g: &String| -> Vec<&Row> {
            rows.iter()
                .filter(|r| &r.grade == g && r.controller == adaptive)
                .collect()
        };
        (
            grid.grades
                .iter()
                .map(|g| grade_claim(g, cells, &rows_of(g)))
                .collect(),
            grid.grades.iter().map(|g| person_claim(g, cells)).collect(),
        )
    } else {
        (Vec::new(), Vec::new())
    };
    PatientStudy {
        grid: grid.clone(),
        rows,
        claims,
        person,
    }
}

/// The subjects of `cells`, each once, in order.
fn subjects_of(cells: &[&Cell]) -> Vec<usize> {
    let mut subjects: Vec<usize> = cells.iter().map(|c| c.trial.subject).collect();
    subjects.sort_unstable();
    subjects.dedup();
    subjects
}

/// The claim at grade `g` (`adaptive_rows`: the adaptive law's rows at
/// it): controllers 0 (fixed) and 1 (adaptive), paired
/// over the subjects, each subject's assistance the mean over its effort
/// levels (a subject's cells are not independent of one another).
fn grade_claim(g: &str, cells: &[Cell], adaptive_rows: &[&Row]) -> GradeClaim {
    let these: Vec<&Cell> = cells.iter().filter(|c| c.grade == g).collect();
    let subjects = subjects_of(&these);
    let (fixed, adaptive): (Vec<f64>, Vec<f64>) = subjects
        .iter()
        .filter_map(|s| {
            let pairs: Vec<(f64, f64)> = these
                .iter()
                .filter(|c| c.trial.subject == *s)
                .map(|c| (c.outcomes[0].assistance, c.outcomes[1].assistance))
                .collect();
            let n = pairs.len() as f64;
            let ok = pairs.iter().all(|(a, b)| a.is_finite() && b.is_finite());
            (ok && n > 0.0).then(|| {
                let (a, b) = pairs
                    .iter()
                    .fold((0.0, 0.0), |(x, y), (a, b)| (x + a, y + b));
                (a / n, b / n)
            })
        })
        .unzip();
    let test = paired_t(&adaptive, &fixed);
    // The adaptive law's stops and worst max |e|, from its rows.
    let stops = adaptive_rows.iter().map(|r| r.stops).sum();
    let worst = [0, 1].map(|j| {
        adaptive_rows
            .iter()
            .map(|r| r.worst_max_abs_error[j])
            .fold(f64::NAN, f64::max)
    });
    let lower = test.is_some_and(|t| t.mean_difference <= -MIN_ASSISTANCE_DROP && t.p < 0.05);
    let within = worst[0] <= BOUNDS[0] && worst[1] <= BOUNDS[1];
    GradeClaim {
        grade: g.to_string(),
        assistance: [mean_se(&fixed).mean, mean_se(&adaptive).mean],
        test,
        worst_max_abs_error: worst,
        stops,
        holds: lower && within && stops == 0,
    }
}
