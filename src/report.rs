//! Outputs of a run: the console table, `summary.json`, per-run CSVs.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use serde::Serialize;

use crate::error::Error;
use crate::experiment::RunResult;
use crate::metrics::JointMetrics;

/// `summary.json`: a documented, stable interface (see README).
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
    pub rig: Option<crate::rig::RigSummary>,
}

/// One controller's entry in `summary.json`.
#[derive(Debug, Serialize)]
pub struct RunSummary {
    /// Controller name.
    pub controller: &'static str,
    /// Per-joint metrics.
    pub joints: JointsSummary,
    /// E, eq. (30), N·m·s.
    pub energy: f64,
    /// Largest normal force of the ground on the foot, N (0 without contact).
    pub max_foot_normal_force: f64,
    /// Fraction of samples with foot contact (normal force > 1 N).
    pub contact_fraction: f64,
    /// Largest |measured interaction torque τHR| per joint, N·m.
    pub max_abs_interaction_torque: HipKnee,
    /// Whether the run went through its whole plan.
    pub complete: bool,
    /// Samples recorded (soft start, trajectory and soft stop included).
    pub samples: usize,
    /// Samples of the trajectory the metrics cover.
    pub trajectory_samples: usize,
    /// Why it stopped early (`null` when complete).
    pub stop: Option<StopSummary>,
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
}

/// `{"hip": f, "knee": f}`
#[derive(Debug, Serialize)]
pub struct HipKnee {
    /// Hip.
    pub hip: f64,
    /// Knee.
    pub knee: f64,
}

/// `{"hip": ..., "knee": ...}`
#[derive(Debug, Serialize)]
pub struct JointsSummary {
    /// Hip.
    pub hip: JointMetrics,
    /// Knee.
    pub knee: JointMetrics,
}

impl<'a> Summary<'a> {
    /// The summary of `runs`.
    pub fn new(scenario: &'a str, plant: &'a str, load: &'a str, runs: &[RunResult]) -> Self {
        Self {
            scenario,
            plant,
            load,
            runs: runs
                .iter()
                .map(|r| RunSummary {
                    controller: r.controller.name(),
                    joints: JointsSummary {
                        hip: r.metrics.joints[0],
                        knee: r.metrics.joints[1],
                    },
                    energy: r.metrics.energy,
                    max_foot_normal_force: r.metrics.max_foot_normal_force,
                    contact_fraction: r.metrics.contact_fraction,
                    max_abs_interaction_torque: HipKnee {
                        hip: r.metrics.max_abs_interaction_torque[0],
                        knee: r.metrics.max_abs_interaction_torque[1],
                    },
                    complete: r.stop.is_none(),
                    samples: r.trace.t.len(),
                    trajectory_samples: r.trace.window.len(),
                    stop: r.stop.as_ref().map(|stop| StopSummary {
                        reason: stop.reason(),
                        t: r.trace.t.last().copied().unwrap_or(0.0),
                        message: stop.to_string(),
                        fault: stop.fault().cloned(),
                    }),
                })
                .collect(),
            rig: None,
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
    let row = |cells: &[String]| {
        let mut line = format!("{:<10}", cells[0]);
        for c in &cells[1..] {
            line += &format!(" {c:>11}");
        }
        line.trim_end().to_string() + "\n"
    };
    let mut s = row(&HEAD.map(String::from));
    s += &row(&UNITS.map(String::from));
    for r in runs {
        let (j, m) = (&r.metrics.joints, &r.metrics);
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
    for r in runs {
        if let Some(stop) = &r.stop {
            let _ = writeln!(
                s,
                "{}: STOPPED, {stop}; metrics over the {} trajectory samples before the stop",
                r.controller.name(),
                r.trace.window.len()
            );
        }
    }
    s
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    let out = |error| Error::Output {
        path: path.display().to_string(),
        error,
    };
    let mut f = std::fs::File::create(path).map_err(out)?;
    f.write_all(bytes).map_err(out)
}

/// Writes `DIR/summary.json` and `DIR/run-<controller>.csv` for each run.
pub fn write_outputs(dir: &Path, summary: &Summary, runs: &[RunResult]) -> Result<(), Error> {
    std::fs::create_dir_all(dir).map_err(|error| Error::Output {
        path: dir.display().to_string(),
        error,
    })?;
    let json = serde_json::to_string_pretty(summary).expect("summary is plain data");
    write_file(&dir.join("summary.json"), (json + "\n").as_bytes())?;
    for r in runs {
        write_file(
            &dir.join(format!("run-{}.csv", r.controller.name())),
            csv(r).as_bytes(),
        )?;
    }
    Ok(())
}

/// The CSV time series of a run; `dhat_*` is `nan` for controllers without
/// an observer.
pub fn csv(r: &RunResult) -> String {
    let tr = &r.trace;
    let mut s = String::with_capacity(tr.t.len() * 120);
    s.push_str("t,theta_r_hip,theta_r_knee,theta_hip,theta_knee,e_hip,e_knee,tau_hip,tau_knee,dhat_hip,dhat_knee,tau_hr_hip,tau_hr_knee,foot_fz,torque_scale,t_backend,stop\n");
    for k in 0..tr.t.len() {
        let d = tr.dhat[k].unwrap_or([f64::NAN, f64::NAN]);
        let _ = writeln!(
            s,
            "{:.4},{:.8},{:.8},{:.8},{:.8},{:.8e},{:.8e},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.4},{:.4},{:.6},{}",
            tr.t[k],
            tr.theta_r[k][0],
            tr.theta_r[k][1],
            tr.theta[k][0],
            tr.theta[k][1],
            tr.e[k][0],
            tr.e[k][1],
            tr.tau[k][0],
            tr.tau[k][1],
            d[0],
            d[1],
            tr.tau_hr[k][0],
            tr.tau_hr[k][1],
            tr.foot_force[k],
            tr.torque_scale[k],
            tr.t_backend.get(k).copied().unwrap_or(f64::NAN),
            u8::from(r.stop.is_some() && k + 1 == tr.t.len())
        );
    }
    s
}
