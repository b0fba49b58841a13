//! `controllers` and `[controller.NAME]`: the controllers' names, and what
//! every controller's parameters are held to ([`ControllerParams`]: their
//! checks, and what `testbed tune` searches). The shipped controllers'
//! own parameters are theirs: `crate::control`.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

/// A controller's name, as `--controller` takes it, `controllers = [...]`
/// lists it, `[controller.NAME]` holds its parameters and `summary.json`
/// reports it: lowercase ASCII letters, digits and `-`, as a controller
/// registry (`control::Registry`) accepts it. Which names exist is the registry's to say, not this type's.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Deserialize, Serialize)]
#[serde(transparent)]
pub struct ControllerName(Cow<'static, str>);

impl ControllerName {
    /// TSC-LADRC, eq. (20).
    pub const TSC_LADRC: ControllerName = ControllerName(Cow::Borrowed("tsc-ladrc"));
    /// Triple-step controller with PID feedback, eq. (28).
    pub const TSC: ControllerName = ControllerName(Cow::Borrowed("tsc"));
    /// Plain joint PID, no model terms.
    pub const PID: ControllerName = ControllerName(Cow::Borrowed("pid"));
    /// TSC-LADRC with an adaptive observer bandwidth (assist-as-needed).
    pub const TSC_LADRC_AAN: ControllerName = ControllerName(Cow::Borrowed("tsc-ladrc-aan"));
    /// TSC model terms, a compliant PD and an adaptive assistance model
    /// (assist-as-needed after Wolbrecht et al. 2008).
    pub const TSC_AAN_RBF: ControllerName = ControllerName(Cow::Borrowed("tsc-aan-rbf"));
    /// Zero torque: the passive leg (for validation runs).
    pub const ZERO: ControllerName = ControllerName(Cow::Borrowed("zero"));

    /// A name, if `name` is one: 1 to 40 characters of `a-z`, `0-9` and
    /// `-`, starting with a letter (it names files: `run-NAME.csv`).
    pub fn new(name: &str) -> Option<Self> {
        Self::valid(name).then(|| Self(Cow::Owned(name.to_string())))
    }

    /// Whether `name` is a valid controller name ([`ControllerName::new`]).
    pub fn valid(name: &str) -> bool {
        name.len() <= 40
            && name.starts_with(|c: char| c.is_ascii_lowercase())
            && name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
    }

    /// CLI / JSON name.
    pub fn name(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for ControllerName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// A controller parameter that is out of its range: its key within
/// `[controller.NAME]` (`omega_o[1]`) and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {message}")]
pub struct BadParam {
    /// The key within the controller's table, `[i]` for a pair's entry.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl BadParam {
    /// `key` is wrong for this reason.
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            message: message.into(),
        }
    }
}

/// A range's lower end: `(lo` or `[lo`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lower {
    /// `(lo, hi]`: the value must be above `lo` (a gain, a bandwidth).
    Open,
    /// `[lo, hi]`: `lo` itself allowed.
    Closed,
}

/// A finite `v` in `[lo, hi]` or `(lo, hi]` (`lower`), in the words every
/// range check of the scenario uses.
pub fn check_range(
    key: &str,
    v: f64,
    (lo, hi): (f64, f64),
    lower: Lower,
    unit: &str,
) -> Result<(), BadParam> {
    let (low_ok, l) = match lower {
        Lower::Open => (v > lo, '('),
        Lower::Closed => (v >= lo, '['),
    };
    if v.is_finite() && low_ok && v <= hi {
        Ok(())
    } else {
        Err(BadParam::new(
            key,
            format!("must be a finite number in {l}{lo}, {hi}] {unit}, got {v}"),
        ))
    }
}

/// [`check_range`] on both entries of a `[hip, knee]` pair.
pub fn check_pair(
    key: &str,
    v: [f64; 2],
    range: (f64, f64),
    lower: Lower,
    unit: &str,
) -> Result<(), BadParam> {
    for (i, x) in v.into_iter().enumerate() {
        check_range(&format!("{key}[{i}]"), x, range, lower, unit)?;
    }
    Ok(())
}

/// The parameter table of a controller, `[controller.NAME]` in a scenario:
/// read with serde (an absent key takes its `Default`), then range-checked.
/// A key the type does not read is refused by the registry whether or not
/// the type denies unknown fields: the table is read, written back and
/// compared, so the type must write every key it reads under the same name
/// (no `#[serde(alias)]`, no `skip_serializing` of a field a file may set).
pub trait ControllerParams:
    Serialize + serde::de::DeserializeOwned + Default + Clone + Send + Sync + 'static
{
    /// The ranges; the default: none.
    fn check(&self) -> Result<(), BadParam> {
        Ok(())
    }

    /// The parameters `testbed tune` may search, with their bounds and
    /// scales; the default: none (the controller cannot be tuned).
    fn tunables() -> Vec<Tunable> {
        Vec::new()
    }
}

/// One number `testbed tune` searches: a key of `[controller.NAME]`, or
/// one entry of a `[hip, knee]` pair, within `[lo, hi]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tunable {
    /// The key in the controller's table.
    pub key: String,
    /// The entry of a `[hip, knee]` pair (0 hip, 1 knee); `None`: a scalar.
    pub joint: Option<usize>,
    /// Lower bound, in the key's unit.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Searched on a log scale (gains spanning decades; then `lo > 0`).
    pub log: bool,
    /// The gain's order as a rate, in 1/sⁿ (0: none): `testbed tune` caps
    /// its upper bound at (1/h)ⁿ, h the sample time: a bandwidth of at
    /// most one radian a sample, ω·h ≤ 1 ([`Tunable::per_sample`]).
    pub rate_order: u8,
}

impl Tunable {
    /// Both entries of the pair `key`, each within `[lo, hi]`.
    pub fn pair(key: &str, lo: f64, hi: f64, log: bool) -> [Self; 2] {
        [0, 1].map(|j| Self {
            key: key.to_string(),
            joint: Some(j),
            lo,
            hi,
            log,
            rate_order: 0,
        })
    }

    /// The same, a rate of order `n` (1/sⁿ): a bandwidth ω (n = 1), a
    /// stiffness ω² (2), an integral gain ω³ (3). Its bound is capped at
    /// ω·h ≤ 1 by the sample time h: past it a discrete loop's
    /// correction a sample exceeds the error it corrects, and the gain
    /// only amplifies the encoder's noise.
    pub fn per_sample(self, n: u8) -> Self {
        Self {
            rate_order: n,
            ..self
        }
    }

    /// The scalar `key`, within `[lo, hi]`.
    pub fn scalar(key: &str, lo: f64, hi: f64, log: bool) -> Self {
        Self {
            key: key.to_string(),
            joint: None,
            lo,
            hi,
            log,
            rate_order: 0,
        }
    }

    /// Its name as `tune.csv` and `--bound` write it: `omega_o[1]`, `lambda`.
    pub fn label(&self) -> String {
        match self.joint {
            Some(j) => format!("{}[{j}]", self.key),
            None => self.key.clone(),
        }
    }
}

/// No parameters: `[controller.zero]`, if given, must be empty.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct NoParams {}

impl ControllerParams for NoParams {}
