//! The search space of one controller: its declared tunables
//! ([`crate::scenario::ControllerParams::tunables`]), bounds as given, and
//! the map between gains and the unit cube CMA-ES searches (log or linear
//! per tunable).

use serde::{Deserialize, Serialize};

use crate::scenario::{ControllerName, Tunable};
use crate::study::param::number;

use crate::error::TuneError;

/// A bound given on the command line: `NAME.KEY=LO:HI`, KEY a tunable's
/// key (both joints of a pair) or its label (`omega_o[1]`: one joint).
#[derive(Debug, Clone, PartialEq)]
pub struct BoundArg {
    /// Controller name.
    pub controller: String,
    /// Key or label.
    pub key: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl std::str::FromStr for BoundArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("{s}: a bound is NAME.KEY=LO:HI, e.g. tsc-ladrc.omega_o=20:150");
        let (lhs, rhs) = s.split_once('=').ok_or_else(bad)?;
        let (controller, key) = lhs.split_once('.').ok_or_else(bad)?;
        let (lo, hi) = rhs.split_once(':').ok_or_else(bad)?;
        let (lo, hi): (f64, f64) = (
            lo.trim().parse().map_err(|_| bad())?,
            hi.trim().parse().map_err(|_| bad())?,
        );
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(format!("{s}: LO < HI, both finite"));
        }
        Ok(Self {
            controller: controller.to_string(),
            key: key.to_string(),
            lo,
            hi,
        })
    }
}

/// One controller's search space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Space {
    /// The controller.
    pub controller: String,
    /// Its tunables, in declaration order, with the bounds in force.
    pub dims: Vec<Dim>,
}

/// One dimension of a [`Space`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dim {
    /// The key in `[controller.NAME]`.
    pub key: String,
    /// The entry of a pair, or `None` for a scalar.
    pub joint: Option<usize>,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Log scale.
    pub log: bool,
}

impl Dim {
    /// `omega_o[1]`, `lambda`.
    pub fn label(&self) -> String {
        match self.joint {
            Some(j) => format!("{}[{j}]", self.key),
            None => self.key.clone(),
        }
    }

    fn to_unit(&self, v: f64) -> f64 {
        if self.log {
            (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }

    fn of_unit(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if self.log {
            (self.lo.ln() + u * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + u * (self.hi - self.lo)
        }
    }
}

/// A tunable's sample-time cap: (1/h)ⁿ for a rate of order n, none for
/// other gains.
fn cap(t: &Tunable, h: f64) -> f64 {
    match t.rate_order {
        0 => f64::INFINITY,
        n => h.powi(-i32::from(n)),
    }
}

impl Space {
    /// The space of `name` from its declared `tunables`, each rate's upper
    /// bound capped by the sample time `h` (ω·h ≤ 1,
    /// [`Tunable::per_sample`]), with the `bounds` that name it put in
    /// force. A controller without tunables, a bound on a key it does not
    /// declare, or one past the sample time's cap, is refused.
    pub fn new(
        name: &ControllerName,
        tunables: &[Tunable],
        bounds: &[BoundArg],
        h: f64,
    ) -> Result<Self, TuneError> {
        if tunables.is_empty() {
            return Err(TuneError::Input {
                field: format!("--controller {name}"),
                message: "declares no tunables (ControllerParams::tunables): nothing to tune"
                    .into(),
            });
        }
        let mut dims: Vec<Dim> = tunables
            .iter()
            .map(|t| Dim {
                key: t.key.clone(),
                joint: t.joint,
                lo: t.lo,
                hi: t.hi.min(cap(t, h)),
                log: t.log,
            })
            .collect();
        if let Some((t, d)) = tunables.iter().zip(&dims).find(|(_, d)| d.lo >= d.hi) {
            return Err(TuneError::Input {
                field: format!("--controller {name}"),
                message: format!(
                    "{}'s declared bounds {} to {} leave nothing under its sample-time cap {} (ω·h ≤ 1 at h = {h} s)",
                    d.label(),
                    t.lo,
                    t.hi,
                    cap(t, h)
                ),
            });
        }
        for b in bounds.iter().filter(|b| b.controller == name.name()) {
            let field = format!("--bound {}.{}", b.controller, b.key);
            let mut hit = false;
            for (d, t) in dims
                .iter_mut()
                .zip(tunables)
                .filter(|(d, _)| d.key == b.key || d.label() == b.key)
            {
                if d.log && b.lo <= 0.0 {
                    return Err(TuneError::Input {
                        field,
                        message: format!("{} is searched on a log scale: LO > 0", d.label()),
                    });
                }
                let most = cap(t, h);
                if b.hi > most {
                    return Err(TuneError::Input {
                        field,
                        message: format!(
                            "{} up to {}: past its sample-time cap {most} (a rate of 1/s^n with ω·h ≤ 1 at h = {h} s; docs/tuning.md)",
                            d.label(),
                            b.hi
                        ),
                    });
                }
                d.lo = b.lo;
                d.hi = b.hi;
                hit = true;
            }
            if !hit {
                return Err(TuneError::Input {
                    field,
                    message: format!(
                        "{name} has no tunable `{}`; its tunables: {}",
                        b.key,
                        dims.iter().map(Dim::label).collect::<Vec<_>>().join(", ")
                    ),
                });
            }
        }
        Ok(Self {
            controller: name.name().to_string(),
            dims,
        })
    }

    /// The dimension n.
    pub fn len(&self) -> usize {
        self.dims.len()
    }

    /// No dimension (never, for a built space).
    pub fn is_empty(&self) -> bool {
        self.dims.is_empty()
    }

    /// The gains of the (resolved, complete) table `table`, each checked
    /// to lie within its bounds: a search must start from a point it may
    /// return to.
    pub fn current(&self, table: &toml::Table) -> Result<Vec<f64>, TuneError> {
        self.dims
            .iter()
            .map(|d| {
                let field = format!("controller.{}.{}", self.controller, d.label());
                let v = match (table.get(&d.key), d.joint) {
                    (Some(toml::Value::Array(a)), Some(j)) => a.get(j).and_then(number),
                    (Some(v), None) => number(v),
                    _ => None,
                };
                let v = v.ok_or_else(|| TuneError::Input {
                    field: field.clone(),
                    message: "not a number in the resolved table".into(),
                })?;
                if !(d.lo..=d.hi).contains(&v) {
                    return Err(TuneError::Input {
                        field,
                        message: format!(
                            "the scenario's value {v} lies outside the search bounds [{}, {}]: widen them (--bound {}.{}=LO:HI) or start from gains within",
                            d.lo, d.hi, self.controller, d.key
                        ),
                    });
                }
                Ok(v)
            })
            .collect()
    }

    /// Gains → unit cube.
    pub fn unit_of_gains(&self, v: &[f64]) -> Vec<f64> {
        self.dims
            .iter()
            .zip(v)
            .map(|(d, x)| d.to_unit(*x))
            .collect()
    }

    /// Unit cube → gains (clamped into the bounds).
    pub fn gains_of_unit(&self, u: &[f64]) -> Vec<f64> {
        self.dims
            .iter()
            .zip(u)
            .map(|(d, x)| d.of_unit(*x))
            .collect()
    }

    /// `table` with the gains `v` written in.
    pub fn apply(&self, table: &toml::Table, v: &[f64]) -> toml::Table {
        let mut t = table.clone();
        for (d, x) in self.dims.iter().zip(v) {
            match d.joint {
                Some(j) => {
                    let mut pair = match t.get(&d.key) {
                        Some(toml::Value::Array(a)) => a.clone(),
                        _ => vec![toml::Value::Float(*x); 2],
                    };
                    if let Some(slot) = pair.get_mut(j) {
                        *slot = toml::Value::Float(*x);
                    }
                    t.insert(d.key.clone(), toml::Value::Array(pair));
                }
                None => {
                    t.insert(d.key.clone(), toml::Value::Float(*x));
                }
            }
        }
        t
    }

    /// `omega_o[0]=36;omega_o[1]=36;…`: the gains `v` as `tune.csv` writes them.
    pub fn describe(&self, v: &[f64]) -> String {
        self.dims
            .iter()
            .zip(v)
            .map(|(d, x)| format!("{}={}", d.label(), x))
            .collect::<Vec<_>>()
            .join(";")
    }
}
