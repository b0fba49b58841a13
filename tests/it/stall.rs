//! A stalled host (issue 42): the loop, in simulation, with the host frozen
//! past its deadlines at points of the gait ([`StallClock`]): the plant
//! goes on under the last torque, as a rig's does, and the next sample
//! must not jolt the leg. And the monitor's torque-rate limit, the last
//! line behind every controller, which no shipped scenario's clean run
//! reaches.

use crate::common;
use crate::common::largest_full_step;
use exo_testbed::runtime::{
    run_loop, Backend, Clock, LoopOutcome, LoopParts, SimClock, StallClock,
};
use exo_testbed::scenario::{ControllerName, Scenario};
use exo_testbed::setup::{build_controller, build_monitor, build_plant, check_run, torque_rate};

/// One run of `sc` with `controller` on `clock`.
fn run(sc: &Scenario, controller: &ControllerName, clock: &mut dyn Clock) -> LoopOutcome {
    let model = common::model();
    let reference = common::reference(sc);
    let plan = check_run(sc, &model, &reference).unwrap();
    let mut plant = build_plant(sc, &model, &reference).unwrap();
    let mut monitor = build_monitor(sc, &model);
    let mut ctrl = build_controller(controller, sc, &model).unwrap();
    run_loop(
        Backend::Simulated(plant.as_mut()),
        LoopParts {
            controller: ctrl.as_mut(),
            monitor: &mut monitor,
            reference: &reference,
            plan: &plan,
            pose_every: 0,
        },
        clock,
    )
    .unwrap()
}

/// 20 stalls of `periods` periods and 3.7 ms (never a whole number of
/// periods), one every 17 ticks from tick 150 (1.5 s, the trajectory's
/// first half second) on.
fn stalls(periods: u64, h: f64) -> Vec<(u64, f64)> {
    (0..20)
        .map(|j| (150 + j * 17 + periods, periods as f64 * h + 0.0037))
        .collect()
}

/// A host frozen 1 to 4 periods and 3.7 ms (13.7 to 43.7 ms, under the
/// rig's 50 ms watchdog of `rig-loopback.toml`) at 20 points of the gait:
/// every registered controller's run completes, the stalled samples are
/// on their true time (the plan caught up: the trace is that many samples
/// shorter), and TSC-LADRC's largest torque step stays within 1.5× its
/// clean run's (13.7 N·m; with the plan and the observer a sample late it
/// was 53-120 N·m in a real-time deploy stalled 12-36 ms). Measured on this tree:
/// 13.4-13.6 N·m stalled. The others' steps grow with the stall (their
/// PD acts on an error that grew for 4 periods): TSC 17.5-30.0 against
/// 18.2, PID 8.5-16.7 against 5.7, TSC-LADRC-AAN 7.7-14.7 against 7.5;
/// the torque-rate limit (30 N·m a sample) bounds them all.
#[test]
fn a_host_stalled_for_up_to_four_periods_never_jolts_the_leg() {
    let sc = Scenario::from_file(&common::repo("scenarios/rig-loopback.toml")).unwrap();
    let h = sc.time.sample_time;
    let step_cap = torque_rate(&sc, &common::model()).map(|r| r * h);
    for c in [
        ControllerName::TSC_LADRC,
        ControllerName::TSC,
        ControllerName::PID,
        ControllerName::TSC_LADRC_AAN,
    ] {
        let clean = run(&sc, &c, &mut SimClock);
        assert!(clean.stop.is_none(), "{}: {:?}", c.name(), clean.stop);
        let base = largest_full_step(&clean.trace);
        for periods in 1..=4u64 {
            let mut clock = StallClock::new(h, &stalls(periods, h));
            let out = run(&sc, &c, &mut clock);
            let name = c.name();
            assert!(
                out.stop.is_none(),
                "{name}, stalls of {periods} periods: {}",
                out.stop.unwrap()
            );
            let tr = &out.trace;
            assert_eq!(
                clock.missed_deadlines(),
                20 * periods,
                "{name}: each stall drops its periods"
            );
            assert_eq!(tr.t.len() as u64, clean.trace.t.len() as u64 - 20 * periods);
            let step = largest_full_step(tr);
            assert!(
                step <= step_cap[0].max(step_cap[1]) + 1e-9,
                "{name}: {step}"
            );
            if c == ControllerName::TSC_LADRC {
                assert!(
                    step <= 1.5 * base,
                    "{name}, stalls of {periods} periods: a torque step of {step:.1} N·m against {base:.1} N·m clean"
                );
            }
        }
    }
}

/// A host frozen right after its tick woke, before the read, for 3 ms,
/// 1 and 3 periods and 3.7 ms at the 20 points of
/// [`a_host_stalled_for_up_to_four_periods_never_jolts_the_leg`], runs as
/// one frozen as long in its sleep: the plant goes on under the held
/// torque either way, and the loop puts the sample on its read's time
/// ([`Clock::before_read`]): the same periods dropped, the same sample
/// times (the plan caught up, `dt` the time that passed) and the same
/// torques, to the bit (the plant's step, taken in two parts, lands on
/// the same physics steps).
#[test]
fn a_stall_after_the_wake_runs_as_the_same_stall_in_the_sleep() {
    let sc = Scenario::from_file(&common::repo("scenarios/rig-loopback.toml")).unwrap();
    let h = sc.time.sample_time;
    let c = ControllerName::TSC_LADRC;
    for (periods, extra) in [(0u64, 0.003), (1, 0.0037), (3, 0.0037)] {
        let stalls: Vec<(u64, f64)> = (0..20)
            .map(|j| (150 + j * 17, periods as f64 * h + extra))
            .collect();
        let mut asleep = StallClock::new(h, &stalls);
        let slept = run(&sc, &c, &mut asleep);
        let mut awake = (stalls.iter()).fold(StallClock::new(h, &[]), |clock, &(k, s)| {
            clock.stall_after_wake(k, s)
        });
        let woke = run(&sc, &c, &mut awake);
        let what = format!("{periods} periods + {extra} s");
        assert!(woke.stop.is_none() && slept.stop.is_none(), "{what}");
        assert_eq!(
            awake.missed_deadlines(),
            asleep.missed_deadlines(),
            "{what}"
        );
        assert_eq!(asleep.missed_deadlines(), 20 * periods, "{what}");
        let (a, b) = (&slept.trace, &woke.trace);
        assert_eq!(a.t.len(), b.t.len(), "{what}");
        let t_off = (a.t.iter().zip(&b.t))
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let tau_off = (a.tau.iter().zip(&b.tau))
            .map(|(x, y)| (x[0] - y[0]).abs().max((x[1] - y[1]).abs()))
            .fold(0.0, f64::max);
        eprintln!("{what}: sample times within {t_off:e} s, torques within {tau_off:e} N·m");
        assert_eq!((t_off, tau_off), (0.0, 0.0), "{what}: times, torques apart");
    }
}

/// Every shipped scenario with the monitor on, each of its controllers on
/// a simulated clock: the torque-rate limit clamps no sample. The default,
/// 30 N·m a sample at 100 Hz, is over every clean step of the scenarios
/// that keep it (the largest: TSC on `human-strap.toml`, 25.7 N·m); the
/// three whose clean runs step further (the identification runs' 61 and
/// 78 N·m, the voltage drive's 45) say so with a `torque_rate` of their
/// own.
#[test]
fn no_shipped_scenarios_clean_run_reaches_the_torque_rate_limit() {
    let model = common::model();
    let mut checked = 0;
    for entry in std::fs::read_dir(common::repo("scenarios")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let sc = Scenario::from_file(&path).unwrap();
        if !sc.safety.enabled {
            continue;
        }
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let own = ["ec90-flat-voltage", "identify-rapier", "identify-subject"];
        assert_eq!(
            sc.safety.torque_rate.is_some(),
            own.contains(&name.as_str()),
            "{name}: which scenarios set their own torque_rate"
        );
        let reference = common::reference(&sc);
        let runs =
            exo_testbed::setup::run_scenario(&sc, &model, &reference, &sc.controllers).unwrap();
        for r in runs {
            assert_eq!(
                r.trace.rate_limited,
                0,
                "{}: {} clamped {} samples (largest step {:.1} N·m)",
                path.display(),
                r.controller.name(),
                r.trace.rate_limited,
                largest_full_step(&r.trace)
            );
            checked += 1;
        }
    }
    assert!(checked >= 10, "{checked} runs checked");
    // And docs/safety.md gives the default the code has.
    let rise = exo_testbed::scenario::DEFAULT_TORQUE_RISE;
    let rate = model.limits.effort[0] / rise;
    let doc = std::fs::read_to_string(common::repo("docs/safety.md")).unwrap();
    let doc = doc.split_whitespace().collect::<Vec<_>>().join(" ");
    let phrase = format!("effort limit over {rise} s, {rate} N·m/s for the shipped URDF");
    assert!(doc.contains(&phrase), "docs/safety.md lacks: {phrase}");
}
