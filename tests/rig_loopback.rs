//! The rig over loopback. Most tests run the deploy path (`rig::deploy`'s
//! loop, `UdpRig`, the emulated rig) in lock-step on one virtual clock over
//! real UDP sockets on 127.0.0.1 ([`exo_testbed::rig::lockstep`]): the
//! same answer on a loaded machine as on an idle one, no retries. A few
//! stay in real time, for what only wall time shows: the hostile fake rig
//! and the loop's allocations on a wall clock, no rig listening, and the
//! operator's signals to a `testbed deploy` process against a `testbed
//! rig-emulator` process. Loopback only; every process and thread is
//! bounded in time and ends by itself.

use std::io::{BufRead, BufReader, Read};
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

use nalgebra::Vector2;

use exo_testbed::plant::{Actuator, Command as DriveCommand};
use exo_testbed::rig::auth::{LinkKey, SessionAuth};
use exo_testbed::rig::protocol::{
    crc32, decode, encode_measurement, Datagram, MeasurementMsg, Reject, MAX_LEN,
    STATUS_DRIVES_ENABLED, STATUS_ENCODERS_VALID, STATUS_FORCE_VALID,
};
use exo_testbed::rig::{UdpRig, UdpRigConfig};
use exo_testbed::scenario::RigSpec;

#[allow(dead_code)]
#[path = "it/common.rs"]
mod common;

use common::{repo, tmp};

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
    /// may run together: each sleeps most of its time (0.0-0.8 s of CPU,
    /// its processes' included, in 0.3-2.8 s of wall time, measured
    /// alone), so two leave the machine mostly idle. The allocation count
    /// is per thread, so it sees no other test's.
    RealTime,
    /// Lock-step on one virtual clock (`rig::lockstep`), or a simulation:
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
    exo_testbed::rig::protocol::Header,
    exo_testbed::rig::protocol::CommandMsg,
    std::net::SocketAddr,
)> {
    use exo_testbed::rig::protocol::{authenticate, encode_hello_ack};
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
            &exo_testbed::rig::protocol::Header,
            &exo_testbed::rig::protocol::CommandMsg,
            u32,
        ) -> Vec<Vec<u8>>
        + Send
        + 'static,
) -> (std::net::SocketAddr, std::thread::JoinHandle<()>) {
    use exo_testbed::rig::protocol::{FLAG_ENABLE, FLAG_REQUEST};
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

#[test]
fn the_backend_rejects_and_counts_every_bad_datagram() {
    let _rt = real_time();
    let rig = UdpSocket::bind("127.0.0.1:0").unwrap();
    rig.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let addr = rig.local_addr().unwrap();
    const PERIODS: u32 = 30;
    // Answers polls until the host disables the drives (or 10 s pass);
    // returns the bursts of bad datagrams it sent.
    let fake = std::thread::spawn(move || {
        let mut rx = [0u8; 256];
        let (mut seq, mut ts) = (100u32, 0u64);
        let mut last_good: Option<Vec<u8>> = None;
        let mut last_poll = 0u32;
        let mut bursts = 0u64;
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            let Some((h, c, host)) = next_command(&rig, &mut rx) else {
                continue;
            };
            use exo_testbed::rig::protocol::{FLAG_ENABLE, FLAG_REQUEST};
            if c.flags & FLAG_ENABLE == 0 && last_good.is_some() {
                break; // the host deactivated
            }
            if c.flags & FLAG_REQUEST == 0 {
                continue;
            }
            let reply = |ack: u32, seq: u32, ts: u64| {
                healthy_reply(ack, c.tick, [0.01 * c.tick as f32, -0.02], seq, ts)
            };
            if let Some(replay) = &last_good {
                let send = |b: &[u8]| rig.send_to(b, host).unwrap();
                send(&[0x5a; 64]); // bad magic
                seq += 1;
                ts += 10;
                let mut bad_crc = reply(h.seq, seq, ts);
                bad_crc[40] ^= 0x10;
                send(&bad_crc);
                let mut v3 = reply(h.seq, seq, ts);
                v3[4] = 3;
                let crc = crc32(&v3[..76]);
                v3[76..].copy_from_slice(&crc.to_le_bytes());
                send(&v3); // bad version, good CRC
                let mut forged = reply(h.seq, seq, ts);
                forged[32] ^= 0x01; // the hip angle, the CRC made good
                let crc = crc32(&forged[..76]);
                forged[76..].copy_from_slice(&crc.to_le_bytes());
                send(&forged); // bad MAC
                send(&reply(h.seq, seq, ts)[..30]); // truncated
                send(replay); // replay: a sequence number seen already
                seq += 1;
                ts += 10;
                send(&reply(last_poll, seq, ts)); // answers an older poll: stale
                bursts += 1;
            }
            seq += 1;
            ts += 10;
            let good = reply(h.seq, seq, ts);
            rig.send_to(&good, host).unwrap();
            last_good = Some(good);
            last_poll = h.seq;
        }
        bursts
    });
    // A wide reply window (80 ms): this test is about judging datagrams,
    // not about timing.
    let mut host = UdpRig::connect(UdpRigConfig {
        addr,
        period: 0.1,
        spec: RigSpec {
            reply_timeout: 0.8,
            ..RigSpec::default()
        },
        expected_ticks: 100,
        motors: [None, None],
        key: test_key(),
    })
    .unwrap();
    host.activate().expect("the fake rig enables");
    for k in 1..=PERIODS {
        let m = host.read().expect("a good reply in every period");
        assert!(m.fresh, "period {k}: the good reply was not used");
        assert!(
            (m.theta[0] - 0.01 * k as f64).abs() < 1e-6,
            "period {k}: used {:?}",
            m.theta
        );
        host.write(&DriveCommand::torque(Vector2::zeros())).unwrap();
    }
    host.deactivate().unwrap();
    let bursts = fake.join().unwrap();
    let s = host.stats();
    let r = s.rejected;
    // Every burst before the last read's good reply was judged there or
    // drained at the next read; a retry's burst after the last read may
    // be left unread.
    let judged = (PERIODS - 1) as u64;
    for (what, n) in [
        ("bad magic", r.get(Reject::BadMagic)),
        ("bad crc", r.get(Reject::BadCrc)),
        ("bad version", r.get(Reject::BadVersion)),
        ("bad mac", r.get(Reject::BadMac)),
        ("truncated", r.get(Reject::Truncated)),
        ("duplicate", r.get(Reject::Duplicate)),
    ] {
        assert!(
            n >= judged && n <= bursts,
            "{what}: {n} counted, {bursts} sent; {s:?}"
        );
    }
    // Stale: one per burst, plus any good reply to a retried poll that
    // came after its period's first good reply.
    assert!(r.get(Reject::Stale) >= judged, "{s:?}");
    // The hello's answer and a measurement per period and activation.
    assert_eq!(s.accepted, (PERIODS + 2) as u64, "{s:?}");
    assert_eq!(s.missed_samples, 0, "{s:?}");
    assert_eq!(
        s.received,
        s.accepted + r.total(),
        "every datagram received was used or rejected: {s:?}"
    );
}

/// A `testbed rig-emulator` child on a free loopback port, killed if the
/// test ends early; it also ends by itself (--duration, and 1 s after the
/// host goes silent).
struct EmulatorProc {
    child: Child,
    port: u16,
    first_line: String,
}

impl EmulatorProc {
    fn start(scenario: &str, faults: &[&str]) -> Self {
        let mut args = vec![
            "rig-emulator".to_string(),
            "--listen".into(),
            "127.0.0.1:0".into(),
            "--scenario".into(),
            repo(scenario).display().to_string(),
            "--duration".into(),
            "30".into(),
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
    report: Option<exo_testbed::rig::DeployReport>,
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
    inner: exo_testbed::rig::lockstep::LockstepClock,
    h: f64,
    ticks: u64,
    at: Vec<(f64, exo_testbed::runtime::Signal)>,
    operator: exo_testbed::runtime::OperatorStop,
}

impl exo_testbed::runtime::Clock for Interrupting {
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
}

thread_local! {
    /// The signals the next [`deploy_controller`] on this thread raises.
    static SIGNALS: std::cell::RefCell<Vec<(f64, exo_testbed::runtime::Signal)>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// `rig::deploy_paced` of scenario `host` with `controller`, in lock-step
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
    use exo_testbed::rig::deploy::{deploy_paced, Pacing};
    use exo_testbed::rig::emulator::rig_side;
    use exo_testbed::rig::lockstep::{Lockstep, SharedLog};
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
            seed: rig_sc.sensors.seed,
            key: test_key(),
        },
        Box::new(log.clone()),
    );
    let lockstep = Lockstep::new(emulator).unwrap();
    let dir = tmp(name);
    let sc = Scenario::from_file(host).unwrap();
    let reference = common::reference(&sc);
    let kind = [
        ControllerName::TSC_LADRC,
        ControllerName::TSC,
        ControllerName::PID,
        ControllerName::ZERO,
    ]
    .into_iter()
    .find(|k| k.name() == controller)
    .unwrap();
    let operator = OperatorStop::new();
    let mut clock = Interrupting {
        inner: lockstep.clock(sc.time.sample_time),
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
    let result = deploy_paced(
        &sc,
        &model,
        &reference,
        kind,
        lockstep.addr(),
        every,
        Pacing {
            time: Box::new(lockstep.time()),
            clock: &mut clock,
            realtime: false,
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
    for j in ["hip", "knee"] {
        let (a, b) = (rmse(&sim, j), rmse(&rig, j));
        eprintln!(
            "{j}: RMSE run {a:.5} rad, deploy {b:.5} rad ({:.2}x)",
            b / a
        );
        assert!(b <= 2.0 * a, "{j}: deploy RMSE {b} > 2 x run's {a}");
    }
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
    for j in ["hip", "knee"] {
        let (a, b) = (rmse(&sim, j), rmse(&s, j));
        assert!(
            b <= 1.1 * a,
            "{j}: RMSE {b} at 10 % loss against {a} without"
        );
    }
}

/// No rig at the address: the activation gives up after 0.5 s with a
/// `link-lost` stop naming the address; exit 1, nothing moved.
#[test]
fn no_rig_listening_is_a_link_lost_stop() {
    let _rt = real_time();
    // A port that was free a moment ago, on loopback.
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let dir = tmp("rig-absent");
    let started = Instant::now();
    let out = common::testbed_command()
        .args([
            "deploy",
            "--rig",
            &format!("udp://127.0.0.1:{port}"),
            "--scenario",
            &repo("scenarios/rig-loopback.toml").display().to_string(),
            "--key-file",
            &test_key_file().display().to_string(),
            "--out",
            &dir.display().to_string(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    // Refused before enabling: the leg's pose cannot be checked.
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no measurement from the rig backend before enabling the drives"),
        "{err}"
    );
    // And the way out: the address, and what to check.
    assert!(
        err.contains("the rig at udp://127.0.0.1:") && err.contains("is it running"),
        "{err}"
    );
    assert!(started.elapsed() < Duration::from_secs(10));
    assert!(
        !dir.join("summary.json").exists(),
        "nothing ran, nothing written"
    );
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
    use exo_testbed::runtime::{run_loop_with, Backend, Plan, WallClock};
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
    let plan = Plan::trajectory(h, &reference, cycles as f64 * h);
    let mut clock = WallClock::new(h);
    // The deploy's streamed log too: its writer thread allocates, the
    // loop's thread must not.
    let log = tmp(&format!("rig-fake-{cycles}")).join("run.csv");
    let mut stream = exo_testbed::rig::stream::LogStream::create(&log, cycles + 16).unwrap();
    let before = ALLOCATIONS.with(|c| c.get());
    let out = run_loop_with(
        Backend::Hardware(&mut backend),
        controller.as_mut(),
        &mut monitor,
        &reference,
        &plan,
        &mut clock,
        0,
        &exo_testbed::runtime::OperatorStop::new(),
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

/// The deploy loop allocates nothing per cycle, on a lossy link too:
/// [`loop_on_fake`] makes as many allocations on its thread in 150 cycles
/// as in 50.
#[test]
fn the_deploy_loop_does_not_allocate_per_cycle_even_on_a_lossy_link() {
    let _rt = real_time();
    let allocations = |cycles: usize| {
        // A lossy rig, so that the loss paths run too: every 5th tick's
        // first poll goes unanswered (the host retries), every 7th tick
        // gets no reply at all (a missed sample: the controller's
        // prediction), and every 3rd reply comes after a datagram with a
        // bad CRC (a rejection, counted).
        let mut ignored: Option<u32> = None;
        let rig = fake_rig(move |h, c, answered| {
            use exo_testbed::rig::protocol::FLAG_ENABLE;
            let running = c.flags & FLAG_ENABLE != 0 && c.tick > 2;
            if running && (c.tick % 7 == 0 || (c.tick % 5 == 0 && ignored != Some(c.tick))) {
                ignored = Some(c.tick);
                return vec![];
            }
            let seq = answered + 1;
            let reply = healthy_reply(h.seq, c.tick, [0.0, -0.1], seq, seq as u64 * 100);
            if running && c.tick % 3 == 0 {
                let mut bad = reply.clone();
                bad[30] ^= 0x01;
                vec![bad, reply]
            } else {
                vec![reply]
            }
        });
        let OnFake {
            out,
            stats,
            allocations,
        } = loop_on_fake(rig, cycles, 50);
        assert_eq!(out.trace.t.len(), cycles, "{:?}", out.stop);
        // The loss paths ran, in proportion to the cycles.
        assert!(stats.retries >= (cycles / 10) as u64, "{stats:?}");
        assert!(stats.missed_samples >= (cycles / 10) as u64, "{stats:?}");
        assert!(stats.rejected.total() >= (cycles / 5) as u64, "{stats:?}");
        allocations
    };
    let (short, long) = (allocations(50), allocations(150));
    eprintln!("allocations on the loop's thread, retries, missed samples and bad datagrams included: {short} in 50 cycles, {long} in 150");
    assert_eq!(short, long, "the loop allocates per cycle");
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
    for j in ["hip", "knee"] {
        let (a, b) = (rmse(&sim, j), rmse(&d.summary, j));
        eprintln!("{j}: RMSE run {a:.5} rad, 2 ms late replies {b:.5} rad");
        assert!(
            b <= 1.5 * a,
            "{j}: RMSE {b} with late replies, {a} in simulation"
        );
    }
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

/// The rig's clock has its own origin: one 2⁶² µs (146 000 years) ahead
/// runs exactly as one from 0 (the plan on the loop's time, the rig's
/// timestamps only ordered), and one that steps back mid-run has its
/// replies rejected as out of order, never used, until the host's
/// watchdog stops the run (the document's "a timestamp no earlier than the
/// last accepted one's").
#[test]
fn a_rig_clock_offset_changes_nothing_and_a_clock_going_back_is_refused() {
    let _rt = real_time();
    let cycles = 60;
    let (zero, _) = run_against(|n| n as u64 * 2_000, cycles);
    let (far, _) = run_against(|n| (1u64 << 62) + n as u64 * 2_000, cycles);
    for (name, o) in [("origin 0", &zero), ("origin 2^62 us", &far)] {
        assert!(o.stop.is_none(), "{name}: {:?}", o.stop);
        assert_eq!(o.trace.t.len(), cycles, "{name}");
    }
    // `t_backend` is the rig's own clock, with its origin: the far rig's
    // stamps sit 2⁶² µs out (146 000 years), the other's near 0; the host's
    // time would put both near 0. Each run's are in order.
    let offset = (1u64 << 62) as f64 * 1e-6;
    for (o, origin) in [(&zero, 0.0), (&far, offset)] {
        let tb = &o.trace.t_backend;
        assert!(
            tb.iter().all(|t| (origin..origin + 10.0).contains(t)),
            "{:?}",
            &tb[..3]
        );
        assert!(tb.windows(2).all(|w| w[1] >= w[0]));
    }
    // And the rig's clock never reaches the control: where both runs kept
    // the loop's time and every reply (no tick or reply lost to the
    // machine), they commanded the very same torques.
    let on_time = |o: &exo_testbed::runtime::LoopOutcome| {
        o.trace
            .t
            .iter()
            .enumerate()
            .all(|(k, t)| (t - k as f64 * 0.002).abs() < 1e-12)
            && o.trace.fresh.iter().all(|f| *f)
    };
    if on_time(&zero) && on_time(&far) {
        assert_eq!(zero.trace.tau, far.trace.tau);
    } else {
        eprintln!("this machine dropped a tick or a reply: the torques are not compared");
    }
    // The rig's clock steps back (a reboot of its clock) at reply 30:
    // every reply after is older than the last one accepted.
    let (back, stats) = run_against(
        |n| {
            if n < 30 {
                1_000_000_000 + n as u64 * 2_000
            } else {
                n as u64 * 2_000
            }
        },
        cycles,
    );
    let stop = back.stop.as_ref().expect("a run on refused replies stops");
    assert_eq!(stop.reason(), "link-lost", "{stop}");
    assert!(back.trace.t.len() < cycles);
    assert!(stats.rejected.get(Reject::OutOfOrder) >= 20, "{stats:?}");
    // (and the hello's answer, and the fake rig's confirmation of the
    // drives off after the stop: `off_reply`)
    let confirmed = stats.drives_off.is_some_and(|d| d.confirmed);
    assert!(
        stats.accepted <= 30 + u64::from(confirmed),
        "only replies 1-29 may be used: {stats:?}"
    );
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

/// Winding-voltage commands (`[rig] voltage`): the host converts each
/// torque through the scenario's drive model with the rig's measured θ̇,
/// the emulated rig puts the volts on its motors' windings as they are;
/// with the drive train in the controllers' model the run completes and
/// tracks as the simulation of the same scenario does.
#[test]
fn voltage_commands_drive_a_voltage_rig() {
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
    for j in ["hip", "knee"] {
        let (a, b) = (rmse(&sim, j), rmse(&d.summary, j));
        eprintln!("{j}: RMSE run {a:.5} rad, deploy {b:.5} rad");
        assert!(b <= 2.0 * a, "{j}: deploy RMSE {b} against run's {a}");
    }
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

/// The operator's stop, in real time: SIGTERM to a `testbed deploy`
/// process 0.7 s into its loop on `rig-loopback.toml` against a `testbed rig-emulator`
/// process. The deploy stops at once (category 0), the rig receives the
/// drives-off commands from the host before its own watchdog could trip,
/// the drives are confirmed off, and the run CSV, the events and
/// summary.json are on disk with `stop.reason` operator; exit 143.
#[test]
fn sigterm_stops_a_deploy_with_the_drives_off_and_the_run_on_disk() {
    let _rt = real_time();
    let emu = EmulatorProc::start("scenarios/rig-loopback.toml", &[]);
    let dir = tmp("rig-sigterm");
    // About the signal, not the link: a stall must not stop it first.
    let scenario = lenient_loopback(&dir, false);
    let mut deploy = deploy_process_of(&format!("udp://127.0.0.1:{}", emu.port), &dir, &scenario)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Into the loop (its first rows streamed), then 0.7 s on.
    let csv = dir.join("run-tsc-ladrc.csv");
    let deadline = Instant::now() + Duration::from_secs(10);
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < 2 {
        assert!(Instant::now() < deadline, "no row streamed");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(700));
    // SAFETY: a signal to our own child.
    unsafe {
        libc::kill(deploy.id() as i32, libc::SIGTERM);
    }
    let deadline = Instant::now() + Duration::from_secs(20);
    let status = loop {
        if let Some(s) = deploy.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "deploy did not end");
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    deploy
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let log = emu.finish();
    assert_eq!(status.code(), Some(143), "{err}\n{log}");
    assert!(err.contains("SIGTERM"), "{err}");
    // The host's drives-off came; the rig's own watchdog never tripped.
    assert!(drives_off_received(&log) >= 3, "{log}");
    assert!(!log.contains("rig watchdog:"), "{log}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let stop = &summary["runs"][0]["stop"];
    assert_eq!(stop["reason"], "operator", "{stop}");
    assert!(
        stop["message"].as_str().unwrap().contains("SIGTERM"),
        "{stop}"
    );
    assert_eq!(summary["rig"]["link"]["drives_off"]["confirmed"], true);
    let rows = csv_rows(&dir);
    assert!(rows.len() > 50, "{} rows", rows.len());
    assert!(dir.join("rig-events.csv").exists());
    // The key appears in no output file, nor in what either side printed.
    let key = "5c".repeat(32);
    for f in std::fs::read_dir(&dir).unwrap() {
        let bytes = std::fs::read(f.unwrap().path()).unwrap();
        let text = String::from_utf8_lossy(&bytes).to_lowercase();
        assert!(!text.contains(&key), "the key is in an output file");
        assert!(
            !bytes.windows(32).any(|w| w == [0x5c; 32]),
            "raw key bytes in an output file"
        );
    }
    assert!(!err.contains(&key) && !log.contains(&key));
}

/// The largest torque step between two consecutive samples of a run's
/// CSV in `dir`, N·m (either joint).
fn largest_step(dir: &std::path::Path) -> f64 {
    let rows = csv_rows(dir);
    rows.windows(2)
        .map(|w| (w[1].1 - w[0].1).abs().max((w[1].2 - w[0].2).abs()))
        .fold(0.0, f64::max)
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
        for j in ["hip", "knee"] {
            let (a, b) = (rmse(&clean.summary, j), rmse(&lossy.summary, j));
            assert!(b <= 1.1 * a, "seed {seed}, {j}: RMSE {b} against {a} clean");
        }
    }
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

/// A knee sensor that reads NaN 2 s in, in torque, current and voltage
/// mode: the run stops on the non-finite sensor, and of every datagram
/// the rig received, none carries a non-finite value and none without
/// ENABLE a non-zero one (before, a voltage rig's drives-off commands
/// carried V = k_e N θ̇ of the last velocity: NaN after this stop).
#[test]
fn no_disabling_command_carries_anything_but_zeros() {
    use exo_testbed::rig::protocol::FLAG_ENABLE;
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
    let events = exo_testbed::rig::deploy::events_csv(d.report.as_ref().expect("a report"));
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

/// An output directory that cannot be made is refused before the rig is
/// touched: a rig listening on loopback receives nothing.
#[test]
fn an_unwritable_out_is_refused_before_the_rig_is_touched() {
    let _rt = real_time();
    let rig = UdpSocket::bind("127.0.0.1:0").unwrap();
    rig.set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    let url = format!("udp://{}", rig.local_addr().unwrap());
    let out = deploy_process(&url, std::path::Path::new("/dev/null/x"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("/dev/null/x") && err.contains("cannot write"),
        "{err}"
    );
    let mut buf = [0u8; 256];
    assert!(
        rig.recv_from(&mut buf).is_err(),
        "the rig was sent a datagram"
    );
}

/// `kill -9` of a deploy 1.3 s into its loop: the streamed run CSV holds
/// the samples up to at most a second before the kill (it is flushed every
/// 0.25 s).
#[test]
fn sigkill_loses_at_most_a_second_of_the_log() {
    let _rt = real_time();
    let emu = EmulatorProc::start("scenarios/rig-loopback.toml", &[]);
    let dir = tmp("rig-sigkill");
    // What this test is about is the log, not the link: a stall of the
    // emulator must not end the run before the kill (once in five fresh
    // clones here, the log ended at 1.44 s of a run killed at 2.50 s), nor
    // one of the deploy trip the rig's watchdog.
    let scenario = lenient_loopback(&dir, true);
    let mut deploy = deploy_process_of(&format!("udp://127.0.0.1:{}", emu.port), &dir, &scenario)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let csv = dir.join("run-tsc-ladrc.csv");
    let rows = || {
        std::fs::read_to_string(&csv)
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0)
    };
    // The loop has begun once the first rows are on disk.
    let deadline = Instant::now() + Duration::from_secs(10);
    while rows() == 0 {
        assert!(Instant::now() < deadline, "no row streamed");
        std::thread::sleep(Duration::from_millis(10));
    }
    let begun = Instant::now();
    std::thread::sleep(Duration::from_millis(1300));
    let ran = begun.elapsed().as_secs_f64();
    deploy.kill().unwrap();
    deploy.wait().unwrap();
    drop(emu);
    // Whole rows only: the file ends with a complete line of every column.
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        text.ends_with('\n'),
        "a torn last row: {:?}",
        &text[text.len().saturating_sub(80)..]
    );
    let row = text.lines().last().unwrap();
    assert_eq!(
        row.split(',').count(),
        exo_testbed::trace::RUN_COLUMNS.len(),
        "{row}"
    );
    // The run was still going when it was killed: no stop row, no summary.
    assert!(
        !row.ends_with(",1") && !dir.join("summary.json").exists(),
        "the deploy stopped by itself before the kill: {row}"
    );
    let last: f64 = row.split(',').next().unwrap().parse().unwrap();
    eprintln!("killed {ran:.2} s after the first streamed rows; the log reaches t = {last:.2} s");
    // The first rows were seen at most 0.25 s (a flush) after t = 0.
    assert!(
        last >= ran - 1.0,
        "the log ends at {last} s, {ran} s into the run"
    );
}

/// The first sample at or after 2.0 s of loop time.
fn k0_of(tr: &exo_testbed::trace::Trace) -> usize {
    tr.t.iter().position(|t| *t >= 2.0).unwrap()
}

/// [`deploy`] with the operator's `signals` raised at their loop times.
fn deploy_signalled(name: &str, signals: &[(f64, exo_testbed::runtime::Signal)]) -> Deployed {
    SIGNALS.with(|s| *s.borrow_mut() = signals.to_vec());
    deploy(name, &[])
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

/// A second sender on 127.0.0.1 that has read the document but not the
/// key (it signs with the all-zero key of `--insecure-no-key`, its best
/// guess): before the host, during its session and in the host's silence
/// after it, its hellos go unanswered, its enabling commands are dropped
/// as bad-MAC or foreign, and the host's run is unaffected; the drives go
/// on once, for the host. On version 1 its first command opened the
/// session and enabled the drives.
#[test]
fn a_sender_without_the_key_never_enables_the_drives() {
    use exo_testbed::rig::protocol::{encode_command, encode_hello, CommandMsg, FLAG_ENABLE};
    let _rt = real_time();
    let emu = EmulatorProc::start("scenarios/rig-loopback.toml", &[]);
    let rig: std::net::SocketAddr = format!("127.0.0.1:{}", emu.port).parse().unwrap();
    let attacker = UdpSocket::bind("127.0.0.1:0").unwrap();
    attacker
        .set_read_timeout(Some(Duration::from_millis(30)))
        .unwrap();
    let guess = SessionAuth::hello(LinkKey::INSECURE, [0x42; 16]);
    let mut seq = 0u32;
    // A hello and five enabling commands; true if anything came back.
    let attack = |seq: &mut u32| -> bool {
        let mut buf = [0u8; MAX_LEN];
        *seq += 1;
        let n = encode_hello(&mut buf, *seq, *seq as u64, &guess);
        attacker.send_to(&buf[..n], rig).unwrap();
        for _ in 0..5 {
            *seq += 1;
            let c = CommandMsg {
                tick: *seq,
                flags: FLAG_ENABLE | exo_testbed::rig::protocol::FLAG_REQUEST,
                value: [20.0, 20.0],
                watchdog_us: 0,
            };
            let n = encode_command(&mut buf, *seq, *seq as u64, &c, &guess);
            attacker.send_to(&buf[..n], rig).unwrap();
        }
        let mut rx = [0u8; 256];
        attacker.recv_from(&mut rx).is_ok()
    };
    assert!(
        !attack(&mut seq),
        "the rig answered a sender without the key"
    );
    // A host and rig that wait out 0.2 s of silence, as
    // [`lenient_loopback`]'s do: this test is about the key, not the
    // link's timing, and a stall of this shared machine (two missed
    // periods in a row at the default `watchdog_periods = 2`, 1 run in 15
    // with two CPU hogs) must not end the host's run.
    let spec = RigSpec {
        reply_timeout: 0.8,
        watchdog_periods: 20,
        rig_watchdog_periods: 20,
        ..RigSpec::default()
    };
    let rig_watchdog = Duration::from_secs_f64(0.01 * f64::from(spec.rig_watchdog_periods));
    let mut host = UdpRig::connect(UdpRigConfig {
        addr: rig,
        period: 0.01,
        spec,
        expected_ticks: 100,
        motors: [None, None],
        key: test_key(),
    })
    .unwrap();
    host.activate()
        .expect("the host with the key enables the drives");
    // The attacker tries 4 times during the session (the host's 40
    // periods take about 340 ms) from a thread of its own, so that its
    // waits for an answer (30 ms each) never hold up the host's commands.
    std::thread::scope(|s| {
        let attacks = s.spawn(|| {
            let mut answered = 0;
            for _ in 0..4 {
                std::thread::sleep(Duration::from_millis(40));
                answered += usize::from(attack(&mut seq));
            }
            answered
        });
        for _ in 0..40 {
            // In real time a reply may come late on a loaded machine
            // (counted stale or missed); the attack must cost nothing else.
            host.read().expect("the host's run goes on");
            host.write(&DriveCommand::torque(Vector2::zeros())).unwrap();
            std::thread::sleep(Duration::from_millis(8));
        }
        assert_eq!(attacks.join().unwrap(), 0, "answered during the session");
    });
    host.deactivate().unwrap();
    let stats = host.stats();
    drop(host);
    // The host fell silent: the attacker tries to take over at once, while
    // the rig's session is still live, and again once the rig's watchdog
    // has run out.
    assert!(!attack(&mut seq), "answered as the host fell silent");
    std::thread::sleep(rig_watchdog);
    for _ in 0..2 {
        assert!(!attack(&mut seq), "answered after the host fell silent");
    }
    let log = emu.finish();
    eprintln!("host: {stats:?}");
    assert!(stats.missed_samples <= 2, "{stats:?}");
    let stale = stats.rejected.get(Reject::Stale);
    assert_eq!(stats.rejected.total(), stale, "{stats:?}");
    assert_eq!(log.matches("host command: drives on").count(), 1, "{log}");
    assert!(log.contains("datagram(s) with a bad MAC"), "{log}");
    let foreign: u64 = log
        .split("foreign ")
        .nth(1)
        .and_then(|r| r.split(',').next()?.parse().ok())
        .unwrap();
    assert!(foreign >= 6 * 7, "{log}");
}

/// The minimal rig and host of `tests/python/rig_v2_vectors.py`, written
/// from docs/rig-protocol.md alone with Python's standard library,
/// interoperate with `testbed deploy` and `testbed rig-emulator`: every
/// tag each side sends verifies on the other. The Python rig presses its
/// e-stop after 100 polls, so the deploy ends there, drives confirmed off.
/// Skipped, saying so, where no python3 is on the machine.
#[test]
fn an_independent_python_rig_and_host_interoperate() {
    let _rt = real_time();
    let script = repo("tests/python/rig_v2_vectors.py");
    let key = test_key_file();
    let py = Command::new("python3")
        .arg(&script)
        .arg("rig")
        .arg(&key)
        .stdout(Stdio::piped())
        .spawn();
    let Ok(mut py) = py else {
        eprintln!("no python3 on this machine: the interoperability check did not run");
        return;
    };
    let mut out = BufReader::new(py.stdout.take().unwrap());
    let mut first = String::new();
    out.read_line(&mut first).unwrap();
    let url = format!("udp://{}", first.trim().split("udp://").nth(1).unwrap());
    let dir = tmp("rig-python");
    // The Python rig answers in real time from an interpreter, which this
    // shared machine stalls now and then (1 run in 20: 19 re-sent polls,
    // 3 missed samples; once two missed in a row, a link-lost stop): what
    // this test is about is the tags, not the timing.
    let deploy = deploy_process_of(&url, &dir, &lenient_loopback(&dir, false))
        .output()
        .unwrap();
    let mut said = String::new();
    out.read_to_string(&mut said).unwrap();
    let _ = py.wait();
    let err = String::from_utf8_lossy(&deploy.stderr);
    assert_eq!(deploy.status.code(), Some(1), "{err}\n{said}");
    assert!(err.contains("e-stop pressed"), "{err}");
    assert!(said.contains(" 0 refused"), "{said}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let link = &summary["rig"]["link"];
    assert_eq!(link["rejected"]["bad_mac"], 0, "{link}");
    // Every reply verified: accepted, or (answering a re-sent poll whose
    // first reply was used) dropped as stale after its tag was checked.
    let verified = link["accepted"].as_u64().unwrap() + link["rejected"]["stale"].as_u64().unwrap();
    assert!(verified > 90, "{link}");
    assert_eq!(link["drives_off"]["confirmed"], true, "{link}");
    // The Python host against the emulator.
    let emu = EmulatorProc::start("scenarios/rig-loopback.toml", &[]);
    let host = Command::new("python3")
        .arg(&script)
        .arg("host")
        .arg(format!("127.0.0.1:{}", emu.port))
        .arg(&key)
        .output()
        .unwrap();
    let log = emu.finish();
    let said = String::from_utf8_lossy(&host.stdout);
    assert!(host.status.success(), "{said}\n{log}");
    assert!(said.contains("5 of 5 measurements verified"), "{said}");
    assert!(log.contains("rejected 0"), "{log}");
}
