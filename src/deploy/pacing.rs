//! Where a deploy takes its time from: the machine's clocks, or clocks
//! the caller gives (the lock-step harness's virtual ones); and who may
//! stop it, where its log goes and the link's key.

use crate::error::Error;
use crate::rig::time::{LinkTime, RealTime};
use crate::runtime::{Clock, OperatorStop, WallClock};

/// The clocks a deploy runs on.
pub enum Clocks<'a> {
    /// The machine's: the link on [`RealTime`], the loop on a
    /// [`WallClock`] the deploy makes at the scenario's sample time, with
    /// SCHED_FIFO and locked memory where permitted (`[rig] priority`,
    /// `lock_memory`).
    Machine,
    /// Clocks the caller gives (the lock-step harness's virtual ones),
    /// without real-time scheduling. A loop clock that keeps a period
    /// ([`Clock::period`]) other than the scenario's sample time is
    /// refused before the rig is touched; one that keeps none is the
    /// caller's to tick at it.
    Virtual {
        /// The link's clock.
        time: Box<dyn LinkTime>,
        /// The loop's clock.
        clock: &'a mut dyn Clock,
    },
}

/// The clocks a deploy runs on, opened ([`Clocks::open`]).
pub(super) struct Opened<'w> {
    /// The link's clock.
    pub time: Box<dyn LinkTime>,
    /// The loop's clock, at the scenario's sample time.
    pub clock: &'w mut dyn Clock,
    /// Ask for SCHED_FIFO and locked memory: on the machine's clocks only.
    pub realtime: bool,
}

impl<'a> Clocks<'a> {
    /// The clocks at period `h` s (the machine's loop clock made in
    /// `wall`), or the given loop clock refused for ticking at another.
    pub(super) fn open<'w>(
        self,
        h: f64,
        wall: &'w mut Option<WallClock>,
    ) -> Result<Opened<'w>, Error>
    where
        'a: 'w,
    {
        match self {
            Clocks::Machine => Ok(Opened {
                time: Box::new(RealTime::new()),
                clock: wall.insert(WallClock::new(h)),
                realtime: true,
            }),
            Clocks::Virtual { time, clock } => match clock.period() {
                Some(p) if (p - h).abs() > 1e-9 * h => Err(Error::Usage(format!(
                    "the deploy's clock ticks every {p} s, not at the scenario's sample time h = {h} s"
                ))),
                _ => Ok(Opened {
                    time,
                    clock,
                    realtime: false,
                }),
            },
        }
    }
}

/// Where a deploy takes its time from, and who may stop it.
pub struct Pacing<'a> {
    /// The machine's clocks, or virtual ones.
    pub clocks: Clocks<'a>,
    /// The operator's stop (the signals, where the command routed them).
    pub operator: OperatorStop,
    /// Where to stream the run CSV while the run goes on
    /// ([`super::stream::LogStream`]); created before the rig is touched.
    pub log: Option<std::path::PathBuf>,
    /// The key shared with the rig ([`crate::wire::auth`]).
    pub key: crate::wire::auth::LinkKey,
}

impl Pacing<'_> {
    /// On the machine's clocks ([`Clocks::Machine`]): `testbed deploy`'s
    /// and Python's.
    pub fn real_time(
        operator: OperatorStop,
        log: Option<std::path::PathBuf>,
        key: crate::wire::auth::LinkKey,
    ) -> Self {
        Self {
            clocks: Clocks::Machine,
            operator,
            log,
            key,
        }
    }
}
