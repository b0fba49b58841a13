//! The report's experiment sections: the virtual cohort (Figs. 6-7), the
//! same on a geared plant per gear ratio and reading, tuned per case, and
//! the shipped EC 90 flat plant with every controller tuned alike.

use crate::error::Error;
use crate::model::ExoModel;
use crate::plot::{bars_png, Bar, BarGroup};
use crate::runtime::OperatorStop;
use crate::scenario::Scenario;
use crate::study::cohort::{self, DrawnCohort, StudySummary};
use crate::study::sensitivity::{self, DriveTrainCase, Reading, SensitivityRow};
use std::fmt::Write as _;
use std::path::Path;

use super::claim::{Claim, Verdict};
use super::size::Size;

/// The experiment on the EC 90 flat plant with both controllers tuned alike
/// (`testbed tune`, the same budget), on subjects the tune held out; `None`
/// when the operator's stop cut it short.
pub(super) fn tuned_alike(
    model: &ExoModel,
    size: &Size,
    jobs: usize,
    operator: &OperatorStop,
) -> Result<Option<StudySummary>, Error> {
    let mut ec90 = Scenario::from_toml(
        EC90_TUNED,
        "embedded:scenarios/ec90-flat-voltage.toml",
        None,
        "ec90-flat-voltage",
    )?;
    crate::control::Registry::current().resolve(&mut ec90)?;
    ec90.time.duration = size.duration;
    let held_out = drawn_after(&ec90.cohort, EC90_TUNE_TRAIN, size.subjects);
    let (tuned_results, not_run) = cohort::run_trials_until(
        &ec90,
        model,
        &held_out,
        &cohort::PAPER_SOURCE,
        jobs,
        operator,
    )?;
    let tuned = not_run.is_empty().then(|| {
        cohort::summarize(
            &ec90.cohort,
            size.subjects,
            1,
            &cohort::PAPER_PAIR,
            &tuned_results,
        )
    });
    Ok(tuned)
}

/// `n` subjects of `spec`'s cohort, one trial each, drawn after a tune's
/// `train` training subjects (the draw's first `train`): subjects no tune
/// trained on.
fn drawn_after(spec: &crate::scenario::CohortSpec, train: usize, n: usize) -> Vec<cohort::Trial> {
    cohort::draw(spec, train + n, 1).split_off(train)
}

/// The shipped EC 90 flat scenario (100:1 harmonic drive, voltage drive,
/// converted commands), whose gains `testbed tune` found (its comment says
/// the command).
pub(super) const EC90_TUNED: &str = include_str!("../../../scenarios/ec90-flat-voltage.toml");

/// The training subjects of that tune (`--subjects 6/30`, the default: the
/// first six of the default cohort's draw, spread over its ranges): the
/// report's subjects are the ones after them.
pub(super) const EC90_TUNE_TRAIN: usize = 6;

/// The experiment's claims with both controllers tuned alike on the EC 90
/// flat plant, judged on held-out subjects.
pub(super) fn tuned_claims(study: &StudySummary) -> Vec<Claim> {
    study
        .metrics
        .iter()
        .map(|m| Claim {
            source: "Experiment, Figs. 6-7, geared plant, tuned alike",
            why: format!(
                "EC 90 flat 100:1, voltage drive; both controllers tuned by `testbed tune` at its defaults (CMA-ES, 5 optimiser seeds of 200 evaluations each, the same 6 training subjects), judged on {} subjects drawn after those; {} complete pairs",
                study.subjects, m.pairs
            ),
            ..experiment_claim(m, study)
        })
        .collect()
}

/// The tuned-alike experiment, for report.md.
pub(super) fn tuned_section(study: &StudySummary) -> String {
    format!(
        "\n## The experiment on a geared plant, every controller tuned alike\n\nThe 90 W EC 90 flat at 100:1 (harmonic drive, η 0.70) in voltage drive with converted commands (`scenarios/ec90-flat-voltage.toml`), with the gains `testbed tune` found at its defaults for each controller on the same budget (5 optimiser seeds of 200 evaluations) and the same 6 training subjects; the subjects here are the {} drawn after those, one trial each, never trained on. The paper's simulation gains stop TSC-LADRC in the soft start on this plant.\n\n```\n{}```\n",
        study.subjects,
        cohort::table(study)
    )
}

/// The drive trains the report tries the experiment on: the 90 W EC 90
/// flat, η 0.8, at the gear ratios 25, 50, 100, 160 (the paper gives
/// none), each reading of the rig's command.
pub fn geared_cases() -> Vec<DriveTrainCase> {
    DriveTrainCase::grid(
        "ec90-flat-90w-24v",
        &[25.0, 50.0, 100.0, 160.0],
        0.8,
        &[Reading::Torque, Reading::Voltage],
    )
}

/// The experiment's three claims on the geared plant, one row per reading:
/// holds only where it holds at every gear ratio tried (the ratio is not
/// known, so no ratio is picked).
pub fn geared_claims(rows: &[SensitivityRow]) -> Vec<Claim> {
    claims_per_reading(rows, "Experiment, Figs. 6-7, geared plant", "")
}

/// [`geared_claims`] of the rows with both controllers tuned on each case.
pub(super) fn geared_tuned_claims(rows: &[SensitivityRow]) -> Vec<Claim> {
    claims_per_reading(
        rows,
        "Experiment, Figs. 6-7, geared plant, tuned per case",
        "; both controllers tuned by `testbed tune` on each case (scenarios/tuned/), judged on subjects no tune trained on",
    )
}

/// One claim per reading and metric over `rows`, holding only at every
/// gear ratio; `source` the claims' source, `also` said after the why.
pub(super) fn claims_per_reading(
    rows: &[SensitivityRow],
    source: &'static str,
    also: &str,
) -> Vec<Claim> {
    let mut out = vec![];
    for reading in [Reading::Torque, Reading::Voltage] {
        let mine: Vec<&SensitivityRow> =
            rows.iter().filter(|r| r.case.reading == reading).collect();
        for (i, metric) in cohort::METRICS.iter().enumerate() {
            let per_ratio: Vec<String> = mine
                .iter()
                .map(|r| {
                    let m = &r.study.metrics[i];
                    let p = m.test.map_or(f64::NAN, |t| t.p);
                    format!(
                        "N {}: {} ({}, p {p:.2e})",
                        r.case.gear_ratio,
                        if m.holds { "holds" } else { "no" },
                        crate::words::count(m.pairs, "pair", "pairs")
                    )
                })
                .collect();
            let held = mine.iter().filter(|r| r.study.metrics[i].holds).count();
            out.push(Claim {
                source,
                claim: metric.claim,
                paper: format!(
                    "{} vs {}",
                    metric.paper_tsc_ladrc[0], metric.paper_tsc[0]
                ),
                testbed: format!(
                    "EC 90 flat 90 W, η 0.8, command read as {}: {}",
                    reading.name(),
                    per_ratio.join("; ")
                ),
                verdict: Verdict::of(held == mine.len() && !mine.is_empty()),
                why: format!(
                    "holds at {held} of {} gear ratios (the paper gives none; holds only if at every one){also}",
                    mine.len()
                ),
            });
        }
    }
    out
}

/// The geared plant's drive trains with both controllers tuned on each
/// ([`crate::study::geared_tuned`]: the gains `testbed tune` wrote,
/// shipped), on `size.subjects` subjects drawn after the tunes' training
/// ones, one trial each; `None` when the operator's stop cut it short.
pub(super) fn geared_tuned(
    exp: &Scenario,
    model: &ExoModel,
    size: &Size,
    jobs: usize,
    operator: &OperatorStop,
) -> Result<Option<Vec<SensitivityRow>>, Error> {
    use crate::study::geared_tuned::{scenario, TRAIN};
    let prepared = geared_cases()
        .into_iter()
        .map(|case| {
            let sc = scenario(&case, exp)?;
            Ok((case, sc))
        })
        .collect::<Result<Vec<_>, Error>>()?;
    let held_out = drawn_after(&exp.cohort, TRAIN, size.subjects);
    let (rows, not_run) = sensitivity::run_prepared_until(
        &prepared,
        model,
        DrawnCohort {
            subjects: size.subjects,
            trials_per_subject: 1,
            trials: &held_out,
        },
        jobs,
        |_, _| {},
        operator,
    )?;
    Ok(not_run.is_empty().then_some(rows))
}

/// The per-case tuned table, for report.md.
pub(super) fn geared_tuned_section(rows: &[SensitivityRow], subjects: usize) -> String {
    format!(
        "\n## The experiment on a geared plant, tuned per case\n\nThe same drive trains, each with both controllers' gains tuned on it by `testbed tune` (`scenarios/tuned/geared-<reading>-<N>.toml`, each with its command: the same budget and the same {} training subjects for both controllers), on {} subjects drawn after the tunes' training ones, one trial each. Columns as above.\n\n```\n{}```\n",
        crate::study::geared_tuned::TRAIN,
        subjects,
        sensitivity::table(rows)
    )
}

/// The geared plant's sensitivity table, for report.md.
pub(super) fn geared_section(rows: &[SensitivityRow]) -> String {
    format!(
        "\n## The experiment on a geared plant\n\nThe virtual cohort with the 90 W EC 90 flat at each joint (η 0.8, 24 V, L and an assumed 15 A drive limit), per gear ratio N and reading of the command (torque: through an ideal current loop; voltage: the controller's output as the drive's voltage, unscaled). L: TSC-LADRC, T: TSC, means over the complete pairs; p: paired t-test over the subjects' means; b = 1 / J_eff (Table 1's b: 0.3 / 0.5). Under the voltage reading E is in V·s.\n\n```\n{}```\n",
        sensitivity::table(rows)
    )
}

/// The Fig. 7-like bars of a study: RMSE hip, RMSE knee, E, both
/// controllers named, mean ± SE over the pairs in which both runs
/// completed, with that n, and the subject-trials left out said.
pub fn experiment_bars(path: &Path, s: &StudySummary) -> Result<(), String> {
    let bar = |name: &str, m: &crate::study::stats::MeanSe| Bar {
        name: name.into(),
        mean: m.mean,
        se: m.se,
        n: m.n,
    };
    let [a, b] = s.controllers.clone().map(|c| cohort::label(&c));
    let groups: Vec<BarGroup> = s
        .metrics
        .iter()
        .map(|m| BarGroup {
            title: m.metric.to_string(),
            bars: vec![bar(&a, &m.a), bar(&b, &m.b)],
        })
        .collect();
    let total = s.subjects * s.trials;
    let pairs = s.metrics.first().map_or(0, |m| m.pairs);
    bars_png(
        path,
        &format!(
            "Experiment study: mean ± SE over {} of {} x {}",
            crate::words::count(pairs, "complete pair", "complete pairs"),
            crate::words::count(s.subjects, "subject", "subjects"),
            crate::words::count(s.trials, "trial", "trials")
        ),
        &if s.stopped_runs == 0 {
            "every subject-trial complete".to_string()
        } else {
            format!(
                "left out: {} of {total} subject-trials with a stopped run ({a} stopped {}, {b} {})",
                s.stopped_runs, s.stopped[0], s.stopped[1]
            )
        },
        &groups,
    )
}

/// One of the experiment's claims (Figs. 6-7): TSC-LADRC's mean lower
/// than TSC's, significantly, over the complete pairs.
pub(super) fn experiment_claim(m: &cohort::MetricRow, study: &StudySummary) -> Claim {
    let (t, p) = m.test.map_or((f64::NAN, f64::NAN), |t| (t.t, t.p));
    let total = study.subjects * study.trials;
    Claim {
        source: "Experiment, Figs. 6-7",
        claim: m.claim,
        paper: format!(
            "{} vs {} ({:.1} % lower)",
            m.paper_tsc_ladrc, m.paper_tsc, m.paper_reduction_percent
        ),
        testbed: if m.pairs == 0 {
            format!("no subject-trial in which both runs completed (of {total})")
        } else {
            format!(
                "{} vs {} ({}; paired t over subjects' means = {t:.2}, p = {p:.2e}, {}, {})",
                cohort::show(&m.a),
                cohort::show(&m.b),
                crate::words::lower_or_higher(m.reduction_percent),
                crate::words::count(m.subjects, "subject", "subjects"),
                crate::words::count(m.pairs, "pair", "pairs")
            )
        },
        verdict: Verdict::of(m.holds),
        why: if 2 * m.pairs < total {
            format!(
                "only {} of {total} subject-trials complete for both (safety stops: TSC-LADRC {}, TSC {}); Table 1's gains were tuned on the paper's rig, not this plant",
                m.pairs, study.stopped[0], study.stopped[1]
            )
        } else {
            format!("{} complete pairs; virtual cohort on the rapier plant with Table 1's gains, tuned on the paper's rig, not this plant", m.pairs)
        },
    }
}

/// The experiment's claims (Figs. 6-7).
pub(super) fn study_claims(study: &StudySummary) -> Vec<Claim> {
    study
        .metrics
        .iter()
        .map(|m| experiment_claim(m, study))
        .collect()
}

/// The experiment study's table.
pub(super) fn study_section(study: &StudySummary) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\n## Experiment study (virtual cohort)\n\n![experiment bars](experiment-bars.png)\n\n```\n{}```\n", cohort::table(study));
    let _ = writeln!(s, "{} of {} subject-trials had a run that stopped early (TSC-LADRC {}, TSC {}); the statistics cover the pairs in which both completed. Per-trial figures: `experiment.csv`.", study.stopped_runs, study.subjects * study.trials, study.stopped[0], study.stopped[1]);
    s
}
