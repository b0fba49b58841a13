//! The safety monitor: one block between the controller and the backend's
//! [`Actuator::write`](crate::plant::Actuator::write), the same in simulation
//! and on the rig (a simulated run is a rehearsal of the rig run).
//!
//! The paper's rig stops its motors the moment a joint angle or speed leaves
//! its normal range (Peng, Zhou & Song 2022, "Mechanical structure"). Here:
//! a joint angle outside the URDF `<limit lower upper>`, a speed over the
//! URDF `<limit velocity>` (each widened by the scenario's `[safety]`
//! margin), a torque command over the URDF `<limit effort>`, a non-finite
//! number from a sensor or the controller, an invalid sensor, a drive fault
//! or the e-stop bit → zero torque with the drives disabled, and a latched
//! [`Fault`] that says why; only [`SafetyMonitor::reset`] clears it.

mod fault;
mod limits;

pub use fault::{Fault, Trigger, FROZEN_COUNTS, FROZEN_SPEED, FROZEN_WINDOW};
pub use limits::{check_reference, SafetyLimits};

use crate::scenario::JOINTS;

use nalgebra::Vector2;
use serde::Serialize;

use crate::plant::{Command, Measurement};

/// The monitor. Between construction (or [`SafetyMonitor::reset`]) and the
/// first fault it passes the controller's torque, clipped to the soft-start
/// envelope; from the fault on it commands [`Command::OFF`].
#[derive(Debug, Clone)]
pub struct SafetyMonitor {
    limits: SafetyLimits,
    enabled: bool,
    fault: Option<Fault>,
    /// The previous sample's (t, θ), for the speed when a backend has no
    /// velocity sensor.
    last: Option<(f64, Vector2<f64>)>,
    /// Per joint, since when (loop time, s) and at which reading the
    /// encoder has read the same while the velocity sensor reports motion.
    still: [Option<(f64, f64)>; 2],
    /// One encoder count, rad (0: a continuous encoder; the same reading
    /// then means the very same number).
    quantum: f64,
    /// The largest acceleration each joint can have, rad/s², for the
    /// velocity check; `None`: no check.
    max_accel: Option<[f64; 2]>,
    /// The encoders' noise, σ per joint, rad, for the velocity check.
    noise: [f64; 2],
    /// The previous fresh sample with a velocity: (t, θ, θ̇).
    last_v: Option<(f64, Vector2<f64>, Vector2<f64>)>,
    /// Consecutive samples whose velocity disagreed with the encoder.
    mismatched: [u32; 2],
    /// `[safety] interaction_limit`, N·m; `None`: not watched.
    interaction_limit: Option<[f64; 2]>,
    /// The largest change of the command in one sample, N·m per joint
    /// (`[safety] torque_rate` × h); `None`: not limited.
    torque_step: Option<[f64; 2]>,
    /// The previous command the monitor passed (zero before the first:
    /// drives come on at zero torque).
    last_tau: Vector2<f64>,
    /// Samples whose command the torque step clamped.
    rate_limited: u64,
}

/// A measured interaction torque over its limit: which joint, the torque
/// and the limit, N·m, and the loop time of the sample, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct InteractionExceeded {
    /// The joint.
    pub joint: &'static str,
    /// The measured τHR, N·m.
    pub torque: f64,
    /// Its limit, N·m.
    pub limit: f64,
    /// When, s.
    pub t: f64,
}

/// Whether a monitor checks anything: `[safety] enabled`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Watch {
    /// Every check, each fault latched.
    On,
    /// Every command passes through (only the soft moves' envelope still
    /// applies): a simulation study of the bare plant.
    Off,
}

impl Watch {
    /// `On` for `[safety] enabled = true`.
    pub fn from_enabled(enabled: bool) -> Self {
        if enabled {
            Self::On
        } else {
            Self::Off
        }
    }
}

impl SafetyMonitor {
    /// A monitor enforcing `limits` when `watch` is [`Watch::On`].
    pub fn new(limits: SafetyLimits, watch: Watch) -> Self {
        Self {
            limits,
            enabled: watch == Watch::On,
            fault: None,
            last: None,
            still: [None; 2],
            quantum: 0.0,
            max_accel: None,
            noise: [0.0; 2],
            last_v: None,
            mismatched: [0; 2],
            interaction_limit: None,
            torque_step: None,
            last_tau: Vector2::zeros(),
            rate_limited: 0,
        }
    }

    /// The same monitor checking a backend's velocity sensor against its
    /// encoders: over each period, the mean reported velocity
    /// (θ̇ₖ₋₁ + θ̇ₖ)/2 and the encoder's motion (θₖ − θₖ₋₁)/Δt (Δt between
    /// the measurements' own times, [`Measurement::t`]) may differ
    /// by at most [`SafetyMonitor::velocity_bound`] (for joint accelerations
    /// up to `max_accel` rad/s²); two samples in a row beyond it latch
    /// [`Trigger::VelocityMismatch`]. A speed limit that trusts the velocity
    /// sensor alone would let a rig that reports 0 move the leg at any speed.
    /// `noise` is the encoders' noise, σ per joint, rad. For a rig's
    /// sensors: a simulated plant's velocity is the truth by construction.
    pub fn with_velocity_check(mut self, max_accel: [f64; 2], noise: [f64; 2]) -> Self {
        self.max_accel = Some(max_accel);
        self.noise = noise;
        self
    }

    /// The largest disagreement allowed between the mean reported velocity
    /// and the encoder's motion of joint `i` over `dt` s, rad/s: two encoder
    /// counts over `dt` (a reading is within half a count at each end, with
    /// as much again for the sensors' own noise), plus `max_accel · dt / 2`
    /// (twice what an acceleration bounded by `max_accel` can open between
    /// the mean of the end velocities and the mean velocity, a·dt/4), plus
    /// six standard deviations of the noise of an angle difference
    /// (6 √2 σ / dt), plus 0.05 rad/s.
    pub fn velocity_bound(&self, i: usize, dt: f64) -> f64 {
        let a = self.max_accel.map_or(f64::INFINITY, |a| a[i]);
        let noise = 6.0 * std::f64::consts::SQRT_2 * self.noise[i] / dt;
        2.0 * self.quantum / dt + a * dt / 2.0 + noise + 0.05
    }

    /// Checks the velocity sensor of fresh sample `(t, θ, θ̇)`: the joint
    /// whose velocity disagreed two samples in a row, and by how much.
    fn velocity_mismatch(
        &mut self,
        t: f64,
        q: Vector2<f64>,
        v: Vector2<f64>,
    ) -> Option<(usize, f64, f64)> {
        self.max_accel?;
        let mut found = None;
        if let Some((t0, q0, v0)) = self.last_v.filter(|(t0, _, _)| t > *t0) {
            let dt = t - t0;
            for i in 0..2 {
                let off = ((q[i] - q0[i]) / dt - (v[i] + v0[i]) / 2.0).abs();
                let bound = self.velocity_bound(i, dt);
                self.mismatched[i] = if off > bound {
                    self.mismatched[i] + 1
                } else {
                    0
                };
                if self.mismatched[i] >= 2 && found.is_none() {
                    found = Some((i, off, bound));
                }
            }
        }
        self.last_v = Some((t, q, v));
        found
    }

    /// The same monitor for encoders of `counts_per_rev` counts per joint
    /// revolution (0: continuous), which sets what "the same reading" and
    /// the frozen-encoder window are.
    pub fn with_encoder(mut self, counts_per_rev: u32) -> Self {
        self.quantum = if counts_per_rev > 0 {
            std::f64::consts::TAU / counts_per_rev as f64
        } else {
            0.0
        };
        self
    }

    /// How long an encoder must read the same, at speed, to be frozen, s:
    /// [`FROZEN_WINDOW`], or [`FROZEN_COUNTS`] counts at [`FROZEN_SPEED`]
    /// when that is longer.
    pub fn frozen_window(&self) -> f64 {
        FROZEN_WINDOW.max(FROZEN_COUNTS * self.quantum / FROZEN_SPEED)
    }

    /// Holds each command within `rate` (N·m/s per joint) × `h` (the
    /// sample time, s) of the previous one ([`SafetyMonitor::command`]):
    /// the last line behind every controller. Not with the monitor off.
    pub fn with_torque_rate(mut self, rate: [f64; 2], h: f64) -> Self {
        self.torque_step = Some(rate.map(|r| r * h));
        self
    }

    /// The largest change of the command in one sample, N·m per joint, if
    /// limited.
    pub fn torque_step(&self) -> Option<[f64; 2]> {
        self.torque_step
    }

    /// Samples whose command the torque-rate limit clamped so far.
    pub fn rate_limited(&self) -> u64 {
        self.rate_limited
    }

    /// Watches the measured interaction torque against `limit` (N·m per
    /// joint; [`SafetyMonitor::interaction_exceeded`]).
    pub fn with_interaction_limit(mut self, limit: Option<[f64; 2]>) -> Self {
        self.interaction_limit = limit;
        self
    }

    /// The first joint whose measured |τHR| in `m` (a backend with strap
    /// sensors, a finite reading) is over the interaction limit, at loop
    /// time `t`: the loop then begins its controlled stop. Not a latched
    /// fault: the drives stay on to bring the leg to rest softly, never
    /// stiffening against the patient.
    pub fn interaction_exceeded(&self, t: f64, m: &Measurement) -> Option<InteractionExceeded> {
        let limit = self.interaction_limit?;
        if !self.enabled || !m.status.strap_sensors {
            return None;
        }
        (0..2).find_map(|i| {
            let x = m.tau_hr[i];
            (x.is_finite() && x.abs() > limit[i]).then_some(InteractionExceeded {
                joint: JOINTS[i],
                torque: x,
                limit: limit[i],
                t,
            })
        })
    }

    /// The limits it enforces.
    pub fn limits(&self) -> &SafetyLimits {
        &self.limits
    }

    /// The latched fault, if any.
    pub fn fault(&self) -> Option<&Fault> {
        self.fault.as_ref()
    }

    /// Clears the latch: an explicit decision, never taken by the loop.
    pub fn reset(&mut self) {
        self.fault = None;
        self.last = None;
        self.still = [None; 2];
        self.last_v = None;
        self.mismatched = [0; 2];
        self.last_tau = Vector2::zeros();
    }

    fn latch(&mut self, fault: Fault) {
        if self.fault.is_none() {
            self.fault = Some(fault);
        }
    }

    /// Checks one measurement, taken at loop time `t` (s), and latches the
    /// first thing wrong with it: the e-stop, a drive fault, an invalid
    /// sensor, a frozen encoder (its reading the same within one count for
    /// [`SafetyMonitor::frozen_window`] while the velocity sensor reports
    /// more than [`FROZEN_SPEED`]), a non-finite sensor, an angle out of
    /// range, a speed over the limit (the measured θ̇, else the backward
    /// difference of θ over loop time). Returns the latched fault, if any.
    pub fn check_measurement(&mut self, t: f64, m: &Measurement) -> Option<&Fault> {
        if !self.enabled || self.fault.is_some() {
            return self.fault.as_ref();
        }
        let at = |trigger, joint, value, limit| Fault {
            t,
            joint,
            trigger,
            value,
            limit,
            detail: None,
        };
        let speed = m.theta_dot.or_else(|| {
            self.last
                .filter(|(t0, _)| t > *t0)
                .map(|(t0, q)| (m.theta - q) / (t - t0))
        });
        // Plausibility of the encoders against an independent velocity
        // sensor (fresh samples only: a held sample repeats on purpose).
        let mut frozen = None;
        if let (Some(v), true) = (m.theta_dot, m.fresh) {
            let window = self.frozen_window();
            for i in 0..2 {
                let q = m.theta[i];
                let same = |q0: f64| (q - q0).abs() <= self.quantum / 2.0;
                self.still[i] = match self.still[i] {
                    Some((t0, q0)) if same(q0) && v[i].abs() > FROZEN_SPEED => {
                        if t - t0 >= window - 1e-9 && frozen.is_none() {
                            frozen = Some(i);
                        }
                        Some((t0, q0))
                    }
                    _ => Some((t, q)),
                };
            }
        }
        // Over the backend's own time between the samples (a rig's stamps:
        // when it sampled), not the loop's: at 1 kHz the loop-time
        // difference is off by the link's latency jitter, 0.1 ms of 1 ms,
        // a 10 % error on the encoder's motion.
        let mismatch = match (m.theta_dot, m.fresh) {
            (Some(v), true) => self.velocity_mismatch(m.t, m.theta, v),
            _ => None,
        };
        if m.fresh {
            self.last = Some((t, m.theta));
        }
        let fault = if m.status.estop {
            Some(at(Trigger::EStop, None, f64::NAN, f64::NAN))
        } else if m.status.drive_fault {
            Some(at(Trigger::DriveFault, None, f64::NAN, f64::NAN))
        } else if !(m.status.encoders_valid && m.status.force_valid) {
            Some(at(Trigger::InvalidSensor, None, f64::NAN, f64::NAN))
        } else if let Some(i) = frozen {
            let v = m.theta_dot.map_or(f64::NAN, |v| v[i]);
            Some(at(Trigger::FrozenEncoder, Some(JOINTS[i]), v, FROZEN_SPEED))
        } else if let Some((i, off, bound)) = mismatch {
            Some(at(Trigger::VelocityMismatch, Some(JOINTS[i]), off, bound))
        } else {
            let l = &self.limits;
            (0..2).find_map(|i| {
                let j = Some(JOINTS[i]);
                let q = m.theta[i];
                let v = speed.map_or(0.0, |s| s[i]);
                // τHR is checked where the backend has strap sensors.
                let hr = if m.status.strap_sensors {
                    m.tau_hr[i]
                } else {
                    0.0
                };
                if !(q.is_finite() && v.is_finite() && hr.is_finite()) {
                    let bad = [q, v, hr].into_iter().find(|x| !x.is_finite());
                    Some(at(
                        Trigger::NonFiniteSensor,
                        j,
                        bad.unwrap_or(f64::NAN),
                        f64::NAN,
                    ))
                } else if q < l.lower[i] {
                    Some(at(Trigger::Angle, j, q, l.lower[i]))
                } else if q > l.upper[i] {
                    Some(at(Trigger::Angle, j, q, l.upper[i]))
                } else if v.abs() > l.velocity[i] {
                    Some(at(Trigger::Velocity, j, v, l.velocity[i]))
                } else {
                    None
                }
            })
        };
        if let Some(f) = fault {
            self.latch(f);
        }
        self.fault.as_ref()
    }

    /// Latches [`Trigger::Controller`] at `t`, the controller's own words
    /// `why` its detail: from the next command on, [`Command::OFF`]. Even
    /// with the monitor disabled: a controller that cannot command has
    /// nothing to be passed on.
    pub fn controller_failed(&mut self, t: f64, why: String) {
        self.latch(Fault {
            t,
            joint: None,
            trigger: Trigger::Controller,
            value: f64::NAN,
            limit: f64::NAN,
            detail: Some(why),
        });
    }

    /// The command for the controller's torque `tau` at time `t`, with the
    /// torque limit scaled by `envelope` ∈ [0, 1] (soft start and stop) and,
    /// with a torque-rate limit, held within one sample's step of the
    /// previous command and the envelope both (the envelope wins: counted
    /// in [`SafetyMonitor::rate_limited`]): a
    /// non-finite torque or one over the effort limit latches a fault; with
    /// a fault latched, [`Command::OFF`] (zero at once: a fault's stop is
    /// not rate-limited).
    pub fn command(&mut self, t: f64, tau: Vector2<f64>, envelope: f64) -> Command {
        if self.enabled && self.fault.is_none() {
            for i in 0..2 {
                let (x, limit) = (tau[i], self.limits.effort[i]);
                let j = Some(JOINTS[i]);
                if !x.is_finite() {
                    self.latch(Fault {
                        t,
                        joint: j,
                        trigger: Trigger::NonFiniteCommand,
                        value: x,
                        limit,
                        detail: None,
                    });
                } else if x.abs() > limit * (1.0 + 1e-9) {
                    self.latch(Fault {
                        t,
                        joint: j,
                        trigger: Trigger::Torque,
                        value: x,
                        limit,
                        detail: None,
                    });
                }
            }
        }
        if self.fault.is_some() {
            return Command::OFF;
        }
        let scale = envelope.clamp(0.0, 1.0);
        let cap = |i: usize| scale * self.limits.effort[i];
        let mut out = Vector2::from_fn(|i, _| tau[i].clamp(-cap(i), cap(i)));
        if let (true, Some(step)) = (self.enabled, self.torque_step) {
            let last = self.last_tau;
            // Within a step of the last command, and within the envelope
            // still: a falling envelope (a stop's ramp) wins over the rate.
            let held = Vector2::from_fn(|i, _| {
                out[i]
                    .clamp(last[i] - step[i], last[i] + step[i])
                    .clamp(-cap(i), cap(i))
            });
            if held != out {
                self.rate_limited += 1;
                out = held;
            }
        }
        self.last_tau = out;
        Command::torque(out)
    }
}
