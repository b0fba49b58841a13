//! `testbed report`: the paper's simulation (loads I-III, both plants), the
//! ωo sweep of Fig. 5 and the experiment study, with every quantitative
//! claim of the paper beside the testbed's figure, in `report.md`.

use std::fmt::Write as _;
use std::path::Path;

use rayon::prelude::*;
use serde::Serialize;

use super::cohort::{self, StudySummary};
use super::param::Param;
use super::patients::{self, PatientStudy};
use super::sensitivity::{self, DriveTrainCase, Reading, SensitivityRow};
use super::sweep::{self, PointResult};
use crate::error::Error;
use crate::metrics::RunMetrics;
use crate::model::ExoModel;
use crate::output::OutDir;
use crate::plot::{bars_png, lines_png, Bar, BarGroup, Panel};
use crate::runtime::{OperatorStop, RunResult};
use crate::scenario::{ControllerName, PlantKind, Scenario, JOINTS};
use crate::setup::run_scenario;

/// The shipped scenarios the report runs, embedded.
pub const PAPER_SIM: [(&str, &str); 3] = [
    ("I", include_str!("../../scenarios/paper-sim-load-I.toml")),
    ("II", include_str!("../../scenarios/paper-sim-load-II.toml")),
    (
        "III",
        include_str!("../../scenarios/paper-sim-load-III.toml"),
    ),
];

/// How big a report.
#[derive(Debug, Clone, Copy)]
pub struct Size {
    /// Seconds of each simulation (the paper: 30).
    pub duration: Option<f64>,
    /// The ωo values of the sweep.
    pub omega_o: &'static str,
    /// Subjects and trials of the experiment study.
    pub subjects: usize,
    /// Trials per subject.
    pub trials: usize,
    /// The patient study's grid (`study patients`): its grades, efforts
    /// and subjects.
    pub patients: (&'static [&'static str], &'static [f64], usize),
}

impl Size {
    /// The paper's size: 30 s runs, ωo 10…60 in steps of 10, 6 × 5 trials.
    pub const FULL: Size = Size {
        duration: None,
        omega_o: "10:60:10",
        subjects: 6,
        trials: 5,
        patients: (&crate::scenario::PATIENT_PRESETS, &[0.0, 0.6], 3),
    };
    /// `--quick`: 10 s runs, ωo 10, 35, 60, 2 × 2 trials.
    pub const QUICK: Size = Size {
        duration: Some(10.0),
        omega_o: "10:60:25",
        subjects: 2,
        trials: 2,
        patients: (&["healthy", "mas-3"], &[0.6], 2),
    };
}

/// holds / does not hold / not comparable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// The testbed's figure agrees with the claim.
    Holds,
    /// It does not.
    DoesNotHold,
    /// The testbed cannot measure what the claim is about.
    NotComparable,
}

impl Verdict {
    fn of(ok: bool) -> Self {
        if ok {
            Verdict::Holds
        } else {
            Verdict::DoesNotHold
        }
    }

    /// As written in the table.
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::DoesNotHold => "does not hold",
            Verdict::NotComparable => "not comparable",
        }
    }
}

/// One row of the claim table.
#[derive(Debug, Clone, Serialize)]
pub struct Claim {
    /// Where in the paper.
    pub source: &'static str,
    /// The claim, in short.
    pub claim: &'static str,
    /// The paper's figure.
    pub paper: String,
    /// The testbed's.
    pub testbed: String,
    /// Verdict.
    pub verdict: Verdict,
    /// One line of why.
    pub why: String,
}

/// Everything the report ran, and its claims.
#[derive(Debug, Clone)]
pub struct Report {
    /// The claims.
    pub claims: Vec<Claim>,
    /// report.md.
    pub markdown: String,
    /// The sections an operator's stop left unfinished (empty for a whole
    /// report).
    pub unfinished: Vec<&'static str>,
}

fn scenario(text: &str, name: &str, plant: PlantKind, size: &Size) -> Result<Scenario, Error> {
    let mut sc = Scenario::from_toml(text, &format!("embedded:scenarios/{name}.toml"), None, name)?;
    sc.plant.kind = plant;
    sc.time.duration = size.duration;
    Ok(sc)
}

type SimRuns = Vec<(PlantKind, &'static str, Vec<RunResult>)>;

/// Runs the report at `size` on `jobs` threads; writes `DIR/report.md` and
/// its plots.
pub fn build(model: &ExoModel, size: &Size, jobs: usize, dir: &OutDir) -> Result<Report, Error> {
    build_until(model, size, jobs, dir, &[], &OperatorStop::new())
}

/// [`build`], with the controllers `beside` run in the paper's simulation
/// next to TSC-LADRC and TSC (tabulated, judged by no claim), until the
/// operator stops it: once `operator` has a request no further run begins
/// (those running finish). A section with a run that
/// never began is left out; `report.md` then holds the sections that
/// finished, their claims, and names the others in
/// [`Report::unfinished`].
pub fn build_until(
    model: &ExoModel,
    size: &Size,
    jobs: usize,
    dir: &OutDir,
    beside: &[ControllerName],
    operator: &OperatorStop,
) -> Result<Report, Error> {
    let plants = [PlantKind::Analytic, PlantKind::Rapier];
    // The paper's pair, then the controllers asked for beside them: they
    // run on the same plants and are tabulated, with no claim of their own.
    let mut kinds = vec![ControllerName::TSC_LADRC, ControllerName::TSC];
    for c in beside {
        if !kinds.contains(c) {
            kinds.push(c.clone());
        }
    }
    let kinds = kinds.as_slice();
    use super::progress::section;
    const N: usize = 6;
    // Fig. 5's ωo values, the sweep's points (section 2).
    let param: Param = format!("controller.tsc-ladrc.omega_o={}", size.omega_o)
        .parse()
        .map_err(|e: super::param::ParamError| Error::Usage(e.to_string()))?;
    let _overall = super::progress::overall("report", runs(size, kinds.len(), param.values.len()));
    // 1. The paper's simulation.
    let s = section("report", 1, N, "the paper's simulation");
    let sims = paper_sims(model, size, jobs, kinds, operator)?;
    drop(s);
    let s = section("report", 2, N, "the ωo sweep");
    // 2. Fig. 5: ωo at load I, on both plants.
    let mut sweeps: Option<Vec<(PlantKind, Vec<PointResult>)>> = Some(Vec::new());
    for plant in plants {
        let base = scenario(PAPER_SIM[0].1, "paper-sim-load-I", plant, size)?;
        let points = sweep::points(&base, std::slice::from_ref(&param))?;
        let (done, not_run) = sweep::run_points_until(
            points,
            model,
            &[ControllerName::TSC_LADRC],
            jobs,
            0,
            operator,
        )?;
        match (&mut sweeps, not_run.is_empty()) {
            (Some(v), true) => v.push((plant, done)),
            _ => sweeps = None,
        }
    }
    drop(s);
    // 3. The experiment.
    let s = section("report", 3, N, "the experiment");
    let mut exp = cohort::embedded_scenario()?;
    exp.time.duration = size.duration;
    let trials = cohort::draw(&exp.cohort, size.subjects, size.trials);
    let (results, not_run) =
        cohort::run_trials_until(&exp, model, &trials, &cohort::PAPER_PAIR, jobs, operator)?;
    let study = not_run.is_empty().then(|| {
        cohort::summarize(
            &exp.cohort,
            size.subjects,
            size.trials,
            &cohort::PAPER_PAIR,
            &results,
        )
    });
    drop(s);
    // 4. The experiment on a geared, motor-driven plant.
    let s = section("report", 4, N, "the geared plant");
    let (geared, not_run) = sensitivity::run_until(
        &exp,
        model,
        &geared_cases(),
        (size.subjects, size.trials),
        &trials,
        jobs,
        |_, _| {},
        operator,
    )?;
    let geared = not_run.is_empty().then_some(geared);
    drop(s);
    // 5. The same on the EC 90 flat plant, both controllers tuned alike.
    let s = section("report", 5, N, "both tuned alike");
    let tuned = tuned_alike(model, size, jobs, operator)?;
    drop(s);
    // 6. The paper's future work: virtual patients, fixed and adaptive ωo.
    let s = section("report", 6, N, "virtual patients");
    let patients = patient_study(model, size, jobs, operator)?;
    drop(s);
    let sections = Sections {
        sims,
        sweeps,
        study,
        geared,
        tuned,
        patients,
    };
    if let Some(sweeps) = &sections.sweeps {
        dir.write_with("omega-o-sweep.png", |png| omega_sweep_png(png, sweeps))?;
    }
    if let Some(study) = &sections.study {
        dir.write_with("experiment-bars.png", |png| experiment_bars(png, study))?;
        dir.write("experiment.csv", cohort::csv(&cohort::PAPER_PAIR, &results))?;
    }
    let claims = sections.claims();
    let markdown = sections.markdown(size, &claims);
    dir.write("report.md", &markdown)?;
    Ok(Report {
        claims,
        markdown,
        unfinished: sections.unfinished(),
    })
}

/// What the report ran, section by section: `None` for a section the
/// operator's stop left unfinished.
struct Sections {
    sims: Option<SimRuns>,
    sweeps: Option<Vec<(PlantKind, Vec<PointResult>)>>,
    study: Option<StudySummary>,
    geared: Option<Vec<SensitivityRow>>,
    tuned: Option<StudySummary>,
    patients: Option<PatientStudy>,
}

impl Sections {
    /// The names of the sections that did not finish, in order.
    fn unfinished(&self) -> Vec<&'static str> {
        [
            (self.sims.is_none(), "the paper's simulation"),
            (self.sweeps.is_none(), "the ωo sweep (Fig. 5)"),
            (self.study.is_none(), "the experiment study"),
            (self.geared.is_none(), "the experiment on a geared plant"),
            (self.tuned.is_none(), "the geared plant tuned alike"),
            (self.patients.is_none(), "the virtual patients"),
        ]
        .into_iter()
        .filter_map(|(missing, name)| missing.then_some(name))
        .collect()
    }

    /// The claims of every section that finished, in the report's order.
    fn claims(&self) -> Vec<Claim> {
        let mut out = Vec::new();
        if let Some(sims) = &self.sims {
            out.extend(sim_claims(sims));
        }
        if let Some(sweeps) = &self.sweeps {
            out.extend(sweep_claims(sweeps));
        }
        if let Some(study) = &self.study {
            out.extend(study_claims(study));
        }
        if let Some(rows) = &self.geared {
            out.extend(geared_claims(rows));
        }
        if let Some(study) = &self.tuned {
            out.extend(tuned_claims(study));
        }
        if let Some(study) = &self.patients {
            out.extend(patient_claims(study));
        }
        out
    }

    fn markdown(&self, size: &Size, claims: &[Claim]) -> String {
        let mut s = header(size, claims);
        let unfinished = self.unfinished();
        if !unfinished.is_empty() {
            let _ = writeln!(
                s,
                "\n**Stopped by the operator**: {} did not finish; no claim is judged on them, and the sections below are the ones that finished.",
                unfinished.join(", ")
            );
        }
        if let Some(sims) = &self.sims {
            s += &sim_section(sims);
        }
        if let Some(sweeps) = &self.sweeps {
            s += &sweep_section(sweeps);
        }
        if let Some(study) = &self.study {
            s += &study_section(study);
        }
        if let Some(rows) = &self.geared {
            s += &geared_section(rows);
        }
        if let Some(study) = &self.tuned {
            s += &tuned_section(study);
        }
        if let Some(study) = &self.patients {
            s += &patient_section(study);
        }
        s
    }
}

/// The controller runs of a report of `size` with `kinds` controllers
/// (the paper's pair and those beside it) and `points` ωo values,
/// section by section (what its overall bar counts).
fn runs(size: &Size, kinds: usize, points: usize) -> usize {
    let pair = cohort::PAPER_PAIR.len();
    let trials = size.subjects * size.trials;
    let (grades, efforts, subjects) = size.patients;
    let patients =
        grades.len() * efforts.len() * subjects * patients::Grid::full().controllers.len();
    2 * PAPER_SIM.len() * kinds
        + 2 * points
        + trials * pair
        + geared_cases().len() * trials * pair
        + size.subjects * pair
        + patients
}

/// The paper's simulation (loads I-III, both plants) for `kinds`; `None`
/// when the operator's stop kept a run from beginning.
fn paper_sims(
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
    let pool = super::pool(jobs)?;
    let progress = super::progress::Progress::new(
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

/// The patient study of `size` (`scenarios/study-patients.toml`); `None`
/// when the operator's stop cut it short.
fn patient_study(
    model: &ExoModel,
    size: &Size,
    jobs: usize,
    operator: &OperatorStop,
) -> Result<Option<PatientStudy>, Error> {
    let mut sc = patients::embedded_scenario()?;
    crate::control::Registry::current().resolve(&mut sc)?;
    sc.time.duration = size.duration;
    let (grades, efforts, subjects) = size.patients;
    let grid = patients::Grid {
        grades: grades.iter().map(|g| g.to_string()).collect(),
        efforts: efforts.to_vec(),
        subjects,
        ..patients::Grid::full()
    };
    let (cells, not_run) = patients::run_until(&sc, model, &grid, jobs, operator)?;
    Ok((not_run == 0).then(|| patients::summarize(&grid, &cells)))
}

/// The claim of the paper's future work, per grade, as measured.
fn patient_claims(study: &PatientStudy) -> Vec<Claim> {
    const CLAIM: &str = "an observer bandwidth that adapts to the patient lowers the robot's assistance while tracking stays within 0.02 / 0.04 rad";
    study
        .claims
        .iter()
        .map(|c| Claim {
            source: "Future work (Conclusion), per grade",
            claim: CLAIM,
            paper: "proposed, not measured".into(),
            testbed: format!(
                "{}: assistance {:.3} → {:.3}, max|e| {:.4} / {:.4} rad, {} stops",
                c.grade,
                c.assistance[0],
                c.assistance[1],
                c.worst_max_abs_error[0],
                c.worst_max_abs_error[1],
                c.stops
            ),
            verdict: Verdict::of(c.holds),
            why: format!(
                "tsc-ladrc-aan against ωo = 60 on the same {} subjects x {} effort levels (rapier, limb rigidly attached); holds: assistance lower by ≥ {:.2} with p < 0.05 (paired t: {}), the adaptive law's settled max |e| within the bounds, no stop",
                study.grid.subjects,
                study.grid.efforts.len(),
                patients::MIN_ASSISTANCE_DROP,
                c.test.map_or("-".into(), |t| format!("Δ {:.4}, {}", t.mean_difference, crate::words::p_phrase(t.p)))
            ),
        })
        .collect()
}

/// The patient study's table, for report.md.
fn patient_section(study: &PatientStudy) -> String {
    format!(
        "\n## The paper's future work: virtual patients and an adaptive observer bandwidth\n\nThe fixed observer bandwidth (TSC-LADRC, ωo = 60), the adaptive law (`tsc-ladrc-aan`, docs/controllers.md) and TSC on virtual patients (`scenarios/study-patients.toml`, presets graded by the Modified Ashworth Scale, docs/patients.md), {} subjects per grade and effort level. W: positive work per gait cycle; assist: robot / (robot + patient).\n\n```\n{}```\n\n```\n{}```\n",
        study.grid.subjects,
        patients::table(study),
        patients::claim_lines(study)
    )
}

/// The drive trains the report tries the experiment on: the 90 W EC 90
/// flat, η 0.8, at the gear ratios 25, 50, 100, 160 (the paper gives
/// none), each reading of the rig's command.
/// The experiment on the EC 90 flat plant with both controllers tuned alike
/// (`testbed tune`, the same budget), on subjects the tune held out; `None`
/// when the operator's stop cut it short.
fn tuned_alike(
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
    let held_out: Vec<cohort::Trial> =
        cohort::draw(&ec90.cohort, EC90_TUNE_TRAIN + size.subjects, 1)[EC90_TUNE_TRAIN..].to_vec();
    let (tuned_results, not_run) =
        cohort::run_trials_until(&ec90, model, &held_out, &cohort::PAPER_PAIR, jobs, operator)?;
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

/// The shipped EC 90 flat scenario (100:1 harmonic drive, voltage drive,
/// converted commands), whose gains `testbed tune` found (its comment says
/// the command).
const EC90_TUNED: &str = include_str!("../../scenarios/ec90-flat-voltage.toml");

/// The training subjects of that tune (`--subjects 3/3`, the first three of
/// the default cohort's draw): the report's subjects are the ones after them.
const EC90_TUNE_TRAIN: usize = 3;

/// The experiment's claims with both controllers tuned alike on the EC 90
/// flat plant, judged on held-out subjects.
fn tuned_claims(study: &StudySummary) -> Vec<Claim> {
    study
        .metrics
        .iter()
        .map(|m| Claim {
            source: "Experiment, Figs. 6-7, geared plant, tuned alike",
            why: format!(
                "EC 90 flat 100:1, voltage drive; both controllers tuned by `testbed tune` (CMA-ES, 120 evaluations each, the same 3 training subjects), judged on {} subjects it held out; {} complete pairs",
                study.subjects, m.pairs
            ),
            ..experiment_claim(m, study)
        })
        .collect()
}

/// The tuned-alike experiment, for report.md.
fn tuned_section(study: &StudySummary) -> String {
    format!(
        "\n## The experiment on a geared plant, every controller tuned alike\n\nThe 90 W EC 90 flat at 100:1 (harmonic drive, η 0.70) in voltage drive with converted commands (`scenarios/ec90-flat-voltage.toml`), with the gains `testbed tune` found for each controller on the same budget (120 evaluations) and the same 3 training subjects; the subjects here are the {} drawn after those, one trial each, never seen by the tune. Both tunes started from the paper's simulation gains, which stop TSC-LADRC in the soft start on this plant.\n\n```\n{}```\n",
        study.subjects,
        cohort::table(study)
    )
}

fn geared_cases() -> Vec<DriveTrainCase> {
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
                        "N {}: {} ({} pair{}, p {p:.2e})",
                        r.case.gear_ratio,
                        if m.holds { "holds" } else { "no" },
                        m.pairs,
                        if m.pairs == 1 { "" } else { "s" }
                    )
                })
                .collect();
            let held = mine.iter().filter(|r| r.study.metrics[i].holds).count();
            out.push(Claim {
                source: "Experiment, Figs. 6-7, geared plant",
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
                    "holds at {held} of {} gear ratios (the paper gives none; holds only if at every one)",
                    mine.len()
                ),
            });
        }
    }
    out
}

/// The geared plant's sensitivity table, for report.md.
fn geared_section(rows: &[SensitivityRow]) -> String {
    format!(
        "\n## The experiment on a geared plant\n\nThe virtual cohort with the 90 W EC 90 flat at each joint (η 0.8, 24 V, L and an assumed 15 A drive limit), per gear ratio N and reading of the command (torque: through an ideal current loop; voltage: the controller's output as the drive's voltage, unscaled). L: TSC-LADRC, T: TSC, means over the complete pairs; p: paired t-test over the subjects' means; b = 1 / J_eff (Table 1's b: 0.3 / 0.5). Under the voltage reading E is in V·s.\n\n```\n{}```\n",
        sensitivity::table(rows)
    )
}

/// Fig. 5's plot: TSC-LADRC's RMSE and max |e| per joint against ωo, one
/// line per plant; a stopped point is left out (the table says so).
fn omega_sweep_png(png: &Path, sweeps: &[(PlantKind, Vec<PointResult>)]) -> Result<(), String> {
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
                                        super::param::number(&p.point.values[0].1)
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

/// The Fig. 7-like bars of a study: RMSE hip, RMSE knee, E, both
/// controllers named, mean ± SE over the pairs in which both runs
/// completed, with that n, and the subject-trials left out said.
pub fn experiment_bars(path: &Path, s: &StudySummary) -> Result<(), String> {
    let bar = |name: &str, m: &super::stats::MeanSe| Bar {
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

/// The simulation runs of one plant, looked up by (load, controller).
struct PlantRuns<'a> {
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
fn figures(r: &RunResult) -> Result<&RunMetrics, String> {
    r.metrics.as_ref().ok_or_else(|| {
        let why = r.stop.as_ref().map_or_else(String::new, |s| s.to_string());
        format!("{} stopped ({why})", r.controller.name())
    })
}

const LOADS: [&str; 3] = ["I", "II", "III"];

/// The figures a simulation claim is judged on: TSC-LADRC's and TSC's at
/// the claim's loads, in that order.
struct Figures<'a> {
    tsc_ladrc: Vec<&'a RunMetrics>,
    tsc: Vec<&'a RunMetrics>,
}

/// What a judge says: the testbed's figure, the verdict, one line of why.
type Judgement = (String, Verdict, String);

/// One quantitative claim of the paper's simulation, judged per plant on
/// the runs it names.
struct SimClaim {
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

const BOTH: &[ControllerName] = &[ControllerName::TSC_LADRC, ControllerName::TSC];

/// The simulation's claims, in the report's order (Figs. 3-4).
const SIM_CLAIMS: [SimClaim; 5] = [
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
            (
                format!("{h:.4} / {k:.4} rad at load III"),
                Verdict::of(h > 0.05 && k > 0.1),
                "max |e| of TSC at load III".into(),
            )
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
                let (testbed, verdict, why) = (self.judge)(&f);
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
fn bound(f: &Figures, j: usize, joint: &str, bound: f64) -> Judgement {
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
    (
        format!(
            "max |e| after 0.5 s {worst:.4} rad (I/II/III {:.4}/{:.4}/{:.4}); over the whole run {worst_all:.4}",
            settled[0], settled[1], settled[2]
        ),
        Verdict::of(worst < bound),
        why,
    )
}

/// TSC's RMSE rises from load I to II to III on both joints.
fn tsc_grows(f: &Figures) -> Judgement {
    let rmse = |j: usize| -> Vec<f64> { f.tsc.iter().map(|m| m.joints[j].rmse).collect() };
    let (hip, knee) = (rmse(0), rmse(1));
    let rising = [&hip, &knee].iter().all(|r| r[0] < r[1] && r[1] < r[2]);
    (
        format!(
            "TSC RMSE hip {:.4}/{:.4}/{:.4}, knee {:.4}/{:.4}/{:.4} rad",
            hip[0], hip[1], hip[2], knee[0], knee[1], knee[2]
        ),
        Verdict::of(rising),
        if rising {
            "monotone in the load on both joints".into()
        } else {
            "not monotone in the load".into()
        },
    )
}

/// TSC-LADRC's RMSE below TSC's on both joints at every load.
fn ladrc_better(f: &Figures) -> Judgement {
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
    (
        format!(
            "RMSE ratio TSC-LADRC/TSC hip {}, knee {}",
            ratios(0),
            ratios(1)
        ),
        Verdict::of(better),
        "RMSE, both joints, loads I/II/III".into(),
    )
}

/// Fig. 5's claim on one plant's ωo sweep: RMSE falls at every step.
fn omega_claim(plant: PlantKind, pts: &[PointResult]) -> Claim {
    let claim = "the larger ωo, the smaller the tracking errors (load I)";
    let paper = "errors fall as ωo grows (10-60)";
    let omega = |p: &PointResult| super::param::show(&p.point.values[0].1);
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

/// One of the experiment's claims (Figs. 6-7): TSC-LADRC's mean lower
/// than TSC's, significantly, over the complete pairs.
fn experiment_claim(m: &cohort::MetricRow, study: &StudySummary) -> Claim {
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

/// Every quantitative claim of the paper, judged on the testbed's runs
/// (the geared plant's are [`geared_claims`]).
pub fn claims(
    sims: &SimRuns,
    sweeps: &[(PlantKind, Vec<PointResult>)],
    study: &StudySummary,
) -> Vec<Claim> {
    let mut out = sim_claims(sims);
    out.extend(sweep_claims(sweeps));
    out.extend(study_claims(study));
    out
}

/// The simulation's claims, on both plants.
fn sim_claims(sims: &SimRuns) -> Vec<Claim> {
    let mut out = Vec::new();
    for plant in [PlantKind::Analytic, PlantKind::Rapier] {
        let runs = PlantRuns { sims, plant };
        out.extend(SIM_CLAIMS.iter().map(|c| c.judge_on(&runs)));
    }
    out
}

/// Fig. 5's claims: one per plant, and the ωo = 70 remark.
fn sweep_claims(sweeps: &[(PlantKind, Vec<PointResult>)]) -> Vec<Claim> {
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

/// The experiment's claims (Figs. 6-7).
fn study_claims(study: &StudySummary) -> Vec<Claim> {
    study
        .metrics
        .iter()
        .map(|m| experiment_claim(m, study))
        .collect()
}

/// The title, the size and the claim table.
fn header(size: &Size, claims: &[Claim]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# exo-testbed reproduction report\n");
    let _ = writeln!(
        s,
        "Peng, Zhou & Song (2022), Front. Neurobot. 16:1053360, against this testbed. Size: {} runs, ωo {}, experiment {} x {}{}.\n",
        size.duration.map_or("30 s".to_string(), |d| format!("{d} s")),
        size.omega_o,
        crate::words::count(size.subjects, "subject", "subjects"),
        crate::words::count(size.trials, "trial", "trials"),
        if size.duration.is_some() { " (`--quick`: a reduced size; the figures are not the paper-size ones)" } else { "" }
    );
    let _ = writeln!(s, "## Claims\n");
    let _ = writeln!(s, "| # | where | claim | paper | testbed | verdict | why |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    // A cell's own '|' (as in |e|) would end the cell.
    let cell = |t: &str| t.replace('|', "\\|");
    for (i, c) in claims.iter().enumerate() {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | **{}** | {} |",
            i + 1,
            cell(c.source),
            cell(c.claim),
            cell(&c.paper),
            cell(&c.testbed),
            c.verdict.text(),
            cell(&c.why)
        );
    }
    s
}

/// The simulation's figures, per plant, load and controller.
fn sim_section(sims: &SimRuns) -> String {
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
fn sweep_section(sweeps: &[(PlantKind, Vec<PointResult>)]) -> String {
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
            let w = super::param::show(&p.point.values[0].1);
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

/// The experiment study's table.
fn study_section(study: &StudySummary) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\n## Experiment study (virtual cohort)\n\n![experiment bars](experiment-bars.png)\n\n```\n{}```\n", cohort::table(study));
    let _ = writeln!(s, "{} of {} subject-trials had a run that stopped early (TSC-LADRC {}, TSC {}); the statistics cover the pairs in which both completed. Per-trial figures: `experiment.csv`.", study.stopped_runs, study.subjects * study.trials, study.stopped[0], study.stopped[1]);
    s
}
