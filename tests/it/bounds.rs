//! Every numeric flag and scenario number has a bound a person would accept,
//! checked before anything is allocated or run: absurd values exit 2 with
//! the flag (or the scenario's field) and the bound named, and nothing is
//! written.

use crate::common::{self, testbed};

/// Each subcommand's numeric flags at absurd values.
#[test]
fn absurd_numeric_flags_are_refused_naming_the_flag_and_its_bound() {
    let dir = common::tmp("bounds-flags");
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let csv = dir.join("x.csv");
    let x = csv.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["run", "--time-scale", "1e9"],
            "--time-scale: must be in [0.01, 100]",
        ),
        (
            vec!["run", "--record-hz", "1e12"],
            "--record-hz: must be in (0, 1000] Hz",
        ),
        (
            vec!["excite", "--out", x, "--harmonics", "1000000"],
            "--harmonics: must be a whole number in [1, 50]",
        ),
        (
            vec!["excite", "--out", x, "--period", "1e9"],
            "--period: must be in (0, 600] s",
        ),
        (
            vec!["excite", "--out", x, "--iterations", "10000000000"],
            "--iterations: must be a whole number in [1, 100000]",
        ),
        (
            vec!["excite", "--out", x, "--margin", "7"],
            "--margin: must be in [0, 1] rad",
        ),
        (
            vec!["excite", "--out", x, "--velocity-fraction", "0.9"],
            "--velocity-fraction: must be in (0, 0.5]",
        ),
        (
            vec!["excite", "--out", x, "--effort-fraction", "NaN"],
            "--effort-fraction: must be in (0, 1]",
        ),
        (
            vec!["identify", x, "--cutoff", "1e6"],
            "--cutoff: must be in (0, 1000] Hz",
        ),
        (
            vec!["identify", x, "--edge=-1"],
            "--edge: must be in [0, 60] s",
        ),
        (
            vec!["identify", x, "--max-cond", "0.5"],
            "--max-cond: must be in (1, 1000000000000000]",
        ),
        (
            vec!["validate", "--against", x, "--window", "1e6"],
            "--window: must be in (0, 60] s",
        ),
        (
            vec![
                "rig-emulator",
                "--listen",
                "127.0.0.1:0",
                "--duration",
                "1e12",
            ],
            "--duration: must be in (0, 86400] s",
        ),
        (
            vec![
                "sweep",
                "--param",
                "controller.tsc-ladrc.omega_o=60",
                "--jobs",
                "100000",
                "--out",
                o,
            ],
            "--jobs: must be a whole number in [1, 1024]",
        ),
        (
            vec![
                "sweep",
                "--param",
                "controller.tsc-ladrc.omega_o=1:1000000000:0.001",
                "--out",
                o,
            ],
            "more than 100000 values",
        ),
        (
            vec!["study", "experiment", "--subjects", "1000000", "--out", o],
            "--subjects: must be a whole number in [1, 1000]",
        ),
        (
            vec!["study", "experiment", "--trials", "1000000", "--out", o],
            "--trials: must be a whole number in [1, 100]",
        ),
        (
            vec!["study", "experiment", "--jobs", "0", "--out", o],
            "--jobs: must be a whole number in [1, 1024]",
        ),
        (
            vec![
                "study",
                "experiment",
                "--actuator",
                "ec90-flat-90w-24v",
                "--gear-ratio",
                "1e9",
                "--out",
                o,
            ],
            "--gear-ratio: must be in [1, 1000]",
        ),
        (
            vec![
                "study",
                "experiment",
                "--actuator",
                "ec90-flat-90w-24v",
                "--gear-ratio",
                "50 100",
                "--out",
                o,
            ],
            "comma-separated",
        ),
        (
            vec![
                "study",
                "experiment",
                "--actuator",
                "ec90-flat-90w-24v",
                "--efficiency",
                "5",
                "--out",
                o,
            ],
            "--efficiency: must be in (0, 1]",
        ),
        (
            vec!["report", "--jobs", "1000000", "--out", o],
            "--jobs: must be a whole number in [1, 1024]",
        ),
    ];
    for (args, needle) in cases {
        let run = testbed(&args);
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: expected `{needle}` in {err}"
        );
        assert!(
            !out.exists() && !csv.exists(),
            "{args:?}: nothing may be written"
        );
    }
}

/// Dependent flags without the flag they qualify are refused, not ignored;
/// their defaults alone do not ask for it.
#[test]
fn dependent_flags_need_their_parent() {
    for (args, parent) in [
        (
            vec!["study", "experiment", "--gear-ratio", "50,100"],
            "--actuator",
        ),
        (
            vec!["study", "experiment", "--efficiency", "0.9"],
            "--actuator",
        ),
        (
            vec!["study", "experiment", "--reading", "torque"],
            "--actuator",
        ),
        (vec!["validate", "--window", "3"], "--against"),
    ] {
        let run = testbed(&args);
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("required arguments were not provided") && err.contains(parent),
            "{args:?}: {err}"
        );
    }
    // The help shows the form the flag accepts.
    let help =
        String::from_utf8_lossy(&testbed(&["study", "experiment", "--help"]).stdout).to_string();
    assert!(help.contains("[default: 25,50,100,160]"), "{help}");
}

/// A scenario's numbers at absurd values: each refused with the file and
/// the field named (exit 2), before a sample is allocated.
#[test]
fn absurd_scenario_numbers_are_refused_naming_the_field() {
    let dir = common::tmp("bounds-scenario");
    for (text, needle) in [
        ("[reference]\ncycles = 1000000\n", "reference.cycles"),
        ("[reference]\nharmonics = 1000000\n", "reference.harmonics"),
        (
            "[plant]\nsolver_iterations = 1000000000\n",
            "plant.solver_iterations",
        ),
        ("[time]\nduration = 1e9\n", "time.duration"),
        ("[time]\nsettle_window = 1e9\n", "time.settle_window"),
        ("[plant]\nphysics_dt = 1e-9\n", "plant.physics_dt"),
        (
            "[controller.tsc-ladrc]\nomega_o = [1e12, 60.0]\n",
            "controller.tsc-ladrc.omega_o[0]",
        ),
        (
            "[disturbance.interaction]\namplitude = [2.0, 2.0]\nfrequency_hz = 1e9\n",
            "disturbance.interaction.frequency_hz",
        ),
        ("[safety]\nangle_margin = 100.0\n", "safety.angle_margin"),
        // Each number plausible, the product an hour and more.
        (
            "[reference]\nperiod = 600.0\ncycles = 10\n",
            "at most 3600 s",
        ),
    ] {
        let p = dir.join("absurd.toml");
        std::fs::write(&p, text).unwrap();
        let run = testbed(&["run", "--scenario", p.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(needle), "{text}: expected `{needle}` in {err}");
    }
}
