//! The subject's limb as the plants draw it; its segments' masses and
//! inertias are the model's ([`crate::model::winter_segments`]).

use crate::model::Segment;

impl Segment {
    /// The segment drawn as a capsule of its length and [`Segment::radius`]
    /// in its own frame (origin at its centre of mass, axes as its exo
    /// link's): thigh and shank hang along −z from their proximal joint,
    /// `com_depth` above the origin; the foot lies along +x (heel to toe),
    /// centred on its centre of mass.
    pub fn capsule(&self) -> super::Shape {
        let (l, r) = (self.length, self.radius());
        let (from, to) = if self.exo_link == 2 {
            ([-l / 2.0 + r, 0.0, 0.0], [l / 2.0 - r, 0.0, 0.0])
        } else {
            (
                [0.0, 0.0, self.com_depth - r],
                [0.0, 0.0, self.com_depth - l + r],
            )
        };
        super::Shape::Capsule {
            from,
            to,
            radius: r,
        }
    }
}
