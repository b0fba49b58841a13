//! A person is strapped in: the loop owns time, nothing moves a leg that the
//! plan did not check, a lost sample does not kick the leg, and checks count
//! time, not samples. Each test uses a backend that fails the way a rig does.

use crate::common;
use crate::common::Tampered;

use nalgebra::Vector2;

use exo_testbed::plant::{
    Actuator, ActuatorError, Command, CommandInterface, Interfaces, Measurement, Simulation,
};
use exo_testbed::reference::GaitReference;
use exo_testbed::runtime::{
    preflight, run_loop, Backend, Clock, LoopOutcome, LoopParts, Plan, SimClock, Stop, Tick,
};
use exo_testbed::safety::Trigger;
use exo_testbed::scenario::ControllerName;
use exo_testbed::scenario::Scenario;
use exo_testbed::setup::{build_controller, build_monitor, build_plan};
use exo_testbed::Error;

/// A rig as one is: its clock starts 0.3 s before the loop's (the enable
/// handshake), jumps a period at every `jump_every`-th read (a tick it
/// dropped), and it reads the leg wherever `pose` says; the log says what
/// the loop asked of it.
struct LateRig {
    k: usize,
    jumps: usize,
    jump_every: usize,
    pose: Vector2<f64>,
    status: exo_testbed::plant::Status,
    interfaces: Interfaces,
    log: Vec<&'static str>,
}

impl LateRig {
    fn at(pose: Vector2<f64>) -> Self {
        Self {
            k: 0,
            jumps: 0,
            jump_every: 0,
            pose,
            // Drives off until activated, as a rig reports them.
            status: exo_testbed::plant::Status {
                drives_enabled: false,
                ..Default::default()
            },
            interfaces: Interfaces {
                velocity: false,
                interaction_torque: true,
                foot_force: true,
                command: CommandInterface::Torque,
                damping: false,
            },
            log: vec![],
        }
    }
}

impl Actuator for LateRig {
    fn name(&self) -> &'static str {
        "late-rig"
    }
    fn interfaces(&self) -> Interfaces {
        self.interfaces
    }
    fn activate(&mut self) -> Result<(), ActuatorError> {
        self.log.push("activate");
        self.status.drives_enabled = true;
        Ok(())
    }
    fn deactivate(&mut self) -> Result<(), ActuatorError> {
        self.status.drives_enabled = false;
        self.log.push("deactivate");
        Ok(())
    }
    fn read(&mut self) -> Result<Measurement, ActuatorError> {
        self.log.push("read");
        if self.jump_every > 0 && self.k > 0 && self.k.is_multiple_of(self.jump_every) {
            self.jumps += 1;
        }
        let t = 0.3 + (self.k + self.jumps) as f64 * 0.01;
        self.k += 1;
        Ok(Measurement {
            status: self.status,
            ..Measurement::at(t, self.pose)
        })
    }
    fn write(&mut self, command: &Command) -> Result<(), ActuatorError> {
        self.log.push(if command.enable {
            "write on"
        } else {
            "write off"
        });
        Ok(())
    }
}

/// A wall clock's behaviour without the waiting: every `every`-th tick
/// comes after one dropped.
struct DroppingClock {
    n: usize,
    every: usize,
}

impl Clock for DroppingClock {
    fn tick(&mut self) -> Tick {
        self.n += 1;
        Tick {
            late: 0.0,
            dropped: u32::from(self.n.is_multiple_of(self.every)),
        }
    }
}

fn default_plan() -> (Scenario, GaitReference, Plan) {
    let sc = Scenario::embedded_default().unwrap();
    let reference = common::reference(&sc);
    let plan = build_plan(&sc, &common::model(), &reference);
    (sc, reference, plan)
}

/// The largest magnitude among `samples`.
fn max_speed(samples: impl Iterator<Item = f64>) -> f64 {
    samples.map(f64::abs).fold(0.0, f64::max)
}

/// §1: against a rig whose clock starts 300 ms early and jumps, with a
/// clock that drops ticks, the plan is taken at the loop's time, never at
/// the backend's: each sample's reference is the plan's at its own tick
/// (the plan catches up with a dropped tick instead of lagging behind
/// it), so it never moves more in a sample than its own speed and the
/// soft moves' allow over the time that passed, and the plan's last
/// sample is reached. (Sampled at the backend's time, as before, the knee
/// reference jumped 0.074 rad at the start of tracking.)
#[test]
fn the_loop_owns_time_against_a_rig_that_enables_late_and_drops_ticks() {
    let (sc, reference, plan) = default_plan();
    let model = common::model();
    let mut rig = LateRig::at(Vector2::zeros());
    rig.jump_every = 13;
    let mut ctrl = build_controller(&ControllerName::ZERO, &sc, &model).unwrap();
    let mut monitor = build_monitor(&sc, &model);
    let out = run_loop(
        Backend::Hardware(&mut rig),
        LoopParts {
            controller: ctrl.as_mut(),
            monitor: &mut monitor,
            reference: &reference,
            plan: &plan,
            pose_every: 0,
        },
        &mut DroppingClock { n: 0, every: 7 },
    )
    .unwrap();
    assert!(out.stop.is_none(), "{:?}", out.stop);
    let tr = &out.trace;
    let h = plan.h;
    // Every 7th tick drops one: the plan's samples, less the dropped.
    let ticks = |j: usize| (tr.t[j] / h).round() as usize;
    assert_eq!(
        ticks(tr.t.len() - 1),
        plan.len() - 1,
        "the plan's last sample ran"
    );
    assert!(
        tr.t.len() < plan.len() * 7 / 8 + 2,
        "{} samples",
        tr.t.len()
    );
    for j in 0..tr.t.len() {
        let (want, _) = plan.at(ticks(j), &reference);
        assert_eq!(tr.theta_r[j], [want.theta[0], want.theta[1]], "sample {j}");
    }
    let dur = reference.duration();
    let moves = plan.moves(1e-3);
    for i in 0..2 {
        let own = max_speed(
            (0..=(dur / 1e-3) as usize).map(|k| reference.sample(k as f64 * 1e-3).theta_dot[i]),
        );
        let soft = max_speed(moves.iter().map(|(_, _, r)| r.theta_dot[i]));
        let worst = (1..tr.t.len())
            .map(|j| (tr.theta_r[j][i] - tr.theta_r[j - 1][i]).abs() / (tr.t[j] - tr.t[j - 1]))
            .fold(0.0, f64::max);
        let bound = (own + soft) * 1.01;
        assert!(
            worst <= bound,
            "joint {i}: θr moved at {worst} rad/s over a sample, bound {bound}"
        );
    }
    // The backend's time is logged, not used: 0.3 s ahead and jumping.
    assert!((tr.t_backend[0] - 0.3).abs() < 1e-12);
    assert!((tr.t_backend[13] - tr.t_backend[12] - 2.0 * h).abs() < 1e-12);
    // The loop's time counts the dropped ticks: a 2h step after each.
    assert!(
        (tr.t[7] - tr.t[6] - 2.0 * h).abs() < 1e-12,
        "{:?}",
        &tr.t[..9]
    );
}

/// A period with no measurement, or a dropped tick, is real time to the
/// controllers' velocity estimates: a joint moving at 1 rad/s read after
/// two periods is 1 rad/s to the PID's D term, not 2 (the kick of dividing
/// two periods of motion by one).
#[test]
fn velocity_estimates_span_the_real_time() {
    use exo_testbed::control::PidGains;
    use exo_testbed::control::{Controller, Pid};
    use exo_testbed::reference::RefSample;
    let gains = PidGains {
        kp: [0.0; 2],
        ki: [0.0; 2],
        kd: [1.0; 2],
        integral_limit: [0.0; 2],
    };
    let h = 0.01;
    let still = RefSample {
        theta: Vector2::zeros(),
        theta_dot: Vector2::zeros(),
        theta_ddot: Vector2::zeros(),
    };
    let at = |t: f64| Measurement::at(t, Vector2::new(t, t));
    // A dropped tick: the update comes 2h after the last.
    let mut pid = Pid::new(gains, h, [60.0; 2]);
    pid.update(h, &still, &at(0.0));
    let tau = pid.update(2.0 * h, &still, &at(2.0 * h));
    assert!((tau[0] + 1.0).abs() < 1e-9, "D term {tau:?} for 1 rad/s");
    // A lost sample: the command carried on along its last step (−1, −1:
    // −1), then the update h later differences two periods over 2h.
    let mut pid = Pid::new(gains, h, [60.0; 2]);
    pid.update(h, &still, &at(0.0));
    pid.update(h, &still, &at(h));
    pid.update(h, &still, &at(2.0 * h));
    let predicted = pid.predict(h, &still);
    assert!((predicted[0] + 1.0).abs() < 1e-9, "{predicted:?}");
    let tau = pid.update(h, &still, &at(4.0 * h));
    assert!(
        (tau[0] + 1.0).abs() < 1e-9,
        "D term {tau:?} after a lost sample"
    );
}

/// Each joint's RMSE over the trajectory window, eq. (29), as the library
/// scores a run (`RunMetrics::of`; the settling window does not enter it).
fn rmse(out: &LoopOutcome) -> [f64; 2] {
    exo_testbed::metrics::RunMetrics::of(&out.trace, 0.0)
        .expect("the trajectory ran")
        .joints
        .map(|j| j.rmse)
}

/// §1: a controller that needs the strap force sensors is refused on a
/// backend without them, before anything is enabled or written.
#[test]
fn a_controller_is_refused_on_a_backend_without_its_interfaces() {
    let (sc, reference, plan) = default_plan();
    let model = common::model();
    let mut rig = LateRig::at(Vector2::zeros());
    rig.interfaces.interaction_torque = false;
    let mut tsc = build_controller(&ControllerName::TSC, &sc, &model).unwrap();
    let err = run_loop(
        Backend::Hardware(&mut rig),
        LoopParts {
            controller: tsc.as_mut(),
            monitor: &mut build_monitor(&sc, &model),
            reference: &reference,
            plan: &plan,
            pose_every: 0,
        },
        &mut SimClock,
    )
    .unwrap_err();
    assert!(matches!(err, Error::Refused(_)), "{err}");
    assert!(err.to_string().contains("interaction torque"), "{err}");
    assert!(rig.log.is_empty(), "nothing touched: {:?}", rig.log);
    // TSC-LADRC needs no force sensor.
    let mut ladrc = build_controller(&ControllerName::TSC_LADRC, &sc, &model).unwrap();
    let out = run_loop(
        Backend::Hardware(&mut rig),
        LoopParts {
            controller: ladrc.as_mut(),
            monitor: &mut build_monitor(&sc, &model),
            reference: &reference,
            plan: &Plan::trajectory(0.01, &reference, 0.05),
            pose_every: 0,
        },
        &mut SimClock,
    );
    assert!(out.is_ok());
}

/// §2: before the drives are enabled the leg is read once; away from rest,
/// or with the e-stop pressed, the start is refused and nothing is enabled.
#[test]
fn a_leg_not_at_rest_is_never_enabled() {
    let (_, _, plan) = default_plan();
    let mut away = LateRig::at(Vector2::new(0.0, -0.43));
    let err = preflight(&mut away, &plan, 0.1, 5).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, Error::Refused(_)), "{msg}");
    assert!(
        msg.contains("knee is at -0.430 rad") && msg.contains("0.000 rad"),
        "{msg}"
    );
    assert_eq!(away.log, ["read"], "read once, nothing enabled");

    let mut pressed = LateRig::at(Vector2::zeros());
    pressed.status.estop = true;
    let err = preflight(&mut pressed, &plan, 0.1, 5).unwrap_err();
    assert!(err.to_string().contains("e-stop"), "{err}");

    // A rig whose drives report enabled while told off (it would ignore
    // every stop): refused before anything is enabled.
    let mut stuck = LateRig::at(Vector2::zeros());
    stuck.status.drives_enabled = true;
    let err = preflight(&mut stuck, &plan, 0.1, 5).unwrap_err();
    assert!(err.to_string().contains("enabled while told off"), "{err}");
    assert_eq!(stuck.log, ["read"], "read once, nothing enabled");

    let mut near = LateRig::at(Vector2::new(0.05, -0.05));
    assert!(preflight(&mut near, &plan, 0.1, 5).is_ok());
}

/// A plant whose link loses the samples `lost` says: the read repeats the
/// last one with `fresh: false`, as the rig backend does; the physics goes
/// on under the command held.
fn lossy<P: Simulation>(inner: P, lost: Vec<bool>) -> Tampered<P> {
    let mut last: Option<Measurement> = None;
    Tampered::new(inner, move |k, m| {
        match (lost.get(k) == Some(&true), last) {
            (true, Some(last)) => Measurement {
                fresh: false,
                ..last
            },
            _ => {
                last = Some(m);
                m
            }
        }
    })
}

/// 10 % of the samples lost, never two in a row (the rig backend's
/// watchdog stops at two), from a fixed seed.
fn ten_percent(n: usize) -> Vec<bool> {
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut out: Vec<bool> = Vec::with_capacity(n);
    for k in 0..n {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let lost = k > 0 && x.is_multiple_of(10) && !out[k - 1];
        out.push(lost);
    }
    out
}

/// The largest change of the torque written between consecutive samples,
/// N·m.
fn max_step(out: &LoopOutcome) -> f64 {
    out.trace
        .tau
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).abs().max((w[1][1] - w[0][1]).abs()))
        .fold(0.0, f64::max)
}

/// §3: on the rig-loopback scenario's plant (rapier, the subject in straps,
/// foot contact), with 10 % of the samples lost: no lost sample kicks the
/// leg. The largest sample-to-sample torque change of the lossy run (the
/// updates after losses included) is within 1.5 x the lossless run's, its
/// lost samples' own commands move no more than that run's largest step,
/// and each controller's RMSE stays within 10 % of the lossless run's.
/// Measured: TSC-LADRC 13.66 against 13.68 N·m, TSC 23.87 against 18.15,
/// PID 5.69 against 5.69. (Before: a lost sample commanded zero; then the
/// prediction through each law, 51.6 against 23.8 N·m for TSC-LADRC where
/// a loss met the soft stop's velocity jump.)
#[test]
fn lost_samples_are_commanded_from_the_prediction_without_a_pulse() {
    let sc = Scenario::from_file(&common::repo("scenarios/rig-loopback.toml")).unwrap();
    let model = common::model();
    let reference = common::reference(&sc);
    let plan = build_plan(&sc, &model, &reference);
    let lost = ten_percent(plan.len());
    assert!(lost.iter().filter(|l| **l).count() > plan.len() / 20);
    for kind in exo_testbed::control::Registry::shipped().tracking() {
        let run = |lost: Vec<bool>| {
            let mut plant = lossy(
                exo_testbed::setup::build_plant(&sc, &model, &reference).unwrap(),
                lost,
            );
            let mut ctrl = build_controller(&kind, &sc, &model).unwrap();
            let out = run_loop(
                Backend::Simulated(&mut plant),
                LoopParts {
                    controller: ctrl.as_mut(),
                    monitor: &mut build_monitor(&sc, &model),
                    reference: &reference,
                    plan: &plan,
                    pose_every: 0,
                },
                &mut SimClock,
            )
            .unwrap();
            assert!(out.stop.is_none(), "{kind:?}: {:?}", out.stop);
            out
        };
        let clean = run(vec![]);
        let lossy = run(lost.clone());
        let (a, b) = (max_step(&clean), max_step(&lossy));
        eprintln!(
            "{kind:?}: max |Δτ| {a:.2} N·m without loss, {b:.2} at 10 %; RMSE {:?} → {:?}",
            rmse(&clean),
            rmse(&lossy)
        );
        let (r0, r1) = (rmse(&clean), rmse(&lossy));
        for i in 0..2 {
            assert!(
                r1[i] <= 1.1 * r0[i],
                "{kind:?} joint {i}: RMSE {} at 10 % loss, {} without",
                r1[i],
                r0[i]
            );
        }
        // No kick: the largest step of the lossy run, the updates after
        // the losses included, within 1.5 x the lossless run's.
        assert!(
            b <= 1.5 * a,
            "{kind:?}: max |Δτ| {b:.2} N·m at 10 % loss against {a:.2} without"
        );
        // A lost sample's own command is the controller's prediction, no
        // zero pulse: TSC-LADRC's observer law moves it no more than the
        // lossless run's largest step; the PIDs carry the applied torque on
        // along its last step (unless that saturates).
        let tau = &lossy.trace.tau;
        for k in 2..tau.len() {
            if !lost[k] || tau[k - 1] == [0.0; 2] {
                continue;
            }
            assert!(
                tau[k] != [0.0; 2],
                "{kind:?}: lost sample {k} commanded zero"
            );
            let step = |i: usize, j: usize| tau[k - j][i] - tau[k - j - 1][i];
            if kind == ControllerName::TSC_LADRC || kind == ControllerName::TSC_LADRC_AAN {
                let s = step(0, 0).abs().max(step(1, 0).abs());
                assert!(s <= a, "{kind:?}: lost sample {k} moved τ by {s} N·m");
            } else {
                for (i, t) in tau[k].iter().enumerate() {
                    if t.abs() < 59.9 {
                        assert!(
                            (step(i, 0) - step(i, 1)).abs() < 1e-9,
                            "{kind:?}: lost sample {k}, joint {i}: step {} after {}",
                            step(i, 0),
                            step(i, 1)
                        );
                    }
                }
            }
        }
    }
}

/// §4 on the monitor alone: a knee swinging at up to 0.6 rad/s read at 1 kHz by a 12-bit
/// encoder (the same count for 2-3 samples at a time) for 5 s is never
/// taken for frozen; frozen at 3 s into a second run, it is caught 0.03 s
/// later, the window stated in seconds.
#[test]
fn a_12_bit_encoder_at_1_khz_is_judged_in_seconds() {
    use exo_testbed::safety::{SafetyLimits, SafetyMonitor, FROZEN_WINDOW};
    use exo_testbed::scenario::SafetySpec;
    let model = common::model();
    let monitor = || {
        SafetyMonitor::new(
            SafetyLimits::new(&model.limits, &SafetySpec::default()),
            exo_testbed::safety::Watch::On,
        )
        .with_encoder(4096)
    };
    let q = std::f64::consts::TAU / 4096.0;
    // The knee swings about −0.6 rad at up to 0.6 rad/s.
    let read = |t: f64, frozen_at: f64| {
        let truth = -0.6 + 0.5 * (1.2 * t.min(frozen_at)).sin();
        Measurement {
            theta_dot: Some(Vector2::new(0.0, 0.6 * (1.2 * t).cos())),
            ..Measurement::at(t, Vector2::new(0.0, (truth / q).round() * q))
        }
    };
    assert!((monitor().frozen_window() - FROZEN_WINDOW).abs() < 1e-12);
    let mut m = monitor();
    for k in 0..5000 {
        let t = k as f64 * 1e-3;
        assert!(
            m.check_measurement(t, &read(t, f64::INFINITY)).is_none(),
            "false stop at {t}"
        );
    }
    let mut m = monitor();
    let caught = (0..5000)
        .map(|k| k as f64 * 1e-3)
        .find(|&t| m.check_measurement(t, &read(t, 3.0)).is_some())
        .expect("caught");
    assert_eq!(m.fault().unwrap().trigger, Trigger::FrozenEncoder);
    assert!(
        caught > 3.0 && caught - 3.0 <= FROZEN_WINDOW + 2e-3,
        "caught at {caught}"
    );
    // A coarse encoder lengthens the window to 3 counts at 0.5 rad/s.
    assert!(
        (monitor().with_encoder(256).frozen_window() - 3.0 * std::f64::consts::TAU / 256.0 / 0.5)
            .abs()
            < 1e-12
    );
}

/// A plant, sampled every `h` s, whose knee encoder freezes at loop time
/// `at` (s): from then on it reads the angle it read last, while the
/// velocity sensor goes on.
fn freezing<P: Simulation>(inner: P, h: f64, at: f64) -> Tampered<P> {
    let mut frozen: Option<f64> = None;
    Tampered::new(inner, move |k, mut m| {
        if k as f64 * h >= at - 1e-9 {
            m.theta[1] = *frozen.get_or_insert(m.theta[1]);
        }
        m
    })
}

/// §4: at 1 kHz with 12-bit encoders a normal run (the gait at a 2.5 s
/// period, the knee up to 1.6 rad/s) has no false frozen-encoder stop,
/// though the knee often reads the same count for several samples; a real
/// freeze while the knee moves is caught within 0.15 s. (Counted in
/// samples, 3 unchanged readings at 1 kHz, the normal run stopped.)
#[test]
fn the_frozen_encoder_check_counts_time_and_encoder_counts() {
    let text = "controllers = [\"tsc-ladrc\"]\n[time]\nsample_time = 0.001\n[plant]\nkind = \"analytic\"\n[reference]\nperiod = 2.5\ncycles = 2\n[sensors]\ncounts_per_rev = 4096\n[disturbance]\nload = \"I\"\n";
    let sc = Scenario::from_toml(text, "khz.toml", None, "khz").unwrap();
    let model = common::model();
    let reference = common::reference(&sc);
    let plan = build_plan(&sc, &model, &reference);
    let run = |freeze_at: f64| {
        let mut plant = freezing(
            exo_testbed::setup::build_plant(&sc, &model, &reference).unwrap(),
            sc.time.sample_time,
            freeze_at,
        );
        let mut ctrl = build_controller(&ControllerName::TSC_LADRC, &sc, &model).unwrap();
        run_loop(
            Backend::Simulated(&mut plant),
            LoopParts {
                controller: ctrl.as_mut(),
                monitor: &mut build_monitor(&sc, &model),
                reference: &reference,
                plan: &plan,
                pose_every: 0,
            },
            &mut SimClock,
        )
        .unwrap()
    };
    let normal = run(f64::INFINITY);
    assert!(normal.stop.is_none(), "false stop: {:?}", normal.stop);
    // The same count for 3 samples or more at speed happened: the old rule
    // would have stopped.
    let q = &normal.trace.theta;
    let fast_repeats = (3..q.len())
        .filter(|&k| (k - 3..k).all(|j| q[j][1] == q[k][1]))
        .count();
    assert!(fast_repeats > 0);
    // Freeze where the knee moves fast.
    let start = plan.soft_start() as f64 * plan.h;
    let at = (0..)
        .map(|k| start + 0.5 + k as f64 * 1e-3)
        .find(|&t| reference.sample(t - start).theta_dot[1].abs() > 1.0)
        .unwrap();
    // TSC-LADRC, blind to the knee, drives it past its speed limit 24 ms
    // after the freeze, before the 30 ms window ends: caught either way.
    let frozen = run(at);
    match &frozen.stop {
        Some(Stop::Safety(f)) => {
            assert!(
                matches!(f.trigger, Trigger::FrozenEncoder | Trigger::Velocity)
                    && f.joint == Some("knee"),
                "{f}"
            );
            assert!(
                f.t - at <= 0.15 && f.t > at,
                "caught {:.3} s after the freeze",
                f.t - at
            );
        }
        other => panic!("a frozen knee encoder was not caught: {other:?}"),
    }
}

/// §2: during the default scenario's soft start and stop no joint comes
/// within 0.02 rad of a URDF stop, and no command pushes a joint towards a
/// stop it is within 0.05 rad of, for every controller. (Before, the knee
/// sat on its +0.0873 rad stop from 0.64 to 0.93 s with TSC-LADRC pushing
/// 39.6 N·m into it.) And the foot is not pressed into the deck on the
/// way: the foot force during the moves stays within 1.5 x its load at
/// rest (the end of the torque ramp). (Before the moves lifted the foot,
/// the soft stop dragged it along the deck at up to 105.5 N, 3 x.)
#[test]
fn the_soft_moves_keep_the_knee_off_its_stops() {
    // One gait cycle, not three: the moves from rest into the reference's
    // first pose and back from its last (the same pose) are the same.
    let mut sc = Scenario::embedded_default().unwrap();
    assert!(sc.time.duration.is_none() && sc.reference.cycles == 3);
    sc.reference.cycles = 1;
    let model = common::model();
    let runs = common::run(&sc, &exo_testbed::control::Registry::shipped().tracking());
    let (lo, hi) = (model.limits.lower, model.limits.upper);
    for r in &runs {
        assert!(r.stop.is_none(), "{:?}: {:?}", r.controller, r.stop);
        let tr = &r.trace;
        let plan = exo_testbed::setup::build_plan(&sc, &model, &common::reference(&sc));
        let at_rest = tr.foot_force[plan.ramp_up - 1];
        assert!(at_rest > 1.0, "the foot rests on the deck: {at_rest} N");
        for k in (0..tr.t.len()).filter(|k| !tr.window.contains(k)) {
            assert!(
                tr.foot_force[k] <= 1.5 * at_rest,
                "{:?} t = {:.2} s: foot force {:.1} N, {at_rest:.1} N at rest",
                r.controller,
                tr.t[k],
                tr.foot_force[k]
            );
            for i in 0..2 {
                let (q, tau) = (tr.theta[k][i], tr.tau[k][i]);
                let gap = (q - lo[i]).min(hi[i] - q);
                assert!(
                    gap >= 0.02,
                    "{:?} t = {:.2} s: joint {i} at {q:.4} rad, {gap:.4} from a stop",
                    r.controller,
                    tr.t[k]
                );
                let towards = (hi[i] - q < 0.05 && tau > 0.0) || (q - lo[i] < 0.05 && tau < 0.0);
                assert!(
                    !towards,
                    "{:?} t = {:.2} s: joint {i} at {q:.4} rad pushed with {tau:.2} N·m towards its stop",
                    r.controller,
                    tr.t[k]
                );
            }
        }
    }
}

/// §2: a real walk cut at mid-swing (its first pose has the knee at −55°),
/// slowed ×8, on the default scenario: the moves to and from it are planned
/// longer than the 0.5 s configured and the output says so, and the run
/// goes to the end and tracks. (Before, the soft start moved the knee at
/// 3.23 rad/s and the monitor stopped the run 0.69 s into it.)
#[test]
fn a_walk_from_mid_swing_plans_its_moves_and_tracks() {
    let dir = common::tmp("walk");
    std::fs::copy(
        common::repo("tests/data/walk-from-swing.mot"),
        dir.join("walk-from-swing.mot"),
    )
    .unwrap();
    let default = std::fs::read_to_string(common::repo("scenarios/default.toml")).unwrap();
    let text = format!(
        "{default}\n[reference]\nfile = \"walk-from-swing.mot\"\nfit = \"span\"\ntime_scale = 8.0\n"
    );
    std::fs::write(dir.join("walk.toml"), text).unwrap();
    let out_dir = dir.join("out");
    let out = common::testbed(&[
        "run",
        "--scenario",
        dir.join("walk.toml").to_str().unwrap(),
        "--controller",
        "tsc-ladrc",
        "--no-record",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let stdout = common::ok(&out);
    assert!(
        stdout.contains("soft start: the move takes 1.74 s, not 0.50 s")
            && stdout.contains("to keep the knee under 1.55 rad/s"),
        "{stdout}"
    );
    assert!(stdout.contains("soft stop: the move takes"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    let run = &summary["runs"][0];
    assert_eq!(run["complete"], true, "{run}");
    let rmse = |j: &str| run["joints"][j]["rmse"].as_f64().unwrap();
    assert!(rmse("hip") < 0.02 && rmse("knee") < 0.04, "{run}");
}

/// Runs `testbed` and expects exit 2 with `needle` on stderr.
fn refused(args: &[&str], needle: &str) {
    let out = common::testbed(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: {err}");
}

/// §2: numbers that are finite and positive but absurd, a rest pose outside
/// the joint range, a subject the straps cannot hold, a deploy without soft
/// ramps: each is exit 2 before anything runs, naming the field.
#[test]
fn absurd_numbers_and_unsafe_plans_are_refused_before_anything_runs() {
    let dir = common::tmp("absurd");
    let write = |name: &str, body: &str| {
        let p = dir.join(name);
        std::fs::write(&p, body).unwrap();
        p.display().to_string()
    };
    let cases = [
        ("[safety]\nrest = [3.0, 0.0]\n", "safety.rest[0]"),
        ("[safety]\nrest = [0.0, 0.5]\n", "safety.rest[1]"),
        ("[rig]\nretries = 4294967295\n", "rig.retries"),
        ("[rig]\nwatchdog_periods = 100\n", "rig.watchdog_periods"),
        (
            "[plant]\nkind = \"rapier\"\n[human]\nheight_m = 50.0\n",
            "human.height_m",
        ),
        (
            "[plant]\nkind = \"rapier\"\n[human]\nheight_m = 1.25\n",
            "human.height_m",
        ),
        (
            "[plant]\nkind = \"rapier\"\n[human]\nmass_kg = 900.0\n",
            "human.mass_kg",
        ),
        (
            "[plant]\nkind = \"rapier\"\n[human]\nattach = \"strap\"\nstrap_damping = 3000.0\n",
            "field `human`: the straps would be unstable",
        ),
        (
            "[plant]\nmass_scale = [1000.0, 1.2]\n",
            "plant.mass_scale[0]",
        ),
    ];
    for (i, (body, field)) in cases.iter().enumerate() {
        let sc = write(&format!("c{i}.toml"), body);
        refused(&["run", "--scenario", &sc, "--no-record"], field);
    }
    // A strap-mismatched subject names the segment.
    let sc = write("short.toml", cases[5].0);
    let out = common::testbed(&["run", "--scenario", &sc, "--no-record"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("shank") && err.contains("straps"), "{err}");
    // deploy: no soft ramps, or a simulated start state, is refused before
    // any socket is opened (no rig listens on this port).
    refused(
        &[
            "deploy",
            "--rig",
            "udp://127.0.0.1:9",
            "--scenario",
            common::repo("scenarios/paper-experiment.toml")
                .to_str()
                .unwrap(),
        ],
        "safety.soft_start",
    );
    let sc = write("init.toml", "[initial_state]\ntheta = [0.1, -0.1]\n");
    refused(
        &["deploy", "--rig", "udp://127.0.0.1:9", "--scenario", &sc],
        "initial_state",
    );
}

/// The plan's soft moves are checked like the trajectory: a lengthened
/// move stays under half the velocity limit, and the plan of a trajectory
/// alone has none.
#[test]
fn the_plan_checks_its_moves() {
    let (_, reference, plan) = default_plan();
    let moves = plan.moves(1e-3);
    assert!(!moves.is_empty());
    let cap = exo_testbed::runtime::move_speed_cap(&common::model());
    for (which, t, r) in &moves {
        for (v, c) in r.theta_dot.iter().zip(cap) {
            assert!(v.abs() <= c * (1.0 + 1e-9), "{which} at {t}: {v}");
        }
    }
    assert!(Plan::trajectory(0.01, &reference, 1.0)
        .moves(1e-3)
        .is_empty());
}

/// Issue 43: a subject the drives cannot carry is refused before anything
/// runs. The default scenario's trajectory needs at most 45 N·m at the
/// hip; a 200 kg subject's more than the 60 N·m effort limit (the
/// inverse dynamics of the plant with the limb lumped in), for seconds of
/// it: `run` refuses it with exit 2 naming `human.mass_kg` (the bare exo
/// would fit), and `[safety] allow_saturation = true` runs it with a
/// warning in the header. The default's header has no such warning.
#[test]
fn a_subject_the_drives_cannot_carry_is_refused_before_the_run() {
    use exo_testbed::setup::{check_torque_need, torque_need};
    let model = common::model();
    let sc = Scenario::embedded_default().unwrap();
    let need = torque_need(&sc, &model, &common::reference(&sc));
    assert!(need.peak[0] > 30.0 && need.peak[0] < 50.0, "{need:?}");
    assert_eq!(need.over, [0.0, 0.0], "{need:?}");
    check_torque_need(&sc, &model, &common::reference(&sc)).unwrap();
    let mut heavy = sc.clone();
    heavy.human.as_mut().unwrap().mass_kg = 200.0;
    let need = torque_need(&heavy, &model, &common::reference(&heavy));
    assert!(need.peak[0] > 70.0 && need.over[0] > 3.0, "{need:?}");
    assert_eq!(need.over[1], 0.0, "{need:?}");
    let e = check_torque_need(&heavy, &model, &common::reference(&heavy)).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("human.mass_kg"), "{e}");
    // A τHR no drive carries is named; so is a gait too fast for the
    // bare exo with no disturbance.
    let mut pushed = sc.clone();
    pushed.human = None;
    pushed.disturbance.interaction.amplitude = [70.0, 0.0];
    let e = check_torque_need(&pushed, &model, &common::reference(&pushed)).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("disturbance.interaction"), "{e}");
    let mut fast = sc.clone();
    fast.reference.period = 0.3;
    let e = check_torque_need(&fast, &model, &common::reference(&fast)).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("reference.period"), "{e}");
    let short = [
        "--set",
        "time.duration=10.5",
        "--controller",
        "zero",
        "--no-record",
    ];
    let run = |extra: &[&str]| {
        let mut args = vec!["run", "--set", "human.mass_kg=200"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&short);
        common::testbed(&args)
    };
    let out = run(&[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(
            "field `human.mass_kg`: the drives cannot carry this trajectory: the hip needs up to"
        ),
        "{err}"
    );
    let out = run(&["--set", "safety.allow_saturation=true"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("warning: the trajectory needs up to") && text.contains("at the hip"),
        "{text}"
    );
}

/// `deploy` refuses a trajectory the drives cannot carry even with
/// `[safety] allow_saturation = true`, before it makes its log directory.
#[test]
fn deploy_refuses_a_subject_the_drives_cannot_carry_always() {
    let dir = common::tmp("deploy-heavy");
    let log = dir.join("log");
    let out = common::testbed(&[
        "deploy",
        "--rig",
        "udp://127.0.0.1:9",
        "--insecure-no-key",
        "--set",
        "human.mass_kg=200",
        "--set",
        "safety.allow_saturation=true",
        "--out",
        log.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("the drives cannot carry this trajectory"),
        "{err}"
    );
    assert!(
        !log.exists(),
        "deploy made its log directory before refusing"
    );
}
