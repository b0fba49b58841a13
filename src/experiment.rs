//! The control loop, written once for every backend and [`Clock`], its
//! time [`Plan`], and the runs of a scenario.
//!
//! The loop owns time, as ros2_control's controller manager does: the plan
//! (soft start, trajectory, soft stop), the reference and the torque
//! envelope are functions of the loop's sample count, never of a backend's
//! timestamp, which is kept for logs only ([`Trace::t_backend`]).

use nalgebra::Vector2;

use crate::control::{Controller, ControllerInfo, ControllerKind, Pid, Tsc, TscLadrc, ZeroTorque};
use crate::error::Error;
use crate::metrics::RunMetrics;
use crate::model::{ExoModel, LinkChain, TwoLinkParams};
use crate::plant::{
    winter_segments, Actuator, ActuatorError, AnalyticPlant, AnalyticPlantConfig, BodyShape,
    Command, Disturbances, Interfaces, Measurement, RapierPlant, RapierPlantConfig, Simulation,
    Window,
};
use crate::reference::{GaitReference, RefSample, ReferenceError};
use crate::safety::{check_reference, Fault, SafetyLimits, SafetyMonitor, JOINTS};
use crate::scenario::{PlantKind, Scenario};
use crate::trace::Trace;

/// What the clock says of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tick {
    /// How late the tick began, s (0 on a simulated clock).
    pub late: f64,
    /// Ticks dropped before this one because the loop overran them.
    pub dropped: u32,
}

/// Where the loop's time comes from. After each sample's read, update and
/// write, the loop asks the clock for the next tick.
pub trait Clock {
    /// Called once by the loop when the backend is active, before sample 0:
    /// tick 1 is due one period after this. Default: nothing.
    fn start(&mut self) {}

    /// Waits for the next tick, one period after the previous one (or
    /// after the last dropped one).
    fn tick(&mut self) -> Tick;
}

/// Simulated time: every tick is due at once, none is late or dropped
/// (the loop advances the simulation by the period).
#[derive(Debug, Clone, Copy, Default)]
pub struct SimClock;

impl Clock for SimClock {
    fn tick(&mut self) -> Tick {
        Tick::default()
    }
}

/// Wall-clock time: tick k is due `k · period` after the loop started it
/// ([`Clock::start`], else when it was made; absolute deadlines, so
/// lateness does not accumulate into drift); the clock sleeps until it is
/// due and reports how late it woke. A tick that could not begin before
/// the next one was due is dropped, not run late back to back, and counted
/// ([`WallClock::missed_deadlines`], [`Tick::dropped`]).
#[derive(Debug, Clone)]
pub struct WallClock {
    start: std::time::Instant,
    period: std::time::Duration,
    ticks: u32,
    missed: u64,
}

impl WallClock {
    /// A clock whose tick 0 is now.
    pub fn new(period: f64) -> Self {
        Self {
            start: std::time::Instant::now(),
            period: std::time::Duration::from_secs_f64(period),
            ticks: 0,
            missed: 0,
        }
    }

    /// Ticks dropped so far because the loop overran them.
    pub fn missed_deadlines(&self) -> u64 {
        self.missed
    }
}

impl Clock for WallClock {
    fn start(&mut self) {
        self.start = std::time::Instant::now();
        self.ticks = 0;
    }

    fn tick(&mut self) -> Tick {
        self.ticks += 1;
        let mut due = self.start + self.period * self.ticks;
        let now = std::time::Instant::now();
        let mut dropped = 0;
        if now >= due + self.period {
            // Overran at least one whole period: drop the ticks whose
            // periods have passed and run the one whose period this is.
            let behind = (now - due).as_nanos() / self.period.as_nanos().max(1);
            dropped = u32::try_from(behind).unwrap_or(u32::MAX / 2);
            self.ticks += dropped;
            self.missed += dropped as u64;
            due = self.start + self.period * self.ticks;
        }
        let now = std::time::Instant::now();
        if now < due {
            std::thread::sleep(due - now);
        }
        let late = std::time::Instant::now().saturating_duration_since(due);
        Tick {
            late: late.as_secs_f64(),
            dropped,
        }
    }
}

/// A run's time plan, in control samples: the soft start, the trajectory,
/// the soft stop. The soft start holds the rest pose while the torque
/// envelope ramps 0 → 1 (`ramp_up`), then, with the full torque available,
/// moves to the trajectory's first pose (`move_up`); the soft stop moves
/// from the last pose back to rest at full torque (`move_down`), then holds
/// rest while the envelope ramps 1 → 0 (`ramp_down`). A leg released at a
/// pose away from rest with no torque would fall: the ramps start and end
/// where gravity needs none. Each move is a quintic (Hermite) from rest to
/// the trajectory's first pose and velocity, or from its last pose and
/// velocity to rest, with zero acceleration at both ends: the reference's
/// velocity is continuous where a move meets the trajectory (a jump there
/// is a torque kick through every controller's D term). A move is as long
/// as the configured half of the soft start or stop and as long as it
/// must be to keep every joint's speed under [`MOVE_SPEED_FRACTION`] of
/// its velocity limit (or the trajectory's own speed at the join, if that
/// is higher) ([`Plan::lengthened`]).
///
/// The plan is a function of the sample index k alone (loop time k·h): a
/// tick the clock dropped delays it by a period instead of skipping the
/// reference ahead, so the reference never jumps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// Control period h, s.
    pub h: f64,
    /// The pose the leg rests in before and after, rad (the plant's
    /// initial pose).
    pub rest: Vector2<f64>,
    /// The trajectory's first pose, rad.
    pub first: Vector2<f64>,
    /// The trajectory's velocity there, rad/s: the soft start's move
    /// arrives with it.
    pub first_dot: Vector2<f64>,
    /// The trajectory's last pose (at `track · h`), rad.
    pub last: Vector2<f64>,
    /// The trajectory's velocity there, rad/s: the soft stop's move leaves
    /// with it.
    pub last_dot: Vector2<f64>,
    /// Samples of the soft start's torque ramp, at rest.
    pub ramp_up: usize,
    /// Samples of the soft start's move from rest to the first pose.
    pub move_up: usize,
    /// Samples of the trajectory.
    pub track: usize,
    /// Samples of the soft stop's move from the last pose to rest.
    pub move_down: usize,
    /// Samples of the soft stop's torque ramp, at rest.
    pub ramp_down: usize,
    /// The moves' lengths as configured (half the soft start, half the
    /// soft stop), samples: what [`Plan::lengthened`] compares with.
    pub configured_moves: [usize; 2],
    /// The speed each joint's moves are held under, rad/s.
    pub speed_cap: [f64; 2],
    /// Knee flexion added to the soft start's and the soft stop's move
    /// at their middle, rad (≤ 0; 0 or less in magnitude at both ends, see
    /// [`Plan::lifted`]): it lifts the foot off the deck on the way.
    pub lift: [f64; 2],
}

/// A soft move that the plan made longer than configured, to keep the
/// joints' speed down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lengthened {
    /// `"soft start"` or `"soft stop"`.
    pub which: &'static str,
    /// As configured, s.
    pub configured: f64,
    /// As planned, s.
    pub planned: f64,
    /// The joint that set the length.
    pub joint: &'static str,
    /// The speed it is held under, rad/s.
    pub speed_cap: f64,
}

impl std::fmt::Display for Lengthened {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: the move takes {:.2} s, not {:.2} s (+{:.2} s), to keep the {} under {:.2} rad/s ({:.0} % of its velocity limit)",
            self.which,
            self.planned,
            self.configured,
            self.planned - self.configured,
            self.joint,
            self.speed_cap,
            MOVE_SPEED_FRACTION * 100.0
        )
    }
}

/// The fraction of each joint's URDF velocity limit that the plan's soft
/// moves stay under: a move between rest and a pose far from it is
/// lengthened until it does.
pub const MOVE_SPEED_FRACTION: f64 = 0.5;

/// Which part of the plan a sample is in, and how far into it, s.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    RampUp(f64),
    MoveUp(f64),
    Track(f64),
    MoveDown(f64),
    RampDown(f64),
}

impl Plan {
    /// `soft_start` s, the trajectory `reference` (its whole duration),
    /// `soft_stop` s at period `h`, from and back to `rest`; each move
    /// lengthened as needed to keep joint i under `speed_cap[i]` rad/s. With
    /// no soft start (or stop) there is neither ramp nor move.
    pub fn new(
        h: f64,
        reference: &GaitReference,
        soft_start: f64,
        soft_stop: f64,
        rest: Vector2<f64>,
        speed_cap: [f64; 2],
    ) -> Self {
        let n = |s: f64| (s / h).round() as usize;
        let track = n(reference.duration());
        let start = reference.sample(0.0);
        let end = reference.sample(track as f64 * h);
        let (first, first_dot) = (start.theta, start.theta_dot);
        let (last, last_dot) = (end.theta, end.theta_dot);
        let at_rest = (rest, Vector2::zeros());
        // Half of each soft ramp is the torque ramp, half the move; at
        // least a sample each.
        let halves = |s: f64| {
            if s > 0.0 {
                let k = n(s / 2.0).max(1);
                (k, k)
            } else {
                (0, 0)
            }
        };
        let (ramp_up, up) = halves(soft_start);
        let (ramp_down, down) = halves(soft_stop);
        let move_up = if up > 0 {
            move_samples(h, at_rest, (first, first_dot), 0.0, up, speed_cap)
        } else {
            0
        };
        let move_down = if down > 0 {
            move_samples(h, (last, last_dot), at_rest, 0.0, down, speed_cap)
        } else {
            0
        };
        Self {
            h,
            rest,
            first,
            first_dot,
            last,
            last_dot,
            ramp_up,
            move_up,
            track,
            move_down,
            ramp_down,
            configured_moves: [up, down],
            speed_cap,
            lift: [0.0; 2],
        }
    }

    /// The trajectory alone, `duration` s of `reference`, no ramps.
    pub fn trajectory(h: f64, reference: &GaitReference, duration: f64) -> Self {
        let track = (duration / h).round() as usize;
        let (start, end) = (reference.sample(0.0), reference.sample(track as f64 * h));
        Self {
            h,
            rest: start.theta,
            first: start.theta,
            first_dot: start.theta_dot,
            last: end.theta,
            last_dot: end.theta_dot,
            ramp_up: 0,
            move_up: 0,
            track,
            move_down: 0,
            ramp_down: 0,
            configured_moves: [0, 0],
            speed_cap: [f64::INFINITY; 2],
            lift: [0.0; 2],
        }
    }

    /// Samples of the soft start (ramp and move).
    pub fn soft_start(&self) -> usize {
        self.ramp_up + self.move_up
    }

    /// Samples of the soft stop (move and ramp).
    pub fn soft_stop(&self) -> usize {
        self.move_down + self.ramp_down
    }

    /// Samples in all.
    pub fn len(&self) -> usize {
        self.soft_start() + self.track + self.soft_stop()
    }

    /// Whether the plan has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The trajectory's samples.
    pub fn window(&self) -> std::ops::Range<usize> {
        self.soft_start()..self.soft_start() + self.track
    }

    /// The moves the plan made longer than configured, and why.
    pub fn lengthened(&self) -> Vec<Lengthened> {
        self.soft_moves()
            .into_iter()
            .filter(|m| m.samples > m.configured)
            .map(|m| {
                // The joint that set the length: the one whose speed, at
                // the configured length, was furthest over its cap.
                let v = max_speeds(m.from, m.to, m.lift, m.configured.max(1) as f64 * self.h);
                let i = usize::from(v[1] / self.speed_cap[1] > v[0] / self.speed_cap[0]);
                Lengthened {
                    which: m.which,
                    configured: m.configured as f64 * self.h,
                    planned: m.samples as f64 * self.h,
                    joint: JOINTS[i],
                    speed_cap: self.speed_cap[i],
                }
            })
            .collect()
    }

    /// The soft start's move and the soft stop's, as planned.
    fn soft_moves(&self) -> [SoftMove; 2] {
        let at_rest = (self.rest, Vector2::zeros());
        [
            SoftMove {
                which: "soft start",
                from: at_rest,
                to: (self.first, self.first_dot),
                lift: self.lift[0],
                samples: self.move_up,
                configured: self.configured_moves[0],
            },
            SoftMove {
                which: "soft stop",
                from: (self.last, self.last_dot),
                to: at_rest,
                lift: self.lift[1],
                samples: self.move_down,
                configured: self.configured_moves[1],
            },
        ]
    }

    fn phase(&self, k: usize) -> Phase {
        let h = self.h;
        let at = |k0: usize| (k - k0) as f64 * h;
        let s = self.soft_start();
        if k < self.ramp_up {
            Phase::RampUp(at(0))
        } else if k < s {
            Phase::MoveUp(at(self.ramp_up))
        } else if k < s + self.track {
            Phase::Track(at(s))
        } else if k < s + self.track + self.move_down {
            Phase::MoveDown(at(s + self.track))
        } else {
            Phase::RampDown(at(s + self.track + self.move_down))
        }
    }

    /// The plan with knee flexion `lift` ([soft start, soft stop], rad,
    /// ≤ 0) added at the middle of each move, the moves lengthened again
    /// if that speeds the knee past its cap.
    pub fn lifted(mut self, lift: [f64; 2]) -> Self {
        self.lift = lift;
        let [up, down] = self.soft_moves();
        let again = |m: SoftMove| {
            if m.samples > 0 {
                move_samples(self.h, m.from, m.to, m.lift, m.samples, self.speed_cap)
            } else {
                0
            }
        };
        (self.move_up, self.move_down) = (again(up), again(down));
        self
    }

    fn sample(&self, phase: Phase, reference: &GaitReference) -> (RefSample, f64) {
        let h = self.h;
        let hold = |q: Vector2<f64>| RefSample {
            theta: q,
            theta_dot: Vector2::zeros(),
            theta_ddot: Vector2::zeros(),
        };
        match phase {
            Phase::RampUp(tau) => (hold(self.rest), tau / (self.ramp_up as f64 * h)),
            // Arrives on the first pose at the soft start's last sample.
            Phase::MoveUp(tau) => (self.soft_moves()[0].at(tau + h, h), 1.0),
            Phase::Track(tau) => (reference.sample(tau), 1.0),
            // Leaves the last pose at the soft stop's first sample.
            Phase::MoveDown(tau) => (self.soft_moves()[1].at(tau, h), 1.0),
            Phase::RampDown(tau) => (
                hold(self.rest),
                1.0 - (tau + h) / (self.ramp_down as f64 * h),
            ),
        }
    }

    /// The reference and the torque envelope at sample `k`, loop time k·h.
    pub fn at(&self, k: usize, reference: &GaitReference) -> (RefSample, f64) {
        self.sample(self.phase(k), reference)
    }

    /// The soft moves, sampled every `dt` s from each one's start to its
    /// end: (which, time into the plan s, sample). What [`check_plan`]
    /// checks against the limits, beside the trajectory.
    pub fn moves(&self, dt: f64) -> Vec<(&'static str, f64, RefSample)> {
        let h = self.h;
        let starts = [
            (self.ramp_up as f64 - 1.0) * h,
            (self.soft_start() + self.track) as f64 * h,
        ];
        let mut out = Vec::new();
        for (m, t0) in self.soft_moves().into_iter().zip(starts) {
            if m.samples == 0 {
                continue;
            }
            let span = m.samples as f64 * h;
            for j in 0..=(span / dt).ceil() as usize {
                let tau = (j as f64 * dt).min(span);
                out.push((m.which, t0 + tau, m.at(tau, h)));
            }
        }
        out
    }
}

/// One soft move of a [`Plan`]: from and to (pose, velocity), its knee
/// lift, its length as planned and as configured, samples.
#[derive(Debug, Clone, Copy)]
struct SoftMove {
    which: &'static str,
    from: Endpoint,
    to: Endpoint,
    lift: f64,
    samples: usize,
    configured: usize,
}

impl SoftMove {
    /// The move `tau` s in, at period `h`.
    fn at(&self, tau: f64, h: f64) -> RefSample {
        lifted_move(self.from, self.to, self.lift, tau, self.samples as f64 * h)
    }
}

/// Checks, before anything moves, the whole plan against `limits`: the
/// rest pose inside the joint ranges, the trajectory as
/// [`check_reference`] does, and the soft moves between them, sampled
/// every millisecond, inside the ranges and under the velocity limits.
/// The error names the part of the plan, the joint, the time and the value.
pub fn check_plan(
    plan: &Plan,
    reference: &GaitReference,
    limits: &SafetyLimits,
) -> Result<(), ReferenceError> {
    let err = |message: String| ReferenceError {
        source_name: reference.source_name().to_string(),
        line: None,
        message,
    };
    for (i, joint) in JOINTS.iter().enumerate() {
        let q = plan.rest[i];
        if !(q.is_finite() && q >= limits.lower[i] && q <= limits.upper[i]) {
            return Err(err(format!(
                "the plan's rest pose puts the {joint} at {q} rad, outside its range [{:.4}, {:.4}] rad ([safety] rest)",
                limits.lower[i], limits.upper[i]
            )));
        }
    }
    check_reference(reference, limits)?;
    for (which, t, r) in plan.moves(1e-3) {
        for (i, joint) in JOINTS.iter().enumerate() {
            let (q, v) = (r.theta[i], r.theta_dot[i]);
            if q < limits.lower[i] || q > limits.upper[i] {
                return Err(err(format!(
                    "the {which} moves the {joint} to {q:.4} rad at t = {t:.3} s, outside its range [{:.4}, {:.4}] rad",
                    limits.lower[i], limits.upper[i]
                )));
            }
            if v.abs() > limits.velocity[i] {
                return Err(err(format!(
                    "the {which} moves the {joint} at {v:.3} rad/s at t = {t:.3} s, over its velocity limit {:.3} rad/s",
                    limits.velocity[i]
                )));
            }
        }
    }
    Ok(())
}

/// A move's end: pose, rad, and velocity, rad/s (acceleration 0).
type Endpoint = (Vector2<f64>, Vector2<f64>);

/// The quintic Hermite from `from` to `to` over `len` s, at `tau` s:
/// positions and velocities as given at both ends, accelerations 0.
fn hermite(from: Endpoint, to: Endpoint, tau: f64, len: f64) -> RefSample {
    let x = (tau / len).clamp(0.0, 1.0);
    let (x2, x3, x4, x5) = (x * x, x * x * x, x.powi(4), x.powi(5));
    // Basis (value, d/dx, d²/dx²) for p0, v0·len, v1·len, p1.
    let h0 = (
        1.0 - 10.0 * x3 + 15.0 * x4 - 6.0 * x5,
        -30.0 * x2 + 60.0 * x3 - 30.0 * x4,
        -60.0 * x + 180.0 * x2 - 120.0 * x3,
    );
    let h1 = (
        x - 6.0 * x3 + 8.0 * x4 - 3.0 * x5,
        1.0 - 18.0 * x2 + 32.0 * x3 - 15.0 * x4,
        -36.0 * x + 96.0 * x2 - 60.0 * x3,
    );
    let h4 = (
        -4.0 * x3 + 7.0 * x4 - 3.0 * x5,
        -12.0 * x2 + 28.0 * x3 - 15.0 * x4,
        -24.0 * x + 84.0 * x2 - 60.0 * x3,
    );
    let h5 = (1.0 - h0.0, -h0.1, -h0.2);
    let ((p0, v0), (p1, v1)) = (from, to);
    let at =
        |b0: f64, b1: f64, b4: f64, b5: f64| p0 * b0 + v0 * (len * b1) + v1 * (len * b4) + p1 * b5;
    RefSample {
        theta: at(h0.0, h1.0, h4.0, h5.0),
        theta_dot: at(h0.1, h1.1, h4.1, h5.1) / len,
        theta_ddot: at(h0.2, h1.2, h4.2, h5.2) / (len * len),
    }
}

/// 64 x³ (1 − x)³ and its first two derivatives: 0 with zero slope and
/// curvature at 0 and 1, 1 at the middle.
fn bump(x: f64) -> (f64, f64, f64) {
    let y = 1.0 - x;
    (
        64.0 * x.powi(3) * y.powi(3),
        192.0 * x * x * y * y * (1.0 - 2.0 * x),
        384.0 * x * y * ((1.0 - 2.0 * x).powi(2) - x * y),
    )
}

/// [`hermite`] with knee flexion `lift` (rad) added by [`bump`].
fn lifted_move(from: Endpoint, to: Endpoint, lift: f64, tau: f64, len: f64) -> RefSample {
    let mut r = hermite(from, to, tau, len);
    if lift != 0.0 {
        let (b, b1, b2) = bump((tau / len).clamp(0.0, 1.0));
        r.theta[1] += lift * b;
        r.theta_dot[1] += lift * b1 / len;
        r.theta_ddot[1] += lift * b2 / (len * len);
    }
    r
}

/// The largest |speed| of each joint over a move of `len` s, checked at
/// 256 points, rad/s.
fn max_speeds(from: Endpoint, to: Endpoint, lift: f64, len: f64) -> [f64; 2] {
    let mut top = [0.0f64; 2];
    for j in 0..=256 {
        let v = lifted_move(from, to, lift, len * j as f64 / 256.0, len).theta_dot;
        for (t, v) in top.iter_mut().zip(v.iter()) {
            *t = t.max(v.abs());
        }
    }
    top
}

/// The samples a move from `from` to `to` needs, at least `configured`:
/// the fewest that keep each joint's speed under `speed_cap` (or the
/// ends' own speed, if higher), checked at 256 points; at most 100 times
/// the configured length (a move that cannot be slowed enough is then
/// refused by [`check_plan`]).
fn move_samples(
    h: f64,
    from: Endpoint,
    to: Endpoint,
    lift: f64,
    configured: usize,
    speed_cap: [f64; 2],
) -> usize {
    // θ̇(x) = a(x) / len + b(x) at each of the points: the pose change
    // and the lift scale with 1/len, the end velocities not. Evaluated
    // once, so that each candidate length costs no move evaluation.
    let split: Vec<(Vector2<f64>, Vector2<f64>)> = (0..=256)
        .map(|j| {
            let x = j as f64 / 256.0;
            let (one, two) = (
                lifted_move(from, to, lift, x, 1.0).theta_dot,
                lifted_move(from, to, lift, 2.0 * x, 2.0).theta_dot,
            );
            // one = a + b, two = a / 2 + b.
            let a = (one - two) * 2.0;
            (a, one - a)
        })
        .collect();
    let fits = |n: usize| {
        let len = n as f64 * h;
        (0..2).all(|i| {
            let cap = speed_cap[i].max(from.1[i].abs()).max(to.1[i].abs());
            split
                .iter()
                .all(|(a, b)| (a[i] / len + b[i]).abs() <= cap * (1.0 + 1e-9))
        })
    };
    let mut n = configured.max(1);
    while !fits(n) && n < 100 * configured.max(1) {
        n += (n / 50).max(1);
    }
    n
}

/// Why a run ended before its plan did.
#[derive(Debug, Clone, PartialEq)]
pub enum Stop {
    /// The safety monitor latched a fault.
    Safety(Fault),
    /// The backend failed to read, write or advance.
    Backend(ActuatorError),
}

impl Stop {
    /// Short reason, as in `summary.json`: `safety`, `diverged`,
    /// `link-lost`, `drive-fault`, `e-stop`, `invalid-measurement`.
    pub fn reason(&self) -> &'static str {
        match self {
            Stop::Safety(_) => "safety",
            Stop::Backend(e) => match e {
                ActuatorError::Diverged { .. } => "diverged",
                ActuatorError::LinkLost { .. } => "link-lost",
                ActuatorError::DriveFault { .. } => "drive-fault",
                ActuatorError::EStop { .. } => "e-stop",
                ActuatorError::InvalidMeasurement { .. } => "invalid-measurement",
            },
        }
    }

    /// The latched safety fault, if that is why.
    pub fn fault(&self) -> Option<&Fault> {
        match self {
            Stop::Safety(f) => Some(f),
            Stop::Backend(_) => None,
        }
    }
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stop::Safety(fault) => write!(f, "{fault}"),
            Stop::Backend(e) => write!(f, "{e}"),
        }
    }
}

/// What [`run_loop`] returns: the samples up to the end or the stop.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The time series (complete, or up to and including the stop's sample).
    pub trace: Trace,
    /// Why it ended early, if it did.
    pub stop: Option<Stop>,
}

/// What the loop drives: hardware, whose time passes by itself, or a
/// simulation, which the loop advances by each tick's elapsed time.
pub enum Backend<'a> {
    /// A rig (or a scripted stand-in for one): the hardware seam only.
    Hardware(&'a mut dyn Actuator),
    /// A simulated plant.
    Simulated(&'a mut dyn Simulation),
}

impl Backend<'_> {
    /// The hardware seam.
    pub fn actuator(&mut self) -> &mut dyn Actuator {
        match self {
            Backend::Hardware(a) => &mut **a,
            Backend::Simulated(s) => &mut **s,
        }
    }

    fn interfaces(&self) -> Interfaces {
        match self {
            Backend::Hardware(a) => a.interfaces(),
            Backend::Simulated(s) => s.interfaces(),
        }
    }

    fn advance(&mut self, dt: f64) -> Result<(), ActuatorError> {
        match self {
            Backend::Hardware(_) => Ok(()),
            Backend::Simulated(s) => s.advance(dt),
        }
    }

    fn body_poses(&self) -> Vec<crate::model::BodyPose> {
        match self {
            Backend::Hardware(_) => Vec::new(),
            Backend::Simulated(s) => s.body_poses(),
        }
    }
}

/// Zero torque, drives off, errors ignored: the backend may be why we stop.
fn halt(backend: &mut dyn Actuator) {
    let _ = backend.write(&Command::OFF);
    let _ = backend.deactivate();
}

/// Refuses a controller that needs an interface `interfaces` lacks.
pub fn check_interfaces(
    controller: &dyn Controller,
    backend: &str,
    interfaces: &Interfaces,
) -> Result<(), Error> {
    let needs = controller.requires();
    if needs.interaction_torque && !interfaces.interaction_torque {
        return Err(Error::Refused(format!(
            "{} needs the measured interaction torque (strap force sensors), which the {backend} backend does not have; set [tsc] interaction_term = \"none\" or use another controller",
            controller.name()
        )));
    }
    Ok(())
}

/// Reads the backend once with its drives off and refuses to start (no
/// drive is enabled) unless the leg is where the plan starts: each joint
/// within `tolerance` rad of the plan's rest pose, the encoders valid, no
/// e-stop and no drive fault. A read that fails is tried again, `tries`
/// times in all. Returns that measurement.
pub fn preflight(
    backend: &mut dyn Actuator,
    plan: &Plan,
    tolerance: f64,
    tries: u32,
) -> Result<Measurement, Error> {
    let mut last_err = None;
    let mut m = None;
    for _ in 0..tries.max(1) {
        match backend.read() {
            Ok(x) if x.fresh => {
                m = Some(x);
                break;
            }
            Ok(_) => {}
            Err(e) => last_err = Some(e),
        }
    }
    let Some(m) = m else {
        return Err(Error::Refused(format!(
            "no measurement from the {} backend before enabling the drives{}",
            backend.name(),
            last_err.map(|e| format!(": {e}")).unwrap_or_default()
        )));
    };
    let refuse = |why: String| Err(Error::Refused(format!("not enabling the drives: {why}")));
    if m.status.estop {
        return refuse("the e-stop is pressed".into());
    }
    if m.status.drive_fault {
        return refuse("a drive reports a fault".into());
    }
    if !m.status.encoders_valid {
        return refuse("the encoders report themselves invalid".into());
    }
    for (i, joint) in JOINTS.iter().enumerate() {
        let (q, want) = (m.theta[i], plan.rest[i]);
        if !q.is_finite() || (q - want).abs() > tolerance {
            return refuse(format!(
                "the {joint} is at {q:.3} rad, not at the plan's start {want:.3} rad ([safety] rest, within rest_tolerance = {tolerance} rad); bring the leg to rest first"
            ));
        }
    }
    Ok(m)
}

/// The one control loop, for every backend and clock: checks that the
/// backend has what the controller needs, activates, then per sample
/// read → safety check → controller update → safety filter → write →
/// record → tick (and, for a simulation, advance by the tick's elapsed
/// time), for the whole `plan`; then deactivates.
///
/// Time: sample k is at plan time k·h (what the reference and envelope are
/// taken at) and at loop time h × (k + ticks dropped before it), what the
/// trace, the faults and the controller's dt are on. The backend's own
/// timestamp is kept in [`Trace::t_backend`] only.
///
/// A sample the backend lost (`fresh: false`) is commanded from the
/// controller's own prediction ([`Controller::predict`], clipped to the
/// envelope) for one period, and with zero torque from the second lost
/// period in a row until the backend's watchdog ends the run; either way
/// the controller is told what was applied. On a latched fault
/// the zero command of that same sample is the last one written; on a
/// backend error the loop sends [`Command::OFF`] and deactivates. Either
/// way it returns what it recorded, and why it stopped. Body poses of a
/// simulation are taken every `pose_every`-th sample (0: never), before the
/// read.
#[allow(clippy::too_many_arguments)]
pub fn run_loop(
    mut backend: Backend<'_>,
    controller: &mut dyn Controller,
    monitor: &mut SafetyMonitor,
    reference: &GaitReference,
    plan: &Plan,
    clock: &mut dyn Clock,
    pose_every: usize,
) -> Result<Outcome, Error> {
    let name = backend.actuator().name();
    check_interfaces(controller, name, &backend.interfaces())?;
    let n = plan.len();
    let h = plan.h;
    let mut tr = Trace::with_capacity(h, n, pose_every, plan.window());
    controller.reset();
    let mut stop = backend.actuator().activate().err().map(Stop::Backend);
    clock.start();
    // Loop time in periods (samples run plus ticks dropped), and the
    // elapsed time since the controller's previous call.
    let mut periods: u64 = 0;
    let mut dt = h;
    let mut lost_in_row = 0u32;
    for k in 0..n {
        if stop.is_some() {
            break;
        }
        if pose_every > 0 && k.is_multiple_of(pose_every) {
            tr.poses.push(backend.body_poses());
        }
        let m = match backend.actuator().read() {
            Ok(m) => m,
            Err(e) => {
                stop = Some(Stop::Backend(e));
                break;
            }
        };
        let t = periods as f64 * h;
        let (r, envelope) = plan.at(k, reference);
        let command = if monitor.check_measurement(t, &m).is_some() {
            Command::OFF
        } else if !m.fresh {
            // The period's sample was lost: the controller's command from
            // its own prediction for one period, zero from the second in a
            // row (drives stay enabled; the backend's watchdog ends the run
            // if this goes on).
            lost_in_row += 1;
            let predicted = controller.predict(dt, &r);
            let tau = if lost_in_row == 1 {
                predicted
            } else {
                Vector2::zeros()
            };
            let command = monitor.command(t, tau, envelope);
            if command.applied() != predicted {
                controller.applied(command.applied());
            }
            command
        } else {
            lost_in_row = 0;
            let tau = controller.update(dt, &r, &m);
            let command = monitor.command(t, tau, envelope);
            if command.applied() != tau {
                controller.applied(command.applied());
            }
            command
        };
        let written = backend.actuator().write(&command);
        tr.push(
            t,
            &r,
            &m,
            &command,
            controller.disturbance_estimate(),
            envelope,
        );
        if let Err(e) = written {
            stop = Some(Stop::Backend(e));
            break;
        }
        if let Some(f) = monitor.fault() {
            stop = Some(Stop::Safety(f.clone()));
            break;
        }
        if k + 1 < n {
            let tick = clock.tick();
            tr.lateness.push(tick.late);
            let elapsed = 1 + tick.dropped as u64;
            periods += elapsed;
            dt = elapsed as f64 * h;
            if let Err(e) = backend.advance(dt) {
                stop = Some(Stop::Backend(e));
            }
        }
    }
    if stop.is_some() {
        halt(backend.actuator());
    } else if let Err(e) = backend.actuator().deactivate() {
        stop = Some(Stop::Backend(e));
    }
    tr.window = tr.window.start.min(tr.t.len())..tr.window.end.min(tr.t.len());
    Ok(Outcome { trace: tr, stop })
}

/// One controller's run of a scenario.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Which controller.
    pub controller: ControllerKind,
    /// The time series.
    pub trace: Trace,
    /// Its metrics over the trajectory window, only when the run went
    /// through its whole plan: a stopped run is never scored beside
    /// complete ones (see `partial`).
    pub metrics: Option<RunMetrics>,
    /// A stopped run's figures over the part of the window it ran (their
    /// `coverage` < 1), for the record; `None` when it completed or
    /// stopped before its trajectory began.
    pub partial: Option<RunMetrics>,
    /// The parameters of the controller as built ([`Controller::info`]).
    pub controller_info: ControllerInfo,
    /// The shapes of the plant's non-URDF bodies as built
    /// ([`Simulation::body_shapes`]).
    pub shapes: Vec<BodyShape>,
    /// Why the run ended early, if it did (its trace and metrics then
    /// cover the samples up to the stop).
    pub stop: Option<Stop>,
}

/// The controllers' nominal two-link model: the bare exo from the URDF, or
/// with the subject's limb lumped in when `[human] in_controller_model` is
/// set (thigh into link 1; shank and foot into link 2, the foot's forward
/// offset ignored).
pub fn nominal_params(sc: &Scenario, model: &ExoModel) -> TwoLinkParams {
    let mut p = model.params;
    if let Some(h) = sc.human.filter(|h| h.in_controller_model) {
        for seg in winter_segments(h.mass_kg, h.height_m) {
            let (m, i) = (seg.mass, seg.inertia);
            if seg.exo_link == 0 {
                let d = (p.m1 * p.d1 + m * seg.com_depth) / (p.m1 + m);
                p.i1 += p.m1 * (p.d1 - d).powi(2) + i + m * (seg.com_depth - d).powi(2);
                p.m1 += m;
                p.d1 = d;
            } else {
                let depth = if seg.exo_link == 1 {
                    seg.com_depth
                } else {
                    p.l2 + seg.com_depth
                };
                let d = (p.m2 * p.d2 + m * depth) / (p.m2 + m);
                p.i2 += p.m2 * (p.d2 - d).powi(2) + i + m * (depth - d).powi(2);
                p.m2 += m;
                p.d2 = d;
            }
        }
    }
    p
}

/// Builds a controller of `kind` from the scenario's gains, the nominal
/// model ([`nominal_params`]) and the URDF effort limits.
pub fn build_controller(
    kind: ControllerKind,
    sc: &Scenario,
    model: &ExoModel,
) -> Box<dyn Controller> {
    let h = sc.time.sample_time;
    let effort = model.limits.effort;
    let nominal = nominal_params(sc, model);
    match kind {
        ControllerKind::TscLadrc => Box::new(TscLadrc::new(nominal, sc.tsc_ladrc, h, effort)),
        ControllerKind::Tsc => Box::new(Tsc::new(nominal, sc.tsc, h, effort)),
        ControllerKind::Pid => Box::new(Pid::new(sc.pid, h, effort)),
        ControllerKind::Zero => Box::new(ZeroTorque),
    }
}

/// Builds the scenario's plant. Every call gives an identical plant (same
/// disturbances, same noise seed), so controllers are compared fairly.
pub fn build_plant(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
) -> Result<Box<dyn Simulation>, Error> {
    sc.check_plant()?;
    // The exercise's disturbances act during the trajectory, on its clock.
    let plan = build_plan(sc, model, reference);
    let h = sc.time.sample_time;
    let start = plan.soft_start() as f64 * h;
    let disturbances = Disturbances {
        interaction: sc.disturbance.interaction,
        load: sc.disturbance.load.torque(),
        window: Window {
            start,
            end: start + plan.track as f64 * h,
        },
    };
    let initial = initial_state(sc, reference);
    Ok(match sc.plant.kind {
        PlantKind::Analytic => Box::new(AnalyticPlant::new(AnalyticPlantConfig {
            params: model
                .params
                .scaled(sc.plant.mass_scale, sc.plant.inertia_scale),
            limits: model.limits,
            physics_dt: sc.plant.physics_dt,
            disturbances,
            friction: sc.plant.friction,
            sensor: sc.sensors,
            initial,
            kinematics: Some(LinkChain::from_robot(&model.robot)),
        })),
        PlantKind::Rapier => Box::new(RapierPlant::new(RapierPlantConfig {
            model: model.clone(),
            mass_scale: sc.plant.mass_scale,
            inertia_scale: sc.plant.inertia_scale,
            physics_dt: sc.plant.physics_dt,
            solver_iterations: sc.plant.solver_iterations,
            disturbances,
            friction: sc.plant.friction,
            sensor: sc.sensors,
            initial,
            ankle: sc.ankle,
            human: sc.human,
            contact: sc.contact,
        })?),
    })
}

/// The monitor of a scenario: the URDF limits with the `[safety]` margins,
/// for encoders of `[sensors] counts_per_rev`.
pub fn build_monitor(sc: &Scenario, model: &ExoModel) -> SafetyMonitor {
    SafetyMonitor::new(
        SafetyLimits::new(&model.limits, &sc.safety),
        sc.safety.enabled,
    )
    .with_encoder(sc.sensors.counts_per_rev)
}

/// The speeds the plan's soft moves are held under, rad/s:
/// [`MOVE_SPEED_FRACTION`] of each joint's URDF velocity limit.
pub fn move_speed_cap(model: &ExoModel) -> [f64; 2] {
    model.limits.velocity.map(|v| MOVE_SPEED_FRACTION * v)
}

/// The time plan of a scenario: `[safety]` soft start and stop around the
/// reference's duration, the moves at most [`move_speed_cap`].
pub fn build_plan(sc: &Scenario, model: &ExoModel, reference: &GaitReference) -> Plan {
    let plan = Plan::new(
        sc.time.sample_time,
        reference,
        sc.safety.soft_start,
        sc.safety.soft_stop,
        initial_state(sc, reference).0,
        move_speed_cap(model),
    );
    if sc.contact.enabled && sc.plant.kind == PlantKind::Rapier {
        let lift = deck_lift(model, sc.contact.ground_height, sc.ankle.rest_angle, &plan);
        plan.lifted(lift)
    } else {
        plan
    }
}

/// How far above the deck the foot plate stays over the middle of a soft
/// move, m.
pub const DECK_CLEARANCE: f64 = 0.005;

/// The lowest point of the exo's foot plate (the first box of the ankle's
/// child link), world z, m, at hip and knee angles `q` with the ankle at
/// `ankle` rad; `None` for a URDF without such a box.
pub fn plate_bottom(
    model: &ExoModel,
    chain: &LinkChain,
    q: Vector2<f64>,
    ankle: f64,
) -> Option<f64> {
    let foot = &model
        .robot
        .joints
        .iter()
        .find(|j| j.name == "ankle")?
        .child
        .link;
    let (origin, half) = model.link_box(foot)?;
    let i = chain.link_index(foot)?;
    let poses = chain.poses(|j| match j {
        "hip" => q[0],
        "knee" => q[1],
        "ankle" => ankle,
        _ => 0.0,
    });
    let pose = poses[i] * origin;
    let mut low = f64::INFINITY;
    for c in 0..8 {
        let sign = |b: usize| if c & b == 0 { -1.0 } else { 1.0 };
        let p =
            pose * nalgebra::Point3::new(sign(1) * half[0], sign(2) * half[1], sign(4) * half[2]);
        low = low.min(p.z);
    }
    Some(low)
}

/// The knee flexion ([soft start, soft stop], rad, ≤ 0) that each soft
/// move adds at its middle so that the exo's foot plate stays
/// [`DECK_CLEARANCE`] above the deck at `ground` m over the middle 60 % of
/// the move (the foot may be on the deck where a move starts or ends: at
/// rest, at heel strike). Without it the soft stop's straight-kneed swing
/// back to rest met the deck at hip 0.35 rad and dragged the foot along it
/// into rest, the controllers pressing it down (TSC-LADRC 70 N against 35 N
/// at rest). The passive ankle is taken at its spring's rest angle. The
/// smallest flexion in steps of 0.02 rad up to 0.6 that clears; the most
/// clearing one if none does; 0 for a move that clears already.
pub fn deck_lift(model: &ExoModel, ground: f64, ankle: f64, plan: &Plan) -> [f64; 2] {
    let chain = LinkChain::from_robot(&model.robot);
    plan.soft_moves().map(|m| {
        if m.samples == 0 {
            return 0.0;
        }
        let len = m.samples as f64 * plan.h;
        let clearance = |lift: f64| {
            (0..=24)
                .map(|j| {
                    let x = 0.2 + 0.6 * j as f64 / 24.0;
                    let q = lifted_move(m.from, m.to, lift, x * len, len).theta;
                    plate_bottom(model, &chain, q, ankle).unwrap_or(f64::INFINITY) - ground
                })
                .fold(f64::INFINITY, f64::min)
        };
        let mut best = (clearance(0.0), 0.0);
        for k in 0..=30 {
            let lift = -0.02 * k as f64;
            let c = clearance(lift);
            if c >= DECK_CLEARANCE {
                return lift;
            }
            if c > best.0 {
                best = (c, lift);
            }
        }
        best.1
    })
}

/// Where the plant starts: `[initial_state]`; else, with a soft start, at
/// rest in `[safety] rest` (default hanging straight down), from where the
/// soft start brings it to the reference; else at rest on the reference's
/// first pose.
pub fn initial_state(sc: &Scenario, reference: &GaitReference) -> (Vector2<f64>, Vector2<f64>) {
    match sc.initial_state {
        Some(s) => (Vector2::from(s.theta), Vector2::from(s.theta_dot)),
        None if sc.safety.soft_start > 0.0 => (Vector2::from(sc.safety.rest), Vector2::zeros()),
        None => (reference.sample(0.0).theta, Vector2::zeros()),
    }
}

/// Runs every controller in `controllers` on fresh, identical plants.
pub fn run_scenario(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
    controllers: &[ControllerKind],
) -> Result<Vec<RunResult>, Error> {
    run_scenario_with_poses(sc, model, reference, controllers, 0)
}

/// [`run_scenario`], with body poses every `pose_every`-th sample (for
/// recordings; 0: none). Before anything moves, the scenario's numbers are
/// checked against the model ([`Scenario::check_against`]) and the whole
/// plan, soft moves and trajectory, against the monitor's limits
/// ([`check_plan`]): an infeasible one is an input error. A run that stops
/// early is kept, with its [`RunResult::stop`].
pub fn run_scenario_with_poses(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
    controllers: &[ControllerKind],
    pose_every: usize,
) -> Result<Vec<RunResult>, Error> {
    sc.check_against(model)?;
    let limits = SafetyLimits::new(&model.limits, &sc.safety);
    let plan = build_plan(sc, model, reference);
    check_plan(&plan, reference, &limits)?;
    controllers
        .iter()
        .map(|&kind| {
            let mut plant = build_plant(sc, model, reference)?;
            let mut ctrl = build_controller(kind, sc, model);
            let mut monitor = build_monitor(sc, model);
            let shapes = plant.body_shapes();
            let Outcome { trace, stop } = run_loop(
                Backend::Simulated(plant.as_mut()),
                ctrl.as_mut(),
                &mut monitor,
                reference,
                &plan,
                &mut SimClock,
                pose_every,
            )?;
            let (metrics, partial) =
                RunMetrics::scored(&trace, stop.is_some(), sc.time.settle_window);
            Ok(RunResult {
                controller: kind,
                trace,
                metrics,
                partial,
                controller_info: ctrl.info(),
                shapes,
                stop,
            })
        })
        .collect()
}
