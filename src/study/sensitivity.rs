//! `testbed study experiment --actuator PRESET`: the paper's experiment on
//! a geared, motor-driven plant, over the gear ratios the paper leaves
//! unknown and both readings of what its rig's command was. A sensitivity
//! table, not a pick: every (reading, ratio) is run on the same cohort.

use nalgebra::Vector2;
use serde::Serialize;

use super::cohort::{self, DrawnCohort, StudySummary};
use crate::error::Error;
use crate::model::{Dynamics, ExoModel};
use crate::scenario::{ActuatorKind, ActuatorSpec, CommandReading, DriveMode, Scenario};
use crate::table;

/// What the paper's rig did with the controller's output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Reading {
    /// A joint torque, through an ideal current loop.
    Torque,
    /// Applied as the drive's voltage, unscaled (the paper's PWM path:
    /// drivers "which supply specific voltages for the joint motors").
    Voltage,
}

impl Reading {
    /// As in the table.
    pub fn name(self) -> &'static str {
        match self {
            Reading::Torque => "torque",
            Reading::Voltage => "voltage",
        }
    }
}

/// The drive train every joint gets: a motor preset, a gear ratio and an
/// efficiency (the rest of the motor's numbers from the preset).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DriveTrainCase {
    /// Motor preset (`actuators/<name>.toml`).
    pub motor: String,
    /// Gear ratio N.
    pub gear_ratio: f64,
    /// Gear efficiency η.
    pub efficiency: f64,
    /// The command's reading.
    pub reading: Reading,
}

impl DriveTrainCase {
    /// Every (reading, gear ratio) of `readings` × `ratios` for `motor` at
    /// `efficiency`, readings outermost.
    pub fn grid(motor: &str, ratios: &[f64], efficiency: f64, readings: &[Reading]) -> Vec<Self> {
        readings
            .iter()
            .flat_map(|&reading| {
                ratios.iter().map(move |&gear_ratio| DriveTrainCase {
                    motor: motor.to_string(),
                    gear_ratio,
                    efficiency,
                    reading,
                })
            })
            .collect()
    }

    /// `base` with this drive train at both joints; an error names the key.
    pub fn apply(&self, base: &Scenario) -> Result<Scenario, Error> {
        let mut sc = base.clone();
        let (drive, command) = match self.reading {
            Reading::Torque => (DriveMode::Torque, CommandReading::Converted),
            Reading::Voltage => (DriveMode::Voltage, CommandReading::Raw),
        };
        let spec = ActuatorSpec {
            kind: ActuatorKind::Motor,
            motor: Some(self.motor.clone()),
            gear_ratio: Some(self.gear_ratio),
            efficiency: Some(self.efficiency),
            drive,
            command,
            ..ActuatorSpec::default()
        };
        sc.actuator.hip = spec.clone();
        sc.actuator.knee = spec;
        sc.validate()?;
        Ok(sc)
    }

    /// The input gain a torque command meets, b = 1 / J_eff per joint,
    /// 1/(kg·m²): J_eff the plant's M diagonal at the hanging pose (exo at
    /// its plant masses, no subject) plus the reflected rotor inertia
    /// N² J_r. Table 1's b is the number to set beside it.
    pub fn implied_b(&self, sc: &Scenario, model: &ExoModel) -> Result<[f64; 2], Error> {
        let motors = sc
            .actuator
            .resolve()
            .map_err(|(field, message)| sc.field_err(&field, message))?;
        let m = model
            .params
            .scaled(sc.plant.mass_scale, sc.plant.inertia_scale)
            .mass_matrix(&Vector2::zeros());
        Ok([0, 1].map(|i| 1.0 / (m[(i, i)] + motors[i].map_or(0.0, |m| m.armature()))))
    }
}

/// One row of the sensitivity table: a drive train, the b it implies and
/// the study's figures on it.
#[derive(Debug, Clone, Serialize)]
pub struct SensitivityRow {
    /// The drive train.
    pub case: DriveTrainCase,
    /// 1 / J_eff per joint ([`DriveTrainCase::implied_b`]).
    pub implied_b: [f64; 2],
    /// The study on it.
    pub study: StudySummary,
}

/// Runs the cohort `drawn` on `base` with every drive train of `cases`,
/// calling `progress` after each.
pub fn run(
    base: &Scenario,
    model: &ExoModel,
    cases: &[DriveTrainCase],
    drawn: DrawnCohort,
    jobs: usize,
    progress: impl FnMut(&DriveTrainCase, &StudySummary),
) -> Result<Vec<SensitivityRow>, Error> {
    let never = crate::runtime::OperatorStop::new();
    Ok(run_until(base, model, cases, drawn, jobs, progress, &never)?.0)
}

/// [`run`], until the operator stops it: once `operator` has a request no
/// further case begins, and a case whose trials did not all run is not a
/// row (a partial cohort would be a different study). The rows that
/// finished, in order, and the cases that did not.
pub fn run_until(
    base: &Scenario,
    model: &ExoModel,
    cases: &[DriveTrainCase],
    drawn: DrawnCohort,
    jobs: usize,
    progress: impl FnMut(&DriveTrainCase, &StudySummary),
    operator: &crate::runtime::OperatorStop,
) -> Result<(Vec<SensitivityRow>, Vec<DriveTrainCase>), Error> {
    // Every case's scenario before anything runs: a bad one is an error
    // with nothing spent.
    let prepared = cases
        .iter()
        .map(|case| Ok((case.clone(), case.apply(base)?)))
        .collect::<Result<Vec<_>, Error>>()?;
    run_prepared_until(&prepared, model, drawn, jobs, progress, operator)
}

/// [`run_until`] of scenarios already built, each with its drive train
/// (the report's per-case tuned gains are merged into theirs).
pub fn run_prepared_until(
    prepared: &[(DriveTrainCase, Scenario)],
    model: &ExoModel,
    drawn: DrawnCohort,
    jobs: usize,
    mut progress: impl FnMut(&DriveTrainCase, &StudySummary),
    operator: &crate::runtime::OperatorStop,
) -> Result<(Vec<SensitivityRow>, Vec<DriveTrainCase>), Error> {
    let (mut rows, mut not_run) = (Vec::new(), Vec::new());
    for (case, sc) in prepared {
        if operator.request().is_some() {
            not_run.push(case.clone());
            continue;
        }
        let implied_b = case.implied_b(sc, model)?;
        let (results, missing) = cohort::run_trials_until(
            sc,
            model,
            drawn.trials,
            &cohort::PAPER_SOURCE,
            jobs,
            operator,
        )?;
        if !missing.is_empty() {
            not_run.push(case.clone());
            continue;
        }
        let study = cohort::summarize(
            &sc.cohort,
            drawn.subjects,
            drawn.trials_per_subject,
            &cohort::PAPER_PAIR,
            &results,
        );
        progress(case, &study);
        rows.push(SensitivityRow {
            case: case.clone(),
            implied_b,
            study,
        });
    }
    Ok((rows, not_run))
}

/// The table's cells for one row: reading, N, b hip/knee, pairs, stops,
/// then per metric TSC-LADRC mean, TSC mean, p (subjects), holds.
fn cells(r: &SensitivityRow) -> Vec<String> {
    let s = &r.study;
    let total = s.subjects * s.trials;
    let mut c = vec![
        r.case.reading.name().to_string(),
        format!("{}", r.case.gear_ratio),
        format!("{:.3}", r.implied_b[0]),
        format!("{:.3}", r.implied_b[1]),
        format!("{}/{total}", s.metrics.first().map_or(0, |m| m.pairs)),
        format!("{}", s.stopped[0]),
        format!("{}", s.stopped[1]),
    ];
    for m in &s.metrics {
        let p = m.test.map_or(f64::NAN, |t| t.p);
        c.push(format!("{:.4}", m.a.mean));
        c.push(format!("{:.4}", m.b.mean));
        c.push(format!("{p:.2e}"));
        c.push(if m.holds { "yes" } else { "no" }.to_string());
    }
    c
}

const COLUMNS: [&str; 19] = [
    "reading",
    "gear_ratio",
    "b_hip",
    "b_knee",
    "complete_pairs",
    "stopped_tsc_ladrc",
    "stopped_tsc",
    "rmse_hip_tsc_ladrc",
    "rmse_hip_tsc",
    "rmse_hip_p",
    "rmse_hip_holds",
    "rmse_knee_tsc_ladrc",
    "rmse_knee_tsc",
    "rmse_knee_p",
    "rmse_knee_holds",
    "energy_tsc_ladrc",
    "energy_tsc",
    "energy_p",
    "energy_holds",
];

/// The console table.
pub fn table(rows: &[SensitivityRow]) -> String {
    let head = [
        "reading", "N", "b hip", "b knee", "pairs", "stop L", "stop T", "hip L", "hip T", "p",
        "holds", "knee L", "knee T", "p", "holds", "E L", "E T", "p", "holds",
    ];
    let widths = [8, 6, 7, 7, 7, 7, 7, 8, 8, 9, 6, 8, 8, 9, 6, 9, 9, 9, 6];
    let line = |cells: &[String]| {
        cells
            .iter()
            .zip(widths)
            .map(|(c, w)| format!("{c:>w$}"))
            .collect::<Vec<_>>()
            .join(" ")
            + "\n"
    };
    let mut out = line(&head.map(String::from));
    for r in rows {
        out += &line(&cells(r));
    }
    out
}

/// `experiment-sensitivity.csv`: one row per (reading, gear ratio).
pub fn csv(rows: &[SensitivityRow]) -> String {
    let mut w = table::Writer::new(COLUMNS);
    for r in rows {
        w.row(cells(r));
    }
    w.finish()
}
