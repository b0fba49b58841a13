//! `testbed sweep`: the cartesian product of `--param`s, each point a
//! scenario validated as a file is, run on all cores; `sweep.csv`, shards
//! and their merge.

use rayon::prelude::*;

use super::param::{apply, show, Param};
use crate::error::Error;
use crate::model::ExoModel;
use crate::runtime::RunResult;
use crate::scenario::ControllerName;
use crate::scenario::Scenario;
use crate::setup::run_scenario_with_poses;
use crate::table;

/// One point of a sweep: its index, its settings and its scenario.
#[derive(Debug, Clone)]
pub struct Point {
    /// Position in the full sweep (0-based), the row order of `sweep.csv`.
    pub index: usize,
    /// `(key, value)` of every swept key.
    pub values: Vec<(String, toml::Value)>,
    /// The scenario with them set, and its own seed.
    pub scenario: Scenario,
}

impl Point {
    /// `key=value, ...`.
    pub fn label(&self) -> String {
        label(&self.values)
    }
}

fn label(values: &[(String, toml::Value)]) -> String {
    values
        .iter()
        .map(|(k, v)| format!("{k}={}", show(v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A 64-bit mix (splitmix64's finaliser).
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of a point: the scenario's seed mixed with the point's label
/// (FNV-1a), so it depends on what the point is, not on where or in which
/// order it runs. 63 bits: a TOML integer (a recording stores the
/// scenario as TOML) is signed.
pub fn point_seed(base: u64, label: &str) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in label.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01B3);
    }
    mix(base ^ h) >> 1
}

/// The most points one sweep may have (the product of its `--param`s'
/// value counts, computed without overflow).
pub const MAX_POINTS: usize = 100_000;

/// Every point of the sweep, first `--param` slowest; each validated (a
/// bad key or value: an error naming it, before anything runs).
pub fn points(base: &Scenario, params: &[Param]) -> Result<Vec<Point>, Error> {
    let total = params
        .iter()
        .try_fold(1usize, |n, p| n.checked_mul(p.values.len()))
        .filter(|n| *n <= MAX_POINTS)
        .ok_or_else(|| {
            let sizes: Vec<String> = params
                .iter()
                .map(|p| format!("{} ({} values)", p.key, p.values.len()))
                .collect();
            Error::Usage(format!(
                "{}: more than {MAX_POINTS} points (at most {MAX_POINTS} in one sweep)",
                sizes.join(" x ")
            ))
        })?;
    let seeded = params.iter().any(|p| p.key == "sensors.seed");
    let mut out = Vec::with_capacity(total);
    for index in 0..total {
        let mut rest = index;
        let mut values = Vec::with_capacity(params.len());
        for p in params.iter().rev() {
            values.push((p.key.clone(), p.values[rest % p.values.len()].clone()));
            rest /= p.values.len();
        }
        values.reverse();
        let settings: Vec<(&str, &toml::Value)> =
            values.iter().map(|(k, v)| (k.as_str(), v)).collect();
        let label = label(&values);
        let mut scenario = apply(base, &settings, &format!("--param {label}"))?;
        if !seeded {
            scenario.sensors.seed = point_seed(base.sensors.seed, &label);
        }
        scenario.check_plant()?;
        out.push(Point {
            index,
            values,
            scenario,
        });
    }
    Ok(out)
}

/// `--shard K/N`: `(K, N)`, 0 ≤ K < N.
pub fn parse_shard(text: &str) -> Result<(usize, usize), Error> {
    let bad = || {
        Error::Usage(format!(
            "--shard {text}: expected K/N with 0 <= K < N (K from 0, as a Slurm array index)"
        ))
    };
    let (k, n) = text.split_once('/').ok_or_else(bad)?;
    let (k, n): (usize, usize) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || k >= n {
        return Err(bad());
    }
    Ok((k, n))
}

/// One point's runs.
#[derive(Debug, Clone)]
pub struct PointResult {
    /// The point.
    pub point: Point,
    /// One run per controller, in order.
    pub runs: Vec<RunResult>,
}

/// Runs `points` (each with `controllers`) on `jobs` threads (0: all
/// cores), reporting progress on stderr (a bar on a terminal, else a line
/// per point), with body poses every `pose_every`-th sample for
/// recordings (0: none). The results come back in the points' order,
/// whatever ran where.
pub fn run_points(
    points: Vec<Point>,
    model: &ExoModel,
    controllers: &[ControllerName],
    jobs: usize,
    pose_every: usize,
) -> Result<Vec<PointResult>, Error> {
    let never = crate::runtime::OperatorStop::new();
    Ok(run_points_until(points, model, controllers, jobs, pose_every, &never)?.0)
}

/// [`run_points`], until the operator stops it: once `operator` has a
/// request, no further point begins (those running finish). The points
/// that finished, in order, and those that never ran.
pub fn run_points_until(
    points: Vec<Point>,
    model: &ExoModel,
    controllers: &[ControllerName],
    jobs: usize,
    pose_every: usize,
    operator: &crate::runtime::OperatorStop,
) -> Result<(Vec<PointResult>, Vec<Point>), Error> {
    let pool = super::pool(jobs)?;
    let n = points.len();
    let progress = super::progress::Progress::new("sweep", "points", n, controllers.len());
    let results: Vec<Result<Result<PointResult, Point>, Error>> = pool.install(|| {
        points
            .into_par_iter()
            .map(|point| {
                if operator.request().is_some() {
                    return Ok(Err(point));
                }
                let sc = &point.scenario;
                let (_, reference) = sc.load_reference(None)?;
                let runs = run_scenario_with_poses(sc, model, &reference, controllers, pose_every)?;
                progress.finished(|| point.label());
                Ok(Ok(PointResult { point, runs }))
            })
            .collect()
    });
    drop(progress);
    super::finished_and_not_run(results)
}

/// `sweep.csv`: a header naming the swept `keys`, then one row per
/// (point, controller). Numbers in Rust's shortest round-trip form: the
/// same runs give the same bytes.
pub fn csv(keys: &[&str], results: &[PointResult]) -> String {
    let mut header: Vec<&str> = vec!["point", "seed"];
    header.extend_from_slice(keys);
    header.extend_from_slice(&METRIC_COLUMNS);
    let mut w = table::Writer::new(header);
    for r in results {
        for run in &r.runs {
            let mut row = vec![
                r.point.index.to_string(),
                r.point.scenario.sensors.seed.to_string(),
            ];
            row.extend(r.point.values.iter().map(|(_, v)| show(v)));
            row.push(run.controller.name().to_string());
            // A stopped run's figures are left empty: never a number that
            // reads as a good run.
            match &run.metrics {
                Some(m) => {
                    let (h, k) = (&m.joints[0], &m.joints[1]);
                    row.extend(
                        [
                            h.rmse,
                            k.rmse,
                            h.max_abs_error,
                            k.max_abs_error,
                            h.max_abs_error_settled,
                            k.max_abs_error_settled,
                            m.energy_per_joint[0],
                            m.energy_per_joint[1],
                            m.energy,
                        ]
                        .map(|x| x.to_string()),
                    );
                }
                None => row.extend(std::iter::repeat_n(String::new(), 9)),
            }
            row.push(run.stop.is_none().to_string());
            row.push(run.stop.as_ref().map_or("", |s| s.reason()).to_string());
            // The stop's time (the last recorded sample) and its words.
            let stop_t = run.trace.t.last().filter(|_| run.stop.is_some());
            row.push(stop_t.map_or(String::new(), |t| t.to_string()));
            row.push(run.stop.as_ref().map_or(String::new(), |s| s.to_string()));
            w.row(row);
        }
    }
    w.finish()
}

/// The columns of `sweep.csv` after the swept keys.
pub const METRIC_COLUMNS: [&str; 14] = [
    "controller",
    "rmse_hip",
    "rmse_knee",
    "max_abs_error_hip",
    "max_abs_error_knee",
    "max_abs_error_settled_hip",
    "max_abs_error_settled_knee",
    "energy_hip",
    "energy_knee",
    "energy",
    "complete",
    "stop",
    "stop_t",
    "stop_message",
];

/// The last line of a shard file: `# shard K of N: P points in the sweep,
/// C controller(s), R rows` (a line `testbed merge` checks and drops; a
/// shard cut short has none).
pub fn shard_trailer(k: usize, n: usize, points: usize, controllers: usize, rows: usize) -> String {
    format!("# shard {k} of {n}: {points} points in the sweep, {controllers} controller(s), {rows} rows\n")
}

fn parse_trailer(line: &str) -> Option<(usize, usize, usize, usize, usize)> {
    let w: Vec<&str> = line.split_whitespace().collect();
    match w[..] {
        ["#", "shard", k, "of", n, p, "points", "in", "the", "sweep,", c, "controller(s),", r, "rows"] => {
            Some((
                k.parse().ok()?,
                n.trim_end_matches(':').parse().ok()?,
                p.parse().ok()?,
                c.parse().ok()?,
                r.parse().ok()?,
            ))
        }
        _ => None,
    }
}

/// Joins shard files `(name, text)` into the `sweep.csv` an unsharded
/// sweep writes. Refuses (naming the shard, the point or the line) a file
/// not named `sweep.K-of-N.csv`, mixed N, a repeated or missing shard, a
/// differing header, a shard without its trailer (cut short) or whose rows
/// disagree with it, a row in the wrong shard, a point missing anywhere
/// (the last ones included: the trailer gives the sweep's point count), and
/// a point without one row per controller.
pub fn merge(shards: &[(String, String)]) -> Result<String, Error> {
    let bad = |m: String| Error::Usage(format!("merge: {m}"));
    let mut header: Option<Vec<String>> = None;
    let mut of: Option<usize> = None;
    let mut sizes: Option<(usize, usize)> = None;
    let mut seen_k = std::collections::BTreeSet::new();
    let mut rows: Vec<(usize, usize, Vec<String>)> = Vec::new();
    for (name, text) in shards {
        let (k, n) = shard_of_file(name)
            .ok_or_else(|| bad(format!("{name}: not a sweep.K-of-N.csv file")))?;
        let others = *of.get_or_insert(n);
        if others != n {
            return Err(bad(format!(
                "{name}: of {n} shards, the others of {others}"
            )));
        }
        if !seen_k.insert(k) {
            return Err(bad(format!("{name}: shard {k} given twice")));
        }
        let trailer = text
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .and_then(parse_trailer)
            .ok_or_else(|| {
                bad(format!(
                    "{name}: no trailer line (`# shard K of N: ...`): the shard was cut short"
                ))
            })?;
        let (tk, tn, points, controllers, count) = trailer;
        if (tk, tn) != (k, n) {
            return Err(bad(format!("{name}: its trailer says shard {tk} of {tn}")));
        }
        let (p0, c0) = *sizes.get_or_insert((points, controllers));
        if (p0, c0) != (points, controllers) {
            return Err(bad(format!(
                "{name}: a sweep of {points} points x {controllers} controller(s), the other shards' of {p0} x {c0}"
            )));
        }
        let t = table::read(text).map_err(|e| match e.line {
            Some(l) => bad(format!("{name}:{l}: {e}")),
            None if e.message == "no column header row" => bad(format!("{name}: empty")),
            None => bad(format!("{name}: {e}")),
        })?;
        if *header.get_or_insert_with(|| t.header.clone()) != t.header {
            return Err(bad(format!(
                "{name}: its header differs from the other shards'"
            )));
        }
        if let Some(r) = t.rows.iter().find(|r| r.cells.len() != t.header.len()) {
            return Err(bad(format!(
                "{name}:{}: {} cells, but the header names {} columns",
                r.line,
                r.cells.len(),
                t.header.len()
            )));
        }
        let before = rows.len();
        for (i, r) in t.rows.into_iter().enumerate() {
            let point: usize = r.cells[0]
                .parse()
                .map_err(|_| bad(format!("{name}:{}: no point index", r.line)))?;
            if point % n != k || point >= points {
                return Err(bad(format!(
                    "{name}:{}: point {point} is not in shard {k}/{n} of {points} points",
                    r.line
                )));
            }
            rows.push((point, i, r.cells));
        }
        if rows.len() - before != count {
            return Err(bad(format!(
                "{name}: {} rows, its trailer says {count}",
                rows.len() - before
            )));
        }
    }
    let (Some(n), Some((points, controllers)), Some(header)) = (of, sizes, header) else {
        return Err(bad("no shard files given".into()));
    };
    if let Some(missing) = (0..n).find(|k| !seen_k.contains(k)) {
        return Err(bad(format!("shard {missing} of {n} is missing")));
    }
    rows.sort_by_key(|(p, i, _)| (*p, *i));
    let mut per_point = vec![0usize; points];
    for (p, _, _) in &rows {
        per_point[*p] += 1;
    }
    if let Some((p, c)) = per_point
        .iter()
        .enumerate()
        .find(|(_, c)| **c != controllers)
    {
        let shard = p % n;
        return Err(bad(if *c == 0 {
            format!("point {p} (shard {shard} of {n}) is missing")
        } else {
            format!("point {p} (shard {shard} of {n}) has {c} rows, not one per controller ({controllers})")
        }));
    }
    let mut w = table::Writer::new(header);
    for (_, _, cells) in rows {
        w.row(cells);
    }
    Ok(w.finish())
}

/// (K, N) of a file named `sweep.K-of-N.csv`.
fn shard_of_file(name: &str) -> Option<(usize, usize)> {
    let file = std::path::Path::new(name).file_name()?.to_str()?;
    let (k, n) = file
        .strip_prefix("sweep.")?
        .strip_suffix(".csv")?
        .split_once("-of-")?;
    Some((k.parse().ok()?, n.parse().ok()?)).filter(|&(k, n)| n > 0 && k < n)
}
