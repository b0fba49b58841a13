//! What the loop drives ([`Backend`]: hardware, or a simulation it
//! advances), and what it checks of one before the drives are enabled:
//! its interfaces against the controller's needs, the leg where the plan
//! starts ([`preflight`]).

use super::operator::OperatorStop;
use super::Plan;
use crate::control::Controller;
use crate::error::Error;
use crate::plant::{Actuator, ActuatorError, Command, Interfaces, Measurement, Simulation};
use crate::scenario::JOINTS;

use super::stop::Stop;

/// What the loop drives: hardware, whose time passes by itself, or a
/// simulation, which the loop advances by each tick's elapsed time.
pub enum Backend<'a> {
    /// A rig (or a scripted stand-in for one): the hardware seam only.
    Hardware(&'a mut dyn Actuator),
    /// A simulated plant.
    Simulated(&'a mut dyn Simulation),
}

impl Backend<'_> {
    /// The hardware seam.
    pub fn actuator(&mut self) -> &mut dyn Actuator {
        match self {
            Backend::Hardware(a) => &mut **a,
            Backend::Simulated(s) => &mut **s,
        }
    }

    pub(super) fn interfaces(&self) -> Interfaces {
        match self {
            Backend::Hardware(a) => a.interfaces(),
            Backend::Simulated(s) => s.interfaces(),
        }
    }

    pub(super) fn advance(&mut self, dt: f64) -> Result<(), ActuatorError> {
        match self {
            Backend::Hardware(_) => Ok(()),
            Backend::Simulated(s) => s.advance(dt),
        }
    }

    /// A controlled stop began at `t` s, its move to rest `over` s long:
    /// a simulation's disturbances fade over it
    /// ([`Simulation::end_exercise`]); a rig has none of its own.
    pub(super) fn end_exercise(&mut self, t: f64, over: f64) {
        if let Backend::Simulated(s) = self {
            s.end_exercise(crate::plant::Fade { start: t, over });
        }
    }

    pub(super) fn body_poses(&self) -> Vec<crate::model::BodyPose> {
        match self {
            Backend::Hardware(_) => Vec::new(),
            Backend::Simulated(s) => s.body_poses(),
        }
    }

    pub(super) fn electrical_energy(&self) -> Option<[f64; 2]> {
        match self {
            Backend::Hardware(_) => None,
            Backend::Simulated(s) => s.electrical_energy(),
        }
    }

    pub(super) fn patient_torque(&self) -> Option<crate::plant::PatientTorque> {
        match self {
            Backend::Hardware(_) => None,
            Backend::Simulated(s) => s.patient_torque(),
        }
    }
}

/// Enables the backend's drives, unless the operator asked for a stop
/// first (then they are never enabled); an enabling that ended without
/// the drives (link-lost) while the operator asked for a stop (a rig told
/// to stop while it enabled) is the operator's stop too. `None` when the
/// drives are on.
pub(super) fn activate(backend: &mut Backend<'_>, operator: &OperatorStop) -> Option<Stop> {
    let asked = |r: Option<super::Request>| {
        r.map(|r| Stop::Operator {
            signal: r.signal,
            controlled: false,
            t: 0.0,
            before_enable: true,
        })
    };
    if let Some(stop) = asked(operator.request()) {
        return Some(stop);
    }
    let failed = backend.actuator().activate().err()?;
    // An e-stop or a drive fault while enabling keeps its own reason.
    match failed {
        ActuatorError::LinkLost { .. } => asked(operator.request()),
        _ => None,
    }
    .or(Some(Stop::Backend(failed)))
}

/// Zero torque, drives off, errors ignored: the backend may be why we stop.
pub(super) fn halt(backend: &mut dyn Actuator) {
    let _ = backend.write(&Command::OFF);
    let _ = backend.deactivate();
}

/// Refuses a controller that needs an interface `interfaces` lacks.
pub fn check_interfaces(
    controller: &dyn Controller,
    backend: &str,
    interfaces: &Interfaces,
) -> Result<(), Error> {
    let needs = controller.requires();
    if needs.interaction_torque && !interfaces.interaction_torque {
        return Err(Error::Refused(format!(
            "{} needs the measured interaction torque (strap force sensors), which the {backend} backend does not have; set [controller.tsc] interaction_term = \"none\" or use another controller",
            controller.name()
        )));
    }
    Ok(())
}

/// Reads the backend once with its drives off and refuses to start (no
/// drive is enabled) unless the leg is where the plan starts: each joint
/// within `tolerance` rad of the plan's rest pose, the encoders valid, no
/// e-stop, no drive fault, and the drives reporting themselves disabled. A read that fails is tried again, `tries`
/// times in all. Returns that measurement.
pub fn preflight(
    backend: &mut dyn Actuator,
    plan: &Plan,
    tolerance: f64,
    tries: u32,
) -> Result<Measurement, Error> {
    let mut last_err = None;
    let mut m = None;
    for _ in 0..tries.max(1) {
        match backend.read() {
            Ok(x) if x.fresh => {
                m = Some(x);
                break;
            }
            Ok(_) => {}
            Err(e) => last_err = Some(e),
        }
    }
    let Some(m) = m else {
        return Err(Error::Refused(format!(
            "no measurement from the {} backend before enabling the drives{}",
            backend.name(),
            last_err.map(|e| format!(": {e}")).unwrap_or_default()
        )));
    };
    let refuse = |why: String| Err(Error::Refused(format!("not enabling the drives: {why}")));
    if m.status.estop {
        return refuse("the e-stop is pressed".into());
    }
    if m.status.drive_fault {
        return refuse("a drive reports a fault".into());
    }
    if m.status.drives_enabled {
        // Read with the drives told off: a rig that ignores that ignores
        // every stop too.
        return refuse(
            "the drives report themselves enabled while told off; a rig that ignores a disabling command would ignore every stop".into(),
        );
    }
    if !m.status.encoders_valid {
        return refuse("the encoders report themselves invalid".into());
    }
    for (i, joint) in JOINTS.iter().enumerate() {
        let (q, want) = (m.theta[i], plan.rest[i]);
        if !q.is_finite() || (q - want).abs() > tolerance {
            return refuse(format!(
                "the {joint} is at {q:.3} rad, not at the plan's start {want:.3} rad ([safety] rest, within rest_tolerance = {tolerance} rad); bring the leg to rest first"
            ));
        }
    }
    Ok(m)
}
