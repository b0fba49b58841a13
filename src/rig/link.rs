//! What the host saw of its link to the rig: counters and a bounded event
//! log, both filled without allocating.

use std::fmt;

use serde::Serialize;

use crate::wire::protocol::Reject;

/// How long, after any stop's drives-off commands, the host goes on
/// polling with the drives off (one poll a period) for a reply that shows
/// DRIVES ENABLED clear, s; past it the stop is *unconfirmed*.
pub const CONFIRM_TIMEOUT: f64 = 0.5;

/// Counters of one session, as in `summary.json`'s `rig.link`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LinkStats {
    /// Polls sent (first tries and retries).
    pub polls_sent: u64,
    /// Of those, retries (no reply within a third of the reply window, by
    /// default).
    pub retries: u64,
    /// Commands sent after the controller's update.
    pub commands_sent: u64,
    /// Hellos sent to open the session (protocol version 2).
    pub hellos_sent: u64,
    /// Sends refused or not taken: the rig's port answered one
    /// unreachable (`ConnectionRefused`, reported at the next send or
    /// receive), or the socket's buffer was full. Each such datagram is
    /// counted above as sent, and was lost.
    pub send_failures: u64,
    /// Datagrams received.
    pub received: u64,
    /// Datagrams accepted and used: the hello's answer and the
    /// measurements.
    pub accepted: u64,
    /// Datagrams rejected, by reason (never used).
    pub rejected: Rejected,
    /// Control periods whose measurement never came (the loop commanded
    /// zero torque for them).
    pub missed_samples: u64,
    /// The longest run of consecutive missed periods.
    pub max_missed_in_row: u32,
    /// Round trip from the period's first poll to the accepted reply, µs.
    pub round_trip_us: Percentiles,
    /// Whether the rig confirmed its drives off after the session's stop
    /// (`None` until a stop).
    pub drives_off: Option<DrivesOff>,
}

/// What the rig said of its drives after a stop: the host polls with the
/// drives off, one poll a period, until a reply shows DRIVES ENABLED
/// clear, for at most [`CONFIRM_TIMEOUT`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DrivesOff {
    /// A reply showed the drives disabled.
    pub confirmed: bool,
    /// When (host time since activation, s); `None`: never.
    pub t: Option<f64>,
    /// Drives-off polls sent for it.
    pub polls: u32,
}

/// Rejected datagrams by reason ([`Reject`]), one counter per reason;
/// `summary.json` holds them by [`Reject::name`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rejected([u64; Reject::ALL.len()]);

impl Rejected {
    /// Counts one rejection.
    pub fn count(&mut self, r: Reject) {
        self.0[r.index()] += 1;
    }

    /// The rejections for `r`.
    pub fn get(&self, r: Reject) -> u64 {
        self.0[r.index()]
    }

    /// All rejections.
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }
}

impl Serialize for Rejected {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(Reject::ALL.len()))?;
        for r in Reject::ALL {
            m.serialize_entry(r.name(), &self.get(r))?;
        }
        m.end()
    }
}

impl fmt::Display for Rejected {
    /// `N rejected (crc N, stale N, duplicate N, out of order N, other N)`:
    /// the reasons a link shows, and the rest together.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let shown = [
            ("crc", Reject::BadCrc),
            ("stale", Reject::Stale),
            ("duplicate", Reject::Duplicate),
            ("out of order", Reject::OutOfOrder),
        ];
        write!(f, "{} rejected (", self.total())?;
        for (name, r) in shown {
            write!(f, "{name} {}, ", self.get(r))?;
        }
        let other = self.total() - shown.iter().map(|&(_, r)| self.get(r)).sum::<u64>();
        write!(f, "other {other})")
    }
}

impl LinkStats {
    /// What retries and stale replies mean, in words, when the link had
    /// any (`testbed deploy` prints it under the link's line).
    pub fn explain_retries(&self) -> Option<String> {
        let stale = self.rejected.get(Reject::Stale);
        (self.retries > 0 || stale > 0).then(|| {
            format!(
                "retries: a poll is re-sent when its reply has not come within its share of the reply window ([rig] reply_timeout / (retries + 1)); when the first reply then comes, the period uses it, and the re-sent poll's reply arrives a period later and is dropped as stale ({stale} here). Harmless while few samples are missed; many mean replies slower than that share"
            )
        })
    }
}

impl fmt::Display for LinkStats {
    /// The line `testbed deploy` prints after `link: `.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} polls ({} retries), {} commands; {} received, {} accepted, {}; {} missed samples (longest run {}); round trip median {:.0} us, p99 {:.0} us",
            self.polls_sent,
            self.retries,
            self.commands_sent,
            self.received,
            self.accepted,
            self.rejected,
            self.missed_samples,
            self.max_missed_in_row,
            self.round_trip_us.median,
            self.round_trip_us.p99
        )?;
        match self.drives_off {
            Some(DrivesOff { t: Some(t), .. }) => write!(f, "; drives off confirmed at {t:.3} s"),
            Some(DrivesOff { polls, .. }) => write!(
                f,
                "; drives off NOT confirmed ({polls} polls in {} s)",
                CONFIRM_TIMEOUT
            ),
            None => Ok(()),
        }
    }
}

/// Median, 99th percentile and largest of a set of values.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Percentiles {
    /// How many values.
    pub n: usize,
    /// Median.
    pub median: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

impl Percentiles {
    /// Of `values` (sorted in place; NaNs last). All 0 when empty.
    pub fn of(values: &mut [f64]) -> Self {
        if values.is_empty() {
            return Self::default();
        }
        values.sort_by(|a, b| a.total_cmp(b));
        let n = values.len();
        let rank = |q: f64| values[((q * n as f64).ceil() as usize).clamp(1, n) - 1];
        Self {
            n,
            median: rank(0.5),
            p99: rank(0.99),
            max: values[n - 1],
        }
    }
}

/// What happened, for `rig-events.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventKind {
    /// A period's measurement did not come; zero torque was commanded.
    Missed,
    /// A datagram was rejected.
    Rejected(Reject),
    /// A poll was re-sent.
    Retry,
    /// The first disabling command after enabling ones: where a stop (or
    /// the end of the run) reached the link.
    DrivesOffSent,
    /// After a stop, a reply showed the drives disabled.
    DrivesOffConfirmed,
    /// After a stop, no reply showed the drives disabled within
    /// [`CONFIRM_TIMEOUT`].
    DrivesOffUnconfirmed,
}

impl EventKind {
    /// As in `rig-events.csv`.
    pub fn name(&self) -> &'static str {
        match self {
            EventKind::Missed => "missed-sample",
            EventKind::Rejected(r) => r.name(),
            EventKind::Retry => "retry",
            EventKind::DrivesOffSent => "drives-off-sent",
            EventKind::DrivesOffConfirmed => "drives-off-confirmed",
            EventKind::DrivesOffUnconfirmed => "drives-off-unconfirmed",
        }
    }
}

/// One link event at host time `t`, s (since activation: the clock of
/// every row of `rig-events.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// Host time since activation, s.
    pub t: f64,
    /// The period's tick.
    pub tick: u32,
    /// What.
    pub kind: EventKind,
}

/// A log with room reserved up front: pushing never allocates; past its
/// capacity it counts what it drops.
#[derive(Debug, Clone)]
pub struct EventLog {
    events: Vec<Event>,
    dropped: u64,
}

impl EventLog {
    /// Room for `capacity` events.
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            events: Vec::with_capacity(capacity),
            dropped: 0,
        }
    }

    /// Logs `e`, or counts it as dropped when full.
    pub fn push(&mut self, e: Event) {
        if self.events.len() < self.events.capacity() {
            self.events.push(e);
        } else {
            self.dropped += 1;
        }
    }

    /// The events logged.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// Events that did not fit.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// A socket read found no datagram: none arrived in time (`WouldBlock`),
/// or the peer's port answered ICMP unreachable (`ConnectionRefused`, on
/// Linux for a connected UDP socket). Neither is an error of the link;
/// the watchdog decides when silence is a lost link.
pub(crate) fn nothing_to_read(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::ConnectionRefused
    )
}
