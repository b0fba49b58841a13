//! `testbed validate`: the analytic two-link model (eq. 3-5) against the
//! rapier model of the same URDF, term by term and trajectory by trajectory.
//!
//! Both sides use the convention of [`crate::model`]: angles in rad about the
//! joint axis `0 -1 0`, positive forward; M in kg·m², G and C·θ̇ in N·m, as
//! the generalized forces of eq. (1) (M θ̈ + C θ̇ + G = τ). The rapier side
//! has the ankle locked, no contact, no subject, no joint damping.

mod against;
mod report;
mod tolerances;

pub use against::{against, Against, AgainstOptions, ReplayModel};
pub use report::{Check, Report, TermSample, Trajectory};
use tolerances::SUBSTEPS;
pub use tolerances::{ToleranceError, Tolerances};

use std::f64::consts::TAU;

use nalgebra::{Matrix2, Vector2};

use crate::error::Error;
use crate::model::{Dynamics, ExoModel, TwoLinkParams};
use crate::plant::{
    Actuator, AnalyticPlant, AnalyticPlantConfig, Command, DriveTrain, RapierPlant,
    RapierPlantConfig, Simulation,
};
use crate::scenario::ControllerName;
use crate::scenario::{CommandReading, DriveMode, Motor};
use crate::scenario::{PlantKind, Scenario};
use crate::setup::run_scenario;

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
