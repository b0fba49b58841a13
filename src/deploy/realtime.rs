//! Real-time set-up of the control loop's thread (SCHED_FIFO, locked
//! memory) and the loop's timing statistics.

use std::fmt;

use serde::Serialize;

use crate::rig::link::Percentiles;

/// What the process asked the kernel for, and what it got.
#[derive(Debug, Clone, Serialize)]
pub struct RealtimeReport {
    /// `granted (priority 50)`, `refused: ...` or `not asked`.
    pub sched_fifo: String,
    /// `granted`, `refused: ...` or `not asked`.
    pub mlock: String,
}

/// Holds the real-time settings of the calling thread; dropping it puts
/// the thread back to SCHED_OTHER and unlocks memory, so what runs after
/// the loop (writing outputs) is an ordinary process again.
#[derive(Debug)]
pub struct RealtimeGuard {
    fifo: bool,
    locked: bool,
    /// What was asked and got.
    pub report: RealtimeReport,
}

fn os_error() -> String {
    let e = std::io::Error::last_os_error();
    format!("refused: {e}")
}

/// Asks for SCHED_FIFO at `priority` (0: do not ask) for the calling
/// thread and, with `lock_memory`, `mlockall(MCL_CURRENT | MCL_FUTURE)`.
/// Refusals are reported, not errors: the loop runs either way, and the
/// run's output says which it got.
pub fn enter(priority: i32, lock_memory: bool) -> RealtimeGuard {
    let (fifo, sched_fifo) = if priority > 0 {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: plain syscall on the calling thread with a valid param.
        let rc =
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if rc == 0 {
            (true, format!("granted (priority {priority})"))
        } else {
            let e = std::io::Error::from_raw_os_error(rc);
            (false, format!("refused: {e}"))
        }
    } else {
        (false, "not asked".to_string())
    };
    let (locked, mlock) = if lock_memory {
        // SAFETY: no pointers; affects this process's pages only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            (true, "granted".to_string())
        } else {
            (false, os_error())
        }
    } else {
        (false, "not asked".to_string())
    };
    RealtimeGuard {
        fifo,
        locked,
        report: RealtimeReport { sched_fifo, mlock },
    }
}

impl Drop for RealtimeGuard {
    fn drop(&mut self) {
        if self.fifo {
            let param = libc::sched_param { sched_priority: 0 };
            // SAFETY: as in `enter`.
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_OTHER, &param) };
        }
        if self.locked {
            // SAFETY: no arguments.
            unsafe { libc::munlockall() };
        }
    }
}

/// The loop's timing, as in `summary.json`'s `rig.timing`.
#[derive(Debug, Clone, Serialize)]
pub struct TimingStats {
    /// Nominal period, s.
    pub period: f64,
    /// Ticks the loop ran.
    pub ticks: usize,
    /// How late each tick began after its deadline, µs.
    pub lateness_us: Percentiles,
    /// |actual period − nominal period| between consecutive ticks, µs.
    pub jitter_us: Percentiles,
    /// Ticks that began more than 10 % of a period late (a report's
    /// threshold, kept from before; the loop puts a sample on its true
    /// time from [`crate::runtime::ON_GRID`], 2 %, on).
    pub late_ticks: usize,
    /// Ticks dropped because the loop could not start them before the
    /// next was due.
    pub missed_deadlines: u64,
}

impl TimingStats {
    /// From the loop's per-tick lateness (s) and its clock's missed
    /// deadlines.
    pub fn of(period: f64, lateness: &[f64], missed_deadlines: u64) -> Self {
        let mut late: Vec<f64> = lateness.iter().map(|l| l * 1e6).collect();
        let mut jitter: Vec<f64> = lateness
            .windows(2)
            .map(|w| (w[1] - w[0]).abs() * 1e6)
            .collect();
        let late_ticks = lateness.iter().filter(|&&l| l > 0.1 * period).count();
        Self {
            period,
            ticks: lateness.len() + 1,
            lateness_us: Percentiles::of(&mut late),
            jitter_us: Percentiles::of(&mut jitter),
            late_ticks,
            missed_deadlines,
        }
    }
}

impl fmt::Display for TimingStats {
    /// The line `testbed deploy` prints after `timing: `.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (l, j) = (&self.lateness_us, &self.jitter_us);
        write!(
            f,
            "{} ticks at {} s; lateness median {:.0} us, p99 {:.0} us, max {:.0} us; period jitter median {:.0} us, p99 {:.0} us, max {:.0} us; {} late ticks (> 10 % of h), {} missed deadlines",
            self.ticks, self.period, l.median, l.p99, l.max, j.median, j.p99, j.max,
            self.late_ticks, self.missed_deadlines
        )
    }
}

impl fmt::Display for RealtimeReport {
    /// `SCHED_FIFO ...; mlock ...`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "SCHED_FIFO {}; mlock {}", self.sched_fifo, self.mlock)
    }
}
