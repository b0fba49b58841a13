//! A long study's progress on stderr: indicatif's bar on a terminal, else
//! one line per finished unit (`sweep: 3/61 points done (…)`), which a log
//! file, a CI job or a test that waits for the first unit can read. A
//! command of several sections (`report`) adds one overall count of
//! controller runs with its ETA ([`overall`]).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// The command-wide count of controller runs, while an [`Overall`] lives.
static OVERALL: std::sync::Mutex<Option<Arc<Count>>> = std::sync::Mutex::new(None);

/// A command's runs: how many, how many done, since when, and its bar.
struct Count {
    command: String,
    total: usize,
    done: AtomicUsize,
    start: Instant,
    /// On a terminal: the overall bar, above each section's.
    bars: Option<(indicatif::MultiProgress, indicatif::ProgressBar)>,
}

impl Count {
    /// `report overall: 123/410 runs, 1m02s elapsed, ~3m10s left` (the ETA the
    /// runs so far extrapolate: rapier's runs cost more than the analytic
    /// plant's, so it is an estimate).
    fn line(&self, done: usize) -> String {
        let elapsed = self.start.elapsed().as_secs_f64();
        let left = if done == 0 {
            "?".to_string()
        } else {
            clock(elapsed / done as f64 * self.total.saturating_sub(done) as f64)
        };
        format!(
            "{} overall: {done}/{} runs, {} elapsed, ~{left} left",
            self.command,
            self.total,
            clock(elapsed)
        )
    }
}

/// `95` s as `1m35s`.
fn clock(secs: f64) -> String {
    let s = secs.max(0.0).round() as u64;
    match s / 60 {
        0 => format!("{s}s"),
        m => format!("{m}m{:02}s", s % 60),
    }
}

/// While it lives, every [`Progress`] also counts its runs toward
/// `command`'s `total`, on one overall bar with an ETA (on a terminal) or
/// at the end of each line.
pub struct Overall;

/// A command of `total` controller runs, over all its sections, begins.
pub fn overall(command: &str, total: usize) -> Overall {
    let bars = std::io::stderr().is_terminal().then(|| {
        let multi = indicatif::MultiProgress::new();
        let bar = multi.add(indicatif::ProgressBar::new(total as u64));
        let template = format!(
            "{command} overall {{bar:40}} {{pos}}/{{len}} runs, {{elapsed}} elapsed, ~{{eta}} left"
        );
        if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
            bar.set_style(style);
        }
        (multi, bar)
    });
    if let Ok(mut o) = OVERALL.lock() {
        *o = Some(Arc::new(Count {
            command: command.to_string(),
            total,
            done: AtomicUsize::new(0),
            start: Instant::now(),
            bars,
        }));
    }
    Overall
}

impl Drop for Overall {
    fn drop(&mut self) {
        if let Ok(mut o) = OVERALL.lock() {
            if let Some((_, bar)) = o.take().as_ref().and_then(|c| c.bars.as_ref()) {
                bar.finish_and_clear();
            }
        }
    }
}

/// The section of a longer command the studies begun now belong to
/// (`report`'s six), named on their bars and lines.
static SECTION: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

/// While it lives, every [`Progress`] begun names section `k` of `n`,
/// `name` (`report 3/6, the experiment: study 4/30 subject-trials done`).
pub struct Section;

/// Section `k` of `n` of the command `command` begins (the last one's
/// label is replaced).
pub fn section(command: &str, k: usize, n: usize, name: &str) -> Section {
    if let Ok(mut s) = SECTION.lock() {
        *s = Some(format!("{command} {k}/{n}, {name}"));
    }
    Section
}

impl Drop for Section {
    fn drop(&mut self) {
        if let Ok(mut s) = SECTION.lock() {
            *s = None;
        }
    }
}

/// Counts finished units of a study from any of its threads.
pub struct Progress {
    what: String,
    units: &'static str,
    n: usize,
    runs_each: usize,
    done: AtomicUsize,
    bar: Option<indicatif::ProgressBar>,
    overall: Option<Arc<Count>>,
}

impl Progress {
    /// `n` units called `units` (plural, e.g. "points") of the study
    /// `what` (e.g. "sweep"), each `runs_each` controller runs (what the
    /// command's [`Overall`] counts).
    pub fn new(what: &'static str, units: &'static str, n: usize, runs_each: usize) -> Self {
        let what = match SECTION.lock().ok().and_then(|s| s.clone()) {
            Some(section) => format!("{section}: {what}"),
            None => what.to_string(),
        };
        let overall = OVERALL.lock().ok().and_then(|o| o.clone());
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(n as u64);
            let b = match overall.as_ref().and_then(|c| c.bars.as_ref()) {
                Some((multi, _)) => multi.add(b),
                None => b,
            };
            let template = format!(
                "{what} {{bar:40}} {{pos}}/{{len}} {units}, {{elapsed}} elapsed, ~{{eta}} left"
            );
            if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
                b.set_style(style);
            }
            b
        });
        Self {
            what,
            units,
            n,
            runs_each,
            done: AtomicUsize::new(0),
            bar,
            overall,
        }
    }

    /// One more unit finished; `label` names it on the line a log gets.
    pub fn finished(&self, label: impl FnOnce() -> String) {
        let k = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        let overall = self.overall.as_ref().map(|c| {
            let done = c.done.fetch_add(self.runs_each, Ordering::Relaxed) + self.runs_each;
            if let Some((_, bar)) = &c.bars {
                bar.inc(self.runs_each as u64);
            }
            (c, done)
        });
        match &self.bar {
            Some(b) => b.inc(1),
            None => eprintln!(
                "{}: {k}/{} {} done ({}){}",
                self.what,
                self.n,
                self.units,
                label(),
                overall.map_or(String::new(), |(c, done)| format!("; {}", c.line(done)))
            ),
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
