//! The plots of a sweep: each metric against each numeric swept key, and
//! the error curves of the runs overlaid.

use super::param::show;
use super::sweep::PointResult;
use crate::error::Error;
use crate::output::OutDir;
use crate::plot::{lines_png, Panel};
use crate::scenario::JOINTS;

/// x and (RMSE hip, RMSE knee, max |e| hip, max |e| knee).
pub type MetricPoint = (f64, [f64; 4]);

/// One run of a sweep as its plots need it: the swept values (key, value
/// as written in `sweep.csv`), the controller, and (RMSE hip, RMSE knee,
/// max |e| hip, max |e| knee), rad, or `None` for a stopped run. Built from
/// a sweep's results or read back from a (merged) `sweep.csv`, so a
/// sharded sweep's plots are drawn once, by `testbed merge`.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// `(key, value)` of every swept key, in the sweep's order.
    pub values: Vec<(String, String)>,
    /// The controller's name.
    pub controller: String,
    /// The figures, rad; `None` when the run stopped.
    pub figures: Option<[f64; 4]>,
}

impl SweepRow {
    /// The rows of a sweep's results, one per run.
    pub fn of_results(results: &[PointResult]) -> Vec<Self> {
        results
            .iter()
            .flat_map(|r| {
                r.runs.iter().map(|run| SweepRow {
                    values: r
                        .point
                        .values
                        .iter()
                        .map(|(k, v)| (k.clone(), show(v)))
                        .collect(),
                    controller: run.controller.name().to_string(),
                    figures: run.metrics.as_ref().map(|m| {
                        let j = &m.joints;
                        [j[0].rmse, j[1].rmse, j[0].max_abs_error, j[1].max_abs_error]
                    }),
                })
            })
            .collect()
    }

    /// The rows of a `sweep.csv` text (`source` names it in errors): the
    /// swept keys are the columns between `seed` and `controller`.
    pub fn from_csv(source: &str, text: &str) -> Result<Vec<Self>, Error> {
        let bad = |m: String| Error::Usage(format!("{source}: {m}"));
        let t = crate::table::read(text).map_err(|e| bad(e.to_string()))?;
        let col = |name: &str| {
            t.column(name)
                .ok_or_else(|| bad(format!("no `{name}` column")))
        };
        let (seed, controller) = (col("seed")?, col("controller")?);
        let figures = [
            col("rmse_hip")?,
            col("rmse_knee")?,
            col("max_abs_error_hip")?,
            col("max_abs_error_knee")?,
        ];
        let keys = &t.header[seed + 1..controller];
        t.rows
            .iter()
            .map(|row| {
                let cell = |i: usize| row.cells.get(i).map(String::as_str).unwrap_or("");
                let nums = figures.map(|i| cell(i).parse::<f64>().ok());
                Ok(SweepRow {
                    values: keys
                        .iter()
                        .enumerate()
                        .map(|(i, k)| (k.clone(), cell(seed + 1 + i).to_string()))
                        .collect(),
                    controller: cell(controller).to_string(),
                    figures: if nums.iter().all(Option::is_some) {
                        Some(nums.map(|x| x.unwrap_or(f64::NAN)))
                    } else {
                        None
                    },
                })
            })
            .collect()
    }
}

/// The points of the metric plots against key `pi`: one series per
/// controller and combination of the other keys, and how many runs were
/// left out because they stopped (a stopped run has no figures,
/// [`crate::runtime::RunResult::metrics`]). Rows whose value of key `pi`
/// is not a number are left out too.
pub fn metric_series(pi: usize, rows: &[SweepRow]) -> (Vec<(String, Vec<MetricPoint>)>, usize) {
    let mut series: Vec<(String, Vec<MetricPoint>)> = Vec::new();
    let mut stopped = 0;
    for r in rows {
        let Some(x) = r.values.get(pi).and_then(|(_, v)| v.parse::<f64>().ok()) else {
            continue;
        };
        let name = std::iter::once(r.controller.clone())
            .chain(
                r.values
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| *i != pi)
                    .map(|(_, (k, v))| format!("{k}={v}")),
            )
            .collect::<Vec<_>>()
            .join(", ");
        let Some(y) = r.figures else {
            stopped += 1;
            continue;
        };
        match series.iter_mut().find(|(n, _)| *n == name) {
            Some((_, pts)) => pts.push((x, y)),
            None => series.push((name, vec![(x, y)])),
        }
    }
    (series, stopped)
}

/// The file a sweep's metric plot against `key` is written to.
pub fn metric_plot_name(key: &str) -> String {
    format!("sweep-{}.png", key.replace(['.', '[', ']'], "_"))
}

/// Writes [`metric_plot_name`] for each swept key whose values are all
/// numbers: the four metrics against it; returns the file names.
pub fn metric_plots(dir: &OutDir, rows: &[SweepRow]) -> Result<Vec<String>, Error> {
    let mut written = Vec::new();
    let Some(first) = rows.first() else {
        return Ok(written);
    };
    for (pi, (key, _)) in first.values.iter().enumerate() {
        if !rows.iter().all(|r| {
            r.values
                .get(pi)
                .is_some_and(|(_, v)| v.parse::<f64>().is_ok())
        }) {
            continue;
        }
        let (series, stopped) = metric_series(pi, rows);
        let titles = ["RMSE hip", "RMSE knee", "max |e| hip", "max |e| knee"];
        let panels: Vec<Panel> = (0..4)
            .map(|m| Panel {
                title: titles[m].to_string(),
                x_label: key.clone(),
                y_label: "rad".into(),
                series: series
                    .iter()
                    .map(|(n, pts)| (n.clone(), pts.iter().map(|(x, y)| (*x, y[m])).collect()))
                    .collect(),
                markers: true,
            })
            .collect();
        let file = metric_plot_name(key);
        let title = match stopped {
            0 => format!("Sweep over {key}"),
            n => format!("Sweep over {key} ({n} stopped runs left out)"),
        };
        dir.write_with(&file, |path| lines_png(path, &title, &panels, 2))?;
        written.push(file);
    }
    Ok(written)
}

/// Sweeps with more runs than this get no overlay of error curves.
pub const MAX_OVERLAY: usize = 64;

/// Writes [`metric_plots`] and `sweep-errors.png` (the runs' error curves
/// overlaid, up to [`MAX_OVERLAY`] runs); returns the file names.
pub fn sweep_plots(dir: &OutDir, results: &[PointResult]) -> Result<Vec<String>, Error> {
    let mut written = metric_plots(dir, &SweepRow::of_results(results))?;
    let runs: usize = results.iter().map(|r| r.runs.len()).sum();
    if runs <= MAX_OVERLAY {
        let panels: Vec<Panel> = (0..2)
            .map(|j| Panel {
                title: format!("tracking error {}", JOINTS[j]),
                x_label: "t [s]".into(),
                y_label: "e [rad]".into(),
                series: results
                    .iter()
                    .flat_map(|r| {
                        r.runs.iter().map(move |run| {
                            let tr = &run.trace;
                            (
                                if runs <= 8 {
                                    let stopped =
                                        if run.stop.is_some() { " (stopped)" } else { "" };
                                    format!(
                                        "{} {}{stopped}",
                                        run.controller.name(),
                                        r.point.label()
                                    )
                                } else {
                                    String::new()
                                },
                                tr.t.iter().zip(&tr.e).map(|(t, e)| (*t, e[j])).collect(),
                            )
                        })
                    })
                    .collect(),
                markers: false,
            })
            .collect();
        dir.write_with("sweep-errors.png", |path| {
            lines_png(path, "Error curves of the sweep's runs", &panels, 1)
        })?;
        written.push("sweep-errors.png".into());
    }
    Ok(written)
}
