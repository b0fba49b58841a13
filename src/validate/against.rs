//! `testbed validate --against RUN.csv`: a model against a logged run.
//!
//! Two figures per joint. The replay: the log's commanded torques, open
//! loop, through a plant started from the logged state, re-started from
//! the log every `window` seconds so that one early error does not
//! dominate; its angle error is what the model's dynamics get wrong over a
//! window. The inverse model: the torque the model needs for the logged
//! (filtered, differentiated) motion against the torque the log applied,
//! sample by sample ([`crate::identify::Regression`]); its RMS is what the
//! model gets wrong at once.
//!
//! The plant applies τ − τHR of the log (the logged interaction stands for
//! whatever acted on the exo), with the scenario's injected τHR and load
//! switched off; a strapped subject is left out (the log's τHR holds the
//! straps' torque), a rigidly attached one stays (its mass is in the
//! links).

use std::path::Path;

use nalgebra::Vector2;
use serde::Serialize;

use crate::error::Error;
use crate::identify::{central_differences, filtfilt, Options, Regression, RunLog};
use crate::model::{base_params, ExoModel, TwoLinkParams};
use crate::plant::{
    AnalyticPlant, AnalyticPlantConfig, Command, Disturbances, DriveTrain, Simulation,
};
use crate::plot::{compare_joints_png, file_name};
use crate::scenario::{Attachment, Friction, InitialState, LoadCase, PairedSinusoid, Scenario};
use crate::setup::{build_plant, plant_model};

/// A fresh plant at a state (angles rad, velocities rad/s).
type PlantAt<'a> =
    dyn FnMut((Vector2<f64>, Vector2<f64>)) -> Result<Box<dyn Simulation>, Error> + 'a;

/// One replayed sample: loop time (s), logged and replayed angles (rad).
pub type Compared = (f64, [f64; 2], [f64; 2]);

/// How the comparison is made and judged.
#[derive(Debug, Clone, Copy)]
pub struct AgainstOptions {
    /// Replay window, s.
    pub window: f64,
    /// The largest RMS replay angle error per joint that passes, rad.
    pub angle_tolerance: f64,
    /// The largest RMS inverse-model torque residual per joint that
    /// passes, N·m.
    pub torque_tolerance: f64,
    /// How the log's derivatives are taken (as `identify` takes them).
    pub filter: Options,
}

impl Default for AgainstOptions {
    fn default() -> Self {
        Self {
            window: 2.0,
            angle_tolerance: 0.01,
            torque_tolerance: 0.2,
            filter: Options::default(),
        }
    }
}

/// The model a log is replayed on.
#[derive(Debug, Clone)]
pub enum ReplayModel {
    /// The plant the scenario describes (analytic or rapier, with its
    /// drive trains, friction and subject).
    Scenario,
    /// The analytic plant with these two-link parameters and friction
    /// (`--params`), the scenario's drive trains at its joints.
    Params(TwoLinkParams, Friction),
}

/// The result of one comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Against {
    /// The log.
    pub log: String,
    /// What it was replayed on.
    pub model: String,
    /// Replay windows run.
    pub windows: usize,
    /// Window length, s.
    pub window: f64,
    /// RMS replay angle error per joint, rad.
    pub angle_rms: [f64; 2],
    /// Largest replay angle error per joint, rad.
    pub angle_max: [f64; 2],
    /// RMS inverse-model torque residual per joint, N·m.
    pub torque_rms: [f64; 2],
    /// The tolerances judged against: angle (rad), torque (N·m).
    pub tolerances: [f64; 2],
    /// Logged and replayed angles: (t, logged, replayed), every sample.
    #[serde(skip)]
    pub series: Vec<Compared>,
}

impl Against {
    /// Both figures within their tolerances on both joints.
    pub fn pass(&self) -> bool {
        (0..2).all(|j| {
            self.angle_rms[j] <= self.tolerances[0] && self.torque_rms[j] <= self.tolerances[1]
        })
    }

    /// The console table.
    pub fn table(&self) -> String {
        let row = |name: &str, v: [f64; 2], tol: Option<f64>, unit: &str| {
            let verdict = match tol {
                Some(t) if v.iter().all(|x| *x <= t) => format!("<= {t}  pass"),
                Some(t) => format!("<= {t}  FAIL"),
                None => String::new(),
            };
            format!(
                "{name:<34} {:>10.5} {:>10.5}  {unit:<4} {verdict}\n",
                v[0], v[1]
            )
        };
        format!(
            "{:<34} {:>10} {:>10}\n{}{}{}",
            "",
            "hip",
            "knee",
            row(
                &format!(
                    "replay angle error RMS ({} x {} s)",
                    self.windows, self.window
                ),
                self.angle_rms,
                Some(self.tolerances[0]),
                "rad"
            ),
            row("replay angle error max", self.angle_max, None, "rad"),
            row(
                "inverse-model torque residual RMS",
                self.torque_rms,
                Some(self.tolerances[1]),
                "N m"
            ),
        )
    }

    /// Logged vs replayed angles, and their difference.
    pub fn png(&self, path: &Path) -> Result<(), String> {
        compare_joints_png(
            path,
            &format!("validate --against {}", file_name(&self.log)),
            "rad",
            ["log", "replay"],
            |j| format!("{j}: logged vs replayed ({} s windows)", self.window),
            &self.series,
        )
    }
}

/// Compares `log` with `which` model, the plant's other parts (physics
/// step, ankle, contact, subject, drive trains) from `sc` and `model`.
pub fn against(
    log: &RunLog,
    sc: &Scenario,
    model: &ExoModel,
    which: &ReplayModel,
    opts: &AgainstOptions,
) -> Result<Against, Error> {
    let usage = |m: String| Error::Usage(format!("--against {}: {m}", log.source));
    let h = log
        .sample_time()
        .ok_or_else(|| usage("fewer than 2 samples".into()))?;
    let mut replay_sc = sc.clone();
    replay_sc.disturbance.load = LoadCase::None;
    replay_sc.disturbance.interaction = PairedSinusoid::ZERO;
    replay_sc.sensors = Default::default();
    replay_sc.safety.soft_start = 0.0;
    if replay_sc
        .human
        .is_some_and(|h| h.attach == Attachment::Strap)
    {
        replay_sc.human = None;
    }
    let (params, friction, name) = match which {
        ReplayModel::Scenario => {
            let (p, f) = plant_model(sc, model);
            (
                p,
                f,
                format!("the {} plant of {}", sc.plant.kind.name(), sc.source_name),
            )
        }
        ReplayModel::Params(p, f) => (*p, *f, "the analytic plant with --params".to_string()),
    };
    let reference = sc.load_reference(None)?.1;
    let drive = sc
        .actuator
        .resolve()
        .map_err(|(field, message)| sc.field_err(&field, message))?;
    let mut make = |initial: (Vector2<f64>, Vector2<f64>)| -> Result<Box<dyn Simulation>, Error> {
        Ok(match which {
            ReplayModel::Scenario => {
                replay_sc.initial_state = Some(InitialState {
                    theta: initial.0.into(),
                    theta_dot: initial.1.into(),
                });
                build_plant(&replay_sc, model, &reference)?
            }
            ReplayModel::Params(p, f) => Box::new(AnalyticPlant::new(AnalyticPlantConfig {
                friction: *f,
                disturbances: Disturbances::NONE,
                drive_train: DriveTrain::new(drive),
                ..AnalyticPlantConfig::bare(*p, model.limits, sc.plant.physics_dt, initial)
            })),
        })
    };
    let (windows, series) = replay(log, h, opts, &mut make)?;
    let mut sq = [0.0; 2];
    let mut max = [0.0f64; 2];
    for (_, l, r) in &series {
        for j in 0..2 {
            let e = (l[j] - r[j]).abs();
            sq[j] += e * e;
            max[j] = max[j].max(e);
        }
    }
    let n = series.len().max(1) as f64;
    let reg = Regression::of(std::slice::from_ref(log), params.l1, params.g, &opts.filter)?;
    let pi = base_params(&params, &friction);
    let mut res = [0.0; 2];
    for (y, u) in reg.y_mat.iter().zip(&reg.torque) {
        let e = u - y * pi;
        res[0] += e[0] * e[0];
        res[1] += e[1] * e[1];
    }
    let m = reg.t.len().max(1) as f64;
    Ok(Against {
        log: log.source.clone(),
        model: name,
        windows,
        window: opts.window,
        angle_rms: sq.map(|s| (s / n).sqrt()),
        angle_max: max,
        torque_rms: res.map(|s| (s / m).sqrt()),
        tolerances: [opts.angle_tolerance, opts.torque_tolerance],
        series,
    })
}

/// The open-loop replay in windows: each starts from the log's filtered
/// angle and velocity at its first sample and applies the log's τ − τHR,
/// held for one sample each, up to the window's end.
fn replay(
    log: &RunLog,
    h: f64,
    opts: &AgainstOptions,
    make: &mut PlantAt,
) -> Result<(usize, Vec<Compared>), Error> {
    let per = ((opts.window / h).round() as usize).max(1);
    let edge = (opts.filter.edge / h).ceil() as usize + 1;
    let mut series = Vec::new();
    let mut windows = 0;
    for seg in log.segments(h) {
        if seg.len() < 2 * edge + 3 {
            continue;
        }
        let filt = |j: usize| {
            let x: Vec<f64> = seg.clone().map(|k| log.theta[k][j]).collect();
            filtfilt(&x, 1.0 / h, opts.filter.cutoff).map_err(Error::Usage)
        };
        let q = [filt(0)?, filt(1)?];
        let qd = [
            central_differences(&q[0], h).0,
            central_differences(&q[1], h).0,
        ];
        let mut i = edge;
        while i + 1 < seg.len() - edge {
            let end = (i + per).min(seg.len() - edge);
            let initial = (
                Vector2::new(q[0][i], q[1][i]),
                Vector2::new(qd[0][i - 1], qd[1][i - 1]),
            );
            let mut plant = make(initial)?;
            plant.activate().map_err(|error| Error::Plant {
                controller: "replay".to_string(),
                error,
            })?;
            for k in seg.start + i..seg.start + end {
                let tau = Vector2::from(log.tau[k]) - Vector2::from(log.tau_hr[k]);
                let step = plant
                    .write(&Command::torque(tau))
                    .and_then(|()| plant.advance(h))
                    .and_then(|()| plant.read());
                let m = match step {
                    Ok(m) => m,
                    // A replay that leaves the model's range (a divergence
                    // the plant refuses) ends its window there.
                    Err(_) => break,
                };
                series.push((log.t[k + 1], log.theta[k + 1], m.theta.into()));
            }
            windows += 1;
            i = end;
        }
    }
    if windows == 0 {
        return Err(Error::Usage(format!(
            "--against {}: too short for one replay window after {} s at each end",
            log.source, opts.filter.edge
        )));
    }
    Ok((windows, series))
}
