//! Shared helpers for the integration tests.

use std::path::PathBuf;
use std::process::{Command, Output};

use exo_testbed::control::ControllerKind;
use exo_testbed::experiment::{run_scenario, RunResult};
use exo_testbed::model::ExoModel;
use exo_testbed::reference::GaitReference;
use exo_testbed::scenario::Scenario;

/// Path inside the repository.
pub fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// The shipped URDF, read from `urdf/exo.urdf`.
pub fn model() -> ExoModel {
    ExoModel::from_urdf_file(&repo("urdf/exo.urdf")).expect("shipped URDF loads")
}

/// The scenario's reference, fitted.
pub fn reference(sc: &Scenario) -> GaitReference {
    sc.load_reference(None).expect("reference loads").1
}

/// Loads `scenarios/<name>.toml`.
pub fn scenario(name: &str) -> Scenario {
    Scenario::from_file(&repo(&format!("scenarios/{name}.toml"))).expect("shipped scenario loads")
}

/// Runs `controllers` on a scenario with the shipped model and reference.
pub fn run(sc: &Scenario, controllers: &[ControllerKind]) -> Vec<RunResult> {
    run_scenario(sc, &model(), &reference(sc), controllers).expect("run does not diverge")
}

/// A fresh, empty temporary directory for one test.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("exo-testbed-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs the `testbed` binary with `args` and waits for it.
pub fn testbed(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_testbed"))
        .args(args)
        .output()
        .expect("binary runs")
}

/// Asserts that the binary succeeded (showing its output if not) and
/// returns its stdout.
pub fn ok(out: &Output) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}
