//! `testbed validate`: the analytic two-link model (eq. 3-5) against the
//! rapier model of the same URDF, term by term and trajectory by trajectory.
//!
//! Both sides use the convention of [`crate::model`]: angles in rad about the
//! joint axis `0 -1 0`, positive forward; M in kg·m², G and C·θ̇ in N·m, as
//! the generalized forces of eq. (1) (M θ̈ + C θ̇ + G = τ). The rapier side
//! has the ankle locked, no contact, no subject, no joint damping.

mod against;

pub use against::{against, Against, AgainstOptions, ReplayModel};

use std::f64::consts::TAU;
use std::path::Path;

use nalgebra::{Matrix2, Vector2};
use serde::Serialize;
use thiserror::Error;

use crate::error::Error;
use crate::model::{Dynamics, ExoModel, TwoLinkParams};
use crate::plant::{
    Actuator, AnalyticPlant, AnalyticPlantConfig, Command, DriveTrain, RapierPlant,
    RapierPlantConfig, Simulation,
};
use crate::plot::{lines_png, Panel};
use crate::scenario::ControllerName;
use crate::scenario::{CommandReading, DriveMode, Motor};
use crate::scenario::{PlantKind, Scenario};
use crate::setup::run_scenario;

/// Pass/fail bounds of the checks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tolerances {
    /// Max relative error of any M entry.
    pub mass_matrix: f64,
    /// Max |ΔG| over the largest |G| on the grid.
    pub gravity: f64,
    /// Max |Δ(Cθ̇)| over the largest |Cθ̇| on the grid.
    pub coriolis: f64,
    /// Max angle difference of the 2 s passive swing, rad.
    pub passive_swing: f64,
    /// Max angle difference of the 2 s multi-sine drive, rad.
    pub multisine: f64,
    /// |RMSE rapier − RMSE analytic| of TSC-LADRC at load I, rad.
    pub closed_loop: f64,
    /// `--against`: the largest RMS replay angle error per joint, rad.
    pub replay_angle: f64,
    /// `--against`: the largest RMS inverse-model torque residual per
    /// joint, N·m.
    pub inverse_torque: f64,
}

/// f32's machine epsilon, the relative rounding of rapier's physics.
const EPS_F32: f64 = f32::EPSILON as f64;

/// Rapier's substep in the open-loop comparison, s (1 ms / [`SUBSTEPS`]).
const SUBSTEP: f64 = 1e-3 / SUBSTEPS as f64;

/// Length of the open-loop runs, s.
const OPEN_LOOP_T: f64 = 2.0;

/// A bound on |θ̈| in the open-loop runs, rad/s²: unforced, a link whose
/// centre of mass sits d below its joint accelerates at most at g / d;
/// the shipped URDF's smallest d is 0.33 m, so g / d < 30 rad/s². The
/// multi-sine drive adds at most 2-3 N·m about the holding torque.
const OPEN_LOOP_ACC: f64 = 30.0;

impl Default for Tolerances {
    /// Each bound is derived from what limits the agreement of two correct
    /// models, not from one measurement, so that a rapier release that
    /// rounds differently still passes while a wrong model still fails.
    fn default() -> Self {
        Self {
            // f32 geometry and inertias through rapier's articulated-body
            // recursion and one probe step: a few hundred roundings of
            // ε = 1.2e-7 at most; 1000 ε = 1.2e-4. A 1 % error in a link
            // mass moves M and G by 2e-3, 15× more.
            mass_matrix: 1e3 * EPS_F32,
            gravity: 1e3 * EPS_F32,
            // Cθ̇ is resolved out of rapier's whole f32 acceleration, in
            // which it is about a tenth of the gravity term at the URDF
            // velocity limits: 10× the M and G bound.
            coriolis: 1e4 * EPS_F32,
            // Rapier integrates with a first-order (semi-implicit Euler)
            // scheme at SUBSTEP = 0.25 ms against RK4 at 1 ms (error
            // O(h⁴), negligible): its global error over T is at most about
            // (SUBSTEP / 2)·max|θ̈|·T = 1.25e-4 s × 30 rad/s² × 2 s = 7.5e-3 rad.
            passive_swing: SUBSTEP / 2.0 * OPEN_LOOP_ACC * OPEN_LOOP_T,
            multisine: SUBSTEP / 2.0 * OPEN_LOOP_ACC * OPEN_LOOP_T,
            // The tracking figures (docs/paper.md) are reported to 1e-5 rad: both
            // plants must give the same RMSE at that resolution; feedback
            // keeps the integrators' drift far below it.
            closed_loop: 1e-5,
            // `--against` (docs/validation.md, "Identification"), measured on
            // `identify-rapier`'s log: its own plant replays to 1.9e-3 /
            // 1.7e-3 rad RMS in 2 s windows (the estimated start
            // velocity's error and the 2e-4 rad noise, carried over the
            // window) and leaves 0.045 / 0.020 N·m of torque (noise
            // through the differences); a plant with a 10 % heavier thigh,
            // 1.7e-2 / 2.1e-2 rad and 0.33 N·m at the hip. Not derived:
            // the bounds sit between, about 3× from each, and a user's rig
            // (its noise, its log rate) may need its own.
            replay_angle: 5e-3,
            inverse_torque: 0.15,
        }
    }
}

/// A bad `--tolerance NAME=VALUE`.
#[derive(Debug, Error)]
#[error("--tolerance {0}")]
pub struct ToleranceError(pub String);

impl Tolerances {
    /// Applies `NAME=VALUE` (names as in [`Tolerances`]' fields).
    pub fn set(&mut self, spec: &str) -> Result<(), ToleranceError> {
        let (name, value) = spec
            .split_once('=')
            .ok_or_else(|| ToleranceError(format!("`{spec}`: expected NAME=VALUE")))?;
        let v: f64 = value
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| ToleranceError(format!("`{spec}`: `{value}` is not a number >= 0")))?;
        let slot = match name.trim() {
            "mass_matrix" => &mut self.mass_matrix,
            "gravity" => &mut self.gravity,
            "coriolis" => &mut self.coriolis,
            "passive_swing" => &mut self.passive_swing,
            "multisine" => &mut self.multisine,
            "closed_loop" => &mut self.closed_loop,
            "replay_angle" => &mut self.replay_angle,
            "inverse_torque" => &mut self.inverse_torque,
            other => {
                return Err(ToleranceError(format!(
                    "`{other}`: unknown check, expected one of mass_matrix, gravity, coriolis, passive_swing, multisine, closed_loop, replay_angle, inverse_torque"
                )))
            }
        };
        *slot = v;
        Ok(())
    }
}

/// One row of the report.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// `mass_matrix`, `gravity`, `coriolis`, `passive_swing`, `multisine`,
    /// `closed_loop`.
    pub name: &'static str,
    /// What the figure is.
    pub what: &'static str,
    /// The measured figure.
    pub figure: f64,
    /// The bound.
    pub tolerance: f64,
    /// figure ≤ tolerance.
    pub pass: bool,
}

impl Check {
    /// A check of `figure` against `tolerance`: passes when figure ≤
    /// tolerance (a NaN figure fails).
    pub fn new(name: &'static str, what: &'static str, figure: f64, tolerance: f64) -> Self {
        Self {
            name,
            what,
            figure,
            tolerance,
            pass: figure <= tolerance,
        }
    }
}

/// The terms at one pose, both models, for the documented units and signs.
#[derive(Debug, Clone, Serialize)]
pub struct TermSample {
    /// Pose (rad) and velocity (rad/s).
    pub theta: [f64; 2],
    /// Velocity, rad/s.
    pub theta_dot: [f64; 2],
    /// Analytic M, row-major, kg·m².
    pub m_analytic: [f64; 4],
    /// Rapier M, row-major, kg·m².
    pub m_rapier: [f64; 4],
    /// Analytic G, N·m.
    pub g_analytic: [f64; 2],
    /// Rapier G, N·m.
    pub g_rapier: [f64; 2],
    /// Analytic C·θ̇, N·m.
    pub c_analytic: [f64; 2],
    /// Rapier C·θ̇, N·m.
    pub c_rapier: [f64; 2],
}

/// An open-loop trajectory of both plants.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Trajectory {
    /// Time, s.
    pub t: Vec<f64>,
    /// Analytic `[hip, knee]`, rad.
    pub analytic: Vec<[f64; 2]>,
    /// Rapier `[hip, knee]`, rad.
    pub rapier: Vec<[f64; 2]>,
}

impl Trajectory {
    /// Max |θ_rapier − θ_analytic| over time and joints, rad.
    pub fn max_difference(&self) -> f64 {
        self.analytic
            .iter()
            .zip(&self.rapier)
            .flat_map(|(a, r)| [(a[0] - r[0]).abs(), (a[1] - r[1]).abs()])
            .fold(0.0, f64::max)
    }

    /// Writes a two-panel plot (hip over knee) of both plants' angles.
    pub fn png(&self, path: &Path, title: &str) -> Result<(), String> {
        let panels: Vec<Panel> = (0..2)
            .map(|j| Panel {
                title: ["hip θ1", "knee θ2"][j].to_string(),
                x_label: "t [s]".into(),
                y_label: "angle [rad]".into(),
                series: [
                    ("analytic (eq. 3-5)", &self.analytic),
                    ("rapier", &self.rapier),
                ]
                .into_iter()
                .map(|(name, q)| {
                    (
                        name.to_string(),
                        self.t.iter().zip(q).map(|(t, v)| (*t, v[j])).collect(),
                    )
                })
                .collect(),
                markers: false,
            })
            .collect();
        lines_png(path, title, &panels, 1)
    }

    /// CSV: `t,analytic_hip,analytic_knee,rapier_hip,rapier_knee`.
    pub fn csv(&self) -> String {
        let mut w = crate::table::Writer::new([
            "t",
            "analytic_hip",
            "analytic_knee",
            "rapier_hip",
            "rapier_knee",
        ]);
        for k in 0..self.t.len() {
            w.row([
                format!("{:.4}", self.t[k]),
                format!("{:.8}", self.analytic[k][0]),
                format!("{:.8}", self.analytic[k][1]),
                format!("{:.8}", self.rapier[k][0]),
                format!("{:.8}", self.rapier[k][1]),
            ]);
        }
        w.finish()
    }
}

/// Everything `testbed validate` measured.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Where the analytic parameters came from.
    pub params_source: String,
    /// The analytic parameters.
    pub params: TwoLinkParams,
    /// One row per check.
    pub checks: Vec<Check>,
    /// Terms at a few poses.
    pub samples: Vec<TermSample>,
    /// Closed loop: TSC-LADRC RMSE `[hip, knee]` on the analytic plant, rad.
    pub closed_loop_rmse_analytic: [f64; 2],
    /// Closed loop: TSC-LADRC RMSE `[hip, knee]` on the rapier plant, rad.
    pub closed_loop_rmse_rapier: [f64; 2],
    /// The passive swing.
    #[serde(skip)]
    pub passive_swing: Trajectory,
    /// The multi-sine drive.
    #[serde(skip)]
    pub multisine: Trajectory,
}

impl Report {
    /// True when every check passed.
    pub fn all_pass(&self) -> bool {
        self.checks.iter().all(|c| c.pass)
    }

    /// The console table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<14} {:>12} {:>10}  {:<4}  what\n",
            "check", "figure", "tolerance", ""
        );
        for c in &self.checks {
            s += &format!(
                "{:<14} {:>12.3e} {:>10.1e}  {:<4}  {}\n",
                c.name,
                c.figure,
                c.tolerance,
                if c.pass { "pass" } else { "FAIL" },
                c.what
            );
        }
        let (a, r) = (self.closed_loop_rmse_analytic, self.closed_loop_rmse_rapier);
        s += &format!(
            "closed loop, TSC-LADRC at load I, RMSE hip/knee: analytic {:.6}/{:.6} rad, rapier {:.6}/{:.6} rad\n",
            a[0], a[1], r[0], r[1]
        );
        s
    }
}

/// Rapier substeps per 1 ms step in the comparison. With 1 (the testbed's
/// default) the first-order integrator's phase drift makes the energetic
/// 2 s passive swing differ by 0.015 rad; 4 brings it to the value in
/// docs/validation.md.
const SUBSTEPS: usize = 4;

/// The model as the comparison needs it: no joint damping or friction, and
/// hip and knee without position limits (`continuous`), which the two-link
/// model does not have either; the passive swing crosses the knee's +5°.
fn bare_model(model: &ExoModel) -> ExoModel {
    let mut bare = model.clone();
    for j in &mut bare.robot.joints {
        j.dynamics = None;
        if j.name == "hip" || j.name == "knee" {
            j.joint_type = urdf_rs::JointType::Continuous;
        }
    }
    bare
}

/// The rapier side: ankle locked, no contact, no subject, no damping, no
/// hip or knee limits.
fn rapier_plant(
    model: &ExoModel,
    dt: f64,
    initial: (Vector2<f64>, Vector2<f64>),
) -> Result<RapierPlant, Error> {
    rapier_plant_with(model, dt, initial, DriveTrain::default())
}

/// [`rapier_plant`] with a drive train at the joints.
fn rapier_plant_with(
    model: &ExoModel,
    dt: f64,
    initial: (Vector2<f64>, Vector2<f64>),
    drive_train: DriveTrain,
) -> Result<RapierPlant, Error> {
    Ok(RapierPlant::new(RapierPlantConfig {
        solver_iterations: SUBSTEPS,
        drive_train,
        ..RapierPlantConfig::bare_exo(bare_model(model), dt, initial)
    })?)
}

/// Rapier's M(θ), by unit generalized forces at zero velocity, gravity off.
fn rapier_mass_matrix(p: &mut RapierPlant, q: Vector2<f64>) -> Matrix2<f64> {
    p.set_gravity(false);
    let mut minv = Matrix2::zeros();
    for k in 0..2 {
        p.set_state(q, Vector2::zeros());
        let mut e = Vector2::zeros();
        e[k] = 1.0;
        minv.set_column(k, &p.probe_acceleration(e));
    }
    minv.try_inverse().unwrap_or_else(Matrix2::zeros)
}

/// Runs every check.
pub fn validate(
    model: &ExoModel,
    params: &TwoLinkParams,
    params_source: &str,
    tol: &Tolerances,
) -> Result<Report, Error> {
    let lim = &model.limits;
    let Terms {
        m_err,
        g_rel,
        c_rel,
        samples,
    } = model_terms(model, params)?;

    // Open loop, 2 s, same torque profile and initial state on both plants.
    let q0 = Vector2::new(0.5 * lim.upper[0], 0.5 * lim.lower[1]);
    let swing = open_loop(model, params, (q0, Vector2::zeros()), &|_| Vector2::zeros())?;
    let multisine = open_loop(
        model,
        params,
        (Vector2::new(0.1, -0.4), Vector2::zeros()),
        &|t| {
            let g = params.gravity(&Vector2::new(0.1, -0.4));
            g + Vector2::new(
                2.0 * (TAU * 0.7 * t).sin() + 1.0 * (TAU * 1.9 * t).sin(),
                1.0 * (TAU * 1.1 * t).sin() + 0.5 * (TAU * 2.3 * t).sin(),
            )
        },
    )?;

    // Closed loop: TSC-LADRC at load I on both plants, same controller model.
    let (rmse_a, rmse_r) = closed_loop(model, params)?;
    let closed = (rmse_a[0] - rmse_r[0])
        .abs()
        .max((rmse_a[1] - rmse_r[1]).abs());

    let check = Check::new;
    Ok(Report {
        params_source: params_source.to_string(),
        params: *params,
        checks: vec![
            check(
                "mass_matrix",
                "max relative error of an M entry over 49 poses",
                m_err,
                tol.mass_matrix,
            ),
            check(
                "gravity",
                "max |ΔG| / max |G| over 49 poses",
                g_rel,
                tol.gravity,
            ),
            check(
                "coriolis",
                "max |Δ(Cθ̇)| / max |Cθ̇| over 49 poses × 3 velocities",
                c_rel,
                tol.coriolis,
            ),
            check(
                "passive_swing",
                "max |Δθ| over 2 s, zero torque, rad",
                swing.max_difference(),
                tol.passive_swing,
            ),
            check(
                "multisine",
                "max |Δθ| over 2 s, multi-sine torque, rad",
                multisine.max_difference(),
                tol.multisine,
            ),
            check(
                "closed_loop",
                "|ΔRMSE| of TSC-LADRC at load I, rad",
                closed,
                tol.closed_loop,
            ),
        ],
        samples,
        closed_loop_rmse_analytic: rmse_a,
        closed_loop_rmse_rapier: rmse_r,
        passive_swing: swing,
        multisine,
    })
}

/// The model terms compared pose by pose: the worst relative error of an
/// M entry, of G and of C·θ̇, and two poses' terms for the report.
struct Terms {
    m_err: f64,
    g_rel: f64,
    c_rel: f64,
    samples: Vec<TermSample>,
}

/// M, G and C·θ̇ of `params` against rapier's over a 7 × 7 grid of the
/// joint ranges (C at 3 velocities per pose).
fn model_terms(model: &ExoModel, params: &TwoLinkParams) -> Result<Terms, Error> {
    let lim = &model.limits;
    let mut p = rapier_plant(model, 1e-3, (Vector2::zeros(), Vector2::zeros()))?;
    // The Coriolis probe integrates semi-implicitly; a tiny step keeps that
    // from biasing the acceleration.
    let mut pc = rapier_plant(model, 1e-5, (Vector2::zeros(), Vector2::zeros()))?;

    let n = 7;
    let grid = |i: usize, j: usize| {
        let f = |k: usize, a: f64, b: f64| a + (b - a) * k as f64 / (n - 1) as f64;
        Vector2::new(
            f(i, lim.lower[0], lim.upper[0]),
            f(j, lim.lower[1], lim.upper[1]),
        )
    };
    let vmax = Vector2::new(lim.velocity[0], lim.velocity[1]);
    let velocities = [
        Vector2::new(vmax[0], vmax[1]),
        Vector2::new(vmax[0], -vmax[1]),
        Vector2::new(-0.5 * vmax[0], 0.7 * vmax[1]),
    ];
    let (mut m_err, mut g_err, mut g_scale, mut c_err, mut c_scale) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut samples = vec![];
    for i in 0..n {
        for j in 0..n {
            let q = grid(i, j);
            let ma = params.mass_matrix(&q);
            let mr = rapier_mass_matrix(&mut p, q);
            for k in 0..4 {
                m_err = m_err.max(((mr[k] - ma[k]) / ma[k]).abs());
            }
            // G: what it takes to hold the pose, from the free acceleration.
            p.set_gravity(true);
            p.set_state(q, Vector2::zeros());
            let gr = -(mr * p.probe_acceleration(Vector2::zeros()));
            let ga = params.gravity(&q);
            g_err = g_err.max((gr - ga).amax());
            g_scale = g_scale.max(ga.amax());
            // C·θ̇: the free acceleration at speed, gravity off, minus M.
            let mrc = rapier_mass_matrix(&mut pc, q);
            pc.set_gravity(false);
            let mut last_c = (Vector2::zeros(), Vector2::zeros(), Vector2::zeros());
            for qd in velocities {
                pc.set_state(q, qd);
                let cr = -(mrc * pc.probe_acceleration(Vector2::zeros()));
                let ca = params.coriolis_times(&q, &qd, &qd);
                c_err = c_err.max((cr - ca).amax());
                c_scale = c_scale.max(ca.amax());
                last_c = (qd, ca, cr);
            }
            if (i, j) == (n / 2 + 1, n / 2) || (i, j) == (n - 1, 1) {
                let (qd, ca, cr) = last_c;
                samples.push(TermSample {
                    theta: q.into(),
                    theta_dot: qd.into(),
                    m_analytic: [ma[(0, 0)], ma[(0, 1)], ma[(1, 0)], ma[(1, 1)]],
                    m_rapier: [mr[(0, 0)], mr[(0, 1)], mr[(1, 0)], mr[(1, 1)]],
                    g_analytic: ga.into(),
                    g_rapier: gr.into(),
                    c_analytic: ca.into(),
                    c_rapier: cr.into(),
                });
            }
        }
    }
    Ok(Terms {
        m_err,
        g_rel: g_err / g_scale.max(1e-9),
        c_rel: c_err / c_scale.max(1e-9),
        samples,
    })
}

/// Drives both plants with `tau(t)` for 2 s at 1 ms, sampled every 10 ms.
fn open_loop(
    model: &ExoModel,
    params: &TwoLinkParams,
    initial: (Vector2<f64>, Vector2<f64>),
    tau: &dyn Fn(f64) -> Vector2<f64>,
) -> Result<Trajectory, Error> {
    let ideal = DriveTrain::default();
    open_loop_with(model, params, initial, tau, [ideal, ideal])
}

/// [`open_loop`] with drive trains `[analytic, rapier]`: the command `tau`
/// is then the drives' (a voltage, for a raw voltage drive).
fn open_loop_with(
    model: &ExoModel,
    params: &TwoLinkParams,
    initial: (Vector2<f64>, Vector2<f64>),
    tau: &dyn Fn(f64) -> Vector2<f64>,
    [analytic_drive, rapier_drive]: [DriveTrain; 2],
) -> Result<Trajectory, Error> {
    let mut analytic = AnalyticPlant::new(AnalyticPlantConfig {
        drive_train: analytic_drive,
        ..AnalyticPlantConfig::bare(*params, model.limits, 1e-3, initial)
    });
    let mut rapier = rapier_plant_with(model, 1e-3, initial, rapier_drive)?;
    let mut tr = Trajectory::default();
    let plant_err = |e| Error::Plant {
        controller: "validate".to_string(),
        error: e,
    };
    analytic.activate().map_err(plant_err)?;
    rapier.activate().map_err(plant_err)?;
    for k in 0..=2000u32 {
        let t = k as f64 * 1e-3;
        if k.is_multiple_of(10) {
            tr.t.push(t);
            tr.analytic.push(analytic.state().0.into());
            tr.rapier.push(rapier.state().0.into());
        }
        if k == 2000 {
            break;
        }
        let u = tau(t);
        analytic.write(&Command::torque(u)).map_err(plant_err)?;
        rapier.write(&Command::torque(u)).map_err(plant_err)?;
        analytic.advance(1e-3).map_err(plant_err)?;
        rapier.advance(1e-3).map_err(plant_err)?;
    }
    Ok(tr)
}

/// TSC-LADRC at load I (the paper's simulation) with `params` as the
/// controller's model, on both plants: RMSE `[hip, knee]` of each.
fn closed_loop(model: &ExoModel, params: &TwoLinkParams) -> Result<([f64; 2], [f64; 2]), Error> {
    let text = include_str!("../../scenarios/paper-sim-load-I.toml");
    let mut sc = Scenario::from_toml(
        text,
        "embedded:scenarios/paper-sim-load-I.toml",
        None,
        "paper-sim-load-I",
    )?;
    let mut m = bare_model(model);
    m.params = *params;
    let (_, reference) = sc.load_reference(None)?;
    let mut rmse = [[0.0; 2]; 2];
    for (k, kind) in [PlantKind::Analytic, PlantKind::Rapier]
        .into_iter()
        .enumerate()
    {
        sc.plant.kind = kind;
        let runs = run_scenario(&sc, &m, &reference, &[ControllerName::TSC_LADRC])?;
        let Some(metrics) = &runs[0].metrics else {
            let why = runs[0]
                .stop
                .as_ref()
                .map_or_else(String::new, |s| s.to_string());
            return Err(Error::Stopped(vec![(
                "validate closed loop".to_string(),
                why,
            )]));
        };
        rmse[k] = metrics.joints.map(|j| j.rmse);
    }
    Ok((rmse[0], rmse[1]))
}

/// The drive-train checks of `testbed validate --scenario` (a scenario
/// with `[actuator]`): rapier with `rapier_motors` against the analytic
/// model with `analytic_motors` (the same, unless a test perturbs one):
/// - `m_with_armature`: M with the reflected inertia, 9 poses, max
///   relative error of an entry (the bare M check's tolerance);
/// - `voltage_step`: 2 s open loop from a pose with a constant voltage on
///   each winding, max |Δθ| (the passive swing's tolerance);
/// - `back_emf_swing`: 2 s swing from a raised pose with the windings at
///   0 V, braked by the back-EMF and the gear's friction, max |Δθ| (the
///   passive swing's tolerance).
///
/// Each joint's motor is driven in voltage, raw, whatever the scenario's
/// drive: the checks are of the physics, not the command path.
pub fn validate_drive_train(
    model: &ExoModel,
    params: &TwoLinkParams,
    rapier_motors: [Option<Motor>; 2],
    analytic_motors: [Option<Motor>; 2],
    tol: &Tolerances,
) -> Result<Vec<Check>, Error> {
    let voltage = |m: [Option<Motor>; 2]| {
        DriveTrain::new(m.map(|m| {
            m.map(|mut m| {
                m.drive = DriveMode::Voltage;
                m.command = CommandReading::Raw;
                m
            })
        }))
    };
    let (dr, da) = (voltage(rapier_motors), voltage(analytic_motors));
    let mut with_armature = *params;
    with_armature.armature = da.armature();
    // M: rapier's (armature on its DoFs) against the analytic one's.
    let lim = &model.limits;
    let mut p = rapier_plant_with(model, 1e-3, (Vector2::zeros(), Vector2::zeros()), dr)?;
    let mut m_err = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let f = |k: usize, a: f64, b: f64| a + (b - a) * (k as f64 + 0.5) / 3.0;
            let q = Vector2::new(
                f(i, lim.lower[0], lim.upper[0]),
                f(j, lim.lower[1], lim.upper[1]),
            );
            let ma = with_armature.mass_matrix(&q);
            let mr = rapier_mass_matrix(&mut p, q);
            for k in 0..4 {
                m_err = m_err.max(((mr[k] - ma[k]) / ma[k]).abs());
            }
        }
    }
    let q0 = Vector2::new(0.5 * lim.upper[0], 0.5 * lim.lower[1]);
    let step = open_loop_with(
        model,
        params,
        (Vector2::new(0.1, -0.4), Vector2::zeros()),
        &|_| Vector2::new(3.0, -2.0),
        [da, dr],
    )?;
    let swing = open_loop_with(
        model,
        params,
        (q0, Vector2::zeros()),
        &|_| Vector2::zeros(),
        [da, dr],
    )?;
    let check = Check::new;
    Ok(vec![
        check(
            "m_with_armature",
            "max relative error of an M entry with the reflected rotor inertia, 9 poses",
            m_err,
            tol.mass_matrix,
        ),
        check(
            "voltage_step",
            "max |Δθ| over 2 s, 3 V / −2 V on the windings, rad",
            step.max_difference(),
            tol.passive_swing,
        ),
        check(
            "back_emf_swing",
            "max |Δθ| over 2 s, windings at 0 V (back-EMF and gear friction), rad",
            swing.max_difference(),
            tol.passive_swing,
        ),
    ])
}
