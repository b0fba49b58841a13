//! A long study's progress on stderr: indicatif's bar on a terminal, else
//! one line per finished unit (`sweep: 3/61 points done (…)`), which a log
//! file, a CI job or a test that waits for the first unit can read.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};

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
    done: AtomicUsize,
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    /// `n` units called `units` (plural, e.g. "points") of the study
    /// `what` (e.g. "sweep").
    pub fn new(what: &'static str, units: &'static str, n: usize) -> Self {
        let what = match SECTION.lock().ok().and_then(|s| s.clone()) {
            Some(section) => format!("{section}: {what}"),
            None => what.to_string(),
        };
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(n as u64);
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
            done: AtomicUsize::new(0),
            bar,
        }
    }

    /// One more unit finished; `label` names it on the line a log gets.
    pub fn finished(&self, label: impl FnOnce() -> String) {
        let k = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        match &self.bar {
            Some(b) => b.inc(1),
            None => eprintln!(
                "{}: {k}/{} {} done ({})",
                self.what,
                self.n,
                self.units,
                label()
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
