//! The rig over UDP as the loop's backend: the [`Actuator`] it is
//! (activate, read, write, deactivate), a retried answer referred back to
//! the period's instant, and the stop that ends with the drives confirmed
//! off.

use nalgebra::Vector2;

use super::{link_lost, refused, UdpRig, ACTIVATE_TIMEOUT, OFF_REPEATS};
use crate::plant::{Actuator, ActuatorError, Command, CommandInterface, Interfaces, Measurement};
use crate::rig::link::CONFIRM_TIMEOUT;
use crate::rig::link::{DrivesOff, EventKind};
use crate::wire::protocol::{STATUS_DRIVES_ENABLED, STATUS_RIG_WATCHDOG};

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
            // Protocol version 3's command carries the drives' damping, in
            // N·m·s/rad with torque and current values; a voltage rig's
            // drives cannot add a torque (rig-protocol.md).
            damping: !self.cfg.spec.voltage,
        }
    }

    /// Sends drives-off once, then asks the rig to enable its drives (zero
    /// torque) and waits up to
    /// [`ACTIVATE_TIMEOUT`] for a measurement that says they are; time 0 of
    /// the session is when it starts asking.
    fn activate(&mut self) -> Result<(), ActuatorError> {
        self.t0 = self.time.now();
        self.filter.reset();
        // The rig may have restarted its clock: the offset is set afresh.
        self.sample_delay.reset();
        // A disabling command first: a rig whose watchdog latched in an
        // earlier session honours an enabling one only after it.
        self.send(&Command::OFF, false)?;
        self.stats.commands_sent += 1;
        self.off_sent = 0;
        self.in_force = Command::torque(Vector2::zeros());
        let window = self.window();
        while self.now() < ACTIVATE_TIMEOUT {
            if self
                .operator
                .as_ref()
                .is_some_and(|o| o.request().is_some())
            {
                // Told to stop while enabling: never enable; disabling
                // commands out, the loop reports the operator's stop.
                self.halt();
                return Err(link_lost(
                    self.now(),
                    "the operator's stop came while the drives were being enabled; not enabling"
                        .into(),
                ));
            }
            self.drain()?;
            if let Some(m) = self.poll(window)? {
                let t = self.now();
                let m = self.measurement(&m);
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
            self.time.sleep(self.cfg.period - window);
        }
        self.halt();
        Err(link_lost(
            self.now(),
            format!(
                "the rig at udp://{} did not report its drives enabled within {ACTIVATE_TIMEOUT} s ({} polls, {} replies){}",
                self.cfg.addr,
                self.stats.polls_sent,
                self.stats.received,
                refused(self.stats.send_failures),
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
        let got = self.poll(self.window())?;
        let t = self.now();
        match got {
            Some(m) => {
                self.stats.accepted += 1;
                self.missed_in_row = 0;
                let rig_watchdog = m.status & STATUS_RIG_WATCHDOG != 0;
                let m = self.at_period_start(self.measurement(&m));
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
                    None => Err(link_lost(
                        t,
                        format!(
                            "watchdog: no valid measurement yet: is a rig listening at udp://{}?",
                            self.cfg.addr
                        ),
                    )),
                }
            }
        }
    }

    fn write(&mut self, command: &Command) -> Result<(), ActuatorError> {
        if self.in_force.enable && !command.enable {
            // The loop's stop reaches the link: its host time is the stop
            // row's in rig-events.csv (one clock for every row).
            self.event(EventKind::DrivesOffSent);
        }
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
    /// A measurement the rig sampled δ = `sampled_after` s later in the
    /// period than the quickest ([`super::SampleDelay`]: a re-sent poll's
    /// answer, a poll held up on the way, a rig that answered late),
    /// referred back to the period's instant along its velocity
    /// (θ − θ̇ · δ), so that the controller sees every sample on the
    /// loop's grid: a sample a millisecond late otherwise kicks the
    /// observer by that much motion (a retry shifts it by up to the reply
    /// window, 0.3 of a period). Its rig time `t` is referred back with
    /// it, so that angle and time stay one sample (the safety monitor's
    /// velocity check divides by the rig's time between samples). Without
    /// a velocity it is left as it is.
    fn at_period_start(&self, mut m: Measurement) -> Measurement {
        if let Some(qd) = m.theta_dot {
            m.theta -= qd * self.sampled_after;
            m.t -= self.sampled_after;
        }
        m
    }

    /// What the host knows of the drives after its last stop.
    pub fn drives_off(&self) -> Option<DrivesOff> {
        self.stats.drives_off
    }

    /// Zero torque, drives off, sent until [`OFF_REPEATS`] drives-off
    /// commands are out since the last enabling one (the link may be
    /// lossy; a safety stop's own period already sent one), then confirmed:
    /// one drives-off poll a period until a reply shows DRIVES ENABLED
    /// clear, for at most [`CONFIRM_TIMEOUT`] (every such poll is itself a
    /// disabling command). The outcome goes into the link's counters and
    /// events. Send errors are ignored: this is what every stop does.
    fn halt(&mut self) {
        if self.in_force.enable {
            self.event(EventKind::DrivesOffSent);
        }
        self.in_force = Command::OFF;
        if self.auth.is_none() {
            // No session was ever opened: the rig took no command from
            // this host, and nothing can be confirmed.
            self.active = false;
            return;
        }
        while self.off_sent < OFF_REPEATS {
            self.off_sent += 1;
            if self.send(&Command::OFF, false).is_ok() {
                self.stats.commands_sent += 1;
            }
        }
        self.active = false;
        self.confirm_off();
    }

    fn confirm_off(&mut self) {
        let window = self.window();
        let start = self.now();
        let mut polls = 0;
        let confirmed = loop {
            if self.drain().is_err() {
                break None;
            }
            polls += 1;
            match self.poll(window) {
                Ok(Some(m)) => {
                    let t = self.now();
                    if m.status & STATUS_DRIVES_ENABLED == 0 {
                        self.stats.accepted += 1;
                        self.last_valid = Some(self.measurement(&m));
                        break Some(t);
                    }
                }
                Ok(None) => {}
                Err(_) => break None,
            }
            if self.now() - start >= CONFIRM_TIMEOUT {
                break None;
            }
            self.time.sleep(self.cfg.period - window);
        };
        self.stats.drives_off = Some(DrivesOff {
            confirmed: confirmed.is_some(),
            t: confirmed,
            polls,
        });
        self.event(if confirmed.is_some() {
            EventKind::DrivesOffConfirmed
        } else {
            EventKind::DrivesOffUnconfirmed
        });
    }
}

impl Drop for UdpRig {
    fn drop(&mut self) {
        if self.active {
            self.halt();
        }
    }
}
