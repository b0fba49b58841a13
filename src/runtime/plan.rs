//! A run's time [`Plan`]: soft start, trajectory, soft stop, in control
//! samples, and its check against the safety limits.

use nalgebra::Vector2;

use crate::model::ExoModel;
use crate::reference::{GaitReference, RefSample, ReferenceError};
use crate::safety::{check_reference, SafetyLimits};
use crate::scenario::JOINTS;
use crate::scenario::{MAX_RUN_SAMPLES, MAX_RUN_SECONDS};

use super::deck::Deck;
use super::moves::{lifted_move, Endpoint};
use super::Compliance;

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
#[derive(Debug, Clone)]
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
    /// The deck under the foot, if any ([`Plan::over_deck`]): a
    /// controlled stop lifts its own move over it.
    pub deck: Option<Deck>,
    /// Where a controlled stop ramps its torque down, rad: `rest`, or over
    /// a deck `rest` with the knee flexed until the foot clears it
    /// ([`Deck::clear_rest`]).
    pub stop_rest: Vector2<f64>,
    /// The law that holds the leg compliant while the person pushes past
    /// the interaction limit in an interaction stop
    /// ([`Plan::with_compliance`]); `None`: no hold, the controller
    /// brings the leg to rest at once.
    pub compliance: Option<Compliance>,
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
            deck: None,
            stop_rest: rest,
            compliance: None,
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
            deck: None,
            stop_rest: start.theta,
            compliance: None,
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

    /// The most samples a controlled stop begun anywhere in the plan can
    /// take ([`Plan::controlled_stop`], an interaction stop's lowering
    /// included): what the loop reserves beside the plan on a rig, so that
    /// a late stop never grows its trace on the control thread. A move is
    /// lengthened to at most 100 times its configured length.
    pub fn stop_capacity(&self) -> usize {
        let default = (0.5 / self.h).round() as usize;
        let or_default = |n: usize| if n > 0 { n } else { default };
        let configured = or_default(self.configured_moves[1]).max(1);
        let lowering = (1.0 / ENVELOPE_LOWERING_STEP).ceil() as usize + 1;
        let stop = configured * 102 + or_default(self.ramp_down) + lowering;
        if self.compliance.is_some() {
            // Each hold ends in a move planned again, and the holds last
            // at most MAX_HOLD in all.
            let held = (super::hold::MAX_HOLD / self.h).ceil() as usize + 1;
            stop * (1 + super::hold::MAX_HOLDS) + held
        } else {
            stop
        }
    }

    /// The plan whose interaction stops hold the leg with `law`
    /// ([`super::Compliance`]) while the person pushes past the limit.
    pub fn with_compliance(mut self, law: Compliance) -> Self {
        self.compliance = Some(law);
        self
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
    pub(super) fn soft_moves(&self) -> [SoftMove; 2] {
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

    /// The phase `late` s after sample `k` (`late` under a period).
    fn phase(&self, k: usize, late: f64) -> Phase {
        let h = self.h;
        let at = |k0: usize| (k - k0) as f64 * h + late;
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

    /// The plan over `deck`: its soft moves lifted over it
    /// ([`deck_lift`]), and a controlled stop's move too
    /// ([`Plan::controlled_stop`]).
    pub fn over_deck(self, deck: Deck) -> Self {
        let lift = deck_lift(&deck, &self);
        let mut plan = self.lifted(lift);
        plan.stop_rest = deck.clear_rest(plan.rest);
        plan.deck = Some(deck);
        plan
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
                (1.0 - (tau + h) / (self.ramp_down as f64 * h)).max(0.0),
            ),
        }
    }

    /// The reference and the torque envelope at sample `k`, loop time k·h.
    pub fn at(&self, k: usize, reference: &GaitReference) -> (RefSample, f64) {
        self.at_time(k, 0.0, reference)
    }

    /// The reference and the torque envelope `late` s (under a period)
    /// after sample `k`: a sample whose tick began late is taken at its
    /// true time; the phase (ramp, move, trajectory) is sample `k`'s.
    pub fn at_time(&self, k: usize, late: f64, reference: &GaitReference) -> (RefSample, f64) {
        self.sample(self.phase(k, late), reference)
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
pub(super) struct SoftMove {
    which: &'static str,
    pub(super) from: Endpoint,
    pub(super) to: Endpoint,
    lift: f64,
    pub(super) samples: usize,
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
    let (n, secs) = (plan.len(), plan.len() as f64 * plan.h);
    if n > MAX_RUN_SAMPLES || secs > MAX_RUN_SECONDS + 1e-9 {
        return Err(err(format!(
            "the run would last {secs:.1} s, {n} samples at h = {} s: at most {MAX_RUN_SECONDS} s and {MAX_RUN_SAMPLES} samples ([reference] period, cycles, time_scale; [time] duration, sample_time)",
            plan.h
        )));
    }
    for (i, joint) in JOINTS.iter().enumerate() {
        let q = plan.rest[i];
        if !(q.is_finite() && q >= limits.lower[i] && q <= limits.upper[i]) {
            return Err(err(format!(
                "the plan's rest pose puts the {joint} at {q} rad, outside its range [{:.4}, {:.4}] rad ([safety] rest)",
                limits.lower[i], limits.upper[i]
            )));
        }
    }
    check_reference(reference, limits, plan.speed_cap)?;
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
pub(super) fn move_samples(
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
    // On the stack: a controlled stop plans this on the control thread,
    // which must not allocate.
    let split: [(Vector2<f64>, Vector2<f64>); 257] = std::array::from_fn(|j| {
        let x = j as f64 / 256.0;
        let (one, two) = (
            lifted_move(from, to, lift, x, 1.0).theta_dot,
            lifted_move(from, to, lift, 2.0 * x, 2.0).theta_dot,
        );
        // one = a + b, two = a / 2 + b.
        let a = (one - two) * 2.0;
        (a, one - a)
    });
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

/// The speeds the plan's soft moves are held under, rad/s:
/// [`MOVE_SPEED_FRACTION`] of each joint's URDF velocity limit.
pub fn move_speed_cap(model: &ExoModel) -> [f64; 2] {
    model.limits.velocity.map(|v| MOVE_SPEED_FRACTION * v)
}

/// The most a lowering of the torque envelope takes off in one sample
/// ([`StopPlan::lowered_to`](crate::runtime::StopPlan::lowered_to)): the deploy's bound on its ramps, 2 % of
/// the full envelope a sample, so that a stop never releases the leg in a
/// jolt.
pub const ENVELOPE_LOWERING_STEP: f64 = 0.02;

/// The knee flexion ([soft start, soft stop], rad, ≤ 0) that each soft
/// move of `plan` adds at its middle ([`Deck::lift`]) over `deck`. Without it the soft stop's
/// straight-kneed swing back to rest met the deck at hip 0.35 rad and
/// dragged the foot along it into rest, the controllers pressing it down
/// (TSC-LADRC 70 N against 35 N at rest).
pub fn deck_lift(deck: &Deck, plan: &Plan) -> [f64; 2] {
    plan.soft_moves().map(|m| {
        if m.samples == 0 {
            0.0
        } else {
            deck.lift(m.from, m.to, m.samples as f64 * plan.h)
        }
    })
}
