//! The seam and the safety monitor: the control loop against a scripted
//! mock backend, and a latched stop for each trigger.

use crate::common;
use crate::common::Tampered;

use nalgebra::Vector2;

use exo_testbed::control::Controller;
use exo_testbed::model::ExoModel;
use exo_testbed::plant::{
    Actuator, ActuatorError, AnalyticPlant, AnalyticPlantConfig, Command, CommandInterface,
    Interfaces, Measurement, Simulation,
};
use exo_testbed::reference::{GaitReference, RefSample};
use exo_testbed::runtime::{
    run_loop, Backend, Clock, LoopOutcome, LoopParts, Plan, SimClock, Stop, WallClock,
};
use exo_testbed::safety::{SafetyLimits, SafetyMonitor, Trigger};
use exo_testbed::scenario::SafetySpec;

/// Every interface, torque commands: what the scripted backends offer.
pub const ALL_INTERFACES: Interfaces = Interfaces {
    velocity: true,
    interaction_torque: true,
    foot_force: true,
    command: CommandInterface::Torque,
    damping: false,
};

/// A backend that plays a script: the k-th read returns `measure(k)` (an
/// error where it says so) and logs every call.
struct Scripted {
    k: usize,
    measure: Box<dyn Fn(usize) -> Result<Measurement, ActuatorError>>,
    log: Vec<String>,
    held: Command,
    /// The command held over each advance.
    held_over: Vec<Command>,
}

impl Scripted {
    fn new(measure: impl Fn(usize) -> Result<Measurement, ActuatorError> + 'static) -> Self {
        Self {
            k: 0,
            measure: Box::new(measure),
            log: vec![],
            held: Command::OFF,
            held_over: vec![],
        }
    }
}

impl Actuator for Scripted {
    fn name(&self) -> &'static str {
        "scripted"
    }
    fn interfaces(&self) -> Interfaces {
        ALL_INTERFACES
    }
    fn activate(&mut self) -> Result<(), ActuatorError> {
        self.log.push("activate".into());
        Ok(())
    }
    fn deactivate(&mut self) -> Result<(), ActuatorError> {
        self.log.push("deactivate".into());
        self.held = Command::OFF;
        Ok(())
    }
    fn read(&mut self) -> Result<Measurement, ActuatorError> {
        self.log.push("read".into());
        self.k += 1;
        (self.measure)(self.k - 1)
    }
    fn write(&mut self, command: &Command) -> Result<(), ActuatorError> {
        self.log.push(format!(
            "write {} {}",
            command.tau[0],
            if command.enable { "on" } else { "off" }
        ));
        self.held = *command;
        Ok(())
    }
}

impl Simulation for Scripted {
    fn advance(&mut self, _period: f64) -> Result<(), ActuatorError> {
        self.log.push("advance".into());
        self.held_over.push(self.held);
        Ok(())
    }
    fn end_exercise(&mut self, _fade: exo_testbed::plant::Fade) {}
    fn body_poses(&self) -> Vec<exo_testbed::model::BodyPose> {
        Vec::new()
    }
}

/// Commands τ = [k, 0] N·m at its k-th update.
#[derive(Default)]
struct Counting {
    updates: usize,
}

impl Controller for Counting {
    fn name(&self) -> &'static str {
        "counting"
    }
    fn reset(&mut self) {
        self.updates = 0;
    }
    fn update(&mut self, _dt: f64, _r: &RefSample, _m: &Measurement) -> Vector2<f64> {
        self.updates += 1;
        Vector2::new(self.updates as f64, 0.0)
    }
    fn predict(&mut self, _dt: f64, _r: &RefSample) -> Vector2<f64> {
        Vector2::new(self.updates as f64, 0.0)
    }
}

/// A constant torque.
struct Constant(Vector2<f64>);

impl Controller for Constant {
    fn name(&self) -> &'static str {
        "constant"
    }
    fn reset(&mut self) {}
    fn update(&mut self, _dt: f64, _r: &RefSample, _m: &Measurement) -> Vector2<f64> {
        self.0
    }
    fn predict(&mut self, _dt: f64, _r: &RefSample) -> Vector2<f64> {
        self.0
    }
}

const H: f64 = 0.01;

fn model() -> ExoModel {
    common::model()
}

fn reference() -> GaitReference {
    common::reference(&common::scenario("paper-sim-load-I"))
}

/// The shipped URDF's limits with the default `[safety]` margins.
fn monitor(enabled: bool) -> SafetyMonitor {
    SafetyMonitor::new(
        SafetyLimits::new(&model().limits, &SafetySpec::default()),
        exo_testbed::safety::Watch::from_enabled(enabled),
    )
}

fn healthy(k: usize) -> Result<Measurement, ActuatorError> {
    Ok(Measurement::at(k as f64 * H, Vector2::new(0.1, -0.3)))
}

fn run(
    backend: &mut dyn Simulation,
    ctrl: &mut dyn Controller,
    mon: &mut SafetyMonitor,
    n: usize,
    clock: &mut dyn Clock,
) -> LoopOutcome {
    let r = reference();
    let plan = Plan::trajectory(H, &r, n as f64 * H);
    run_loop(
        Backend::Simulated(backend),
        LoopParts {
            controller: ctrl,
            monitor: mon,
            reference: &r,
            plan: &plan,
            pose_every: 0,
        },
        clock,
    )
    .unwrap()
}

#[test]
fn the_loop_reads_updates_writes_then_ticks_and_holds_the_command() {
    let mut b = Scripted::new(healthy);
    let mut c = Counting::default();
    let out = run(&mut b, &mut c, &mut monitor(true), 5, &mut SimClock);
    assert!(out.stop.is_none(), "{:?}", out.stop);
    assert_eq!(out.trace.t.len(), 5);
    assert_eq!(c.updates, 5);
    let mut expected = vec!["activate".to_string()];
    for k in 1..=5 {
        expected.push("read".into());
        expected.push(format!("write {k} on"));
        if k < 5 {
            expected.push("advance".into());
        }
    }
    expected.push("deactivate".into());
    assert_eq!(b.log, expected);
    // Each advance holds the command written just before it.
    let held: Vec<f64> = b.held_over.iter().map(|c| c.tau[0]).collect();
    assert_eq!(held, [1.0, 2.0, 3.0, 4.0]);
    assert!(b.held_over.iter().all(|c| c.enable));
    assert_eq!(out.trace.lateness, [0.0; 4]);
}

/// The loop on the wall clock: it sleeps until each of its 20 ticks is due
/// (at least 20 periods in all), records each tick's lateness, finite and
/// never negative, and does not sleep much past the deadlines: a clock
/// that slept each tick's whole deadline from its wake-up (210 periods,
/// 1.05 s) fails the upper bound. How far past 20 periods it ends depends
/// on this machine's load (0.15-0.19 s with three CPU hogs on 2 cores,
/// against 0.1 s), so the exact claim, absolute deadlines, is
/// `a_wall_clock_keeps_absolute_deadlines`'s, on the times it is given.
#[test]
fn a_wall_clock_paces_the_loop_and_reports_lateness() {
    // 20 ticks of 5 ms: bounded to about 0.1 s on an idle machine.
    let period = 0.005;
    let mut b = Scripted::new(healthy);
    let start = std::time::Instant::now();
    let mut clock = WallClock::new(period);
    let r = reference();
    let plan = Plan::trajectory(period, &r, 21.0 * period);
    let out = run_loop(
        Backend::Hardware(&mut b),
        LoopParts {
            controller: &mut Counting::default(),
            monitor: &mut monitor(true),
            reference: &r,
            plan: &plan,
            pose_every: 0,
        },
        &mut clock,
    )
    .unwrap();
    let elapsed = start.elapsed().as_secs_f64();
    assert!(out.stop.is_none());
    // 20 ticks, less those this machine dropped (the plan catches up).
    let ticks = out.trace.lateness.len() as u64;
    assert!(
        ticks <= 20 && ticks + clock.missed_deadlines() >= 20,
        "{ticks} ticks"
    );
    assert!(out
        .trace
        .lateness
        .iter()
        .all(|l| *l >= 0.0 && l.is_finite()));
    assert!(elapsed >= 20.0 * period, "{elapsed} s");
    assert!(
        elapsed < 20.0 * period + 0.5,
        "{elapsed} s for 20 ticks of {period} s"
    );
}

/// Deadlines are absolute: whenever the loop asks for the next tick
/// (before it is due, half a period after, just under a period after),
/// tick k is due k periods after tick 0, so lateness never accumulates
/// into drift. A clock that scheduled each tick a period after the later
/// of its deadline and the ask would have tick 20 due periods late.
#[test]
fn a_wall_clock_keeps_absolute_deadlines() {
    use std::time::Duration;
    let period = Duration::from_millis(5);
    let mut clock = WallClock::new(period.as_secs_f64());
    // Asked 1.5, 1.999, then 0.1 of a period after the previous tick was
    // due: half a period late, just under a whole one late, early.
    let offsets = [100u32, 1500, 1999];
    let mut asked = Duration::ZERO;
    for k in 1..=20u32 {
        let (due, dropped) = clock.next_deadline(asked);
        assert_eq!(
            (due, dropped),
            (period * k, 0),
            "tick {k} asked at {asked:?}"
        );
        asked = due + period * offsets[k as usize % 3] / 1000;
    }
}

#[test]
fn a_backend_error_mid_run_keeps_the_samples_and_ends_with_zero_torque() {
    let mut b = Scripted::new(|k| {
        if k == 5 {
            Err(ActuatorError::LinkLost {
                t: k as f64 * H,
                detail: "no datagram for 2 periods".into(),
            })
        } else {
            healthy(k)
        }
    });
    let out = run(
        &mut b,
        &mut Counting::default(),
        &mut monitor(true),
        10,
        &mut SimClock,
    );
    assert_eq!(out.trace.t.len(), 5, "the 5 samples before the error");
    match &out.stop {
        Some(Stop::Backend(ActuatorError::LinkLost { .. })) => {}
        other => panic!("{other:?}"),
    }
    assert_eq!(out.stop.as_ref().unwrap().reason(), "link-lost");
    let tail: Vec<&str> = b.log.iter().rev().take(3).map(String::as_str).collect();
    assert_eq!(tail, ["deactivate", "write 0 off", "read"]);
}

/// What a test does to a measurement.
type Corruption = fn(&mut Measurement);

/// The bare analytic leg hanging at rest (θ = 0), no disturbances.
fn hanging_leg() -> AnalyticPlant {
    let m = model();
    AnalyticPlant::new(AnalyticPlantConfig::bare(
        m.params,
        m.limits,
        1e-3,
        (Vector2::zeros(), Vector2::zeros()),
    ))
}

/// Runs `ctrl` on the hanging leg (with `corrupt` applied from sample 10)
/// for up to 3 s; returns the outcome and every command written.
fn trip(ctrl: &mut dyn Controller, corrupt: Option<Corruption>) -> (LoopOutcome, Vec<Command>) {
    let mut b = Tampered::new(hanging_leg(), move |k, mut m| {
        if let Some(f) = corrupt.filter(|_| k >= 10) {
            f(&mut m);
        }
        m
    });
    let out = run(&mut b, ctrl, &mut monitor(true), 300, &mut SimClock);
    (out, b.written)
}

/// The stop latched at the last sample, the command written at that sample
/// was already zero with the drives off (0 control periods from trigger to
/// zero torque), and nothing but that followed.
fn assert_latched(out: &LoopOutcome, written: &[Command], trigger: Trigger, joint: Option<&str>) {
    let fault = match &out.stop {
        Some(Stop::Safety(f)) => f,
        other => panic!("expected a safety stop, got {other:?}"),
    };
    assert_eq!(fault.trigger, trigger, "{fault}");
    assert_eq!(fault.joint, joint, "{fault}");
    let n = out.trace.t.len();
    assert!((fault.t - out.trace.t[n - 1]).abs() < 1e-9, "{fault}");
    assert_eq!(
        out.trace.tau[n - 1],
        [0.0, 0.0],
        "zero torque in the trigger's own sample"
    );
    let last = written.iter().rposition(|c| c.enable).map_or(0, |i| i + 1);
    assert_eq!(
        last,
        n - 1,
        "torque was written only before the trigger's sample"
    );
    assert!(written[n - 1..].iter().all(|c| *c == Command::OFF));
}

#[test]
fn an_angle_out_of_range_latches_a_stop() {
    // 1.5 N·m on the knee: it creeps past its +5° stop (the analytic leg
    // has no hard stop), slowly.
    let (out, w) = trip(&mut Constant(Vector2::new(0.0, 1.5)), None);
    assert_latched(&out, &w, Trigger::Angle, Some("knee"));
    let f = out.stop.as_ref().unwrap().fault().unwrap();
    assert!(
        f.value > f.limit && (f.limit - (0.0873 + 0.005)).abs() < 1e-3,
        "{f}"
    );
}

#[test]
fn a_speed_over_the_limit_latches_a_stop() {
    // −20 N·m on the knee: it flexes, reaching 3.1 rad/s far inside its
    // 75° of flexion range.
    let (out, w) = trip(&mut Constant(Vector2::new(0.0, -20.0)), None);
    assert_latched(&out, &w, Trigger::Velocity, Some("knee"));
    let f = out.stop.as_ref().unwrap().fault().unwrap();
    assert!(f.value.abs() > 3.1 && f.limit == 3.1, "{f}");
}

#[test]
fn a_torque_command_over_the_limit_latches_a_stop() {
    let (out, w) = trip(&mut Constant(Vector2::new(0.0, -80.0)), None);
    assert_latched(&out, &w, Trigger::Torque, Some("knee"));
    assert_eq!(out.trace.t.len(), 1, "at the first command");
}

#[test]
fn a_nan_from_the_controller_latches_a_stop() {
    let (out, w) = trip(&mut Constant(Vector2::new(f64::NAN, 0.0)), None);
    assert_latched(&out, &w, Trigger::NonFiniteCommand, Some("hip"));
}

/// A controller that fails at its 5th update, as a Python controller's
/// exception does.
struct FailsAt5(usize);

impl Controller for FailsAt5 {
    fn name(&self) -> &str {
        "fails"
    }
    fn reset(&mut self) {}
    fn update(&mut self, _dt: f64, _r: &RefSample, _m: &Measurement) -> Vector2<f64> {
        self.0 += 1;
        Vector2::new(1.0, 1.0)
    }
    fn predict(&mut self, _dt: f64, _r: &RefSample) -> Vector2<f64> {
        Vector2::zeros()
    }
    fn failure(&self) -> Option<String> {
        (self.0 >= 5).then(|| "ZeroDivisionError: division by zero".to_string())
    }
}

#[test]
fn a_failed_controller_latches_a_stop_that_says_why() {
    let (out, w) = trip(&mut FailsAt5(0), None);
    assert_latched(&out, &w, Trigger::Controller, None);
    assert_eq!(out.trace.t.len(), 5, "at the failing update");
    let stop = out.stop.unwrap().to_string();
    assert!(
        stop.ends_with("the controller failed: ZeroDivisionError: division by zero"),
        "{stop}"
    );
}

#[test]
fn a_nan_injected_into_a_sensor_latches_a_stop() {
    let (out, w) = trip(
        &mut Constant(Vector2::new(0.0, 0.5)),
        Some(|m| m.theta[1] = f64::NAN),
    );
    assert_latched(&out, &w, Trigger::NonFiniteSensor, Some("knee"));
    assert_eq!(out.trace.t.len(), 11, "at the first corrupted sample");
}

#[test]
fn an_e_stop_latches_a_stop_at_once() {
    let mut b = Scripted::new(|k| {
        let mut m = healthy(k)?;
        m.status.estop = k >= 7;
        Ok(m)
    });
    let mut mon = monitor(true);
    let out = run(
        &mut b,
        &mut Counting::default(),
        &mut mon,
        20,
        &mut SimClock,
    );
    match &out.stop {
        Some(Stop::Safety(f)) => assert_eq!(f.trigger, Trigger::EStop),
        other => panic!("{other:?}"),
    }
    assert_eq!(out.trace.t.len(), 8);
    // Torque up to sample 6; the e-stop's own sample writes zero, drives off.
    let writes: Vec<&str> = b
        .log
        .iter()
        .filter(|l| l.starts_with("write"))
        .map(String::as_str)
        .collect();
    assert_eq!(writes[6], "write 7 on");
    assert!(
        writes[7..].iter().all(|w| *w == "write 0 off"),
        "{writes:?}"
    );
    // The latch holds until an explicit reset.
    assert!(mon.fault().is_some());
    mon.check_measurement(1.0, &Measurement::at(1.0, Vector2::zeros()));
    assert!(mon.fault().is_some());
    mon.reset();
    assert!(mon.fault().is_none());
}

#[test]
fn a_disabled_monitor_passes_commands_through() {
    let (out, _) = {
        let mut b = Tampered::new(hanging_leg(), |_, m| m);
        let out = run(
            &mut b,
            &mut Constant(Vector2::new(0.0, 1.5)),
            &mut monitor(false),
            100,
            &mut SimClock,
        );
        (out, b.written)
    };
    assert!(out.stop.is_none(), "{:?}", out.stop);
}

/// The paper's simulation setup on the analytic plant, load I, TSC-LADRC
/// only, with `extra` TOML appended.
fn analytic_scenario(dir: &std::path::Path, name: &str, extra: &str) -> String {
    let text = format!(
        "controllers = [\"tsc-ladrc\"]\n[plant]\nkind = \"analytic\"\n[disturbance]\nload = \"I\"\n{extra}"
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn summary(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn infeasible_references_are_refused_before_the_run() {
    let dir = common::tmp("infeasible");
    // A normal gait cycle at walking speed (1.1 s): the knee needs 5.7 rad/s.
    let fast = analytic_scenario(&dir, "fast", "[reference]\nperiod = 1.1\ncycles = 3\n");
    // The knee column with the wrong sign: +58° of "flexion" past the +5° stop.
    let flipped = analytic_scenario(&dir, "flipped", "[reference]\nknee_sign = -1.0\n");
    for (sc, needles) in [
        (
            &fast,
            &[
                "knee reference speed 5.7",
                "at t = ",
                "over 1.550 rad/s",
                "50 % of the velocity limit 3.100 rad/s",
                "--time-scale 3.69",
            ][..],
        ),
        (
            &flipped,
            &[
                "knee reference 0.09",
                "at t = ",
                "outside the joint range",
                "limit 0.0923 rad",
            ][..],
        ),
    ] {
        let out_dir = dir.join("out");
        let out = common::testbed(&["run", "--scenario", sc, "--out", out_dir.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        for n in needles {
            assert!(err.contains(n), "`{n}` in {err}");
        }
        assert!(
            !out_dir.exists(),
            "refused before anything ran or was written"
        );
    }
}

#[test]
fn time_scale_makes_a_fast_recording_feasible_and_the_stretched_run_tracks() {
    let dir = common::tmp("time-scale");
    let fast = analytic_scenario(&dir, "fast", "[reference]\nperiod = 1.1\ncycles = 3\n");
    let out_dir = dir.join("out");
    let out = common::testbed(&[
        "run",
        "--scenario",
        &fast,
        "--time-scale",
        "3.7",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    common::ok(&out);
    let run = &summary(&out_dir)["runs"][0];
    // 3 cycles of 1.1 s × 3.7 at 0.01 s.
    assert_eq!(run["trajectory_samples"], 1221, "{run}");
    // The paper's bounds for TSC-LADRC, after the start-up transient.
    let settled = |j: &str| run["joints"][j]["max_abs_error_settled"].as_f64().unwrap();
    assert!(settled("hip") < 0.02 && settled("knee") < 0.04, "{run}");
    // A bad value is bad input.
    let out = common::testbed(&["run", "--scenario", &fast, "--time-scale", "0"]);
    assert_eq!(out.status.code(), Some(2));
}

/// The feasibility check and the monitor agree. The suggested `--time-scale`
/// is absolute (not a factor on the one given), and the default scenario
/// runs to completion for every controller there; a reference the monitor
/// would stop on for speed (0.203: TSC-LADRC's knee reached −3.106 rad/s
/// against 3.1 with the check passing at a 3.09 rad/s reference) is refused
/// before anything moves.
#[test]
fn the_suggested_time_scale_is_absolute_and_the_monitor_agrees_with_the_check() {
    let out = common::testbed(&["run", "--time-scale", "0.11"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let suggested: f64 = err
        .split("--time-scale ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("a --time-scale value in {err}"));
    // The default gait's knee peaks at 5.704 rad/s at 0.11: 0.11 × 5.704 / 1.55.
    assert!((suggested - 0.41).abs() < 1e-9, "{err}");
    let out = common::testbed(&["run", "--time-scale", &suggested.to_string()]);
    common::ok(&out);
    let out = common::testbed(&["run", "--time-scale", "0.203"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--time-scale 0.41"), "{err}");
}

/// Soft start and stop (the default 1 s each): over the first half of the
/// soft start the torque envelope ramps 0 → 1 with the rest pose held; only
/// then, at full torque, does the leg move to the first pose (a move
/// lengthened from 0.5 s to keep the hip under half its speed limit); the
/// soft stop mirrors it. No command exceeds the envelope, the trajectory
/// starts on its first pose, and the metrics cover its samples only.
#[test]
fn soft_start_and_stop_ramp_the_torque_hold_the_pose_and_leave_the_metrics_alone() {
    let dir = common::tmp("soft");
    let sc = analytic_scenario(&dir, "soft", "");
    let out_dir = dir.join("out");
    let out = common::testbed(&["run", "--scenario", &sc, "--out", out_dir.to_str().unwrap()]);
    common::ok(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("soft start: the move takes 0.52 s, not 0.50 s"),
        "{stdout}"
    );
    let scenario = exo_testbed::scenario::Scenario::from_file(std::path::Path::new(&sc)).unwrap();
    let reference = common::reference(&scenario);
    let plan = exo_testbed::setup::build_plan(&scenario, &model(), &reference);
    assert_eq!((plan.ramp_up, plan.move_up, plan.track), (50, 52, 3000));
    assert_eq!((plan.move_down, plan.ramp_down), (52, 50));
    let n = plan.len();
    let run = &summary(&out_dir)["runs"][0];
    assert_eq!(run["samples"], n, "{run}");
    assert_eq!(run["trajectory_samples"], 3000, "{run}");
    let csv = std::fs::read_to_string(out_dir.join("run-tsc-ladrc.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let (scale, tau, theta_r, e) = (14, [7, 8], [1, 2], [5, 6]);
    assert_eq!(rows.len(), n);
    let (up, w) = (plan.soft_start(), plan.window());
    for (k, r) in rows.iter().enumerate() {
        let expected = if k < 50 {
            k as f64 / 50.0
        } else if k < n - 50 {
            1.0
        } else {
            1.0 - (k - (n - 51)) as f64 / 50.0
        };
        assert!(
            (r[scale] - expected).abs() < 1e-4,
            "row {k}: envelope {}",
            r[scale]
        );
        for j in tau {
            assert!(
                r[j].abs() <= r[scale] * 60.0 + 1e-6,
                "row {k}: τ {} over the envelope",
                r[j]
            );
        }
        let at_rest = [r[theta_r[0]], r[theta_r[1]]] == [0.0, 0.0];
        if k < 50 || k >= n - 50 {
            assert!(at_rest, "row {k}: rest held while the torque ramps");
        }
        if !at_rest {
            assert_eq!(r[scale], 1.0, "row {k}: the leg moves at full torque only");
        }
    }
    assert_eq!(rows[n - 1][scale], 0.0, "ends at zero torque");
    let first = reference.sample(0.0).theta;
    for i in 0..2 {
        assert!(
            (rows[up][theta_r[i]] - first[i]).abs() < 1e-7,
            "the trajectory starts on θr(0)"
        );
        assert!(
            (rows[up - 1][theta_r[i]] - first[i]).abs() < 1e-6,
            "reached by the soft start"
        );
    }
    // The metrics are the trajectory's: RMSE over its rows.
    for (i, j) in ["hip", "knee"].iter().enumerate() {
        let ss: f64 = rows[w.clone()].iter().map(|r| r[e[i]] * r[e[i]]).sum();
        let rmse = (ss / 3000.0).sqrt();
        let reported = run["joints"][*j]["rmse"].as_f64().unwrap();
        assert!((rmse - reported).abs() < 1e-9, "{j}: {rmse} vs {reported}");
    }
}

/// A frozen encoder: the same angle while the velocity sensor says the
/// joint moves at 0.8 rad/s trips the monitor at the third repeat; at
/// 0.1 rad/s (a joint nearly at rest, an encoder between counts) or on
/// held samples it does not.
#[test]
fn a_frozen_encoder_is_caught_against_the_velocity_sensor() {
    use exo_testbed::plant::Measurement;
    let sample = |k: usize, knee: f64, v: f64, fresh: bool| Measurement {
        theta_dot: Some(Vector2::new(0.0, v)),
        fresh,
        ..Measurement::at(k as f64 * 0.01, Vector2::new(0.1, knee))
    };
    let mut m = monitor(true);
    assert!(m
        .check_measurement(0.0, &sample(0, -0.30, 0.8, true))
        .is_none());
    for k in 1..=2 {
        assert!(
            m.check_measurement(k as f64 * 0.01, &sample(k, -0.30, 0.8, true))
                .is_none(),
            "sample {k}"
        );
    }
    let f = m
        .check_measurement(0.03, &sample(3, -0.30, 0.8, true))
        .cloned()
        .expect("tripped at the third repeat");
    assert_eq!((f.trigger, f.joint), (Trigger::FrozenEncoder, Some("knee")));
    assert!(f.to_string().contains("knee encoder frozen"), "{f}");

    let mut slow = monitor(true);
    let mut held = monitor(true);
    for k in 0..10 {
        assert!(slow
            .check_measurement(k as f64 * 0.01, &sample(k, -0.30, 0.1, true))
            .is_none());
        assert!(held
            .check_measurement(k as f64 * 0.01, &sample(k, -0.30, 0.8, k == 0))
            .is_none());
    }
    // A moving encoder at speed is fine.
    let mut moving = monitor(true);
    for k in 0..10 {
        assert!(moving
            .check_measurement(
                k as f64 * 0.01,
                &sample(k, -0.30 + 0.008 * k as f64, 0.8, true)
            )
            .is_none());
    }
}

/// WallClock's dropped-tick path, on the times it is given: a loop whose
/// period's work takes 3.5 periods asks for tick 2 at 4.5 periods, in
/// period 4: ticks 2 and 3, which it could not begin, are dropped and
/// counted (in the tick and in `missed_deadlines`), and tick 4 runs half a
/// period late. Just under a period late is late, not dropped; a whole
/// period late drops one.
#[test]
fn a_wall_clock_drops_the_ticks_a_loop_overran() {
    use exo_testbed::runtime::Clock;
    use std::time::Duration;
    let period = Duration::from_millis(20);
    let mut clock = WallClock::new(period.as_secs_f64());
    assert_eq!(clock.next_deadline(period / 10), (period, 0));
    // Overrun: the work of this period takes 3.5 periods.
    let woke = period + period * 7 / 2;
    let (due, dropped) = clock.next_deadline(woke);
    assert_eq!(
        dropped, 2,
        "due at 2 periods, woke at 4.5: ticks 2 and 3 dropped"
    );
    assert_eq!(clock.missed_deadlines(), 2);
    assert_eq!(due, period * 4, "tick 4 runs in its own period");
    assert_eq!(woke - due, period / 2);
    // Just under a whole period late is late, not dropped.
    assert_eq!(
        clock.next_deadline(period * 6 - Duration::from_micros(1)),
        (period * 5, 0)
    );
    assert_eq!(clock.missed_deadlines(), 2);
    // Tick 6, due at 6 periods, asked at 7: dropped; tick 7 runs on time.
    assert_eq!(clock.next_deadline(period * 7), (period * 7, 1));
    assert_eq!(clock.missed_deadlines(), 3);
}

/// The same overrun on the wall clock itself: however long this machine
/// stalls on top of the 3.5 periods slept, at least ticks 2 and 3 are
/// dropped, and each is counted once. Bounded: about 6 periods of 20 ms.
#[test]
fn a_wall_clock_that_overran_drops_and_counts_what_it_missed() {
    use exo_testbed::runtime::Clock;
    let period = 0.02;
    let mut clock = WallClock::new(period);
    clock.start();
    clock.tick();
    let missed = clock.missed_deadlines();
    std::thread::sleep(std::time::Duration::from_secs_f64(3.5 * period));
    let t = clock.tick();
    assert!(t.dropped >= 2, "{t:?}");
    assert_eq!(clock.missed_deadlines(), missed + u64::from(t.dropped));
}

/// A sensor the backend declares absent is not a fault (its NaN is not
/// judged); a sensor present that reports itself invalid, or reads NaN,
/// is.
#[test]
fn an_absent_sensor_is_not_an_invalid_one() {
    let q = Vector2::new(0.1, -0.3);
    let mut absent = Measurement::at(0.0, q);
    absent.tau_hr = Vector2::repeat(f64::NAN);
    absent.foot_normal_force = f64::NAN;
    absent.status.strap_sensors = false;
    absent.status.foot_sensor = false;
    let mut m = monitor(true);
    assert!(
        m.check_measurement(0.0, &absent).is_none(),
        "{:?}",
        m.fault()
    );
    let mut present = absent;
    present.status.strap_sensors = true;
    let mut m = monitor(true);
    let f = m
        .check_measurement(0.0, &present)
        .cloned()
        .expect("NaN τHR from a sensor present");
    assert_eq!(f.trigger, Trigger::NonFiniteSensor);
    let mut invalid = Measurement::at(0.0, q);
    invalid.status.force_valid = false;
    let mut m = monitor(true);
    let f = m
        .check_measurement(0.0, &invalid)
        .cloned()
        .expect("an invalid sensor");
    assert_eq!(f.trigger, Trigger::InvalidSensor);
}

/// The velocity check divides the encoder's motion by the rig's own time
/// between samples, not the loop's: a knee moving at 1.5 rad/s, sampled
/// every 1 ms by the rig (its stamps), seen by a loop whose times jitter
/// ±0.1 ms with the link's latency, is not a sensor fault; a velocity
/// sensor that lies by 1 rad/s still is. On the loop's times the honest
/// sensor tripped 2.1 ms in (off by 0.25 rad/s against a 0.17 rad/s bound).
#[test]
fn the_velocity_check_uses_the_rigs_sample_times() {
    use exo_testbed::plant::Measurement;
    let h = 0.001;
    let sample = |k: usize, lie: f64| Measurement {
        theta_dot: Some(Vector2::new(0.0, 1.5 + lie)),
        ..Measurement::at(k as f64 * h, Vector2::new(0.1, -0.6 + 1.5 * h * k as f64))
    };
    let loop_t = |k: usize| k as f64 * h + if k.is_multiple_of(2) { 1e-4 } else { -1e-4 };
    let check = |lie: f64| {
        // Continuous encoders and 200 rad/s²: a bound near 0.15 rad/s.
        let mut m = monitor(true)
            .with_encoder(0)
            .with_velocity_check([200.0, 200.0], [0.0, 0.0]);
        (0..200).find_map(|k| m.check_measurement(loop_t(k), &sample(k, lie)).cloned())
    };
    assert!(check(0.0).is_none(), "{:?}", check(0.0));
    let f = check(1.0).expect("a lying velocity sensor stops");
    assert_eq!(
        (f.trigger, f.joint),
        (Trigger::VelocityMismatch, Some("knee"))
    );
}

/// The case as it was found: a rig moving the knee at 6 rad/s (about twice
/// its 3.1 rad/s limit) while its velocity sensor reports 0. The deploy's
/// monitor (`setup::build_rig_monitor` of the rig-loopback scenario, 100 Hz)
/// stops at t = 0.020 s as a velocity-mismatch sensor fault (6.000 rad/s off
/// against a 1.272 rad/s bound, two samples in a row: one glitch alone
/// does not stop a person's session); with the sensor declared absent
/// (VELOCITY VALID clear) the same motion stops on the speed limit at
/// 0.010 s. Before the check, the reported 0 passed the speed limit and
/// the run went on.
#[test]
fn a_knee_at_6_rad_s_reported_still_stops_within_a_period() {
    let sc =
        exo_testbed::scenario::Scenario::from_file(&common::repo("scenarios/rig-loopback.toml"))
            .unwrap();
    let h = sc.time.sample_time;
    assert_eq!(h, 0.01);
    let sample = |k: usize, reported: Option<f64>| Measurement {
        theta_dot: reported.map(|v| Vector2::new(0.0, v)),
        ..Measurement::at(k as f64 * h, Vector2::new(0.1, -0.9 + 6.0 * h * k as f64))
    };
    for (reported, trigger, at) in [
        (Some(0.0), Trigger::VelocityMismatch, 2),
        (None, Trigger::Velocity, 1),
    ] {
        let mut m = exo_testbed::setup::build_rig_monitor(&sc, &model());
        let stop = (0..10).find_map(|k| {
            m.check_measurement(k as f64 * h, &sample(k, reported))
                .cloned()
                .map(|f| (k, f))
        });
        let (k, f) = stop.unwrap_or_else(|| panic!("{reported:?}: the knee at 6 rad/s ran on"));
        assert_eq!((f.trigger, f.joint), (trigger, Some("knee")), "{f}");
        assert_eq!(k, at, "{reported:?}: stopped at sample {k}: {f}");
    }
}

/// A host stalled in its sleep (issue 42: a SIGSTOP 1.2 s into a deploy):
/// the tick that wakes 3.6 periods late counts the 3 periods it slept
/// through as dropped in that same tick, so the sample it starts is on its
/// true time (tick 4 + 0.6 of a period), not on tick 1's; the next tick is
/// due at least half a period after that wake (tick 5, 0.4 of a period
/// later, is dropped: tick 6), so no sample follows by a sliver. Before,
/// the wake was taken as on time and the three drops came at the next
/// tick, a fraction of a period later, told three periods had passed.
#[test]
fn a_tick_that_wakes_late_counts_the_periods_slept_through() {
    use exo_testbed::runtime::TickGrid;
    use std::time::Duration;
    let p = Duration::from_millis(10);
    let mut grid = TickGrid::new(p);
    let (due, dropped) = grid.next_deadline(p / 10);
    assert_eq!((due, dropped), (p, 0));
    let tick = grid.woke(p + p * 36 / 10, dropped);
    assert_eq!(tick.dropped, 3, "{tick:?}");
    assert!((tick.late - 0.006).abs() < 1e-12, "{tick:?}");
    assert_eq!(grid.missed(), 3);
    let (due, dropped) = grid.next_deadline(p * 46 / 10 + p / 20);
    assert_eq!((due, dropped), (p * 6, 1), "the sliver of tick 5 dropped");
    let tick = grid.woke(p * 6, dropped);
    assert_eq!((tick.dropped, tick.late), (1, 0.0));
    // On time again: nothing dropped.
    let (due, dropped) = grid.next_deadline(p * 6 + p / 10);
    assert_eq!((due, dropped), (p * 7, 0));
    assert_eq!(grid.woke(p * 7, 0).dropped, 0);
    assert_eq!(grid.missed(), 4);
}

/// A host stalled after its wake, before the read (a SIGSTOP that lands
/// between the clock's tick and the measurement): seen again before the
/// read, the tick moves to the time the measurement is taken at, the
/// periods since its deadline dropped and counted, and after half a
/// period or more the next tick is due half a period after the read at
/// the earliest. Under [`exo_testbed::runtime::ON_GRID`] of a period since
/// the wake, the tick stays as it began.
#[test]
fn a_tick_seen_again_after_a_stall_moves_to_the_read() {
    use exo_testbed::runtime::TickGrid;
    use std::time::Duration;
    let p = Duration::from_millis(10);
    let mut grid = TickGrid::new(p);
    let (due, dropped) = grid.next_deadline(p / 10);
    assert_eq!((due, dropped), (p, 0));
    let tick = grid.woke(p + p / 100, dropped);
    assert_eq!(tick.dropped, 0);
    let jitter = p.mul_f64(exo_testbed::runtime::ON_GRID);
    assert_eq!(grid.reread(p + p / 100 + jitter / 2), None, "jitter");
    // Frozen 2.4 periods after the wake: the read is at tick 3 + 0.41.
    let tick = grid.reread(p + p / 100 + p * 24 / 10).expect("moved");
    assert_eq!(tick.dropped, 2, "{tick:?}");
    assert!((tick.late - 0.0041).abs() < 1e-12, "{tick:?}");
    assert_eq!((grid.index(), grid.missed()), (3, 2));
    assert_eq!(grid.reread(p * 3 + p * 42 / 100), None, "moved once");
    // Tick 4 is 0.59 of a period after the read: it runs.
    let (due, dropped) = grid.next_deadline(p * 3 + p / 2);
    assert_eq!((due, dropped), (p * 4, 0));
    // Half a period after a wake counts; the next tick, half a period
    // after the read, runs.
    let _ = grid.woke(p * 4, 0);
    let tick = grid.reread(p * 4 + p / 2).expect("half a period: moved");
    assert_eq!((tick.dropped, tick.late), (0, 0.005));
    let (due, dropped) = grid.next_deadline(p * 4 + p * 6 / 10);
    assert_eq!((due, dropped), (p * 5, 0));
    // Read 0.7 of a period into tick 5: tick 6 would follow by 0.3 of a
    // period, a sliver, and is dropped.
    let _ = grid.woke(p * 5, 0);
    let tick = grid.reread(p * 5 + p * 7 / 10).expect("moved");
    assert_eq!(tick.dropped, 0);
    let (due, dropped) = grid.next_deadline(p * 5 + p * 8 / 10);
    assert_eq!(
        (due, dropped),
        (p * 7, 1),
        "tick 6 is a sliver after the read"
    );
    assert_eq!(grid.missed(), 3);
    // A short stall, 0.3 of a period after the wake: the sample is on the
    // read's time, and the next tick, 0.7 of a period later, runs.
    let _ = grid.woke(p * 7, 0);
    let tick = grid
        .reread(p * 7 + p * 3 / 10)
        .expect("0.3 of a period: moved");
    assert_eq!(tick.dropped, 0);
    assert!((tick.late - 0.003).abs() < 1e-12, "{tick:?}");
    let (due, dropped) = grid.next_deadline(p * 7 + p * 4 / 10);
    assert_eq!((due, dropped), (p * 8, 0));
}

/// The torque-rate limit (`[safety] torque_rate`): a command is held within
/// rate × h of the previous one (from zero at the first), counted; the
/// envelope still wins over it (a stop's ramp is never outrun); a fault's
/// zero torque is at once, not ramped; with the monitor off nothing is
/// limited.
#[test]
fn the_torque_rate_limit_bounds_each_step_and_yields_to_the_envelope() {
    let limits = exo_testbed::safety::SafetyLimits {
        lower: [-1.0, -1.5],
        upper: [1.0, 0.1],
        velocity: [3.0, 3.0],
        effort: [60.0, 60.0],
    };
    let mut m = SafetyMonitor::new(limits, exo_testbed::safety::Watch::On)
        .with_torque_rate([3000.0, 1000.0], 0.01);
    assert_eq!(m.torque_step(), Some([30.0, 10.0]));
    let c = m.command(0.0, Vector2::new(50.0, -50.0), 1.0);
    assert_eq!(c.applied(), Vector2::new(30.0, -10.0));
    let c = m.command(0.01, Vector2::new(50.0, -50.0), 1.0);
    assert_eq!(c.applied(), Vector2::new(50.0, -20.0));
    assert_eq!(m.rate_limited(), 2);
    let c = m.command(0.02, Vector2::new(50.0, -20.0), 1.0);
    assert_eq!(c.applied(), Vector2::new(50.0, -20.0));
    assert_eq!(
        m.rate_limited(),
        2,
        "a step within the limit is not counted"
    );
    // The envelope falls to 10 %: 6 N·m, whatever the rate allows.
    let c = m.command(0.03, Vector2::new(50.0, -20.0), 0.1);
    assert_eq!(c.applied(), Vector2::new(6.0, -6.0));
    // A fault: zero at once.
    let c = m.command(0.04, Vector2::new(f64::NAN, 0.0), 1.0);
    assert_eq!(c, Command::OFF);
    let mut off = SafetyMonitor::new(limits, exo_testbed::safety::Watch::Off)
        .with_torque_rate([3000.0, 1000.0], 0.01);
    assert_eq!(
        off.command(0.0, Vector2::new(50.0, -50.0), 1.0).applied(),
        Vector2::new(50.0, -50.0)
    );
    assert_eq!(off.rate_limited(), 0);
}

/// A zero-torque controller that raises SIGINT at its `int`-th update and
/// SIGTERM at its `term`-th.
struct Signalling<'a> {
    operator: &'a exo_testbed::runtime::OperatorStop,
    updates: usize,
    int: usize,
    term: usize,
}

impl Controller for Signalling<'_> {
    fn name(&self) -> &str {
        "signalling"
    }
    fn reset(&mut self) {
        self.updates = 0;
    }
    fn update(&mut self, _dt: f64, _r: &RefSample, _m: &Measurement) -> Vector2<f64> {
        use exo_testbed::runtime::Signal;
        self.updates += 1;
        if self.updates == self.int {
            self.operator.raise(Signal::Int);
        }
        if self.updates == self.term {
            self.operator.raise(Signal::Term);
        }
        Vector2::zeros()
    }
    fn predict(&mut self, _dt: f64, _r: &RefSample) -> Vector2<f64> {
        Vector2::zeros()
    }
}

/// A SIGTERM during the controlled stop a SIGINT began ends the run at
/// once, and the outcome keeps both: the stop is the SIGTERM's
/// (category 0), `during` the SIGINT's controlled stop with the time it
/// began; a controlled stop played to its end has no `during`.
#[test]
fn a_stop_ended_by_another_keeps_both_triggers() {
    use exo_testbed::runtime::{run_loop_with, OperatorStop, Signal};
    let r = reference();
    let plan = Plan::trajectory(H, &r, 2.0);
    for (term, interrupted) in [(30, true), (usize::MAX, false)] {
        let operator = OperatorStop::new();
        let mut c = Signalling {
            operator: &operator,
            updates: 0,
            int: 20,
            term,
        };
        let mut b = Scripted::new(healthy);
        let out = run_loop_with(
            Backend::Simulated(&mut b),
            LoopParts {
                controller: &mut c,
                monitor: &mut monitor(true),
                reference: &r,
                plan: &plan,
                pose_every: 0,
            },
            &mut SimClock,
            &operator,
            None,
        )
        .unwrap();
        match (&out.stop, &out.during) {
            (
                Some(Stop::Operator {
                    signal: Signal::Term,
                    controlled: false,
                    ..
                }),
                Some(d),
            ) if interrupted => {
                assert_eq!(d.reason, "operator");
                // Raised in the 20th sample (t = 0.19 s), seen at the
                // loop's next tick.
                assert!((d.t - 0.2).abs() < 1e-9, "{}", d.t);
                assert!(d.message.contains("SIGINT"), "{}", d.message);
            }
            (
                Some(Stop::Operator {
                    signal: Signal::Int,
                    controlled: true,
                    ..
                }),
                None,
            ) if !interrupted => {}
            other => panic!("term at {term}: {other:?}"),
        }
    }
}

/// A controlled stop ends the exercise: the plant's τHR and τL fade
/// linearly to zero over the stop's move (`Simulation::end_exercise`),
/// without a step, in both plants; before the fade they are the paper's.
#[test]
fn a_stop_fades_the_disturbances_over_its_move() {
    use exo_testbed::plant::{Disturbances, Fade};
    use exo_testbed::scenario::{PairedSinusoid, PlantKind};
    let fade = Fade {
        start: 0.2,
        over: 0.3,
    };
    // τL, as the plants sum it.
    let load = PairedSinusoid {
        amplitude: [15.0, 15.0],
        frequency_hz: 0.2,
    };
    let mut d = Disturbances::always(PairedSinusoid::ZERO, load);
    let before = d.total(0.26);
    d.fade = fade;
    assert!((d.total(0.19) - load.at(0.19)).norm() < 1e-12);
    assert!((d.total(0.26) - before * 0.8).norm() < 1e-9);
    assert_eq!(d.total(0.5), Vector2::zeros());
    // τHR, as each plant reads it on its straps.
    let mut sc = common::scenario("paper-sim-load-III");
    for kind in [PlantKind::Analytic, PlantKind::Rapier] {
        sc.plant.kind = kind;
        let model = model();
        let r = common::reference(&sc);
        let mut plant = exo_testbed::setup::build_plant(&sc, &model, &r).unwrap();
        plant.activate().unwrap();
        // The drives off: the leg swings, for 0.5 s.
        plant.advance(0.2).unwrap();
        let full = plant.read().unwrap().tau_hr;
        assert!(full.norm() > 0.5, "{kind:?}: τHR {full}");
        plant.end_exercise(fade);
        let mut last = full;
        for k in 1..=30 {
            plant.advance(0.01).unwrap();
            let now = plant.read().unwrap().tau_hr;
            let x = 0.01 * k as f64;
            let share = (1.0 - x / 0.3).max(0.0);
            // The fade takes 1/30 of τHR (|τHR| = 2 N·m) a sample; τHR
            // itself turns at 0.1 Hz.
            assert!(
                (now - last).norm() < 0.1,
                "{kind:?}: a step {last} → {now} at +{x:.2} s"
            );
            assert!(
                now.norm() <= 2.0 * share + 0.05,
                "{kind:?}: {now} at +{x:.2} s"
            );
            last = now;
        }
        assert!(last.norm() < 1e-9, "{kind:?}: {last} after the fade");
    }
}

/// A run that stops inside the settle window has no settled max |e|: NaN
/// (`null` in summary.json), never a perfect 0.
#[test]
fn a_run_stopped_before_the_settle_window_has_no_settled_figure() {
    let mut sc = common::scenario("paper-sim-load-I");
    sc.controller.get_mut("tsc").unwrap().insert(
        "kp".into(),
        toml::Value::Array(vec![1e6.into(), 1e6.into()]),
    );
    sc.safety.enabled = true;
    let runs = common::run(&sc, &[exo_testbed::scenario::ControllerName::TSC]);
    let r = &runs[0];
    assert!(r.stop.is_some(), "kp 1e6 stops");
    let p = r.partial.expect("it stopped inside its trajectory");
    assert!(
        r.trace.t[r.trace.window.clone()].len() < 50,
        "{:?}",
        r.trace.window
    );
    for j in p.joints {
        assert!(j.max_abs_error_settled.is_nan(), "{j:?}");
        assert!(j.max_abs_error.is_finite());
    }
    let json = exo_testbed::summary::Summary::of(&sc, &runs).to_json();
    assert!(json.contains("\"max_abs_error_settled\": null"), "{json}");
}

/// Asks for 50 N·m every sample, which a torque-rate limit of 1 N·m a
/// sample clamps, so that the loop tells it what was applied; fails in
/// `applied()` from its `fail_at`-th call on (a Python controller's
/// `applied()` raising).
struct FailsInApplied {
    applied: usize,
    fail_at: usize,
}

impl Controller for FailsInApplied {
    fn name(&self) -> &str {
        "fails-in-applied"
    }
    fn reset(&mut self) {}
    fn update(&mut self, _dt: f64, _r: &RefSample, _m: &Measurement) -> Vector2<f64> {
        Vector2::new(50.0, 0.0)
    }
    fn applied(&mut self, _tau: Vector2<f64>) {
        self.applied += 1;
    }
    fn predict(&mut self, _dt: f64, _r: &RefSample) -> Vector2<f64> {
        Vector2::zeros()
    }
    fn failure(&self) -> Option<String> {
        (self.applied >= self.fail_at).then(|| "RuntimeError: in applied".to_string())
    }
}

/// A controller that fails in `applied()` fails that sample, the last one
/// of the plan too: the run stops on a controller fault (it ended
/// "complete" when the failure fell on the last sample, seen only at a
/// next update that never came).
#[test]
fn a_failure_in_applied_stops_the_run_on_the_last_sample_too() {
    for fail_at in [3, 5] {
        let mut b = Scripted::new(healthy);
        let mut c = FailsInApplied {
            applied: 0,
            fail_at,
        };
        let mut mon = monitor(true).with_torque_rate([100.0, 100.0], H);
        let out = run(&mut b, &mut c, &mut mon, 5, &mut SimClock);
        match &out.stop {
            Some(Stop::Safety(f)) => assert_eq!(f.trigger, Trigger::Controller),
            other => panic!("fail at {fail_at}: {other:?}"),
        }
        assert_eq!(out.trace.t.len(), fail_at, "stopped at the failing sample");
    }
}

/// A registered controller that raises SIGINT at its `at`-th update, as
/// an operator's Ctrl-C at that moment of the plan.
struct SigintAt<'a> {
    inner: Box<dyn Controller>,
    operator: &'a exo_testbed::runtime::OperatorStop,
    updates: usize,
    at: usize,
}

impl Controller for SigintAt<'_> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn reset(&mut self) {
        self.updates = 0;
        self.inner.reset();
    }
    fn update(&mut self, dt: f64, r: &RefSample, m: &Measurement) -> Vector2<f64> {
        self.updates += 1;
        if self.updates == self.at {
            self.operator.raise(exo_testbed::runtime::Signal::Int);
        }
        self.inner.update(dt, r, m)
    }
    fn applied(&mut self, tau: Vector2<f64>) {
        self.inner.applied(tau);
    }
    fn predict(&mut self, dt: f64, r: &RefSample) -> Vector2<f64> {
        self.inner.predict(dt, r)
    }
    fn failure(&self) -> Option<String> {
        self.inner.failure()
    }
}

/// Issue 42: the operator's Ctrl-C at 20 moments of the default scenario's
/// plan (rapier, strapped subject, foot on the deck, load III; from the
/// soft start's move to the soft stop's) for TSC-LADRC, and at 5 of them
/// for TSC and PID: the controlled stop is played to its end every time
/// (stop category 1, no fault on the way).
#[test]
fn ctrl_c_at_twenty_moments_of_the_default_scenario_stops_in_category_1() {
    use exo_testbed::runtime::OperatorStop;
    use exo_testbed::scenario::{ControllerName, Scenario};
    use exo_testbed::setup::{build_controller, build_plan, run_controller};
    let sc = Scenario::embedded_default().unwrap();
    let model = common::model();
    let reference = common::reference(&sc);
    let plan = build_plan(&sc, &model, &reference);
    let (from, to) = (
        plan.ramp_up,
        plan.soft_start() + plan.track + plan.move_down,
    );
    let mut failed = vec![];
    for (name, every) in [
        (ControllerName::TSC_LADRC, 1),
        (ControllerName::TSC, 4),
        (ControllerName::PID, 4),
    ] {
        for i in (0..20).step_by(every) {
            let at = from + (to - from) * i / 19;
            let operator = OperatorStop::new();
            let mut c = SigintAt {
                inner: build_controller(&name, &sc, &model).unwrap(),
                operator: &operator,
                updates: 0,
                at: at.max(1),
            };
            let r = run_controller(
                &sc,
                &model,
                &reference,
                &plan,
                (name.clone(), &mut c),
                0,
                &operator,
            )
            .unwrap();
            let ok = matches!(
                r.stop,
                Some(Stop::Operator {
                    controlled: true,
                    ..
                })
            );
            if !ok {
                failed.push(format!(
                    "{} at {:.2} s: {:?}",
                    name.name(),
                    at as f64 * plan.h,
                    r.stop
                ));
            }
        }
    }
    assert!(failed.is_empty(), "{failed:#?}");
}
