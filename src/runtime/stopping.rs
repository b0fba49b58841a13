//! The stops begun between samples: the operator's request, the
//! interaction limit's controlled stop with its compliant holds.

use nalgebra::Vector2;

use super::hold::Holds;
use super::operator::OperatorStop;
use super::stop_plan::StopPlan;
use super::Plan;
use crate::control::Controller;
use crate::plant::Measurement;
use crate::reference::RefSample;
use crate::safety::SafetyMonitor;

use super::backend::Backend;
use super::stop::{Cause, Stop, Stopping, INTERACTION_ENVELOPE};

/// When the stops are looked at, and on what: after plan sample `k`,
/// recorded at loop time `sampled` s, the loop now at `now` s (the next
/// sample's time); the sample's reference, measurement, applied torque
/// and torque envelope.
#[derive(Debug, Clone, Copy)]
pub(super) struct AfterSample<'a> {
    /// The plan's sample just recorded.
    pub(super) k: usize,
    /// Its loop time, s.
    pub(super) sampled: f64,
    /// The loop's time now, s.
    pub(super) now: f64,
    /// Its reference.
    pub(super) r: &'a RefSample,
    /// Its measurement.
    pub(super) m: &'a Measurement,
    /// The torque its command applied, N·m.
    pub(super) applied: Vector2<f64>,
    /// Its torque envelope, 0..1.
    pub(super) envelope: f64,
}

/// After a sample (`at`; `applied` its command's torque): a hold under way counted or ended
/// ([`hold_or_release`]), the operator's request ([`heed_operator`]), then, unless a controlled stop
/// is under way, the monitor's interaction limit on the sample's
/// measurement `m`: over it, the controlled stop from the sample's
/// reference `r` with the torque envelope lowered to
/// [`INTERACTION_ENVELOPE`] of `envelope` (the observer's error kept
/// continuous: restarting the move at the measured pose made the error
/// jump and the command swing with the spasm). A stop begun here ends a
/// simulation's exercise: its disturbances fade over the stop's move
/// ([`Backend::end_exercise`]).
pub(super) fn begin_stops(
    (operator, monitor, backend, controller): (
        &OperatorStop,
        &SafetyMonitor,
        &mut Backend<'_>,
        &mut dyn Controller,
    ),
    plan: &Plan,
    stopping: &mut Option<Stopping>,
    stop: &mut Option<Stop>,
    at: AfterSample<'_>,
) {
    let AfterSample {
        k,
        sampled,
        now,
        r,
        m,
        applied,
        envelope,
    } = at;
    hold_or_release(
        stopping,
        (plan, monitor, controller),
        (k, sampled),
        (m, applied),
    );
    let floor = monitor.limits().lower[1];
    let was_stopping = stopping.is_some();
    heed_operator(operator, stopping, stop, now, || {
        plan.controlled_stop(k, r, envelope, floor)
    });
    if let (None, Some(x)) = (&*stopping, monitor.interaction_exceeded(sampled, m)) {
        let lowered = envelope * INTERACTION_ENVELOPE;
        let mut holds = Holds::default();
        // Only drives that damp at their own rate can hold the leg
        // (`Compliance`): elsewhere the controller brings it to rest.
        if plan.compliance.is_some() && backend.interfaces().damping {
            holds.begin(envelope);
        }
        *stopping = Some(Stopping {
            plan: plan
                .controlled_stop(k, r, envelope, floor)
                .lowered_to(lowered),
            cause: Cause::Interaction(x),
            holds,
        });
    }
    if let (false, Some(s)) = (was_stopping, &*stopping) {
        backend.end_exercise(now, s.plan.move_samples as f64 * plan.h);
    }
}

/// After sample `k` of an interaction stop (taken at loop time `t`, its
/// measurement `m`), on a plan with a [`super::Compliance`] law: a hold
/// under way counts the sample, and once the interaction torque has stayed
/// under its limit for [`super::QUIET`] (or [`super::MAX_HOLD`] is spent)
/// the move to rest is planned again from the measured pose, velocity
/// included, with the envelope lowered as the stop's first move was, and
/// the controller, reset, brings the leg there (its observer and integrals
/// start from the leg, not from before the hold). In the move, the torque
/// over the limit again begins another hold ([`super::MAX_HOLDS`] at most).
fn hold_or_release(
    stopping: &mut Option<Stopping>,
    (plan, monitor, controller): (&Plan, &SafetyMonitor, &mut dyn Controller),
    (k, t): (usize, f64),
    (m, applied): (&Measurement, Vector2<f64>),
) {
    let Some(s) = stopping.as_mut() else {
        return;
    };
    if plan.compliance.is_none() || !matches!(s.cause, Cause::Interaction(_)) {
        return;
    }
    let over = monitor.interaction_exceeded(t, m).is_some();
    if s.holds.active.is_some() {
        if s.holds.held(over, plan.h) {
            let from = RefSample {
                theta: m.theta,
                theta_dot: m.theta_dot.unwrap_or_else(Vector2::zeros),
                theta_ddot: Vector2::zeros(),
            };
            let floor = monitor.limits().lower[1];
            let began = s.plan.began_at();
            s.plan = plan
                .controlled_stop(k, &from, began, floor)
                .lowered_to(began * INTERACTION_ENVELOPE);
            // A bumpless transfer: reset, then primed with this sample
            // (its output unused, told what the hold applied), so that
            // its velocity estimate and observer start from the leg as it
            // moves (a reset TSC's first velocity, 0 while the leg sank at
            // 0.6 rad/s, kicked the hip 30 N·m).
            controller.reset();
            controller.update(plan.h, &from, m);
            controller.applied(applied);
        }
    } else if over && s.holds.count > 0 && s.holds.may_hold(plan.h) {
        s.holds.begin(s.plan.began_at());
    }
}

/// The operator's request after a sample at loop time `t`: an immediate
/// one stops the run there; a first SIGINT begins the controlled stop
/// that `controlled` plans (once).
fn heed_operator(
    operator: &OperatorStop,
    stopping: &mut Option<Stopping>,
    stop: &mut Option<Stop>,
    t: f64,
    controlled: impl FnOnce() -> StopPlan,
) {
    match operator.request() {
        Some(req) if req.immediate => {
            stop.get_or_insert(Stop::Operator {
                signal: req.signal,
                controlled: false,
                t,
                before_enable: false,
            });
        }
        Some(req) if stopping.is_none() => {
            *stopping = Some(Stopping {
                plan: controlled(),
                cause: Cause::Operator(req.signal, t),
                holds: Holds::default(),
            });
        }
        _ => {}
    }
}
