//! When the rig sampled a measurement, after the period's first poll: the
//! host's side of the clocks' offset (docs/rig-protocol.md, the host's
//! period, step 3).
//!
//! A measurement's header timestamp is the rig's clock when it sampled and
//! sent it; the host knows its own clock when the period's first poll went
//! out. Their difference is the clocks' offset plus the link's delay
//! before sampling. The least difference seen is the offset plus the
//! quickest delay: the floor. A measurement over the floor by δ was
//! sampled δ later in the period than the quickest one (a re-sent poll's
//! answer, a poll held up on the way, a rig that answered late), and the
//! host refers it back to the period's instant by δ. The floor falls at
//! once to a quicker measurement and may rise at
//! [`CLOCK_DRIFT`](crate::wire::protocol::CLOCK_DRIFT) since it last
//! moved, as the rig's own offset for commands does. A rig's clock must
//! therefore be monotonic and slewed, never stepped: a step forward of
//! less than a round trip reads as lateness until the floor has risen by
//! it (10 s a millisecond at 100 ppm).

use crate::wire::protocol::CLOCK_DRIFT;

/// Delays under this are within the timestamps' resolution (integer µs,
/// and the host's clock rounded to µs), s: taken as 0.
pub const STAMP_RESOLUTION: f64 = 2e-6;

/// The floor of (rig's timestamp − host's poll time), and when it last
/// moved (the host's clock, s). Empty until the first measurement.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SampleDelay {
    floor: Option<(f64, f64)>,
}

impl SampleDelay {
    /// Forgets the floor: the next measurement sets it afresh (a new
    /// activation, whose rig may have restarted its clock).
    pub fn reset(&mut self) {
        self.floor = None;
    }

    /// A measurement stamped `stamp` s (the rig's clock, any fixed origin)
    /// answering a poll first sent at `polled` s (the host's clock, any
    /// fixed origin), received `round_trip` s after that: how much later
    /// after the poll than the quickest measurement it was sampled, s, in
    /// [0, `round_trip`].
    ///
    /// 0 for the first measurement, for one quicker than the floor (which
    /// falls to it), and under [`STAMP_RESOLUTION`]. A measurement more than its
    /// own round trip over the floor cannot have been sampled after its
    /// poll went out and before its answer came back on the clocks' offset
    /// so far: the rig's clock jumped, and the floor is set afresh from it
    /// (0).
    pub fn delay(&mut self, stamp: f64, polled: f64, round_trip: f64) -> f64 {
        let lag = stamp - polled;
        let floor = self
            .floor
            .map(|(at_floor, moved)| at_floor + CLOCK_DRIFT * (polled - moved).max(0.0));
        match floor {
            Some(f) if lag >= f && lag - f <= round_trip + STAMP_RESOLUTION => {
                let d = lag - f;
                if d < STAMP_RESOLUTION {
                    0.0
                } else {
                    d.min(round_trip)
                }
            }
            _ => {
                self.floor = Some((lag, polled));
                0.0
            }
        }
    }
}
