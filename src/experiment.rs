//! The control loop, written once for every [`Actuator`], and the runs of a
//! scenario.

use nalgebra::Vector2;

use crate::control::{Controller, ControllerInfo, ControllerKind, Pid, Tsc, TscLadrc, ZeroTorque};
use crate::error::Error;
use crate::metrics::RunMetrics;
use crate::model::{ExoModel, LinkChain, TwoLinkParams};
use crate::plant::{
    winter_segments, Actuator, AnalyticPlant, AnalyticPlantConfig, BodyShape, Disturbances,
    PlantError, RapierPlant, RapierPlantConfig,
};
use crate::reference::GaitReference;
use crate::scenario::{PlantKind, Scenario};
use crate::trace::Trace;

/// Runs `controller` on `plant` for `duration` s at sample time `h`:
/// measure, update, command, advance, `round(duration / h)` times.
pub fn run_loop(
    plant: &mut dyn Actuator,
    controller: &mut dyn Controller,
    reference: &GaitReference,
    h: f64,
    duration: f64,
) -> Result<Trace, PlantError> {
    run_loop_with_poses(plant, controller, reference, h, duration, 0)
}

/// [`run_loop`], also taking the plant's body poses at every
/// `pose_every`-th sample (0: never), at the time of the measurement.
pub fn run_loop_with_poses(
    plant: &mut dyn Actuator,
    controller: &mut dyn Controller,
    reference: &GaitReference,
    h: f64,
    duration: f64,
    pose_every: usize,
) -> Result<Trace, PlantError> {
    let n = (duration / h).round() as usize;
    let mut tr = Trace {
        sample_time: h,
        t: Vec::with_capacity(n),
        theta_r: Vec::with_capacity(n),
        theta: Vec::with_capacity(n),
        e: Vec::with_capacity(n),
        tau: Vec::with_capacity(n),
        dhat: Vec::with_capacity(n),
        tau_hr: Vec::with_capacity(n),
        foot_force: Vec::with_capacity(n),
        poses: Vec::new(),
        pose_every,
    };
    controller.reset();
    for k in 0..n {
        if pose_every > 0 && k.is_multiple_of(pose_every) {
            tr.poses.push(plant.body_poses());
        }
        let m = plant.measure();
        let r = reference.sample(m.t);
        let tau = controller.update(m.t, &r, &m);
        plant.command(tau);
        tr.t.push(m.t);
        tr.theta_r.push(r.theta.into());
        tr.theta.push(m.theta.into());
        tr.e.push((r.theta - m.theta).into());
        tr.tau.push(tau.into());
        tr.dhat
            .push(controller.disturbance_estimate().map(Into::into));
        tr.tau_hr.push(m.tau_hr.into());
        tr.foot_force.push(m.foot_normal_force);
        plant.advance(h)?;
    }
    Ok(tr)
}

/// One controller's run of a scenario.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Which controller.
    pub controller: ControllerKind,
    /// The time series.
    pub trace: Trace,
    /// Its metrics.
    pub metrics: RunMetrics,
    /// The parameters of the controller as built ([`Controller::info`]).
    pub controller_info: ControllerInfo,
    /// The shapes of the plant's non-URDF bodies as built
    /// ([`Actuator::body_shapes`]).
    pub shapes: Vec<BodyShape>,
}

/// The controllers' nominal two-link model: the bare exo from the URDF, or
/// with the subject's limb lumped in when `[human] in_controller_model` is
/// set (thigh into link 1; shank and foot into link 2, the foot's forward
/// offset ignored).
pub fn nominal_params(sc: &Scenario, model: &ExoModel) -> TwoLinkParams {
    let mut p = model.params;
    if let Some(h) = sc.human.filter(|h| h.in_controller_model) {
        for seg in winter_segments(h.mass_kg, h.height_m) {
            let (m, i) = (seg.mass, seg.inertia);
            if seg.exo_link == 0 {
                let d = (p.m1 * p.d1 + m * seg.com_depth) / (p.m1 + m);
                p.i1 += p.m1 * (p.d1 - d).powi(2) + i + m * (seg.com_depth - d).powi(2);
                p.m1 += m;
                p.d1 = d;
            } else {
                let depth = if seg.exo_link == 1 {
                    seg.com_depth
                } else {
                    p.l2 + seg.com_depth
                };
                let d = (p.m2 * p.d2 + m * depth) / (p.m2 + m);
                p.i2 += p.m2 * (p.d2 - d).powi(2) + i + m * (depth - d).powi(2);
                p.m2 += m;
                p.d2 = d;
            }
        }
    }
    p
}

/// Builds a controller of `kind` from the scenario's gains, the nominal
/// model ([`nominal_params`]) and the URDF effort limits.
pub fn build_controller(
    kind: ControllerKind,
    sc: &Scenario,
    model: &ExoModel,
) -> Box<dyn Controller> {
    let h = sc.time.sample_time;
    let effort = model.limits.effort;
    let nominal = nominal_params(sc, model);
    match kind {
        ControllerKind::TscLadrc => Box::new(TscLadrc::new(nominal, sc.tsc_ladrc, h, effort)),
        ControllerKind::Tsc => Box::new(Tsc::new(nominal, sc.tsc, h, effort)),
        ControllerKind::Pid => Box::new(Pid::new(sc.pid, h, effort)),
        ControllerKind::Zero => Box::new(ZeroTorque),
    }
}

/// Builds the scenario's plant. Every call gives an identical plant (same
/// disturbances, same noise seed), so controllers are compared fairly.
pub fn build_plant(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
) -> Result<Box<dyn Actuator>, Error> {
    sc.check_plant()?;
    let r0 = reference.sample(0.0);
    let disturbances = Disturbances {
        interaction: sc.disturbance.interaction,
        load: sc.disturbance.load.torque(),
    };
    // `[initial_state]`, else at rest on the reference's first pose.
    let initial = match sc.initial_state {
        Some(s) => (Vector2::from(s.theta), Vector2::from(s.theta_dot)),
        None => (r0.theta, Vector2::zeros()),
    };
    Ok(match sc.plant.kind {
        PlantKind::Analytic => Box::new(AnalyticPlant::new(AnalyticPlantConfig {
            params: model
                .params
                .scaled(sc.plant.mass_scale, sc.plant.inertia_scale),
            limits: model.limits,
            physics_dt: sc.plant.physics_dt,
            disturbances,
            friction: sc.plant.friction,
            sensor: sc.sensors,
            initial,
            kinematics: Some(LinkChain::from_robot(&model.robot)),
        })),
        PlantKind::Rapier => Box::new(RapierPlant::new(RapierPlantConfig {
            model: model.clone(),
            mass_scale: sc.plant.mass_scale,
            inertia_scale: sc.plant.inertia_scale,
            physics_dt: sc.plant.physics_dt,
            solver_iterations: sc.plant.solver_iterations,
            disturbances,
            friction: sc.plant.friction,
            sensor: sc.sensors,
            initial,
            ankle: sc.ankle,
            human: sc.human,
            contact: sc.contact,
        })?),
    })
}

/// Runs every controller in `controllers` on fresh, identical plants.
pub fn run_scenario(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
    controllers: &[ControllerKind],
) -> Result<Vec<RunResult>, Error> {
    run_scenario_with_poses(sc, model, reference, controllers, 0)
}

/// [`run_scenario`], with body poses every `pose_every`-th sample (for
/// recordings; 0: none).
pub fn run_scenario_with_poses(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
    controllers: &[ControllerKind],
    pose_every: usize,
) -> Result<Vec<RunResult>, Error> {
    controllers
        .iter()
        .map(|&kind| {
            let mut plant = build_plant(sc, model, reference)?;
            let mut ctrl = build_controller(kind, sc, model);
            let shapes = plant.body_shapes();
            let trace = run_loop_with_poses(
                plant.as_mut(),
                ctrl.as_mut(),
                reference,
                sc.time.sample_time,
                reference.duration(),
                pose_every,
            )
            .map_err(|e| Error::from((kind, e)))?;
            let metrics = RunMetrics::of(&trace, sc.time.settle_window);
            Ok(RunResult {
                controller: kind,
                trace,
                metrics,
                controller_info: ctrl.info(),
                shapes,
            })
        })
        .collect()
}
