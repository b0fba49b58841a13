//! Outputs of a run: the console table, `summary.json`, per-run CSVs.

use std::fmt::Write as _;

use serde::Serialize;

use crate::error::Error;
use crate::metrics::JointMetrics;
use crate::metrics::RunMetrics;
use crate::output::OutDir;
use crate::runtime::{RunResult, Stop, StopTrigger};
use crate::scenario::Scenario;
use crate::table;

/// `summary.json`: a documented, stable interface (docs/outputs.md).
#[derive(Debug, Serialize)]
pub struct Summary<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// Plant backend name.
    pub plant: &'a str,
    /// Load case name.
    pub load: &'a str,
    /// One entry per controller.
    pub runs: Vec<RunSummary>,
    /// `testbed deploy` only: the rig's timing, link and real-time
    /// settings (absent from `testbed run`'s summaries).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rig: Option<crate::deploy::RigSummary>,
    /// The scenario's `[patient]`, resolved (absent without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub patient: Option<crate::scenario::PatientSpec>,
}

/// What a run with a `[patient]` adds: who did the work
/// ([`crate::metrics::PatientFigures`]), `{"hip", "knee"}` pairs.
#[derive(Debug, Clone, Serialize)]
pub struct PatientSummary {
    /// The robot's positive work over the trajectory, J.
    pub robot_positive_work: f64,
    /// The patient's positive work over the trajectory, J.
    pub patient_positive_work: f64,
    /// robot / (robot + patient) positive work: 1 when the robot does all.
    pub assistance: f64,
    /// RMS measured interaction torque, N·m.
    pub rms_interaction_torque: HipKnee,
    /// Largest |patient torque| over the trajectory, N·m.
    pub max_abs_patient_torque: HipKnee,
    /// The robot's work into the person and the person's own, per gait
    /// cycle ([`crate::metrics::PersonFigures`]); absent without a whole
    /// cycle (and from a summary made without the scenario).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub person: Option<crate::metrics::PersonFigures>,
}

impl PatientSummary {
    fn of(r: &RunResult) -> Option<Self> {
        let p = crate::metrics::PatientFigures::of(
            r.metrics.as_ref().or(r.partial.as_ref())?,
            &r.trace,
        )?;
        let pair = |[hip, knee]: [f64; 2]| HipKnee { hip, knee };
        Some(Self {
            robot_positive_work: p.robot_positive_work,
            patient_positive_work: p.patient_positive_work,
            assistance: p.assistance,
            rms_interaction_torque: pair(p.rms_interaction_torque),
            max_abs_patient_torque: pair(p.max_abs_patient_torque),
            person: None,
        })
    }
}

/// One controller's entry in `summary.json`.
#[derive(Debug, Serialize)]
pub struct RunSummary {
    /// Controller name.
    pub controller: String,
    /// Per-joint metrics; `null` for a run that stopped (see `partial`).
    pub joints: Option<JointsSummary>,
    /// E, eq. (30), N·m·s; `null` for a run that stopped.
    pub energy: Option<f64>,
    /// Largest normal force of the ground on the foot, N (0 without
    /// contact); `null` for a run that stopped.
    pub max_foot_normal_force: Option<f64>,
    /// Fraction of samples with foot contact (normal force > 1 N); `null`
    /// for a run that stopped.
    pub contact_fraction: Option<f64>,
    /// Largest |measured interaction torque τHR| per joint, N·m; `null`
    /// for a run that stopped.
    pub max_abs_interaction_torque: Option<HipKnee>,
    /// With a drive train: the electrical energy into each motor winding
    /// over the trajectory, ∫ V i dt, J (absent without one; `null` for a
    /// run that stopped).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub electrical_energy: Option<Option<HipKnee>>,
    /// Whether the run went through its whole plan.
    pub complete: bool,
    /// Samples recorded (soft start, trajectory and soft stop included).
    pub samples: usize,
    /// Samples of the trajectory the figures cover.
    pub trajectory_samples: usize,
    /// Samples whose command the safety monitor's torque-rate limit
    /// clamped (`[safety] torque_rate`; 0 with the monitor off).
    pub rate_limited: u64,
    /// A stopped run's figures over the trajectory samples before the stop,
    /// with the share of the planned trajectory they cover; `null` when the
    /// run completed or stopped before its trajectory.
    pub partial: Option<Figures>,
    /// Why it stopped early (`null` when complete).
    pub stop: Option<StopSummary>,
    /// With a `[patient]`: the work each did and the interaction torque
    /// (over the part of the trajectory that ran); absent without one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub patient: Option<PatientSummary>,
}

/// A run's figures over some part of its trajectory window.
#[derive(Debug, Serialize)]
pub struct Figures {
    /// Per-joint metrics.
    pub joints: JointsSummary,
    /// E, eq. (30), N·m·s.
    pub energy: f64,
    /// Largest normal force of the ground on the foot, N.
    pub max_foot_normal_force: f64,
    /// Fraction of samples with foot contact.
    pub contact_fraction: f64,
    /// Largest |measured τHR| per joint, N·m.
    pub max_abs_interaction_torque: HipKnee,
    /// The share of the planned trajectory window covered, 0..1.
    pub coverage: f64,
}

impl From<&RunMetrics> for Figures {
    fn from(m: &RunMetrics) -> Self {
        Self {
            joints: JointsSummary {
                hip: m.joints[0],
                knee: m.joints[1],
            },
            energy: m.energy,
            max_foot_normal_force: m.max_foot_normal_force,
            contact_fraction: m.contact_fraction,
            max_abs_interaction_torque: HipKnee {
                hip: m.max_abs_interaction_torque[0],
                knee: m.max_abs_interaction_torque[1],
            },
            coverage: m.coverage,
        }
    }
}

/// Why a run stopped early, in `summary.json`.
#[derive(Debug, Serialize)]
pub struct StopSummary {
    /// `safety`, `diverged`, `link-lost`, `drive-fault`, `e-stop` or
    /// `invalid-measurement`.
    pub reason: &'static str,
    /// Time of the last recorded sample, s.
    pub t: f64,
    /// One line, as printed.
    pub message: String,
    /// The latched safety fault (time, joint, trigger, value, limit), for
    /// `safety`.
    pub fault: Option<crate::safety::Fault>,
    /// Every trigger of the stop, in order: the controlled stop under way
    /// when something else ended the run (its `reason`, the time it
    /// began, its message), then the last (`reason`, `t`, `message` as
    /// above).
    pub triggers: Vec<StopTrigger>,
    /// How long an interaction stop held the leg compliant, s
    /// ([`crate::runtime::Compliance`]); `null` for every other stop and
    /// on a backend whose drives cannot damp (a voltage rig).
    pub held: Option<f64>,
}

impl StopSummary {
    /// The stop of run `r`.
    fn of(r: &RunResult, stop: &Stop) -> Self {
        let t = r.trace.t.last().copied().unwrap_or(0.0);
        let message = stop.to_string();
        let last = StopTrigger {
            reason: stop.reason(),
            t,
            message: message.clone(),
        };
        StopSummary {
            reason: stop.reason(),
            t,
            message,
            fault: stop.fault().cloned(),
            triggers: r.during.iter().cloned().chain([last]).collect(),
            held: match stop {
                Stop::Interaction { held, .. } if *held > 0.0 => Some(*held),
                _ => None,
            },
        }
    }
}

/// `{"hip": f, "knee": f}`
#[derive(Debug, Clone, Copy, Serialize)]
pub struct HipKnee {
    /// Hip.
    pub hip: f64,
    /// Knee.
    pub knee: f64,
}

/// `{"hip": ..., "knee": ...}`
#[derive(Debug, Clone, Copy, Serialize)]
pub struct JointsSummary {
    /// Hip.
    pub hip: JointMetrics,
    /// Knee.
    pub knee: JointMetrics,
}

impl<'a> Summary<'a> {
    /// The summary of `scenario`'s `runs` on its plant and load.
    pub fn of(scenario: &'a Scenario, runs: &[RunResult]) -> Self {
        let mut s = Self {
            patient: scenario.patient.clone(),
            ..Self::new(
                &scenario.name,
                scenario.plant.kind.name(),
                scenario.disturbance.load.name(),
                runs,
            )
        };
        for (summary, run) in s.runs.iter_mut().zip(runs) {
            if let (Some(p), Some(samples)) = (summary.patient.as_mut(), run.trace.cycle_samples())
            {
                p.person = crate::metrics::PersonFigures::of(&run.trace, samples);
            }
        }
        s
    }

    /// As `summary.json` holds it (pretty-printed, no final newline).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a summary is plain data")
    }

    /// The summary of `runs`.
    pub fn new(scenario: &'a str, plant: &'a str, load: &'a str, runs: &[RunResult]) -> Self {
        Self {
            scenario,
            plant,
            load,
            runs: runs
                .iter()
                .map(|r| {
                    let f = r.metrics.as_ref().map(Figures::from);
                    RunSummary {
                        controller: r.controller.name().to_string(),
                        joints: f.as_ref().map(|f| f.joints),
                        energy: f.as_ref().map(|f| f.energy),
                        max_foot_normal_force: f.as_ref().map(|f| f.max_foot_normal_force),
                        contact_fraction: f.as_ref().map(|f| f.contact_fraction),
                        max_abs_interaction_torque: f
                            .as_ref()
                            .map(|f| f.max_abs_interaction_torque),
                        electrical_energy: r.drive_train.then(|| {
                            r.trace
                                .electrical_energy
                                .map(|[hip, knee]| HipKnee { hip, knee })
                        }),
                        partial: r.partial.as_ref().map(Figures::from),
                        complete: r.stop.is_none(),
                        samples: r.trace.t.len(),
                        trajectory_samples: r.trace.window.len(),
                        rate_limited: r.trace.rate_limited,
                        stop: r.stop.as_ref().map(|stop| StopSummary::of(r, stop)),
                        patient: PatientSummary::of(r),
                    }
                })
                .collect(),
            rig: None,
            patient: None,
        }
    }
}

/// The console table: one row per controller.
pub fn table(runs: &[RunResult]) -> String {
    const HEAD: [&str; 12] = [
        "controller",
        "RMSE hip",
        "RMSE knee",
        "max|e| hip",
        "max|e| kn",
        "settled hip",
        "settled kn",
        "E",
        "max Fz",
        "contact",
        "max|τHR| hip",
        "max|τHR| kn",
    ];
    const UNITS: [&str; 12] = [
        "", "rad", "rad", "rad", "rad", "rad", "rad", "N·m·s", "N", "of run", "N·m", "N·m",
    ];
    // The first column as wide as the longest name (a registered
    // controller's may be longer than "controller").
    let first = runs
        .iter()
        .map(|r| r.controller.name().chars().count())
        .fold(10, usize::max);
    let row = |cells: &[String]| {
        let mut line = format!("{:<first$}", cells[0]);
        for c in &cells[1..] {
            line += &format!(" {c:>11}");
        }
        line.trim_end().to_string() + "\n"
    };
    let mut s = row(&HEAD.map(String::from));
    s += &row(&UNITS.map(String::from));
    for r in runs {
        let Some(m) = &r.metrics else {
            // A stopped run's figures are not put beside complete ones.
            let mut cells = vec![r.controller.name().to_string(), "stopped".into()];
            cells.resize(HEAD.len(), "-".into());
            s += &row(&cells);
            continue;
        };
        let j = &m.joints;
        s += &row(&[
            r.controller.name().to_string(),
            format!("{:.5}", j[0].rmse),
            format!("{:.5}", j[1].rmse),
            format!("{:.5}", j[0].max_abs_error),
            format!("{:.5}", j[1].max_abs_error),
            format!("{:.5}", j[0].max_abs_error_settled),
            format!("{:.5}", j[1].max_abs_error_settled),
            format!("{:.2}", m.energy),
            format!("{:.1}", m.max_foot_normal_force),
            format!("{:.1}%", 100.0 * m.contact_fraction),
            format!("{:.2}", m.max_abs_interaction_torque[0]),
            format!("{:.2}", m.max_abs_interaction_torque[1]),
        ]);
    }
    let electrical: Vec<String> = runs
        .iter()
        .filter_map(|r| {
            let [h, k] = r.trace.electrical_energy?;
            Some(format!("{} hip {h:.1}, knee {k:.1}", r.controller.name()))
        })
        .collect();
    if !electrical.is_empty() {
        let _ = writeln!(
            s,
            "electrical energy into the motors over the trajectory, ∫V i dt, J: {}",
            electrical.join("; ")
        );
    }
    for r in runs {
        if let Some(stop) = &r.stop {
            let _ = write!(s, "{}: STOPPED, {stop}", r.controller.name());
            if let Some(d) = &r.during {
                let _ = write!(s, " (during the {})", d.message);
            }
            let _ = write!(s, "; ");
            let _ = match &r.partial {
                Some(p) => writeln!(
                    s,
                    "before it, over {} trajectory samples ({:.0}% of the trajectory; not comparable with complete runs): RMSE hip {:.5}, knee {:.5} rad, E {:.2} N·m·s",
                    r.trace.window.len(),
                    100.0 * p.coverage,
                    p.joints[0].rmse,
                    p.joints[1].rmse,
                    p.energy
                ),
                None => writeln!(s, "no trajectory sample ran, so no figures"),
            };
        }
    }
    s
}

/// Writes `DIR/summary.json` and `DIR/run-<controller>.csv` for each run.
pub fn write_outputs(dir: &OutDir, summary: &Summary, runs: &[RunResult]) -> Result<(), Error> {
    dir.write("summary.json", summary.to_json() + "\n")?;
    for r in runs {
        dir.write(&format!("run-{}.csv", r.controller.name()), csv(r))?;
        if let Some(m) = muscles_csv(r) {
            dir.write(&format!("muscles-{}.csv", r.controller.name()), m)?;
        }
        dir.write_with(&format!("tracking-{}.png", r.controller.name()), |p| {
            tracking_png(p, r)
        })?;
    }
    Ok(())
}

/// `tracking-<controller>.png`: per joint, the reference θr and the
/// measured θ (rad) over the run, and the error e = θr − θ (rad) under
/// them, on the loop's time (s); the soft start and stop included, the
/// trajectory's window marked in the title.
pub fn tracking_png(path: &std::path::Path, r: &RunResult) -> Result<(), String> {
    use crate::plot::{lines_png, Panel};
    use crate::scenario::JOINTS;
    let tr = &r.trace;
    let series = |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
        (0..tr.t.len()).map(|k| (tr.t[k], f(k))).collect()
    };
    let mut panels = Vec::new();
    for (j, joint) in JOINTS.iter().enumerate() {
        panels.push(Panel {
            title: format!("{joint}: reference and measured"),
            x_label: "t [s]".into(),
            y_label: "θ [rad]".into(),
            series: vec![
                ("reference θr".into(), series(&|k| tr.theta_r[k][j])),
                ("measured θ".into(), series(&|k| tr.theta[k][j])),
            ],
            markers: false,
        });
    }
    for (j, joint) in JOINTS.iter().enumerate() {
        panels.push(Panel {
            title: format!("{joint}: error e = θr − θ"),
            x_label: "t [s]".into(),
            y_label: "e [rad]".into(),
            series: vec![(String::new(), series(&|k| tr.e[k][j]))],
            markers: false,
        });
    }
    let (w0, w1) = (tr.window.start, tr.window.end);
    let at = |k: usize| tr.t.get(k).copied().unwrap_or(f64::NAN);
    let title = format!(
        "{}: tracking{} (trajectory {:.2} s to {:.2} s; soft start and stop outside it)",
        r.controller.name(),
        if r.stop.is_some() { ", STOPPED" } else { "" },
        at(w0),
        at(w1.saturating_sub(1)),
    );
    lines_png(path, &title, &panels, 2)
}

/// The CSV time series of a run; `dhat_*` is `nan` for controllers without
/// an observer.
pub fn csv(r: &RunResult) -> String {
    let tr = &r.trace;
    let mut w = table::Writer::new(RUN_COLUMNS);
    for k in 0..tr.t.len() {
        let stopped = r.stop.is_some() && k + 1 == tr.t.len();
        w.row(crate::trace::CsvRow::of(tr, k, stopped).cells());
    }
    w.finish()
}

pub use crate::trace::RUN_COLUMNS;

/// With a patient of muscles, the CSV of their time series: `t`, then per
/// muscle `<name>_activation` and `<name>_force` (N); `None` without.
pub fn muscles_csv(r: &RunResult) -> Option<String> {
    let tr = &r.trace;
    let m = tr.muscles.as_ref()?;
    let n = m.names.len();
    let header = std::iter::once("t".to_string()).chain(
        m.names
            .iter()
            .flat_map(|name| [format!("{name}_activation"), format!("{name}_force")]),
    );
    let mut w = table::Writer::new(header);
    for (k, t) in tr.t.iter().enumerate().take(m.activation.len() / n.max(1)) {
        let row = (0..n).flat_map(|i| {
            [
                format!("{:.4}", m.activation[k * n + i]),
                format!("{:.2}", m.force[k * n + i]),
            ]
        });
        w.row(std::iter::once(format!("{t:.3}")).chain(row));
    }
    Some(w.finish())
}

/// Writes a deploy's outputs into `dir`, each whatever became of the
/// others: the run CSV first (what a failed disk must not take), then
/// `rig-events.csv`, the recording at `rrd` (drawn as `ctx` says), and
/// `summary.json` last. Each output's path, or why it could not be
/// written, in that order.
pub fn write_deploy(
    dir: &OutDir,
    rrd: &std::path::Path,
    ctx: &crate::record::RunRecording,
    report: &crate::deploy::DeployReport,
) -> Vec<Result<std::path::PathBuf, Error>> {
    let sc = ctx.scenario;
    let mut summary = Summary::new(
        &sc.name,
        "rig",
        sc.disturbance.load.name(),
        std::slice::from_ref(&report.run),
    );
    summary.rig = Some(report.rig.clone());
    let json = summary.to_json();
    let run_csv = format!("run-{}.csv", report.run.controller.name());
    vec![
        dir.write(&run_csv, csv(&report.run)),
        dir.write("rig-events.csv", crate::deploy::events_csv(report)),
        crate::record::write_run(rrd, ctx, &report.run, &json)
            .map(|()| rrd.to_path_buf())
            .map_err(Error::from),
        dir.write("summary.json", json + "\n"),
    ]
}
