//! What `testbed tune` writes: `tuned.toml` (the gains, as a fragment
//! `run --gains` merges), `tune.csv` (every evaluation), `tune.json` (the
//! scores), `tune-convergence.png` (best so far against evaluations),
//! `tune-robustness.png` (tracking against chatter over the noise sweep)
//! and `checkpoint.json` (to resume).

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::checkpoint::Checkpoint;
use super::score::Tuned;
use super::weights::Weights;
use crate::plot::{lines_png, Panel};
use crate::scenario::Scenario;
use crate::table;

/// `tuned.toml`: a comment saying how it was found and scored, then each
/// controller's tuned keys in `[controller.NAME]`, as `base`'s table with
/// the tuned gains written in (a pair's untuned joint keeps its value).
pub fn tuned_toml(command: &str, cp: &Checkpoint, tuned: &[Tuned], base: &Scenario) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Found by: {command}");
    let _ = writeln!(
        s,
        "# {} evaluations x {} per controller on {} training subjects, the best scored on {} held-out ones (cost: lower is better; docs/tuning.md).",
        cp.budget,
        crate::words::count(cp.seeds, "optimiser seed", "optimiser seeds"),
        cp.split[0],
        cp.split[1]
    );
    let _ = writeln!(
        s,
        "# Use: testbed run --scenario SCENARIO --gains tuned.toml (with the command's --sets, if it has any)"
    );
    // What was tuned, as a resume checks it: a later change to the
    // scenario shows against this line.
    let _ = writeln!(s, "# Scenario fingerprint: {}", cp.fingerprint);
    for (t, search) in tuned.iter().filter_map(|t| {
        Some((
            t,
            cp.searches
                .iter()
                .find(|x| x.space.controller == t.controller)?,
        ))
    }) {
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "# {}: held-out cost {:.4} (shipped {:.4}), training {:.4} (shipped {:.4})",
            t.controller,
            t.tuned.test_cost,
            t.shipped.test_cost,
            t.tuned.train_cost,
            t.shipped.train_cost
        );
        if let Some(w) = &t.warning {
            let _ = writeln!(s, "# WARNING: {}: {w}", t.controller);
        }
        let _ = writeln!(s, "[controller.{}]", t.controller);
        let rounded: Vec<f64> = t
            .tuned
            .gains
            .iter()
            .map(|v| (v * 1e4).round() / 1e4)
            .collect();
        let table = search.space.apply(
            &base
                .controller
                .get(&t.controller)
                .cloned()
                .unwrap_or_default(),
            &rounded,
        );
        let mut keys: Vec<&str> = Vec::new();
        for d in &search.space.dims {
            if !keys.contains(&d.key.as_str()) {
                keys.push(&d.key);
            }
        }
        for key in keys {
            if let Some(v) = table.get(key) {
                let _ = writeln!(s, "{key} = {v}");
            }
        }
    }
    s
}

/// `tune.csv`: one row per evaluation.
pub fn csv(cp: &Checkpoint) -> String {
    let mut w = table::Writer::new(vec![
        "controller",
        "seed",
        "evaluation",
        "generation",
        "cost",
        "stopped_runs",
        "gains",
    ]);
    for s in &cp.searches {
        for e in &s.evaluations {
            w.row(vec![
                s.space.controller.clone(),
                s.restart.to_string(),
                e.index.to_string(),
                e.generation.map_or("shipped".into(), |g| g.to_string()),
                e.cost.to_string(),
                e.stopped.to_string(),
                s.space.describe(&e.gains),
            ]);
        }
    }
    w.finish()
}

/// `tune.json`.
#[derive(Debug, Serialize)]
pub struct TuneJson<'a> {
    /// The scenario's name.
    pub scenario: &'a str,
    /// The command that ran.
    pub command: &'a str,
    /// Evaluations per controller.
    pub budget: usize,
    /// The seed.
    pub seed: u64,
    /// Optimiser seeds per controller.
    pub seeds: usize,
    /// The objective's weights.
    pub weights: Weights,
    /// The objective, in words.
    pub objective: &'static str,
    /// Training and held-out subjects (the first of the cohort's draw
    /// train, the rest are held out).
    pub subjects: [usize; 2],
    /// The training subjects as drawn.
    pub train_subjects: &'a [crate::study::cohort::Trial],
    /// The held-out subjects as drawn.
    pub test_subjects: &'a [crate::study::cohort::Trial],
    /// Wall time of the searches, s.
    pub seconds: f64,
    /// Per controller.
    pub controllers: &'a [Tuned],
}

/// The objective, as `tune.json` states it.
pub const OBJECTIVE: &str = "worst over the training subjects (mean over the held-out ones) of hip·RMSE_hip/0.02 + knee·RMSE_knee/0.04 + energy·E/1000 + torque_rate·(Δτ_hip + Δτ_knee)/(1 N·m) (capped at 99; Δτ the RMS change of the torque between samples); a run that stops: 100 + 100·(1 − coverage)";

/// `tune-robustness.png`: tracking against chatter, the controllers' Pareto
/// picture: per joint, RMSE (rad) against the RMS change of the torque a
/// sample (N·m), a line per controller and gains (shipped, tuned) through
/// the noise sweep's levels from 0 to 1.5 × the cohort's largest; a level
/// with no completed run is left out.
pub fn robustness_png(path: &Path, tuned: &[Tuned]) -> Result<(), String> {
    let panels = crate::scenario::JOINTS
        .iter()
        .enumerate()
        .map(|(j, joint)| Panel {
            title: format!(
                "{joint}: each line from no encoder noise to 1.5 × the cohort's largest"
            ),
            x_label: "RMS change of the torque a sample [N·m]".into(),
            y_label: "RMSE [rad]".into(),
            series: tuned
                .iter()
                .flat_map(|t| {
                    [("shipped", &t.shipped_noise), ("tuned", &t.tuned_noise)].map(|(which, s)| {
                        let pts = s
                            .rmse
                            .iter()
                            .zip(&s.torque_rate)
                            .filter_map(|(r, d)| Some((d.as_ref()?[j], r.as_ref()?[j])))
                            .collect();
                        (format!("{} {which}", t.controller), pts)
                    })
                })
                .collect(),
            markers: true,
        })
        .collect::<Vec<_>>();
    lines_png(
        path,
        "testbed tune: tracking against chatter over encoder noise (held-out subject 1)",
        &panels,
        2,
    )
}

/// `tune-convergence.png`: each controller's best cost so far against
/// evaluations (log scale of the cost).
pub fn convergence_png(path: &Path, cp: &Checkpoint) -> Result<(), String> {
    let series = cp
        .searches
        .iter()
        .map(|s| {
            let mut best = f64::INFINITY;
            let pts = s
                .evaluations
                .iter()
                .map(|e| {
                    best = best.min(e.cost);
                    ((e.index + 1) as f64, best.max(1e-6).log10())
                })
                .collect();
            let label = if cp.seeds > 1 {
                format!("{} seed {}", s.space.controller, s.restart)
            } else {
                s.space.controller.clone()
            };
            (label, pts)
        })
        .collect();
    lines_png(
        path,
        &format!(
            "testbed tune: best cost so far ({} training subjects)",
            cp.split[0]
        ),
        &[Panel {
            title: "CMA-ES, the same budget for each controller".into(),
            x_label: "evaluations".into(),
            y_label: "log10 best cost".into(),
            series,
            markers: false,
        }],
        1,
    )
}
