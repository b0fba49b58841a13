//! Shared helpers for the integration tests (`tests/it`, `tests/rig_loopback`):
//! the `exo-testbed-tests` package's library.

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

/// Path inside the repository (this package, `exo-testbed-tests`, is its
/// `tests/` directory).
pub fn repo(p: &str) -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the repository")
        .join(p)
}

/// The newest modification time of the `.rs` files under `dir`.
fn newest_source(dir: &std::path::Path) -> Option<std::time::SystemTime> {
    let mut newest = None;
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        let t = if p.is_dir() {
            newest_source(&p)
        } else if p.extension().is_some_and(|x| x == "rs") {
            e.metadata().and_then(|m| m.modified()).ok()
        } else {
            None
        };
        newest = newest.max(t);
    }
    newest
}

/// The newest modification time of the files `bin` was built from, as
/// the dep-info cargo writes beside it (`<bin>.d`) lists them: its sources
/// and every file it embeds (the URDF, the shipped scenarios, the gait
/// data, the font). Where there is no dep-info (an example's), the `.rs`
/// files under the repository's directories `sources`.
fn newest_input(bin: &std::path::Path, sources: &[&str]) -> Option<std::time::SystemTime> {
    let mut info = bin.as_os_str().to_owned();
    info.push(".d");
    let Ok(text) = std::fs::read_to_string(&info) else {
        return sources
            .iter()
            .map(|d| newest_source(&repo(d)))
            .max()
            .flatten();
    };
    // `target: dep dep ...`, spaces inside a path escaped as `\ `.
    let first = text.lines().next().unwrap_or("");
    let deps = first.split_once(": ").map_or("", |(_, deps)| deps);
    deps.replace("\\ ", "\0")
        .split_whitespace()
        .map(|p| p.replace('\0', " "))
        .filter_map(|p| std::fs::metadata(p).and_then(|m| m.modified()).ok())
        .max()
}

/// `target/<profile>/<path>`, what cargo built beside this test binary's
/// `deps/` (a binary, an example), checked to be no older than what it is
/// built from ([`newest_input`] of it and `sources`). Panics if it is
/// missing or older, with `how` it is built.
pub fn built(path: &str, sources: &[&str], how: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary's path");
    let bin = exe
        .parent()
        .and_then(|deps| deps.parent())
        .map(|dir| dir.join(path))
        .expect("target/<profile>");
    let built = std::fs::metadata(&bin).and_then(|m| m.modified()).ok();
    assert!(
        built.is_some() && built >= newest_input(&bin, sources),
        "{} is missing or older than what it is built from: {how}",
        bin.display()
    );
    bin
}

/// The `testbed` binary, [`built`] as `target/<profile>/testbed`. This
/// package has no `CARGO_BIN_EXE_testbed` (the binary is the root
/// package's); plain `cargo test` builds it with the root package's own
/// test, `tests/binary.rs`, which checks this path (`cargo test -p
/// exo-testbed-tests` or `--test it` alone do not build it).
pub fn testbed_exe() -> PathBuf {
    static CHECKED: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    CHECKED
        .get_or_init(|| {
            built(
                "testbed",
                &["src"],
                "plain `cargo test` builds it, as does `--test binary` beside `--test it` (or run `cargo build` first)",
            )
        })
        .clone()
}

/// A command running the `testbed` binary in the repository's root, so
/// that relative paths in its arguments are the repository's, as in the
/// docs (cargo runs this package's tests in `tests/`).
pub fn testbed_command() -> Command {
    let mut c = Command::new(testbed_exe());
    c.current_dir(repo(""));
    c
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

/// A fresh, empty temporary directory for one test, under cargo's
/// `target/tmp` (what `CARGO_TARGET_TMPDIR` names for a test binary: the
/// target directory's `tmp`, found from the running test binary,
/// `target/<profile>/deps/<binary>-<hash>`; with `--target TRIPLE`,
/// `target/TRIPLE/tmp`) by test binary, build (a debug
/// and a `--release` run share the directory) and name: a run replaces the
/// last run's files, so nothing piles up in the system's temporary
/// directory (every `cargo test` once left about 250 directories there,
/// some of 20 MB).
pub fn tmp(name: &str) -> PathBuf {
    let build = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    let exe = std::env::current_exe().expect("the test binary's path");
    let binary = exe
        .file_stem()
        .and_then(|s| s.to_str())
        .and_then(|s| s.split('-').next())
        .expect("a test binary named <name>-<hash>")
        .to_string();
    let target = exe
        .ancestors()
        .nth(3)
        .expect("the test binary is in target/<profile>/deps/");
    let d = target.join("tmp").join(format!("{binary}-{build}-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs the `testbed` binary with `args` and waits for it.
pub fn testbed(args: &[&str]) -> Output {
    testbed_command().args(args).output().expect("binary runs")
}

/// Sends `signal` to `child` (one of our own children).
pub fn signal(child: &std::process::Child, signal: i32) {
    // SAFETY: a signal to our own child, by its pid.
    unsafe {
        libc::kill(child.id() as i32, signal);
    }
}

/// Runs the `testbed` binary with `args`, waits until a line of its
/// stdout (`on_stdout`) or stderr contains `marker`, sends it `sig`
/// `then_ms` ms later, and waits for it: its exit status and stderr (all
/// of it). Panics if the binary ends, or 60 s pass, before the marker.
pub fn testbed_signalled_on<S: AsRef<std::ffi::OsStr>>(
    args: &[S],
    on_stdout: bool,
    marker: &str,
    then_ms: u64,
    sig: i32,
) -> (std::process::ExitStatus, String) {
    use std::io::{BufRead, Read};
    let mut child = testbed_command()
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("binary runs");
    let (out, err) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    // The other stream is drained beside, so that the child never blocks
    // on a full pipe.
    let (mut watched, other): (Box<dyn BufRead>, Box<dyn Read + Send>) = if on_stdout {
        (Box::new(std::io::BufReader::new(out)), Box::new(err))
    } else {
        (Box::new(std::io::BufReader::new(err)), Box::new(out))
    };
    let drained = std::thread::spawn(move || {
        let mut s = String::new();
        let mut other = other;
        let _ = other.read_to_string(&mut s);
        s
    });
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    let mut seen = String::new();
    while !seen.contains(marker) {
        let mut line = String::new();
        let n = watched.read_line(&mut line).unwrap();
        seen += &line;
        assert!(
            n > 0 && std::time::Instant::now() < deadline,
            "no {marker:?} before the end:\n{seen}"
        );
    }
    std::thread::sleep(std::time::Duration::from_millis(then_ms));
    signal(&child, sig);
    let mut rest = String::new();
    watched.read_to_string(&mut rest).unwrap();
    seen += &rest;
    let status = child.wait().expect("binary ends");
    let other = drained.join().unwrap();
    (status, if on_stdout { other } else { seen })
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
    fn end_exercise(&mut self, fade: exo_testbed::plant::Fade) {
        self.inner.end_exercise(fade)
    }
    fn body_poses(&self) -> Vec<exo_testbed::model::BodyPose> {
        self.inner.body_poses()
    }
}

/// The largest change of the commanded torque between two samples while
/// the torque envelope is full, N·m, either joint (issue 42's "step": what
/// a stalled host must not make jolt).
pub fn largest_full_step(tr: &exo_testbed::trace::Trace) -> f64 {
    (1..tr.tau.len())
        .filter(|&j| tr.torque_scale[j] >= 1.0 && tr.torque_scale[j - 1] >= 1.0)
        .flat_map(|j| (0..2).map(move |i| (tr.tau[j][i] - tr.tau[j - 1][i]).abs()))
        .fold(0.0, f64::max)
}
