//! The controllers' side of a scenario: their nominal model (eq. 3-5) and
//! a controller built by name through the registry.

use crate::control::{BuildContext, Controller, Registry};
use crate::model::{model_from_file, nominal_params, ExoModel, TwoLinkParams};
use crate::scenario::{ControllerName, Scenario, ScenarioError};

/// The controllers' nominal two-link model: the file of `[model] params`
/// as it is; else the URDF's lumping ([`nominal_params`], with the limb
/// when `[human] in_controller_model`) and the reflected inertia of every
/// `[actuator]` drive train with `in_controller_model`.
pub fn nominal_model(sc: &Scenario, model: &ExoModel) -> Result<TwoLinkParams, ScenarioError> {
    if let Some(path) = sc.model_params_path() {
        return Ok(model_from_file(&path)?.0);
    }
    let mut nominal = nominal_params(model.params, sc.human.as_ref());
    // A drive train the scenario puts in the controllers' model: its
    // reflected inertia on M̂'s diagonal. Resolved already by validation.
    if let Ok(motors) = sc.actuator.resolve() {
        for (a, m) in nominal.armature.iter_mut().zip(motors) {
            if let Some(m) = m.filter(|m| m.in_controller_model) {
                *a += m.armature();
            }
        }
    }
    Ok(nominal)
}

/// Builds the controller `name` as the process's registry
/// ([`Registry::current`]) makes it: from the scenario's
/// `[controller.NAME]`, the nominal model ([`nominal_model`]) and the URDF
/// effort limits.
pub fn build_controller(
    name: &ControllerName,
    sc: &Scenario,
    model: &ExoModel,
) -> Result<Box<dyn Controller>, ScenarioError> {
    let ctx = BuildContext {
        sample_time: sc.time.sample_time,
        effort_limits: model.limits.effort,
        nominal: nominal_model(sc, model)?,
    };
    Registry::current().build(name, sc, &ctx)
}
