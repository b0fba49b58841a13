//! [`run_loop`]: the one control loop, for every backend and clock.

use nalgebra::Vector2;

use super::backend::{activate, check_interfaces, halt, Backend};
use super::clock::ON_GRID;
use super::command::command_for;
use super::operator::OperatorStop;
use super::stop::{Cause, LoopOutcome, Stop, StopTrigger, Stopping};
use super::stopping::{begin_stops, AfterSample};
use super::{Clock, Plan};
use crate::control::{Controller, ControllerInfo};
use crate::error::Error;
use crate::metrics::RunMetrics;
use crate::plant::{ActuatorError, BodyShape, Command, Measurement};
use crate::reference::{GaitReference, RefSample};
use crate::safety::SafetyMonitor;
use crate::scenario::ControllerName;
use crate::trace::Trace;

/// Told of every sample the loop records, right after it is recorded: the
/// deploy's streamed log. It runs on the control thread: it must neither
/// block nor allocate.
pub trait SampleSink {
    /// `trace`'s newest sample has just been recorded.
    fn recorded(&mut self, trace: &Trace);
}

/// The trace of a run of `plan` along `reference`'s cycle, with room for
/// the plan and, on a rig, for a controlled stop begun at its end too: the
/// trace never grows on the control thread.
fn reserve_trace(
    backend: &Backend<'_>,
    (plan, reference): (&Plan, &GaitReference),
    pose_every: usize,
) -> Trace {
    let room = match backend {
        Backend::Hardware(_) => plan.len() + plan.stop_capacity(),
        Backend::Simulated(_) => plan.len(),
    };
    let mut tr = Trace::with_capacity(plan.h, room, pose_every, plan.window());
    tr.cycle = reference.cycle();
    tr
}

/// The one control loop, for every backend and clock: checks that the
/// backend has what the controller needs, activates, then per sample
/// read → safety check → controller update → safety filter → write →
/// record → tick (and, for a simulation, advance by the tick's elapsed
/// time), for the whole `plan`; then deactivates.
///
/// Time: a sample is at loop time h × (its tick: samples run plus ticks
/// dropped before it) + how late its tick began ([`Tick`]; under
/// [`ON_GRID`] of a period, jitter, taken as 0): what the
/// trace, the faults, the reference, the envelope and the controller's dt
/// are on. A late sample is a longer step, never a stale one: after a
/// stall the plan catches up with the ticks dropped (never past the
/// active plan's last sample, which always runs), and the controller is
/// told the time that really passed. A host that stalls after the tick
/// began, before the read, moves the sample to the read's time the same
/// way ([`Clock::before_read`]): a measurement is never used at a time
/// earlier than it was taken by more than about twice the grid's jitter
/// ([`ON_GRID`]: a wake under it is put on the grid, a read under it
/// after the wake stays there). On a simulated clock every sample
/// is on the grid: sample k at k·h, dt = h. The backend's own timestamp is
/// kept in [`Trace::t_backend`], and read only by the safety monitor's
/// velocity check (over the backend's own time between its samples).
///
/// [`Tick`]: crate::runtime::Tick
///
/// A sample the backend lost (`fresh: false`) is commanded from the
/// controller's own prediction ([`Controller::predict`], clipped to the
/// envelope) for one period, and with zero torque from the second lost
/// period in a row until the backend's watchdog ends the run; either way
/// the controller is told what was applied. On a latched fault
/// the zero command of that same sample is the last one written; on a
/// backend error the loop sends [`Command::OFF`] and deactivates. Either
/// way it returns what it recorded, and why it stopped. Body poses of a
/// simulation are taken every `pose_every`-th sample (0: never), before the
/// read.
pub fn run_loop(
    backend: Backend<'_>,
    parts: LoopParts<'_>,
    clock: &mut dyn Clock,
) -> Result<LoopOutcome, Error> {
    run_loop_with(backend, parts, clock, &OperatorStop::new(), None)
}

/// What one run of the loop drives and follows, besides its backend and
/// clock.
pub struct LoopParts<'a> {
    /// The controller, updated once per sample.
    pub controller: &'a mut dyn Controller,
    /// The safety monitor between the controller and the drives.
    pub monitor: &'a mut SafetyMonitor,
    /// The gait reference the plan's trajectory follows.
    pub reference: &'a GaitReference,
    /// The run plan: soft start, trajectory, soft stop, on the loop's time.
    pub plan: &'a Plan,
    /// Body poses of a simulation every `pose_every`-th sample (0: never).
    pub pose_every: usize,
}

/// [`run_loop`], with the operator's stop read once per sample: after a
/// sample's tick, an immediate request (SIGTERM, SIGHUP, a second SIGINT)
/// ends the run there (zero torque, drives off); a first SIGINT replaces
/// the rest of the plan with [`Plan::controlled_stop`] from that sample,
/// played to its end unless something else stops it first. Either way
/// the stop is [`Stop::Operator`]. Each recorded sample is handed to
/// `sink`, if any.
pub fn run_loop_with(
    mut backend: Backend<'_>,
    parts: LoopParts<'_>,
    clock: &mut dyn Clock,
    operator: &OperatorStop,
    mut sink: Option<&mut dyn SampleSink>,
) -> Result<LoopOutcome, Error> {
    let LoopParts {
        controller,
        monitor,
        reference,
        plan,
        pose_every,
    } = parts;
    check_interfaces(controller, backend.actuator().name(), &backend.interfaces())?;
    let (n, h) = (plan.len(), plan.h);
    let mut tr = reserve_trace(&backend, (plan, reference), pose_every);
    let clamped_before = monitor.rate_limited();
    controller.reset();
    let mut stop = activate(&mut backend, operator);
    clock.start();
    // Loop time: the sample's tick (samples run plus ticks dropped) and
    // how late it began, so the sample is at `at.t(h)`; the plan is
    // taken there (`at.plan`, never past the active plan's last sample).
    // `dt` is the time since the controller's previous call.
    let mut at = LoopTime::default();
    let mut dt = h;
    let mut lost_in_row = 0u32;
    // The drive's electrical energy at the trajectory window's ends (E's).
    let mut energy = EnergyWindow::new(plan.window(), &backend);
    let mut window = WindowMarks::new(plan.window());
    let mut stopping: Option<Stopping> = None;
    let mut k = 0usize;
    while stop.is_none() {
        let time = (&mut at, &mut dt, last_index(&stopping, n));
        if let Err(e) = on_read_time(clock, time, h, (&mut tr, &mut backend, &mut energy)) {
            stop = Some(Stop::Backend(e));
            break;
        }
        if pose_every > 0 && k.is_multiple_of(pose_every) {
            tr.poses.push(backend.body_poses());
        }
        let t = at.t(h);
        let planned = held_or_planned(&stopping, at, plan, reference, t);
        let Ok(Some((r, envelope))) = planned else {
            // Past the plan's end (`Ok(None)`), or the stop it ends in.
            stop = planned.err();
            break;
        };
        window.sample(k, at.plan);
        let read = backend.actuator().read();
        let Ok(m) = read else {
            stop = read.err().map(Stop::Backend);
            break;
        };
        let (command, r) = command_for(
            (&mut stopping, plan, controller, monitor),
            &m,
            (r, t, envelope, dt),
            &mut lost_in_row,
        );
        let written = backend.actuator().write(&command);
        let recorded = (t, &r, &m, &command, envelope);
        record_sample(
            &mut tr,
            (&backend, &mut sink),
            (&*controller, &stopping),
            recorded,
        );
        stop = (written.err().map(Stop::Backend))
            .or_else(|| monitor.fault().map(|f| Stop::Safety(f.clone())));
        if stop.is_some() {
            break;
        }
        let sampled = at;
        let last = stopping.is_none() && at.plan + 1 >= n;
        if last {
            // The plan's last sample: no tick after it; the loop ends.
            energy.passed(at.plan + 1, &backend);
            break;
        }
        let tick = clock.tick();
        tr.lateness.push(tick.late);
        let t_next = sampled.next(tick, last_index(&stopping, n), h).t(h);
        begin_stops(
            (operator, monitor, &mut backend, &mut *controller),
            plan,
            &mut stopping,
            &mut stop,
            AfterSample {
                k: sampled.plan,
                sampled: sampled.t(h),
                now: t_next,
                r: &r,
                m: &m,
                applied: command.applied(),
                envelope,
            },
        );
        // On the plan in force now: a stop begun here is the next
        // sample's plan, however long the stall before it.
        at = sampled.next(tick, last_index(&stopping, n), h);
        dt = at.since(&sampled, h);
        if let Err(e) = backend.advance(dt) {
            stop = Some(Stop::Backend(e));
        }
        energy.passed(at.plan, &backend);
        k += 1;
    }
    // Over the trajectory, for a run that went through it.
    tr.electrical_energy = energy.over().filter(|_| stop.is_none());
    if stop.is_some() {
        halt(backend.actuator());
    } else if let Err(e) = backend.actuator().deactivate() {
        stop = Some(Stop::Backend(e));
    }
    tr.window = window.over(tr.t.len());
    tr.rate_limited = monitor.rate_limited() - clamped_before;
    Ok(LoopOutcome::of(tr, stop, &stopping))
}

/// Before the read: a host that stalled since the tick began
/// ([`Clock::before_read`]) moves the sample at `at` to the time its
/// measurement is read at (never past the active plan's last sample
/// `last`), the time passed added to the controller's `dt`, the tick's
/// recorded lateness, a simulated plant and the energy window's marks.
fn on_read_time(
    clock: &mut dyn Clock,
    (at, dt, last): (&mut LoopTime, &mut f64, usize),
    h: f64,
    (tr, backend, energy): (&mut Trace, &mut Backend<'_>, &mut EnergyWindow),
) -> Result<(), ActuatorError> {
    let Some(tick) = clock.before_read() else {
        return Ok(());
    };
    let began = *at;
    *at = began.moved(tick, last);
    let passed = at.since(&began, h);
    *dt += passed;
    if let Some(l) = tr.lateness.last_mut() {
        *l = tick.late;
    }
    backend.advance(passed)?;
    energy.passed(at.plan, backend);
    Ok(())
}

/// Where the loop is in time: the tick of the sample (samples run plus
/// ticks dropped, so the sample is at `tick · h + late` s of loop time)
/// and the plan's sample it is taken at.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct LoopTime {
    tick: u64,
    late: f64,
    plan: usize,
}

impl LoopTime {
    /// Loop time, s.
    fn t(&self, h: f64) -> f64 {
        self.tick as f64 * h + self.late
    }

    /// The next sample's time after `tick`: the plan catches up with the
    /// ticks dropped (a late sample is a longer step, never a stale one),
    /// but never past the active plan's last sample `last` (which always
    /// runs: it ends the torque ramp), where it is taken on the grid.
    /// A tick under [`ON_GRID`] of a period late, after a sample that was
    /// too, is on the grid: jitter, not time the leg moved through.
    fn next(self, tick: crate::runtime::Tick, last: usize, h: f64) -> Self {
        let ticks = self.tick + 1 + tick.dropped as u64;
        let wanted = self.plan as u64 + 1 + tick.dropped as u64;
        // Back on the grid only from a sample that was on it (or nearly):
        // after a late one the next keeps its own lateness, so that the
        // step between them is the time that passed.
        let late = if tick.late >= ON_GRID * h || self.late >= ON_GRID * h {
            tick.late
        } else {
            0.0
        };
        let (plan, late) = if wanted > last as u64 && self.plan < last {
            (last, 0.0)
        } else {
            (usize::try_from(wanted).unwrap_or(usize::MAX), late)
        };
        Self {
            tick: ticks,
            late,
            plan,
        }
    }

    /// This sample moved to `tick` ([`Clock::before_read`]: the host
    /// stalled between the tick and the read): the plan catches up with
    /// the ticks dropped, and the sample is `tick.late` into its period;
    /// but never past the active plan's last sample `last`: a move that
    /// would pass it takes the last sample on the grid of its tick (up to
    /// a period before the read, as [`LoopTime::next`] takes it).
    fn moved(self, tick: crate::runtime::Tick, last: usize) -> Self {
        let wanted = self.plan as u64 + tick.dropped as u64;
        let (plan, late) = if wanted > last as u64 && self.plan <= last {
            (last, 0.0)
        } else {
            (usize::try_from(wanted).unwrap_or(usize::MAX), tick.late)
        };
        Self {
            tick: self.tick + tick.dropped as u64,
            late,
            plan,
        }
    }

    /// The time from `before` to this sample, s: whole periods exactly
    /// (a clean run's dt is h to the bit), plus the change in lateness.
    fn since(&self, before: &Self, h: f64) -> f64 {
        let periods = (self.tick - before.tick) as f64 * h;
        if self.late == before.late {
            periods
        } else {
            periods + (self.late - before.late)
        }
    }
}

/// The index of the active plan's last sample: the plan's, or the
/// controlled stop's once one began; none while a hold is under way (it
/// ends on the person, not on the plan).
fn last_index(stopping: &Option<Stopping>, n: usize) -> usize {
    match stopping {
        Some(s) if s.holds.active.is_some() => usize::MAX,
        Some(s) => s.plan.last(),
        None => n.saturating_sub(1),
    }
}

/// The trajectory window in the trace's samples: the first sample taken at
/// or after the plan's window start, and the first at or after its end
/// (the plan may skip samples after a stall).
struct WindowMarks {
    plan: std::ops::Range<usize>,
    start: Option<usize>,
    end: Option<usize>,
}

impl WindowMarks {
    fn new(plan: std::ops::Range<usize>) -> Self {
        Self {
            plan,
            start: None,
            end: None,
        }
    }

    /// Trace sample `k` is the plan's sample `at`.
    fn sample(&mut self, k: usize, at: usize) {
        if self.start.is_none() && at >= self.plan.start {
            self.start = Some(k);
        }
        if self.end.is_none() && at >= self.plan.end {
            self.end = Some(k);
        }
    }

    /// The window in a trace of `len` samples.
    fn over(&self, len: usize) -> std::ops::Range<usize> {
        let start = self.start.unwrap_or(len).min(len);
        start..self.end.unwrap_or(len).min(len).max(start)
    }
}

/// The drive train's electrical energy at the trajectory window's ends.
struct EnergyWindow {
    window: std::ops::Range<usize>,
    from: Option<[f64; 2]>,
    to: Option<[f64; 2]>,
}

impl EnergyWindow {
    fn new(window: std::ops::Range<usize>, backend: &Backend<'_>) -> Self {
        let from = (window.start == 0)
            .then(|| backend.electrical_energy())
            .flatten();
        Self {
            window,
            from,
            to: None,
        }
    }

    /// The plan has run up to (not including) its sample `k`.
    fn passed(&mut self, k: usize, backend: &Backend<'_>) {
        if self.from.is_none() && k >= self.window.start {
            self.from = backend.electrical_energy();
        }
        if self.to.is_none() && k >= self.window.end {
            self.to = backend.electrical_energy();
        }
    }

    /// ∫ V i dt over the window, J, per joint.
    fn over(&self) -> Option<[f64; 2]> {
        match (self.from, self.to) {
            (Some(a), Some(b)) => Some([b[0] - a[0], b[1] - a[1]]),
            _ => None,
        }
    }
}

/// Records sample (`t`, reference, measurement, command, envelope) in
/// `tr`, with the controller's disturbance estimate and bandwidth and the
/// backend's patient torque, and tells `sink`, if any. During a hold of
/// `stopping` the controller is off the drives: its estimates are not
/// recorded as if live (NaN in the CSV, a gap in the plots).
fn record_sample(
    tr: &mut Trace,
    (backend, sink): (&Backend<'_>, &mut Option<&mut dyn SampleSink>),
    (controller, stopping): (&dyn Controller, &Option<Stopping>),
    (t, r, m, command, envelope): (f64, &RefSample, &Measurement, &Command, f64),
) {
    let holding = stopping.as_ref().is_some_and(|s| s.holds.active.is_some());
    let controller = (!holding).then_some(controller);
    tr.push(
        t,
        r,
        m,
        command,
        controller.and_then(|c| c.disturbance_estimate()),
        envelope,
    );
    tr.push_extra(
        backend.patient_torque(),
        controller.and_then(|c| c.bandwidth()),
    );
    if let Backend::Simulated(s) = backend {
        if let Some(m) = s.muscles() {
            tr.push_muscles(m.names(), m.readings());
        }
    }
    if let Some(s) = sink.as_mut() {
        s.recorded(tr);
    }
}

/// The reference and envelope of the sample at loop time `at`: a hold's
/// envelope (its reference is the measured pose, `Hold::command`, a
/// placeholder here), else [`sample_at`]'s.
fn held_or_planned(
    stopping: &Option<Stopping>,
    at: LoopTime,
    plan: &Plan,
    reference: &GaitReference,
    t: f64,
) -> Result<Option<(RefSample, f64)>, Stop> {
    match stopping.as_ref().and_then(|s| s.holds.active) {
        Some(hold) => {
            let zero = Vector2::zeros();
            let r = RefSample {
                theta: zero,
                theta_dot: zero,
                theta_ddot: zero,
            };
            Ok(Some((r, hold.envelope)))
        }
        None => sample_at(stopping, at.plan, at.late, plan, reference, t),
    }
}

/// The reference and envelope `late` s after plan sample `k`: the plan's,
/// or the controlled stop's once one began; `Ok(None)` past the plan's
/// end, `Err` (the operator's stop, at loop time `t`) past the controlled
/// stop's.
fn sample_at(
    stopping: &Option<Stopping>,
    k: usize,
    late: f64,
    plan: &Plan,
    reference: &GaitReference,
    t: f64,
) -> Result<Option<(RefSample, f64)>, Stop> {
    match stopping {
        Some(s) => s.plan.at_time(k, late).map(Some).ok_or(match &s.cause {
            Cause::Operator(signal, _) => Stop::Operator {
                signal: *signal,
                controlled: true,
                t,
                before_enable: false,
            },
            Cause::Interaction(exceeded) => Stop::Interaction {
                exceeded: *exceeded,
                t,
                held: s.holds.seconds(plan.h),
            },
        }),
        None if k < plan.len() => Ok(Some(plan.at_time(k, late, reference))),
        None => Ok(None),
    }
}

/// One controller's run of a scenario.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Which controller.
    pub controller: ControllerName,
    /// The time series.
    pub trace: Trace,
    /// Its metrics over the trajectory window, only when the run went
    /// through its whole plan: a stopped run is never scored beside
    /// complete ones (see `partial`).
    pub metrics: Option<RunMetrics>,
    /// A stopped run's figures over the part of the window it ran (their
    /// `coverage` < 1), for the record; `None` when it completed or
    /// stopped before its trajectory began.
    pub partial: Option<RunMetrics>,
    /// The parameters of the controller as built ([`Controller::info`]).
    pub controller_info: ControllerInfo,
    /// The shapes of the plant's non-URDF bodies as built
    /// ([`crate::plant::Simulation::body_shapes`]).
    pub shapes: Vec<BodyShape>,
    /// The plant had a drive train (`[actuator]`): the summary then
    /// reports its electrical energy.
    pub drive_train: bool,
    /// Why the run ended early, if it did (its trace and metrics then
    /// cover the samples up to the stop).
    pub stop: Option<Stop>,
    /// The controlled stop under way when `stop` ended the run, if one
    /// was ([`LoopOutcome::during`]).
    pub during: Option<StopTrigger>,
}
