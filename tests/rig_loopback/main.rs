//! The rig over loopback. Most tests run the deploy path (`deploy`'s
//! loop, `UdpRig`, the emulated rig) in lock-step on one virtual clock over
//! real UDP sockets on 127.0.0.1 ([`harness`]): the
//! same answer on a loaded machine as on an idle one, no retries. A few
//! stay in real time, for what only wall time shows: the hostile fake rig
//! and the loop's allocations on a wall clock, no rig listening, and the
//! operator's signals to a `testbed deploy` process against a `testbed
//! rig-emulator` process. Loopback only; every process and thread is
//! bounded in time and ends by itself.
//!
//! The tests are in two modules, one per kind ([`Kind`]): `lockstep` and
//! `real_time`. The test harness starts tests in the order of their names,
//! so the lock-step ones run side by side first and the real-time ones
//! after them, two at a time; a thread that picked a test of the other
//! kind would wait for its turn, idle.

use std::io::{BufRead, BufReader, Read};
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

use nalgebra::Vector2;

use exo_testbed::plant::{Actuator, Command as DriveCommand};
use exo_testbed::rig::{UdpRig, UdpRigConfig};
use exo_testbed::scenario::RigSpec;
use exo_testbed::wire::auth::{LinkKey, SessionAuth};
use exo_testbed::wire::protocol::{
    crc32, decode, encode_measurement, Datagram, MeasurementMsg, Reject, MAX_LEN,
    STATUS_DRIVES_ENABLED, STATUS_ENCODERS_VALID, STATUS_FORCE_VALID,
};

// The shared helpers: this package's library (tests/support/lib.rs).
use exo_testbed_tests as common;

use common::{repo, tmp};

mod harness;
mod lockstep;
mod real_time;

/// Counts the allocations of each thread, so a test can see whether the
/// control loop allocates per cycle.
struct CountingAlloc;

thread_local! {
    static ALLOCATIONS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

fn count_one() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards every call to the system allocator unchanged.
unsafe impl std::alloc::GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        count_one();
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new: usize) -> *mut u8 {
        count_one();
        unsafe { std::alloc::System.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// The two kinds of test on the loopback, which never run side by side.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Kind {
    /// Measures wall time (watchdogs, the operator's signals, `kill -9`,
    /// the hostile fake rig, the loop's allocations on a wall clock). Two
    /// may run together: each sleeps most of its time (well under a
    /// second of CPU, its processes' included, in up to about 2 s of wall
    /// time), so two leave the machine mostly idle. The allocation count
    /// is per thread, so it sees no other test's.
    RealTime,
    /// Lock-step on one virtual clock (`harness`), or a simulation:
    /// the same answer on a loaded machine as on an idle one, but
    /// CPU-bound, so it would steal a real-time test's wall time.
    LockStep,
}

/// Which kind holds the loopback, and how many of its tests.
static HELD: Mutex<(Option<Kind>, usize)> = Mutex::new((None, 0));
static RELEASED: Condvar = Condvar::new();

/// Held while a test runs: no test of the other kind starts meanwhile.
struct Turn;

impl Drop for Turn {
    fn drop(&mut self) {
        let mut held = HELD.lock().unwrap_or_else(|p| p.into_inner());
        held.1 -= 1;
        if held.1 == 0 {
            held.0 = None;
            RELEASED.notify_all();
        }
    }
}

/// Waits until no test of the other kind runs.
fn turn(kind: Kind) -> Turn {
    let mut held = HELD.lock().unwrap_or_else(|p| p.into_inner());
    while held.0.is_some_and(|k| k != kind) {
        held = RELEASED.wait(held).unwrap_or_else(|p| p.into_inner());
    }
    *held = (Some(kind), held.1 + 1);
    Turn
}

/// For a real-time test: beside other real-time tests only.
fn real_time() -> Turn {
    turn(Kind::RealTime)
}

/// Beside other lock-step runs, never beside a real-time test.
fn lockstep_only() -> Turn {
    turn(Kind::LockStep)
}

/// A hostile rig on loopback: it answers every poll with a burst of bad
/// datagrams (random bytes, a flipped CRC, another version, a truncated
/// one, a replay of its last good reply, a reply to an older poll) and
/// then the good reply. The backend must use exactly the good ones and
/// count each bad one under its reason.
/// The key every test's host and rig share.
fn test_key() -> LinkKey {
    LinkKey::from_bytes([0x5c; 32])
}

/// A key file holding [`test_key`], mode 0600, for the tests that run the
/// `testbed` binary.
fn test_key_file() -> std::path::PathBuf {
    use std::os::unix::fs::PermissionsExt;
    static FILE: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    FILE.get_or_init(|| {
        let p = tmp("rig-key").join("rig.key");
        std::fs::write(&p, format!("{}\n", "5c".repeat(32))).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
        p
    })
    .clone()
}

thread_local! {
    /// The session a fake rig's thread opened with its host (the hello it
    /// answered): what [`healthy_reply`] seals its replies with.
    static FAKE_SESSION: std::cell::RefCell<Option<SessionAuth>> = const { std::cell::RefCell::new(None) };
}

/// The fake rig's session (panics before its hello).
fn fake_session() -> SessionAuth {
    FAKE_SESSION.with(|s| s.borrow().clone().expect("the host's hello came first"))
}

/// What a fake rig received: the next valid command datagram on `rig`, or
/// `None` (a read timeout or something undecodable). A hello is answered
/// (the rig nonce all 0x11, sequence number 0, stamped 0) and opens the
/// thread's session; a command is checked against it.
fn next_command(
    rig: &UdpSocket,
    rx: &mut [u8],
) -> Option<(
    exo_testbed::wire::protocol::Header,
    exo_testbed::wire::protocol::CommandMsg,
    std::net::SocketAddr,
)> {
    use exo_testbed::wire::protocol::{authenticate, encode_hello_ack};
    let (n, host) = rig.recv_from(rx).ok()?;
    match decode(&rx[..n]) {
        Ok(Datagram::Hello(h, nonce)) => {
            let auth = SessionAuth::new(test_key(), nonce, [0x11; 16]);
            let mut buf = [0u8; MAX_LEN];
            let len = encode_hello_ack(&mut buf, 0, 0, h.seq, &auth);
            FAKE_SESSION.with(|s| *s.borrow_mut() = Some(auth));
            rig.send_to(&buf[..len], host).unwrap();
            None
        }
        Ok(Datagram::Command(h, c)) => {
            authenticate(&rx[..n], &fake_session()).ok()?;
            Some((h, c, host))
        }
        _ => None,
    }
}

/// A healthy measurement datagram of a fake rig: drives enabled, sensors
/// valid, angles `theta`, nothing else.
fn healthy_reply(ack: u32, tick: u32, theta: [f32; 2], seq: u32, ts: u64) -> Vec<u8> {
    let m = MeasurementMsg {
        ack,
        tick,
        status: STATUS_DRIVES_ENABLED | STATUS_ENCODERS_VALID | STATUS_FORCE_VALID,
        theta,
        theta_dot: [0.0; 2],
        tau_hr: [0.0; 2],
        foot_force: 0.0,
    };
    let mut buf = [0u8; MAX_LEN];
    let n = encode_measurement(&mut buf, seq, ts, &m, &fake_session());
    buf[..n].to_vec()
}

/// A fake rig's answer to a drives-off poll: drives disabled, encoders
/// valid, stamped later than any test's rig clock (2⁶³ µs), so that the
/// host confirms the drives off at once instead of polling out its bound.
fn off_reply(ack: u32, tick: u32, seq: u32) -> Vec<u8> {
    let m = MeasurementMsg {
        ack,
        tick,
        status: STATUS_ENCODERS_VALID,
        theta: [0.0; 2],
        theta_dot: [0.0; 2],
        tau_hr: [0.0; 2],
        foot_force: 0.0,
    };
    let mut buf = [0u8; MAX_LEN];
    let n = encode_measurement(&mut buf, seq, 1 << 63, &m, &fake_session());
    buf[..n].to_vec()
}

/// A fake rig on loopback. For each poll (its header, its command, the
/// number of polls answered so far) `answer` returns the datagrams to
/// send back, none to leave it unanswered; commands without REQUEST are
/// only heard. It ends when the host sends drives off after two answered
/// polls (the end of a run), answering the first drives-off poll with
/// its drives off ([`off_reply`]), or after 10 s.
fn fake_rig(
    mut answer: impl FnMut(
            &exo_testbed::wire::protocol::Header,
            &exo_testbed::wire::protocol::CommandMsg,
            u32,
        ) -> Vec<Vec<u8>>
        + Send
        + 'static,
) -> (std::net::SocketAddr, std::thread::JoinHandle<()>) {
    use exo_testbed::wire::protocol::{FLAG_ENABLE, FLAG_REQUEST};
    let rig = UdpSocket::bind("127.0.0.1:0").unwrap();
    rig.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let addr = rig.local_addr().unwrap();
    let fake = std::thread::spawn(move || {
        let mut rx = [0u8; 256];
        let mut answered = 0u32;
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            let Some((h, c, host)) = next_command(&rig, &mut rx) else {
                continue;
            };
            if c.flags & FLAG_ENABLE == 0 && answered > 1 {
                // The host's confirming polls follow its drives-off burst.
                let until = Instant::now() + Duration::from_millis(200);
                let mut poll = (c.flags & FLAG_REQUEST != 0).then_some((h, c, host));
                while poll.is_none() && Instant::now() < until {
                    poll =
                        next_command(&rig, &mut rx).filter(|(_, c, _)| c.flags & FLAG_REQUEST != 0);
                }
                if let Some((h, c, host)) = poll {
                    let _ = rig.send_to(&off_reply(h.seq, c.tick, answered + 1), host);
                }
                break;
            }
            if c.flags & FLAG_REQUEST == 0 {
                continue;
            }
            let out = answer(&h, &c, answered);
            if !out.is_empty() {
                answered += 1;
            }
            for d in out {
                rig.send_to(&d, host).unwrap();
            }
        }
    });
    (addr, fake)
}

/// A `testbed rig-emulator` child on a free loopback port, killed if the
/// test ends early; it also ends by itself (--duration, and `idle` s after
/// the host goes silent: [`EmulatorProc::finish`] waits that long).
struct EmulatorProc {
    child: Child,
    port: u16,
    first_line: String,
}

impl EmulatorProc {
    fn start(scenario: &str, faults: &[&str], idle: f64) -> Self {
        let mut args = vec![
            "rig-emulator".to_string(),
            "--listen".into(),
            "127.0.0.1:0".into(),
            "--scenario".into(),
            repo(scenario).display().to_string(),
            "--duration".into(),
            "30".into(),
            "--idle".into(),
            idle.to_string(),
            "--key-file".into(),
            test_key_file().display().to_string(),
        ];
        for f in faults {
            args.push("--fault".into());
            args.push(f.to_string());
        }
        let mut child = common::testbed_command()
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("emulator starts");
        let mut line = String::new();
        BufReader::new(child.stdout.as_mut().unwrap())
            .read_line(&mut line)
            .unwrap();
        let port = line
            .split("udp://127.0.0.1:")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|p| p.parse().ok())
            .unwrap_or_else(|| {
                let mut err = String::new();
                let _ = child.stderr.take().map(|mut e| e.read_to_string(&mut err));
                panic!("no port in the emulator's first line: {line:?}; stderr: {err}")
            });
        Self {
            child,
            port,
            first_line: line,
        }
    }

    /// Waits for the emulator to end by itself (at most 10 s); its output.
    fn finish(mut self) -> String {
        let deadline = Instant::now() + Duration::from_secs(10);
        while self.child.try_wait().unwrap().is_none() {
            assert!(
                Instant::now() < deadline,
                "the emulator did not end by itself"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        let mut out = self.first_line.clone();
        self.child
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut out)
            .unwrap();
        out
    }
}

impl Drop for EmulatorProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// What one deploy against the emulator gave.
struct Deployed {
    code: i32,
    stderr: String,
    summary: serde_json::Value,
    log: String,
    dir: std::path::PathBuf,
    /// Every datagram the rig took from the host, in order.
    datagrams: Vec<Vec<u8>>,
    /// What `deploy` returned, when it ran.
    report: Option<exo_testbed::deploy::DeployReport>,
}

/// Runs `rig-loopback.toml`'s TSC-LADRC in lock-step against the emulated
/// rig with `faults`.
fn deploy(name: &str, faults: &[&str]) -> Deployed {
    let scenario = repo("scenarios/rig-loopback.toml");
    deploy_with(name, &scenario, &scenario, faults)
}

fn deploy_with(
    name: &str,
    host: &std::path::Path,
    rig: &std::path::Path,
    faults: &[&str],
) -> Deployed {
    deploy_controller(name, host, rig, faults, "tsc-ladrc", false)
}

/// A lock-step clock that raises the operator's signals `at` their loop
/// times, s, as a terminal would.
struct Interrupting {
    inner: crate::harness::LockstepClock,
    h: f64,
    ticks: u64,
    at: Vec<(f64, exo_testbed::runtime::Signal)>,
    operator: exo_testbed::runtime::OperatorStop,
}

impl exo_testbed::runtime::Clock for Interrupting {
    fn missed_deadlines(&self) -> u64 {
        self.inner.missed_deadlines()
    }

    fn start(&mut self) {
        self.inner.start();
        self.ticks = 0;
    }

    fn tick(&mut self) -> exo_testbed::runtime::Tick {
        self.ticks += 1;
        let t = self.ticks as f64 * self.h;
        for &(at, signal) in &self.at {
            if (t - at).abs() < self.h / 2.0 {
                self.operator.raise(signal);
            }
        }
        self.inner.tick()
    }

    fn before_read(&mut self) -> Option<exo_testbed::runtime::Tick> {
        self.inner.before_read()
    }
}

thread_local! {
    /// The signals the next [`deploy_controller`] on this thread raises.
    static SIGNALS: std::cell::RefCell<Vec<(f64, exo_testbed::runtime::Signal)>> =
        const { std::cell::RefCell::new(Vec::new()) };
    /// The host stalls of the next [`deploy_controller`] on this thread:
    /// (tick, seconds, where), [`crate::harness::LockstepClock::stall`]
    /// or, after the wake, [`crate::harness::LockstepClock::stall_after_wake`].
    static STALLS: std::cell::RefCell<Vec<(u64, f64, StallAt)>> =
        const { std::cell::RefCell::new(Vec::new()) };
    /// A signal the next [`deploy_controller`] on this thread raises when
    /// the host link's virtual time reaches the given s (before and
    /// during the session's start too, where the loop has no tick).
    static RAISE_ON_LINK: std::cell::Cell<Option<(f64, exo_testbed::runtime::Signal)>> =
        const { std::cell::Cell::new(None) };
    /// The network between host and rig of the next [`deploy_controller`]
    /// on this thread ([`crate::harness::Network`]).
    static NETWORK: std::cell::RefCell<Option<crate::harness::Network>> =
        const { std::cell::RefCell::new(None) };
}

/// `deploy::deploy` of scenario `host` with `controller`, in lock-step
/// with an emulator of scenario `rig` and `faults` (as `testbed
/// rig-emulator --scenario rig --fault ...` would run it); the outcome as
/// `testbed deploy` reports it: its exit code, its error, summary.json,
/// the run CSV in `tmp(name)`, and the emulator's log with its last line.
fn deploy_controller(
    name: &str,
    host: &std::path::Path,
    rig: &std::path::Path,
    faults: &[&str],
    controller: &str,
    record: bool,
) -> Deployed {
    // Never beside a real-time test: those measure wall time, which a
    // CPU-bound run beside them would steal. Beside other lock-step runs.
    let _shared = lockstep_only();
    use crate::harness::{Lockstep, SharedLog};
    use exo_testbed::deploy::{deploy, Clocks, DeployController, Deployment, Pacing};
    use exo_testbed::rig::emulator::rig_side;
    use exo_testbed::rig::{Emulator, EmulatorConfig, InjectedFault};
    use exo_testbed::runtime::{OperatorStop, Stop};
    use exo_testbed::scenario::{ControllerName, Scenario};
    let model = common::model();
    let rig_sc = rig_side(Scenario::from_file(rig).unwrap());
    let faults: Vec<InjectedFault> = faults.iter().map(|f| f.parse().unwrap()).collect();
    let plant =
        exo_testbed::setup::build_plant(&rig_sc, &model, &common::reference(&rig_sc)).unwrap();
    let log = SharedLog::default();
    let emulator = Emulator::new(
        plant,
        EmulatorConfig {
            period: rig_sc.time.sample_time,
            physics_dt: rig_sc.plant.physics_dt,
            spec: rig_sc.rig.clone(),
            faults,
            duration: None,
            idle: exo_testbed::rig::emulator::SESSION_IDLE,
            seed: rig_sc.sensors.seed,
            key: test_key(),
            max_watchdog: exo_testbed::rig::emulator::MAX_WATCHDOG,
        },
        Box::new(log.clone()),
    );
    let lockstep = Lockstep::new(emulator).unwrap();
    if let Some(network) = NETWORK.with(|n| n.borrow_mut().take()) {
        lockstep.network(network);
    }
    let dir = tmp(name);
    let sc = Scenario::from_file(host).unwrap();
    let reference = common::reference(&sc);
    let kind = ControllerName::new(controller).expect("a controller's name");
    let operator = OperatorStop::new();
    let stalled = STALLS.with(|s| s.take()).into_iter().fold(
        lockstep.clock(sc.time.sample_time),
        |c, (k, secs, at)| match at {
            StallAt::Sleep => c.stall(k, secs),
            StallAt::AfterWake => c.stall_after_wake(k, secs),
        },
    );
    let mut clock = Interrupting {
        inner: stalled,
        h: sc.time.sample_time,
        ticks: 0,
        at: SIGNALS.with(|s| s.take()),
        operator: operator.clone(),
    };
    let every = if record {
        exo_testbed::record::record_every(sc.time.sample_time, 100.0).unwrap()
    } else {
        0
    };
    let result = deploy(
        &Deployment {
            scenario: &sc,
            model: &model,
            reference: &reference,
            addr: lockstep.addr(),
            pose_every: every,
        },
        DeployController::Named(kind),
        Pacing {
            clocks: Clocks::Virtual {
                time: match RAISE_ON_LINK.with(|r| r.take()) {
                    Some((at, signal)) => Box::new(RaisingTime {
                        inner: lockstep.time(),
                        at,
                        signal,
                        operator: operator.clone(),
                        raised: std::cell::Cell::new(false),
                    }),
                    None => Box::new(lockstep.time()),
                },
                clock: &mut clock,
            },
            operator,
            log: Some(dir.join(format!("run-{controller}.csv"))),
            key: test_key(),
        },
    );
    drop(clock);
    let (emulated, datagrams) = lockstep.finish(1.5).unwrap();
    let log = format!("{}{emulated}\n", log.text());
    let (code, stderr, summary, report) = match result {
        Err(e) => (
            e.exit_code() as i32,
            e.to_string(),
            serde_json::Value::Null,
            None,
        ),
        Ok(r) => {
            let mut summary = exo_testbed::summary::Summary::new(
                &sc.name,
                "rig",
                sc.disturbance.load.name(),
                std::slice::from_ref(&r.run),
            );
            summary.rig = Some(r.rig.clone());
            let json = serde_json::from_str(&summary.to_json()).unwrap();
            if record {
                let ctx = exo_testbed::record::RunRecording {
                    model: &model,
                    scenario: &sc,
                    every,
                };
                let rrd = dir.join(format!("run-{controller}.rrd"));
                exo_testbed::record::write_run(&rrd, &ctx, &r.run, &summary.to_json()).unwrap();
            }
            std::fs::write(
                dir.join(format!("run-{controller}.csv")),
                exo_testbed::summary::csv(&r.run),
            )
            .unwrap();
            let unconfirmed = r.rig.link.drives_off.is_some_and(|d| !d.confirmed);
            let (code, why) = match &r.run.stop {
                _ if unconfirmed => (3, "drives off not confirmed".to_string()),
                Some(s @ Stop::Operator { signal, .. }) => (128 + signal.number(), s.to_string()),
                Some(s) => (1, s.to_string()),
                None => (0, String::new()),
            };
            (code, why, json, Some(r))
        }
    };
    Deployed {
        code,
        stderr,
        summary,
        log,
        dir,
        datagrams,
        report,
    }
}

/// The drives-off commands the rig accepted after the drives were on (its
/// last line): every stop, whatever its path, sends `OFF_REPEATS`.
fn drives_off_received(log: &str) -> u32 {
    log.split("drives-off commands after the drives were on ")
        .nth(1)
        .and_then(|r| r.split(',').next()?.trim().parse().ok())
        .unwrap_or_else(|| panic!("no drives-off count in\n{log}"))
}

fn assert_drives_off_once(log: &str) {
    use exo_testbed::rig::udp::OFF_REPEATS;
    assert_eq!(drives_off_received(log), OFF_REPEATS, "{log}");
}

/// The emulator's log time of the first line containing `what`, s.
fn log_time(log: &str, what: &str) -> Option<f64> {
    log.lines().find(|l| l.contains(what)).and_then(|l| {
        l.trim_start_matches("t=")
            .split_whitespace()
            .next()?
            .parse()
            .ok()
    })
}

fn rmse(summary: &serde_json::Value, joint: &str) -> f64 {
    summary["runs"][0]["joints"][joint]["rmse"]
        .as_f64()
        .unwrap()
}

/// Each joint's RMSE in `run`'s summary at most `factor` times its RMSE in
/// `reference`'s (both summary.json), both printed; `what` names the
/// comparison in the message.
fn assert_rmse_within(
    reference: &serde_json::Value,
    run: &serde_json::Value,
    factor: f64,
    what: &str,
) {
    for j in ["hip", "knee"] {
        let (a, b) = (rmse(reference, j), rmse(run, j));
        eprintln!(
            "{what}, {j}: RMSE {b:.5} rad against {a:.5} ({:.2}x)",
            b / a
        );
        assert!(b <= factor * a, "{what}, {j}: RMSE {b} over {factor} x {a}");
    }
}

/// Waits (at most 10 s) until `csv`, a deploy's streamed run log, holds
/// its header and a first sample: the loop has begun.
fn wait_for_a_streamed_row(csv: &std::path::Path) {
    let deadline = Instant::now() + Duration::from_secs(10);
    while std::fs::read_to_string(csv).map_or(0, |t| t.lines().count()) < 2 {
        assert!(Instant::now() < deadline, "no row streamed");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The run CSV's rows: (t, tau_hip, tau_knee).
fn csv_rows(dir: &std::path::Path) -> Vec<(f64, f64, f64)> {
    std::fs::read_to_string(dir.join("run-tsc-ladrc.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<f64> = l
                .split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect();
            (c[0], c[7], c[8])
        })
        .collect()
}

const H: f64 = 0.01;

/// `testbed run` of rig-loopback.toml's TSC-LADRC in simulation, into
/// `tmp(name)`: its summary, what the deploys are compared with.
fn simulated(name: &str) -> serde_json::Value {
    // A simulation: deterministic beside anything, but not beside a
    // real-time test, whose wall time it would steal.
    let _shared = lockstep_only();
    let dir = tmp(name);
    let out = crate::common::testbed(&[
        "run",
        "--scenario",
        &repo("scenarios/rig-loopback.toml").display().to_string(),
        "--controller",
        "tsc-ladrc",
        "--no-record",
        "--out",
        &dir.display().to_string(),
    ]);
    crate::common::ok(&out);
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

thread_local! {
    /// The tick at which the next [`loop_on_fake`] on this thread raises
    /// the operator's SIGINT (a controlled stop), if any.
    static FAKE_SIGINT_AT: std::cell::Cell<Option<usize>> = const { std::cell::Cell::new(None) };
    /// The next [`loop_on_fake`]'s plan is over `rig-loopback.toml`'s deck
    /// (its controlled stop then checks its move's clearance).
    static FAKE_DECK: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// A wall clock that raises the operator's SIGINT at its tick `at`.
struct SigintClock {
    inner: exo_testbed::runtime::WallClock,
    at: Option<usize>,
    ticks: usize,
    operator: exo_testbed::runtime::OperatorStop,
}

impl exo_testbed::runtime::Clock for SigintClock {
    fn start(&mut self) {
        self.inner.start();
    }
    fn tick(&mut self) -> exo_testbed::runtime::Tick {
        self.ticks += 1;
        if self.at == Some(self.ticks) {
            self.operator.raise(exo_testbed::runtime::Signal::Int);
        }
        self.inner.tick()
    }
    fn missed_deadlines(&self) -> u64 {
        self.inner.missed_deadlines()
    }
    fn before_read(&mut self) -> Option<exo_testbed::runtime::Tick> {
        self.inner.before_read()
    }
}

/// What [`loop_on_fake`] gave: the loop's outcome, the link's counts, and
/// the allocations made on the loop's thread during `run_loop`.
struct OnFake {
    out: exo_testbed::runtime::LoopOutcome,
    stats: exo_testbed::rig::LinkStats,
    allocations: u64,
}

/// `cycles` of `run_loop` at 2 ms (the rig backend, TSC-LADRC, the
/// monitor, a wall clock) against the fake rig at `addr`, whose thread it
/// joins; the host's watchdog trips after `watchdog_periods` silent ones.
fn loop_on_fake(
    (addr, fake): (std::net::SocketAddr, std::thread::JoinHandle<()>),
    cycles: usize,
    watchdog_periods: u32,
) -> OnFake {
    use exo_testbed::runtime::{run_loop_with, Backend, LoopParts, Plan, WallClock};
    use exo_testbed::scenario::ControllerName;
    use exo_testbed::setup::{build_controller, build_monitor};
    let sc = common::scenario("rig-loopback");
    let model = common::model();
    let reference = common::reference(&sc);
    let h = 0.002;
    let mut backend = UdpRig::connect(UdpRigConfig {
        addr,
        period: h,
        spec: RigSpec {
            reply_timeout: 0.8,
            watchdog_periods,
            ..RigSpec::default()
        },
        expected_ticks: cycles,
        motors: [None, None],
        key: test_key(),
    })
    .unwrap();
    let mut controller = build_controller(&ControllerName::TSC_LADRC, &sc, &model).unwrap();
    let mut monitor = build_monitor(&sc, &model);
    let mut plan = Plan::trajectory(h, &reference, cycles as f64 * h);
    if FAKE_DECK.with(|d| d.take()) {
        let deck = exo_testbed::runtime::Deck::new(&model, 0.02, sc.ankle.rest_angle);
        plan = plan.over_deck(deck);
    }
    let operator = exo_testbed::runtime::OperatorStop::new();
    let at = FAKE_SIGINT_AT.with(|a| a.take());
    let mut clock = SigintClock {
        inner: WallClock::new(h),
        at,
        ticks: 0,
        operator: operator.clone(),
    };
    // The deploy's streamed log too: its writer thread allocates, the
    // loop's thread must not.
    let log = tmp(&format!("rig-fake-{cycles}-{at:?}")).join("run.csv");
    let room = cycles + plan.stop_capacity() + 16;
    let mut stream = exo_testbed::deploy::stream::LogStream::create(&log, room).unwrap();
    let before = ALLOCATIONS.with(|c| c.get());
    let out = run_loop_with(
        Backend::Hardware(&mut backend),
        LoopParts {
            controller: controller.as_mut(),
            monitor: &mut monitor,
            reference: &reference,
            plan: &plan,
            pose_every: 0,
        },
        &mut clock,
        &operator,
        Some(&mut stream),
    )
    .unwrap();
    let allocations = ALLOCATIONS.with(|c| c.get()) - before;
    assert_eq!(stream.finish().unwrap(), out.trace.t.len() as u64);
    let stats = backend.stats();
    drop(backend);
    fake.join().unwrap();
    OnFake {
        out,
        stats,
        allocations,
    }
}

/// The shipped loopback scenario, shortened to 1 s of trajectory (and its
/// 1 s ramps), with `extra` appended; written into `dir`.
fn short_scenario(dir: &std::path::Path, file: &str, extra: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(repo("scenarios/rig-loopback.toml"))
        .unwrap()
        .replace("duration = 3.0", "duration = 1.0");
    assert!(text.contains("duration = 1.0"));
    let path = dir.join(file);
    std::fs::write(&path, format!("{text}\n{extra}")).unwrap();
    path
}

const CURRENT: &str =
    "[rig.current]\ntorque_constant = [0.07, 0.07]\ngear_ratio = [100.0, 100.0]\n";

/// A fake rig answering every poll healthily at rest, its timestamp for
/// reply `n` (1, 2, ...) from `ts`.
fn clocked_rig(ts: fn(u32) -> u64) -> (std::net::SocketAddr, std::thread::JoinHandle<()>) {
    fake_rig(move |h, c, answered| {
        let seq = answered + 1;
        vec![healthy_reply(h.seq, c.tick, [0.0, -0.1], seq, ts(seq))]
    })
}

/// `cycles` of the loop at 2 ms against a rig with the timestamps `ts`;
/// 40 ms of silence before the host's watchdog trips (a machine stall of a
/// few ms is not what these tests are about).
fn run_against(
    ts: fn(u32) -> u64,
    cycles: usize,
) -> (
    exo_testbed::runtime::LoopOutcome,
    exo_testbed::rig::LinkStats,
) {
    let r = loop_on_fake(clocked_rig(ts), cycles, 20);
    (r.out, r.stats)
}

/// `base` as a voltage rig (`[rig] voltage`), both joints the EC 90 flat
/// through a harmonic drive 100 with voltage drives, the drive train in
/// the controllers' model: `dir/voltage.toml`.
fn voltage_scenario(dir: &std::path::Path, base: &std::path::Path) -> std::path::PathBuf {
    let mut text = std::fs::read_to_string(base).unwrap();
    assert!(text.contains("lock_memory = true"));
    text = text.replacen(
        "lock_memory = true",
        "lock_memory = true\nvoltage = true",
        1,
    );
    for j in ["hip", "knee"] {
        text += &format!(
            "[actuator.{j}]\nkind = \"motor\"\nmotor = \"ec90-flat-90w-24v\"\ngear = \"harmonic-drive-100\"\ndrive = \"voltage\"\ncommand = \"converted\"\nin_controller_model = true\n"
        );
    }
    let sc = dir.join("voltage.toml");
    std::fs::write(&sc, &text).unwrap();
    sc
}

/// `testbed deploy` of `rig-loopback.toml`'s first controller to the rig
/// at `url`, into `out`: the command, to spawn.
fn deploy_process(url: &str, out: &std::path::Path) -> Command {
    deploy_process_of(url, out, &repo("scenarios/rig-loopback.toml"))
}

/// `rig-loopback.toml` with a host that waits out 0.2 s of silence
/// (`[rig] watchdog_periods = 20`) and 80 % of each period for a reply,
/// written into `dir`: for the real-time tests about something else than
/// the link's timing (a signal, `kill -9`, another implementation), which
/// a stall of this shared machine (the emulator's physics 12.9 ms behind,
/// a Python interpreter paused) must not turn into a link-lost stop. With
/// `rig_too`, the rig also waits out 0.2 s without a command (`[rig]
/// rig_watchdog_periods = 20`): for a test about the log, where the rig's
/// watchdog tripping on a stall before the test's own stop (once in 15
/// runs with two CPU hogs, at 50 ms: "the rig's watchdog disabled its
/// drives" 0.58 s in) would end the run first.
fn lenient_loopback(dir: &std::path::Path, rig_too: bool) -> std::path::PathBuf {
    let mut edits = vec![
        ("\nreply_timeout = 0.3 ", "\nreply_timeout = 0.8 "),
        ("\nwatchdog_periods = 2 ", "\nwatchdog_periods = 20 "),
    ];
    if rig_too {
        edits.push((
            "\nrig_watchdog_periods = 5 ",
            "\nrig_watchdog_periods = 20 ",
        ));
    }
    let mut text = std::fs::read_to_string(repo("scenarios/rig-loopback.toml")).unwrap();
    for (from, to) in edits {
        text = text.replace(from, to);
        assert!(text.contains(to), "{to:?} not in rig-loopback.toml");
    }
    let p = dir.with_extension("toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// [`deploy_process`] of another scenario.
fn deploy_process_of(url: &str, out: &std::path::Path, scenario: &std::path::Path) -> Command {
    let mut c = common::testbed_command();
    c.args(["deploy", "--rig", url, "--scenario"])
        .arg(scenario)
        .arg("--key-file")
        .arg(test_key_file())
        .arg("--out")
        .arg(out);
    c
}

/// The largest torque step between two consecutive samples of a run's
/// CSV in `dir`, N·m (either joint).
fn largest_step(dir: &std::path::Path) -> f64 {
    let rows = csv_rows(dir);
    rows.windows(2)
        .map(|w| (w[1].1 - w[0].1).abs().max((w[1].2 - w[0].2).abs()))
        .fold(0.0, f64::max)
}

/// Every command the host sent, decoded: (flags, values).
fn commands(d: &Deployed) -> Vec<(u8, [f32; 2])> {
    d.datagrams
        .iter()
        .filter_map(|b| match decode(b) {
            Ok(Datagram::Command(_, c)) => Some((c.flags, c.value)),
            _ => None,
        })
        .collect()
}

/// The first sample at or after 2.0 s of loop time.
fn k0_of(tr: &exo_testbed::trace::Trace) -> usize {
    tr.t.iter().position(|t| *t >= 2.0).unwrap()
}

/// Where in a period a lock-step host stall lands.
#[derive(Debug, Clone, Copy, PartialEq)]
enum StallAt {
    /// In the clock's sleep, past the tick's deadline.
    Sleep,
    /// Right after the tick woke, before the loop's read.
    AfterWake,
}

/// `rig-loopback.toml`'s `controller` in lock-step, the host frozen
/// `stalls` ((tick, seconds)) at `at` while the rig's time goes on.
fn deploy_stalled(name: &str, controller: &str, stalls: &[(u64, f64)], at: StallAt) -> Deployed {
    STALLS.with(|s| *s.borrow_mut() = stalls.iter().map(|&(k, secs)| (k, secs, at)).collect());
    let scenario = repo("scenarios/rig-loopback.toml");
    deploy_controller(name, &scenario, &scenario, &[], controller, false)
}

/// The host link's lock-step time, raising the operator's `signal` once
/// its virtual time reaches `at` s.
struct RaisingTime {
    inner: crate::harness::LockstepTime,
    at: f64,
    signal: exo_testbed::runtime::Signal,
    operator: exo_testbed::runtime::OperatorStop,
    raised: std::cell::Cell<bool>,
}

impl std::fmt::Debug for RaisingTime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "RaisingTime({:?} at {} s)", self.inner, self.at)
    }
}

impl exo_testbed::rig::time::LinkTime for RaisingTime {
    fn now(&self) -> f64 {
        let now = self.inner.now();
        if now >= self.at && !self.raised.replace(true) {
            self.operator.raise(self.signal);
        }
        now
    }
    fn wait_readable(&mut self, socket: &UdpSocket, timeout: f64) -> std::io::Result<bool> {
        self.inner.wait_readable(socket, timeout)
    }
    fn sleep(&mut self, secs: f64) {
        self.inner.sleep(secs)
    }
    fn sent(&mut self) {
        self.inner.sent()
    }
    fn received(&mut self) {
        self.inner.received()
    }
}

/// `rig-loopback.toml`'s TSC-LADRC in lock-step against a rig with
/// `faults`, the operator's `signal` raised when the host link's virtual
/// time reaches `at` s.
fn deploy_raising(
    name: &str,
    faults: &[&str],
    at: f64,
    signal: exo_testbed::runtime::Signal,
) -> Deployed {
    RAISE_ON_LINK.with(|r| r.set(Some((at, signal))));
    deploy(name, faults)
}

/// `rig-loopback.toml`'s TSC-LADRC in lock-step, the host's datagrams
/// through `network`.
fn deploy_through(name: &str, network: crate::harness::Network) -> Deployed {
    NETWORK.with(|n| *n.borrow_mut() = Some(network));
    deploy(name, &[])
}

/// [`deploy`] with the operator's `signals` raised at their loop times.
fn deploy_signalled(name: &str, signals: &[(f64, exo_testbed::runtime::Signal)]) -> Deployed {
    SIGNALS.with(|s| *s.borrow_mut() = signals.to_vec());
    deploy(name, &[])
}

/// A host whose datagrams the socket refuses (nothing listens on the
/// rig's port: loopback answers port unreachable) says so: the link error
/// counts the refused sends, and `LinkStats::send_failures` has them. A
/// deploy that failed with "did not report its drives enabled" while its
/// polls never left the host had said only "401 polls, 2 replies".
#[test]
fn refused_sends_are_counted_and_named_in_the_link_error() {
    let addr = {
        let probe = UdpSocket::bind("127.0.0.1:0").unwrap();
        probe.local_addr().unwrap()
    }; // closed again: nothing listens there now
    let mut host = UdpRig::connect(UdpRigConfig {
        addr,
        period: 0.01,
        spec: RigSpec::default(),
        expected_ticks: 10,
        motors: [None, None],
        key: test_key(),
    })
    .unwrap();
    let t0 = Instant::now();
    let err = host.activate().unwrap_err().to_string();
    assert!(
        t0.elapsed() < Duration::from_secs(3),
        "bounded: {:?}",
        t0.elapsed()
    );
    let failures = host.stats().send_failures;
    assert!(failures > 0, "{err}");
    assert!(
        err.contains(&format!(
            "{failures} of the sends refused or full at the socket"
        )),
        "{err}"
    );
}
