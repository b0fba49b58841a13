//! `testbed`: the command-line front end of exo-testbed.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use exo_testbed::control::ControllerKind;
use exo_testbed::experiment::run_scenario;
use exo_testbed::model::ExoModel;
use exo_testbed::plant::LoadCase;
use exo_testbed::report::{table, write_outputs, Summary};
use exo_testbed::scenario::{PlantKind, Scenario};
use exo_testbed::Error;

/// Testbed for lower-limb rehabilitation exoskeleton controllers
/// (TSC-LADRC of Peng, Zhou & Song 2022, and baselines).
#[derive(Parser)]
#[command(name = "testbed", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run controllers on a scenario and print their tracking metrics.
    Run(RunArgs),
}

#[derive(clap::Args, Default)]
struct RunArgs {
    /// Exoskeleton URDF [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    urdf: Option<PathBuf>,
    /// Plant backend [default: the scenario's].
    #[arg(long, value_enum)]
    plant: Option<PlantKind>,
    /// Controller to run; `all` runs every controller on identical
    /// disturbances and noise [default: the scenario's list].
    #[arg(long, value_enum)]
    controller: Option<ControllerArg>,
    /// The paper's load case, τL = A·[cos(0.4πt); sin(0.4πt)], A = 5/10/15 N·m
    /// [default: the scenario's].
    #[arg(long, value_enum)]
    load: Option<LoadCase>,
    /// Scenario TOML [default: scenarios/default.toml, embedded].
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Gait reference, OpenSim .mot or .csv [default: the scenario's, else
    /// the shipped data/normal_gait.mot].
    #[arg(long, value_name = "FILE")]
    reference: Option<PathBuf>,
    /// Write DIR/summary.json and DIR/run-<controller>.csv.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

#[derive(Clone, Copy, ValueEnum)]
enum ControllerArg {
    TscLadrc,
    Tsc,
    Pid,
    All,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Run(args) => run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(if e.is_input_error() { 2 } else { 1 })
        }
    }
}

fn run(args: RunArgs) -> Result<(), Error> {
    let mut sc = match &args.scenario {
        Some(p) => Scenario::from_file(p)?,
        None => Scenario::embedded_default()?,
    };
    if let Some(p) = args.plant {
        sc.plant.kind = p;
        // An explicit --plant analytic runs what that plant can model, and
        // says what it leaves out; a scenario file that asks for both is an
        // error (Scenario::check_plant).
        if p == PlantKind::Analytic && (sc.human.is_some() || sc.contact.enabled) {
            eprintln!(
                "note: the analytic plant has no human limb and no ground: this run leaves out the scenario's [human] and [contact]"
            );
            sc.human = None;
            sc.contact.enabled = false;
        }
    }
    if let Some(l) = args.load {
        sc.disturbance.load = l;
    }
    let controllers: Vec<ControllerKind> = match args.controller {
        None => sc.controllers.clone(),
        Some(ControllerArg::All) => ControllerKind::ALL.to_vec(),
        Some(ControllerArg::TscLadrc) => vec![ControllerKind::TscLadrc],
        Some(ControllerArg::Tsc) => vec![ControllerKind::Tsc],
        Some(ControllerArg::Pid) => vec![ControllerKind::Pid],
    };
    let model = match &args.urdf {
        Some(p) => ExoModel::from_urdf_file(p)?,
        None => ExoModel::embedded()?,
    };
    let (recording, reference) = sc.load_reference(args.reference.as_deref())?;

    let runs = run_scenario(&sc, &model, &reference, &controllers)?;

    let p = &model.params;
    println!(
        "scenario {} | plant {} | load {} | {:.1} s at h = {} s",
        sc.name,
        sc.plant.kind.name(),
        sc.disturbance.load.name(),
        reference.duration(),
        sc.time.sample_time
    );
    println!(
        "model {}: m1 {:.3} kg, m2 {:.3} kg (foot lumped), l1 {:.3} m, d1 {:.3} m, d2 {:.3} m; plant masses x{:?}",
        model.source_name, p.m1, p.m2, p.l1, p.d1, p.d2, sc.plant.mass_scale
    );
    let fit = if reference.is_periodic() {
        format!(
            "periodic Fourier fit, {} harmonics, residual {:.2e}/{:.2e} rad",
            sc.reference.harmonics,
            reference.fit_rms()[0],
            reference.fit_rms()[1]
        )
    } else {
        "non-periodic spline over its own span".to_string()
    };
    println!("reference {}: {}", recording.source_name, fit);
    println!(
        "max|e| settled: after the first {} s",
        sc.time.settle_window
    );
    println!();
    print!("{}", table(&runs));
    if let Some(dir) = &args.out {
        let summary = Summary::new(
            &sc.name,
            sc.plant.kind.name(),
            sc.disturbance.load.name(),
            &runs,
        );
        write_outputs(dir, &summary, &runs)?;
        println!();
        println!(
            "wrote {}/summary.json and {} run CSV(s)",
            dir.display(),
            runs.len()
        );
    }
    Ok(())
}
