//! The rig side of the protocol, in real time, around a simulated plant:
//! `testbed rig-emulator`. It answers polls with the plant's sensors, applies
//! commands to its drives, runs the rig's own watchdog, and injects
//! [`InjectedFault`]s, so that `testbed deploy` can be tested on one machine.

mod config;
mod drives;

pub use config::{
    rig_side, EmulatorConfig, EmulatorReport, MAX_DAMPING, MAX_WATCHDOG, SESSION_IDLE, STOP_FADE,
};

use std::collections::VecDeque;
use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
use std::time::Instant;

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use crate::wire::protocol::CLOCK_DRIFT;

use super::faults::InjectedFault;
use super::link::nothing_to_read;
use super::time::wait_readable;
use crate::plant::Simulation;
use crate::wire::auth::SessionAuth;
use crate::wire::handshake::{Hello, Offers};
use crate::wire::protocol::{
    authenticate, decode, encode_hello_ack, encode_measurement, Datagram, MeasurementMsg, Reject,
    SequenceFilter, FLAG_ENABLE, FLAG_REQUEST, MAX_LEN,
};

/// One host's session. Times are on the emulator's clock (the `now` its
/// driver passes: the machine's in [`Emulator::serve`], a virtual one in
/// lock-step), s.
struct Session {
    host: SocketAddr,
    /// The key and both nonces: every datagram of the session verifies
    /// against them.
    auth: SessionAuth,
    start: f64,
    filter: SequenceFilter,
    last_command: f64,
    /// When the last fresh command was sent, on the rig's clock (its
    /// arrival less its age), s: the watchdog runs from there.
    last_sent: f64,
    /// The rig watchdog's timeout, s.
    watchdog: f64,
    steps: u64,
    /// The host's clock on the rig's: the rig's clock less the host's, s,
    /// the lowest seen (fixed at the hello, lowered by every fresh command
    /// that came sooner, allowed to rise at [`CLOCK_DRIFT`]), and when it
    /// was last moved (the rig's clock, s).
    offset: f64,
    offset_at: f64,
    /// The host asked for a longer watchdog than the rig grants (said
    /// once).
    clamped: bool,
}

impl Session {
    /// The clocks' offset at `now` (the rig's clock, s): the lowest seen,
    /// allowed to have risen at [`CLOCK_DRIFT`] since it was last moved.
    fn offset(&self, now: f64) -> f64 {
        self.offset + CLOCK_DRIFT * (now - self.offset_at)
    }

    /// How old a command stamped `stamp_us` (the host's clock, µs) is on
    /// arriving at `now` (the rig's clock, s), beyond the quickest the link
    /// has been: 0 for a command as quick as the hello was.
    fn age(&self, now: f64, stamp_us: u64) -> f64 {
        now - stamp_us as f64 * 1e-6 - self.offset(now)
    }

    /// A fresh command stamped `stamp_us` arrived at `now`: the offset
    /// lowered if it came quicker than any before, and the watchdog runs
    /// from when it was sent.
    fn fresh(&mut self, now: f64, stamp_us: u64) {
        let age = self.age(now, stamp_us).max(0.0);
        self.offset = self.offset(now).min(now - stamp_us as f64 * 1e-6);
        self.offset_at = now;
        self.last_command = now;
        self.last_sent = self.last_sent.max(now - age);
    }
}

/// The emulated rig: a plant, its drives' state, the faults. Its time is
/// whatever its driver says: [`Emulator::serve`] runs it on the machine's
/// clock, the tests' `Lockstep` (tests/rig_loopback/harness.rs) on a virtual one; the same
/// [`Emulator::idle`] and [`Emulator::datagram`] serve both.
pub struct Emulator {
    plant: Box<dyn Simulation>,
    cfg: EmulatorConfig,
    rng: ChaCha8Rng,
    /// Drives enabled by the host (and allowed).
    enabled: bool,
    /// The rig watchdog tripped; a disabling command must come before an
    /// enabling one is honoured again.
    watchdog_tripped: bool,
    estop: bool,
    drive_fault: bool,
    /// The last command's torque was zero.
    zero_torque: bool,
    /// The last command asked the drives to damp.
    damping: bool,
    /// The host said STOPPING: the emulated exercise has ended.
    exercise_ended: bool,
    /// When the host began asking for the drives (since its last disabling
    /// command), for [`InjectedFault::EnableDelay`], s.
    enable_asked: Option<f64>,
    frozen: [Option<f32>; 2],
    /// The drives were on at some point of the session.
    ever_enabled: bool,
    seq: u32,
    /// Measurements held back by [`InjectedFault::Latency`]: when due (on
    /// the emulator's clock, s), the datagram, its length.
    outbox: VecDeque<(f64, [u8; MAX_LEN], usize)>,
    session: Option<Session>,
    /// Hellos answered, waiting for their host's first command.
    offers: Offers,
    report: EmulatorReport,
    log: Box<dyn Write>,
    announced: Vec<bool>,
}

impl Emulator {
    /// An emulator around `plant` (not yet activated), writing its event
    /// lines to `log`.
    pub fn new(plant: Box<dyn Simulation>, cfg: EmulatorConfig, log: Box<dyn Write>) -> Self {
        let announced = vec![false; cfg.faults.len()];
        Self {
            plant,
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            cfg,
            enabled: false,
            watchdog_tripped: false,
            estop: false,
            drive_fault: false,
            zero_torque: true,
            damping: false,
            exercise_ended: false,
            enable_asked: None,
            frozen: [None; 2],
            ever_enabled: false,
            seq: 0,
            outbox: VecDeque::new(),
            session: None,
            offers: Offers::default(),
            report: EmulatorReport::default(),
            log,
            announced,
        }
    }

    fn say(&mut self, t: f64, what: &str) {
        let _ = writeln!(self.log, "t={t:9.4} s  {what}");
        let _ = self.log.flush();
    }

    fn loss(&mut self) -> bool {
        let p = self.cfg.faults.iter().find_map(|f| match f {
            InjectedFault::Loss { percent } => Some(*percent),
            _ => None,
        });
        match p {
            Some(p) if p > 0.0 => {
                let lost = self.rng.random::<f64>() * 100.0 < p;
                if lost {
                    self.report.dropped += 1;
                }
                lost
            }
            _ => false,
        }
    }

    fn send(&mut self, socket: &UdpSocket, host: SocketAddr, now: f64, t: f64, m: &MeasurementMsg) {
        let silent = self.active(t, |f| match *f {
            InjectedFault::Silent { at } => Some(at),
            _ => None,
        });
        if silent || self.loss() {
            return;
        }
        let Some(auth) = self.session.as_ref().map(|s| &s.auth) else {
            return;
        };
        self.seq = self.seq.wrapping_add(1);
        let mut buf = [0u8; MAX_LEN];
        let ts = (t * 1e6) as u64;
        let n = encode_measurement(&mut buf, self.seq, ts, m, auth);
        let latency = self.cfg.faults.iter().find_map(|f| match f {
            InjectedFault::Latency { secs } => Some(*secs),
            _ => None,
        });
        match latency {
            Some(l) if l > 0.0 => {
                self.outbox.push_back((now + l, buf, n));
            }
            _ => {
                if socket.send_to(&buf[..n], host).is_ok() {
                    self.report.sent += 1;
                }
            }
        }
    }

    fn flush_outbox(&mut self, socket: &UdpSocket, host: SocketAddr, now: f64) {
        while self.outbox.front().is_some_and(|(due, _, _)| *due <= now) {
            if let Some((_, buf, n)) = self.outbox.pop_front() {
                if socket.send_to(&buf[..n], host).is_ok() {
                    self.report.sent += 1;
                }
            }
        }
    }

    /// Datagrams sent to the host so far (measurements, late ones once
    /// they left).
    pub fn sent(&self) -> u64 {
        self.report.sent
    }

    /// When the next held-back measurement is due, on the emulator's clock.
    pub fn next_due(&self) -> Option<f64> {
        self.outbox.front().map(|(due, _, _)| *due)
    }

    /// Activates the plant with the drives off: before the first datagram.
    pub fn start(&mut self) {
        let _ = self.plant.activate();
        self.set_drives(false, Vector2::zeros());
    }

    /// Brings the rig up to time `now` (s, the emulator's clock): the
    /// faults whose time came, the physics stepped, the rig's watchdog (a
    /// trip at the instant it was due, the physics stepped to it first),
    /// the measurements due sent. `Some(why)` when the session has ended
    /// (the host silent for [`EmulatorConfig::idle`], and longer than the
    /// rig's watchdog).
    pub fn idle(&mut self, socket: &UdpSocket, now: f64) -> Option<String> {
        let mut s = self.session.take()?;
        let t = now - s.start;
        self.faults_at(t);
        let trip = s.last_sent - s.start + s.watchdog;
        if self.enabled && t > trip {
            self.catch_up(&mut s, trip);
            self.watchdog_tripped = true;
            self.set_drives(false, Vector2::zeros());
            let ms = s.watchdog * 1e3;
            self.say(
                trip,
                &format!("rig watchdog: no valid command for {ms:.1} ms; drives off"),
            );
        }
        self.catch_up(&mut s, t);
        let host = s.host;
        let idle = self.cfg.idle.max(s.watchdog);
        let ended = (now - s.last_command > idle)
            .then(|| format!("the host was silent for {} s", (idle * 1e6).round() / 1e6));
        self.session = Some(s);
        self.flush_outbox(socket, host, now);
        ended
    }

    /// Takes one datagram `rx` from `from` at `now` (s, the emulator's
    /// clock; [`Emulator::idle`] first): judged, applied, and a poll
    /// answered on `socket`.
    pub fn datagram(&mut self, socket: &UdpSocket, now: f64, rx: &[u8], from: SocketAddr) {
        self.report.received += 1;
        if self.session.as_ref().is_some_and(|s| s.host != from) {
            self.report.foreign += 1;
            return;
        }
        if self.loss() {
            return;
        }
        let (h, c) = match decode(rx) {
            Ok(Datagram::Command(h, c)) => (h, c),
            Ok(Datagram::Hello(h, nonce)) => return self.hello(socket, now, rx, from, &h, nonce),
            Ok(Datagram::Measurement(..) | Datagram::HelloAck(..)) => {
                self.report.rejected.count(Reject::BadKind);
                return;
            }
            Err(why) => {
                self.report.rejected.count(why);
                return;
            }
        };
        // The session's key and nonces, or those of the hello this host
        // was answered: nothing else opens a session or drives the rig.
        let verified = match &self.session {
            Some(s) => authenticate(rx, &s.auth).map(|_| None),
            None => self.offers.verify(from, rx).map(Some),
        };
        let default = self.cfg.spec.rig_watchdog_periods as f64 * self.cfg.period;
        let opened = match verified {
            Ok(opened) => opened,
            Err(why) => return self.refuse_mac(now, from, why),
        };
        let mut s = match (self.session.take(), opened) {
            (Some(s), _) => s,
            (None, Some((auth, offset))) => {
                let _ = writeln!(self.log, "t={:9.4} s  session with {from} begins", 0.0);
                self.offers.clear();
                Session {
                    host: from,
                    auth,
                    start: now,
                    filter: SequenceFilter::default(),
                    last_command: now,
                    last_sent: now,
                    watchdog: default.min(self.cfg.max_watchdog),
                    steps: 0,
                    offset,
                    offset_at: now,
                    clamped: false,
                }
            }
            (None, None) => return,
        };
        // Only a fresh command is obeyed: one older than the watchdog on
        // the clock offset is dropped, and the watchdog runs on.
        if s.age(now, h.timestamp_us) > s.watchdog {
            self.report.rejected.count(Reject::Stale);
            self.session = Some(s);
            return;
        }
        if let Err(why) = s.filter.accept(&h) {
            self.report.rejected.count(why);
            self.session = Some(s);
            return;
        }
        s.fresh(now, h.timestamp_us);
        self.report.accepted += 1;
        if self.ever_enabled && c.flags & (FLAG_ENABLE | FLAG_REQUEST) == 0 {
            self.report.drives_off_after_on += 1;
        }
        self.grant_watchdog(&mut s, now, c.watchdog_us, default);
        let t = now - s.start;
        self.faults_at(t);
        self.catch_up(&mut s, t);
        let host = s.host;
        self.session = Some(s);
        self.command(t, &c);
        if c.flags & FLAG_REQUEST != 0 {
            let m = self.sample(t, h.seq, c.tick);
            self.send(socket, host, now, t, &m);
        }
    }

    /// The watchdog a command asks for (`asked_us`, 0: the rig's
    /// `default`), held to [`EmulatorConfig::max_watchdog`] (said once a
    /// session).
    fn grant_watchdog(&mut self, s: &mut Session, now: f64, asked_us: u32, default: f64) {
        let asked = if asked_us > 0 {
            asked_us as f64 * 1e-6
        } else {
            default
        };
        s.watchdog = asked.min(self.cfg.max_watchdog);
        if asked > self.cfg.max_watchdog && !s.clamped {
            s.clamped = true;
            self.say(
                now - s.start,
                &format!(
                    "the host asked for a {:.1} ms watchdog; held to the rig's maximum {:.1} ms",
                    asked * 1e3,
                    self.cfg.max_watchdog * 1e3
                ),
            );
        }
    }

    /// A hello: answered with a fresh rig nonce when its tag verifies
    /// under the key and no session is running; otherwise dropped and
    /// counted, never answered.
    fn hello(
        &mut self,
        socket: &UdpSocket,
        now: f64,
        rx: &[u8],
        from: SocketAddr,
        h: &crate::wire::protocol::Header,
        host_nonce: [u8; crate::wire::auth::NONCE_LEN],
    ) {
        let probe = SessionAuth::hello(self.cfg.key.clone(), host_nonce);
        if let Err(why) = authenticate(rx, &probe) {
            return self.refuse_mac(now, from, why);
        }
        if self.session.is_some() {
            // One host per session: its own hello again changes nothing.
            self.report.rejected.count(Reject::OutOfOrder);
            return;
        }
        match self.offers.judge(from, host_nonce, now) {
            Hello::New => {}
            Hello::Again(auth) => {
                // A duplicated or retried hello: answered with the first
                // answer's rig nonce, so every answer opens one session.
                let mut buf = [0u8; MAX_LEN];
                let n = encode_hello_ack(&mut buf, 1, 0, h.seq, &auth);
                if !self.loss() && socket.send_to(&buf[..n], from).is_ok() {
                    self.report.sent += 1;
                }
                return;
            }
            Hello::Refused => return self.refuse_hello(now, from),
        }
        let mut rig_nonce = [0; crate::wire::auth::NONCE_LEN];
        if let Err(e) = super::key_file::random_bytes(&mut rig_nonce) {
            let _ = writeln!(
                self.log,
                "t={:9.4} s  hello from {from} not answered: {e}",
                0.0
            );
            return;
        }
        let auth = SessionAuth::new(self.cfg.key.clone(), host_nonce, rig_nonce);
        // Sequence numbers start afresh with every session.
        self.seq = 1;
        let mut buf = [0u8; MAX_LEN];
        // Stamped 0: the rig's measurements are stamped with session time,
        // which begins at the host's first command.
        let n = encode_hello_ack(&mut buf, self.seq, 0, h.seq, &auth);
        // The clock offset the freshness of the session's commands is
        // judged on: the rig's clock less the host's, at the hello.
        self.offers.offer(
            from,
            auth,
            now - h.timestamp_us as f64 * 1e-6,
            (host_nonce, now),
        );
        if self.loss() {
            return;
        }
        if socket.send_to(&buf[..n], from).is_ok() {
            self.report.sent += 1;
        }
    }

    /// Counts a hello refused as a replay or as too soon after the last
    /// answer, and logs the first, the 10th, the 100th, … of them: a
    /// flood, told apart from a wrong key.
    fn refuse_hello(&mut self, now: f64, from: SocketAddr) {
        self.report.hellos_refused += 1;
        let n = self.report.hellos_refused;
        if is_power_of_ten(n) {
            let _ = writeln!(
                self.log,
                "t={now:9.4} s  {} refused as replayed or repeated too fast so far (the last from {from}): a flood of captured hellos, not a wrong key; never answered",
                crate::words::count(n as usize, "hello", "hellos")
            );
            let _ = self.log.flush();
        }
    }

    /// Counts a datagram refused for its tag (or for coming before any
    /// hello), and logs the first, the 10th, the 100th, … of them.
    fn refuse_mac(&mut self, now: f64, from: SocketAddr, why: Reject) {
        self.report.rejected.count(why);
        let n = self.report.rejected.get(Reject::BadMac);
        if why == Reject::BadMac && is_power_of_ten(n) {
            let _ = writeln!(
                self.log,
                "t={now:9.4} s  {} with a bad MAC so far (the last from {from}): not this rig's key or session; dropped, never answered",
                crate::words::count(n as usize, "datagram", "datagrams")
            );
            let _ = self.log.flush();
        }
    }

    /// Ends the session: drives off, the plant deactivated; what it saw.
    pub fn finish(mut self, ended: String) -> EmulatorReport {
        self.set_drives(false, Vector2::zeros());
        let _ = self.plant.deactivate();
        let dt = self.cfg.physics_dt;
        self.report.simulated = self.session.as_ref().map_or(0.0, |s| s.steps as f64 * dt);
        self.report.ended = ended;
        self.report
    }

    /// Serves one session on `socket` in real time: from the first valid
    /// datagram until the host has been silent for [`EmulatorConfig::idle`], or
    /// `duration` runs out. Stops by itself either way.
    pub fn serve(mut self, socket: &UdpSocket) -> std::io::Result<EmulatorReport> {
        let begun = Instant::now();
        let clock = || begun.elapsed().as_secs_f64();
        socket.set_nonblocking(true)?;
        self.start();
        let mut rx = [0u8; 2048];
        let dt = self.cfg.physics_dt;
        let ended = loop {
            let now = clock();
            if let Some(d) = self.cfg.duration {
                if now >= d {
                    break format!("--duration {d} s elapsed");
                }
            }
            if let Some(why) = self.idle(socket, now) {
                break why;
            }
            let mut wait: f64 = 0.05;
            if let Some(s) = &self.session {
                let next_step = (s.steps + 1) as f64 * dt - (now - s.start);
                wait = wait.min(next_step.max(1e-6));
            }
            if let Some(due) = self.next_due() {
                wait = wait.min((due - now).max(0.0));
            }
            if !wait_readable(socket, std::time::Duration::from_secs_f64(wait))? {
                continue;
            }
            let (n, from) = match socket.recv_from(&mut rx) {
                Ok(x) => x,
                Err(e) if nothing_to_read(&e) => continue,
                Err(e) => return Err(e),
            };
            let now = clock();
            self.idle(socket, now);
            self.datagram(socket, now, &rx[..n], from);
        };
        Ok(self.finish(ended))
    }
}

/// 1, 10, 100, …
fn is_power_of_ten(mut n: u64) -> bool {
    while n >= 10 && n.is_multiple_of(10) {
        n /= 10;
    }
    n == 1
}
