//! The `testbed` binary as a user runs it.

use crate::common;
use crate::common::testbed;

use std::path::Path;
use std::process::Output;

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// Exit code 2, one line on stderr, naming `needle`, no panic.
fn assert_bad_input(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(
        err.trim().lines().count(),
        1,
        "one-line cause expected: {err}"
    );
    assert!(err.contains(needle), "expected `{needle}` in: {err}");
}

const URDF: &str = include_str!("../../urdf/exo.urdf");

/// What the default run prints and writes, checked on the one run of it
/// the suite makes (`rapier::the_main_command_runs_the_full_testbed_on_rapier`,
/// the user's main command, `--controller all --out DIR`): the table's
/// rows, summary.json, the CSVs and the tracking plots in `dir`.
pub fn default_run_prints_a_table_and_writes_the_documented_outputs(
    dir: &std::path::Path,
    stdout: &str,
) {
    for c in ["tsc-ladrc", "tsc", "pid"] {
        assert!(
            stdout.lines().any(|l| l.starts_with(&format!("{c} "))),
            "row for {c}: {stdout}"
        );
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["scenario"], "default");
    assert_eq!(summary["plant"], "rapier");
    assert_eq!(summary["load"], "III");
    let runs = summary["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 3);
    for r in runs {
        for j in ["hip", "knee"] {
            for k in ["rmse", "max_abs_error", "max_abs_error_settled"] {
                assert!(r["joints"][j][k].as_f64().unwrap() > 0.0, "{r}");
            }
        }
        assert!(r["energy"].as_f64().unwrap() > 0.0);
        let name = r["controller"].as_str().unwrap();
        let png = std::fs::read(dir.join(format!("tracking-{name}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG"), "tracking-{name}.png is a PNG");
        let csv = std::fs::read_to_string(dir.join(format!("run-{name}.csv"))).unwrap();
        let mut lines = csv.lines();
        assert_eq!(
            lines.next().unwrap(),
            "t,theta_r_hip,theta_r_knee,theta_hip,theta_knee,e_hip,e_knee,tau_hip,tau_knee,dhat_hip,dhat_knee,tau_hr_hip,tau_hr_knee,foot_fz,torque_scale,t_backend,tau_patient_hip,tau_patient_knee,omega_o_hip,omega_o_knee,fresh,stop"
        );
        // 0.5 s torque ramp + 1.12 s move + 30 s at 0.01 s + 1.18 s move +
        // 0.5 s ramp: each move lengthened to keep the knee, flexed to lift
        // the foot over the deck, under half its speed limit; metrics over
        // the 30 s.
        assert_eq!(lines.count(), 3330);
        assert_eq!(r["samples"], 3330, "{r}");
        assert_eq!(r["trajectory_samples"], 3000, "{r}");
        assert_eq!(r["complete"], true, "{r}");
        assert!(r["stop"].is_null(), "{r}");
    }
    assert_eq!(runs[0]["controller"], "tsc-ladrc");
    // The table's numbers are the summary's.
    let rmse = runs[0]["joints"]["hip"]["rmse"].as_f64().unwrap();
    assert!(stdout.contains(&format!("{rmse:.5}")), "{stdout}");
}

/// The column list of `DIR/run-<controller>.csv` in docs/outputs.md is the
/// header the code writes.
#[test]
fn docs_outputs_lists_the_run_csv_columns() {
    let page = std::fs::read_to_string(common::repo("docs/outputs.md")).unwrap();
    let listed: String = page
        .split("`DIR/run-<controller>.csv` — one row per control sample")
        .nth(1)
        .and_then(|s| s.split('`').nth(1))
        .expect("docs/outputs.md lists the CSV columns")
        .split_whitespace()
        .collect();
    let sc = common::scenario("paper-sim-load-I");
    let run = &common::run(&sc, &[exo_testbed::scenario::ControllerName::TSC])[0];
    let csv = exo_testbed::summary::csv(run);
    assert_eq!(listed, csv.lines().next().unwrap());
}

#[test]
fn cli_flags_override_the_scenario() {
    let dir = common::tmp("override");
    let sc = write(
        &dir,
        "s.toml",
        "name = \"mine\"\ncontrollers = [\"pid\"]\n[disturbance]\nload = \"III\"\n",
    );
    let out_dir = dir.join("out");
    let out = testbed(&[
        "run",
        "--scenario",
        &sc,
        "--load",
        "I",
        "--controller",
        "tsc",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    common::ok(&out);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["scenario"], "mine");
    assert_eq!(s["load"], "I");
    assert_eq!(s["runs"][0]["controller"], "tsc");
    assert_eq!(s["runs"].as_array().unwrap().len(), 1);
}

/// The flags of each subcommand as the "Usage" section of docs/cli.md
/// writes them, one `testbed X` per code block: (subcommand, flags).
fn docs_cli_commands() -> Vec<(String, Vec<String>)> {
    let page = std::fs::read_to_string(common::repo("docs/cli.md")).unwrap();
    let start = page
        .find("\n## Usage\n")
        .expect("docs/cli.md has a Usage section");
    let section = &page[start + 1..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |e| e + 3)];
    let mut out: Vec<(String, Vec<String>)> = vec![];
    for block in section.split("```").skip(1).step_by(2) {
        let Some(rest) = block.trim().strip_prefix("testbed ") else {
            continue;
        };
        // `testbed study experiment ...`: a nested subcommand is a second
        // lowercase word.
        let mut words = rest.split_whitespace();
        let mut sub = words.next().unwrap().to_string();
        if let Some(w) = words
            .next()
            .filter(|w| w.chars().all(|c| c.is_ascii_lowercase()))
        {
            sub = format!("{sub} {w}");
        }
        let mut flags: Vec<String> = rest
            .split(|c: char| !(c.is_ascii_alphanumeric() || c == '-'))
            .filter(|w| w.starts_with("--") && w.len() > 2)
            .map(str::to_string)
            .collect();
        flags.sort();
        flags.dedup();
        out.push((sub, flags));
    }
    out
}

/// Every subcommand that `testbed --help` lists has a `--help`, and its flags
/// are exactly the ones docs/cli.md documents for it.
#[test]
fn help_on_every_subcommand_matches_docs_cli() {
    let top = testbed(&["--help"]);
    assert!(top.status.success());
    let top = String::from_utf8_lossy(&top.stdout).into_owned();
    let listed: Vec<String> = top
        .split("Commands:")
        .nth(1)
        .expect("--help lists the commands")
        .lines()
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|c| c != "help")
        .collect();
    let documented = docs_cli_commands();
    let mut names: Vec<&str> = documented
        .iter()
        .map(|(s, _)| s.split(' ').next().unwrap())
        .collect();
    names.sort();
    names.dedup();
    let mut listed_sorted: Vec<&str> = listed.iter().map(String::as_str).collect();
    listed_sorted.sort();
    assert_eq!(listed_sorted, names, "subcommands: --help vs docs/cli.md");
    for (sub, flags) in &documented {
        let mut args: Vec<&str> = sub.split(' ').collect();
        args.push("--help");
        let out = testbed(&args);
        assert!(out.status.success(), "{sub} --help");
        let help = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(help.contains("Usage"), "{sub} --help");
        let mut shown: Vec<String> = help
            .split(|c: char| !(c.is_ascii_alphanumeric() || c == '-'))
            .filter(|w| w.starts_with("--") && w.len() > 2 && *w != "--help" && *w != "--version")
            .map(str::to_string)
            .collect();
        shown.sort();
        shown.dedup();
        assert_eq!(&shown, flags, "{sub}: flags in --help vs docs/cli.md");
    }
}

#[test]
fn scenario_with_an_unknown_key() {
    let dir = common::tmp("unknown-key");
    let sc = write(
        &dir,
        "s.toml",
        "[controller.tsc-ladrc]\nomega_o = [60.0, 60.0]\nomega_0 = 3\n",
    );
    let out = testbed(&["run", "--scenario", &sc]);
    assert_bad_input(&out, "s.toml:3");
    assert_bad_input(&out, "controller.tsc-ladrc.omega_0");
}

#[test]
fn scenario_with_a_bad_value_names_the_field() {
    let dir = common::tmp("bad-value");
    let sc = write(&dir, "s.toml", "[plant]\nphysics_dt = 0.003\n");
    assert_bad_input(&testbed(&["run", "--scenario", &sc]), "plant.physics_dt");
    assert_bad_input(
        &testbed(&[
            "run",
            "--scenario",
            &dir.join("none.toml").display().to_string(),
        ]),
        "none.toml",
    );
}

#[test]
fn mot_missing_the_named_column() {
    let dir = common::tmp("mot-column");
    let mot = URDF_FREE_MOT.replace("knee_angle_r", "knee_angle_x");
    let p = write(&dir, "g.mot", &mot);
    assert_bad_input(&testbed(&["run", "--reference", &p]), "knee_angle_r");
}

#[test]
fn mot_with_a_non_numeric_cell() {
    let dir = common::tmp("mot-cell");
    let mot = URDF_FREE_MOT.replacen("24.45", "24,45x", 1);
    let p = write(&dir, "g.mot", &mot);
    let out = testbed(&["run", "--reference", &p]);
    assert_bad_input(&out, "g.mot:9");
    assert_bad_input(&out, "24,45x");
}

const URDF_FREE_MOT: &str = include_str!("../../data/normal_gait.mot");

fn bad_urdf(name: &str, text: &str, needle: &str) {
    let dir = common::tmp(name);
    let p = write(&dir, "exo.urdf", text);
    assert_bad_input(&testbed(&["run", "--urdf", &p]), needle);
}

#[test]
fn urdf_missing_the_knee_joint() {
    let start = URDF.find("<joint name=\"knee\"").unwrap();
    let end = start + URDF[start..].find("</joint>").unwrap() + "</joint>".len();
    let text = format!("{}{}", &URDF[..start], &URDF[end..]);
    bad_urdf("no-knee", &text, "joint \"knee\": is missing");
}

#[test]
fn urdf_other_defects() {
    let dir = common::tmp("missing-urdf");
    assert_bad_input(
        &testbed(&[
            "run",
            "--urdf",
            &dir.join("nope.urdf").display().to_string(),
        ]),
        "nope.urdf",
    );
    bad_urdf(
        "malformed",
        &URDF.replace("</robot>", ""),
        "not a valid URDF",
    );
    bad_urdf(
        "knee-fixed",
        &URDF.replace(
            "<joint name=\"knee\" type=\"revolute\">",
            "<joint name=\"knee\" type=\"fixed\">",
        ),
        "must be revolute, found fixed",
    );
    bad_urdf(
        "zero-mass",
        &URDF.replace("<mass value=\"3.192\"/>", "<mass value=\"0\"/>"),
        "link \"shank\" <mass>",
    );
    bad_urdf(
        "neg-mass",
        &URDF.replace("<mass value=\"2.582\"/>", "<mass value=\"-1\"/>"),
        "link \"thigh\" <mass>",
    );
    bad_urdf(
        "nan-inertia",
        &URDF.replace("iyy=\"0.050\"", "iyy=\"NaN\""),
        "<inertia iyy>",
    );
    let two_roots = URDF.replace("</robot>", "<link name=\"stray\"/></robot>");
    bad_urdf("two-roots", &two_roots, "2 root links");
    let cycle = URDF.replace(
        "</robot>",
        "<link name=\"a\"/><link name=\"b\"/>\
         <joint name=\"ab\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint>\
         <joint name=\"ba\" type=\"fixed\"><parent link=\"b\"/><child link=\"a\"/></joint></robot>",
    );
    bad_urdf("cycle", &cycle, "cycle");
}

/// A run that stops early exits 1 naming why, and keeps what it recorded:
/// summary.json says `complete: false` with the stop, the CSV ends at the
/// stop's sample (its `stop` column 1). Two ways: the monitor stops a TSC
/// with a gain far past what a 100 Hz loop can hold; with the monitor off,
/// the same run diverges.
#[test]
fn a_run_that_stops_exits_1_and_keeps_its_data() {
    let dir = common::tmp("diverge");
    for (name, kp, safety, reason, needle) in [
        ("monitor", 1e6, "", "safety", "safety stop at t ="),
        (
            "off",
            1e6,
            "[safety]\nenabled = false\n",
            "diverged",
            "diverged",
        ),
        // Unstable slowly enough to stop 0.3 s into the trajectory.
        ("mid", 9e3, "", "safety", "safety stop at t ="),
    ] {
        let sc = write(
            &dir,
            &format!("{name}.toml"),
            &format!("controllers = [\"tsc\"]\n[controller.tsc]\nkp = [{kp}, {kp}]\n{safety}"),
        );
        let out_dir = dir.join(format!("out-{name}"));
        let out = testbed(&["run", "--scenario", &sc, "--out", out_dir.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {err}");
        assert!(
            err.contains("tsc: stopped") && err.contains(needle),
            "{name}: {err}"
        );
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
                .unwrap();
        let run = &summary["runs"][0];
        assert_eq!(run["complete"], false, "{run}");
        assert_eq!(run["stop"]["reason"], reason, "{run}");
        // No figure of a stopped run reads as a good run's: all null, and
        // what ran is under `partial`, with the share of the trajectory.
        for k in [
            "joints",
            "energy",
            "max_foot_normal_force",
            "contact_fraction",
            "max_abs_interaction_torque",
        ] {
            assert!(run[k].is_null(), "{name}: {k} of a stopped run: {run}");
        }
        let ran = run["trajectory_samples"].as_u64().unwrap();
        let partial = &run["partial"];
        assert_eq!(ran > 0, name != "monitor", "{name}: {run}");
        if ran == 0 {
            assert!(partial.is_null(), "{run}");
        } else {
            let c = partial["coverage"].as_f64().unwrap();
            assert!(c > 0.0 && c < 1.0, "{run}");
            assert!(
                partial["joints"]["hip"]["rmse"].as_f64().unwrap() > 0.0,
                "{run}"
            );
        }
        let stdout = String::from_utf8_lossy(&out.stdout);
        let row = stdout.lines().find(|l| l.starts_with("tsc ")).unwrap();
        assert!(
            row.contains("stopped") && !row.contains("0.0"),
            "{name}: {row}"
        );
        let samples = run["samples"].as_u64().unwrap();
        assert!(samples > 0 && samples < 3200, "{run}");
        let csv = std::fs::read_to_string(out_dir.join("run-tsc.csv")).unwrap();
        let rows: Vec<&str> = csv.lines().skip(1).collect();
        assert_eq!(rows.len() as u64, samples);
        assert!(
            rows.last().unwrap().ends_with(",1"),
            "{name}: the last row marks the stop"
        );
        assert!(rows[..rows.len() - 1].iter().all(|r| r.ends_with(",0")));
    }
}

#[test]
fn every_shipped_scenario_loads_and_fits_its_plant() {
    let mut n = 0;
    for entry in std::fs::read_dir(common::repo("scenarios")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let sc =
                exo_testbed::scenario::Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
            sc.check_plant().unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 9, "{n} scenarios");
}

#[test]
fn human_or_contact_on_the_analytic_plant() {
    // An explicit --plant analytic says what it leaves out and runs.
    let out = testbed(&["run", "--plant", "analytic", "--controller", "tsc-ladrc"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr)
        .contains("leaves out the scenario's [human] and [contact]"));
    assert!(String::from_utf8_lossy(&out.stdout).contains("plant analytic"));
    // A scenario file asking for both is an error.
    let dir = common::tmp("analytic-contact");
    let sc = write(&dir, "s.toml", "[contact]\nenabled = true\n");
    assert_bad_input(&testbed(&["run", "--scenario", &sc]), "contact.enabled");
}

#[test]
fn urdf_missing_the_hip_joint() {
    let start = URDF.find("<joint name=\"hip\"").unwrap();
    let end = start + URDF[start..].find("</joint>").unwrap() + "</joint>".len();
    let text = format!("{}{}", &URDF[..start], &URDF[end..]);
    bad_urdf("no-hip", &text, "joint \"hip\": is missing");
}

/// Malformed scenarios, one defect each, as a user writes them: exit 2 and
/// one line naming the file and the field, before anything runs.
#[test]
fn malformed_scenarios_are_refused_naming_the_field() {
    let cases: &[(&str, &str, &str)] = &[
        // Per-joint arrays of the wrong length (serde would drop the extra).
        (
            "omega3",
            "[controller.tsc-ladrc]\nomega_o = [60, 60, 60]\n",
            "s.toml:2: field `controller.tsc-ladrc.omega_o`: has 3 values, expected 2",
        ),
        (
            "kp1",
            "[controller.tsc]\nkp = [950]\n",
            "field `controller.tsc.kp`",
        ),
        (
            "b0-3",
            "[controller.tsc-ladrc]\nb0 = [5, 5, 5]\n",
            "field `controller.tsc-ladrc.b0`",
        ),
        (
            "mass3",
            "[plant]\nmass_scale = [1.2, 1.2, 1.2]\n",
            "field `plant.mass_scale`",
        ),
        (
            "viscous3",
            "[plant.friction]\nviscous = [0.1, 0.1, 0.1]\n",
            "field `plant.friction.viscous`",
        ),
        (
            "amp3",
            "[disturbance.interaction]\namplitude = [2, 2, 2]\nfrequency_hz = 0.1\n",
            "field `disturbance.interaction.amplitude`",
        ),
        (
            "theta3",
            "[initial_state]\ntheta = [0.1, -0.2, 0.0]\n",
            "field `initial_state.theta`",
        ),
        (
            "noise1",
            "[sensors]\nnoise_std = [0.001]\n",
            "field `sensors.noise_std`",
        ),
        (
            "pid-limit3",
            "[controller.pid]\nintegral_limit = [0.2, 0.2, 0.2]\n",
            "field `controller.pid.integral_limit`",
        ),
        // Durations against each other and against the run.
        (
            "h-long",
            "[time]\nsample_time = 40.0\n",
            "field `time.sample_time`",
        ),
        (
            "h-half",
            "[time]\nsample_time = 15.0\n",
            "field `time.sample_time`",
        ),
        (
            "settle",
            "[time]\nsettle_window = 30.0\n",
            "field `time.settle_window`",
        ),
        (
            "dt",
            "[plant]\nphysics_dt = 0.02\n",
            "field `plant.physics_dt`",
        ),
        // Non-finite and out-of-range numbers.
        (
            "nan-omega",
            "[controller.tsc-ladrc]\nomega_o = [nan, 60]\n",
            "field `controller.tsc-ladrc.omega_o[0]`",
        ),
        (
            "inf-kp",
            "[controller.pid]\nkp = [inf, 1]\n",
            "field `controller.pid.kp[0]`",
        ),
        (
            "neg-kd",
            "[controller.tsc]\nkd = [110, -1]\n",
            "field `controller.tsc.kd[1]`",
        ),
        (
            "nan-theta",
            "[initial_state]\ntheta = [nan, 0]\n",
            "field `initial_state.theta`",
        ),
        (
            "neg-deck-k",
            "[contact]\ndeck_stiffness = -1.0\n",
            "field `contact.deck_stiffness`",
        ),
        (
            "neg-deck-c",
            "[contact]\ndeck_damping = -1.0\n",
            "field `contact.deck_damping`",
        ),
        (
            "deck-mass",
            "[contact]\ndeck_mass = 0.0\n",
            "field `contact.deck_mass`",
        ),
        (
            "period",
            "[reference]\nperiod = -10\n",
            "field `reference.period`",
        ),
        (
            "cycles",
            "[reference]\ncycles = 0\n",
            "field `reference.cycles`",
        ),
        (
            "inf-freq",
            "[disturbance.interaction]\namplitude = [2, 2]\nfrequency_hz = inf\n",
            "field `disturbance.interaction.frequency_hz`",
        ),
        (
            "iters",
            "[plant]\nsolver_iterations = 0\n",
            "field `plant.solver_iterations`",
        ),
        (
            "height",
            "[human]\nheight_m = 0\n",
            "field `human.height_m`",
        ),
        (
            "duration",
            "[time]\nduration = -3\n",
            "field `time.duration`",
        ),
        (
            "long-duration",
            "[time]\nduration = 31\n",
            "field `time.duration`: 31 s is longer than the reference (30 s)",
        ),
        (
            "reply-window",
            "[rig]\nreply_timeout = 0.9\n",
            "field `rig.reply_timeout`",
        ),
        (
            "priority",
            "[rig]\npriority = 120\n",
            "field `rig.priority`",
        ),
        (
            "torque-constant",
            "[rig.current]\ntorque_constant = [0.0, 0.07]\ngear_ratio = [100, 100]\n",
            "field `rig.current.torque_constant[0]`",
        ),
        (
            "rig-key",
            "[rig]\nwatchdog = 3\n",
            "unknown field `watchdog`",
        ),
    ];
    let dir = common::tmp("malformed-scenarios");
    for (name, text, needle) in cases {
        let out_dir = dir.join(format!("out-{name}"));
        let path = write(&dir, "s.toml", text);
        let out = testbed(&[
            "run",
            "--scenario",
            &path,
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains("s.toml") && err.contains(needle),
            "{name}: expected `{needle}` in: {err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{name}: {err}");
        assert!(!out_dir.exists(), "{name}: nothing may be written");
    }
}

/// Malformed URDFs, one defect each: exit 2 naming the file and the element.
#[test]
fn malformed_urdfs_are_refused_naming_the_element() {
    let knee_origin = r#"<origin xyz="0 0 -0.390" rpy="0 0 0"/>"#;
    let hip_origin = r#"<origin xyz="0 0 0.92" rpy="0 0 0"/>
    <axis"#;
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "nan-origin",
            URDF.replace(knee_origin, r#"<origin xyz="0 0 nan" rpy="0 0 0"/>"#),
            "joint \"knee\" <origin>: z must be finite",
        ),
        (
            "inf-rpy",
            URDF.replace(
                hip_origin,
                r#"<origin xyz="0 0 0.92" rpy="0 inf 0"/>
    <axis"#,
            ),
            "joint \"hip\" <origin>: pitch must be finite",
        ),
        (
            "nan-axis",
            URDF.replacen(r#"<axis xyz="0 -1 0"/>"#, r#"<axis xyz="0 nan 0"/>"#, 1),
            "joint \"hip\" <axis>",
        ),
        (
            "nan-limit",
            URDF.replace(r#"lower="-0.4363""#, r#"lower="nan""#),
            "joint \"ankle\" <limit>",
        ),
        (
            "neg-damping",
            URDF.replace(r#"damping="0.5""#, r#"damping="-0.5""#),
            "joint \"ankle\" <dynamics>",
        ),
        (
            "nan-visual",
            URDF.replacen(
                r#"<origin xyz="0.04 0 -0.05" rpy="0 0 0"/>"#,
                r#"<origin xyz="0.04 nan -0.05" rpy="0 0 0"/>"#,
                1,
            ),
            "link \"foot\" <visual> 0 <origin>",
        ),
        (
            "zero-box",
            URDF.replacen(
                r#"<box size="0.05 0.03 0.39"/>"#,
                r#"<box size="0.05 0 0.39"/>"#,
                1,
            ),
            "link \"thigh\" <visual> 0 <geometry>",
        ),
        (
            "nan-com",
            URDF.replace(
                r#"<origin xyz="0 0 -0.328" rpy="0 0 0"/>"#,
                r#"<origin xyz="0 0 inf" rpy="0 0 0"/>"#,
            ),
            "link \"thigh\" <inertial><origin>",
        ),
    ];
    for (name, text, needle) in &cases {
        assert_ne!(text, URDF, "{name}: the defect was not injected");
        bad_urdf(name, text, needle);
    }
}

/// `deploy` and `rig-emulator` refuse bad input before anything is sent:
/// exit 2, one line naming the flag or the field.
#[test]
fn deploy_and_the_emulator_refuse_bad_input() {
    let dir = common::tmp("deploy-bad-input");
    let unsafe_scenario = write(&dir, "s.toml", "[safety]\nenabled = false\n");
    let fast = write(
        &dir,
        "fast.toml",
        "[time]\nsample_time = 0.0005\n[plant]\nphysics_dt = 0.0005\n",
    );
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["deploy", "--rig", "tcp://127.0.0.1:9870"],
            "--rig tcp://127.0.0.1:9870: the scheme must be udp://",
        ),
        (
            vec!["deploy", "--rig", "udp://127.0.0.1"],
            "--rig udp://127.0.0.1: not an address",
        ),
        (vec!["deploy", "--rig", "udp://127.0.0.1:0"], "port 0"),
        (
            vec![
                "deploy",
                "--rig",
                "udp://127.0.0.1:9870",
                "--controller",
                "all",
            ],
            "[possible values: tsc-ladrc, tsc, pid, tsc-ladrc-aan, tsc-aan-rbf, zero]",
        ),
        (
            vec![
                "deploy",
                "--rig",
                "udp://127.0.0.1:9870",
                "--scenario",
                &unsafe_scenario,
            ],
            "field `safety.enabled`: deploy drives a person's legs",
        ),
        (
            vec![
                "deploy",
                "--rig",
                "udp://127.0.0.1:9870",
                "--scenario",
                &fast,
            ],
            "field `time.sample_time`",
        ),
        (
            vec![
                "rig-emulator",
                "--listen",
                "127.0.0.1:0",
                "--fault",
                "estop@soon",
            ],
            "--fault estop@soon",
        ),
        (
            vec![
                "rig-emulator",
                "--listen",
                "127.0.0.1:0",
                "--fault",
                "angle=ankle:1@2",
            ],
            "the joint must be hip or knee",
        ),
        (
            vec![
                "rig-emulator",
                "--listen",
                "127.0.0.1:0",
                "--fault",
                "loss=150",
            ],
            "the loss must be 0-100 %",
        ),
        (
            vec!["rig-emulator", "--listen", "127.0.0.1:0", "--duration", "0"],
            "invalid value '0' for --duration: must be in (0, 86400] s",
        ),
    ];
    for (args, needle) in cases {
        let out = testbed(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: expected `{needle}` in: {err}"
        );
    }
}

/// The identification loop as docs/validation.md runs it, on simulated logs:
/// `run` → `identify --out` → `validate --params identified.toml
/// --against` (exit 0 on the log of the same plant, 1 on a plant with a
/// 10 % heavier thigh), and the refusals with exit code 2.
#[test]
fn the_identification_loop_and_its_refusals() {
    let dir = common::tmp("cli-identify");
    let d = |p: &str| dir.join(p).display().to_string();
    std::fs::copy(
        common::repo("scenarios/excitation.csv"),
        dir.join("excitation.csv"),
    )
    .unwrap();
    let text = std::fs::read_to_string(common::repo("scenarios/identify-rapier.toml")).unwrap();
    let heavy = text.replace("mass_scale = [1.2, 1.2]", "mass_scale = [1.32, 1.2]");
    assert_ne!(heavy, text);
    let sc = write(&dir, "id.toml", &text);
    let heavy = write(&dir, "heavy.toml", &heavy);
    common::ok(&testbed(&[
        "run",
        "--scenario",
        &sc,
        "--no-record",
        "--out",
        &d("run"),
    ]));
    common::ok(&testbed(&[
        "run",
        "--scenario",
        &heavy,
        "--no-record",
        "--out",
        &d("heavy"),
    ]));
    let log = d("run/run-tsc-ladrc.csv");
    let out = common::ok(&testbed(&["identify", &log, "--out", &d("id")]));
    assert!(out.contains("mx1 ") && out.contains("cond(Y)"), "{out}");
    for f in ["identified.toml", "identify.json", "identify.png"] {
        assert!(dir.join("id").join(f).is_file(), "{f}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("id/identify.json")).unwrap())
            .unwrap();
    assert_eq!(json["base_parameters"].as_array().unwrap().len(), 11);
    // The identify.json keys of docs/validation.md are the file's.
    let page = std::fs::read_to_string(common::repo("docs/validation.md")).unwrap();
    let start = page
        .find("`identify.json` has")
        .expect("docs/validation.md documents identify.json");
    let text = &page[start..start + page[start..].find(".\n").unwrap()];
    let mut documented: std::collections::BTreeSet<&str> =
        text.split('`').skip(3).step_by(2).collect();
    // The key of `at_bound`'s entries: this log holds nothing at 0, so it
    // has none; identify::identified_toml_closes_the_loop_... checks them
    // on a log that does.
    assert!(documented.remove("unconstrained"), "{text}");
    let mut written: std::collections::BTreeSet<String> =
        json.as_object().unwrap().keys().cloned().collect();
    written.extend(
        json["base_parameters"][0]
            .as_object()
            .unwrap()
            .keys()
            .cloned(),
    );
    let written: std::collections::BTreeSet<&str> = written.iter().map(String::as_str).collect();
    assert_eq!(
        documented, written,
        "docs/validation.md's identify.json keys vs the file's"
    );
    let params = d("id/identified.toml");
    let pass = testbed(&[
        "validate",
        "--params",
        &params,
        "--against",
        &log,
        "--scenario",
        &sc,
    ]);
    assert_eq!(
        pass.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&pass.stdout)
    );
    let heavy_log = d("heavy/run-tsc-ladrc.csv");
    let fail = testbed(&[
        "validate",
        "--params",
        &params,
        "--against",
        &heavy_log,
        "--scenario",
        &sc,
    ]);
    let stdout = String::from_utf8_lossy(&fail.stdout);
    assert_eq!(fail.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("FAIL"), "{stdout}");
    // Refusals: a log without a torque column, a log too short, bad flags.
    let no_tau = write(
        &dir,
        "no-tau.csv",
        "t,theta_hip,theta_knee\n0,0,0\n0.01,0,0\n",
    );
    assert_bad_input(&testbed(&["identify", &no_tau]), "no `tau_hip` column");
    let short: String = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .take(150)
        .map(|l| format!("{l}\n"))
        .collect();
    let short = write(&dir, "short.csv", &short);
    assert_bad_input(&testbed(&["identify", &short]), "too short");
    assert_bad_input(
        &testbed(&["identify", &log, "--cutoff", "60"]),
        "not below half",
    );
    assert_bad_input(
        &testbed(&["excite", "--out", &d("x.csv"), "--velocity-fraction", "2"]),
        "--velocity-fraction",
    );
    assert_bad_input(
        &testbed(&["excite", "--out", &d("nope/x.csv")]),
        "does not exist",
    );
    assert_bad_input(
        &testbed(&["validate", "--against", &no_tau, "--scenario", &sc]),
        "tau_hip",
    );
}

/// SIGTERM to a long `testbed run`: the run going on stops at once (its
/// samples kept, `stop.reason` operator), no further controller begins,
/// and what ran is written; exit 143.
#[test]
fn sigterm_keeps_what_a_run_finished() {
    use crate::common::{repo, tmp};
    let dir = tmp("run-sigterm");
    let text = std::fs::read_to_string(repo("scenarios/default.toml")).unwrap();
    let sc = dir.join("long.toml");
    std::fs::write(&sc, format!("{text}\n[reference]\ncycles = 60\n")).unwrap();
    let out = dir.join("out");
    // Inside the first controller's run (about 9 s of it): the header is
    // printed once the signals are routed, and the runs begin after its
    // last line, once their plants are built. 1 s after that line: 0.3 s
    // after the header's first line was, twice on a loaded 2-core machine,
    // before the first run began ("0 of 3 controllers ran").
    let (status, err) = crate::common::testbed_signalled_on(
        &[
            "run".as_ref(),
            "--no-record".as_ref(),
            "--scenario".as_ref(),
            sc.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ],
        true,
        "max|e| settled:",
        1000,
        libc::SIGTERM,
    );
    assert_eq!(status.code(), Some(143), "{err}");
    assert!(err.contains("not run: tsc, pid"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let runs = summary["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 1, "{summary}");
    assert_eq!(runs[0]["stop"]["reason"], "operator", "{}", runs[0]);
    assert!(out.join("run-tsc-ladrc.csv").exists());
}

/// `testbed rig-keygen` writes a key of mode 0600 and never overwrites;
/// a key readable by others, an absent one and none at all are refused
/// (exit 2) naming the file, and `--insecure-no-key` only on loopback.
#[test]
fn rig_keys_are_made_private_and_refused_when_not() {
    use std::os::unix::fs::PermissionsExt;
    let dir = crate::common::tmp("rig-keys");
    let key = dir.join("rig.key");
    let key_s = key.display().to_string();
    crate::common::ok(&testbed(&["rig-keygen", &key_s]));
    let mode = std::fs::metadata(&key).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    let text = std::fs::read_to_string(&key).unwrap();
    assert_eq!(text.trim().len(), 64);
    assert!(exo_testbed::wire::auth::LinkKey::from_file(&key).is_ok());
    let again = testbed(&["rig-keygen", &key_s]);
    assert_eq!(again.status.code(), Some(2));
    assert_eq!(std::fs::read_to_string(&key).unwrap(), text, "overwritten");
    let sc = crate::common::repo("scenarios/rig-loopback.toml");
    let sc = sc.to_str().unwrap();
    let deploy = |extra: &[&str]| {
        let mut a = vec!["deploy", "--rig", "udp://127.0.0.1:9", "--scenario", sc];
        a.extend_from_slice(extra);
        testbed(&a)
    };
    // A hex key cut to 32 bytes is not taken as a raw key; a FIFO is
    // refused before it is opened (reading one blocks).
    let cut = dir.join("cut.key");
    std::fs::write(&cut, &text.as_bytes()[..32]).unwrap();
    std::fs::set_permissions(&cut, std::fs::Permissions::from_mode(0o600)).unwrap();
    let cut_s = cut.display().to_string();
    let fifo = dir.join("fifo.key");
    let _ = std::fs::remove_file(&fifo);
    let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let fifo_s = fifo.display().to_string();
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o644)).unwrap();
    for (extra, needle) in [
        (
            vec!["--key-file", key_s.as_str()],
            "accessible to others (mode 0644)",
        ),
        (vec!["--key-file", cut_s.as_str()], "32 hex digits, not 64"),
        (vec!["--key-file", fifo_s.as_str()], "not a regular file"),
        (
            vec!["--key-file", cut_s.as_str(), "--insecure-no-key"],
            "cannot be used with",
        ),
        (
            vec!["--key-file", "/nonexistent/rig.key"],
            "/nonexistent/rig.key: cannot read",
        ),
        (vec![], "no rig key"),
    ] {
        let out = deploy(&extra);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
        assert!(!err.contains(text.trim()), "the key was printed: {err}");
    }
    let out = testbed(&[
        "deploy",
        "--rig",
        "udp://192.0.2.1:9",
        "--scenario",
        sc,
        "--insecure-no-key",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("refused off loopback"));
    // The emulator reads keys the same way.
    for (extra, needle) in [
        (vec!["--key-file", fifo_s.as_str()], "not a regular file"),
        (
            vec!["--key-file", cut_s.as_str(), "--insecure-no-key"],
            "cannot be used with",
        ),
    ] {
        let mut a = vec!["rig-emulator", "--listen", "127.0.0.1:0", "--scenario", sc];
        a.extend_from_slice(&extra);
        let out = testbed(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
    }
}

/// `--set KEY=VALUE` on `run`: the scenario with the keys set, checked as
/// a file is; a key that does not exist, a value out of range or a
/// malformed setting is exit 2 naming it, before anything runs.
#[test]
fn set_changes_a_scenario_key_from_the_command_line() {
    let dir = common::tmp("set-run");
    let out = common::testbed(&[
        "run",
        "--set",
        "human.height_m=1.8",
        "--set",
        "reference.period=12",
        "--set",
        "time.duration=1.5",
        "--controller",
        "tsc-ladrc",
        "--no-record",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["runs"][0]["complete"], true);
    for (set, needle) in [
        (
            "human.heigth_m=1.8",
            "field `human.heigth_m`: unknown field",
        ),
        (
            "human.height_m=3",
            "field `human.height_m`: must be a finite number in [1, 2.2] m",
        ),
        ("reference.period=-1", "reference.period"),
        ("human.height_m", "--set human.height_m: expected KEY=VALUE"),
    ] {
        let out = common::testbed(&[
            "run",
            "--set",
            set,
            "--no-record",
            "--out",
            dir.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{set}: {err}");
        assert!(err.contains(needle), "{set}: {err}");
    }
}
