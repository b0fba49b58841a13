//! The emulated rig's hardware: its drives (enabled, commanded, damped),
//! its sensors' sample with their status bits, the faults injected into
//! them, and the commands that reach them.

use nalgebra::Vector2;

use super::config::{MAX_DAMPING, STOP_FADE};
use super::{Emulator, Session};
use crate::plant::{Command, Simulation};
use crate::rig::faults::InjectedFault;
use crate::wire::protocol::{
    CommandMsg, MeasurementMsg, FLAG_CURRENT, FLAG_ENABLE, FLAG_STOPPING, FLAG_VOLTAGE,
    STATUS_DRIVES_ENABLED, STATUS_DRIVE_FAULT, STATUS_ENCODERS_VALID, STATUS_ESTOP,
    STATUS_FORCE_VALID, STATUS_NO_FOOT_SENSOR, STATUS_NO_STRAP_SENSORS, STATUS_RIG_WATCHDOG,
    STATUS_VELOCITY_VALID,
};

impl Emulator {
    /// Announces, once each, the faults whose time has come, and latches
    /// the e-stop and drive faults.
    pub(super) fn faults_at(&mut self, t: f64) {
        for i in 0..self.cfg.faults.len() {
            let f = self.cfg.faults[i];
            let at = match f {
                InjectedFault::Freeze { at, .. }
                | InjectedFault::Nan { at, .. }
                | InjectedFault::Velocity { at, .. }
                | InjectedFault::Angle { at, .. }
                | InjectedFault::EStop { at }
                | InjectedFault::DriveFault { at }
                | InjectedFault::Silent { at } => at,
                InjectedFault::Loss { .. }
                | InjectedFault::Latency { .. }
                | InjectedFault::EnableDelay { .. }
                | InjectedFault::Absent { .. } => 0.0,
            };
            if t < at || self.announced[i] {
                continue;
            }
            self.announced[i] = true;
            match f {
                InjectedFault::EStop { .. } => self.estop = true,
                InjectedFault::DriveFault { .. } => self.drive_fault = true,
                _ => {}
            }
            if matches!(
                f,
                InjectedFault::EStop { .. } | InjectedFault::DriveFault { .. }
            ) {
                self.set_drives(false, Vector2::zeros());
            }
            self.say(t, &format!("fault {f} begins"));
        }
    }

    pub(super) fn active(&self, t: f64, which: impl Fn(&InjectedFault) -> Option<f64>) -> bool {
        self.cfg.faults.iter().filter_map(which).any(|at| t >= at)
    }

    pub(super) fn set_drives(&mut self, on: bool, tau: Vector2<f64>) {
        self.set_damped_drives(on, tau, Vector2::zeros());
    }

    /// [`Emulator::set_drives`], the drives damping by `damping`
    /// (N·m·s/rad) at the plant's physics step.
    fn set_damped_drives(&mut self, on: bool, tau: Vector2<f64>, damping: Vector2<f64>) {
        let on = on && !self.estop && !self.drive_fault && !self.watchdog_tripped;
        self.enabled = on;
        self.ever_enabled |= on;
        let _ = self.plant.write(&if on {
            Command {
                damping,
                ..Command::torque(tau)
            }
        } else {
            Command::OFF
        });
    }

    fn status(&self) -> u16 {
        let mut s = STATUS_ENCODERS_VALID | STATUS_FORCE_VALID | STATUS_VELOCITY_VALID;
        for f in &self.cfg.faults {
            if let InjectedFault::Absent { sensor } = *f {
                s |= [STATUS_NO_STRAP_SENSORS, STATUS_NO_FOOT_SENSOR][sensor];
            }
        }
        if self.enabled {
            s |= STATUS_DRIVES_ENABLED;
        }
        if self.estop {
            s |= STATUS_ESTOP;
        }
        if self.drive_fault {
            s |= STATUS_DRIVE_FAULT;
        }
        if self.watchdog_tripped {
            s |= STATUS_RIG_WATCHDOG;
        }
        s
    }

    /// The sensors now, with the encoder faults applied.
    pub(super) fn sample(&mut self, t: f64, ack: u32, tick: u32) -> MeasurementMsg {
        let m = self.plant.read().ok();
        // A rig samples its encoders when the poll arrives; the plant was
        // last stepped up to `steps · physics_dt`, up to a physics step
        // earlier: the angles are carried on along the velocity to `t`.
        let lead = self.session.as_ref().map_or(0.0, |s| {
            (t - s.steps as f64 * self.cfg.physics_dt).clamp(0.0, self.cfg.physics_dt)
        });
        let (mut theta, mut theta_dot, tau_hr, foot) = match m {
            Some(m) => {
                let qd = m.theta_dot.unwrap_or_default();
                let q = m.theta + qd * lead;
                (
                    [q[0] as f32, q[1] as f32],
                    [qd[0] as f32, qd[1] as f32],
                    [m.tau_hr[0] as f32, m.tau_hr[1] as f32],
                    m.foot_normal_force as f32,
                )
            }
            None => ([f32::NAN; 2], [f32::NAN; 2], [f32::NAN; 2], f32::NAN),
        };
        // An absent sensor's field is sent as 0 (the host ignores it).
        let (mut tau_hr, mut foot) = (tau_hr, foot);
        for f in &self.cfg.faults {
            match *f {
                InjectedFault::Absent { sensor: 0 } => tau_hr = [0.0; 2],
                InjectedFault::Absent { .. } => foot = 0.0,
                _ => {}
            }
        }
        for (j, th) in theta.iter_mut().enumerate() {
            let frozen = self.active(t, |f| match *f {
                InjectedFault::Freeze { joint, at } if joint == j => Some(at),
                _ => None,
            });
            if frozen {
                *th = *self.frozen[j].get_or_insert(*th);
            }
            for f in &self.cfg.faults {
                match *f {
                    InjectedFault::Angle { joint, value, at } if joint == j && t >= at => {
                        *th = value as f32;
                    }
                    InjectedFault::Velocity { joint, value, at } if joint == j && t >= at => {
                        theta_dot[j] = value as f32;
                    }
                    InjectedFault::Nan { joint, at } if joint == j && t >= at => {
                        *th = f32::NAN;
                        theta_dot[j] = f32::NAN;
                    }
                    _ => {}
                }
            }
        }
        MeasurementMsg {
            ack,
            tick,
            status: self.status(),
            theta,
            theta_dot,
            tau_hr,
            foot_force: foot,
        }
    }

    /// Steps the plant's physics up to session time `t`.
    pub(super) fn catch_up(&mut self, s: &mut Session, t: f64) {
        let dt = self.cfg.physics_dt;
        let lag = t - s.steps as f64 * dt;
        if lag > self.report.max_lag {
            self.report.max_lag = lag;
        }
        // 1 ns of slack: a time that is a whole number of steps on paper
        // (a lock-step tick) is one in floating point too.
        while (s.steps + 1) as f64 * dt <= t + 1e-9 {
            if let Err(e) = self.plant.advance(dt) {
                if !self.drive_fault {
                    self.drive_fault = true;
                    self.set_drives(false, Vector2::zeros());
                    self.say(t, &format!("plant: {e}; drive fault, drives off"));
                }
                // The plant cannot go on; time still does.
            }
            s.steps += 1;
        }
    }

    /// Whether the drives, asked for at `t`, have finished enabling
    /// ([`InjectedFault::EnableDelay`]; at once without it).
    fn enable_ready(&mut self, t: f64) -> bool {
        let asked = *self.enable_asked.get_or_insert(t);
        let delay = self.cfg.faults.iter().find_map(|f| match *f {
            InjectedFault::EnableDelay { secs } => Some(secs),
            _ => None,
        });
        delay.is_none_or(|d| t - asked >= d)
    }

    pub(super) fn command(&mut self, t: f64, c: &CommandMsg) {
        if c.flags & FLAG_STOPPING != 0 && !self.exercise_ended {
            // A rig has no injected disturbances: the emulated ones are
            // the exercise's, and end with it, as in `testbed run`.
            self.exercise_ended = true;
            self.plant.end_exercise(crate::plant::Fade {
                start: t,
                over: STOP_FADE,
            });
            self.say(
                t,
                "host: a controlled stop; the emulated exercise ends (τHR and τL fade over 0.5 s)",
            );
        }
        let asked = c.flags & FLAG_ENABLE != 0;
        if !asked {
            self.enable_asked = None;
        }
        let want = asked && self.enable_ready(t);
        let unit = |current: bool, voltage: bool| match (current, voltage) {
            (true, false) => "current",
            (false, true) => "voltage",
            (false, false) => "torque",
            (true, true) => "current and voltage",
        };
        let sent = unit(c.flags & FLAG_CURRENT != 0, c.flags & FLAG_VOLTAGE != 0);
        let takes = unit(self.cfg.spec.current.is_some(), self.cfg.spec.voltage);
        if sent != takes && !self.drive_fault {
            self.drive_fault = true;
            self.set_drives(false, Vector2::zeros());
            let why = format!(
                "a {sent} command, but this rig takes {takes} ([rig.current] or [rig] voltage)"
            );
            self.say(t, &format!("drive fault: {why}; drives off"));
            return;
        }
        if !c.value.iter().all(|v| v.is_finite()) {
            if !self.drive_fault {
                self.drive_fault = true;
                self.set_drives(false, Vector2::zeros());
                self.say(t, "drive fault: non-finite command value; drives off");
            }
            return;
        }
        let voltage = self.cfg.spec.voltage && c.damping != [0.0; 2];
        if voltage || !c.damping.iter().all(|d| d.is_finite() && *d >= 0.0) {
            if !self.drive_fault {
                self.drive_fault = true;
                self.set_drives(false, Vector2::zeros());
                let why = if voltage {
                    "damping asked of a voltage rig"
                } else {
                    "a damping that is negative or not finite"
                };
                self.say(t, &format!("drive fault: {why}; drives off"));
            }
            return;
        }
        let damping = Vector2::from_fn(|i, _| (c.damping[i] as f64).min(MAX_DAMPING));
        let tau = Vector2::from_fn(|i, _| {
            let v = c.value[i] as f64;
            match &self.cfg.spec.current {
                Some(spec) => spec.torque(i, v),
                None => v,
            }
        });
        if !want && self.watchdog_tripped {
            self.watchdog_tripped = false;
            self.say(t, "rig watchdog reset by a disabling command");
        }
        let was = self.enabled;
        let zero = tau == Vector2::zeros();
        self.set_damped_drives(want, tau, damping);
        if self.enabled && zero && !self.zero_torque {
            self.say(t, "host command: zero torque (drives on)");
        }
        self.zero_torque = zero;
        let damped = self.enabled && damping != Vector2::zeros();
        if damped != self.damping {
            let what = if damped {
                format!(
                    "host command: drives damping {:.1}/{:.1} N·m·s/rad (a hold)",
                    damping[0], damping[1]
                )
            } else {
                "host command: drives no longer damping".to_string()
            };
            self.say(t, &what);
        }
        self.damping = damped;
        if was != self.enabled {
            let what = if self.enabled {
                "host command: drives on"
            } else {
                "host command: drives off (zero torque)"
            };
            self.say(t, what);
        }
    }
}
