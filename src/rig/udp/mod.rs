//! The rig over UDP: an [`Actuator`](crate::plant::Actuator) that polls
//! the rig once per control period (`docs/rig-protocol.md`). Here the
//! link itself (the session's opening, a poll with its retries, the
//! replies judged and turned into a measurement); the backend the loop
//! drives is `backend.rs`.

mod backend;
mod sampled;

pub use sampled::{SampleDelay, STAMP_RESOLUTION};

use std::net::{SocketAddr, UdpSocket};

use nalgebra::Vector2;

use super::key_file::random_bytes;
use super::link::nothing_to_read;
use super::link::{Event, EventKind, EventLog, LinkStats};
use super::time::{LinkTime, RealTime};
use crate::plant::{ActuatorError, Command, Measurement, MotorState, Status};
use crate::scenario::{CommandReading, DriveMode, Motor, RigSpec};
use crate::wire::auth::{LinkKey, SessionAuth, NONCE_LEN};
use crate::wire::protocol::{
    authenticate, decode, decode_authenticated, encode_command, encode_hello, seq_after,
    CommandMsg, Datagram, MeasurementMsg, Reject, SequenceFilter, FLAG_CURRENT, FLAG_ENABLE,
    FLAG_REQUEST, FLAG_STOPPING, FLAG_VOLTAGE, MAX_LEN, STATUS_DRIVES_ENABLED, STATUS_DRIVE_FAULT,
    STATUS_ENCODERS_VALID, STATUS_ESTOP, STATUS_FORCE_VALID, STATUS_NO_FOOT_SENSOR,
    STATUS_NO_STRAP_SENSORS, STATUS_VELOCITY_VALID,
};

/// How long [`UdpRig`]'s [`activate`](crate::plant::Actuator::activate)
/// waits for the rig to report its drives enabled, s.
pub const ACTIVATE_TIMEOUT: f64 = 0.5;

/// How many drives-off commands every stop sends (a safety stop's own
/// period's command counts among them): one number on every path.
pub const OFF_REPEATS: u32 = 3;

/// What a [`UdpRig`] needs.
#[derive(Debug, Clone)]
pub struct UdpRigConfig {
    /// The rig's address (`udp://HOST:PORT`).
    pub addr: SocketAddr,
    /// Control period h, s.
    pub period: f64,
    /// `[rig]`.
    pub spec: RigSpec,
    /// Periods the session is expected to last: room reserved for the
    /// round-trip times and events, so the loop never allocates.
    pub expected_ticks: usize,
    /// The joints' motors (`[actuator]`), for `[rig] voltage`: the torque →
    /// voltage conversion of the drive model.
    pub motors: [Option<Motor>; 2],
    /// The key shared with the rig ([`crate::wire::auth`]).
    pub key: LinkKey,
}

/// The host side of the rig link. Each [`read`](crate::plant::Actuator::read) polls the rig
/// (a command datagram with [`FLAG_REQUEST`] that repeats the command in
/// force), waits up to `reply_timeout` of the period for the reply,
/// re-sending the poll `retries` times, and accepts only a measurement
/// that answers one of this period's polls, in sequence, with a valid CRC.
/// A period without one repeats the last valid measurement with `fresh:
/// false` (the loop commands zero torque for it); `watchdog_periods` of
/// them in a row are [`ActuatorError::LinkLost`] (the loop then sends zero
/// torque, drives off).
#[derive(Debug)]
pub struct UdpRig {
    cfg: UdpRigConfig,
    socket: UdpSocket,
    time: Box<dyn LinkTime>,
    /// Session time 0 (when activation began), on `time`, s.
    t0: f64,
    seq: u32,
    tick: u32,
    active: bool,
    in_force: Command,
    /// Drives-off commands (not polls) sent since the last enabling one;
    /// a stop sends [`OFF_REPEATS`] in all, whichever path it takes.
    off_sent: u32,
    filter: SequenceFilter,
    /// The session's key and nonces, once the rig answered a hello.
    auth: Option<SessionAuth>,
    /// Why the session could not be opened, once its hellos went
    /// unanswered for [`ACTIVATE_TIMEOUT`]: every later command fails with
    /// it at once instead of waiting that long again.
    unopened: Option<ActuatorError>,
    last_valid: Option<Measurement>,
    missed_in_row: u32,
    /// How much later after the period's first poll the last accepted
    /// measurement was sampled than the quickest one, s ([`SampleDelay`]):
    /// 0 on time; a re-sent poll's delay, or a poll held up.
    sampled_after: f64,
    sample_delay: SampleDelay,
    /// The rig's timestamp of the last accepted measurement, µs (its own
    /// clock, any origin), and of the session's first: [`Measurement::t`]
    /// (and so `t_backend`) is their difference, integer µs to the last
    /// (as f64 s from a 2⁶² µs origin it would resolve only 1 ms).
    stamp_us: u64,
    first_stamp_us: Option<u64>,
    stats: LinkStats,
    round_trips: Vec<f64>,
    events: EventLog,
    rx: [u8; 2048],
    /// The operator's stop, watched while the drives are being enabled
    /// ([`UdpRig::watch`]): a stop asked for then keeps them off.
    operator: Option<crate::runtime::OperatorStop>,
}

fn link_lost(t: f64, detail: String) -> ActuatorError {
    ActuatorError::LinkLost { t, detail }
}

impl UdpRig {
    /// Opens a UDP socket towards the rig (bound to loopback when the rig
    /// is on loopback), on the machine's clock. Nothing is sent until
    /// [`Actuator::activate`](crate::plant::Actuator::activate) (or a
    /// [`preflight`](crate::runtime::preflight) read, which polls with the
    /// drives off).
    pub fn connect(cfg: UdpRigConfig) -> std::io::Result<Self> {
        Self::connect_with(cfg, Box::new(RealTime::new()))
    }

    /// [`UdpRig::connect`] on the clock `time` (a lock-step one in tests).
    pub fn connect_with(cfg: UdpRigConfig, time: Box<dyn LinkTime>) -> std::io::Result<Self> {
        let local: SocketAddr = match (cfg.addr.is_ipv4(), cfg.addr.ip().is_loopback()) {
            (true, true) => "127.0.0.1:0",
            (true, false) => "0.0.0.0:0",
            (false, true) => "[::1]:0",
            (false, false) => "[::]:0",
        }
        .parse()
        .map_err(std::io::Error::other)?;
        let socket = UdpSocket::bind(local)?;
        socket.connect(cfg.addr)?;
        // Waits go through the `LinkTime` (ppoll on the machine's clock):
        // the socket itself never blocks.
        socket.set_nonblocking(true)?;
        let n = cfg.expected_ticks + 16;
        let t0 = time.now();
        Ok(Self {
            socket,
            time,
            t0,
            seq: 0,
            tick: 0,
            active: false,
            in_force: Command::OFF,
            off_sent: 0,
            filter: SequenceFilter::default(),
            auth: None,
            unopened: None,
            last_valid: None,
            missed_in_row: 0,
            sampled_after: 0.0,
            sample_delay: SampleDelay::default(),
            stamp_us: 0,
            first_stamp_us: None,
            stats: LinkStats::default(),
            round_trips: Vec::with_capacity(n),
            events: EventLog::with_capacity(n.min(100_000)),
            rx: [0; 2048],
            operator: None,
            cfg,
        })
    }

    /// The link's counters so far (round-trip percentiles filled in).
    pub fn stats(&self) -> LinkStats {
        let mut s = self.stats.clone();
        let mut rtt = self.round_trips.clone();
        s.round_trip_us = super::link::Percentiles::of(&mut rtt);
        s
    }

    /// Watches `operator` while the drives are being enabled
    /// ([`Actuator::activate`](crate::plant::Actuator::activate)): a stop
    /// asked for then ends the enabling with the drives never on
    /// (disabling commands sent), and the loop reports the operator's stop.
    pub fn watch(&mut self, operator: crate::runtime::OperatorStop) {
        self.operator = Some(operator);
    }

    /// The link's events so far.
    pub fn events(&self) -> &EventLog {
        &self.events
    }

    fn now(&self) -> f64 {
        self.time.now() - self.t0
    }

    fn event(&mut self, kind: EventKind) {
        let t = self.now();
        self.events.push(Event {
            t,
            tick: self.tick,
            kind,
        });
    }

    /// Joint `i`'s torque `tau` (N·m) as its winding voltage at joint
    /// velocity `qd`: the simulated voltage drive's conversion
    /// ([`MotorState::command_for`]); 0 V for a joint without a motor (the
    /// scenario's validation refuses that).
    fn volts(&self, i: usize, tau: f64, qd: f64) -> f64 {
        self.cfg.motors[i].map_or(0.0, |mut m| {
            m.drive = DriveMode::Voltage;
            m.command = CommandReading::Converted;
            MotorState::new(m).command_for(tau, qd)
        })
    }

    /// The command's values on the wire, in the rig's unit (joint torque,
    /// motor current or winding voltage). A command without ENABLE carries
    /// literal zeros in every mode (never a back-EMF voltage of the last
    /// velocity), and a value that is not finite after the conversion
    /// turns the whole command into drives off with zeros: nothing
    /// non-finite ever leaves the host. Returns the values and whether
    /// the drives stay enabled.
    fn wire_values(&self, command: &Command) -> ([f32; 2], bool) {
        if !command.enable {
            return ([0.0; 2], false);
        }
        let tau = command.tau;
        let value = match &self.cfg.spec.current {
            Some(c) => [c.current(0, tau[0]) as f32, c.current(1, tau[1]) as f32],
            None if self.cfg.spec.voltage => {
                let qd = self
                    .last_valid
                    .and_then(|m| m.theta_dot)
                    .unwrap_or_else(Vector2::zeros);
                [0, 1].map(|i| self.volts(i, tau[i], qd[i]) as f32)
            }
            None => [tau[0] as f32, tau[1] as f32],
        };
        if value.iter().all(|v| v.is_finite()) {
            (value, true)
        } else {
            ([0.0; 2], false)
        }
    }

    /// Opens the session: a hello with a fresh nonce, re-sent once a
    /// period, until the rig's answer verifies under the key, for at most
    /// [`ACTIVATE_TIMEOUT`]; else [`ActuatorError::LinkLost`] (a rig that
    /// is not there, or has another key, looks the same: it never answers).
    fn open_session(&mut self) -> Result<(), ActuatorError> {
        let mut host_nonce = [0; NONCE_LEN];
        random_bytes(&mut host_nonce).map_err(|e| link_lost(self.now(), e.to_string()))?;
        let probe = SessionAuth::hello(self.cfg.key.clone(), host_nonce);
        // Sequence numbers start afresh with every session.
        self.seq = 0;
        self.filter.reset();
        let window = self.window();
        let start = self.now();
        let mut hellos = 0;
        while self.now() - start < ACTIVATE_TIMEOUT {
            self.seq = self.seq.wrapping_add(1);
            let hello = self.seq;
            let mut buf = [0u8; MAX_LEN];
            let n = encode_hello(&mut buf, hello, (self.time.now() * 1e6) as u64, &probe);
            match self.socket.send(&buf[..n]) {
                Ok(_) => self.time.sent(),
                Err(e) if nothing_to_read(&e) => self.stats.send_failures += 1,
                Err(e) => {
                    return Err(link_lost(
                        self.now(),
                        format!("cannot send to the rig: {e}"),
                    ))
                }
            }
            hellos += 1;
            self.stats.hellos_sent += 1;
            let deadline = self.now() + window;
            while let Some(n) = self.receive((deadline - self.now()).max(0.0))? {
                match self.judge_hello(n, hello, &host_nonce) {
                    Ok(auth) => {
                        self.stats.accepted += 1;
                        self.auth = Some(auth);
                        return Ok(());
                    }
                    Err(why) => self.stats.rejected.count(why),
                }
                if self.now() >= deadline {
                    break;
                }
            }
            self.time.sleep(self.cfg.period - window);
        }
        Err(link_lost(
            self.now(),
            format!(
                "the rig at udp://{} answered none of {hellos} hellos with this key within {ACTIVATE_TIMEOUT} s{}: is it running, and does it hold the same key ([rig] key_file)?",
                self.cfg.addr,
                refused(self.stats.send_failures),
            ),
        ))
    }

    /// The session's authentication from the datagram in `rx[..n]`, if it
    /// answers the hello `hello` with `host_nonce` under the key.
    fn judge_hello(
        &mut self,
        n: usize,
        hello: u32,
        host_nonce: &[u8; NONCE_LEN],
    ) -> Result<SessionAuth, Reject> {
        let (h, a) = match decode(&self.rx[..n])? {
            Datagram::HelloAck(h, a) => (h, a),
            _ => return Err(Reject::Stale),
        };
        if a.ack != hello || a.host_nonce != *host_nonce {
            return Err(Reject::Stale);
        }
        let auth = SessionAuth::new(self.cfg.key.clone(), *host_nonce, a.rig_nonce);
        authenticate(&self.rx[..n], &auth)?;
        self.filter.accept(&h)?;
        Ok(auth)
    }

    fn send(&mut self, command: &Command, request: bool) -> Result<u32, ActuatorError> {
        if self.auth.is_none() {
            if let Some(e) = &self.unopened {
                return Err(e.clone());
            }
            if let Err(e) = self.open_session() {
                self.unopened = Some(e.clone());
                return Err(e);
            }
        }
        let (value, enable) = self.wire_values(command);
        let mut flags = 0;
        if enable {
            flags |= FLAG_ENABLE;
        }
        if request {
            flags |= FLAG_REQUEST;
        }
        if enable && command.stopping {
            flags |= FLAG_STOPPING;
        }
        // The unit bit says how the rig is configured, in every command.
        if self.cfg.spec.current.is_some() {
            flags |= FLAG_CURRENT;
        } else if self.cfg.spec.voltage {
            flags |= FLAG_VOLTAGE;
        }
        let watchdog = self.cfg.spec.rig_watchdog_periods as f64 * self.cfg.period;
        // Damping only with the drives on, in N·m·s/rad whatever the
        // values' unit; never on a voltage rig (`interfaces`).
        let damped =
            enable && !self.cfg.spec.voltage && command.damping.iter().all(|d| d.is_finite());
        let msg = CommandMsg {
            tick: self.tick,
            flags,
            value,
            watchdog_us: (watchdog * 1e6).round() as u32,
            damping: if damped {
                [command.damping[0] as f32, command.damping[1] as f32]
            } else {
                [0.0; 2]
            },
        };
        self.seq = self.seq.wrapping_add(1);
        let mut buf = [0u8; MAX_LEN];
        let ts = (self.time.now() * 1e6) as u64;
        let Some(auth) = &self.auth else {
            return Ok(self.seq);
        };
        let n = encode_command(&mut buf, self.seq, ts, &msg, auth);
        match self.socket.send(&buf[..n]) {
            Ok(_) => {
                self.time.sent();
                Ok(self.seq)
            }
            // A refused or full send is a lost datagram; the watchdog
            // decides when that is a lost link.
            Err(e) if nothing_to_read(&e) => {
                self.stats.send_failures += 1;
                Ok(self.seq)
            }
            Err(e) => Err(link_lost(
                self.now(),
                format!("cannot send to the rig: {e}"),
            )),
        }
    }

    /// Takes one datagram from the socket, waiting at most `wait`; `None`
    /// when nothing (valid or not) came.
    fn receive(&mut self, wait: f64) -> Result<Option<usize>, ActuatorError> {
        let ready = self
            .time
            .wait_readable(&self.socket, wait)
            .map_err(|e| link_lost(self.now(), format!("socket: {e}")))?;
        if !ready {
            return Ok(None);
        }
        match self.socket.recv(&mut self.rx) {
            Ok(n) => {
                self.time.received();
                self.stats.received += 1;
                Ok(Some(n))
            }
            // The rig's port answered an earlier send unreachable.
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {
                self.stats.send_failures += 1;
                Ok(None)
            }
            Err(e) if nothing_to_read(&e) => Ok(None),
            Err(e) => Err(link_lost(self.now(), format!("cannot receive: {e}"))),
        }
    }

    /// Judges the datagram in `rx[..n]`: a measurement answering a poll
    /// with sequence number in `polls` (first, last), or why not.
    fn judge(&mut self, n: usize, polls: (u32, u32)) -> Result<MeasurementMsg, Reject> {
        let auth = self.auth.as_ref().ok_or(Reject::BadMac)?;
        let (h, m) = match decode_authenticated(&self.rx[..n], auth)? {
            Datagram::Measurement(h, m) => (h, m),
            _ => return Err(Reject::BadKind),
        };
        self.filter.accept(&h)?;
        let answers = !seq_after(polls.0, m.ack) && !seq_after(m.ack, polls.1);
        if answers {
            self.stamp_us = h.timestamp_us;
            self.first_stamp_us.get_or_insert(h.timestamp_us);
            Ok(m)
        } else {
            Err(Reject::Stale)
        }
    }

    /// A measurement as the loop sees it, stamped with the rig's own clock
    /// from the session's first measurement (s, from integer µs; logged as
    /// `t_backend`, never used for the plan).
    fn measurement(&self, m: &MeasurementMsg) -> Measurement {
        let t = self.stamp_secs();
        let bit = |b| m.status & b != 0;
        let v2 = |v: [f32; 2]| Vector2::new(v[0] as f64, v[1] as f64);
        let strap = !bit(STATUS_NO_STRAP_SENSORS);
        let foot = !bit(STATUS_NO_FOOT_SENSOR);
        Measurement {
            t,
            theta: v2(m.theta),
            theta_dot: bit(STATUS_VELOCITY_VALID).then(|| v2(m.theta_dot)),
            tau_hr: if strap {
                v2(m.tau_hr)
            } else {
                Vector2::repeat(f64::NAN)
            },
            foot_normal_force: if foot { m.foot_force as f64 } else { f64::NAN },
            status: Status {
                estop: bit(STATUS_ESTOP),
                drive_fault: bit(STATUS_DRIVE_FAULT),
                drives_enabled: bit(STATUS_DRIVES_ENABLED),
                encoders_valid: bit(STATUS_ENCODERS_VALID),
                // Bit 4 speaks for the force sensors the rig has.
                force_valid: bit(STATUS_FORCE_VALID) || !(strap || foot),
                strap_sensors: strap,
                foot_sensor: foot,
            },
            fresh: true,
        }
    }

    /// The last accepted measurement's rig timestamp from the session's
    /// first, s (integer µs to the last; negative, never a wrapped 2⁶⁴ µs,
    /// from a rig that restarted its clock since).
    fn stamp_secs(&self) -> f64 {
        let first = self.first_stamp_us.unwrap_or(self.stamp_us);
        (self.stamp_us as i64).wrapping_sub(first as i64) as f64 * 1e-6
    }

    /// Drops what queued since the last period (late replies, strays):
    /// each is judged and counted, none used.
    fn drain(&mut self) -> Result<(), ActuatorError> {
        while self
            .time
            .wait_readable(&self.socket, 0.0)
            .map_err(|e| link_lost(self.now(), format!("socket: {e}")))?
        {
            match self.socket.recv(&mut self.rx) {
                Ok(n) => {
                    self.time.received();
                    self.stats.received += 1;
                    // No poll of this period is out yet: anything valid is
                    // stale.
                    let next = self.seq.wrapping_add(1);
                    let why = self.judge(n, (next, next)).err().unwrap_or(Reject::Stale);
                    self.stats.rejected.count(why);
                    self.event(EventKind::Rejected(why));
                }
                Err(e) if nothing_to_read(&e) => return Ok(()),
                Err(e) => return Err(link_lost(self.now(), format!("cannot receive: {e}"))),
            }
        }
        Ok(())
    }

    /// The reply window of a poll, s.
    fn window(&self) -> f64 {
        self.cfg.period * self.cfg.spec.reply_timeout
    }

    /// One poll with its retries: the period's measurement, or `None`.
    fn poll(&mut self, window: f64) -> Result<Option<MeasurementMsg>, ActuatorError> {
        let start = self.time.now();
        // Time into the window. Compared with 1 ns to spare: on a virtual
        // clock a sum of waits can fall short of a deadline by a rounding
        // error that no further wait of that size would cover.
        let elapsed = |rig: &Self| rig.time.now() - start;
        let reached = |rig: &Self, at: f64| elapsed(rig) + 1e-9 >= at;
        let tries = self.cfg.spec.retries.saturating_add(1);
        let slice = window / tries as f64;
        let command = self.in_force;
        let first = self.send(&command, true)?;
        self.stats.polls_sent += 1;
        let mut last = first;
        let mut sent = 1;
        loop {
            if reached(self, window) {
                return Ok(None);
            }
            let now = elapsed(self);
            let retry_at = slice * sent as f64;
            let wait = (retry_at.min(window) - now).max(0.0);
            match self.receive(wait)? {
                Some(n) => match self.judge(n, (first, last)) {
                    Ok(m) => {
                        // Sampled after the first poll by the rig's stamp
                        // against its clock's offset: a retry's answer by
                        // about that retry's delay.
                        let round_trip = self.time.now() - start;
                        let stamp = self.stamp_secs();
                        self.sampled_after = self.sample_delay.delay(stamp, start, round_trip);
                        // Within the room reserved at connect: never allocates.
                        if self.round_trips.len() < self.round_trips.capacity() {
                            self.round_trips.push(round_trip * 1e6);
                        }
                        return Ok(Some(m));
                    }
                    Err(why) => {
                        self.stats.rejected.count(why);
                        self.event(EventKind::Rejected(why));
                    }
                },
                None => {
                    if reached(self, window) {
                        return Ok(None);
                    }
                    if sent < tries && reached(self, retry_at) {
                        last = self.send(&command, true)?;
                        sent += 1;
                        self.stats.polls_sent += 1;
                        self.stats.retries += 1;
                        self.event(EventKind::Retry);
                    }
                }
            }
        }
    }
}

/// ", N sends refused or full" when the socket refused or could not take
/// any: a link error then says its datagrams never left.
fn refused(failures: u64) -> String {
    if failures == 0 {
        String::new()
    } else {
        format!(
            "; {failures} of the sends refused or full at the socket (the rig's port unreachable?)"
        )
    }
}
