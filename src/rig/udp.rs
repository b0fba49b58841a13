//! The rig over UDP: an [`Actuator`] that polls the rig once per control
//! period (`docs/rig-protocol.md`).

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use nalgebra::Vector2;

use super::link::nothing_to_read;
use super::link::{Event, EventKind, EventLog, LinkStats};
use super::protocol::{
    decode, encode_command, seq_after, CommandMsg, Datagram, MeasurementMsg, Reject,
    SequenceFilter, FLAG_CURRENT, FLAG_ENABLE, FLAG_REQUEST, FLAG_VOLTAGE, MAX_LEN,
    STATUS_DRIVES_ENABLED, STATUS_DRIVE_FAULT, STATUS_ENCODERS_VALID, STATUS_ESTOP,
    STATUS_FORCE_VALID, STATUS_NO_FOOT_SENSOR, STATUS_NO_STRAP_SENSORS, STATUS_RIG_WATCHDOG,
    STATUS_VELOCITY_VALID,
};
use crate::plant::{
    Actuator, ActuatorError, Command, CommandInterface, Interfaces, Measurement, MotorState, Status,
};
use crate::scenario::{CommandReading, DriveMode, Motor, RigSpec};

/// How long [`UdpRig::activate`] waits for the rig to report its drives
/// enabled, s.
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
}

/// The host side of the rig link. Each [`Actuator::read`] polls the rig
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
    epoch: Instant,
    t0: Instant,
    seq: u32,
    tick: u32,
    active: bool,
    in_force: Command,
    /// Drives-off commands (not polls) sent since the last enabling one;
    /// a stop sends [`OFF_REPEATS`] in all, whichever path it takes.
    off_sent: u32,
    filter: SequenceFilter,
    last_valid: Option<Measurement>,
    missed_in_row: u32,
    stats: LinkStats,
    round_trips: Vec<f64>,
    events: EventLog,
    rx: [u8; 2048],
}

fn link_lost(t: f64, detail: String) -> ActuatorError {
    ActuatorError::LinkLost { t, detail }
}

impl UdpRig {
    /// Opens a UDP socket towards the rig (bound to loopback when the rig
    /// is on loopback). Nothing is sent until [`Actuator::activate`].
    pub fn connect(cfg: UdpRigConfig) -> std::io::Result<Self> {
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
        // Waits go through `wait_readable` (ppoll, ns resolution): a
        // socket timeout (SO_RCVTIMEO) counts in scheduler ticks, up to
        // 4 ms, longer than a 1 kHz period.
        socket.set_nonblocking(true)?;
        let n = cfg.expected_ticks + 16;
        let now = Instant::now();
        Ok(Self {
            socket,
            epoch: now,
            t0: now,
            seq: 0,
            tick: 0,
            active: false,
            in_force: Command::OFF,
            off_sent: 0,
            filter: SequenceFilter::default(),
            last_valid: None,
            missed_in_row: 0,
            stats: LinkStats::default(),
            round_trips: Vec::with_capacity(n),
            events: EventLog::with_capacity(n.min(100_000)),
            rx: [0; 2048],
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

    /// The link's events so far.
    pub fn events(&self) -> &EventLog {
        &self.events
    }

    fn now(&self) -> f64 {
        self.t0.elapsed().as_secs_f64()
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

    fn send(&mut self, command: &Command, request: bool) -> Result<u32, ActuatorError> {
        let mut flags = 0;
        if command.enable {
            flags |= FLAG_ENABLE;
        }
        if request {
            flags |= FLAG_REQUEST;
        }
        let tau = command.applied();
        let value = match &self.cfg.spec.current {
            Some(c) => {
                flags |= FLAG_CURRENT;
                [c.current(0, tau[0]) as f32, c.current(1, tau[1]) as f32]
            }
            None if self.cfg.spec.voltage => {
                flags |= FLAG_VOLTAGE;
                let qd = self
                    .last_valid
                    .and_then(|m| m.theta_dot)
                    .unwrap_or_else(Vector2::zeros);
                [0, 1].map(|i| self.volts(i, tau[i], qd[i]) as f32)
            }
            None => [tau[0] as f32, tau[1] as f32],
        };
        let watchdog = self.cfg.spec.rig_watchdog_periods as f64 * self.cfg.period;
        let msg = CommandMsg {
            tick: self.tick,
            flags,
            value,
            watchdog_us: (watchdog * 1e6).round() as u32,
        };
        self.seq = self.seq.wrapping_add(1);
        let mut buf = [0u8; MAX_LEN];
        let ts = self.epoch.elapsed().as_micros() as u64;
        let n = encode_command(&mut buf, self.seq, ts, &msg);
        match self.socket.send(&buf[..n]) {
            Ok(_) => Ok(self.seq),
            // A refused or full send is a lost datagram; the watchdog
            // decides when that is a lost link.
            Err(e) if nothing_to_read(&e) => Ok(self.seq),
            Err(e) => Err(link_lost(
                self.now(),
                format!("cannot send to the rig: {e}"),
            )),
        }
    }

    /// Takes one datagram from the socket, waiting at most `wait`; `None`
    /// when nothing (valid or not) came.
    fn receive(&mut self, wait: Duration) -> Result<Option<usize>, ActuatorError> {
        let ready = wait_readable(&self.socket, wait)
            .map_err(|e| link_lost(self.now(), format!("socket: {e}")))?;
        if !ready {
            return Ok(None);
        }
        match self.socket.recv(&mut self.rx) {
            Ok(n) => {
                self.stats.received += 1;
                Ok(Some(n))
            }
            Err(e) if nothing_to_read(&e) => Ok(None),
            Err(e) => Err(link_lost(self.now(), format!("cannot receive: {e}"))),
        }
    }

    /// Judges the datagram in `rx[..n]`: a measurement answering a poll
    /// with sequence number in `polls` (first, last), or why not.
    fn judge(&mut self, n: usize, polls: (u32, u32)) -> Result<MeasurementMsg, Reject> {
        let (h, m) = match decode(&self.rx[..n])? {
            Datagram::Measurement(h, m) => (h, m),
            Datagram::Command(..) => return Err(Reject::BadKind),
        };
        self.filter.accept(&h)?;
        let answers = !seq_after(polls.0, m.ack) && !seq_after(m.ack, polls.1);
        if answers {
            Ok(m)
        } else {
            Err(Reject::Stale)
        }
    }

    fn measurement(&self, m: &MeasurementMsg, t: f64) -> Measurement {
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

    /// Drops what queued since the last period (late replies, strays):
    /// each is judged and counted, none used.
    fn drain(&mut self) -> Result<(), ActuatorError> {
        loop {
            match self.socket.recv(&mut self.rx) {
                Ok(n) => {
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
    }

    /// One poll with its retries: the period's measurement, or `None`.
    fn poll(&mut self, window: Duration) -> Result<Option<MeasurementMsg>, ActuatorError> {
        let start = Instant::now();
        let tries = self.cfg.spec.retries.saturating_add(1);
        let slice = window / tries;
        let command = self.in_force;
        let first = self.send(&command, true)?;
        self.stats.polls_sent += 1;
        let mut last = first;
        let mut sent = 1;
        loop {
            let elapsed = start.elapsed();
            if elapsed >= window {
                return Ok(None);
            }
            let retry_at = slice * sent;
            let wait = retry_at.min(window).saturating_sub(elapsed);
            match self.receive(wait)? {
                Some(n) => match self.judge(n, (first, last)) {
                    Ok(m) => {
                        // Within the room reserved at connect: never allocates.
                        if self.round_trips.len() < self.round_trips.capacity() {
                            self.round_trips.push(start.elapsed().as_secs_f64() * 1e6);
                        }
                        return Ok(Some(m));
                    }
                    Err(why) => {
                        self.stats.rejected.count(why);
                        self.event(EventKind::Rejected(why));
                    }
                },
                None => {
                    if start.elapsed() >= window {
                        return Ok(None);
                    }
                    if sent < tries && start.elapsed() >= retry_at {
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

impl Actuator for UdpRig {
    fn name(&self) -> &'static str {
        "rig"
    }

    /// The protocol carries velocities (where the rig sets their valid
    /// bit), the strap sensors' interaction torque and the foot force,
    /// unless the rig's last measurement (the preflight's, before anything
    /// is enabled) declared them absent (status bits 7, 8); the drives take
    /// torque, current with `[rig.current]`, or voltage with `[rig] voltage`.
    fn interfaces(&self) -> Interfaces {
        let status = self.last_valid.map(|m| m.status).unwrap_or_default();
        Interfaces {
            velocity: true,
            interaction_torque: status.strap_sensors,
            foot_force: status.foot_sensor,
            command: if self.cfg.spec.current.is_some() {
                CommandInterface::Current
            } else if self.cfg.spec.voltage {
                CommandInterface::Voltage
            } else {
                CommandInterface::Torque
            },
        }
    }

    /// Sends drives-off once, then asks the rig to enable its drives (zero
    /// torque) and waits up to
    /// [`ACTIVATE_TIMEOUT`] for a measurement that says they are; time 0 of
    /// the session is when it starts asking.
    fn activate(&mut self) -> Result<(), ActuatorError> {
        self.t0 = Instant::now();
        self.filter.reset();
        // A disabling command first: a rig whose watchdog latched in an
        // earlier session honours an enabling one only after it.
        self.send(&Command::OFF, false)?;
        self.stats.commands_sent += 1;
        self.off_sent = 0;
        self.in_force = Command::torque(Vector2::zeros());
        let window = Duration::from_secs_f64(self.cfg.period * self.cfg.spec.reply_timeout);
        while self.t0.elapsed().as_secs_f64() < ACTIVATE_TIMEOUT {
            self.drain()?;
            if let Some(m) = self.poll(window)? {
                let t = self.now();
                let m = self.measurement(&m, t);
                if m.status.estop {
                    self.halt();
                    return Err(ActuatorError::EStop { t });
                }
                if m.status.drive_fault {
                    self.halt();
                    return Err(ActuatorError::DriveFault {
                        t,
                        detail: "the rig reports a drive fault; not enabling".into(),
                    });
                }
                if m.status.drives_enabled {
                    self.stats.accepted += 1;
                    self.last_valid = Some(m);
                    self.active = true;
                    return Ok(());
                }
            }
            std::thread::sleep(Duration::from_secs_f64(self.cfg.period).saturating_sub(window));
        }
        self.halt();
        Err(link_lost(
            self.now(),
            format!(
                "the rig at udp://{} did not report its drives enabled within {ACTIVATE_TIMEOUT} s ({} polls, {} replies)",
                self.cfg.addr, self.stats.polls_sent, self.stats.received
            ),
        ))
    }

    fn deactivate(&mut self) -> Result<(), ActuatorError> {
        self.halt();
        Ok(())
    }

    fn read(&mut self) -> Result<Measurement, ActuatorError> {
        self.tick = self.tick.wrapping_add(1);
        self.drain()?;
        let window = Duration::from_secs_f64(self.cfg.period * self.cfg.spec.reply_timeout);
        let got = self.poll(window)?;
        let t = self.now();
        match got {
            Some(m) => {
                self.stats.accepted += 1;
                self.missed_in_row = 0;
                let rig_watchdog = m.status & STATUS_RIG_WATCHDOG != 0;
                let m = self.measurement(&m, t);
                self.last_valid = Some(m);
                let status = m.status;
                // An e-stop or drive fault goes to the safety monitor, which
                // latches it; drives off for no reported reason stops here.
                if self.active && !status.drives_enabled && !status.estop && !status.drive_fault {
                    let why = if rig_watchdog {
                        "the rig's watchdog disabled its drives"
                    } else {
                        "the rig reports its drives disabled"
                    };
                    return Err(ActuatorError::DriveFault {
                        t,
                        detail: why.into(),
                    });
                }
                Ok(m)
            }
            None => {
                self.stats.missed_samples += 1;
                self.missed_in_row += 1;
                self.stats.max_missed_in_row = self.stats.max_missed_in_row.max(self.missed_in_row);
                self.event(EventKind::Missed);
                let limit = self.cfg.spec.watchdog_periods;
                match self.last_valid {
                    Some(last) if self.missed_in_row < limit => Ok(Measurement {
                        t,
                        fresh: false,
                        ..last
                    }),
                    Some(last) => Err(link_lost(
                        t,
                        format!(
                            "watchdog: no valid measurement in {limit} consecutive periods ({:.1} ms); the last at t = {:.4} s",
                            limit as f64 * self.cfg.period * 1e3,
                            last.t
                        ),
                    )),
                    None => Err(link_lost(t, "watchdog: no valid measurement yet".into())),
                }
            }
        }
    }

    fn write(&mut self, command: &Command) -> Result<(), ActuatorError> {
        self.in_force = *command;
        if command.enable {
            self.off_sent = 0;
        } else if self.off_sent >= OFF_REPEATS {
            // Drives off is already out as often as a stop sends it.
            return Ok(());
        } else {
            self.off_sent += 1;
        }
        self.send(command, false)?;
        self.stats.commands_sent += 1;
        Ok(())
    }
}

impl UdpRig {
    /// Zero torque, drives off, sent until [`OFF_REPEATS`] drives-off
    /// commands are out since the last enabling one (the link may be
    /// lossy; a safety stop's own period already sent one);
    /// send errors are ignored: this is what every stop does.
    fn halt(&mut self) {
        self.in_force = Command::OFF;
        while self.off_sent < OFF_REPEATS {
            self.off_sent += 1;
            if self.send(&Command::OFF, false).is_ok() {
                self.stats.commands_sent += 1;
            }
        }
        self.active = false;
    }
}

impl Drop for UdpRig {
    fn drop(&mut self) {
        if self.active {
            self.halt();
        }
    }
}

/// Waits until `socket` has a datagram to read, at most `timeout`: ppoll(2),
/// whose timeout has nanosecond resolution (a socket's SO_RCVTIMEO rounds up
/// to scheduler ticks, as much as 4 ms). An interrupted wait reports
/// nothing ready; the caller's deadline logic goes on.
pub fn wait_readable(socket: &UdpSocket, timeout: Duration) -> std::io::Result<bool> {
    use std::os::fd::AsRawFd;
    let mut fd = libc::pollfd {
        fd: socket.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask.
    let rc = unsafe { libc::ppoll(&mut fd, 1, &ts, std::ptr::null()) };
    if rc < 0 {
        let e = std::io::Error::last_os_error();
        return if e.kind() == ErrorKind::Interrupted {
            Ok(false)
        } else {
            Err(e)
        };
    }
    Ok(rc > 0)
}
