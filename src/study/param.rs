//! `--param KEY=SPEC`: a scenario key by its dotted TOML path and the values
//! a sweep gives it, and setting them on a scenario.

use crate::scenario::{Scenario, ScenarioError};

/// One swept key and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// Dotted TOML path, e.g. `controller.tsc-ladrc.omega_o`; `key[i]` sets one entry
    /// of a `[hip, knee]` pair, a bare pair key sets both.
    pub key: String,
    /// The values, in order.
    pub values: Vec<toml::Value>,
}

/// Why a `--param` cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("--param {spec}: {why}")]
pub struct ParamError {
    /// As given.
    pub spec: String,
    /// What is wrong.
    pub why: String,
}

fn scalar(text: &str) -> toml::Value {
    let t = text.trim();
    if let Ok(i) = t.parse::<i64>() {
        toml::Value::Integer(i)
    } else if let Ok(x) = t.parse::<f64>() {
        toml::Value::Float(x)
    } else if let Ok(b) = t.parse::<bool>() {
        toml::Value::Boolean(b)
    } else {
        toml::Value::String(t.to_string())
    }
}

/// A value as a sweep's CSV and plots write it.
pub fn show(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A value as a number, if it is one.
pub fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(x) => Some(*x),
        _ => None,
    }
}

impl std::str::FromStr for Param {
    type Err = ParamError;

    /// `KEY=START:STOP:STEP` (inclusive of STOP when a step lands on it) or
    /// `KEY=A,B,C`.
    fn from_str(spec: &str) -> Result<Self, ParamError> {
        let err = |why: &str| ParamError {
            spec: spec.to_string(),
            why: why.to_string(),
        };
        let (key, values) = spec
            .split_once('=')
            .ok_or_else(|| err("expected KEY=START:STOP:STEP or KEY=A,B,C"))?;
        let key = key.trim();
        let valid = |k: &str| {
            !k.is_empty()
                && k.split('.').all(|part| {
                    let name = part.split('[').next().unwrap_or("");
                    !name.is_empty()
                        && name
                            .chars()
                            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
                })
        };
        if !valid(key) {
            return Err(err(
                "the key must be a dotted scenario path such as controller.tsc-ladrc.omega_o",
            ));
        }
        let values: Vec<toml::Value> = if values.contains(':') {
            let parts: Vec<&str> = values.split(':').collect();
            if parts.len() != 3 {
                return Err(err("a range is START:STOP:STEP"));
            }
            let nums: Vec<f64> = parts
                .iter()
                .map(|p| p.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| err("a range's START, STOP and STEP must be numbers"))?;
            let (a, b, step) = (nums[0], nums[1], nums[2]);
            if !nums.iter().all(|x| x.is_finite()) {
                return Err(err("a range's bounds and step must be finite"));
            }
            if step <= 0.0 || b < a {
                return Err(err("a range needs STEP > 0 and STOP >= START"));
            }
            let n = ((b - a) / step + 1e-9).floor() as usize + 1;
            if n > 100_000 {
                return Err(err("more than 100000 values"));
            }
            let ints = parts.iter().all(|p| p.trim().parse::<i64>().is_ok());
            (0..n)
                .map(|i| {
                    if ints {
                        toml::Value::Integer(a as i64 + i as i64 * step as i64)
                    } else {
                        // Rounded to 12 significant digits, so 0.1 steps
                        // read as written.
                        let x = a + i as f64 * step;
                        let x: f64 = format!("{x:.12e}").parse().unwrap_or(x);
                        toml::Value::Float(x)
                    }
                })
                .collect()
        } else {
            values.split(',').map(scalar).collect()
        };
        if values.is_empty()
            || values
                .iter()
                .any(|v| matches!(v, toml::Value::String(s) if s.is_empty()))
        {
            return Err(err("an empty value"));
        }
        Ok(Param {
            key: key.to_string(),
            values,
        })
    }
}

fn set(table: &mut toml::Table, path: &[&str], value: &toml::Value) -> Result<(), String> {
    let (head, rest) = path.split_first().ok_or("empty key")?;
    let (name, index) = match head.split_once('[') {
        Some((n, i)) => {
            let i: usize = i
                .trim_end_matches(']')
                .parse()
                .map_err(|_| format!("bad index in {head}"))?;
            (n, Some(i))
        }
        None => (*head, None),
    };
    if rest.is_empty() {
        let slot = table.entry(name.to_string());
        let current = match slot {
            toml::map::Entry::Occupied(o) => o.into_mut(),
            toml::map::Entry::Vacant(v) => {
                v.insert(value.clone());
                return Ok(());
            }
        };
        match (current, index) {
            (toml::Value::Array(a), Some(i)) => {
                let len = a.len();
                *a.get_mut(i)
                    .ok_or_else(|| format!("{name} has {len} entries, no [{i}]"))? = value.clone();
            }
            (toml::Value::Array(a), None) if !value.is_array() => {
                // A scalar for a [hip, knee] pair sets both.
                for x in a.iter_mut() {
                    *x = value.clone();
                }
            }
            (_, Some(i)) => return Err(format!("{name} is not an array; [{i}] cannot be set")),
            (slot, None) => *slot = value.clone(),
        }
        return Ok(());
    }
    if index.is_some() {
        return Err(format!("{head}: an index only on the last part of the key"));
    }
    let sub = table
        .entry(name.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    match sub {
        toml::Value::Table(t) => set(t, rest, value),
        _ => Err(format!("{name} is not a table")),
    }
}

/// `sc` with each `(key, value)` set, validated as a scenario file is, its
/// controllers' tables by the process's registry (a bad key or value is a
/// [`ScenarioError`] naming it). `label` names the
/// point in errors.
pub fn apply(
    sc: &Scenario,
    settings: &[(&str, &toml::Value)],
    label: &str,
) -> Result<Scenario, ScenarioError> {
    let source = format!("{} with {label}", sc.source_name);
    let bad = |field: &str, message: String| ScenarioError {
        source_name: source.clone(),
        line: None,
        field: Some(field.to_string()),
        message,
    };
    let mut table = match toml::Value::try_from(sc) {
        Ok(toml::Value::Table(t)) => t,
        _ => return Err(bad("", "the scenario does not serialize".into())),
    };
    for (key, value) in settings {
        let path: Vec<&str> = key.split('.').collect();
        set(&mut table, &path, value).map_err(|m| bad(key, m))?;
    }
    let text = toml::to_string(&table).map_err(|e| bad("", e.to_string()))?;
    // The text is the scenario written back, not the user's file: its line
    // numbers would mislead, the dotted key does not.
    let mut out =
        Scenario::from_toml(&text, &source, sc.base_dir.clone(), &sc.name).map_err(|mut e| {
            e.line = None;
            e
        })?;
    out.source_name = source;
    // Later errors have no line either: the text is the written-back one.
    out.source_text = Default::default();
    crate::control::Registry::current().resolve(&mut out)?;
    Ok(out)
}
