//! A sample's command: a hold's while one is under way, else the
//! controller's (its prediction for a lost sample), bounded by the safety
//! monitor and told back what was applied.

use nalgebra::Vector2;

use super::Plan;
use crate::control::Controller;
use crate::plant::{Command, Measurement};
use crate::reference::RefSample;
use crate::safety::SafetyMonitor;

use super::stop::Stopping;

/// The sample's command and the reference recorded for it: a hold's
/// ([`super::hold`]) while one is under way, else [`controller_command`]'s; marked
/// STOPPING while a controlled stop is under way.
pub(super) fn command_for(
    (stopping, plan, controller, monitor): (
        &mut Option<Stopping>,
        &Plan,
        &mut dyn Controller,
        &mut SafetyMonitor,
    ),
    m: &Measurement,
    (r, t, envelope, dt): (RefSample, f64, f64, f64),
    lost_in_row: &mut u32,
) -> (Command, RefSample) {
    let under_way = stopping.is_some();
    let hold = stopping.as_mut().and_then(|s| s.holds.active.as_mut());
    let (command, r) = match (hold, &plan.compliance) {
        (Some(hold), Some(law)) => hold.command(law, monitor, m, t),
        _ => (
            controller_command(controller, monitor, m, (&r, t, envelope, dt), lost_in_row),
            r,
        ),
    };
    let command = Command {
        stopping: command.enable && under_way,
        ..command
    };
    (command, r)
}

/// The sample's command: `Command::OFF` once the monitor objects to the
/// measurement; for a lost sample the controller's prediction for one
/// period, zero from the second in a row (within the torque-rate limit);
/// else the controller's update;
/// bounded by the monitor, and what was applied told back to the
/// controller when the monitor changed it.
fn controller_command(
    controller: &mut dyn Controller,
    monitor: &mut SafetyMonitor,
    m: &Measurement,
    (r, t, envelope, dt): (&RefSample, f64, f64, f64),
    lost_in_row: &mut u32,
) -> Command {
    if monitor.check_measurement(t, m).is_some() {
        Command::OFF
    } else if !m.fresh {
        // The period's sample was lost: the controller's command from
        // its own prediction for one period, zero from the second in a
        // row (drives stay enabled; the backend's watchdog ends the run
        // if this goes on).
        *lost_in_row += 1;
        let predicted = controller.predict(dt, r);
        if let Some(why) = controller.failure() {
            monitor.controller_failed(t, why);
        }
        let tau = if *lost_in_row == 1 {
            predicted
        } else {
            Vector2::zeros()
        };
        let command = monitor.command(t, tau, envelope);
        if command.applied() != predicted {
            tell_applied(controller, monitor, t, command.applied());
        }
        command
    } else {
        *lost_in_row = 0;
        let tau = controller.update(dt, r, m);
        if let Some(why) = controller.failure() {
            monitor.controller_failed(t, why);
        }
        let command = monitor.command(t, tau, envelope);
        if command.applied() != tau {
            tell_applied(controller, monitor, t, command.applied());
        }
        command
    }
}

/// Tells the controller what was applied; a controller that fails there
/// (a Python one's `applied()` raising) fails the sample as an update
/// would: the monitor latches it now, on the last sample too (it was seen
/// only at the next update, so a failure on the last one ended a run
/// "complete").
fn tell_applied(
    controller: &mut dyn Controller,
    monitor: &mut SafetyMonitor,
    t: f64,
    tau: Vector2<f64>,
) {
    controller.applied(tau);
    if let Some(why) = controller.failure() {
        monitor.controller_failed(t, why);
    }
}
