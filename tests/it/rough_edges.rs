//! The command line's rough edges, each as a newcomer met it: names that
//! resolve in one command and not the other, flags listing values they
//! refuse, and errors that leave one guessing.

use crate::common::{self, testbed};

/// `rig-emulator --listen localhost:PORT` resolves the name, as `deploy
/// --rig udp://localhost:PORT` does.
#[test]
fn the_emulator_listens_on_a_name_as_deploy_resolves_one() {
    let out = testbed(&[
        "rig-emulator",
        "--listen",
        "localhost:0",
        "--insecure-no-key",
        "--duration",
        "0.2",
    ]);
    let stdout = common::ok(&out);
    assert!(
        stdout.contains("listening on udp://127.0.0.1:")
            || stdout.contains("listening on udp://[::1]:"),
        "{stdout}"
    );
}

/// `deploy --help` offers only what deploy accepts (one controller), and
/// `--controller all` says what it runs.
#[test]
fn controller_choices_are_what_each_command_accepts() {
    let help = |sub: &str| String::from_utf8_lossy(&testbed(&[sub, "--help"]).stdout).to_string();
    let deploy = help("deploy");
    let listed = deploy
        .split("--controller <NAME>")
        .nth(1)
        .and_then(|s| s.split("\n      --").next())
        .unwrap_or_else(|| panic!("{deploy}"));
    assert!(!listed.contains("- all"), "{listed}");
    assert!(listed.contains("- zero"), "{listed}");
    let run = help("run");
    assert!(
        run.contains("- all:") && run.contains("Every tracking controller above (not zero)"),
        "{run}"
    );
}

/// Errors that name what a newcomer needs: the shipped scenarios for a
/// path that does not exist, `--urdf` for a URDF given as a scenario, the
/// file of a log too short to identify from, the file's columns and the
/// keys that name them, an empty recording as empty, and only motor
/// presets where a motor is asked for.
#[test]
fn errors_name_the_way_out() {
    let dir = common::tmp("rough-errors");
    let shipped: Vec<String> = {
        let mut v: Vec<String> = std::fs::read_dir(common::repo("scenarios"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".toml"))
            .collect();
        v.sort();
        v
    };
    assert_eq!(
        exo_testbed::scenario::SHIPPED,
        shipped.iter().map(String::as_str).collect::<Vec<_>>(),
        "scenario::SHIPPED lists scenarios/"
    );
    let short = dir.join("short.csv");
    let mut text = String::from("t,theta_hip,theta_knee,tau_hip,tau_knee\n");
    for k in 0..50 {
        text += &format!("{},0.1,-0.2,1.0,0.5\n", k as f64 * 0.01);
    }
    std::fs::write(&short, text).unwrap();
    let columns = dir.join("columns.csv");
    std::fs::write(&columns, "time,a,b\n0,1,2\n1,2,3\n2,3,4\n3,4,5\n4,5,6\n").unwrap();
    let empty = dir.join("empty.rrd");
    std::fs::write(&empty, "").unwrap();
    let urdf = common::repo("urdf/exo.urdf");
    let (s, c, e, u) = (
        short.to_str().unwrap(),
        columns.to_str().unwrap(),
        empty.to_str().unwrap(),
        urdf.to_str().unwrap(),
    );
    for (args, needles) in [
        (
            vec!["run", "--scenario", "no-such.toml"],
            vec![
                "no-such.toml: no such file",
                "scenarios/",
                "paper-sim-load-III.toml",
                "embedded default",
            ],
        ),
        (
            vec!["run", "--scenario", u],
            vec!["exo.urdf: is XML (a URDF?)", "--urdf"],
        ),
        (vec!["identify", s], vec![&format!("{s}: too short")[..]]),
        (
            vec!["run", "--reference", c],
            vec![
                "no column named `hip_flexion_r`",
                "`time`, `a`, `b`",
                "[reference] hip_column and knee_column",
            ],
        ),
        (vec!["inspect", e], vec!["empty.rrd", "empty (0 bytes)"]),
    ] {
        let out = testbed(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: expected `{n}` in {err}");
        }
    }
    // A motor preset that does not exist: the motors are listed, not the gears.
    let sc = dir.join("motor.toml");
    std::fs::write(
        &sc,
        "[actuator.hip]\nkind = \"motor\"\nmotor = \"ec90\"\ngear = \"harmonic-drive-50\"\n",
    )
    .unwrap();
    let out = testbed(&["run", "--scenario", sc.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no motor preset `ec90`")
            && err.contains("ec90-flat-90w-24v")
            && !err.contains("harmonic-drive"),
        "{err}"
    );
}

/// `--out` that cannot be written fails before the run, not after it:
/// nothing is lost because nothing ran.
#[test]
fn an_unwritable_out_fails_before_anything_runs() {
    let dir = common::tmp("rough-out");
    let file = dir.join("a-file");
    std::fs::write(&file, "").unwrap();
    let inside = file.join("out");
    let o = inside.to_str().unwrap();
    for args in [
        vec!["run", "--out", o],
        vec!["validate", "--out", o],
        vec![
            "sweep",
            "--param",
            "controller.tsc-ladrc.omega_o=60",
            "--out",
            o,
        ],
        vec![
            "study",
            "experiment",
            "--subjects",
            "2",
            "--trials",
            "1",
            "--out",
            o,
        ],
        vec!["report", "--quick", "--out", o],
    ] {
        let out = testbed(&args);
        let (stdout, err) = (
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr),
        );
        assert_ne!(out.status.code(), Some(0), "{args:?}: {err}");
        assert!(err.contains("a-file/out"), "{args:?}: {err}");
        assert!(
            !stdout.contains("tsc-ladrc "),
            "{args:?}: a run happened: {stdout}"
        );
    }
}

/// `latency=2` printed "1294 retries … 1292 rejected (stale 1292)" with no
/// word of what that means: a link with retries says it, one without is
/// silent.
#[test]
fn retries_and_stale_replies_are_explained() {
    use exo_testbed::rig::LinkStats;
    use exo_testbed::wire::protocol::Reject;
    let mut link = LinkStats::default();
    assert_eq!(link.explain_retries(), None);
    link.retries = 1294;
    for _ in 0..1292 {
        link.rejected.count(Reject::Stale);
    }
    let why = link.explain_retries().expect("an explanation");
    assert!(
        why.contains("re-sent")
            && why.contains("dropped as stale (1292 here)")
            && why.contains("[rig] reply_timeout"),
        "{why}"
    );
}

/// `testbed run --plant analytic` on the default scenario: kept, and
/// documented in docs/cli.md. TSC is stopped on its knee's limit, the
/// others complete, the output says which and why; the flag example the
/// page gives instead runs.
#[test]
fn the_analytic_plant_on_the_default_scenario_stops_tsc_and_says_why() {
    let out = testbed(&["run", "--plant", "analytic"]);
    let (stdout, err) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert_eq!(out.status.code(), Some(1), "{stdout}{err}");
    assert!(
        stdout
            .lines()
            .any(|l| l.starts_with("tsc ") && l.contains("stopped")),
        "{stdout}"
    );
    for c in ["tsc-ladrc ", "pid "] {
        assert!(
            stdout
                .lines()
                .any(|l| l.starts_with(c) && !l.contains("stopped")),
            "{stdout}"
        );
    }
    assert!(err.contains("tsc: stopped: safety stop at t = 4.600 s: knee angle 0.0944 rad outside its limit 0.0923 rad"), "{err}");
    let page = std::fs::read_to_string(common::repo("docs/cli.md")).unwrap();
    assert!(
        page.contains("t = 4.600 s, 0.0944 rad past\nits 0.0923 rad limit"),
        "docs/cli.md quotes the stop"
    );
    let example = "testbed run --scenario scenarios/paper-sim-load-III.toml --plant rapier";
    assert!(page.contains(example));
    let args: Vec<String> = example
        .split_whitespace()
        .skip(1)
        .map(|a| {
            if a.starts_with("scenarios/") {
                common::repo(a).display().to_string()
            } else {
                a.to_string()
            }
        })
        .collect();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    common::ok(&testbed(&args));
}
