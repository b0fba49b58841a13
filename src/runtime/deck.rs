//! The deck the foot stands on, as the soft moves see it: how low the
//! exo's foot plate reaches at a pose, and the knee flexion a move adds
//! at its middle to carry the foot over the deck instead of dragging it
//! along (the plan's soft start and stop, and a controlled stop begun
//! anywhere in the gait).

use nalgebra::{Isometry3, Point3, Vector2};

use crate::model::{ExoModel, LinkChain};

use super::moves::{lifted_move, Endpoint};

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
    FootPlate::of(model, chain).map(|plate| plate.bottom(chain, q, ankle))
}

/// The foot plate's box: its link's index in the chain, its pose in that
/// link, its half extents, m.
#[derive(Debug, Clone)]
struct FootPlate {
    link: usize,
    origin: Isometry3<f64>,
    half: [f64; 3],
}

impl FootPlate {
    fn of(model: &ExoModel, chain: &LinkChain) -> Option<Self> {
        let foot = &model
            .robot
            .joints
            .iter()
            .find(|j| j.name == "ankle")?
            .child
            .link;
        let (origin, half) = model.link_box(foot)?;
        Some(FootPlate {
            link: chain.link_index(foot)?,
            origin,
            half,
        })
    }

    /// World z of the box's lowest corner, m.
    fn bottom(&self, chain: &LinkChain, q: Vector2<f64>, ankle: f64) -> f64 {
        let angle = |j: &str| match j {
            "hip" => q[0],
            "knee" => q[1],
            "ankle" => ankle,
            _ => 0.0,
        };
        // The plate's link alone: nothing allocated on the control thread.
        let pose = chain.pose_of(self.link, &angle) * self.origin;
        let h = self.half;
        (0..8)
            .map(|c| {
                let sign = |b: usize| if c & b == 0 { -1.0 } else { 1.0 };
                (pose * Point3::new(sign(1) * h[0], sign(2) * h[1], sign(4) * h[2])).z
            })
            .fold(f64::INFINITY, f64::min)
    }
}

/// A deck at world height `ground` m under the exo of a model, the passive
/// ankle taken at its spring's rest angle `ankle` rad.
#[derive(Debug, Clone)]
pub struct Deck {
    chain: LinkChain,
    plate: Option<FootPlate>,
    ground: f64,
    ankle: f64,
    /// The URDF's lower knee limit with 0.05 rad to spare, rad: as far as
    /// [`Deck::clear_rest`] flexes the knee.
    knee_floor: f64,
}

impl Deck {
    /// The deck at `ground` m under `model`'s exo, its ankle at `ankle`
    /// rad. A URDF without a foot plate box clears every deck.
    pub fn new(model: &ExoModel, ground: f64, ankle: f64) -> Self {
        let chain = LinkChain::from_robot(&model.robot);
        Deck {
            plate: FootPlate::of(model, &chain),
            chain,
            ground,
            ankle,
            knee_floor: model.limits.lower[1] + 0.05,
        }
    }

    /// `rest` with the knee flexed, in steps of 0.01 rad but never closer
    /// than 0.05 rad to the URDF's lower knee limit, until the foot plate
    /// is [`DECK_CLEARANCE`] above the deck: where a controlled stop brings
    /// the leg before its torque ramp, so that the ramp lowers the foot
    /// onto the deck under the leg's own weight instead of releasing a leg
    /// the controller pressed into it. `rest` itself where it clears
    /// already.
    pub fn clear_rest(&self, rest: Vector2<f64>) -> Vector2<f64> {
        let Some(plate) = &self.plate else {
            return rest;
        };
        let mut q = rest;
        while plate.bottom(&self.chain, q, self.ankle) - self.ground < DECK_CLEARANCE
            && q[1] - 0.01 >= self.knee_floor
        {
            q[1] -= 0.01;
        }
        q
    }

    /// The lowest the foot plate comes above the deck, m, over the middle
    /// 60 % of a move from `from` to `to` over `len` s with knee flexion
    /// `lift` at its middle (25 poses); infinite without a foot plate.
    pub fn clearance(&self, from: Endpoint, to: Endpoint, lift: f64, len: f64) -> f64 {
        let Some(plate) = &self.plate else {
            return f64::INFINITY;
        };
        (0..=24)
            .map(|j| {
                let x = 0.2 + 0.6 * j as f64 / 24.0;
                let q = lifted_move(from, to, lift, x * len, len).theta;
                plate.bottom(&self.chain, q, self.ankle) - self.ground
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The knee flexion (rad, ≤ 0) a move from `from` to `to` over `len` s
    /// adds at its middle so that the foot plate stays [`DECK_CLEARANCE`]
    /// above the deck over the middle 60 % of the move (the foot may be on
    /// the deck where a move starts or ends: at rest, at heel strike). The
    /// smallest flexion in steps of 0.02 rad up to 0.6 that clears; the
    /// most clearing one if none does; 0 for a move that clears already.
    pub fn lift(&self, from: Endpoint, to: Endpoint, len: f64) -> f64 {
        if self.plate.is_none() {
            return 0.0;
        }
        let clearance = |lift: f64| self.clearance(from, to, lift, len);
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
    }
}
