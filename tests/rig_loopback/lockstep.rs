//! The loopback tests that run the deploy path in lock-step on one virtual
//! clock (`harness`), or a simulation beside it: CPU-bound, the same
//! answer on a loaded machine as on an idle one, never beside a real-time
//! test ([`super::lockstep_only`]).

use super::*;

#[test]
fn deploy_on_the_emulator_tracks_as_the_simulation_does() {
    let sim = simulated("rig-sim");
    let Deployed {
        code,
        stderr,
        summary: rig,
        log,
        ..
    } = deploy("rig-clean", &[]);
    assert_eq!(code, 0, "{stderr}\n{log}");
    assert_eq!(rig["runs"][0]["complete"], true);
    assert_rmse_within(&sim, &rig, 2.0, "deploy against the run");
    let timing = &rig["rig"]["timing"];
    let link = &rig["rig"]["link"];
    let n = |v: &serde_json::Value| {
        v.as_u64()
            .unwrap_or_else(|| panic!("{v} in {timing} {link}"))
    };
    let ticks = n(&timing["ticks"]);
    assert_eq!(ticks, n(&rig["runs"][0]["samples"]));
    // The timing figures describe the ticks: one lateness per tick after
    // the first, one jitter per pair of them, in order.
    assert_eq!(n(&timing["lateness_us"]["n"]), ticks - 1, "{timing}");
    assert_eq!(n(&timing["jitter_us"]["n"]), ticks - 2, "{timing}");
    for k in ["lateness_us", "jitter_us", "round_trip_us"] {
        let s = if k == "round_trip_us" {
            &link[k]
        } else {
            &timing[k]
        };
        let (m, p, x) = (
            s["median"].as_f64().unwrap(),
            s["p99"].as_f64().unwrap(),
            s["max"].as_f64().unwrap(),
        );
        assert!(0.0 <= m && m <= p && p <= x && x.is_finite(), "{k}: {s}");
    }
    assert!(n(&timing["late_ticks"]) <= ticks);
    // The link's counts add up: one accepted measurement per tick that was
    // not missed, plus the preflight's and the enabling one; one command
    // per tick, plus the session start's drives off and the end's three;
    // round trips for every accepted reply; nothing rejected on a clean
    // link but late replies; and the rig received
    // every datagram the host sent.
    use exo_testbed::rig::udp::OFF_REPEATS;
    // (and the reply that confirmed the drives off after the end).
    assert_eq!(link["drives_off"]["confirmed"], true, "{link}");
    // The hello's answer is accepted too.
    assert_eq!(
        n(&link["accepted"]) + n(&link["missed_samples"]),
        ticks + 4,
        "{link}"
    );
    assert_eq!(
        n(&link["commands_sent"]),
        ticks + 1 + OFF_REPEATS as u64,
        "{link}"
    );
    assert_eq!(
        n(&link["round_trip_us"]["n"]) + n(&link["hellos_sent"]),
        n(&link["accepted"]),
        "{link}"
    );
    // Every poll (retries too) got exactly one reply; only replies late
    // for their period (a retried or a missed poll's) can be stale.
    let rejected = link["rejected"].as_object().unwrap();
    for (why, count) in rejected {
        if why != "stale" {
            assert_eq!(n(count), 0, "{why}: {link}");
        }
    }
    // And the one hello was answered.
    assert_eq!(n(&link["hellos_sent"]), 1, "{link}");
    assert_eq!(n(&link["received"]), n(&link["polls_sent"]) + 1, "{link}");
    let total: u64 = rejected.values().map(n).sum();
    assert_eq!(n(&link["received"]), n(&link["accepted"]) + total, "{link}");
    let rig_received: u64 = log
        .split("received ")
        .nth(1)
        .and_then(|r| r.split(',').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no received count in {log}"));
    assert_eq!(
        rig_received,
        n(&link["polls_sent"]) + n(&link["commands_sent"]) + n(&link["hellos_sent"]),
        "{link}\n{log}"
    );
    // What the loop's thread got, in one of the documented forms.
    for k in ["sched_fifo", "mlock"] {
        let v = rig["rig"]["realtime"][k].as_str().unwrap();
        assert!(
            v.starts_with("granted") || v.starts_with("refused: ") || v == "not asked",
            "{k}: {v}"
        );
    }
    assert_drives_off_once(&log);
    eprintln!("timing {timing}\nlink {}", rig["rig"]["link"]);
}

#[test]
fn a_silent_rig_trips_the_watchdog_and_the_run_is_kept() {
    let Deployed {
        code,
        stderr,
        summary: s,
        log,
        dir,
        ..
    } = deploy("rig-silent", &["silent@2"]);
    // A silent rig cannot confirm its drives off: the run ends with its
    // own exit code (3), the stop still link-lost.
    assert_eq!(code, 3, "{stderr}");
    assert_eq!(s["rig"]["link"]["drives_off"]["confirmed"], false, "{s}");
    let stop = &s["runs"][0]["stop"];
    assert_eq!(stop["reason"], "link-lost", "{stop}");
    assert!(
        stop["message"].as_str().unwrap().contains("watchdog"),
        "{stop}"
    );
    // The data up to the fault is written.
    let rows = csv_rows(&dir);
    assert_eq!(rows.len() as u64, s["runs"][0]["samples"].as_u64().unwrap());
    let last = rows.last().unwrap().0;
    assert!((2.0..2.0 + 2.0 * H).contains(&last), "last row at {last} s");
    // With watchdog_periods = 2: the first period without a reply commands
    // the controller's prediction (drives on, never a zero-torque command
    // first), the second is the host's watchdog: drives off at the end of
    // its reply window, 1 period + 0.3 of one after the first missed
    // reply, so within 2.3 periods of the silence (lock-step: exact).
    let silent = log_time(&log, "silent@2 begins").expect("fault logged");
    let after: Vec<&str> = log
        .lines()
        .skip_while(|l| !l.contains("silent@2 begins"))
        .collect();
    let off_line = after
        .iter()
        .position(|l| l.contains("host command: drives off"))
        .unwrap_or_else(|| panic!("no drives off after the silence in\n{log}"));
    assert!(
        !after[..off_line]
            .iter()
            .any(|l| l.contains("host command: zero torque (drives on)")),
        "a zero-torque command came before the drives off\n{log}"
    );
    let off = log_time(after[off_line], "drives off").unwrap();
    eprintln!(
        "silent at {silent:.4} s: drives off after {:.2} ms",
        (off - silent) * 1e3
    );
    assert!(
        off - silent <= 2.3 * H + 1e-9,
        "drives off {:.2} ms after silence\n{log}",
        (off - silent) * 1e3
    );
    assert_drives_off_once(&log);
}

#[test]
fn an_out_of_range_angle_latches_a_stop_and_no_torque_follows() {
    let Deployed {
        code,
        stderr,
        summary: s,
        log,
        dir,
        ..
    } = deploy("rig-angle", &["angle=knee:1.5@2"]);
    assert_eq!(code, 1, "{stderr}");
    let stop = &s["runs"][0]["stop"];
    assert_eq!(stop["reason"], "safety", "{stop}");
    let fault = &stop["fault"];
    assert_eq!(fault["joint"], "knee", "{fault}");
    assert_eq!(fault["value"].as_f64(), Some(1.5), "{fault}");
    let t = fault["t"].as_f64().unwrap();
    assert!((2.0..2.0 + 2.0 * H).contains(&t), "fault at {t}");
    assert!(stderr.contains("knee"), "{stderr}");
    // The sample that read it commanded zero, and the rig saw drives off
    // and never on again.
    let (_, hip, knee) = *csv_rows(&dir).last().unwrap();
    assert_eq!((hip, knee), (0.0, 0.0));
    let begins = log_time(&log, "angle=knee:1.5@2 begins").unwrap();
    let off = log_time(&log, "drives off").unwrap();
    assert!(off >= begins && off - begins <= 2.0 * H, "{log}");
    let after: Vec<&str> = log
        .lines()
        .skip_while(|l| !l.contains("drives off"))
        .collect();
    assert!(!after.iter().any(|l| l.contains("drives on")), "{log}");
    assert_drives_off_once(&log);
}

#[test]
fn an_estop_zeroes_the_next_command() {
    let Deployed {
        code,
        stderr,
        summary: s,
        dir,
        log,
        ..
    } = deploy("rig-estop", &["estop@2"]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("e-stop"), "{stderr}");
    let fault = &s["runs"][0]["stop"]["fault"];
    assert_eq!(fault["trigger"], "e-stop", "{fault}");
    let rows = csv_rows(&dir);
    let (t, hip, knee) = *rows.last().unwrap();
    assert_eq!((hip, knee), (0.0, 0.0), "the command after the e-stop");
    assert!((2.0..2.0 + 2.0 * H).contains(&t), "stopped at {t}");
    // The commands before it were not zero: the zero is the stop's.
    let (_, h0, k0) = rows[rows.len() - 2];
    assert!(h0 != 0.0 || k0 != 0.0);
    // What the rig did: its drives went off when the e-stop was pressed
    // and never came on again, and the host's commands from then on were
    // drives off, as many as every stop sends.
    assert!(log_time(&log, "estop@2 begins").is_some(), "{log}");
    let after: Vec<&str> = log
        .lines()
        .skip_while(|l| !l.contains("estop@2 begins"))
        .collect();
    assert!(!after.iter().any(|l| l.contains("drives on")), "{log}");
    assert_drives_off_once(&log);
}

#[test]
fn a_frozen_encoder_latches_a_stop() {
    let Deployed {
        code,
        stderr,
        summary: s,
        log,
        ..
    } = deploy("rig-freeze", &["freeze=knee@2"]);
    assert_eq!(code, 1, "{stderr}\n{log}");
    let fault = &s["runs"][0]["stop"]["fault"];
    assert_eq!(
        fault["trigger"], "frozen-encoder",
        "{fault}\n{stderr}\n{log}"
    );
    assert_eq!(fault["joint"], "knee", "{fault}");
    let t = fault["t"].as_f64().unwrap();
    // The third repeated reading once the knee's measured speed is over
    // 0.5 rad/s: measured 0.13 s after the freeze (the knee is slow just
    // then); without the check the run went on for 0.68 s, until the
    // knee's speed passed its 3.1 rad/s limit.
    eprintln!("frozen at 2.0 s, caught at {t:.3} s");
    assert!((2.0..2.2).contains(&t), "caught at {t} s");
}

#[test]
fn ten_percent_packet_loss_completes_and_is_counted() {
    let Deployed {
        code,
        stderr,
        summary: s,
        log,
        dir,
        ..
    } = deploy("rig-loss", &["loss=10"]);
    assert_eq!(code, 0, "{stderr}\n{log}");
    assert_eq!(s["runs"][0]["complete"], true);
    let link = &s["rig"]["link"];
    let dropped: u64 = log
        .lines()
        .find_map(|l| {
            l.split("dropped by loss ")
                .nth(1)?
                .split(',')
                .next()?
                .parse()
                .ok()
        })
        .expect("the emulator reports its drops");
    let retries = link["retries"].as_u64().unwrap();
    eprintln!(
        "10 % loss: emulator dropped {dropped}; host retries {retries}, missed samples {}; RMSE hip {:.5}, knee {:.5} rad",
        link["missed_samples"], rmse(&s, "hip"), rmse(&s, "knee")
    );
    assert!(dropped > 50, "{log}");
    assert!(retries > 20, "{link}");
    // Each missed sample is a row marked `fresh` = 0 in the run CSV, which
    // `testbed identify` leaves out.
    let csv = std::fs::read_to_string(dir.join("run-tsc-ladrc.csv")).unwrap();
    let fresh = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "fresh")
        .unwrap();
    let stale = csv
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(fresh) == Some("0"))
        .count() as u64;
    assert_eq!(stale, link["missed_samples"].as_u64().unwrap(), "{link}");
    // Graceful: within 10 % of the lossless simulation of the same
    // scenario (measured: 0.01006-0.01009 / 0.02080-0.02081 against
    // 0.01005 / 0.02076 rad).
    let sim = simulated("rig-loss-sim");
    assert_rmse_within(&sim, &s, 1.1, "10 % loss against none");
}

/// Motor-current commands: host and rig both configured with
/// `[rig.current]`; the run completes and tracks.
#[test]
fn current_commands_drive_a_current_rig() {
    let dir = tmp("rig-current");
    let sc = short_scenario(&dir, "current.toml", CURRENT);
    let d = deploy_with("rig-current-run", &sc, &sc, &[]);
    assert_eq!(d.code, 0, "{}\n{}", d.stderr, d.log);
    assert_eq!(d.summary["runs"][0]["complete"], true);
    for j in ["hip", "knee"] {
        assert!(rmse(&d.summary, j) < 0.05, "{j}: {}", d.summary);
    }
}

/// A leg that is not at rest when deploy starts: the rig is read once with
/// its drives off and the start refused (exit 2), naming the joint, the
/// measured and the expected angle; the rig never sees its drives enabled.
#[test]
fn a_leg_away_from_rest_is_refused_before_the_drives_are_enabled() {
    let dir = tmp("rig-away");
    let host = short_scenario(&dir, "host.toml", "");
    // The emulated leg hangs with the hip flexed 0.3 rad (held by nothing:
    // the emulator's plant starts there).
    let rig = short_scenario(&dir, "rig.toml", "[initial_state]\ntheta = [0.3, 0.0]\n");
    let d = deploy_with("rig-away-run", &host, &rig, &[]);
    assert_eq!(d.code, 2, "{}", d.stderr);
    assert!(
        d.stderr
            .contains("not enabling the drives: the hip is at 0.30")
            && d.stderr.contains("not at the plan's start 0.000 rad"),
        "{}",
        d.stderr
    );
    assert!(!d.log.contains("drives on"), "{}", d.log);
    assert!(d.summary.is_null(), "nothing ran, nothing written");
    assert!(
        !d.dir.join("run-tsc-ladrc.csv").exists(),
        "a refused deploy left its log file"
    );
}

/// A rig whose drives take 300 ms to report enabled: the host's plan runs
/// on its own loop time, so every recorded reference sample is the plan's
/// at that sample (nothing jumps by the 300 ms the rig's clock is ahead),
/// the run completes to the trajectory's last sample, and the rig's
/// timestamps, logged in `t_backend`, are 0.3 s ahead of the loop's.
#[test]
fn a_rig_slow_to_enable_does_not_shift_the_plan() {
    use exo_testbed::scenario::Scenario;
    use exo_testbed::setup::build_plan;
    let scenario = repo("scenarios/rig-loopback.toml");
    let d = deploy_controller(
        "rig-slow-enable",
        &scenario,
        &scenario,
        &["enable-delay=300"],
        "tsc-ladrc",
        true,
    );
    assert_eq!(d.code, 0, "{}\n{}", d.stderr, d.log);
    assert_eq!(d.summary["runs"][0]["complete"], true);
    let sc = Scenario::from_file(&repo("scenarios/rig-loopback.toml")).unwrap();
    let model = exo_testbed::model::ExoModel::embedded().unwrap();
    let (_, reference) = sc.load_reference(None).unwrap();
    let plan = build_plan(&sc, &model, &reference);
    let csv = std::fs::read_to_string(d.dir.join("run-tsc-ladrc.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), plan.len());
    for (k, r) in rows.iter().enumerate() {
        let (want, _) = plan.at(k, &reference);
        for i in 0..2 {
            assert!(
                (r[1 + i] - want.theta[i]).abs() < 1e-7,
                "row {k}: θr {} against the plan's {}",
                r[1 + i],
                want.theta[i]
            );
        }
    }
    let ahead = rows[0][15] - rows[0][0];
    assert!(
        (0.30..0.33).contains(&ahead),
        "the rig's clock is {ahead} s ahead"
    );
    // The recording: the loop's time on `sim_time`, in whole periods from 0,
    // the rig's on `backend_time`, 0.3 s ahead.
    let ins = exo_testbed::record::inspect(&d.dir.join("run-tsc-ladrc.rrd")).unwrap();
    // What the scenario says the rig has besides the exo, drawn under
    // `world/scenario/...` at the measured angles: the strapped subject and
    // the deck.
    for body in ["human/thigh", "human/shank", "human/foot", "ground"] {
        for path in [
            format!("world/scenario/{body}"),
            format!("world/scenario/{body}/shape"),
        ] {
            assert!(
                ins.entities.iter().any(|e| e.path == path),
                "{path} not in the deploy's recording"
            );
        }
    }
    let sim = ins.time_range["sim_time"];
    let rig = ins.time_range["backend_time"];
    let last = (plan.len() - 1) as f64 * H;
    assert!(
        sim.min.abs() < 1e-9 && (sim.max - last).abs() < 1e-6,
        "{sim:?}, last sample {last} s"
    );
    assert!((0.29..0.5).contains(&rig.min), "{rig:?}");
}

/// Replies 2 ms late (of the 3 ms reply window): accepted, and the run
/// completes and tracks within 1.5× the simulation's RMSE.
#[test]
fn late_replies_within_the_window_are_used() {
    let sim = simulated("rig-late-sim");
    let d = deploy("rig-late", &["latency=2"]);
    assert_eq!(d.code, 0, "{}\n{}", d.stderr, d.log);
    assert_eq!(d.summary["runs"][0]["complete"], true);
    assert_rmse_within(&sim, &d.summary, 1.5, "2 ms late replies against the run");
}

/// A current command to a rig that takes torque: the rig refuses it as a
/// drive fault, and the host does not enable.
#[test]
fn a_current_command_to_a_torque_rig_is_refused() {
    let dir = tmp("rig-mismatch");
    let host = short_scenario(&dir, "host.toml", CURRENT);
    let rig = short_scenario(&dir, "rig.toml", "");
    let d = deploy_with("rig-mismatch-run", &host, &rig, &[]);
    // The rig reports the fault to the pre-start read: never enabled.
    assert_eq!(d.code, 2, "{}", d.stderr);
    assert!(
        d.stderr
            .contains("not enabling the drives: a drive reports a fault"),
        "{}",
        d.stderr
    );
    assert!(
        d.log
            .contains("a current command, but this rig takes torque"),
        "{}",
        d.log
    );
    assert!(!d.log.contains("drives on"), "{}", d.log);
}

/// A rig without strap or foot sensors says so (status bits 7 and 8) and
/// the host runs without them: TSC-LADRC (which needs neither) completes
/// with τHR and Fz logged as NaN and their figures null, not 0; TSC with
/// its interaction term needs the strap sensors and is refused (exit 2)
/// before the drives are enabled.
#[test]
fn a_rig_without_force_sensors_runs_without_them_and_tsc_is_refused() {
    let sc = repo("scenarios/rig-loopback.toml");
    let faults = ["absent=strap", "absent=foot"];
    let d = deploy_with("rig-no-sensors", &sc, &sc, &faults);
    assert_eq!(d.code, 0, "{}\n{}", d.stderr, d.log);
    let run = &d.summary["runs"][0];
    assert_eq!(run["complete"], true, "{run}");
    assert!(run["max_abs_interaction_torque"]["hip"].is_null(), "{run}");
    assert!(run["max_foot_normal_force"].is_null(), "{run}");
    assert!(
        run["joints"]["hip"]["rmse"].as_f64().unwrap() < 0.05,
        "{run}"
    );
    let csv = std::fs::read_to_string(d.dir.join("run-tsc-ladrc.csv")).unwrap();
    let row: Vec<&str> = csv.lines().nth(100).unwrap().split(',').collect();
    assert_eq!(
        (row[11], row[12], row[13]),
        ("NaN", "NaN", "NaN"),
        "{csv:.300}"
    );
    let t = deploy_controller("rig-no-sensors-tsc", &sc, &sc, &faults, "tsc", false);
    assert_eq!(t.code, 2, "{}\n{}", t.stderr, t.log);
    assert!(
        t.stderr.contains("needs the measured interaction torque"),
        "{}",
        t.stderr
    );
    assert!(!t.log.contains("drives on"), "{}", t.log);
}

/// Winding-voltage commands (`[rig] voltage`): the host converts each
/// torque through the scenario's drive model with the rig's measured θ̇,
/// the emulated rig puts the volts on its motors' windings as they are;
/// with the drive train in the controllers' model the run completes and
/// tracks as the simulation of the same scenario does.
#[test]
fn voltage_commands_drive_a_voltage_rig() {
    // The deploy and the simulation after it, both CPU-bound: never beside
    // a real-time test (the deploy's own turn nests in this one).
    let _shared = lockstep_only();
    let dir = tmp("rig-voltage");
    let sc = voltage_scenario(&dir, &short_scenario(&dir, "base.toml", ""));
    let d = deploy_with("rig-voltage-run", &sc, &sc, &[]);
    assert_eq!(d.code, 0, "{}\n{}", d.stderr, d.log);
    assert_eq!(d.summary["runs"][0]["complete"], true);
    // The simulation of the same scenario: its voltage drive converts with
    // the plant's own θ̇ at every physics step.
    let out = common::testbed_command()
        .args(["run", "--scenario"])
        .arg(&sc)
        .args(["--controller", "tsc-ladrc", "--no-record", "--out"])
        .arg(dir.join("sim"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let sim: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sim/summary.json")).unwrap())
            .unwrap();
    assert_rmse_within(&sim, &d.summary, 2.0, "voltage deploy against the run");
}

/// Identification through the rig path: the excitation deployed on the
/// emulated rig (the rapier plant of `identify-rapier.toml`, friction and
/// armature set, noise and quantisation on), 12 s of it, and `testbed
/// identify` on the deploy's log recovers the plant's base parameters
/// within [`exo_testbed::identify::Identification::tolerance`].
#[test]
fn identify_recovers_the_emulated_rigs_parameters_from_a_deploy_log() {
    let dir = tmp("rig-identify");
    std::fs::copy(repo("scenarios/excitation.csv"), dir.join("excitation.csv")).unwrap();
    let text = std::fs::read_to_string(repo("scenarios/identify-rapier.toml")).unwrap();
    let sc_path = dir.join("identify.toml");
    std::fs::write(&sc_path, format!("{text}\n[time]\nduration = 12.0\n")).unwrap();
    let d = deploy_controller(
        "rig-identify-run",
        &sc_path,
        &sc_path,
        &[],
        "tsc-ladrc",
        false,
    );
    assert_eq!(d.code, 0, "{}\n{}", d.stderr, d.log);
    let log = exo_testbed::identify::RunLog::read(&d.dir.join("run-tsc-ladrc.csv")).unwrap();
    let model = exo_testbed::model::ExoModel::embedded().unwrap();
    let id = exo_testbed::identify::identify(
        &[log],
        &model.params,
        "urdf",
        &exo_testbed::identify::Options::default(),
    )
    .unwrap();
    let sc = exo_testbed::scenario::Scenario::from_file(&sc_path).unwrap();
    let (p, f) = exo_testbed::setup::plant_model(&sc, &model);
    let truth = exo_testbed::model::base_params(&p, &f);
    for j in 0..exo_testbed::model::BASE_PARAMS {
        let (est, tol) = (id.fit.estimate[j], id.tolerance(j, truth[j]));
        eprintln!(
            "{}: {est:.5} ± {:.1e}, truth {:.5}",
            exo_testbed::model::BASE_NAMES[j],
            id.fit.se[j],
            truth[j]
        );
        assert!(
            (est - truth[j]).abs() <= tol,
            "{}: {est} against {} (tolerance {tol})",
            exo_testbed::model::BASE_NAMES[j],
            truth[j]
        );
    }
}

/// 10 % loss in both directions must not jolt the leg: over three loss
/// seeds the largest torque step between samples stays within 1.5× the
/// clean run's and the RMSE within 10 %. The jolt came from retries: a
/// reply to a poll re-sent 0.75–2.25 ms into the period is a sample that
/// much later, and the observer took the motion in between for a
/// disturbance (measured here without the host's correction: 40.0 N·m
/// against 13.7 clean, seed 1). The host now refers such a sample back to
/// the period's instant along its velocity.
#[test]
fn ten_percent_loss_does_not_jolt_the_leg() {
    let dir = tmp("rig-loss-steps");
    let text = std::fs::read_to_string(repo("scenarios/rig-loopback.toml")).unwrap();
    let clean = deploy("rig-loss-steps-clean", &[]);
    assert_eq!(clean.code, 0, "{}", clean.stderr);
    let clean_step = largest_step(&clean.dir);
    for seed in 1..=3u64 {
        // The emulator draws its losses from the scenario's seed.
        let p = dir.join(format!("seed-{seed}.toml"));
        std::fs::write(&p, format!("{text}\n[sensors]\nseed = {seed}\n")).unwrap();
        let lossy = deploy_with(&format!("rig-loss-steps-{seed}"), &p, &p, &["loss=10"]);
        assert_eq!(lossy.code, 0, "{}\n{}", lossy.stderr, lossy.log);
        let link = &lossy.summary["rig"]["link"];
        assert!(link["retries"].as_u64().unwrap() > 50, "{link}");
        let step = largest_step(&lossy.dir);
        eprintln!(
            "seed {seed}: largest torque step {step:.3} N·m (clean {clean_step:.3}); RMSE {:.5} / {:.5} rad (clean {:.5} / {:.5}); {} retries, {} missed",
            rmse(&lossy.summary, "hip"),
            rmse(&lossy.summary, "knee"),
            rmse(&clean.summary, "hip"),
            rmse(&clean.summary, "knee"),
            link["retries"],
            link["missed_samples"]
        );
        assert!(
            step <= 1.5 * clean_step,
            "seed {seed}: step {step} against {clean_step} clean"
        );
        assert_rmse_within(
            &clean.summary,
            &lossy.summary,
            1.1,
            &format!("seed {seed}: 10 % loss against clean"),
        );
    }
}

/// A knee sensor that reads NaN 2 s in, in torque, current and voltage
/// mode: the run stops on the non-finite sensor, and of every datagram
/// the rig received, none carries a non-finite value and none without
/// ENABLE a non-zero one (before, a voltage rig's drives-off commands
/// carried V = k_e N θ̇ of the last velocity: NaN after this stop).
#[test]
fn no_disabling_command_carries_anything_but_zeros() {
    use exo_testbed::wire::protocol::FLAG_ENABLE;
    let dir = tmp("rig-nan");
    let torque = short_scenario(&dir, "torque.toml", "");
    let current = short_scenario(&dir, "current.toml", CURRENT);
    let voltage = voltage_scenario(&dir, &torque);
    for (mode, sc) in [
        ("torque", &torque),
        ("current", &current),
        ("voltage", &voltage),
    ] {
        let d = deploy_with(&format!("rig-nan-{mode}"), sc, sc, &["nan=knee@1.9"]);
        assert_eq!(d.code, 1, "{mode}: {}\n{}", d.stderr, d.log);
        let fault = &d.summary["runs"][0]["stop"]["fault"];
        assert_eq!(fault["trigger"], "non-finite-sensor", "{mode}: {fault}");
        let sent = commands(&d);
        let off: Vec<_> = sent.iter().filter(|(f, _)| f & FLAG_ENABLE == 0).collect();
        assert!(off.len() > 5, "{mode}: {} disabling commands", off.len());
        for (flags, v) in &sent {
            assert!(v.iter().all(|x| x.is_finite()), "{mode}: {flags:#x} {v:?}");
            if flags & FLAG_ENABLE == 0 {
                assert_eq!(
                    *v,
                    [0.0, 0.0],
                    "{mode}: a disabling command {flags:#x} carries {v:?}"
                );
            }
        }
        eprintln!(
            "{mode}: {} commands scanned, {} disabling",
            sent.len(),
            off.len()
        );
    }
}

/// Limits a scenario cannot switch off on a rig: wide `[safety]` margins
/// and a soft start whose torque ramp would jump are refused (exit 2,
/// naming the field and the bound) before the rig is touched.
#[test]
fn deploy_refuses_margins_and_ramps_a_person_cannot_take() {
    let dir = tmp("rig-bounds");
    for (extra, field, says) in [
        (
            "angle_margin = 0.3",
            "safety.angle_margin",
            "at most 0.05 rad",
        ),
        (
            "velocity_margin = 5.0",
            "safety.velocity_margin",
            "at most 10 %",
        ),
        (
            "soft_start = 0.001",
            "safety.soft_start",
            "at least 50 samples",
        ),
        ("soft_stop = 0.5", "safety.soft_stop", "at least 50 samples"),
    ] {
        let sc = short_scenario(&dir, "bad.toml", &format!("[safety]\n{extra}\n"));
        let d = deploy_with("rig-bounds-run", &sc, &sc, &[]);
        assert_eq!(d.code, 2, "{extra}: {}", d.stderr);
        assert!(
            d.stderr.contains(field) && d.stderr.contains(says),
            "{extra}: {}",
            d.stderr
        );
        assert!(d.datagrams.is_empty(), "{extra}: the rig was touched");
    }
    // At the bounds: accepted.
    let sc = short_scenario(
        &dir,
        "edge.toml",
        "[safety]\nangle_margin = 0.05\nvelocity_margin = 0.31\n",
    );
    let d = deploy_with("rig-bounds-edge", &sc, &sc, &[]);
    assert_eq!(d.code, 0, "{}", d.stderr);
}

/// A rig whose knee velocity sensor lies from 2 s on: it reports 3.0
/// rad/s (under the 3.1 rad/s limit, so the speed limit alone passes it)
/// while the knee moves at well under 1 rad/s. The velocity check against
/// the encoder's motion latches a sensor fault on the second sample, and
/// no torque follows. (The same check stops a rig that moves the knee
/// faster than the bound while reporting 0: at h = 10 ms the bound is
/// 1.27 rad/s, so a knee at 6 rad/s reported still is caught as fast.)
#[test]
fn a_velocity_that_lies_is_a_sensor_fault() {
    let d = deploy("rig-velocity-lie", &["velocity=knee:3.0@2"]);
    assert_eq!(d.code, 1, "{}\n{}", d.stderr, d.log);
    let fault = &d.summary["runs"][0]["stop"]["fault"];
    assert_eq!(fault["trigger"], "velocity-mismatch", "{fault}");
    assert_eq!(fault["joint"], "knee", "{fault}");
    let t = fault["t"].as_f64().unwrap();
    eprintln!("velocity lie from 2.0 s, caught at {t:.3} s: {fault}");
    assert!((2.0..2.0 + 2.5 * H).contains(&t), "caught at {t} s");
    let (_, hip, knee) = *csv_rows(&d.dir).last().unwrap();
    assert_eq!((hip, knee), (0.0, 0.0));
    // rig-events.csv keeps one clock, the host's: the stop's row stands
    // where the stop reached the link (its first drives-off command),
    // before the drives were confirmed off, and no row goes back in time.
    let events = exo_testbed::deploy::events_csv(d.report.as_ref().expect("a report"));
    let rows: Vec<(f64, String)> = events
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            (c[0].parse().unwrap(), c[2].to_string())
        })
        .collect();
    assert!(
        rows.windows(2).all(|w| w[0].0 <= w[1].0),
        "rows out of time order:\n{events}"
    );
    let at = |name: &str| rows.iter().position(|r| r.1 == name);
    let (sent, stop, confirmed) = (
        at("drives-off-sent").expect("drives-off-sent"),
        rows.iter()
            .position(|r| r.1.starts_with("stop:"))
            .unwrap_or_else(|| panic!("no stop row:\n{events}")),
        at("drives-off-confirmed").expect("drives-off-confirmed"),
    );
    assert!(sent < stop && stop < confirmed, "{events}");
}

/// The figures of the fault table in docs/deploy.md ("Faults, measured"),
/// each as the lock-step run of its row gives it: the document is checked
/// against the code it describes. The page quotes each string below
/// verbatim.
#[test]
fn the_deploy_fault_table_is_what_the_runs_give() {
    let page = std::fs::read_to_string(repo("docs/deploy.md")).unwrap();
    let fault_t = |d: &Deployed| d.summary["runs"][0]["stop"]["fault"]["t"].as_f64().unwrap();
    let rmses = |d: &Deployed| {
        format!(
            "RMSE {:.5} / {:.5} rad",
            rmse(&d.summary, "hip"),
            rmse(&d.summary, "knee")
        )
    };
    let mut want: Vec<(String, String)> = Vec::new();
    let clean = deploy("rig-table-clean", &[]);
    want.push(("no fault".into(), rmses(&clean)));
    let silent = deploy("rig-table-silent", &["silent@2"]);
    let t_silent = log_time(&silent.log, "silent@2 begins").unwrap();
    let off = silent
        .log
        .lines()
        .skip_while(|l| !l.contains("silent@2 begins"))
        .find(|l| l.contains("host command: drives off"))
        .and_then(|l| log_time(l, "drives off"))
        .unwrap();
    want.push((
        "silent@2".into(),
        format!("drives off {:.1} ms after", (off - t_silent) * 1e3),
    ));
    for (fault, name) in [
        ("angle=knee:1.5@2", "angle"),
        ("freeze=knee@2", "freeze"),
        ("velocity=knee:3.0@2", "velocity"),
    ] {
        let d = deploy(&format!("rig-table-{name}"), &[fault]);
        want.push((
            fault.into(),
            format!("safety stop at t = {:.3} s", fault_t(&d)),
        ));
    }
    let late = deploy("rig-table-latency", &["latency=2"]);
    want.push(("latency=2".into(), rmses(&late)));
    let loss = deploy("rig-table-loss", &["loss=10"]);
    let link = &loss.summary["rig"]["link"];
    want.push((
        "loss=10".into(),
        format!(
            "{}; {} retries, {} missed samples",
            rmses(&loss),
            link["retries"],
            link["missed_samples"]
        ),
    ));
    for (row, text) in &want {
        eprintln!("{row}: {text}");
    }
    for (row, text) in &want {
        let line = page
            .lines()
            .find(|l| l.starts_with(&format!("| `{row}`")) || l.starts_with(&format!("| {row} ")))
            .unwrap_or_else(|| panic!("no fault-table row for {row} in docs/deploy.md"));
        assert!(
            line.contains(text.as_str()),
            "docs/deploy.md row {row} does not say {text:?}:\n{line}"
        );
    }
}

/// A full disk: `summary.json` cannot be written (it is /dev/full), and
/// every other output still is, the run CSV first; the failure names the
/// file.
#[test]
fn a_full_disk_still_leaves_the_run_csv() {
    let d = deploy("rig-full-disk", &[]);
    assert_eq!(d.code, 0, "{}", d.stderr);
    let report = d.report.unwrap();
    let out = tmp("rig-full-disk-out");
    std::os::unix::fs::symlink("/dev/full", out.join("summary.json")).unwrap();
    let dir = exo_testbed::output::OutDir::create(&out).unwrap();
    let model = common::model();
    let sc = common::scenario("rig-loopback");
    let ctx = exo_testbed::record::RunRecording {
        model: &model,
        scenario: &sc,
        every: 0,
    };
    let written = exo_testbed::summary::write_deploy(&dir, &out.join("run.rrd"), &ctx, &report);
    let names: Vec<String> = written
        .iter()
        .map(|w| match w {
            Ok(p) => p.file_name().unwrap().to_string_lossy().into_owned(),
            Err(e) => format!("error: {e}"),
        })
        .collect();
    assert_eq!(
        names[..3],
        ["run-tsc-ladrc.csv", "rig-events.csv", "run.rrd"],
        "{names:?}"
    );
    assert!(
        names[3].contains("summary.json") && names[3].contains("No space left on device"),
        "{names:?}"
    );
    let csv = std::fs::read_to_string(out.join("run-tsc-ladrc.csv")).unwrap();
    assert_eq!(csv.lines().count(), report.run.trace.t.len() + 1);
}

/// The operator's Ctrl-C 2 s into the loop: a controlled stop (category
/// 1). The reference leaves the gait where it was, with its velocity, and
/// moves to rest; the torque then ramps down to zero; drives off,
/// confirmed; exit 130, `stop.reason` operator. A second Ctrl-C during
/// the soft stop, or a SIGTERM, stops at once (category 0) with zero
/// torque at that sample.
#[test]
fn ctrl_c_brings_the_leg_to_rest_and_a_second_one_stops_at_once() {
    use exo_testbed::runtime::Signal;
    let clean = deploy("rig-ctrl-c-clean", &[]);
    let d = deploy_signalled("rig-ctrl-c", &[(2.0, Signal::Int)]);
    assert_eq!(d.code, 130, "{}\n{}", d.stderr, d.log);
    let stop = &d.summary["runs"][0]["stop"];
    assert_eq!(stop["reason"], "operator", "{stop}");
    let message = stop["message"].as_str().unwrap();
    assert!(
        message.contains("SIGINT") && message.contains("category 1"),
        "{message}"
    );
    assert_eq!(d.summary["rig"]["link"]["drives_off"]["confirmed"], true);
    // The stop's commands say STOPPING: the emulated exercise (load III,
    // τHR) ends with it, as `testbed run`'s does, once.
    assert_eq!(
        d.log.matches("the emulated exercise ends").count(),
        1,
        "{}",
        d.log
    );
    let r = d.report.as_ref().unwrap();
    let tr = &r.run.trace;
    let n = tr.t.len();
    // Past 2 s it went on: the move to rest, then the ramp.
    assert!(tr.t[n - 1] > 2.5, "ended at {}", tr.t[n - 1]);
    // The move brought the leg to rest before the torque ramp began (the
    // ramp's first sample has the envelope under 1), and the ramp ends at
    // zero torque. (What the leg does once the torque is gone, its foot on
    // the compliant deck, is the plant's, not the stop's.)
    let ramp = (k0_of(tr)..n)
        .find(|&k| tr.torque_scale[k] < 1.0 - 1e-12)
        .unwrap();
    assert!(tr.t[ramp] > 2.5, "the ramp began at {}", tr.t[ramp]);
    // [safety] rest is the default, the leg hanging straight (0, 0), but
    // its straight leg would press the foot 1.2 cm into the rig's deck: the
    // stop's rest flexes the knee until the foot plate clears the deck, so
    // that the ramp lowers the foot onto it rather than releasing a leg
    // pressed into it (which fell past the knee's speed limit).
    // The knee stays inside the monitor's range with 0.05 rad to spare.
    let model = common::model();
    let rest = Vector2::from(tr.theta_r[ramp]);
    let floor = model.limits.lower[1] + 0.05;
    assert!(
        rest[0].abs() < 1e-9 && (floor..=0.0).contains(&rest[1]),
        "{rest}"
    );
    let chain = exo_testbed::model::LinkChain::from_robot(&model.robot);
    let plate = exo_testbed::runtime::plate_bottom(&model, &chain, rest, 0.15).unwrap();
    assert!(
        plate >= 0.02 + exo_testbed::runtime::DECK_CLEARANCE - 1e-9,
        "the plate at {plate} m over the 0.02 m deck at the stop's rest {rest}"
    );
    for k in ramp..n {
        assert!((Vector2::from(tr.theta_r[k]) - rest).abs().max() < 1e-12);
    }
    for (reference, leg) in rest.iter().zip(tr.theta[ramp]) {
        assert!(
            (leg - reference).abs() < 0.01,
            "leg {leg} rad from rest when the ramp began: {:?}",
            tr.theta[ramp]
        );
    }
    assert!(
        tr.torque_scale[n - 1] < 1e-9,
        "envelope {}",
        tr.torque_scale[n - 1]
    );
    // Nowhere in the stop within 0.02 rad of a joint limit.
    for k in k0_of(tr)..n {
        for i in 0..2 {
            let q = tr.theta[k][i];
            assert!(
                q > model.limits.lower[i] + 0.02 && q < model.limits.upper[i] - 0.02,
                "joint {i} at {q} rad at {} s",
                tr.t[k]
            );
        }
    }
    // The envelope only falls in the stop; the reference is continuous.
    let k0 = k0_of(tr);
    for k in k0 + 1..n {
        assert!(tr.torque_scale[k] <= tr.torque_scale[k - 1] + 1e-12);
        for i in 0..2 {
            let jump = (tr.theta_r[k][i] - tr.theta_r[k - 1][i]).abs();
            assert!(jump < 0.02, "θr jumps {jump} rad at {}", tr.t[k]);
        }
    }
    // No torque step larger than the run's own without the stop.
    assert!(largest_step(&d.dir) <= largest_step(&clean.dir) * 1.5 + 1e-9);
    eprintln!(
        "Ctrl-C at 2.0 s: at rest at {:.2} s, leg at {:?}",
        tr.t[n - 1],
        tr.theta[n - 1]
    );
    // Wherever in the gait it comes, the first Ctrl-C ends as a
    // controlled stop: before the rest pose cleared the deck, the stop
    // begun at 0.6, 1.0, 1.1, 1.2, 1.5 or 1.8 s dragged the foot into a
    // rest pressed into the deck, and the torque ramp released the knee
    // at 3.14-3.65 rad/s, over its 3.1 rad/s limit: a category-0 safety
    // stop, exit 1.
    for at in [0.6, 1.0, 1.5, 2.6] {
        let d = deploy_signalled(&format!("rig-ctrl-c-{at}"), &[(at, Signal::Int)]);
        let stop = &d.summary["runs"][0]["stop"];
        assert_eq!(d.code, 130, "Ctrl-C at {at} s: {stop}");
        assert_eq!(stop["reason"], "operator", "Ctrl-C at {at} s: {stop}");
        assert!(
            stop["message"].as_str().unwrap().contains("category 1"),
            "{stop}"
        );
        assert_eq!(d.summary["rig"]["link"]["drives_off"]["confirmed"], true);
    }
    // A second Ctrl-C in the soft stop, or a SIGTERM: at once.
    for (name, signals) in [
        (
            "rig-ctrl-c-twice",
            vec![(2.0, Signal::Int), (2.3, Signal::Int)],
        ),
        ("rig-sigterm-lockstep", vec![(2.3, Signal::Term)]),
    ] {
        let d = deploy_signalled(name, &signals);
        let code = if signals.len() == 2 { 130 } else { 143 };
        assert_eq!(d.code, code, "{name}: {}", d.stderr);
        let stop = &d.summary["runs"][0]["stop"];
        assert!(
            stop["message"].as_str().unwrap().contains("category 0"),
            "{name}: {stop}"
        );
        let rows = csv_rows(&d.dir);
        let (t, hip, knee) = *rows.last().unwrap();
        // Raised with the tick of 2.30 s: seen before that sample is taken.
        assert!((2.3 - 1.5 * H..2.3).contains(&t), "{name}: stopped at {t}");
        assert_eq!(
            d.summary["rig"]["link"]["drives_off"]["confirmed"], true,
            "{name}"
        );
        let _ = (hip, knee);
        assert!(drives_off_received(&d.log) >= 3, "{name}: {}", d.log);
    }
}

/// The host frozen, in lock-step, while the rig's time, physics and
/// watchdog go on (as a SIGSTOP'ed deploy: issue 42), at 20 points of
/// `rig-loopback.toml`'s gait (every 17 ticks from tick 151), each stall
/// 1, 2 or 3 periods and 3.7 ms (13.7-33.7 ms): every registered
/// controller's deploy completes, and TSC-LADRC's largest torque step
/// stays within 1.5× its clean deploy's (13.7 N·m; measured 13.4-13.6;
/// 53-120 N·m, real time, before samples were put on their true time); the others'
/// within 2.5× theirs (TSC 27.2 against 18.1 clean, PID 12.7 against 5.7,
/// TSC-LADRC-AAN 10.8 against 7.5). Frozen 4 to 10
/// periods and 3.7 ms, a command is more than the rig's 50 ms watchdog
/// late: the rig disables its drives, and the deploy ends on that
/// (`drive-fault`), never on a joint over its speed limit.
#[test]
fn a_stalled_host_neither_jolts_the_leg_nor_outlives_the_rigs_watchdog() {
    let stalls = |periods: &dyn Fn(u64) -> u64| -> Vec<(u64, f64)> {
        (0..20)
            .map(|j| (151 + j * 17, periods(j) as f64 * 0.01 + 0.0037))
            .collect()
    };
    // Every registered tracking controller, as docs/deploy.md says.
    for c in exo_testbed::control::Registry::shipped().tracking() {
        let c = c.name();
        let clean = deploy_stalled(&format!("stall-clean-{c}"), c, &[], StallAt::Sleep);
        assert_eq!(clean.code, 0, "{c}: {}", clean.stderr);
        let base = common::largest_full_step(&clean.report.as_ref().unwrap().run.trace);
        let d = deploy_stalled(
            &format!("stall-{c}"),
            c,
            &stalls(&|j| j % 3 + 1),
            StallAt::Sleep,
        );
        assert_eq!(d.code, 0, "{c}: {}\n{}", d.stderr, d.log);
        let report = d.report.as_ref().unwrap();
        let slept: u64 = (0..20).map(|j| j % 3 + 1).sum();
        assert_eq!(
            report.rig.timing.missed_deadlines, slept,
            "{c}: the periods of 20 stalls of 1-3 periods, each dropped once"
        );
        let step = common::largest_full_step(&report.run.trace);
        // The PD-type controllers' error grows while the host sleeps.
        let bound = if c == "tsc-ladrc" { 1.5 } else { 2.5 } * base;
        assert!(
            step <= 30.0 + 1e-9,
            "{c}: a step of {step:.1} N·m over the rate limit"
        );
        assert!(
            step <= bound,
            "{c}: a torque step of {step:.1} N·m against {base:.1} N·m clean"
        );
        let long = deploy_stalled(
            &format!("stall-long-{c}"),
            c,
            &stalls(&|j| 4 + j % 7),
            StallAt::Sleep,
        );
        let stop = &long.summary["runs"][0]["stop"];
        assert_eq!(stop["reason"], "drive-fault", "{c}: {stop}");
        assert!(
            stop["message"].as_str().unwrap().contains("watchdog"),
            "{c}: {stop}"
        );
    }
}

/// The host frozen right after its tick woke, before the read (a SIGSTOP
/// that lands in the loop's work rather than in its sleep), at the same
/// 20 points and for the same 13.7-33.7 ms as
/// [`a_stalled_host_neither_jolts_the_leg_nor_outlives_the_rigs_watchdog`],
/// and, apart, for 3 ms (0.3 of a period) at each: the measurement is
/// taken that much after the tick, so the sample must be on the read's
/// time, not the tick's. Every registered controller's deploy completes
/// with the stalls' periods dropped (none for 3 ms); TSC-LADRC's largest
/// torque step stays within 1.5× its clean deploy's, the others' within
/// 2.5× (their PD acts on an error that grew while the host was frozen,
/// as in the sleep's stalls). Measured, 13.7-33.7 ms: TSC-LADRC 14.9
/// against 13.7 N·m clean, TSC 17.4 against 18.2, PID 12.2 against 5.7,
/// TSC-LADRC-AAN 13.5 against 7.5, TSC-AAN-RBF 7.3 against 3.8; 3 ms:
/// each within 0.1 N·m of its clean step (TSC-LADRC 21.6 N·m, had the
/// sample moved only after half a period). Before the
/// loop asked its clock again before the read, the stalled sample kept
/// the tick's time: two samples read the same measurement 33.7 ms apart
/// on loop time, and TSC-LADRC's deploy ended at 1.88 s in a false safety
/// stop (a frozen hip encoder at 0.6 rad/s); on a real host the same
/// stale time swung the torque by the rate limit.
#[test]
fn a_host_stalled_between_its_tick_and_its_read_does_not_jolt_the_leg() {
    let long: Vec<(u64, f64)> = (0..20)
        .map(|j| (151 + j * 17, (j % 3 + 1) as f64 * 0.01 + 0.0037))
        .collect();
    let short: Vec<(u64, f64)> = (0..20).map(|j| (151 + j * 17, 0.003)).collect();
    let slept: u64 = (0..20).map(|j| j % 3 + 1).sum();
    for c in exo_testbed::control::Registry::shipped().tracking() {
        let c = c.name();
        let clean = deploy_stalled(&format!("wake-clean-{c}"), c, &[], StallAt::Sleep);
        assert_eq!(clean.code, 0, "{c}: {}", clean.stderr);
        let base = common::largest_full_step(&clean.report.as_ref().unwrap().run.trace);
        let bound = if c == "tsc-ladrc" { 1.5 } else { 2.5 } * base;
        for (what, stalls, dropped) in [("long", &long, slept), ("3 ms", &short, 0)] {
            let d = deploy_stalled(&format!("wake-{what}-{c}"), c, stalls, StallAt::AfterWake);
            assert_eq!(d.code, 0, "{c}, {what}: {}\n{}", d.stderr, d.log);
            let report = d.report.as_ref().unwrap();
            assert_eq!(report.rig.timing.missed_deadlines, dropped, "{c}, {what}");
            let step = common::largest_full_step(&report.run.trace);
            eprintln!("{c}: {what} after-wake stalls, largest step {step:.2} N·m, clean {base:.2}");
            assert!(
                step <= 30.0 + 1e-9,
                "{c}, {what}: {step:.1} N·m over the rate limit"
            );
            assert!(
                step <= bound,
                "{c}, {what}: a torque step of {step:.1} N·m against {base:.1} N·m clean"
            );
        }
    }
}

/// The polls of every 7th period held up 2 ms on their way to the rig
/// (two thirds of the reply window: a busy switch), from 0.5 s on: the rig samples that much later
/// in the period, its timestamp says so, and the host refers the
/// measurement back to the period's instant (docs/rig-protocol.md, the
/// host's period, step 3). The deploy completes and TSC-LADRC's largest
/// torque step stays within 1.5× its clean deploy's (measured 13.66
/// against 13.68 N·m). Taken as on time, as before (only a re-sent poll's
/// answer was referred back), the 2 ms of motion kicked the observer: a
/// largest step of 30.0 N·m, the rate limit.
#[test]
fn a_poll_held_up_on_the_way_is_referred_back_to_its_period() {
    use exo_testbed::wire::protocol::FLAG_REQUEST;
    let _shared = lockstep_only();
    let clean = deploy("held-poll-clean", &[]);
    assert_eq!(clean.code, 0, "{}", clean.stderr);
    let base = common::largest_full_step(&clean.report.as_ref().unwrap().run.trace);
    // Every poll of every 7th period (its retries too: a retry's answer
    // is referred back by the retry's own delay), each 2 ms.
    let d = deploy_through(
        "held-poll",
        Box::new(move |now, bytes| match decode(bytes) {
            Ok(Datagram::Command(_, c))
                if c.flags & FLAG_REQUEST != 0
                    && now > 0.5
                    && ((now / H) as u64).is_multiple_of(7) =>
            {
                vec![0.002]
            }
            _ => vec![0.0],
        }),
    );
    assert_eq!(d.code, 0, "{}\n{}", d.stderr, d.log);
    let report = d.report.as_ref().unwrap();
    assert_eq!(
        report.rig.link.missed_samples, 0,
        "2 ms is inside the window"
    );
    let step = common::largest_full_step(&report.run.trace);
    eprintln!("every 7th period's polls held 2 ms: largest step {step:.2} N·m, clean {base:.2}");
    assert!(
        step <= 1.5 * base,
        "a torque step of {step:.1} N·m against {base:.1} N·m clean"
    );
}

/// A host written by hand against an [`exo_testbed::rig::Emulator`] on
/// virtual time: every datagram handed to the rig at the instant (s) and
/// with the host timestamp (µs) the test chooses, a network's delay being
/// the difference. Deterministic: no thread, no wall time.
struct HandHost {
    emu: exo_testbed::rig::Emulator,
    rig: UdpSocket,
    host: UdpSocket,
    auth: SessionAuth,
    seq: u32,
    log: crate::harness::SharedLog,
}

impl HandHost {
    /// `rig-loopback.toml`'s emulated rig (watchdog 5 periods, 50 ms),
    /// granting at most `max_watchdog` s; a session opened by a hello
    /// stamped 0 handed over at virtual time 0.
    fn open(max_watchdog: f64) -> Self {
        Self::open_with(max_watchdog, [0x17; 16], |_, _, _| {})
    }

    /// [`HandHost::open`] with the host's nonce `nonce`, and `around`
    /// called with the emulator, its socket and a time before the hello
    /// (at −1 ms) and after it (at +1 ms): other senders' datagrams.
    fn open_with(
        max_watchdog: f64,
        nonce: [u8; 16],
        around: impl Fn(&mut exo_testbed::rig::Emulator, &UdpSocket, f64),
    ) -> Self {
        use exo_testbed::rig::emulator::rig_side;
        use exo_testbed::rig::{Emulator, EmulatorConfig};
        use exo_testbed::scenario::Scenario;
        let sc = rig_side(Scenario::from_file(&repo("scenarios/rig-loopback.toml")).unwrap());
        let plant = exo_testbed::setup::build_plant(&sc, &common::model(), &common::reference(&sc))
            .unwrap();
        let log = crate::harness::SharedLog::default();
        let mut emu = Emulator::new(
            plant,
            EmulatorConfig {
                period: sc.time.sample_time,
                physics_dt: sc.plant.physics_dt,
                spec: sc.rig.clone(),
                faults: vec![],
                duration: None,
                idle: exo_testbed::rig::emulator::SESSION_IDLE,
                seed: 1,
                key: test_key(),
                max_watchdog,
            },
            Box::new(log.clone()),
        );
        emu.start();
        let rig = UdpSocket::bind("127.0.0.1:0").unwrap();
        let host = UdpSocket::bind("127.0.0.1:0").unwrap();
        host.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut buf = [0u8; MAX_LEN];
        let n = exo_testbed::wire::protocol::encode_hello(
            &mut buf,
            1,
            0,
            &SessionAuth::hello(test_key(), nonce),
        );
        around(&mut emu, &rig, -1e-3);
        emu.datagram(&rig, 0.0, &buf[..n], host.local_addr().unwrap());
        around(&mut emu, &rig, 1e-3);
        let mut rx = [0u8; 256];
        let (m, _) = host.recv_from(&mut rx).unwrap();
        let Ok(Datagram::HelloAck(_, ack)) = decode(&rx[..m]) else {
            panic!("no answer to the hello")
        };
        Self {
            emu,
            rig,
            host,
            auth: SessionAuth::new(test_key(), nonce, ack.rig_nonce),
            seq: 1,
            log,
        }
    }

    /// An enabling poll of `tau` N·m asking for a `watchdog_us` watchdog,
    /// stamped `sent` s on the host's clock, handed to the rig at `at` s;
    /// the rig's time brought to `at` first. The reply's status, if any.
    fn poll(&mut self, sent: f64, at: f64, tau: f32, watchdog_us: u32) -> Option<u16> {
        use exo_testbed::wire::protocol::{encode_command, CommandMsg, FLAG_ENABLE, FLAG_REQUEST};
        self.seq += 1;
        let c = CommandMsg {
            tick: self.seq,
            flags: FLAG_ENABLE | FLAG_REQUEST,
            value: [tau, 0.0],
            watchdog_us,
            damping: [0.0; 2],
        };
        let mut buf = [0u8; MAX_LEN];
        let n = encode_command(&mut buf, self.seq, (sent * 1e6) as u64, &c, &self.auth);
        let from = self.host.local_addr().unwrap();
        self.emu.idle(&self.rig, at);
        self.emu.datagram(&self.rig, at, &buf[..n], from);
        self.host.set_nonblocking(true).unwrap();
        let mut rx = [0u8; 256];
        let got = self.host.recv_from(&mut rx).ok();
        self.host.set_nonblocking(false).unwrap();
        got.and_then(|(m, _)| match decode(&rx[..m]) {
            Ok(Datagram::Measurement(_, msg)) => Some(msg.status),
            _ => None,
        })
    }

    /// Lets the rig's time run to `t` s in silence.
    fn idle(&mut self, t: f64) {
        self.emu.idle(&self.rig, t);
    }

    /// When the rig's watchdog tripped (the session's clock, s), if it did.
    fn tripped(&self) -> Option<f64> {
        self.log.text().lines().find_map(|l| {
            l.contains("rig watchdog: no valid command")
                .then(|| {
                    l.trim_start_matches("t=")
                        .split(" s")
                        .next()?
                        .trim()
                        .parse()
                        .ok()
                })
                .flatten()
        })
    }
}

/// A host that asks for the longest watchdog the protocol can carry
/// (0xFFFFFFFF µs, 71 min) with one enabling poll, then falls silent: the
/// rig holds the watchdog to its maximum (the emulator's 0.5 s, or what
/// `--max-watchdog` says) and trips within it, saying why. Before, it held
/// 5 N·m until its `--duration` ran out.
#[test]
fn the_rig_holds_a_hosts_watchdog_to_its_own_maximum() {
    let _shared = lockstep_only();
    for max in [0.5, 0.2] {
        let mut host = HandHost::open(max);
        let status = host.poll(0.01, 0.01, 5.0, u32::MAX).expect("a reply");
        assert_ne!(status & STATUS_DRIVES_ENABLED, 0, "{status:#x}");
        host.idle(3.0);
        let trip = host.tripped().expect("the watchdog tripped");
        assert!(
            (trip - max).abs() < 2e-3,
            "tripped {trip} s after the poll's arrival at the session's start, max {max}\n{}",
            host.log.text()
        );
        assert!(
            host.log.text().contains("held to the rig's maximum"),
            "{}",
            host.log.text()
        );
    }
}

/// Only fresh commands are obeyed: with the clocks' offset fixed at the
/// hello, an enabling poll that spent 30 ms on the way (under the 50 ms
/// watchdog) is obeyed, one held back 70 ms or 300 ms is dropped as
/// stale, and the watchdog runs from when the last fresh one was sent, so
/// the drives go off 50 ms after it left the host, however many stale
/// ones arrive after. Before, the rig obeyed any command later in
/// sequence than the last, however old: a man in the middle releasing
/// them one every 35 ms kept the drives on 329 ms past the host's stop.
#[test]
fn a_command_older_than_the_watchdog_is_dropped_as_stale() {
    use exo_testbed::wire::protocol::STATUS_RIG_WATCHDOG;
    let _shared = lockstep_only();
    let mut host = HandHost::open(0.5);
    // In time: sent at 10 ms, 20 ms; arrives 0 and 30 ms later.
    assert!(host.poll(0.010, 0.010, 5.0, 50_000).is_some());
    assert!(host.poll(0.020, 0.050, 5.0, 50_000).is_some());
    // Held back: sent at 30, 40 ms; arriving 70 and 300 ms later.
    assert_eq!(
        host.poll(0.030, 0.100, 5.0, 50_000),
        None,
        "a stale poll answered"
    );
    assert_eq!(
        host.poll(0.040, 0.340, 5.0, 50_000),
        None,
        "a stale poll answered"
    );
    let trip = host.tripped().expect("the watchdog tripped");
    assert!(
        (trip - (0.020 + 0.050 - 0.010)).abs() < 2e-3,
        "tripped at {trip} s of session time, the last fresh command sent at 20 ms\n{}",
        host.log.text()
    );
    // A fresh one after the trip is answered, with the watchdog's bit.
    let status = host
        .poll(0.400, 0.400, 5.0, 50_000)
        .expect("a fresh poll answered");
    assert_ne!(status & STATUS_RIG_WATCHDOG, 0, "{status:#x}");
    assert_eq!(status & STATUS_DRIVES_ENABLED, 0, "{status:#x}");
    let report = host.emu.finish("done".into());
    assert_eq!(report.rejected.get(Reject::Stale), 2);
}

/// The man in the middle of issue 42, in lock-step: from 2.0 s of virtual
/// time on he withholds the host's datagrams, drops the disabling ones and
/// releases the enabling ones one every 35 ms. The host stops (link lost);
/// the rig drops what he releases as stale (each older than its 50 ms
/// watchdog, on the clocks' offset from the hello) and its watchdog trips
/// 50 ms after the last command that left the host before 2.0 s, however
/// long he goes on. Before, the drives stayed on until 2.343 s.
#[test]
fn a_delaying_man_in_the_middle_cannot_keep_the_drives_on() {
    use exo_testbed::wire::protocol::FLAG_ENABLE;
    let _shared = lockstep_only();
    let released = std::rc::Rc::new(std::cell::Cell::new(0u32));
    let count = released.clone();
    let d = deploy_through(
        "rig-mitm",
        Box::new(move |now, bytes| {
            if now < 2.0 {
                return vec![0.0];
            }
            match decode(bytes) {
                Ok(Datagram::Command(_, c)) if c.flags & FLAG_ENABLE != 0 => {
                    count.set(count.get() + 1);
                    vec![2.0 + 0.035 * count.get() as f64 - now]
                }
                _ => vec![],
            }
        }),
    );
    let released = released.get();
    assert_ne!(d.code, 0, "the host went on: {}", d.stderr);
    let trip = d
        .log
        .lines()
        .find(|l| l.contains("rig watchdog: no valid command"))
        .unwrap_or_else(|| panic!("the rig's watchdog never tripped:\n{}", d.log));
    let session_t: f64 = trip
        .trim_start_matches("t=")
        .split(" s")
        .next()
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    // The rig stamps its measurements with session time: the host's
    // last reply is when the man in the middle began.
    let tr = &d.report.as_ref().expect("a report").run.trace;
    let began = *tr.t_backend.last().unwrap();
    assert_eq!(d.summary["runs"][0]["stop"]["reason"], "link-lost");
    assert!(
        session_t >= began && session_t <= began + 0.05 + 0.01 + 1e-9,
        "the rig's watchdog tripped at {session_t} s, its last reply to the host at {began} s:\n{}",
        d.log
    );
    let rejected: u64 = d
        .log
        .split("rejected ")
        .nth(1)
        .and_then(|r| r.split(',').next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!(
        released > 0 && rejected >= 1,
        "{released} released, {rejected} rejected"
    );
}

/// A stop asked for before the drives are on keeps them off: SIGINT 0.1 s
/// into a session whose drives take 300 ms to enable (the host polling
/// with ENABLE), or at its very start (before the checks are done), ends
/// the deploy with the operator's stop, reason `operator`, the drives
/// never enabled on the rig, no sample run. Before, the drives came on at 0.30 s and a 2.27 s
/// "controlled stop" at zero torque let the knee sag to −1.27 rad.
#[test]
fn a_stop_before_the_drives_are_on_keeps_them_off() {
    use exo_testbed::runtime::Signal;
    let _shared = lockstep_only();
    for (name, at, faults) in [
        ("rig-stop-enabling", 0.1, &["enable-delay=300"][..]),
        ("rig-stop-at-start", 0.0, &[][..]),
    ] {
        let d = deploy_raising(name, faults, at, Signal::Int);
        assert_eq!(d.code, 130, "{name}: {}\n{}", d.stderr, d.log);
        let stop = &d.summary["runs"][0]["stop"];
        assert_eq!(stop["reason"], "operator", "{name}: {stop}");
        assert!(
            stop["message"].as_str().unwrap().contains("never went on"),
            "{name}: {stop}"
        );
        assert!(
            !d.log.contains("drives on"),
            "{name}: the rig enabled its drives:\n{}",
            d.log
        );
        assert_eq!(d.summary["runs"][0]["samples"], 0, "{name}: no sample ran");
        if at == 0.0 {
            assert!(
                commands(&d)
                    .iter()
                    .all(|(flags, _)| flags & exo_testbed::wire::protocol::FLAG_ENABLE == 0),
                "{name}: an enabling command was sent"
            );
        }
    }
}

/// A network that duplicates every hello (and every datagram of the first
/// second): the rig answers the same hello the same way, so the session
/// opens and the deploy runs through. Before, the two answers carried two
/// rig nonces, the host kept the first, every command then failed the
/// MAC, and deploy exited 2 ("answered none of N hellos with this key").
#[test]
fn a_duplicated_hello_opens_the_session() {
    let _shared = lockstep_only();
    let d = deploy_through(
        "rig-dup-hello",
        Box::new(|now, bytes| match decode(bytes) {
            Ok(Datagram::Hello(..)) => vec![0.0, 0.0],
            _ if now < 1.0 => vec![0.0, 0.0],
            _ => vec![0.0],
        }),
    );
    assert_eq!(d.code, 0, "{}\n{}", d.stderr, d.log);
    assert_eq!(d.summary["runs"][0]["complete"], true);
}

/// A hello captured from an earlier session, replayed from 4 other ports
/// 250 times each around the host's own hello: every replay is refused
/// (its nonce was used, or is offered to another address) and counted as
/// a flood, not as a wrong key, and the host's first command opens its
/// session. Before, the replays pushed the host's offer out: 3 of 3
/// deploys refused, the rig logging only "bad MAC".
#[test]
fn a_flood_of_replayed_hellos_does_not_keep_a_host_out() {
    let _shared = lockstep_only();
    // The earlier session: its hello as captured on the wire.
    let nonce = [0x17; 16];
    let mut captured = [0u8; MAX_LEN];
    let n = exo_testbed::wire::protocol::encode_hello(
        &mut captured,
        1,
        0,
        &SessionAuth::hello(test_key(), nonce),
    );
    let captured = &captured[..n];
    let mut earlier = HandHost::open(0.5);
    assert!(
        earlier.poll(0.01, 0.01, 0.0, 0).is_some(),
        "the earlier session opened"
    );
    // A new rig; the attacker replays the captured hello from 4 ports
    // before, between and after the host's hello.
    let mut host = HandHost::open_with(0.5, [0x29; 16], |emu, rig, t| {
        let ports: Vec<UdpSocket> = (0..4)
            .map(|_| UdpSocket::bind("127.0.0.1:0").unwrap())
            .collect();
        for k in 0..250 {
            for p in &ports {
                emu.datagram(rig, t + k as f64 * 1e-5, captured, p.local_addr().unwrap());
            }
        }
    });
    assert!(
        host.poll(0.01, 0.01, 0.0, 0).is_some(),
        "the host's session did not open"
    );
    let report = host.emu.finish("done".into());
    assert!(report.hellos_refused >= 999, "{report}");
    assert!(
        host.log.text().contains("a flood of captured hellos"),
        "{}",
        host.log.text()
    );
    assert_eq!(report.rejected.get(Reject::BadMac), 0, "{report}");
}

/// A late sample's observer step (eq. 15 discretised for the interval
/// that passed: a 5×5 matrix exponential) and a lost one's prediction
/// over it allocate nothing: they run on the control thread.
#[test]
fn the_observers_late_sample_step_allocates_nothing() {
    use exo_testbed::control::Discretisation;
    use exo_testbed::control::Leso;
    for d in [Discretisation::Zoh, Discretisation::Euler] {
        let mut l = Leso::new(60.0, 5.0, 0.01, d);
        l.update(0.0, 0.01);
        let before = ALLOCATIONS.with(|c| c.get());
        l.update_over(0.0137, 0.5, 0.01);
        l.predict_over(0.0237, 0.5);
        let after = ALLOCATIONS.with(|c| c.get());
        assert_eq!(after - before, 0, "{d:?}");
    }
}

/// Issue 42 on the rig: a 40 N·m knee spasm for 1 s against
/// `rig-loopback.toml` (the emulator's plant has the patient), every
/// registered controller: the interaction stop holds the leg, the
/// emulated drives damping it at their physics step (protocol version 3's
/// command carries the damping), then brings it to rest; stop category 1.
#[test]
fn a_spasm_on_the_rig_is_held_by_damping_drives_then_stopped() {
    let dir = tmp("rig-spasm");
    let sc = short_scenario(
        &dir,
        "spasm.toml",
        "[patient]\npreset = \"mas-2\"\n[patient.spasm]\nat = 0.3\nduration = 1.0\ntorque = [0.0, -40.0]\n[safety]\ninteraction_limit = [25.0, 12.0]\n",
    );
    // Every registered tracking controller, as docs/patients.md says.
    for controller in exo_testbed::control::Registry::shipped().tracking() {
        let controller = controller.name();
        let d = deploy_controller(
            &format!("rig-spasm-{controller}"),
            &sc,
            &sc,
            &[],
            controller,
            false,
        );
        let stop = &d.summary["runs"][0]["stop"];
        assert_eq!(
            stop["reason"], "interaction",
            "{controller}: {stop}\n{}",
            d.log
        );
        let held = stop["held"].as_f64().unwrap_or(0.0);
        assert!(held >= exo_testbed::runtime::QUIET, "{controller}: {stop}");
        assert!(
            d.log
                .contains("host command: drives damping 38.7/38.7 N·m·s/rad (a hold)"),
            "{controller}: {}",
            d.log
        );
        assert_drives_off_once(&d.log);
    }
}
