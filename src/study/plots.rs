//! The plots of a sweep: each metric against each numeric swept key, and
//! the error curves of the runs overlaid.

use super::param::{number, show, Param};
use super::sweep::PointResult;
use crate::error::Error;
use crate::output::OutDir;
use crate::plot::{lines_png, Panel};
use crate::scenario::JOINTS;

/// x and (RMSE hip, RMSE knee, max |e| hip, max |e| knee).
pub type MetricPoint = (f64, [f64; 4]);

/// The points of the metric plots against key `pi`: one series per
/// controller and combination of the other keys, and how many runs were
/// left out because they stopped (a stopped run has no figures,
/// [`crate::runtime::RunResult::metrics`]).
pub fn metric_series(
    pi: usize,
    results: &[PointResult],
) -> (Vec<(String, Vec<MetricPoint>)>, usize) {
    let mut series: Vec<(String, Vec<MetricPoint>)> = Vec::new();
    let mut stopped = 0;
    for r in results {
        let x = number(&r.point.values[pi].1)
            .expect("metric_series is called for a numeric parameter only");
        let others: Vec<String> = r
            .point
            .values
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != pi)
            .map(|(_, (k, v))| format!("{k}={}", show(v)))
            .collect();
        for run in &r.runs {
            let name = std::iter::once(run.controller.name().to_string())
                .chain(others.iter().cloned())
                .collect::<Vec<_>>()
                .join(", ");
            let Some(m) = &run.metrics else {
                stopped += 1;
                continue;
            };
            let j = &m.joints;
            let y = [j[0].rmse, j[1].rmse, j[0].max_abs_error, j[1].max_abs_error];
            match series.iter_mut().find(|(n, _)| *n == name) {
                Some((_, pts)) => pts.push((x, y)),
                None => series.push((name, vec![(x, y)])),
            }
        }
    }
    (series, stopped)
}

/// Sweeps with more runs than this get no overlay of error curves.
pub const MAX_OVERLAY: usize = 64;

/// Writes `sweep-<key>.png` for each numeric key and `sweep-errors.png`;
/// returns the file names.
pub fn sweep_plots(
    dir: &OutDir,
    params: &[Param],
    results: &[PointResult],
) -> Result<Vec<String>, Error> {
    let mut written = Vec::new();
    for (pi, p) in params.iter().enumerate() {
        if !p.values.iter().all(|v| number(v).is_some()) {
            continue;
        }
        let (series, stopped) = metric_series(pi, results);
        let titles = ["RMSE hip", "RMSE knee", "max |e| hip", "max |e| knee"];
        let panels: Vec<Panel> = (0..4)
            .map(|m| Panel {
                title: titles[m].to_string(),
                x_label: p.key.clone(),
                y_label: "rad".into(),
                series: series
                    .iter()
                    .map(|(n, pts)| (n.clone(), pts.iter().map(|(x, y)| (*x, y[m])).collect()))
                    .collect(),
                markers: true,
            })
            .collect();
        let file = format!("sweep-{}.png", p.key.replace(['.', '[', ']'], "_"));
        let title = match stopped {
            0 => format!("Sweep over {}", p.key),
            n => format!("Sweep over {} ({n} stopped runs left out)", p.key),
        };
        dir.write_with(&file, |path| lines_png(path, &title, &panels, 2))?;
        written.push(file);
    }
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
