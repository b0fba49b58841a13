//! `testbed study experiment` (the paper's experiment as a virtual cohort)
//! and `testbed report` (every claim of the paper beside the testbed's).

use std::path::PathBuf;

use clap::Subcommand;

use exo_testbed::output::OutDir;
use exo_testbed::Error;

use super::{jobs, load_or, model_of};

/// `testbed study ...`.
#[derive(Subcommand)]
pub enum StudyCommand {
    /// The paper's human experiment as a virtual cohort: subjects x trials,
    /// TSC-LADRC and TSC with Table 1's gains, paired t-tests.
    Experiment(ExperimentArgs),
}

#[derive(clap::Args)]
pub struct ExperimentArgs {
    /// Scenario TOML with a [cohort] section [default:
    /// scenarios/study-experiment.toml, embedded].
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Exoskeleton URDF [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// Virtual subjects [default: 6, as the paper].
    #[arg(long, value_name = "N")]
    pub subjects: Option<usize>,
    /// Trials per subject and controller [default: 5, as the paper].
    #[arg(long, value_name = "N")]
    pub trials: Option<usize>,
    /// Output directory: experiment.csv, experiment.json, experiment-bars.png
    /// [default: experiment].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Threads [default: all cores].
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
}

#[derive(clap::Args)]
pub struct ReportArgs {
    /// Output directory [default: report].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// A reduced size for CI: 10 s runs, ωo 10/35/60, 2 subjects x 2 trials.
    #[arg(long)]
    pub quick: bool,
    /// Threads [default: all cores].
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
}

/// `testbed study experiment`.
pub fn experiment(args: ExperimentArgs) -> Result<(), Error> {
    use exo_testbed::study::cohort;
    let (sc, model) = load_or(
        args.scenario.as_deref(),
        args.urdf.as_deref(),
        cohort::embedded_scenario,
    )?;
    let (subjects, trials) = (args.subjects.unwrap_or(6), args.trials.unwrap_or(5));
    if subjects == 0 || trials == 0 || subjects * trials < 2 {
        return Err(Error::Usage(format!(
            "--subjects {subjects} --trials {trials}: a paired t-test needs at least 2 subject-trials"
        )));
    }
    let jobs = jobs(args.jobs)?;
    let dir = OutDir::create(
        args.out
            .clone()
            .unwrap_or_else(|| PathBuf::from("experiment")),
    )?;
    println!(
        "study experiment | scenario {} | {subjects} subjects x {trials} trials x TSC-LADRC, TSC | plant {}",
        sc.name,
        sc.plant.kind.name()
    );
    let drawn = cohort::draw(&sc.cohort, subjects, trials);
    let results = cohort::run_trials(&sc, &model, &drawn, jobs)?;
    let summary = cohort::summarize(&sc.cohort, subjects, trials, &results);
    println!();
    print!("{}", cohort::table(&summary));
    println!();
    println!(
        "mean ± standard error over the {} of {} subject-trials in which both runs completed; paired t-test TSC-LADRC − TSC (two-sided, Student's t); holds: TSC-LADRC lower with p < 0.05 over at least half the trials",
        summary.metrics[0].pairs,
        subjects * trials,
    );
    if summary.stopped_runs > 0 {
        println!(
            "{} subject-trial(s) stopped early: TSC-LADRC {}, TSC {} (safety stops; see experiment.csv)",
            summary.stopped_runs, summary.stopped_tsc_ladrc, summary.stopped_tsc
        );
    }
    dir.write("experiment.csv", cohort::csv(&results))?;
    dir.write(
        "experiment.json",
        serde_json::to_string_pretty(&summary).expect("plain data") + "\n",
    )?;
    dir.write_with("experiment-bars.png", |png| {
        exo_testbed::study::report::experiment_bars(png, &summary)
    })?;
    println!(
        "wrote {0}/experiment.csv, experiment.json, experiment-bars.png",
        dir.path().display()
    );
    Ok(())
}

/// `testbed report`.
pub fn report(args: ReportArgs) -> Result<(), Error> {
    use exo_testbed::study::report::{build, Size};
    let size = if args.quick { Size::QUICK } else { Size::FULL };
    let jobs = jobs(args.jobs)?;
    let dir = OutDir::create(args.out.clone().unwrap_or_else(|| PathBuf::from("report")))?;
    let model = model_of(None)?;
    println!(
        "report{} | the paper's simulation (loads I-III, analytic and rapier), the ωo sweep, the experiment study ({} x {})",
        if args.quick { " --quick" } else { "" },
        size.subjects,
        size.trials
    );
    let r = build(&model, &size, jobs, &dir)?;
    println!();
    for (i, c) in r.claims.iter().enumerate() {
        println!(
            "{:>2}. [{}] {}: {}",
            i + 1,
            c.verdict.text(),
            c.claim,
            c.testbed
        );
    }
    println!();
    println!(
        "wrote {0}/report.md, omega-o-sweep.png, experiment-bars.png, experiment.csv",
        dir.path().display()
    );
    Ok(())
}
