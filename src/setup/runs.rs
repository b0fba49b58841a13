//! The runs of a scenario: every controller on identical plants
//! ([`run_scenario`]), checked first ([`check_run`]).

use super::controllers::build_controller;
use super::monitor::{build_monitor, check_torque_need};
use super::plans::build_plan;
use super::plants::build_plant;
use crate::control::Controller;
use crate::error::Error;
use crate::metrics::RunMetrics;
use crate::model::ExoModel;
use crate::plant::Simulation;
use crate::reference::GaitReference;
use crate::runtime::{
    check_plan, run_loop_with, Backend, LoopOutcome, LoopParts, Plan, RunResult, SimClock,
};
use crate::safety::SafetyLimits;
use crate::scenario::{ControllerName, Scenario};

/// Runs every controller in `controllers` on fresh, identical plants.
pub fn run_scenario(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
    controllers: &[ControllerName],
) -> Result<Vec<RunResult>, Error> {
    run_scenario_with_poses(sc, model, reference, controllers, 0)
}

/// [`run_scenario`], with body poses every `pose_every`-th sample (for
/// recordings; 0: none). Before anything moves, the scenario's numbers are
/// checked against the model ([`Scenario::check_against`]) and the whole
/// plan, soft moves and trajectory, against the monitor's limits
/// ([`check_plan`]): an infeasible one is an input error. A run that stops
/// early is kept, with its [`RunResult::stop`].
pub fn run_scenario_with_poses(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
    controllers: &[ControllerName],
    pose_every: usize,
) -> Result<Vec<RunResult>, Error> {
    let never = crate::runtime::OperatorStop::new();
    run_scenario_until(sc, model, reference, controllers, pose_every, &never)
}

/// The checks [`run_scenario_until`] makes before anything moves: the
/// scenario against the model, and the whole plan (rest pose, soft moves,
/// trajectory) against the monitor's limits; the plan they passed.
/// Callers that must prepare something first (an output directory) run it
/// before.
pub fn check_run(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
) -> Result<Plan, Error> {
    sc.check_against(model)?;
    let limits = SafetyLimits::new(&model.limits, &sc.safety);
    let plan = build_plan(sc, model, reference);
    check_plan(&plan, reference, &limits)?;
    if !sc.safety.allow_saturation {
        check_torque_need(sc, model, reference)?;
    }
    Ok(plan)
}

/// [`run_scenario_with_poses`], until the operator stops it: the run going
/// on when `operator` gets a request stops as a deploy would
/// ([`crate::runtime::run_loop_with`]), and no further controller begins.
/// The runs that began, in order.
pub fn run_scenario_until(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
    controllers: &[ControllerName],
    pose_every: usize,
    operator: &crate::runtime::OperatorStop,
) -> Result<Vec<RunResult>, Error> {
    let plan = check_run(sc, model, reference)?;
    controllers
        .iter()
        .take_while(|_| operator.request().is_none())
        .map(|kind| {
            let mut ctrl = build_controller(kind, sc, model)?;
            run_controller(
                sc,
                model,
                reference,
                &plan,
                (kind.clone(), ctrl.as_mut()),
                pose_every,
                operator,
            )
        })
        .collect()
}

/// One controller's run on a fresh plant of the scenario, on the plan
/// [`check_run`] passed: what [`run_scenario_until`] does for each of its
/// controllers, for a controller built elsewhere (a Python object, say),
/// recorded under `name`.
pub fn run_controller(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
    plan: &Plan,
    (name, ctrl): (ControllerName, &mut dyn Controller),
    pose_every: usize,
    operator: &crate::runtime::OperatorStop,
) -> Result<RunResult, Error> {
    let mut plant = build_plant(sc, model, reference)?;
    let mut monitor = build_monitor(sc, model);
    let shapes = plant.body_shapes();
    let LoopOutcome {
        trace,
        stop,
        during,
    } = run_loop_with(
        Backend::Simulated(plant.as_mut()),
        LoopParts {
            controller: ctrl,
            monitor: &mut monitor,
            reference,
            plan,
            pose_every,
        },
        &mut SimClock,
        operator,
        None,
    )?;
    let (metrics, partial) = RunMetrics::scored(&trace, stop.is_some(), sc.time.settle_window);
    // The name it runs under is the registered one, whatever the
    // controller calls itself (one registered twice, under two names).
    let controller_info = crate::control::ControllerInfo {
        controller: name.to_string(),
        ..ctrl.info()
    };
    Ok(RunResult {
        controller: name,
        trace,
        metrics,
        partial,
        controller_info,
        shapes,
        drive_train: !sc.actuator.is_ideal(),
        stop,
        during,
    })
}
