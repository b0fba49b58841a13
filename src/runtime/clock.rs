//! The loop's clocks: [`SimClock`] (as fast as the plant computes) and
//! [`WallClock`] (real time, for a rig).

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

    /// Ticks dropped so far because the loop overran them. Default: 0.
    fn missed_deadlines(&self) -> u64 {
        0
    }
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

    /// Moves to the next tick, judged `since_start` after tick 0 (what
    /// [`Clock::tick`] does before it sleeps, on the time it reads): its
    /// deadline, after tick 0, and how many ticks it drops. Tick k is due
    /// at k periods; one that could not begin before the next was due is
    /// dropped and counted ([`Clock::missed_deadlines`]), and the tick
    /// whose period `since_start` is in runs instead. It advances the
    /// clock as `tick` does: a loop calls one or the other, not both.
    pub fn next_deadline(
        &mut self,
        since_start: std::time::Duration,
    ) -> (std::time::Duration, u32) {
        self.ticks += 1;
        let due = self.period * self.ticks;
        let mut dropped = 0;
        if since_start >= due + self.period {
            // Overran at least one whole period: drop the ticks whose
            // periods have passed and run the one whose period this is.
            let behind = (since_start - due).as_nanos() / self.period.as_nanos().max(1);
            dropped = u32::try_from(behind).unwrap_or(u32::MAX / 2);
            self.ticks += dropped;
            self.missed += dropped as u64;
        }
        (self.period * self.ticks, dropped)
    }
}

impl Clock for WallClock {
    fn missed_deadlines(&self) -> u64 {
        self.missed
    }

    fn start(&mut self) {
        self.start = std::time::Instant::now();
        self.ticks = 0;
    }

    fn tick(&mut self) -> Tick {
        let (due, dropped) = self.next_deadline(self.start.elapsed());
        let due = self.start + due;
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
