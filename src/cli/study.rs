//! `testbed study experiment` (the paper's experiment as a virtual cohort)
//! and `testbed report` (every claim of the paper beside the testbed's).

use std::path::PathBuf;

use clap::Subcommand;

use crate::control::LadrcGains;
use crate::output::OutDir;
use crate::scenario::ControllerName;
use crate::Error;

use super::{jobs, load_or, model_of};

/// `--reading`.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ReadingArg {
    /// A torque, through an ideal current loop.
    Torque,
    /// The drive's voltage, unscaled.
    Voltage,
    /// Both, torque first.
    Both,
}

/// `testbed study ...`.
#[derive(Subcommand)]
pub enum StudyCommand {
    /// The paper's human experiment as a virtual cohort: subjects x trials,
    /// TSC-LADRC and TSC with Table 1's gains, paired t-tests.
    Experiment(ExperimentArgs),
    /// The paper's future work on virtual patients: fixed ωo, the adaptive
    /// law (tsc-ladrc-aan) and TSC across spasticity grades x effort
    /// levels, paired over the same subjects.
    Patients(PatientsArgs),
}

#[derive(clap::Args)]
pub struct PatientsArgs {
    /// Scenario TOML with [patient] and [cohort] [default:
    /// scenarios/study-patients.toml, embedded].
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Set a scenario key over the scenario's: KEY=VALUE with KEY a dotted
    /// key of docs/scenarios.md (`human.height_m=1.8`; `KEY[i]` one entry
    /// of a pair) and VALUE a TOML value; repeatable, checked as a scenario
    /// file is.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Exoskeleton URDF [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// Patient presets, comma-separated [default: healthy, mas-1, mas-1+,
    /// mas-2, mas-3].
    #[arg(long, value_name = "PRESET,...", value_delimiter = ',')]
    pub grades: Vec<String>,
    /// Effort levels, fractions of a healthy person's torque in [-1, 1],
    /// comma-separated, at most 8 [default: 0, 0.3, 0.6].
    #[arg(long, value_name = "X,...", value_delimiter = ',', value_parser = super::bounds::within(-1.0, 1.0, ""))]
    pub efforts: Vec<f64>,
    /// Subjects drawn from [cohort], one trial each [default: 6].
    #[arg(long, value_name = "N", value_parser = super::bounds::count(2, 1000))]
    pub subjects: Option<usize>,
    /// The controllers: the first is the fixed bandwidth and the second
    /// the adaptive law that the claims compare [default:
    /// tsc-ladrc,tsc-ladrc-aan,tsc].
    #[arg(long, value_name = "A,B,...", value_delimiter = ',', value_parser = super::controller_arg(false))]
    pub controllers: Vec<super::ControllerArg>,
    /// Output directory: patients.csv, patients.json,
    /// patients-assistance.png [default: patients].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Threads [default: all cores].
    #[arg(long, value_name = "N", value_parser = super::bounds::JOBS)]
    pub jobs: Option<usize>,
}

#[derive(clap::Args)]
pub struct ExperimentArgs {
    /// Scenario TOML with a [cohort] section [default:
    /// scenarios/study-experiment.toml, embedded].
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Set a scenario key over the scenario's: KEY=VALUE with KEY a dotted
    /// key of docs/scenarios.md (`human.height_m=1.8`; `KEY[i]` one entry
    /// of a pair) and VALUE a TOML value; repeatable, checked as a scenario
    /// file is.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Exoskeleton URDF [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// Virtual subjects [default: 6, as the paper].
    #[arg(long, value_name = "N", value_parser = super::bounds::count(1, crate::study::pair::MAX_SUBJECTS))]
    pub subjects: Option<usize>,
    /// Trials per subject and controller [default: 5, as the paper].
    #[arg(long, value_name = "N", value_parser = super::bounds::count(1, crate::study::pair::MAX_TRIALS))]
    pub trials: Option<usize>,
    /// Output directory: experiment.csv, experiment.json, experiment-bars.png
    /// [default: experiment].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Threads [default: all cores].
    #[arg(long, value_name = "N", value_parser = super::bounds::JOBS)]
    pub jobs: Option<usize>,
    /// The two controllers compared, paired on every subject-trial: the
    /// claims are about the first, the second is the baseline [default:
    /// tsc-ladrc,tsc, the paper's pair; not with --actuator].
    #[arg(long, value_name = "A,B", value_delimiter = ',', value_parser = super::controller_arg(false), conflicts_with = "actuator")]
    pub controllers: Vec<super::ControllerArg>,
    /// Run the study with a motor and gear at each joint instead (a
    /// `actuators/*.toml` motor preset, e.g. ec90-flat-90w-24v), over
    /// --gear-ratio and --reading: the sensitivity table,
    /// DIR/experiment-sensitivity.csv and .json.
    #[arg(long, value_name = "PRESET")]
    pub actuator: Option<String>,
    /// Gear ratios N of the sensitivity, comma-separated, at most 16 (with
    /// --actuator).
    #[arg(long, value_name = "N,...", value_delimiter = ',', default_value = "25,50,100,160", value_parser = super::bounds::within(1.0, 1000.0, ""), requires = "actuator")]
    pub gear_ratio: Vec<f64>,
    /// Gear efficiency η (with --actuator).
    #[arg(long, value_name = "X", default_value_t = 0.8, value_parser = super::bounds::above(0.0, 1.0, ""), requires = "actuator")]
    pub efficiency: f64,
    /// What the rig's command was (with --actuator): a torque through an
    /// ideal current loop, the controller's output applied as the drive's
    /// voltage unscaled, or both.
    #[arg(long, value_enum, default_value_t = ReadingArg::Both, requires = "actuator")]
    pub reading: ReadingArg,
}

#[derive(clap::Args)]
pub struct ReportArgs {
    /// Output directory [default: report].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// A reduced size for CI: 10 s runs, ωo 10/35/60, 2 subjects x 2 trials.
    #[arg(long)]
    pub quick: bool,
    /// Controllers to run in the paper's simulation beside TSC-LADRC and
    /// TSC (a registered one of yours, say), comma-separated: tabulated in
    /// report.md, judged by no claim.
    #[arg(long, value_name = "NAME,...", value_delimiter = ',', value_parser = super::controller_arg(false))]
    pub controller: Vec<super::ControllerArg>,
    /// Threads [default: all cores].
    #[arg(long, value_name = "N", value_parser = super::bounds::JOBS)]
    pub jobs: Option<usize>,
}

/// `--controllers A,B`: two different registered controllers, else the
/// paper's pair.
fn pair_of(args: &ExperimentArgs) -> Result<[ControllerName; 2], Error> {
    let names = super::named("--controllers", &args.controllers)?;
    match names.as_slice() {
        [] => Ok(crate::study::cohort::PAPER_PAIR),
        [a, b] if a != b => Ok([a.clone(), b.clone()]),
        _ => Err(Error::Usage(format!(
            "--controllers {}: two different controllers, the one the claims are about and its baseline (e.g. tsc-ladrc,tsc)",
            names.iter().map(|n| n.name()).collect::<Vec<_>>().join(",")
        ))),
    }
}

/// `testbed study experiment`.
pub fn experiment(args: ExperimentArgs) -> Result<(), Error> {
    use crate::study::cohort;
    let (sc, model) = load_or(
        args.scenario.as_deref(),
        args.urdf.as_deref(),
        &args.set,
        cohort::embedded_scenario,
    )?;
    let (subjects, trials) = (args.subjects.unwrap_or(6), args.trials.unwrap_or(5));
    crate::study::pair::check_size(subjects, trials, ["--subjects", "--trials"])?;
    let jobs = jobs(args.jobs)?;
    let pair = pair_of(&args)?;
    let dir = OutDir::create_probed(
        args.out
            .clone()
            .unwrap_or_else(|| PathBuf::from("experiment")),
    )?;
    let [a, b] = pair.clone().map(|c| crate::study::cohort::label(&c));
    outln!(
        "study experiment | scenario {} | {} x {} x {a}, {b} | plant {}",
        sc.name,
        crate::words::count(subjects, "subject", "subjects"),
        crate::words::count(trials, "trial", "trials"),
        sc.plant.kind.name()
    );
    let drawn = cohort::draw(&sc.cohort, subjects, trials);
    if let Some(preset) = &args.actuator {
        let drawn = cohort::DrawnCohort {
            subjects,
            trials_per_subject: trials,
            trials: &drawn,
        };
        return sensitivity(&args, preset, &sc, &model, drawn, &dir, jobs);
    }
    // Ctrl-C, SIGTERM, SIGHUP: no further trial begins; what finished is
    // summarised and written.
    let operator = super::operator_stop()?;
    let (results, not_run) = cohort::run_trials_until(
        &sc,
        &model,
        &drawn,
        &crate::study::pair::Registered(pair.clone()),
        jobs,
        &operator,
    )?;
    let summary = cohort::summarize(&sc.cohort, subjects, trials, &pair, &results);
    outln!();
    out!("{}", cohort::table(&summary));
    outln!();
    outln!(
        "mean ± standard error over the {} of {} subject-trials in which both runs completed; t, p: paired t-test {a} − {b} over the subjects' means (two-sided, Student's t, n = subj.: a subject's trials are not independent); p (trials): the same over the subject-trials, for comparison only; holds: {a} lower with p < 0.05 (subjects) over at least half the trials",
        summary.metrics[0].pairs,
        subjects * trials,
    );
    if summary.stopped_runs > 0 {
        outln!(
            "{} stopped early: {a} {}, {b} {} (safety stops; see experiment.csv)",
            crate::words::count(summary.stopped_runs, "subject-trial", "subject-trials"),
            summary.stopped[0],
            summary.stopped[1]
        );
    }
    dir.write("experiment.csv", cohort::csv(&pair, &results))?;
    dir.write("experiment.json", super::pretty_json(&summary) + "\n")?;
    dir.write_with("experiment-bars.png", |png| {
        crate::study::report::experiment_bars(png, &summary)
    })?;
    outln!(
        "wrote {0}/experiment.csv, experiment.json, experiment-bars.png",
        dir.path().display()
    );
    if let (Some(req), false) = (operator.request(), not_run.is_empty()) {
        let what = format!(
            "{} of {} subject-trials finished, summarised and written; {} did not run",
            results.len(),
            results.len() + not_run.len(),
            not_run.len()
        );
        return Err(super::stopped_by(req, what));
    }
    Ok(())
}

/// `testbed report`.
pub fn report(args: ReportArgs) -> Result<(), Error> {
    use crate::study::report::{build_until, Size};
    let size = if args.quick { Size::QUICK } else { Size::FULL };
    let jobs = jobs(args.jobs)?;
    let dir = OutDir::create_probed(args.out.clone().unwrap_or_else(|| PathBuf::from("report")))?;
    let model = model_of(None)?;
    outln!(
        "report{} | the paper's simulation (loads I-III, analytic and rapier), the ωo sweep, the experiment study ({} x {})",
        if args.quick { " --quick" } else { "" },
        size.subjects,
        size.trials
    );
    // Ctrl-C, SIGTERM, SIGHUP: no further run begins; the sections that
    // finished are written, with their claims.
    let operator = super::operator_stop()?;
    let beside = super::named("--controller", &args.controller)?;
    let r = build_until(&model, &size, jobs, &dir, &beside, &operator)?;
    outln!();
    for (i, c) in r.claims.iter().enumerate() {
        outln!(
            "{:>2}. [{}] {}: {}",
            i + 1,
            c.verdict.text(),
            c.claim,
            c.testbed
        );
    }
    outln!();
    if let Some(req) = operator.request().filter(|_| !r.unfinished.is_empty()) {
        outln!("wrote {}/report.md", dir.path().display());
        let what = format!(
            "the report's finished sections and their claims are in report.md; did not finish: {}",
            r.unfinished.join(", ")
        );
        return Err(super::stopped_by(req, what));
    }
    outln!(
        "wrote {0}/report.md, omega-o-sweep.png, experiment-bars.png, experiment.csv",
        dir.path().display()
    );
    Ok(())
}

/// `study experiment --actuator`: the sensitivity table over gear ratios
/// and readings.
fn sensitivity(
    args: &ExperimentArgs,
    preset: &str,
    sc: &crate::scenario::Scenario,
    model: &crate::model::ExoModel,
    drawn: crate::study::cohort::DrawnCohort,
    dir: &OutDir,
    jobs: usize,
) -> Result<(), Error> {
    use crate::study::sensitivity::{self as sens, DriveTrainCase, Reading};
    let readings: &[Reading] = match args.reading {
        ReadingArg::Torque => &[Reading::Torque],
        ReadingArg::Voltage => &[Reading::Voltage],
        ReadingArg::Both => &[Reading::Torque, Reading::Voltage],
    };
    if args.gear_ratio.is_empty() || args.gear_ratio.len() > 16 {
        return Err(Error::Usage(format!(
            "--gear-ratio: give 1 to 16 ratios, comma-separated (got {})",
            args.gear_ratio.len()
        )));
    }
    let cases = DriveTrainCase::grid(preset, &args.gear_ratio, args.efficiency, readings);
    outln!(
        "drive train: {preset}, gear ratios {:?}, η {}, readings {}; Table 1's b = {:?} (TSC-LADRC)",
        args.gear_ratio,
        args.efficiency,
        readings
            .iter()
            .map(|r| r.name())
            .collect::<Vec<_>>()
            .join(", "),
        sc.params::<LadrcGains>(&ControllerName::TSC_LADRC)?.b
    );
    // Ctrl-C, SIGTERM, SIGHUP: no further drive train begins; the rows
    // that finished are tabulated and written.
    let operator = super::operator_stop()?;
    let progress = |c: &DriveTrainCase, s: &crate::study::cohort::StudySummary| {
        eprintln!(
            "  {} N = {}: {} of {} pairs complete",
            c.reading.name(),
            c.gear_ratio,
            s.metrics.first().map_or(0, |m| m.pairs),
            s.subjects * s.trials
        );
    };
    let (rows, not_run) = sens::run_until(sc, model, &cases, drawn, jobs, progress, &operator)?;
    outln!();
    out!("{}", sens::table(&rows));
    outln!();
    outln!(
        "L: TSC-LADRC, T: TSC; means over the complete pairs; p: paired t-test over the subjects' means (two-sided); holds: TSC-LADRC lower with p < 0.05 over at least half the trials; b = 1 / J_eff (exo M diagonal at the hanging pose + N² J_r)"
    );
    dir.write("experiment-sensitivity.csv", sens::csv(&rows))?;
    dir.write(
        "experiment-sensitivity.json",
        super::pretty_json(&rows) + "\n",
    )?;
    outln!(
        "wrote {0}/experiment-sensitivity.csv, experiment-sensitivity.json",
        dir.path().display()
    );
    if let (Some(req), false) = (operator.request(), not_run.is_empty()) {
        let names: Vec<String> = not_run
            .iter()
            .map(|c| format!("{} N = {}", c.reading.name(), c.gear_ratio))
            .collect();
        let what = format!(
            "{} of {} drive trains finished, tabulated and written; not run: {}",
            rows.len(),
            rows.len() + not_run.len(),
            names.join(", ")
        );
        return Err(super::stopped_by(req, what));
    }
    Ok(())
}

/// `testbed study patients`.
pub fn patients(args: PatientsArgs) -> Result<(), Error> {
    use crate::study::patients;
    let (sc, model) = load_or(
        args.scenario.as_deref(),
        args.urdf.as_deref(),
        &args.set,
        patients::embedded_scenario,
    )?;
    let mut grid = patients::Grid::full();
    if !args.grades.is_empty() {
        grid.grades = args.grades.clone();
        let mut seen = std::collections::BTreeSet::new();
        grid.grades.retain(|g| seen.insert(g.clone()));
    }
    if !args.efforts.is_empty() {
        if args.efforts.len() > 8 {
            return Err(Error::Usage(format!(
                "--efforts: at most 8 levels, got {}",
                args.efforts.len()
            )));
        }
        grid.efforts = args.efforts.clone();
        let mut seen = Vec::new();
        grid.efforts.retain(|e| {
            let new = !seen.contains(e);
            seen.push(*e);
            new
        });
    }
    if let Some(n) = args.subjects {
        grid.subjects = n;
    }
    if !args.controllers.is_empty() {
        grid.controllers = super::named("--controllers", &args.controllers)?;
    }
    for g in &grid.grades {
        patients::graded(&sc, g, 0.0)?;
    }
    let dir = OutDir::create_probed(
        args.out
            .clone()
            .unwrap_or_else(|| PathBuf::from("patients")),
    )?;
    let names: Vec<&str> = grid.controllers.iter().map(|c| c.name()).collect();
    outln!(
        "study patients | scenario {} | {} x {} x {} x {} | plant {}",
        sc.name,
        crate::words::count(grid.grades.len(), "grade", "grades"),
        crate::words::count(grid.efforts.len(), "effort", "efforts"),
        crate::words::count(grid.subjects, "subject", "subjects"),
        names.join(", "),
        sc.plant.kind.name()
    );
    let operator = super::operator_stop()?;
    let (cells, not_run) = patients::run_until(&sc, &model, &grid, jobs(args.jobs)?, &operator)?;
    let study = patients::summarize(&grid, &cells);
    outln!();
    out!("{}", patients::table(&study));
    outln!();
    outln!("means over the subjects (complete runs); max|e| h/k: the worst settled max |e|; W: positive work per gait cycle; assist: robot / (robot + patient) positive work");
    if study.claims.is_empty() {
        outln!("no claim: the claims compare the first two controllers");
    } else {
        outln!("the adaptive law ({}) against the fixed bandwidth ({}), per grade; holds: assistance lower by at least {:.2} with p < 0.05 (paired over the subjects, each the mean over the efforts; no correction for the grades' number), the adaptive law's max |e| within 0.02 / 0.04 rad, no stop", names[1], names[0], patients::MIN_ASSISTANCE_DROP);
        out!("{}", patients::claim_lines(&study));
        outln!("by the person's measures: W→P the robot's positive work into the person through the attachment, W vol 1 / N the person's voluntary positive work in the first / last whole gait cycle clear of the effort's ramps (the second / the second-to-last; with 3 cycles both the middle one, and no test), assist P: W→P / (W→P + voluntary); differences paired over the subjects (each the mean over the efforts above 0)");
        out!("{}", patients::person_lines(&study));
    }
    dir.write("patients.csv", patients::csv(&grid, &cells))?;
    dir.write("patients.json", super::pretty_json(&study) + "\n")?;
    dir.write_with("patients-assistance.png", |png| {
        patients::assistance_png(png, &study)
    })?;
    outln!(
        "wrote {0}/patients.csv, patients.json, patients-assistance.png",
        dir.path().display()
    );
    if let (Some(req), true) = (operator.request(), not_run > 0) {
        let what = format!(
            "{} of {} runs (subject × grade) finished, summarised and written; {not_run} did not run",
            cells.len(),
            cells.len() + not_run
        );
        return Err(super::stopped_by(req, what));
    }
    Ok(())
}
