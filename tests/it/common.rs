//! Shared helpers for the integration tests.

use std::path::PathBuf;
use std::process::{Command, Output};

use exo_testbed::model::ExoModel;
use exo_testbed::plant::{
    Actuator, ActuatorError, Command as DriveCommand, Interfaces, Measurement, Simulation,
};
use exo_testbed::reference::GaitReference;
use exo_testbed::runtime::RunResult;
use exo_testbed::scenario::ControllerName;
use exo_testbed::scenario::Scenario;
use exo_testbed::setup::run_scenario;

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
pub fn run(sc: &Scenario, controllers: &[ControllerName]) -> Vec<RunResult> {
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

/// Sends `signal` to `child` (one of our own children).
pub fn signal(child: &std::process::Child, signal: i32) {
    // SAFETY: a signal to our own child, by its pid.
    unsafe {
        libc::kill(child.id() as i32, signal);
    }
}

/// Runs the `testbed` binary with `args`, sends it `sig` after `after_ms`
/// ms, and waits for it (stdout dropped, stderr kept).
pub fn testbed_signalled<S: AsRef<std::ffi::OsStr>>(args: &[S], after_ms: u64, sig: i32) -> Output {
    let child = Command::new(env!("CARGO_BIN_EXE_testbed"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("binary runs");
    std::thread::sleep(std::time::Duration::from_millis(after_ms));
    signal(&child, sig);
    child.wait_with_output().expect("binary ends")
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

/// A simulated plant seen through a faulty rig: `tamper(k, m)` rewrites the
/// k-th measurement read (k from 0: one read per sample) before the loop
/// sees it, and every command written is kept. The lossy, freezing and
/// corrupting backends of the tests are this with another closure.
pub struct Tampered<P> {
    pub inner: P,
    pub written: Vec<DriveCommand>,
    reads: usize,
    tamper: Box<dyn FnMut(usize, Measurement) -> Measurement>,
}

impl<P> Tampered<P> {
    pub fn new(inner: P, tamper: impl FnMut(usize, Measurement) -> Measurement + 'static) -> Self {
        Self {
            inner,
            written: Vec::new(),
            reads: 0,
            tamper: Box::new(tamper),
        }
    }
}

impl<P: Simulation> Actuator for Tampered<P> {
    fn name(&self) -> &'static str {
        "tampered"
    }
    fn interfaces(&self) -> Interfaces {
        self.inner.interfaces()
    }
    fn activate(&mut self) -> Result<(), ActuatorError> {
        self.inner.activate()
    }
    fn deactivate(&mut self) -> Result<(), ActuatorError> {
        self.inner.deactivate()
    }
    fn read(&mut self) -> Result<Measurement, ActuatorError> {
        let m = self.inner.read()?;
        self.reads += 1;
        Ok((self.tamper)(self.reads - 1, m))
    }
    fn write(&mut self, command: &DriveCommand) -> Result<(), ActuatorError> {
        self.written.push(*command);
        self.inner.write(command)
    }
}

impl<P: Simulation> Simulation for Tampered<P> {
    fn advance(&mut self, period: f64) -> Result<(), ActuatorError> {
        self.inner.advance(period)
    }
    fn body_poses(&self) -> Vec<exo_testbed::model::BodyPose> {
        self.inner.body_poses()
    }
}
