//! The loop's clocks: [`SimClock`] (as fast as the plant computes),
//! [`WallClock`] (real time, for a rig), and the [`TickGrid`] rule both
//! real-time clocks keep (the lock-step harness's too).

use std::time::Duration;

/// Lateness under this share of a period is jitter: the sample is taken
/// on the grid (a machine on time gives the same run to the bit). A tick
/// later than that is on its true time
/// ([`run_loop`](crate::runtime::run_loop)), and so is a sample whose read
/// came that much after its tick began ([`TickGrid::reread`]): the rig
/// samples when the poll goes out, so a sample taken as on the grid is
/// off by at most about twice this (2 %: 200 µs at 100 Hz, 0.2 mrad at
/// 1 rad/s; docs/safety.md, "A late sample").
pub const ON_GRID: f64 = 0.02;

/// What the clock says of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tick {
    /// How late the tick began after its place on the grid, s: under one
    /// period (a later wake is counted in `dropped`); 0 on a simulated
    /// clock. The sample it starts is at loop time
    /// (tick index) × period + `late`.
    pub late: f64,
    /// Ticks dropped before this one: the loop overran them, or the host
    /// slept through them (a stall).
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

    /// Asked by the loop just before each sample's read: the tick moved to
    /// now, if [`ON_GRID`] of a period or more passed since the tick began
    /// (a stall between the clock's wake and the read: the measurement is
    /// taken that much later than the tick says). The periods since its
    /// deadline are dropped and counted, and `late` is what is left
    /// ([`TickGrid::reread`]), so that the sample is on the time its
    /// measurement is taken at, never on a stale one. `None`: still the
    /// tick it began as. Default: `None` (a clock whose host cannot stall).
    fn before_read(&mut self) -> Option<Tick> {
        None
    }

    /// Ticks dropped so far because the loop overran them. Default: 0.
    fn missed_deadlines(&self) -> u64 {
        0
    }

    /// The period between ticks, s, for a clock that keeps one (a
    /// deploy on a clock it is given checks it is the scenario's sample
    /// time). Default: none.
    fn period(&self) -> Option<f64> {
        None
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

/// The real-time clocks' grid: tick k is due k periods after tick 0
/// (absolute deadlines, so lateness never accumulates into drift). Pure
/// arithmetic on the times it is given, so that [`WallClock`] and the
/// lock-step harness's clock keep the same rule:
///
/// - asked for the next tick after the loop's work ([`TickGrid::next_deadline`]):
///   a tick whose whole period has passed is dropped, and the tick whose
///   period the ask is in runs instead;
/// - told when it woke ([`TickGrid::woke`]): a wake a whole period or
///   more past the deadline (the host stalled in its sleep) counts the
///   periods slept through as dropped in that same tick, so that the
///   sample it starts is on its true time, never on a stale one; and after
///   a wake that late, or half a period late or more, the next tick is due
///   at least half a period after it (one due sooner is dropped), so that
///   no sample follows it by a sliver.
#[derive(Debug, Clone)]
pub struct TickGrid {
    period: Duration,
    ticks: u32,
    missed: u64,
    /// The earliest the next tick may be due: half a period after the
    /// last wake.
    not_before: Duration,
    /// When the current tick began, after tick 0: its wake, or the
    /// moment [`TickGrid::reread`] moved it to.
    began: Duration,
}

impl TickGrid {
    /// A grid of `period`, at tick 0.
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            ticks: 0,
            missed: 0,
            not_before: Duration::ZERO,
            began: Duration::ZERO,
        }
    }

    /// Back to tick 0 (the drop count kept).
    pub fn restart(&mut self) {
        self.ticks = 0;
        self.not_before = Duration::ZERO;
        self.began = Duration::ZERO;
    }

    /// The period.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// Ticks dropped so far.
    pub fn missed(&self) -> u64 {
        self.missed
    }

    /// The current tick's index: 0 at tick 0, dropped ticks counted.
    pub fn index(&self) -> u64 {
        self.ticks as u64
    }

    fn drop_ticks(&mut self, n: u32) {
        self.ticks = self.ticks.saturating_add(n);
        self.missed += n as u64;
    }

    /// Moves to the next tick, asked `since_start` after tick 0: its
    /// deadline, after tick 0, and how many ticks it drops. Tick k is due
    /// at k periods; one that could not begin before the next was due is
    /// dropped and counted, and the tick whose period `since_start` is in
    /// runs instead; one due sooner than half a period after the last wake
    /// is dropped too.
    pub fn next_deadline(&mut self, since_start: Duration) -> (Duration, u32) {
        self.ticks = self.ticks.saturating_add(1);
        let due = self.period * self.ticks;
        let mut dropped = 0;
        if since_start >= due + self.period {
            // Overran at least one whole period: drop the ticks whose
            // periods have passed and run the one whose period this is.
            let behind = (since_start - due).as_nanos() / self.period.as_nanos().max(1);
            dropped = u32::try_from(behind).unwrap_or(u32::MAX / 2);
        }
        while self.period * (self.ticks + dropped) < self.not_before {
            dropped += 1;
        }
        self.drop_ticks(dropped);
        (self.period * self.ticks, dropped)
    }

    /// The tick whose deadline [`TickGrid::next_deadline`] gave began
    /// `woke` after tick 0: the tick as the loop sees it. A wake a whole
    /// period or more late drops the periods slept through (counted in
    /// the tick and in [`TickGrid::missed`]); `late` is what is left,
    /// under a period.
    pub fn woke(&mut self, woke: Duration, dropped: u32) -> Tick {
        let due = self.period * self.ticks;
        let late = woke.saturating_sub(due);
        let whole = (late.as_nanos() / self.period.as_nanos().max(1)) as u32;
        self.drop_ticks(whole);
        let late = woke.saturating_sub(self.period * self.ticks);
        if whole > 0 || late >= self.period / 2 {
            self.not_before = woke + self.period / 2;
        }
        self.began = woke;
        Tick {
            late: late.as_secs_f64(),
            dropped: dropped.saturating_add(whole),
        }
    }
}

impl TickGrid {
    /// The current tick seen again `now` after tick 0, just before the
    /// loop's read ([`Clock::before_read`]): if [`ON_GRID`] of a period or
    /// more passed since it began (the host stalled after its wake, or
    /// its work before the read took that long), the tick as
    /// [`TickGrid::woke`] gives it had it woken `now` (the whole periods
    /// since its deadline dropped and counted, `late` what is left; after
    /// half a period or more, the next tick due half a period after now
    /// at the earliest); else `None`.
    pub fn reread(&mut self, now: Duration) -> Option<Tick> {
        let jitter = self.period.mul_f64(ON_GRID);
        (now.saturating_sub(self.began) >= jitter).then(|| self.woke(now, 0))
    }

    /// The next tick of a host whose work takes no time but which sleeps
    /// the `stalls` ((tick, how long) pairs; ticks counted from 1 after
    /// tick 0, dropped ones too) past their deadlines, and freezes the
    /// `after_wake` ones right after it woke, before the loop's read,
    /// asked `now` after tick 0: when it goes on (its wake, and any freeze
    /// after it; after tick 0), and the tick as [`TickGrid::woke`] gives
    /// it (a freeze after the wake is the loop's to see,
    /// [`Clock::before_read`]). What [`StallClock`] and the lock-step
    /// harness's clock both do.
    pub fn stalled_tick(
        &mut self,
        now: Duration,
        (stalls, after_wake): (&[Stall], &[Stall]),
    ) -> (Duration, Tick) {
        let before = self.ticks as u64;
        let (due, dropped) = self.next_deadline(now);
        let at = self.ticks as u64;
        let of_this_tick = |list: &[Stall]| -> Duration {
            (list.iter())
                .filter(|(k, _)| *k > before && *k <= at)
                .map(|(_, s)| *s)
                .sum()
        };
        let woke = now.max(due) + of_this_tick(stalls);
        let tick = self.woke(woke, dropped);
        (woke + of_this_tick(after_wake), tick)
    }
}

/// A host stall: the tick it falls at (counted from 1 after tick 0,
/// dropped ticks too), and how long.
pub type Stall = (u64, Duration);

/// Wall-clock time on a [`TickGrid`] from when the loop started it
/// ([`Clock::start`], else when it was made): the clock sleeps until the
/// next tick is due and reports how late it woke. A tick that could not
/// begin before the next one was due is dropped, not run late back to
/// back, and counted ([`WallClock::missed_deadlines`], [`Tick::dropped`]);
/// so are the ticks a stalled host slept through.
#[derive(Debug, Clone)]
pub struct WallClock {
    start: std::time::Instant,
    grid: TickGrid,
}

impl WallClock {
    /// A clock ticking every `period` s, whose tick 0 is now (the loop
    /// moves it to its start, [`Clock::start`]).
    pub fn new(period: f64) -> Self {
        Self {
            start: std::time::Instant::now(),
            grid: TickGrid::new(Duration::from_secs_f64(period)),
        }
    }

    /// Moves to the next tick, judged `since_start` after tick 0 (what
    /// [`Clock::tick`] does before it sleeps, on the time it reads): its
    /// deadline, after tick 0, and how many ticks it drops
    /// ([`TickGrid::next_deadline`]). It advances the clock as `tick`
    /// does: a loop calls one or the other, not both.
    pub fn next_deadline(&mut self, since_start: Duration) -> (Duration, u32) {
        self.grid.next_deadline(since_start)
    }

    /// The tick [`WallClock::next_deadline`] gave, had it begun `woke`
    /// after tick 0 (what [`Clock::tick`] does after it sleeps):
    /// [`TickGrid::woke`].
    pub fn woke(&mut self, woke: Duration, dropped: u32) -> Tick {
        self.grid.woke(woke, dropped)
    }
}

impl Clock for WallClock {
    fn missed_deadlines(&self) -> u64 {
        self.grid.missed()
    }

    fn period(&self) -> Option<f64> {
        Some(self.grid.period().as_secs_f64())
    }

    fn start(&mut self) {
        self.start = std::time::Instant::now();
        self.grid.restart();
    }

    fn tick(&mut self) -> Tick {
        let (due, dropped) = self.grid.next_deadline(self.start.elapsed());
        let due = self.start + due;
        let now = std::time::Instant::now();
        if now < due {
            std::thread::sleep(due - now);
        }
        self.grid.woke(self.start.elapsed(), dropped)
    }

    fn before_read(&mut self) -> Option<Tick> {
        self.grid.reread(self.start.elapsed())
    }
}

/// Simulated time with host stalls: the loop's work takes no time, but at
/// the ticks given the host sleeps that much past the deadline (a SIGSTOP,
/// a preempted thread), so the tick comes late by the [`TickGrid`]'s rule,
/// as a [`WallClock`]'s would; the loop then advances the simulated plant
/// by the time that really passed, the last command held, as a rig holds
/// it. Deterministic: for tests and benchmarks of what a stall does.
#[derive(Debug, Clone)]
pub struct StallClock {
    grid: TickGrid,
    now: Duration,
    stalls: Vec<(u64, Duration)>,
    /// (tick, how long): the host freezes this much right after that
    /// tick woke, before the loop's read.
    after_wake: Vec<(u64, Duration)>,
}

impl StallClock {
    /// A clock of `period` s with `stalls`: (tick, seconds) pairs, the
    /// host sleeping that long past tick `tick`'s deadline (the first tick
    /// after [`Clock::start`] is 1; dropped ticks count).
    pub fn new(period: f64, stalls: &[(u64, f64)]) -> Self {
        Self {
            grid: TickGrid::new(Duration::from_secs_f64(period)),
            now: Duration::ZERO,
            stalls: stalls
                .iter()
                .map(|&(k, s)| (k, Duration::from_secs_f64(s.max(0.0))))
                .collect(),
            after_wake: Vec::new(),
        }
    }

    /// The host also freezes `secs` right after tick `tick` woke, before
    /// the loop's read (counted as in [`StallClock::new`]): a stall that
    /// lands in the loop's work, which the loop sees when it asks the
    /// clock again ([`Clock::before_read`]).
    pub fn stall_after_wake(mut self, tick: u64, secs: f64) -> Self {
        self.after_wake
            .push((tick, Duration::from_secs_f64(secs.max(0.0))));
        self
    }
}

impl Clock for StallClock {
    fn missed_deadlines(&self) -> u64 {
        self.grid.missed()
    }

    fn start(&mut self) {
        self.now = Duration::ZERO;
        self.grid.restart();
    }

    fn tick(&mut self) -> Tick {
        let stalls = (&self.stalls[..], &self.after_wake[..]);
        let (goes_on, tick) = self.grid.stalled_tick(self.now, stalls);
        self.now = goes_on;
        tick
    }

    fn before_read(&mut self) -> Option<Tick> {
        self.grid.reread(self.now)
    }
}
