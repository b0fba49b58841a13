//! A controlled stop's plan ([`StopPlan`], IEC 60204-1 category 1): from
//! wherever in the gait the stop begins, the soft stop's move to rest and
//! the torque ramp, as [`Plan::controlled_stop`] makes it.

use nalgebra::Vector2;

use super::deck::DECK_CLEARANCE;
use super::moves::{lifted_move, Endpoint};
use super::plan::{move_samples, Plan, ENVELOPE_LOWERING_STEP};
use crate::reference::RefSample;

/// A controlled stop (IEC 60204-1 category 1) begun after sample `k0`:
/// the soft stop's move from the reference's state at `k0` (pose and
/// velocity: the reference stays continuous) to the plan's stop rest
/// ([`Plan::stop_rest`]), lifted over a deck, held under the
/// plan's speed caps, then the torque envelope ramped from its value at
/// `k0` down to 0. What the loop plays after an operator's first SIGINT
/// instead of the rest of its [`Plan`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopPlan {
    /// The last sample of the plan before the stop.
    pub k0: usize,
    h: f64,
    from: Endpoint,
    rest: Vector2<f64>,
    lift: f64,
    /// Samples of the move to rest.
    pub move_samples: usize,
    /// Samples of the torque ramp at rest.
    pub ramp: usize,
    envelope: f64,
    /// The envelope the stop began from, when it lowers it
    /// ([`StopPlan::lowered_to`]): from there to `envelope` by at most
    /// [`ENVELOPE_LOWERING_STEP`] a sample, then held.
    from_envelope: Option<f64>,
}

impl StopPlan {
    /// The same stop with its torque envelope lowered to `to` (of what it
    /// was), step by step ([`ENVELOPE_LOWERING_STEP`] a sample) from the
    /// first sample of the move, which is lengthened, where it must be, to
    /// reach `to` before the ramp at rest.
    pub fn lowered_to(mut self, to: f64) -> Self {
        let from = self.envelope;
        let to = to.clamp(0.0, from);
        let steps = ((from - to) / ENVELOPE_LOWERING_STEP).ceil() as usize;
        self.move_samples = self.move_samples.max(steps + 1);
        self.from_envelope = Some(from);
        self.envelope = to;
        self
    }

    /// The reference and torque envelope at sample `k` (> `k0`); `None`
    /// once the stop is complete.
    pub fn at(&self, k: usize) -> Option<(RefSample, f64)> {
        self.at_time(k, 0.0)
    }

    /// The torque envelope the stop began from (before any lowering,
    /// [`StopPlan::lowered_to`]).
    pub fn began_at(&self) -> f64 {
        self.from_envelope.unwrap_or(self.envelope)
    }

    /// The stop's last sample: [`StopPlan::at`] is `None` after it.
    pub fn last(&self) -> usize {
        (self.k0 + self.move_samples + self.ramp).saturating_sub(1)
    }

    /// [`StopPlan::at`] `late` s (under a period) after sample `k`: the
    /// move taken at its true time, the envelope at sample `k`'s.
    pub fn at_time(&self, k: usize, late: f64) -> Option<(RefSample, f64)> {
        let i = k.checked_sub(self.k0)?;
        let h = self.h;
        if i < self.move_samples {
            let len = self.move_samples as f64 * h;
            let to = (self.rest, Vector2::zeros());
            let envelope = match self.from_envelope {
                Some(from) => (from - ENVELOPE_LOWERING_STEP * i as f64).max(self.envelope),
                None => self.envelope,
            };
            Some((
                lifted_move(self.from, to, self.lift, i as f64 * h + late, len),
                envelope,
            ))
        } else if i < self.move_samples + self.ramp {
            let done = (i - self.move_samples + 1) as f64 / self.ramp as f64;
            let rest = RefSample {
                theta: self.rest,
                theta_dot: Vector2::zeros(),
                theta_ddot: Vector2::zeros(),
            };
            Some((rest, self.envelope * (1.0 - done)))
        } else {
            None
        }
    }
}

impl Plan {
    /// The controlled stop from sample `k0`, where the reference was `r`
    /// and the envelope `envelope`: the soft stop's configured move and
    /// ramp (0.5 s each where the plan has none), the move lengthened as
    /// the plan's own are, to [`Plan::stop_rest`]; the knee lifted as the
    /// plan's soft stop lifts it, or over a deck as far as its own move
    /// needs ([`Deck::lift`](crate::runtime::Deck::lift)), but never below `knee_floor` rad (the
    /// monitor's lower knee limit, with 0.05 rad to spare): the stop may
    /// begin anywhere in the gait. Over a deck that costs one clearance
    /// check (25 poses), and a search only where the plan's lift does not
    /// clear.
    pub fn controlled_stop(
        &self,
        k0: usize,
        r: &RefSample,
        envelope: f64,
        knee_floor: f64,
    ) -> StopPlan {
        let default = (0.5 / self.h).round() as usize;
        let configured = if self.configured_moves[1] > 0 {
            self.configured_moves[1]
        } else {
            default
        };
        let ramp = if self.ramp_down > 0 {
            self.ramp_down
        } else {
            default
        };
        let from = (r.theta, r.theta_dot);
        // The deck's flexion of the knee, if any, kept 0.05 rad off the
        // monitor's limit (never past `[safety] rest` itself).
        let mut rest = self.stop_rest;
        if rest[1] < self.rest[1] {
            rest[1] = rest[1].max((knee_floor + 0.05).min(self.rest[1]));
        }
        let to = (rest, Vector2::zeros());
        let lowest = r.theta[1].min(rest[1]);
        let floor = (knee_floor + 0.05 - lowest).min(0.0);
        let mut lift = self.lift[1].max(floor);
        let mut samples = move_samples(self.h, from, to, lift, configured, self.speed_cap);
        // Over the deck from where the stop began, not from where the
        // soft stop would have: a foot dragged along the deck into rest
        // left friction holding the knee (18 N·m against 3 N·m after a
        // lifted move) that the torque ramp then released in a fall past
        // the knee's speed limit. A longer move takes another path, so
        // the lift is checked again at the length it gives (at most 3
        // times).
        if let Some(deck) = &self.deck {
            for _ in 0..3 {
                let len = samples as f64 * self.h;
                if deck.clearance(from, to, lift, len) >= DECK_CLEARANCE {
                    break;
                }
                let over = deck.lift(from, to, len).max(floor);
                if over >= lift {
                    break;
                }
                lift = over;
                samples = move_samples(self.h, from, to, lift, configured, self.speed_cap);
            }
        }
        StopPlan {
            k0,
            h: self.h,
            from,
            rest,
            lift,
            move_samples: samples,
            ramp,
            envelope,
            from_envelope: None,
        }
    }
}
