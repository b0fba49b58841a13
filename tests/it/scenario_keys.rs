//! docs/scenarios.md's tables of scenario keys against the code: every
//! row's key is read by the scenario parser, its documented default is the
//! one an omitted key takes, its documented range is the one the checks
//! enforce (a value just outside each end refused naming the key, the end
//! or a value just inside accepted), and every key the code serializes has
//! a row.

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicUsize, Ordering};

use exo_testbed::control::Registry;
use exo_testbed::deploy::check_deployable;
use exo_testbed::scenario::Scenario;
use toml::{Table, Value};

use crate::common;

/// What a key needs written beside it to be read at all (a table that
/// needs some of its keys, an optional section), by key prefix: for the
/// default and the range checks alike. A key set by a row overrides these.
const NEEDS: &[(&str, &str)] = &[
    ("human.", "[human]"),
    ("patient.", "[patient]"),
    (
        "safety.interaction_limit",
        "[safety]\ninteraction_limit = [20.0, 20.0]",
    ),
    (
        "safety.torque_rate",
        "[safety]\ntorque_rate = [3000.0, 3000.0]",
    ),
    (
        "patient.spasm.",
        "[patient.spasm]\nat = 1.0\nduration = 0.5\ntorque = [0.0, 0.0]",
    ),
    ("initial_state.", "[initial_state]\ntheta = [0.0, 0.0]"),
    (
        "disturbance.interaction.",
        "[disturbance.interaction]\namplitude = [2.0, 2.0]\nfrequency_hz = 0.1",
    ),
    (
        "rig.current.",
        "[rig.current]\ntorque_constant = [0.07, 0.07]\ngear_ratio = [100.0, 100.0]",
    ),
];

/// What the range checks add, by key prefix, where a range holds only in
/// combination with other keys; `{v}` is the value probed.
const PROBE: &[(&str, &str)] = &[
    // physics_dt must divide the sample time: the sample time's step.
    ("time.sample_time", "[plant]\nphysics_dt = {v}"),
    // mean − 3 sd > 0 at the lower end of the mean's range.
    ("cohort.mass_kg", "[cohort]\nmass_kg = [59.33, 0.0]"),
    ("cohort.height_m", "[cohort]\nheight_m = [1.69, 0.0]"),
    // ωo must lie in [omega_min, omega_max]: the other bound out of the way.
    (
        "controller.tsc-ladrc-aan.omega_max",
        "[controller.tsc-ladrc-aan]\nomega_o = [20.0, 20.0]",
    ),
    (
        "controller.tsc-ladrc-aan.omega_min",
        "[controller.tsc-ladrc-aan]\nomega_o = [1e4, 1e4]\nomega_max = [1e4, 1e4]",
    ),
    // A capacity caps the muscles' excitation: it needs them.
    ("patient.effort.capacity", "[patient]\nmodel = \"muscles\""),
    // A drive train's ranges are checked for a motor only.
    (
        "actuator.<joint>.",
        "[actuator.<joint>]\nkind = \"motor\"\nmotor = \"ec90-flat-90w-24v\"\ngear = \"planetary-91\"",
    ),
];

/// What the deploy range checks add, by key prefix.
const DEPLOY_PROBE: &[(&str, &str)] = &[
    // At h = 0.1 s a deploy's ramps need 100 samples: 10 s.
    (
        "time.sample_time",
        "[safety]\nsoft_start = 10.0\nsoft_stop = 10.0",
    ),
];

/// `[mean, sd]` pairs: the documented range is the mean's, entry 0.
const FIRST_ENTRY_ONLY: &[&str] = &["cohort.mass_kg", "cohort.height_m"];

/// Documented bounds this test does not probe, and why.
const EXEMPT: &[(&str, &str)] = &[
    (
        "safety.soft_start",
        "deploy: 50 samples of ramp per half, rounded to whole samples: a bound in samples of time.sample_time, not in seconds",
    ),
    ("safety.soft_stop", "deploy: as safety.soft_start"),
];

/// Every key the code has, set: each optional section and each key whose
/// default is absent (not serialized), so that the walk of this scenario
/// and the default's finds every key.
const FULL: &str = r#"
[time]
duration = 5.0
[reference]
file = "gait.mot"
[plant]
armature = [0.1, 0.1]
[model]
params = "identified.toml"
[initial_state]
theta = [0.1, -0.2]
[human]
[patient]
[patient.spasm]
at = 1.0
duration = 0.5
torque = [0.0, 10.0]
[safety]
interaction_limit = [20.0, 20.0]
torque_rate = [3000.0, 3000.0]
[rig]
deck_height = 0.02
key_file = "rig.key"
[rig.current]
torque_constant = [0.07, 0.07]
gear_ratio = [100.0, 100.0]
[actuator.hip]
kind = "motor"
motor = "ec90-flat-90w-24v"
gear = "planetary-91"
torque_constant = 0.07
resistance = 0.3
inductance = 3e-4
rotor_inertia = 3e-4
gear_ratio = 91.0
efficiency = 0.7
gear_coulomb = 0.1
gear_viscous = 0.1
current_limit = 15.0
supply_voltage = 24.0
[actuator.knee]
kind = "motor"
motor = "ec90-flat-90w-24v"
gear = "planetary-91"
torque_constant = 0.07
resistance = 0.3
inductance = 3e-4
rotor_inertia = 3e-4
gear_ratio = 91.0
efficiency = 0.7
gear_coulomb = 0.1
gear_viscous = 0.1
current_limit = 15.0
supply_voltage = 24.0
"#;

/// The default scenario's name: `from_toml`'s `default_name`.
const STEM: &str = "test";

/// One row of a table.
#[derive(Debug)]
struct Row {
    key: String,
    default: String,
    allowed: String,
}

/// A cell's inline code spans.
fn spans(cell: &str) -> Vec<&str> {
    cell.split('`').skip(1).step_by(2).collect()
}

/// The rows of every table under "## Sections and keys".
fn rows() -> Vec<Row> {
    let text = std::fs::read_to_string(common::repo("docs/scenarios.md")).unwrap();
    let section = text
        .split("\n## Sections and keys\n")
        .nth(1)
        .expect("docs/scenarios.md has ## Sections and keys");
    let section = section.split("\n## ").next().unwrap();
    let mut rows = vec![];
    for line in section.lines().filter(|l| l.starts_with('|')) {
        let cells: Vec<&str> = line
            .trim()
            .trim_matches('|')
            .split('|')
            .map(str::trim)
            .collect();
        if cells[0] == "key" {
            assert_eq!(cells, ["key", "unit", "default", "allowed", "meaning"]);
            continue;
        }
        if cells[0].starts_with("---") {
            continue;
        }
        assert_eq!(cells.len(), 5, "a row of five cells: {line}");
        let key = spans(cells[0]);
        assert!(
            key.len() == 1 && cells[0] == format!("`{}`", key[0]),
            "the key cell is one code span: {line}"
        );
        rows.push(Row {
            key: key[0].to_string(),
            default: cells[2].to_string(),
            allowed: cells[3].to_string(),
        });
    }
    rows
}

/// A documented default.
#[derive(Debug)]
enum Documented {
    Literal(Value),
    Absent,
    FileStem,
}

/// A TOML value written as it is in a scenario.
fn literal(s: &str) -> Value {
    let t: Table = format!("x = {s}")
        .parse()
        .unwrap_or_else(|e| panic!("`{s}` is not a TOML value: {e}"));
    t["x"].clone()
}

fn parse_default(row: &Row) -> Documented {
    let cell = row.default.as_str();
    if cell.starts_with("absent") {
        return Documented::Absent;
    }
    if cell == "the file's stem" {
        assert_eq!(row.key, "name", "only `name` defaults to the file's stem");
        return Documented::FileStem;
    }
    let s = spans(cell);
    assert!(
        s.len() == 1 && cell == format!("`{}`", s[0]),
        "{}: the default is one TOML value in a code span, or absent: {cell}",
        row.key
    );
    Documented::Literal(literal(s[0]))
}

/// A documented range.
#[derive(Debug, Clone)]
enum Allowed {
    /// Text: a string, a path.
    Free,
    Bools(Vec<bool>),
    Strings(Vec<String>),
    Numbers(Vec<f64>),
    Interval {
        lo: f64,
        lo_closed: bool,
        hi: f64,
        hi_closed: bool,
    },
    Whole(i64, i64),
    AtLeast(i64),
    Finite,
    /// `of / n`, n a whole number in the range.
    Divides(String, i64, i64),
}

fn number(s: &str) -> Option<f64> {
    match s.trim() {
        "π" => Some(std::f64::consts::PI),
        "-π" => Some(-std::f64::consts::PI),
        t => t.parse().ok(),
    }
}

fn whole(s: &str) -> (i64, i64) {
    let (a, b) = s.split_once(" to ").unwrap();
    (a.trim().parse().unwrap(), b.trim().parse().unwrap())
}

fn unreadable<T>(key: &str, cell: &str) -> T {
    panic!("{key}: an allowed cell this test cannot read: {cell}")
}

/// The range of an `allowed` cell (its part before or after `deploy:`),
/// from its first code span; text that does not begin with one is free.
fn parse_allowed(key: &str, cell: &str) -> Allowed {
    if !cell.trim_start().starts_with('`') {
        return Allowed::Free;
    }
    let s = spans(cell);
    let first = s[0].trim();
    if first.starts_with('"') {
        let vals = s.iter().filter(|v| v.starts_with('"'));
        return Allowed::Strings(vals.map(|v| v.trim_matches('"').to_string()).collect());
    }
    if first == "true" || first == "false" {
        let vals = s.iter().filter_map(|v| v.parse::<bool>().ok());
        return Allowed::Bools(vals.collect());
    }
    if first == "finite" {
        return Allowed::Finite;
    }
    if let Some(of) = first.strip_suffix(" / n") {
        let (a, b) = whole(s.get(1).unwrap_or_else(|| unreadable(key, cell)));
        return Allowed::Divides(of.to_string(), a, b);
    }
    if first.contains(" to ") {
        let (a, b) = whole(first);
        return Allowed::Whole(a, b);
    }
    if let Some(lo) = first.strip_prefix('≥') {
        return Allowed::AtLeast(lo.trim().parse().unwrap_or_else(|_| unreadable(key, cell)));
    }
    if (first.starts_with('[') || first.starts_with('('))
        && (first.ends_with(']') || first.ends_with(')'))
    {
        let inner = &first[1..first.len() - 1];
        let (a, b) = inner
            .split_once(',')
            .unwrap_or_else(|| unreadable(key, cell));
        return Allowed::Interval {
            lo: number(a).unwrap_or_else(|| unreadable(key, cell)),
            lo_closed: first.starts_with('['),
            hi: number(b).unwrap_or_else(|| unreadable(key, cell)),
            hi_closed: first.ends_with(']'),
        };
    }
    if number(first).is_some() {
        return Allowed::Numbers(s.iter().filter_map(|v| number(v)).collect());
    }
    unreadable(key, cell)
}

/// `(prefix, text)` entries of `table` whose prefix starts `key`, with
/// `<joint>` as in `key`.
fn contexts(table: &[(&str, &str)], pattern: &str, joint: Option<&str>) -> Vec<String> {
    table
        .iter()
        .filter(|(p, _)| pattern.starts_with(p))
        .map(|(_, t)| t.replace("<joint>", joint.unwrap_or("<joint>")))
        .collect()
}

fn merge(dst: &mut Table, src: Table) {
    for (k, v) in src {
        match (dst.get_mut(&k), v) {
            (Some(Value::Table(d)), Value::Table(s)) => merge(d, s),
            (_, v) => {
                dst.insert(k, v);
            }
        }
    }
}

fn set(t: &mut Table, key: &str, v: Value) {
    let (path, last) = key.rsplit_once('.').map_or(("", key), |(p, l)| (p, l));
    let mut t = t;
    for part in path.split('.').filter(|p| !p.is_empty()) {
        t = t
            .entry(part)
            .or_insert_with(|| Value::Table(Table::new()))
            .as_table_mut()
            .unwrap();
    }
    t.insert(last.to_string(), v);
}

fn get<'a>(v: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(v, |v, k| v.get(k))
}

/// A scenario's text: the contexts merged, then `key = value`.
fn text(contexts: &[String], key: &str, value: Option<&Value>) -> String {
    let mut t = Table::new();
    for c in contexts {
        // A line of the probed value: left out without one.
        let c = match value {
            Some(v) => c.replace("{v}", &v.to_string()),
            None => c
                .lines()
                .filter(|l| !l.contains("{v}"))
                .collect::<Vec<_>>()
                .join("\n"),
        };
        merge(&mut t, c.parse().unwrap_or_else(|e| panic!("{c}: {e}")));
    }
    if let Some(v) = value {
        set(&mut t, key, v.clone());
    }
    toml::to_string(&t).unwrap()
}

/// A scenario as the commands read it: parsed, then its controllers
/// resolved by the shipped registry (which writes every controller's table
/// in full, so that their keys are the code's too).
fn parse(text: &str) -> Result<Scenario, String> {
    let mut sc = Scenario::from_toml(text, "test", None, STEM).map_err(|e| e.to_string())?;
    Registry::shipped()
        .resolve(&mut sc)
        .map_err(|e| e.to_string())?;
    Ok(sc)
}

fn serialized(sc: &Scenario) -> Value {
    Value::try_from(sc).unwrap()
}

fn num(v: &Value) -> Option<f64> {
    match v {
        Value::Integer(i) => Some(*i as f64),
        Value::Float(f) => Some(*f),
        _ => None,
    }
}

/// Numbers within 1e-12 relative, strings and booleans exactly, arrays
/// entry by entry.
fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same(p, q))
        }
        _ => match (num(a), num(b)) {
            (Some(x), Some(y)) => x == y || (x - y).abs() <= 1e-12 * x.abs().max(y.abs()),
            _ => a == b,
        },
    }
}

/// The dotted paths of a serialized scenario's values (an array is one).
fn walk(v: &Value, path: &str, out: &mut BTreeSet<String>) {
    match v {
        Value::Table(t) => {
            for (k, v) in t {
                let sub = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                walk(v, &sub, out);
            }
        }
        _ => {
            out.insert(path.to_string());
        }
    }
}

/// A doc key with `<joint>` as the concrete keys it stands for.
fn concrete(key: &str) -> Vec<(String, Option<&'static str>)> {
    if key.contains("<joint>") {
        ["hip", "knee"]
            .map(|j| (key.replace("<joint>", j), Some(j)))
            .into()
    } else {
        vec![(key.to_string(), None)]
    }
}

/// How many scenarios the range checks have read.
static PROBES: AtomicUsize = AtomicUsize::new(0);

/// What one probe is checked with.
struct Probe<'a> {
    key: &'a str,
    contexts: Vec<String>,
    deploy: bool,
}

impl Probe<'_> {
    fn run(&self, v: &Value) -> Result<(), String> {
        PROBES.fetch_add(1, Ordering::Relaxed);
        let t = text(&self.contexts, self.key, Some(v));
        let sc = parse(&t)?;
        if self.deploy {
            check_deployable(&sc, &common::model()).map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    fn accepts(&self, v: Value, failures: &mut Vec<String>) {
        if let Err(e) = self.run(&v) {
            failures.push(format!(
                "{} = {v}{}: refused, documented as allowed: {e}",
                self.key,
                if self.deploy { " (deploy)" } else { "" }
            ));
        }
    }

    fn refuses(&self, v: Value, name: &str, failures: &mut Vec<String>) {
        match self.run(&v) {
            Ok(()) => failures.push(format!(
                "{} = {v}{}: accepted, documented as outside the range",
                self.key,
                if self.deploy { " (deploy)" } else { "" }
            )),
            Err(e) if !e.contains(name) => failures.push(format!(
                "{} = {v}: refused without naming `{name}`: {e}",
                self.key
            )),
            Err(_) => {}
        }
    }
}

/// Just past `x`, outward (`dir` −1: below, +1: above).
fn nudge(x: f64, dir: f64) -> f64 {
    x + dir * if x == 0.0 { 1e-9 } else { x.abs() * 1e-6 }
}

/// The probes of a range: the values it must accept and the values it
/// must refuse, as numbers or TOML values.
fn probes(allowed: &Allowed, base: Option<&Value>) -> (Vec<Value>, Vec<Value>) {
    let f = Value::Float;
    let i = Value::Integer;
    let (mut ok, mut bad) = (vec![], vec![]);
    match allowed {
        Allowed::Free => {}
        Allowed::Bools(vals) => {
            if vals.len() == 1 {
                ok.push(Value::Boolean(vals[0]));
                bad.push(Value::Boolean(!vals[0]));
            }
        }
        Allowed::Strings(vals) => {
            let wrap = |s: &str| match base {
                Some(Value::Array(_)) => Value::Array(vec![Value::String(s.into())]),
                _ => Value::String(s.into()),
            };
            ok.extend(vals.iter().map(|v| wrap(v)));
            bad.push(wrap("no-such-value"));
        }
        Allowed::Numbers(vals) => {
            ok.extend(vals.iter().map(|&v| f(v)));
            let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            for v in [lo - 1.0, hi + 1.0, 0.5 * (lo + hi), f64::NAN] {
                if !vals.contains(&v) {
                    bad.push(f(v));
                }
            }
        }
        &Allowed::Interval {
            lo,
            lo_closed,
            hi,
            hi_closed,
        } => {
            for (end, closed, out) in [(lo, lo_closed, -1.0), (hi, hi_closed, 1.0)] {
                if closed {
                    ok.push(f(end));
                } else {
                    bad.push(f(end));
                    ok.push(f(nudge(end, -out)));
                }
                bad.push(f(nudge(end, out)));
            }
            bad.push(f(f64::NAN));
        }
        &Allowed::Whole(lo, hi) => {
            ok.extend([i(lo), i(hi)]);
            bad.extend([i(lo - 1), i(hi + 1), f(f64::NAN)]);
        }
        &Allowed::AtLeast(lo) => {
            ok.push(i(lo));
            bad.extend([i(lo - 1), f(f64::NAN)]);
        }
        Allowed::Finite => {
            ok.push(f(0.0));
            bad.extend([f(f64::NAN), f(f64::INFINITY), f(f64::NEG_INFINITY)]);
        }
        Allowed::Divides(..) => unreachable!("probed in check_range"),
    }
    (ok, bad)
}

/// Checks one concrete key's range: every probe, entry by entry for a
/// pair (refusals naming `key[i]`, except `finite`, which names the key).
/// The value the others are probed around: the context's, else (a key not
/// serialized at its default) the documented default.
fn check_range(probe: &Probe, row: &Row, allowed: &Allowed, failures: &mut Vec<String>) {
    let pattern = row.key.as_str();
    let ctx = parse(&text(&probe.contexts, probe.key, None))
        .unwrap_or_else(|e| panic!("{}: its context does not parse: {e}", probe.key));
    let ctx = serialized(&ctx);
    let documented = match parse_default(row) {
        Documented::Literal(v) => Some(v),
        _ => None,
    };
    let base = get(&ctx, probe.key).or(documented.as_ref());
    if let Allowed::Divides(of, lo, hi) = allowed {
        let h = get(&ctx, of).and_then(num).expect("the divided key");
        for n in [*lo as f64, *hi as f64] {
            probe.accepts(Value::Float(h / n), failures);
        }
        for v in [h / (*hi as f64 + 1.0), h / 0.999, h / 2.5, 0.0, f64::NAN] {
            probe.refuses(Value::Float(v), probe.key, failures);
        }
        return;
    }
    let pair = match base {
        Some(Value::Array(a)) if a.len() == 2 && a.iter().all(|x| num(x).is_some()) => {
            Some(a.clone())
        }
        _ => None,
    };
    let (ok, bad) = probes(allowed, base);
    let Some(pair) = pair else {
        ok.into_iter().for_each(|v| probe.accepts(v, failures));
        bad.into_iter()
            .for_each(|v| probe.refuses(v, probe.key, failures));
        return;
    };
    let entries: &[usize] = if FIRST_ENTRY_ONLY.contains(&pattern) {
        &[0]
    } else {
        &[0, 1]
    };
    let with = |v: &Value, at: &[usize]| {
        let mut p = pair.clone();
        at.iter().for_each(|&i| p[i] = v.clone());
        Value::Array(p)
    };
    for v in &ok {
        probe.accepts(with(v, entries), failures);
    }
    for v in &bad {
        for &i in entries {
            let name = match allowed {
                Allowed::Finite => probe.key.to_string(),
                _ => format!("{}[{i}]", probe.key),
            };
            probe.refuses(with(v, &[i]), &name, failures);
        }
    }
}

/// (a): the row's key is read with its documented default, and that
/// default is the code's.
fn check_default(
    row: &Row,
    key: &str,
    needs: &[String],
    empty: &Value,
    failures: &mut Vec<String>,
) {
    match parse_default(row) {
        Documented::Absent => {
            if let Some(v) = get(empty, key) {
                failures.push(format!("{key}: documented absent, the default has {v}"));
            }
        }
        Documented::FileStem => {
            if get(empty, key).and_then(Value::as_str) != Some(STEM) {
                failures.push(format!("{key}: not the file's stem by default"));
            }
        }
        Documented::Literal(v) => {
            let with = match parse(&text(needs, key, Some(&v))) {
                Ok(sc) => sc,
                Err(e) => {
                    failures.push(format!("{key} = {v}: does not parse: {e}"));
                    return;
                }
            };
            let bare = parse(&text(needs, key, None)).unwrap();
            // The default scenario's, else (a key of an optional table)
            // that of the table as `NEEDS` writes it.
            let code = get(empty, key)
                .cloned()
                .or_else(|| get(&serialized(&bare), key).cloned());
            match code {
                Some(c) if !same(&c, &v) => failures.push(format!(
                    "{key}: documented default {v}, the code's {c}"
                )),
                Some(_) => {}
                // Not serialized at its default (`plant.armature`, an
                // ideal `[actuator]`): the scenario must be the same.
                None if with != bare => failures.push(format!(
                    "{key}: documented default {v} is not the code's (a scenario setting it differs from one without it)"
                )),
                None => {}
            }
        }
    }
}

#[test]
fn every_documented_key_has_its_documented_default_and_range() {
    let rows = rows();
    let empty = serialized(&parse("").unwrap());
    let mut failures = vec![];
    let mut probed = 0;
    for row in &rows {
        let (scenario_part, deploy_part) = match row.allowed.split_once("deploy:") {
            Some((s, d)) => (s, Some(d)),
            None => (row.allowed.as_str(), None),
        };
        let exempt = EXEMPT.iter().any(|(k, _)| *k == row.key);
        let allowed = parse_allowed(&row.key, scenario_part);
        let deploy = deploy_part
            .filter(|_| !exempt)
            .map(|d| parse_allowed(&row.key, d));
        if let Some(Allowed::Free) = deploy {
            failures.push(format!(
                "{}: a deploy bound this test cannot read; exempt it with a reason",
                row.key
            ));
        }
        for (key, joint) in concrete(&row.key) {
            let needs = contexts(NEEDS, &row.key, joint);
            check_default(row, &key, &needs, &empty, &mut failures);
            let mut ctx = needs.clone();
            ctx.extend(contexts(PROBE, &row.key, joint));
            let scenario = Probe {
                key: &key,
                contexts: ctx.clone(),
                deploy: false,
            };
            check_range(&scenario, row, &allowed, &mut failures);
            if let Some(d) = &deploy {
                ctx.extend(contexts(DEPLOY_PROBE, &row.key, joint));
                let probe = Probe {
                    key: &key,
                    contexts: ctx,
                    deploy: true,
                };
                check_range(&probe, row, d, &mut failures);
            }
            probed += 1;
        }
    }
    assert!(
        probed > 100,
        "only {probed} keys in docs/scenarios.md's tables"
    );
    let n = PROBES.load(Ordering::Relaxed);
    println!("{} rows, {probed} keys, {n} range probes", rows.len());
    assert!(
        n > 500,
        "only {n} range probes: are the allowed cells read?"
    );
    assert!(
        failures.is_empty(),
        "docs/scenarios.md's tables vs the code ({} problems):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// (c): the tables list every key the code has, each once, and no other.
#[test]
fn the_tables_list_every_key_of_the_code() {
    let mut code = BTreeSet::new();
    walk(&serialized(&parse("").unwrap()), "", &mut code);
    let full = parse(FULL).unwrap_or_else(|e| panic!("FULL: {e}"));
    walk(&serialized(&full), "", &mut code);
    let code: BTreeSet<String> = code
        .into_iter()
        .map(|k| {
            k.replace("actuator.hip.", "actuator.<joint>.")
                .replace("actuator.knee.", "actuator.<joint>.")
                .replace("patient.hip.", "patient.<joint>.")
                .replace("patient.knee.", "patient.<joint>.")
        })
        .collect();
    let rows = rows();
    let documented: BTreeSet<String> = rows.iter().map(|r| r.key.clone()).collect();
    assert_eq!(documented.len(), rows.len(), "a key with two rows");
    let missing: Vec<&String> = code.difference(&documented).collect();
    let extra: Vec<&String> = documented.difference(&code).collect();
    assert!(
        missing.is_empty() && extra.is_empty(),
        "keys of the code without a row in docs/scenarios.md: {missing:?}\nrows of no key of the code: {extra:?}"
    );
    for (key, why) in EXEMPT {
        assert!(documented.contains(*key), "exempt {key} ({why}) has no row");
    }
}
