//! `testbed report`: the paper's simulation (loads I-III, both plants), the
//! ωo sweep of Fig. 5 and the experiment study, with every quantitative
//! claim of the paper beside the testbed's figure, in `report.md`.
//!
//! Here: the report's sizes, claims and verdicts, its sections in order
//! and the markdown's head; the sections' runs, claims and tables in
//! `simulation` (Figs. 3-5), `experiment` (Figs. 6-7: the cohort, the
//! geared plant, tuned per case and tuned alike) and `future_work`
//! (virtual patients).

use std::fmt::Write as _;

use super::cohort::{self, DrawnCohort, StudySummary};
use super::param::Param;
use super::patients::{self, PatientStudy};
use super::sensitivity::{self, SensitivityRow};
use super::sweep::{self, PointResult};
use crate::error::Error;
use crate::model::ExoModel;
use crate::output::OutDir;
use crate::runtime::OperatorStop;
use crate::scenario::{ControllerName, PlantKind};

mod claim;
mod experiment;
mod future_work;
mod simulation;
mod size;

use experiment::{
    geared_section, geared_tuned, geared_tuned_claims, geared_tuned_section, study_claims,
    study_section, tuned_alike, tuned_claims, tuned_section,
};
use future_work::{patient_claims, patient_section, patient_study};
use simulation::{
    omega_sweep_png, paper_sims, sim_claims, sim_section, sweep_claims, sweep_section,
};

pub use claim::{Claim, Verdict};
pub use experiment::{experiment_bars, geared_cases, geared_claims};
use size::{scenario, SimRuns};
pub use size::{Size, PAPER_SIM};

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
    const N: usize = 7;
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
        cohort::run_trials_until(&exp, model, &trials, &cohort::PAPER_SOURCE, jobs, operator)?;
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
        DrawnCohort {
            subjects: size.subjects,
            trials_per_subject: size.trials,
            trials: &trials,
        },
        jobs,
        |_, _| {},
        operator,
    )?;
    let geared = not_run.is_empty().then_some(geared);
    drop(s);
    // 5. The same drive trains with both controllers tuned on each.
    let s = section("report", 5, N, "the geared plant, tuned per case");
    let geared_tuned = geared_tuned(&exp, model, size, jobs, operator)?;
    drop(s);
    // 6. The shipped EC 90 flat plant, both controllers tuned alike.
    let s = section("report", 6, N, "both tuned alike");
    let tuned = tuned_alike(model, size, jobs, operator)?;
    drop(s);
    // 7. The paper's future work: virtual patients, fixed and adaptive ωo.
    let s = section("report", 7, N, "virtual patients");
    let patients = patient_study(model, size, jobs, operator)?;
    drop(s);
    let sections = Sections {
        sims,
        sweeps,
        study,
        geared,
        geared_tuned,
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
    geared_tuned: Option<Vec<SensitivityRow>>,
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
            (
                self.geared_tuned.is_none(),
                "the geared plant tuned per case",
            ),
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
        if let Some(rows) = &self.geared_tuned {
            out.extend(geared_tuned_claims(rows));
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
        if let Some(rows) = &self.geared_tuned {
            s += &geared_tuned_section(rows, size.subjects);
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
        + geared_cases().len() * size.subjects * pair
        + size.subjects * pair
        + patients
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
