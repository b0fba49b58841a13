//! `testbed deploy`: the scenario's controller, the same loop and safety
//! monitor as `testbed run`, driving a rig over UDP in real time.

mod pacing;
pub mod realtime;
pub mod stream;

pub use pacing::{Clocks, Pacing};

use std::net::{SocketAddr, ToSocketAddrs};

use serde::Serialize;

use crate::error::Error;
use crate::metrics::RunMetrics;
use crate::rig::link::{Event, LinkStats};
use crate::rig::udp::{UdpRig, UdpRigConfig};
use nalgebra::Isometry3;
use realtime::{RealtimeReport, TimingStats};

use crate::control::Controller;
use crate::model::{BodyPose, ExoModel, LinkChain};
use crate::plant::BodyShape;
use crate::reference::GaitReference;
use crate::rig::time::LinkTime;
use crate::runtime::{
    check_plan, preflight, run_loop_with, Backend, LoopOutcome, LoopParts, RunResult,
};
use crate::safety::SafetyLimits;
use crate::scenario::ControllerName;
use crate::scenario::Scenario;
use crate::setup::{build_controller, build_deploy_plan, build_rig_monitor};

/// The fastest control period a rig is driven at, s (1 kHz).
pub const MIN_PERIOD: f64 = 0.001;
/// The slowest, s (10 Hz).
pub const MAX_PERIOD: f64 = 0.1;

/// What `testbed deploy` adds to `summary.json`: `rig`.
#[derive(Debug, Clone, Serialize)]
pub struct RigSummary {
    /// `udp://HOST:PORT`.
    pub url: String,
    /// SCHED_FIFO and mlock, asked and got.
    pub realtime: RealtimeReport,
    /// The loop's timing.
    pub timing: TimingStats,
    /// The link's counters.
    pub link: LinkStats,
    /// Link events that did not fit the log (0 normally).
    pub events_dropped: u64,
}

/// A deploy session: the run as `testbed run` reports one, and the rig's
/// side of it.
#[derive(Debug, Clone)]
pub struct DeployReport {
    /// The run: trace, metrics, controller, stop.
    pub run: RunResult,
    /// Timing, link, real-time.
    pub rig: RigSummary,
    /// The link's events (missed samples, rejections, retries).
    pub events: Vec<Event>,
    /// Why the streamed log failed, if it did (the complete CSV is written
    /// after the run all the same).
    pub log_failure: Option<String>,
}

/// Parses `udp://HOST:PORT` (a name is resolved once, here).
pub fn parse_rig_url(url: &str) -> Result<SocketAddr, Error> {
    let bad = |why: &str| Error::Usage(format!("--rig {url}: {why}; expected udp://HOST:PORT"));
    let rest = url
        .strip_prefix("udp://")
        .ok_or_else(|| bad("the scheme must be udp://"))?;
    let rest = rest.trim_end_matches('/');
    let mut addrs = rest
        .to_socket_addrs()
        .map_err(|e| bad(&format!("not an address ({e})")))?;
    let addr = addrs.next().ok_or_else(|| bad("resolves to no address"))?;
    if addr.port() == 0 {
        return Err(bad("port 0 is not a rig's port"));
    }
    Ok(addr)
}

/// How many times `deploy` reads the rig before enabling its drives, for
/// one measurement to check the leg's pose against ([`preflight`]).
pub const PREFLIGHT_TRIES: u32 = 5;

/// The widest `[safety] angle_margin` a deploy accepts, rad: the URDF's
/// limits are the rig's, and a scenario cannot widen them away.
pub const MAX_ANGLE_MARGIN: f64 = 0.05;
/// The widest `[safety] velocity_margin` a deploy accepts, as a fraction
/// of each joint's URDF velocity limit.
pub const MAX_VELOCITY_MARGIN: f64 = 0.10;
/// The largest step of the torque envelope between two samples in a
/// deploy's soft start and soft stop ramps (2 % of full torque): each ramp
/// (half of `soft_start`, half of `soft_stop`) has at least
/// 1 / this = 50 samples, 1 s of soft start at 100 Hz, 0.1 s at 1 kHz.
pub const MAX_ENVELOPE_STEP: f64 = 0.02;

/// What a scenario must have to drive a person's legs: the safety monitor
/// on, a period the loop can hold (1 kHz to 10 Hz), a soft start and a
/// soft stop (the leg is taken from rest and brought back to it with the
/// torque ramped, never started or dropped at a gait pose) whose torque
/// ramps rise by at most [`MAX_ENVELOPE_STEP`] per sample, the monitor's
/// margins within [`MAX_ANGLE_MARGIN`] and [`MAX_VELOCITY_MARGIN`] of
/// `model`'s limits, and no `[initial_state]` (a rig starts where the leg
/// is: at `[safety] rest`).
pub fn check_deployable(sc: &Scenario, model: &ExoModel) -> Result<(), Error> {
    let err = |field: &str, message: String| {
        Error::Scenario(crate::scenario::ScenarioError {
            source_name: sc.source_name.clone(),
            line: None,
            field: Some(field.into()),
            message,
        })
    };
    if !sc.safety.enabled {
        return Err(err(
            "safety.enabled",
            "deploy drives a person's legs: the safety monitor cannot be off".into(),
        ));
    }
    let h = sc.time.sample_time;
    if !(MIN_PERIOD - 1e-12..=MAX_PERIOD + 1e-12).contains(&h) {
        return Err(err(
            "time.sample_time",
            format!("{h} s: a rig runs at {MIN_PERIOD}-{MAX_PERIOD} s (1 kHz to 10 Hz)"),
        ));
    }
    for (field, v) in [
        ("safety.soft_start", sc.safety.soft_start),
        ("safety.soft_stop", sc.safety.soft_stop),
    ] {
        if v <= 0.0 {
            return Err(err(
                field,
                format!("is {v} s: deploy takes a person's leg from rest and back with the torque ramped; set a soft start and a soft stop (1 s each by default)"),
            ));
        }
    }
    let ramp_samples = |s: f64| ((s / 2.0 / h).round() as usize).max(1);
    let least = (1.0 / MAX_ENVELOPE_STEP).round() as usize;
    for (field, v) in [
        ("safety.soft_start", sc.safety.soft_start),
        ("safety.soft_stop", sc.safety.soft_stop),
    ] {
        if ramp_samples(v) < least {
            return Err(err(
                field,
                format!(
                    "is {v} s: its torque ramp (half of it) would step the envelope by {:.0} % per sample; deploy needs at least {least} samples of ramp (steps of at most {:.0} %): {} s or more at h = {h} s",
                    100.0 / ramp_samples(v) as f64,
                    100.0 * MAX_ENVELOPE_STEP,
                    2.0 * least as f64 * h
                ),
            ));
        }
    }
    if sc.safety.angle_margin > MAX_ANGLE_MARGIN {
        return Err(err(
            "safety.angle_margin",
            format!(
                "is {} rad: deploy widens the URDF's joint limits by at most {MAX_ANGLE_MARGIN} rad",
                sc.safety.angle_margin
            ),
        ));
    }
    for (i, joint) in crate::scenario::JOINTS.iter().enumerate() {
        let most = MAX_VELOCITY_MARGIN * model.limits.velocity[i];
        if sc.safety.velocity_margin > most {
            return Err(err(
                "safety.velocity_margin",
                format!(
                    "is {} rad/s: deploy widens the {joint}'s URDF speed limit ({} rad/s) by at most {:.0} % ({most:.3} rad/s)",
                    sc.safety.velocity_margin,
                    model.limits.velocity[i],
                    100.0 * MAX_VELOCITY_MARGIN
                ),
            ));
        }
    }
    if sc.initial_state.is_some() {
        return Err(err(
            "initial_state",
            "is a simulated plant's starting state; a rig starts where the leg is, at [safety] rest: remove [initial_state]".into(),
        ));
    }
    Ok(())
}

/// What a deploy runs, and where: the scenario with its model and fitted
/// reference, the rig's address, and how often a body pose is kept for a
/// recording.
#[derive(Clone, Copy)]
pub struct Deployment<'a> {
    /// The scenario, checked deployable ([`check_deployable`]).
    pub scenario: &'a Scenario,
    /// The model the URDF gave.
    pub model: &'a ExoModel,
    /// The scenario's reference, fitted.
    pub reference: &'a GaitReference,
    /// The rig ([`parse_rig_url`]).
    pub addr: SocketAddr,
    /// A body pose every `pose_every`-th sample for a recording (0: none),
    /// computed after the run from the measured angles and the URDF, so
    /// the loop itself never allocates.
    pub pose_every: usize,
}

/// The controller a deploy drives the rig with.
pub enum DeployController<'c> {
    /// The scenario's controller of this name, built by the shipped
    /// registry ([`build_controller`]).
    Named(ControllerName),
    /// One built elsewhere (a Python object, a user's own), recorded under
    /// this name.
    Built(ControllerName, &'c mut dyn Controller),
}

/// Runs `controller` on the rig of `d`: the same checks before the rig is
/// touched, the same loop, controller and safety monitor as a simulated
/// run ([`run_loop_with`]), on the clocks of `pacing` and stopped by its
/// operator; the run CSV streamed to `pacing.log` during the run, if
/// given.
pub fn deploy(
    d: &Deployment<'_>,
    controller: DeployController<'_>,
    pacing: Pacing<'_>,
) -> Result<DeployReport, Error> {
    let mut built;
    let (kind, controller) = match controller {
        DeployController::Named(kind) => {
            built = build_controller(&kind, d.scenario, d.model)?;
            (kind, built.as_mut())
        }
        DeployController::Built(kind, c) => (kind, c),
    };
    drive(d, (kind, controller), pacing)
}

/// Every check a deploy makes before the rig is touched, and the plan
/// they passed: the scenario deployable and against the model, the whole
/// plan against the monitor's limits, and a trajectory the drives can
/// carry (whatever `[safety] allow_saturation` says: a rig is never asked
/// for more than its drives give).
fn checked_deploy_plan(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
) -> Result<crate::runtime::Plan, Error> {
    check_deployable(sc, model)?;
    sc.check_against(model)?;
    let limits = SafetyLimits::new(&model.limits, &sc.safety);
    let plan = build_deploy_plan(sc, model, reference);
    check_plan(&plan, reference, &limits)?;
    crate::setup::check_torque_need(sc, model, reference)?;
    Ok(plan)
}

/// [`deploy`] once its controller is at hand.
fn drive(
    d: &Deployment<'_>,
    (kind, controller): (ControllerName, &mut dyn Controller),
    pacing: Pacing<'_>,
) -> Result<DeployReport, Error> {
    let (sc, model, reference) = (d.scenario, d.model, d.reference);
    let plan = checked_deploy_plan(sc, model, reference)?;
    let h = sc.time.sample_time;
    let mut monitor = build_rig_monitor(sc, model);
    // What a recording draws besides the exo, built before the rig is
    // touched: a scenario that cannot build it is refused before anything
    // moves, never after a run whose data would then be lost.
    let drawn = if d.pose_every > 0 {
        scenario_bodies(sc, model, reference)?
    } else {
        Vec::new()
    };
    let url = format!("udp://{}", d.addr);
    let Pacing {
        clocks,
        operator,
        log,
        key,
    } = pacing;
    let mut wall = None;
    let opened = clocks.open(h, &mut wall)?;
    // The log's file exists before the rig is touched.
    let mut stream = match &log {
        Some(path) => Some(stream::LogStream::create(
            path,
            (plan.len() + 16).min(100_000),
        )?),
        None => None,
    };
    // Refused before anything moved: the log's file goes (docs/deploy.md).
    let discard = |e: Error, stream: Option<stream::LogStream>| {
        if let (Some(s), Some(path)) = (stream, &log) {
            let _ = s.finish();
            let _ = std::fs::remove_file(path);
        }
        e
    };
    // Real time before the rig is touched: mlockall faults in every page
    // (seconds, cold), a silence the rig's session must not see.
    let guard = realtime::enter(
        sc.rig.priority * i32::from(opened.realtime),
        sc.rig.lock_memory && opened.realtime,
    );
    let mut rig = match open_rig(sc, d.addr, plan.len(), key, opened.time) {
        Ok(rig) => rig,
        Err(e) => return Err(discard(e, stream)),
    };
    rig.watch(operator.clone());
    // The leg must be where the plan starts before any drive is enabled.
    if let Err(e) = preflight(&mut rig, &plan, sc.safety.rest_tolerance, PREFLIGHT_TRIES) {
        return Err(discard(e, stream));
    }
    let (outcome, realtime, missed) = {
        let clock = opened.clock;
        let outcome = match run_loop_with(
            Backend::Hardware(&mut rig),
            LoopParts {
                controller: &mut *controller,
                monitor: &mut monitor,
                reference,
                plan: &plan,
                pose_every: 0,
            },
            clock,
            &operator,
            stream
                .as_mut()
                .map(|s| s as &mut dyn crate::runtime::SampleSink),
        ) {
            Ok(outcome) => outcome,
            Err(e) => return Err(discard(e, stream)),
        };
        (outcome, guard.report.clone(), clock.missed_deadlines())
    };
    drop(guard); // an ordinary process again for the outputs
    let LoopOutcome {
        mut trace,
        stop,
        during,
    } = outcome;
    let shapes = draw(&mut trace, model, &drawn, d.pose_every);
    let log_failure = stream
        .map(|s| s.finish())
        .and_then(|r| r.err())
        .map(|e| e.to_string());
    let (metrics, partial) = RunMetrics::scored(&trace, stop.is_some(), sc.time.settle_window);
    let timing = TimingStats::of(h, &trace.lateness, missed);
    let events = rig.events().events().to_vec();
    let rig_summary = RigSummary {
        url,
        realtime,
        timing,
        link: rig.stats(),
        events_dropped: rig.events().dropped(),
    };
    Ok(DeployReport {
        run: RunResult {
            controller_info: crate::control::ControllerInfo {
                controller: kind.to_string(),
                ..controller.info()
            },
            controller: kind,
            trace,
            metrics,
            partial,
            shapes,
            drive_train: false,
            stop,
            during,
        },
        rig: rig_summary,
        events,
        log_failure,
    })
}

/// The host's link to the rig at `addr` for a plan of `ticks` samples:
/// its socket opened, nothing sent yet.
fn open_rig(
    sc: &Scenario,
    addr: SocketAddr,
    ticks: usize,
    key: crate::wire::auth::LinkKey,
    time: Box<dyn LinkTime>,
) -> Result<UdpRig, Error> {
    let cfg = UdpRigConfig {
        addr,
        period: sc.time.sample_time,
        spec: sc.rig.clone(),
        expected_ticks: ticks,
        motors: sc
            .actuator
            .resolve()
            .map_err(|(field, message)| sc.field_err(&field, message))?,
        key,
    };
    UdpRig::connect_with(cfg, time).map_err(|e| Error::Rig {
        url: format!("udp://{addr}"),
        message: format!("cannot open a UDP socket: {e}"),
    })
}

/// Fills `trace`'s body poses, every `pose_every`-th sample (0: none),
/// from its measured angles and the URDF, with the scenario's `drawn`
/// bodies placed on them; their shapes.
fn draw(
    trace: &mut crate::trace::Trace,
    model: &ExoModel,
    drawn: &[DrawnBody],
    pose_every: usize,
) -> Vec<BodyShape> {
    if pose_every == 0 {
        return Vec::new();
    }
    let chain = LinkChain::from_robot(&model.robot);
    trace.pose_every = pose_every;
    trace.poses = trace
        .theta
        .iter()
        .step_by(pose_every)
        .map(|q| {
            let mut poses = chain.body_poses(|joint| match joint {
                "hip" => q[0],
                "knee" => q[1],
                _ => 0.0,
            });
            let drawn: Vec<BodyPose> = drawn.iter().filter_map(|d| d.at(&poses)).collect();
            poses.extend(drawn);
            poses
        })
        .collect();
    drawn.iter().map(|d| d.shape.clone()).collect()
}

/// `rig-events.csv`: one row per link event, in the host's clock (s since
/// the drives were enabled). A stop's row stands where the stop reached
/// the link, at its first drives-off command (`drives-off-sent`), and
/// gives in its detail the stop's own time on the loop's clock (the run
/// CSV's `t`); a stop that never reached an enabled link comes last.
pub fn events_csv(report: &DeployReport) -> String {
    use crate::rig::link::EventKind;
    let mut w = crate::table::Writer::new(["t", "tick", "event", "detail"]);
    let stop_row = |t: f64, tick: String| {
        report.run.stop.as_ref().map(|stop| {
            [
                format!("{t:.6}"),
                tick,
                format!("stop:{}", stop.reason()),
                stop.to_string(),
            ]
        })
    };
    let mut stop_written = false;
    for e in &report.events {
        w.row([
            format!("{:.6}", e.t),
            e.tick.to_string(),
            e.kind.name().to_string(),
            String::new(),
        ]);
        if e.kind == EventKind::DrivesOffSent && !stop_written {
            if let Some(row) = stop_row(e.t, e.tick.to_string()) {
                w.row(row);
                stop_written = true;
            }
        }
    }
    if !stop_written {
        let t = report.events.last().map_or(0.0, |e| e.t);
        if let Some(row) = stop_row(t, String::new()) {
            w.row(row);
        }
    }
    w.finish()
}

/// A body the scenario says the rig has but the rig does not measure (the
/// subject's segments, the deck), drawn in a deploy's recording under
/// `scenario/...`: its shape, and where it is relative to an exo link
/// (or the world).
struct DrawnBody {
    shape: BodyShape,
    /// `Some(link)`: `offset` is in that exo link's frame; `None`: in the
    /// world's.
    link: Option<String>,
    offset: Isometry3<f64>,
}

impl DrawnBody {
    /// Its pose among the exo links' `poses`.
    fn at(&self, poses: &[BodyPose]) -> Option<BodyPose> {
        let pose = match &self.link {
            Some(link) => poses.iter().find(|p| &p.name == link)?.pose * self.offset,
            None => self.offset,
        };
        Some(BodyPose {
            name: self.shape.name.clone(),
            pose,
        })
    }
}

/// What the scenario's simulated plant has besides the exo (the subject,
/// the deck), placed as that plant places them at its start: each
/// segment on its exo link (a strapped one where its straps hold it at
/// rest), the deck at rest in the world. Named `scenario/<body>`: drawn
/// from the scenario, not measured.
fn scenario_bodies(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
) -> Result<Vec<DrawnBody>, Error> {
    if sc.plant.kind != crate::scenario::PlantKind::Rapier
        || (sc.human.is_none() && !sc.contact.enabled)
    {
        return Ok(Vec::new());
    }
    let plant = crate::setup::build_plant(sc, model, reference)?;
    let poses = plant.body_poses();
    let links = &model.groups.children;
    let mut out = Vec::new();
    for shape in plant.body_shapes() {
        let Some(body) = poses.iter().find(|p| p.name == shape.name) else {
            continue;
        };
        let link = match shape.name.as_str() {
            "human/thigh" => Some(&links[0]),
            "human/shank" => Some(&links[1]),
            "human/foot" => Some(&links[2]),
            _ => None,
        }
        .map(|l| format!("exo/{l}"));
        let offset = match &link {
            Some(l) => {
                let Some(parent) = poses.iter().find(|p| &p.name == l) else {
                    continue;
                };
                parent.pose.inverse() * body.pose
            }
            None => body.pose,
        };
        out.push(DrawnBody {
            shape: BodyShape {
                name: format!("scenario/{}", shape.name),
                shape: shape.shape,
            },
            link,
            offset,
        });
    }
    Ok(out)
}
