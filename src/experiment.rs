//! The control loop, written once for every [`Actuator`] and [`Clock`],
//! and the runs of a scenario.

use nalgebra::Vector2;

use crate::control::{Controller, ControllerInfo, ControllerKind, Pid, Tsc, TscLadrc, ZeroTorque};
use crate::error::Error;
use crate::metrics::RunMetrics;
use crate::model::{ExoModel, LinkChain, TwoLinkParams};
use crate::plant::{
    winter_segments, Actuator, ActuatorError, AnalyticPlant, AnalyticPlantConfig, BodyShape,
    Command, Disturbances, RapierPlant, RapierPlantConfig, Window,
};
use crate::reference::{GaitReference, RefSample};
use crate::safety::{check_reference, Fault, SafetyLimits, SafetyMonitor};
use crate::scenario::{PlantKind, Scenario};
use crate::trace::Trace;

/// Where the loop's time comes from. After each sample's read, update and
/// write, the loop asks the clock for the next tick.
pub trait Clock {
    /// Called once by the loop when the backend is active, before sample 0:
    /// tick 1 is due one period after this. Default: nothing.
    fn start(&mut self) {}

    /// Waits for the next tick, `period` after the previous one, and lets
    /// the backend's time pass ([`Actuator::advance`]). Returns how late the
    /// tick began, s.
    fn tick(&mut self, backend: &mut dyn Actuator) -> Result<f64, ActuatorError>;
}

/// Simulated time: each tick steps the simulation by one period, at once.
#[derive(Debug, Clone, Copy)]
pub struct SimClock {
    /// Control period, s.
    pub period: f64,
}

impl Clock for SimClock {
    fn tick(&mut self, backend: &mut dyn Actuator) -> Result<f64, ActuatorError> {
        backend.advance(self.period)?;
        Ok(0.0)
    }
}

/// Wall-clock time: tick k is due `k · period` after the loop started it
/// ([`Clock::start`], else when it was made; absolute deadlines, so
/// lateness does not accumulate into drift); the
/// clock sleeps until it is due and reports how late it woke. A tick that
/// could not begin before the next one was due is dropped, not run late
/// back to back, and counted ([`WallClock::missed_deadlines`]).
#[derive(Debug, Clone)]
pub struct WallClock {
    start: std::time::Instant,
    period: std::time::Duration,
    ticks: u32,
    missed: u64,
}

impl WallClock {
    /// A clock whose tick 0 is now.
    pub fn new(period: f64) -> Self {
        Self {
            start: std::time::Instant::now(),
            period: std::time::Duration::from_secs_f64(period),
            ticks: 0,
            missed: 0,
        }
    }

    /// Ticks dropped so far because the loop overran them.
    pub fn missed_deadlines(&self) -> u64 {
        self.missed
    }
}

impl Clock for WallClock {
    fn start(&mut self) {
        self.start = std::time::Instant::now();
        self.ticks = 0;
    }

    fn tick(&mut self, backend: &mut dyn Actuator) -> Result<f64, ActuatorError> {
        self.ticks += 1;
        let mut due = self.start + self.period * self.ticks;
        let now = std::time::Instant::now();
        if now >= due + self.period {
            // Overran at least one whole period: resume on the next
            // deadline still ahead.
            let behind = (now - due).as_nanos() / self.period.as_nanos().max(1);
            let behind = u32::try_from(behind).unwrap_or(u32::MAX / 2);
            self.ticks += behind;
            self.missed += behind as u64;
            due = self.start + self.period * self.ticks;
        }
        let now = std::time::Instant::now();
        if now < due {
            std::thread::sleep(due - now);
        }
        let late = std::time::Instant::now().saturating_duration_since(due);
        backend.advance(self.period.as_secs_f64())?;
        Ok(late.as_secs_f64())
    }
}

/// A run's time plan, in control samples: the soft start (the torque
/// envelope ramps 0 → 1; the reference holds the rest pose, then moves to
/// the trajectory's first pose in the second half), the trajectory, the
/// soft stop (1 → 0; it moves from the last pose back to rest in the first
/// half, then holds rest). A leg released at
/// a pose away from rest with no torque would fall: the ramps start and end
/// where gravity needs none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// Control period h, s.
    pub h: f64,
    /// The pose the leg rests in before and after, rad (the plant's
    /// initial pose).
    pub rest: Vector2<f64>,
    /// Samples of soft start.
    pub ramp_up: usize,
    /// Samples of the trajectory.
    pub track: usize,
    /// Samples of soft stop.
    pub ramp_down: usize,
}

impl Plan {
    /// `soft_start` s, the trajectory's `duration` s, `soft_stop` s at
    /// period `h`, from and back to `rest`.
    pub fn new(h: f64, duration: f64, soft_start: f64, soft_stop: f64, rest: Vector2<f64>) -> Self {
        let n = |s: f64| (s / h).round() as usize;
        Self {
            h,
            rest,
            ramp_up: n(soft_start),
            track: n(duration),
            ramp_down: n(soft_stop),
        }
    }

    /// The trajectory alone, no ramps.
    pub fn trajectory(h: f64, duration: f64) -> Self {
        Self::new(h, duration, 0.0, 0.0, Vector2::zeros())
    }

    /// Samples in all.
    pub fn len(&self) -> usize {
        self.ramp_up + self.track + self.ramp_down
    }

    /// Whether the plan has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The trajectory's samples.
    pub fn window(&self) -> std::ops::Range<usize> {
        self.ramp_up..self.ramp_up + self.track
    }

    /// The reference and the torque envelope at sample `k`, measured at
    /// backend time `t` (the trajectory's time is `t` less the soft start).
    pub fn at(&self, k: usize, t: f64, reference: &GaitReference) -> (RefSample, f64) {
        // The leg moves only while at least half the torque is available:
        // rest is held over the first half of the soft start and left for
        // the first pose over the second; the last pose is left for rest
        // over the first half of the soft stop and rest held over the
        // second. Each move is a quintic smooth step (at rest at both ends).
        let blend = |from: Vector2<f64>, to: Vector2<f64>, j: f64, n: usize| {
            let len = n as f64 * self.h / 2.0;
            let x = (j * self.h / len).clamp(0.0, 1.0);
            let (w, w1, w2) = smooth_step(x);
            let d = to - from;
            RefSample {
                theta: from + d * w,
                theta_dot: d * (w1 / len),
                theta_ddot: d * (w2 / (len * len)),
            }
        };
        if k < self.ramp_up {
            let first = reference.sample(0.0).theta;
            // Arrives on the first pose at the soft start's last sample.
            let j = k as f64 + 1.0 - self.ramp_up as f64 / 2.0;
            (
                blend(self.rest, first, j, self.ramp_up),
                k as f64 / self.ramp_up as f64,
            )
        } else if k < self.ramp_up + self.track {
            (reference.sample(t - self.ramp_up as f64 * self.h), 1.0)
        } else {
            let j = k - self.ramp_up - self.track;
            let last = reference.sample(self.track as f64 * self.h).theta;
            // Move in the first half, while the envelope is still high.
            (
                blend(last, self.rest, j as f64, self.ramp_down),
                1.0 - (j + 1) as f64 / self.ramp_down as f64,
            )
        }
    }
}

/// The quintic smooth step at `x` ∈ [0, 1] and its first two derivatives:
/// 0 at 0 and 1 at 1, with zero slope and curvature at both ends.
fn smooth_step(x: f64) -> (f64, f64, f64) {
    (
        x * x * x * (10.0 - 15.0 * x + 6.0 * x * x),
        30.0 * x * x * (1.0 - x) * (1.0 - x),
        60.0 * x * (1.0 - x) * (1.0 - 2.0 * x),
    )
}

/// Why a run ended before its plan did.
#[derive(Debug, Clone, PartialEq)]
pub enum Stop {
    /// The safety monitor latched a fault.
    Safety(Fault),
    /// The backend failed to read, write or advance.
    Backend(ActuatorError),
}

impl Stop {
    /// Short reason, as in `summary.json`: `safety`, `diverged`,
    /// `link-lost`, `drive-fault`, `e-stop`, `invalid-measurement`.
    pub fn reason(&self) -> &'static str {
        match self {
            Stop::Safety(_) => "safety",
            Stop::Backend(e) => match e {
                ActuatorError::Diverged { .. } => "diverged",
                ActuatorError::LinkLost { .. } => "link-lost",
                ActuatorError::DriveFault { .. } => "drive-fault",
                ActuatorError::EStop { .. } => "e-stop",
                ActuatorError::InvalidMeasurement { .. } => "invalid-measurement",
            },
        }
    }

    /// The latched safety fault, if that is why.
    pub fn fault(&self) -> Option<&Fault> {
        match self {
            Stop::Safety(f) => Some(f),
            Stop::Backend(_) => None,
        }
    }
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stop::Safety(fault) => write!(f, "{fault}"),
            Stop::Backend(e) => write!(f, "{e}"),
        }
    }
}

/// What [`run_loop`] returns: the samples up to the end or the stop.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The time series (complete, or up to and including the stop's sample).
    pub trace: Trace,
    /// Why it ended early, if it did.
    pub stop: Option<Stop>,
}

/// Zero torque, drives off, errors ignored: the backend may be why we stop.
fn halt(backend: &mut dyn Actuator) {
    let _ = backend.write(&Command::OFF);
    let _ = backend.deactivate();
}

/// The one control loop, for every backend and clock: activate, then per
/// sample read → safety check → controller update → safety filter → write
/// → record → tick, for the whole `plan`; then deactivate. On a latched
/// fault the zero command of that same sample is the last one written; on
/// a backend error the loop sends [`Command::OFF`] and deactivates. Either
/// way it returns what it recorded, and why it stopped. Body poses are
/// taken every `pose_every`-th sample (0: never), before the read.
#[allow(clippy::too_many_arguments)]
pub fn run_loop(
    backend: &mut dyn Actuator,
    controller: &mut dyn Controller,
    monitor: &mut SafetyMonitor,
    reference: &GaitReference,
    plan: &Plan,
    clock: &mut dyn Clock,
    pose_every: usize,
) -> Outcome {
    let n = plan.len();
    let mut tr = Trace {
        sample_time: plan.h,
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
        torque_scale: Vec::with_capacity(n),
        lateness: Vec::with_capacity(n),
        window: plan.window(),
    };
    controller.reset();
    let mut stop = backend.activate().err().map(Stop::Backend);
    clock.start();
    for k in 0..n {
        if stop.is_some() {
            break;
        }
        if pose_every > 0 && k.is_multiple_of(pose_every) {
            tr.poses.push(backend.body_poses());
        }
        let m = match backend.read() {
            Ok(m) => m,
            Err(e) => {
                stop = Some(Stop::Backend(e));
                break;
            }
        };
        let (r, envelope) = plan.at(k, m.t, reference);
        let command = if monitor.check_measurement(&m).is_some() {
            Command::OFF
        } else if !m.fresh {
            // The period's sample was lost: zero torque for this period
            // (drives stay enabled), the controller is left as it is. The
            // backend's watchdog ends the run if this goes on.
            monitor.command(m.t, Vector2::zeros(), envelope)
        } else {
            let tau = controller.update(m.t, &r, &m);
            let command = monitor.command(m.t, tau, envelope);
            if command.applied() != tau {
                controller.applied(command.applied());
            }
            command
        };
        let written = backend.write(&command);
        tr.t.push(m.t);
        tr.theta_r.push(r.theta.into());
        tr.theta.push(m.theta.into());
        tr.e.push((r.theta - m.theta).into());
        tr.tau.push(command.applied().into());
        tr.dhat
            .push(controller.disturbance_estimate().map(Into::into));
        tr.tau_hr.push(m.tau_hr.into());
        tr.foot_force.push(m.foot_normal_force);
        tr.torque_scale.push(envelope);
        if let Err(e) = written {
            stop = Some(Stop::Backend(e));
            break;
        }
        if let Some(f) = monitor.fault() {
            stop = Some(Stop::Safety(f.clone()));
            break;
        }
        if k + 1 < n {
            match clock.tick(backend) {
                Ok(late) => tr.lateness.push(late),
                Err(e) => stop = Some(Stop::Backend(e)),
            }
        }
    }
    if stop.is_some() {
        halt(backend);
    } else if let Err(e) = backend.deactivate() {
        stop = Some(Stop::Backend(e));
    }
    tr.window = tr.window.start.min(tr.t.len())..tr.window.end.min(tr.t.len());
    Outcome { trace: tr, stop }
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
    /// Why the run ended early, if it did (its trace and metrics then
    /// cover the samples up to the stop).
    pub stop: Option<Stop>,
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
    // The exercise's disturbances act during the trajectory, on its clock.
    let plan = build_plan(sc, reference);
    let h = sc.time.sample_time;
    let start = plan.ramp_up as f64 * h;
    let disturbances = Disturbances {
        interaction: sc.disturbance.interaction,
        load: sc.disturbance.load.torque(),
        window: Window {
            start,
            end: start + plan.track as f64 * h,
        },
    };
    let initial = initial_state(sc, reference);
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

/// The monitor of a scenario: the URDF limits with the `[safety]` margins.
pub fn build_monitor(sc: &Scenario, model: &ExoModel) -> SafetyMonitor {
    SafetyMonitor::new(
        SafetyLimits::new(&model.limits, &sc.safety),
        sc.safety.enabled,
    )
}

/// The time plan of a scenario: `[safety]` soft start and stop around the
/// reference's duration.
pub fn build_plan(sc: &Scenario, reference: &GaitReference) -> Plan {
    Plan::new(
        sc.time.sample_time,
        reference.duration(),
        sc.safety.soft_start,
        sc.safety.soft_stop,
        initial_state(sc, reference).0,
    )
}

/// Where the plant starts: `[initial_state]`; else, with a soft start, at
/// rest in `[safety] rest` (default hanging straight down), from where the
/// soft start brings it to the reference; else at rest on the reference's
/// first pose.
pub fn initial_state(sc: &Scenario, reference: &GaitReference) -> (Vector2<f64>, Vector2<f64>) {
    match sc.initial_state {
        Some(s) => (Vector2::from(s.theta), Vector2::from(s.theta_dot)),
        None if sc.safety.soft_start > 0.0 => (Vector2::from(sc.safety.rest), Vector2::zeros()),
        None => (reference.sample(0.0).theta, Vector2::zeros()),
    }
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
/// recordings; 0: none). Before anything moves, the reference is checked
/// against the monitor's limits ([`check_reference`]): an infeasible one is
/// an input error. A run that stops early is kept, with its
/// [`RunResult::stop`].
pub fn run_scenario_with_poses(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
    controllers: &[ControllerKind],
    pose_every: usize,
) -> Result<Vec<RunResult>, Error> {
    let limits = SafetyLimits::new(&model.limits, &sc.safety);
    check_reference(reference, &limits)?;
    let plan = build_plan(sc, reference);
    controllers
        .iter()
        .map(|&kind| {
            let mut plant = build_plant(sc, model, reference)?;
            let mut ctrl = build_controller(kind, sc, model);
            let mut monitor = build_monitor(sc, model);
            let shapes = plant.body_shapes();
            let mut clock = SimClock {
                period: sc.time.sample_time,
            };
            let Outcome { trace, stop } = run_loop(
                plant.as_mut(),
                ctrl.as_mut(),
                &mut monitor,
                reference,
                &plan,
                &mut clock,
                pose_every,
            );
            let metrics = RunMetrics::of(&trace, sc.time.settle_window);
            Ok(RunResult {
                controller: kind,
                trace,
                metrics,
                controller_info: ctrl.info(),
                shapes,
                stop,
            })
        })
        .collect()
}
