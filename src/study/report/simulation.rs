//! The report's simulation sections: the paper's simulation (loads I-III,
//! both plants) with its claims (Figs. 3-4), and the ωo sweep of Fig. 5.

use crate::error::Error;
use crate::metrics::RunMetrics;
use crate::model::ExoModel;
use crate::plot::{lines_png, Panel};
use crate::runtime::{OperatorStop, RunResult};
use crate::scenario::{ControllerName, PlantKind, JOINTS};
use crate::setup::run_scenario;
use crate::study::sweep::PointResult;
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

use super::claim::{Claim, Verdict};
use super::size::{scenario, SimRuns, Size, PAPER_SIM};

/// The paper's simulation (loads I-III, both plants) for `kinds`; `None`
/// when the operator's stop kept a run from beginning.
pub(super) fn paper_sims(
    model: &ExoModel,
    size: &Size,
    jobs: usize,
    kinds: &[ControllerName],
    operator: &OperatorStop,
) -> Result<Option<SimRuns>, Error> {
    let plants = [PlantKind::Analytic, PlantKind::Rapier];
    let mut jobs_list = Vec::new();
    for plant in plants {
        for (load, text) in PAPER_SIM {
            jobs_list.push((
                plant,
                load,
                scenario(text, &format!("paper-sim-load-{load}"), plant, size)?,
            ));
        }
    }
    let pool = crate::study::pool(jobs)?;
    let progress = crate::study::progress::Progress::new(
        "paper sims",
        "plant × load runs",
        jobs_list.len(),
        kinds.len(),
    );
    let sims: Result<Vec<Option<_>>, Error> = pool.install(|| {
        jobs_list
            .into_par_iter()
            .map(|(plant, load, sc)| {
                if operator.request().is_some() {
                    return Ok(None);
                }
                let (_, reference) = sc.load_reference(None)?;
                let runs = run_scenario(&sc, model, &reference, kinds)?;
                progress.finished(|| format!("{}, load {load}", plant.name()));
                Ok(Some((plant, load, runs)))
            })
            .collect()
    });
    Ok(sims?.into_iter().collect())
}

/// Fig. 5's plot: TSC-LADRC's RMSE and max |e| per joint against ωo, one
/// line per plant; a stopped point is left out (the table says so).
pub(super) fn omega_sweep_png(
    png: &Path,
    sweeps: &[(PlantKind, Vec<PointResult>)],
) -> Result<(), String> {
    let mut panels = Vec::new();
    for (j, joint) in JOINTS.iter().enumerate() {
        for (what, f) in [
            (
                "RMSE",
                &(|m: &RunMetrics, j: usize| m.joints[j].rmse)
                    as &dyn Fn(&RunMetrics, usize) -> f64,
            ),
            ("max |e|", &|m: &RunMetrics, j: usize| {
                m.joints[j].max_abs_error
            }),
        ] {
            panels.push(Panel {
                title: format!("{what} {joint}, TSC-LADRC, load I"),
                x_label: "ωo [rad/s]".into(),
                y_label: format!("{what} [rad]"),
                series: sweeps
                    .iter()
                    .map(|(plant, pts)| {
                        (
                            plant.name().to_string(),
                            // A stopped point is left out (the table says so).
                            pts.iter()
                                .filter_map(|p| {
                                    Some((
                                        crate::study::param::number(&p.point.values[0].1)
                                            .expect("the ωo sweep's values are numbers"),
                                        f(p.runs[0].metrics.as_ref()?, j),
                                    ))
                                })
                                .collect(),
                        )
                    })
                    .collect(),
                markers: true,
            });
        }
    }
    lines_png(
        png,
        "Fig. 5: TSC-LADRC error against observer bandwidth ωo",
        &panels,
        2,
    )
}

/// The simulation runs of one plant, looked up by (load, controller).
pub(super) struct PlantRuns<'a> {
    sims: &'a SimRuns,
    plant: PlantKind,
}

impl<'a> PlantRuns<'a> {
    /// The run of `controller` at `load`.
    fn run(&self, load: &str, controller: &ControllerName) -> Result<&'a RunResult, String> {
        self.sims
            .iter()
            .find(|(p, l, _)| *p == self.plant && *l == load)
            .and_then(|(_, _, runs)| runs.iter().find(|r| &r.controller == controller))
            .ok_or_else(|| format!("load {load}: no {} run", controller.name()))
    }

    /// The figures of `controller` at each of `loads`, or which run
    /// stopped (a stopped run has no figures, [`RunResult::metrics`]).
    fn at_loads(
        &self,
        loads: &[&str],
        controller: &ControllerName,
    ) -> Result<Vec<&'a RunMetrics>, String> {
        loads
            .iter()
            .map(|l| {
                self.run(l, controller)
                    .and_then(figures)
                    .map_err(|e| format!("load {l}: {e}"))
            })
            .collect()
    }
}

/// The figures of `r`, or which run stopped and why: a stopped run has
/// none ([`RunResult::metrics`]) and no claim is judged on it.
pub(super) fn figures(r: &RunResult) -> Result<&RunMetrics, String> {
    r.metrics.as_ref().ok_or_else(|| {
        let why = r.stop.as_ref().map_or_else(String::new, |s| s.to_string());
        format!("{} stopped ({why})", r.controller.name())
    })
}

pub(super) const LOADS: [&str; 3] = ["I", "II", "III"];

/// The figures a simulation claim is judged on: TSC-LADRC's and TSC's at
/// the claim's loads, in that order.
pub(super) struct Figures<'a> {
    tsc_ladrc: Vec<&'a RunMetrics>,
    tsc: Vec<&'a RunMetrics>,
}

/// What a judge says: the testbed's figure, the verdict, one line of why.
pub(super) struct Judgement {
    /// The testbed's figure.
    testbed: String,
    verdict: Verdict,
    /// One line of why.
    why: String,
}

/// One quantitative claim of the paper's simulation, judged per plant on
/// the runs it names.
pub(super) struct SimClaim {
    source: &'static str,
    claim: &'static str,
    paper: &'static str,
    /// The loads it rests on.
    loads: &'static [&'static str],
    /// The controllers it rests on.
    controllers: &'static [ControllerName],
    /// The verdict when one of those runs stopped: a bound on TSC-LADRC's
    /// error does not hold for a run the monitor stopped; a comparison
    /// with a stopped run cannot be made.
    if_stopped: Verdict,
    judge: fn(&Figures) -> Judgement,
}

pub(super) const BOTH: &[ControllerName] = &[ControllerName::TSC_LADRC, ControllerName::TSC];

/// The simulation's claims, in the report's order (Figs. 3-4).
pub(super) const SIM_CLAIMS: [SimClaim; 5] = [
    SimClaim {
        source: "Simulation, Fig. 4",
        claim: "TSC-LADRC |e| hip almost < 0.02 rad, loads I-III",
        paper: "< 0.02 rad",
        loads: &LOADS,
        controllers: &[ControllerName::TSC_LADRC],
        if_stopped: Verdict::DoesNotHold,
        judge: |f| bound(f, 0, "hip", 0.02),
    },
    SimClaim {
        source: "Simulation, Fig. 4",
        claim: "TSC-LADRC |e| knee almost < 0.04 rad, loads I-III",
        paper: "< 0.04 rad",
        loads: &LOADS,
        controllers: &[ControllerName::TSC_LADRC],
        if_stopped: Verdict::DoesNotHold,
        judge: |f| bound(f, 1, "knee", 0.04),
    },
    SimClaim {
        source: "Simulation, Fig. 3",
        claim: "TSC's errors grow with the load",
        paper: "increase significantly from I to III",
        loads: &LOADS,
        controllers: &[ControllerName::TSC],
        if_stopped: Verdict::NotComparable,
        judge: tsc_grows,
    },
    SimClaim {
        source: "Simulation, Fig. 3",
        claim: "TSC's maximum errors exceed 0.05 (hip) and 0.1 rad (knee) at the largest load",
        paper: "> 0.05 / > 0.1 rad",
        loads: &["III"],
        controllers: &[ControllerName::TSC],
        if_stopped: Verdict::NotComparable,
        judge: |f| {
            let (h, k) = (
                f.tsc[0].joints[0].max_abs_error,
                f.tsc[0].joints[1].max_abs_error,
            );
            Judgement {
                testbed: format!("{h:.4} / {k:.4} rad at load III"),
                verdict: Verdict::of(h > 0.05 && k > 0.1),
                why: "max |e| of TSC at load III".into(),
            }
        },
    },
    SimClaim {
        source: "Simulation, Figs. 3-4",
        claim: "TSC-LADRC tracks more accurately than TSC under every load",
        paper: "smaller errors, loads I-III",
        loads: &LOADS,
        controllers: BOTH,
        if_stopped: Verdict::NotComparable,
        judge: ladrc_better,
    },
];

impl SimClaim {
    /// The claim judged on `runs`, or marked as resting on a stopped run.
    fn judge_on(&self, runs: &PlantRuns) -> Claim {
        let p = runs.plant.name();
        let of = |kind: ControllerName| {
            if self.controllers.contains(&kind) {
                runs.at_loads(self.loads, &kind)
            } else {
                Ok(vec![])
            }
        };
        let (testbed, verdict, why) = match of(ControllerName::TSC_LADRC).and_then(|tsc_ladrc| {
            Ok(Figures {
                tsc_ladrc,
                tsc: of(ControllerName::TSC)?,
            })
        }) {
            Ok(f) => {
                let Judgement {
                    testbed,
                    verdict,
                    why,
                } = (self.judge)(&f);
                (format!("{p}: {testbed}"), verdict, why)
            }
            Err(why) => (
                format!("{p}: {why}"),
                self.if_stopped,
                "a stopped run has no figures; it is not scored beside complete runs".into(),
            ),
        };
        Claim {
            source: self.source,
            claim: self.claim,
            paper: self.paper.into(),
            testbed,
            verdict,
            why,
        }
    }
}

/// TSC-LADRC's max |e| of joint `j` after the settling window stays under
/// `bound` rad at every load.
pub(super) fn bound(f: &Figures, j: usize, joint: &str, bound: f64) -> Judgement {
    let settled: Vec<f64> = f
        .tsc_ladrc
        .iter()
        .map(|m| m.joints[j].max_abs_error_settled)
        .collect();
    let worst = settled.iter().copied().fold(0.0, f64::max);
    let worst_all = f
        .tsc_ladrc
        .iter()
        .map(|m| m.joints[j].max_abs_error)
        .fold(0.0, f64::max);
    let why = if worst < bound && worst_all >= bound {
        format!("below the bound after the observer's start-up; the first 0.5 s reach {worst_all:.3} rad (\"almost\")")
    } else if worst < bound {
        "below the bound over the whole run".into()
    } else {
        format!("the {joint} exceeds {bound} rad after the start-up")
    };
    Judgement {
        testbed: format!(
            "max |e| after 0.5 s {worst:.4} rad (I/II/III {:.4}/{:.4}/{:.4}); over the whole run {worst_all:.4}",
            settled[0], settled[1], settled[2]
        ),
        verdict: Verdict::of(worst < bound),
        why,
    }
}

/// TSC's RMSE rises from load I to II to III on both joints.
pub(super) fn tsc_grows(f: &Figures) -> Judgement {
    let rmse = |j: usize| -> Vec<f64> { f.tsc.iter().map(|m| m.joints[j].rmse).collect() };
    let (hip, knee) = (rmse(0), rmse(1));
    let rising = [&hip, &knee].iter().all(|r| r[0] < r[1] && r[1] < r[2]);
    Judgement {
        testbed: format!(
            "TSC RMSE hip {:.4}/{:.4}/{:.4}, knee {:.4}/{:.4}/{:.4} rad",
            hip[0], hip[1], hip[2], knee[0], knee[1], knee[2]
        ),
        verdict: Verdict::of(rising),
        why: if rising {
            "monotone in the load on both joints".into()
        } else {
            "not monotone in the load".into()
        },
    }
}

/// TSC-LADRC's RMSE below TSC's on both joints at every load.
pub(super) fn ladrc_better(f: &Figures) -> Judgement {
    let (a, b) = (&f.tsc_ladrc, &f.tsc);
    let better = a
        .iter()
        .zip(b)
        .all(|(a, b)| (0..2).all(|j| a.joints[j].rmse < b.joints[j].rmse));
    let ratios = |j: usize| {
        a.iter()
            .zip(b)
            .map(|(a, b)| format!("{:.2}", a.joints[j].rmse / b.joints[j].rmse))
            .collect::<Vec<_>>()
            .join("/")
    };
    Judgement {
        testbed: format!(
            "RMSE ratio TSC-LADRC/TSC hip {}, knee {}",
            ratios(0),
            ratios(1)
        ),
        verdict: Verdict::of(better),
        why: "RMSE, both joints, loads I/II/III".into(),
    }
}

/// Fig. 5's claim on one plant's ωo sweep: RMSE falls at every step.
pub(super) fn omega_claim(plant: PlantKind, pts: &[PointResult]) -> Claim {
    let claim = "the larger ωo, the smaller the tracking errors (load I)";
    let paper = "errors fall as ωo grows (10-60)";
    let omega = |p: &PointResult| crate::study::param::show(&p.point.values[0].1);
    let ms: Result<Vec<&RunMetrics>, String> = pts
        .iter()
        .map(|p| figures(&p.runs[0]).map_err(|e| format!("ωo {}: {e}", omega(p))))
        .collect();
    let ms = match ms {
        Ok(ms) => ms,
        Err(why) => {
            return Claim {
                source: "Simulation, Fig. 5",
                claim,
                paper: paper.into(),
                testbed: format!("{}: {why}", plant.name()),
                verdict: Verdict::NotComparable,
                why: "a stopped run has no figures; it is not scored beside complete runs".into(),
            }
        }
    };
    let rmse = |j: usize| -> Vec<f64> { ms.iter().map(|m| m.joints[j].rmse).collect() };
    let (hip, knee) = (rmse(0), rmse(1));
    let falling = [&hip, &knee]
        .iter()
        .all(|r| r.windows(2).all(|w| w[1] < w[0]));
    let list = |r: &[f64]| {
        r.iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    Claim {
        source: "Simulation, Fig. 5",
        claim,
        paper: paper.into(),
        testbed: format!(
            "{}: RMSE hip {} / knee {} rad at ωo {}",
            plant.name(),
            list(&hip),
            list(&knee),
            pts.iter().map(omega).collect::<Vec<_>>().join(", ")
        ),
        verdict: Verdict::of(falling),
        why: if falling {
            "RMSE falls at every step, both joints (ωc held at 20)".into()
        } else {
            "RMSE does not fall at every step (ωc held at 20)".into()
        },
    }
}

/// The simulation's claims, on both plants.
pub(super) fn sim_claims(sims: &SimRuns) -> Vec<Claim> {
    let mut out = Vec::new();
    for plant in [PlantKind::Analytic, PlantKind::Rapier] {
        let runs = PlantRuns { sims, plant };
        out.extend(SIM_CLAIMS.iter().map(|c| c.judge_on(&runs)));
    }
    out
}

/// Fig. 5's claims: one per plant, and the ωo = 70 remark.
pub(super) fn sweep_claims(sweeps: &[(PlantKind, Vec<PointResult>)]) -> Vec<Claim> {
    let mut out: Vec<Claim> = sweeps
        .iter()
        .map(|(plant, pts)| omega_claim(*plant, pts))
        .collect();
    out.push(Claim {
        source: "Simulation, Fig. 5",
        claim: "at ωo = 70 the observer adds high-frequency noise",
        paper: "noisier trajectories at 70".into(),
        testbed: "not measured".into(),
        verdict: Verdict::NotComparable,
        why: "a judgement of smoothness in a plot; no figure to compare".into(),
    });
    out
}

/// The simulation's figures, per plant, load and controller.
pub(super) fn sim_section(sims: &SimRuns) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\n## Simulation (paper-sim-load-I/II/III)\n");
    let _ = writeln!(s, "| plant | load | controller | RMSE hip / knee (rad) | max \\|e\\| hip / knee | settled hip / knee | E (N·m·s) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for (plant, load, runs) in sims {
        for r in runs {
            let Ok(m) = figures(r) else {
                let why = r.stop.as_ref().map_or_else(String::new, |s| s.to_string());
                let _ = writeln!(
                    s,
                    "| {} | {load} | {} | stopped: {} | - | - | - |",
                    plant.name(),
                    r.controller.name(),
                    why.replace('|', "\\|")
                );
                continue;
            };
            let (h, k) = (&m.joints[0], &m.joints[1]);
            let _ = writeln!(
                s,
                "| {} | {load} | {} | {:.5} / {:.5} | {:.4} / {:.4} | {:.4} / {:.4} | {:.1} |",
                plant.name(),
                r.controller.name(),
                h.rmse,
                k.rmse,
                h.max_abs_error,
                k.max_abs_error,
                h.max_abs_error_settled,
                k.max_abs_error_settled,
                m.energy
            );
        }
    }
    s
}

/// Fig. 5's figures, per plant and ωo.
pub(super) fn sweep_section(sweeps: &[(PlantKind, Vec<PointResult>)]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n## Fig. 5: ωo sweep, load I, TSC-LADRC\n\n![omega-o sweep](omega-o-sweep.png)\n"
    );
    let _ = writeln!(
        s,
        "| plant | ωo | RMSE hip / knee (rad) | max \\|e\\| hip / knee |"
    );
    let _ = writeln!(s, "|---|---|---|---|");
    for (plant, pts) in sweeps {
        for p in pts {
            let w = crate::study::param::show(&p.point.values[0].1);
            let Ok(m) = figures(&p.runs[0]) else {
                let _ = writeln!(s, "| {} | {w} | stopped | - |", plant.name());
                continue;
            };
            let _ = writeln!(
                s,
                "| {} | {w} | {:.5} / {:.5} | {:.4} / {:.4} |",
                plant.name(),
                m.joints[0].rmse,
                m.joints[1].rmse,
                m.joints[0].max_abs_error,
                m.joints[1].max_abs_error
            );
        }
    }
    s
}
