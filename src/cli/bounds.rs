//! The command line's numbers, each bounded to what a person would ask
//! for. clap checks a flag's value against its bound while it parses, so a
//! value out of bounds is refused (exit 2, the flag and the bound named)
//! before anything is read, allocated or run.

/// A real number in `(lo, hi]` when `open` (a count of seconds, a rate, a
/// fraction), else `[lo, hi]`; `unit` follows the bound in the message.
#[derive(Clone, Copy)]
pub struct Real {
    lo: f64,
    hi: f64,
    open: bool,
    unit: &'static str,
}

/// A number in `(lo, hi]`.
pub const fn above(lo: f64, hi: f64, unit: &'static str) -> Real {
    Real {
        lo,
        hi,
        open: true,
        unit,
    }
}

/// A number in `[lo, hi]`.
pub const fn within(lo: f64, hi: f64, unit: &'static str) -> Real {
    Real {
        lo,
        hi,
        open: false,
        unit,
    }
}

impl Real {
    fn describe(&self) -> String {
        let (l, unit) = (if self.open { '(' } else { '[' }, self.unit);
        let space = if unit.is_empty() { "" } else { " " };
        format!("{l}{}, {}]{space}{unit}", self.lo, self.hi)
    }

    /// Whether `x` is inside the bound.
    pub fn contains(&self, x: f64) -> bool {
        x.is_finite() && x <= self.hi && if self.open { x > self.lo } else { x >= self.lo }
    }

    /// Parses `s` and checks the bound: clap's value parser.
    pub fn parse(&self, s: &str) -> Result<f64, String> {
        let x: f64 = s.trim().parse().map_err(|_| {
            let hint = if s.trim().contains(char::is_whitespace) {
                " (several values: comma-separated, no spaces)"
            } else {
                ""
            };
            format!("not a number{hint}; must be in {}", self.describe())
        })?;
        if self.contains(x) {
            Ok(x)
        } else {
            Err(format!("must be in {}", self.describe()))
        }
    }
}

/// clap's value parser for a bound: its `parse`, errors as clap's.
macro_rules! value_parser {
    ($bound:ty, $value:ty) => {
        impl clap::builder::TypedValueParser for $bound {
            type Value = $value;

            fn parse_ref(
                &self,
                cmd: &clap::Command,
                arg: Option<&clap::Arg>,
                value: &std::ffi::OsStr,
            ) -> Result<$value, clap::Error> {
                let s = value.to_string_lossy();
                self.parse(&s).map_err(|why| invalid(cmd, arg, &s, &why))
            }
        }
    };
}

value_parser!(Real, f64);
value_parser!(Count, usize);

/// A whole number in `[lo, hi]` (a count of points, harmonics, iterations,
/// subjects, trials, jobs).
#[derive(Clone, Copy)]
pub struct Count {
    lo: usize,
    hi: usize,
}

/// A count in `[lo, hi]`.
pub const fn count(lo: usize, hi: usize) -> Count {
    Count { lo, hi }
}

impl Count {
    /// Parses `s` and checks the bound.
    pub fn parse(&self, s: &str) -> Result<usize, String> {
        let (lo, hi) = (self.lo, self.hi);
        match s.trim().parse::<usize>() {
            Ok(n) if (lo..=hi).contains(&n) => Ok(n),
            _ => Err(format!("must be a whole number in [{lo}, {hi}]")),
        }
    }
}

/// clap's "invalid value" error for `arg`, with `why`.
fn invalid(cmd: &clap::Command, arg: Option<&clap::Arg>, value: &str, why: &str) -> clap::Error {
    let name = arg
        .and_then(|a| a.get_long())
        .map(|l| format!("--{l}"))
        .unwrap_or_else(|| "a value".into());
    clap::Error::raw(
        clap::error::ErrorKind::ValueValidation,
        format!("invalid value '{value}' for {name}: {why}\n"),
    )
    .with_cmd(cmd)
}

/// `--jobs`: threads, 1 to 1024.
pub const JOBS: Count = count(1, 1024);
