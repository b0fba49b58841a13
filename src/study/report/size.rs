//! How big a report is, the paper's simulation scenarios it runs, and one
//! of them at a size.

use crate::error::Error;
use crate::runtime::RunResult;
use crate::scenario::{PlantKind, Scenario};

/// The shipped scenarios the report runs, embedded.
pub const PAPER_SIM: [(&str, &str); 3] = [
    (
        "I",
        include_str!("../../../scenarios/paper-sim-load-I.toml"),
    ),
    (
        "II",
        include_str!("../../../scenarios/paper-sim-load-II.toml"),
    ),
    (
        "III",
        include_str!("../../../scenarios/paper-sim-load-III.toml"),
    ),
];

/// How big a report.
#[derive(Debug, Clone, Copy)]
pub struct Size {
    /// Seconds of each simulation (the paper: 30).
    pub duration: Option<f64>,
    /// The ωo values of the sweep.
    pub omega_o: &'static str,
    /// Subjects and trials of the experiment study.
    pub subjects: usize,
    /// Trials per subject.
    pub trials: usize,
    /// The patient study's grid (`study patients`): its grades, efforts
    /// and subjects.
    pub patients: (&'static [&'static str], &'static [f64], usize),
}

impl Size {
    /// The paper's size: 30 s runs, ωo 10…60 in steps of 10, 6 × 5 trials.
    pub const FULL: Size = Size {
        duration: None,
        omega_o: "10:60:10",
        subjects: 6,
        trials: 5,
        patients: (&crate::scenario::PATIENT_PRESETS, &[0.0, 0.6], 3),
    };
    /// `--quick`: 10 s runs, ωo 10, 35, 60, 2 × 2 trials.
    pub const QUICK: Size = Size {
        duration: Some(10.0),
        omega_o: "10:60:25",
        subjects: 2,
        trials: 2,
        patients: (&["healthy", "mas-3"], &[0.6], 2),
    };
}

pub(super) fn scenario(
    text: &str,
    name: &str,
    plant: PlantKind,
    size: &Size,
) -> Result<Scenario, Error> {
    let mut sc = Scenario::from_toml(text, &format!("embedded:scenarios/{name}.toml"), None, name)?;
    sc.plant.kind = plant;
    sc.time.duration = size.duration;
    Ok(sc)
}

pub(super) type SimRuns = Vec<(PlantKind, &'static str, Vec<RunResult>)>;
