//! The plants a scenario sets up (analytic or rapier, with the subject, the
//! patient and the drive train) and their initial state.

use super::plans::{build_plan, initial_state};
use crate::error::Error;
use crate::model::{limb_params, nominal_params, Dynamics, ExoModel, LinkChain, TwoLinkParams};
use crate::plant::{
    AnalyticPlant, AnalyticPlantConfig, Disturbances, DriveTrain, PatientLimb, RapierPlant,
    RapierPlantConfig, Simulation, VoluntaryProfile, Window,
};
use crate::reference::GaitReference;
use crate::runtime::Plan;
use crate::scenario::{PlantKind, Scenario};

/// Builds the scenario's plant. Every call gives an identical plant (same
/// disturbances, same noise seed), so controllers are compared fairly.
pub fn build_plant(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
) -> Result<Box<dyn Simulation>, Error> {
    sc.check_plant()?;
    // The exercise's disturbances act during the trajectory, on its clock.
    let plan = build_plan(sc, model, reference);
    let h = sc.time.sample_time;
    let start = plan.soft_start() as f64 * h;
    let disturbances = Disturbances {
        interaction: sc.disturbance.interaction,
        load: sc.disturbance.load.torque(),
        window: Window {
            start,
            end: start + plan.track as f64 * h,
        },
        fade: crate::plant::Fade::NEVER,
    };
    let initial = initial_state(sc, reference);
    let patient = build_patient(sc, model, reference, &plan, disturbances.window)?;
    let drive_train = DriveTrain::new(
        sc.actuator
            .resolve()
            .map_err(|(field, message)| sc.field_err(&field, message))?,
    );
    Ok(match sc.plant.kind {
        PlantKind::Analytic => Box::new(AnalyticPlant::new(AnalyticPlantConfig {
            params: TwoLinkParams {
                armature: sc.plant.armature,
                ..model
                    .params
                    .scaled(sc.plant.mass_scale, sc.plant.inertia_scale)
            },
            limits: model.limits,
            physics_dt: sc.plant.physics_dt,
            disturbances,
            friction: sc.plant.friction,
            sensor: sc.sensors,
            initial,
            kinematics: Some(LinkChain::from_robot(&model.robot)),
            drive_train,
            patient,
        })),
        PlantKind::Rapier => Box::new(stable_straps(
            sc,
            RapierPlant::new(RapierPlantConfig {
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
                drive_train,
                armature: sc.plant.armature,
                patient,
            })?,
        )?),
    })
}

/// `plant`, if its straps are stable within the most substeps
/// ([`crate::plant::StrapStability::substeps`]); else the scenario is
/// refused, naming the keys that set the straps' stability.
fn stable_straps(sc: &Scenario, plant: RapierPlant) -> Result<RapierPlant, Error> {
    let s = plant.strap_stability();
    if s.substeps().is_some() {
        return Ok(plant);
    }
    Err(sc
        .field_err(
            "human",
            format!(
                "the straps would be unstable: their spring-dampers against the limb's and the exo's inertia reach σ = {:.2} at plant.physics_dt = {} s, and even {} substeps leave {:.2} (at most {}; docs/scenarios.md, \"[human]\"): lower human.strap_damping, strap_rotational_damping, strap_stiffness or strap_rotational_stiffness, or plant.physics_dt (human.height_m and mass_kg set the inertia)",
                s.at(1),
                sc.plant.physics_dt,
                crate::plant::MAX_STRAP_SUBSTEPS,
                s.at(crate::plant::MAX_STRAP_SUBSTEPS),
                crate::plant::STRAP_STABILITY_LIMIT
            ),
        )
        .into())
}

/// The scenario's `[patient]` in a plant, if it has one: its voluntary
/// effort follows a healthy person's joint torques for the plan's
/// trajectory (the limb's inverse dynamics, M_l θ̈r + C_l θ̇r + G_l, with
/// Winter's segments of `[human]` or of its defaults), over the exercise
/// `window`.
pub fn build_patient(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
    plan: &Plan,
    window: Window,
) -> Result<Option<PatientLimb>, Error> {
    let Some(spec) = sc.patient.clone() else {
        return Ok(None);
    };
    let human = sc.human.unwrap_or_default();
    let limb = limb_params(&human, model.params.l1, model.params.l2);
    let (torque, theta) = plan
        .window()
        .map(|k| {
            let r = plan.at(k, reference).0;
            let tau = limb.mass_matrix(&r.theta) * r.theta_ddot
                + limb.coriolis_times(&r.theta, &r.theta_dot, &r.theta_dot)
                + limb.gravity(&r.theta);
            (<[f64; 2]>::from(tau), <[f64; 2]>::from(r.theta))
        })
        .unzip();
    if spec.effort.slacks() && reference.cycle().is_none() {
        return Err(sc
            .field_err(
                "patient.effort.retention",
                "slacking moves the effort level from one gait cycle to the next, and this reference is not periodic (a span fit has no cycle): leave retention at 1 and error_gain at 0, or use a periodic reference".to_string(),
            )
            .into());
    }
    let voluntary = VoluntaryProfile {
        h: plan.h,
        torque,
        theta,
        period: reference.cycle().unwrap_or(0.0),
    };
    Ok(Some(PatientLimb::new(
        spec,
        sc.plant.physics_dt,
        voluntary,
        window,
        &human,
    )?))
}

/// The scenario's plant as the two-link model sees it: the exo's URDF
/// parameters with `[plant]` mass and inertia multipliers, the armature of
/// `[plant] armature` and of the `[actuator]` drive trains, and a rigidly
/// attached `[human]` limb lumped into the links (Winter's segments, the
/// foot's forward offset ignored, as in [`nominal_params`]); its joint
/// friction is `[plant.friction]` (a drive train's gear friction is not
/// included). A strapped limb is its own body, not in these.
pub fn plant_model(sc: &Scenario, model: &ExoModel) -> (TwoLinkParams, crate::scenario::Friction) {
    let exo = model
        .params
        .scaled(sc.plant.mass_scale, sc.plant.inertia_scale);
    let rigid = sc
        .human
        .filter(|h| h.attach == crate::scenario::Attachment::Rigid)
        .map(|h| crate::scenario::HumanSpec {
            in_controller_model: true,
            ..h
        });
    let mut p = nominal_params(exo, rigid.as_ref());
    let drive = DriveTrain::new(sc.actuator.resolve().unwrap_or_default()).armature();
    for ((a, plant), drive) in p.armature.iter_mut().zip(sc.plant.armature).zip(drive) {
        *a = plant + drive;
    }
    (p, sc.plant.friction)
}
