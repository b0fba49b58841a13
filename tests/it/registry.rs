//! The controller registry: the shipped controllers and a user's, by name,
//! through every command (`examples/my_testbed/`, a testbed of one's own
//! built on `cli::main_with`), and `[controller.NAME]` read and checked.

use std::process::{Command, Output};

use exo_testbed::control::{BuildContext, Controller, Registry, RegistryError, ZeroTorque};
use exo_testbed::scenario::{ControllerName, NoParams, Scenario};

use crate::common;

/// `examples/my_testbed`, which `cargo test` builds beside the tests.
fn my_testbed(args: &[&str]) -> Output {
    // `cargo test` builds the examples with the tests; `cargo test --test
    // it` alone does not, and would run an old build of this one. Checked
    // once, as `common::testbed_exe` checks the binary.
    static CHECKED: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    let bin = CHECKED.get_or_init(|| {
        common::built(
            "examples/my_testbed",
            &["src", "examples/my_testbed"],
            "`cargo test` builds the examples (with `--test it` alone, run `cargo build --example my_testbed` first)",
        )
    });
    Command::new(bin)
        .args(args)
        .current_dir(common::repo(""))
        .output()
        .expect("my_testbed runs")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// The row of `name` in `run`'s table, as its cells.
fn row<'a>(stdout: &'a str, name: &str) -> Vec<&'a str> {
    stdout
        .lines()
        .find(|l| l.split_whitespace().next() == Some(name))
        .unwrap_or_else(|| panic!("no {name} row in:\n{stdout}"))
        .split_whitespace()
        .collect()
}

/// docs/controllers.md's figures of the example's controllers are what
/// `run --controller all` prints, and the shipped rows are the shipped
/// binary's, to the digit.
#[test]
fn registered_controllers_run_beside_the_shipped_ones_with_the_documented_figures() {
    let args = [
        "run",
        "--controller",
        "all",
        "--scenario",
        "scenarios/paper-sim-load-III.toml",
    ];
    let mine = my_testbed(&args);
    let (stdout, stderr) = text(&mine);
    assert!(mine.status.success(), "{stdout}\n{stderr}");
    let shipped = common::testbed(&args);
    let shipped_out = String::from_utf8_lossy(&shipped.stdout).into_owned();
    for name in ["tsc-ladrc", "tsc", "pid"] {
        assert_eq!(row(&stdout, name), row(&shipped_out, name), "{name}");
    }
    let doc = std::fs::read_to_string(common::repo("docs/controllers.md")).unwrap();
    for name in ["computed-torque", "sliding-mode"] {
        let documented: Vec<&str> = doc
            .lines()
            .find(|l| l.starts_with(&format!("| `{name}` | 0")))
            .unwrap_or_else(|| panic!("docs/controllers.md has no figures of {name}"))
            .split('|')
            .map(str::trim)
            .filter(|c| !c.is_empty())
            .skip(1)
            .collect();
        let printed = row(&stdout, name);
        // RMSE hip, knee, max|e| hip, knee, then E after the two settled.
        let want = [printed[1], printed[2], printed[3], printed[4], printed[7]];
        assert_eq!(documented, want, "{name}: docs/controllers.md vs the run");
    }
    // The shipped binary knows no such name, and says which it knows.
    let refused = common::testbed(&["run", "--controller", "sliding-mode"]);
    assert_eq!(refused.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&refused.stderr).contains(
            "[possible values: tsc-ladrc, tsc, pid, tsc-ladrc-aan, tsc-aan-rbf, zero, all]"
        ),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
}

/// A registered controller's table is read (a gain changes the run), its
/// unknown keys and bad values are refused naming the file, line and
/// field, and a sweep over its keys runs.
#[test]
fn a_registered_controllers_table_is_read_checked_and_swept() {
    let dir = common::tmp("registry-table");
    let write = |name: &str, body: &str| {
        let p = dir.join(name);
        std::fs::write(
            &p,
            format!("controllers = [\"sliding-mode\"]\n[time]\nduration = 4.0\n{body}"),
        )
        .unwrap();
        p.display().to_string()
    };
    let rmse = |file: &str| {
        let o = my_testbed(&["run", "--scenario", file, "--plant", "analytic"]);
        let (stdout, stderr) = text(&o);
        assert!(o.status.success(), "{stdout}\n{stderr}");
        row(&stdout, "sliding-mode")[1].parse::<f64>().unwrap()
    };
    let default = rmse(&write("default.toml", ""));
    let soft = rmse(&write(
        "soft.toml",
        "[controller.sliding-mode]\nlambda = [10.0, 10.0]\n",
    ));
    assert!(
        soft > 2.0 * default,
        "λ 10 vs 40: hip RMSE {soft} vs {default}"
    );
    for (file, body, want) in [
        (
            "unknown.toml",
            "[controller.sliding-mode]\ngamma = 1.0\n",
            "unknown.toml:5: field `controller.sliding-mode.gamma`",
        ),
        (
            "range.toml",
            "[controller.sliding-mode]\nphi = [3.0, 0.0]\n",
            "range.toml:5: field `controller.sliding-mode.phi[1]`: must be a finite number in (0, 100] rad/s, got 0",
        ),
        (
            "length.toml",
            "[controller.sliding-mode]\nk = [1.0, 2.0, 3.0]\n",
            "length.toml:5: field `controller.sliding-mode.k`: has 3 values, expected 2 ([hip, knee])",
        ),
        (
            "nobody.toml",
            "[controller.nonesuch]\nkp = 1.0\n",
            "field `controller.nonesuch`: no controller named `nonesuch`; registered: tsc-ladrc, tsc, pid, tsc-ladrc-aan, tsc-aan-rbf, zero, computed-torque, sliding-mode",
        ),
    ] {
        let o = my_testbed(&["run", "--scenario", &write(file, body)]);
        let (_, stderr) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{file}: {stderr}");
        assert!(stderr.contains(want), "{file}: want {want:?} in {stderr}");
    }
    // The shipped binary refuses the user's name in `controllers`.
    let o = common::testbed(&["run", "--scenario", &write("theirs.toml", "")]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("theirs.toml:1: field `controllers[0]`: no controller named `sliding-mode`; registered: tsc-ladrc, tsc, pid, tsc-ladrc-aan, tsc-aan-rbf, zero"),
        "{stderr}"
    );
    // A section of before the tables moved says where it went.
    let o = common::testbed(&[
        "run",
        "--scenario",
        &write("old.toml", "[tsc_ladrc]\nomega_o = [50.0, 50.0]\n"),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("old.toml:4: field `tsc_ladrc`: unknown field `tsc_ladrc`")
            && stderr.contains("write `[controller.tsc-ladrc]`"),
        "{stderr}"
    );
    // A sweep over the user's key: two points, two different errors.
    let out = dir.join("sweep");
    let o = my_testbed(&[
        "sweep",
        "--scenario",
        &write("sweep.toml", ""),
        "--plant",
        "analytic",
        "--param",
        "controller.sliding-mode.lambda=10,40",
        "--out",
        &out.display().to_string(),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(
        &rows[0][..5],
        [
            "point",
            "seed",
            "controller.sliding-mode.lambda",
            "controller",
            "rmse_hip"
        ]
    );
    assert_eq!(rows.len(), 3, "{csv}");
    let hip: Vec<f64> = rows[1..].iter().map(|r| r[4].parse().unwrap()).collect();
    assert_eq!((rows[1][2], rows[2][2]), ("10", "40"));
    assert!(hip[0] > 2.0 * hip[1], "{hip:?}");
    // And `deploy` offers the user's controllers too (one, no `all`).
    let help = text(&my_testbed(&["deploy", "--help"])).0;
    assert!(
        help.contains("- sliding-mode:") && !help.contains("- all:"),
        "{help}"
    );
}

/// The registry's own rules: names, duplicates, `all`, and a table
/// resolved in full.
#[test]
fn the_registry_refuses_bad_names_and_fills_every_table() {
    let zero = |_: &BuildContext, _: NoParams| -> Result<Box<dyn Controller>, _> {
        Ok(Box::new(ZeroTorque))
    };
    let mut r = Registry::shipped();
    for bad in ["all", "Mine", "9lives", "my_ctrl", "", &"x".repeat(41)] {
        assert_eq!(
            r.register(bad, "", zero).err(),
            Some(RegistryError::BadName(bad.to_string())),
            "{bad:?}"
        );
    }
    assert_eq!(
        r.register("tsc", "", zero).err(),
        Some(RegistryError::Duplicate("tsc".into()))
    );
    r.register_passive("still", "", zero).unwrap();
    assert_eq!(
        r.tracking(),
        [
            ControllerName::TSC_LADRC,
            ControllerName::TSC,
            ControllerName::PID,
            ControllerName::TSC_LADRC_AAN,
            ControllerName::TSC_AAN_RBF
        ]
    );
    assert_eq!(r.names().len(), 7);
    let mut sc =
        Scenario::from_toml("[controller.tsc]\nkp = [1.0, 2.0]\n", "s.toml", None, "s").unwrap();
    r.resolve(&mut sc).unwrap();
    let tsc = &sc.controller["tsc"];
    assert_eq!(tsc["kp"].as_array().unwrap()[1].as_float(), Some(2.0));
    assert_eq!(tsc["kd"].as_array().unwrap()[0].as_float(), Some(110.0));
    assert!(sc.controller["tsc-ladrc"].contains_key("omega_o"));
    assert!(sc.controller["still"].is_empty());
    // A table for the passive one must be empty.
    let mut sc = Scenario::from_toml("[controller.still]\nx = 1\n", "s.toml", None, "s").unwrap();
    let e = r.resolve(&mut sc).unwrap_err().to_string();
    assert!(e.contains("s.toml:2: field `controller.still.x`"), "{e}");
}

/// `study experiment --controllers A,B` pairs a registered controller with
/// a baseline on the virtual cohort; a pair that is not two different
/// controllers is refused before anything runs.
#[test]
fn the_cohort_study_pairs_a_registered_controller_with_a_baseline() {
    let dir = common::tmp("registry-study");
    // The default scenario with noiseless encoders (the cohort's noise, up
    // to 1 mrad, stops the encoder-differencing controllers), 10 s of it.
    let scenario = dir.join("quiet.toml");
    let base = std::fs::read_to_string(common::repo("scenarios/default.toml")).unwrap();
    std::fs::write(
        &scenario,
        base + "\n[cohort]\nnoise_std = [0.0, 0.0]\n\n[time]\nduration = 10.0\n",
    )
    .unwrap();
    let sc = scenario.display().to_string();
    let out = dir.join("exp");
    let args = |pair: &str| {
        vec![
            "study".to_string(),
            "experiment".into(),
            "--scenario".into(),
            sc.clone(),
            "--controllers".into(),
            pair.into(),
            "--subjects".into(),
            "3".into(),
            "--trials".into(),
            "2".into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let run = |pair: &str| my_testbed(&args(pair).iter().map(String::as_str).collect::<Vec<_>>());
    for bad in ["sliding-mode", "tsc,tsc", "all,tsc", "sliding-mode,tsc,pid"] {
        let o = run(bad);
        assert_eq!(o.status.code(), Some(2), "{bad}: {}", text(&o).1);
        assert!(!out.exists(), "{bad}: wrote {}", out.display());
    }
    let o = run("sliding-mode,tsc");
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("3 subjects x 2 trials x sliding-mode, TSC")
            && stdout.contains("sliding-mode mean ± SE"),
        "{stdout}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("experiment.json")).unwrap())
            .unwrap();
    assert_eq!(
        json["controllers"],
        serde_json::json!(["sliding-mode", "tsc"])
    );
    let hip = &json["metrics"][0];
    let (a, b) = (hip["a"]["mean"].as_f64(), hip["b"]["mean"].as_f64());
    assert!(
        hip["pairs"].as_u64() >= Some(2) && a < b,
        "sliding mode's hip RMSE {a:?} vs TSC's {b:?}"
    );
    let csv = std::fs::read_to_string(out.join("experiment.csv")).unwrap();
    let head = csv.lines().next().unwrap();
    assert!(
        head.contains(",sliding-mode_rmse_hip,") && head.ends_with(",sliding-mode_stop,tsc_stop"),
        "{head}"
    );
    assert_eq!(csv.lines().count(), 7, "{csv}");
}

/// A controller registered under a name of its own runs, and reports
/// itself, under that name, whatever its `Controller::name` says: here
/// TSC-LADRC (which calls itself `tsc-ladrc`) registered as `my-ladrc`.
#[test]
fn a_run_reports_the_registered_name_not_the_controllers_own() {
    use exo_testbed::control::LadrcGains;
    use exo_testbed::control::TscLadrc;
    let mut r = Registry::empty();
    r.register(
        "my-ladrc",
        "TSC-LADRC under another name",
        |ctx: &BuildContext, g: LadrcGains| {
            Ok(Box::new(TscLadrc::new(
                ctx.nominal,
                g,
                ctx.sample_time,
                ctx.effort_limits,
            )) as Box<dyn Controller>)
        },
    )
    .unwrap();
    let sc = common::scenario("paper-sim-load-I");
    let model = common::model();
    let name = ControllerName::new("my-ladrc").unwrap();
    let ctx = BuildContext {
        sample_time: sc.time.sample_time,
        effort_limits: model.limits.effort,
        nominal: exo_testbed::setup::nominal_model(&sc, &model).unwrap(),
    };
    let mut ctrl = r.build(&name, &sc, &ctx).unwrap();
    assert_eq!(ctrl.name(), "tsc-ladrc");
    let (_, reference) = sc.load_reference(None).unwrap();
    let plan = exo_testbed::setup::check_run(&sc, &model, &reference).unwrap();
    let run = exo_testbed::setup::run_controller(
        &sc,
        &model,
        &reference,
        &plan,
        (name.clone(), ctrl.as_mut()),
        0,
        &exo_testbed::runtime::OperatorStop::new(),
    )
    .unwrap();
    assert_eq!(run.controller, name);
    assert_eq!(run.controller_info.controller, "my-ladrc");
    // The rest of its info is its own: its gains, as a table of its keys.
    let gains = run.controller_info.gains.as_ref().expect("its gains");
    let pair = |v: [f64; 2]| toml::Value::try_from(v).unwrap();
    assert_eq!(gains["omega_o"], pair(LadrcGains::default().omega_o));
    assert_eq!(gains["b0"], pair(LadrcGains::default().b0));
}

/// A user's controller reports its gains as the shipped ones do: any
/// serialisable map of its parameters (its params struct, here a JSON
/// object) is a table of their keys, in the recording's `info/controller`
/// beside the name.
#[test]
fn a_users_controller_reports_its_own_gains() {
    let mine = serde_json::json!({ "kp": [400.0, 300.0], "mode": "fast", "lambda": 2.5 });
    let g = exo_testbed::control::gains_of(&mine).expect("a table");
    assert_eq!(g["kp"], toml::Value::try_from([400.0, 300.0]).unwrap());
    assert_eq!(g["mode"].as_str(), Some("fast"));
    assert_eq!(g["lambda"].as_float(), Some(2.5));
    // Not a table: no gains rather than a wrong one.
    assert!(exo_testbed::control::gains_of(&[1.0, 2.0]).is_none());
    let info = exo_testbed::control::ControllerInfo {
        gains: Some(g),
        ..exo_testbed::control::ControllerInfo::named("mine")
    };
    let text = toml::to_string(&info).unwrap();
    assert!(
        text.contains("[gains]") && text.contains("kp = [400.0, 300.0]"),
        "{text}"
    );
}
