//! `testbed`: the command-line front end of exo-testbed.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use exo_testbed::control::ControllerKind;
use exo_testbed::experiment::run_scenario_with_poses;
use exo_testbed::model::ExoModel;
use exo_testbed::plant::LoadCase;
use exo_testbed::record::{record_every, write_run, RunRecording};
use exo_testbed::report::{table, write_outputs, Summary};
use exo_testbed::scenario::{PlantKind, Scenario};
use exo_testbed::validate::{params_from_file, Tolerances};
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
    /// Check the analytic two-link model (eq. 3-5) against the rapier model
    /// of the same URDF. Exit code 0: all checks pass; 1: a check failed;
    /// 2: bad input.
    Validate(ValidateArgs),
    /// Read a `.rrd` recording back with rerun's decoder and print its ids,
    /// entities, time range and stored run summary. Exit code 2: the file
    /// is not a complete recording.
    Inspect(InspectArgs),
}

#[derive(clap::Args)]
struct InspectArgs {
    /// The recording.
    #[arg(value_name = "FILE.rrd")]
    file: PathBuf,
    /// Print JSON instead of the table.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct ValidateArgs {
    /// Exoskeleton URDF [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    urdf: Option<PathBuf>,
    /// Hand-written analytic parameters (TOML: m1 m2 l1 l2 d1 d2 i1 i2)
    /// instead of the ones derived from the URDF.
    #[arg(long, value_name = "FILE.toml")]
    params: Option<PathBuf>,
    /// Override a bound, e.g. `--tolerance gravity=0.005` (repeatable).
    /// Checks: mass_matrix, gravity, coriolis, passive_swing, multisine,
    /// closed_loop.
    #[arg(long, value_name = "NAME=VALUE")]
    tolerance: Vec<String>,
    /// Write DIR/validate.json, DIR/passive-swing.csv, DIR/multisine.csv and
    /// DIR/passive-swing.png.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the report as JSON instead of the table.
    #[arg(long)]
    json: bool,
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
    /// Write DIR/summary.json, DIR/run-<controller>.csv and (unless
    /// --no-record or --record) DIR/run-<controller>.rrd.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write the Rerun recording to FILE.rrd; with several controllers,
    /// FILE-<controller>.rrd for each.
    #[arg(long, value_name = "FILE.rrd", conflicts_with = "no_record")]
    record: Option<PathBuf>,
    /// Write no recording.
    #[arg(long)]
    no_record: bool,
    /// Samples per second of simulated time in the recording; must divide
    /// the control rate [default: 100].
    #[arg(long, value_name = "HZ")]
    record_hz: Option<f64>,
    /// Stretch the reference's time axis by X (2: half speed, twice as
    /// long) [default: the scenario's reference.time_scale].
    #[arg(long, value_name = "X")]
    time_scale: Option<f64>,
}

#[derive(Clone, Copy, ValueEnum)]
enum ControllerArg {
    TscLadrc,
    Tsc,
    Pid,
    /// Zero torque: the passive leg.
    Zero,
    All,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Run(args) => run(args).map(|()| true),
        Command::Validate(args) => validate(args),
        Command::Inspect(args) => inspect(args).map(|()| true),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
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
    if let Some(x) = args.time_scale {
        if !(x.is_finite() && x > 0.0) {
            return Err(Error::Usage(format!(
                "--time-scale {x}: must be a finite number > 0"
            )));
        }
        sc.reference.time_scale = x;
    }
    let controllers: Vec<ControllerKind> = match args.controller {
        None => sc.controllers.clone(),
        Some(ControllerArg::All) => ControllerKind::ALL.to_vec(),
        Some(ControllerArg::TscLadrc) => vec![ControllerKind::TscLadrc],
        Some(ControllerArg::Tsc) => vec![ControllerKind::Tsc],
        Some(ControllerArg::Pid) => vec![ControllerKind::Pid],
        Some(ControllerArg::Zero) => vec![ControllerKind::Zero],
    };
    let model = match &args.urdf {
        Some(p) => ExoModel::from_urdf_file(p)?,
        None => ExoModel::embedded()?,
    };
    let (recording, reference) = sc.load_reference(args.reference.as_deref())?;
    let rrd_paths = recording_paths(&args, &controllers)?;
    let every = if rrd_paths.is_empty() && args.record_hz.is_none() {
        0
    } else {
        record_every(sc.time.sample_time, args.record_hz.unwrap_or(100.0)).map_err(Error::Usage)?
    };

    let runs = run_scenario_with_poses(
        &sc,
        &model,
        &reference,
        &controllers,
        if rrd_paths.is_empty() { 0 } else { every },
    )?;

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
    let safety = &sc.safety;
    println!(
        "safety monitor {}; soft start {} s, soft stop {} s (metrics cover the trajectory only)",
        if safety.enabled {
            "on (URDF angle, speed and effort limits, NaN, e-stop)"
        } else {
            "off"
        },
        safety.soft_start,
        safety.soft_stop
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
    if rrd_paths.is_empty() && !args.no_record {
        println!();
        println!("no recording written: add --record run.rrd (or --out DIR) for the Rerun viewer");
    }
    if !rrd_paths.is_empty() {
        let ctx = RunRecording {
            model: &model,
            scenario: &sc,
            every,
        };
        for (run, path) in runs.iter().zip(&rrd_paths) {
            let summary = Summary::new(
                &sc.name,
                sc.plant.kind.name(),
                sc.disturbance.load.name(),
                std::slice::from_ref(run),
            );
            let json = serde_json::to_string_pretty(&summary).expect("summary is plain data");
            write_run(path, &ctx, run, &json)?;
            let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
            println!(
                "wrote {} ({:.1} kB, {} Hz); open it with: rerun {}",
                path.display(),
                bytes as f64 / 1e3,
                1.0 / (sc.time.sample_time * every as f64),
                path.display()
            );
        }
    }
    // A stopped run is kept (above) and still ends the command with code 1.
    let stopped: Vec<(&'static str, String)> = runs
        .iter()
        .filter_map(|r| Some((r.controller.name(), r.stop.as_ref()?.to_string())))
        .collect();
    if !stopped.is_empty() {
        return Err(Error::Stopped(stopped));
    }
    Ok(())
}

/// Where `testbed run` writes its recordings, one per controller:
/// `--record FILE.rrd` (FILE-<controller>.rrd for several), else
/// `--out DIR` as DIR/run-<controller>.rrd, else none.
fn recording_paths(args: &RunArgs, controllers: &[ControllerKind]) -> Result<Vec<PathBuf>, Error> {
    if args.no_record {
        return Ok(vec![]);
    }
    if let Some(file) = &args.record {
        let parent = file.parent().filter(|p| !p.as_os_str().is_empty());
        if let Some(dir) = parent.filter(|p| !p.is_dir()) {
            return Err(Error::Usage(format!(
                "--record {}: directory {} does not exist",
                file.display(),
                dir.display()
            )));
        }
        if controllers.len() == 1 {
            return Ok(vec![file.clone()]);
        }
        let stem = file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "run".into());
        return Ok(controllers
            .iter()
            .map(|c| file.with_file_name(format!("{stem}-{}.rrd", c.name())))
            .collect());
    }
    Ok(match &args.out {
        Some(dir) => controllers
            .iter()
            .map(|c| dir.join(format!("run-{}.rrd", c.name())))
            .collect(),
        None => vec![],
    })
}

/// `testbed inspect`.
fn inspect(args: InspectArgs) -> Result<(), Error> {
    let report = exo_testbed::record::inspect(&args.file)?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).expect("inspection is plain data")
        );
    } else {
        print!("{}", report.table());
    }
    Ok(())
}

/// `testbed validate`: Ok(true) when every check passes.
fn validate(args: ValidateArgs) -> Result<bool, Error> {
    let mut tol = Tolerances::default();
    for t in &args.tolerance {
        tol.set(t).map_err(|e| Error::Usage(e.to_string()))?;
    }
    let model = match &args.urdf {
        Some(p) => ExoModel::from_urdf_file(p)?,
        None => ExoModel::embedded()?,
    };
    let (params, source) = match &args.params {
        Some(p) => (params_from_file(p)?, p.display().to_string()),
        None => (
            model.params,
            format!("{} (two-link lumping)", model.source_name),
        ),
    };
    let report = exo_testbed::validate::validate(&model, &params, &source, &tol)?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).expect("report is plain data")
        );
    } else {
        println!(
            "validate {} against rapier; analytic parameters: {source}",
            model.source_name
        );
        println!();
        print!("{}", report.table());
        let failed: Vec<&str> = report
            .checks
            .iter()
            .filter(|c| !c.pass)
            .map(|c| c.name)
            .collect();
        println!();
        if failed.is_empty() {
            println!("all checks pass");
        } else {
            println!("FAILED: {}", failed.join(", "));
        }
    }
    if let Some(dir) = &args.out {
        let out = |path: &std::path::Path, e: std::io::Error| Error::Output {
            path: path.display().to_string(),
            error: e,
        };
        std::fs::create_dir_all(dir).map_err(|e| out(dir, e))?;
        let write = |name: &str, text: String| {
            let p = dir.join(name);
            std::fs::write(&p, text).map_err(|e| out(&p, e))
        };
        write(
            "validate.json",
            serde_json::to_string_pretty(&report).expect("report is plain data") + "\n",
        )?;
        write("passive-swing.csv", report.passive_swing.csv())?;
        write("multisine.csv", report.multisine.csv())?;
        let png = dir.join("passive-swing.png");
        exo_testbed::plot::trajectory_png(
            &png,
            "Passive swing, 2 s: analytic vs rapier",
            &report.passive_swing,
        )
        .map_err(|e| out(&png, std::io::Error::other(e)))?;
        if !args.json {
            println!(
                "wrote {}/validate.json, passive-swing.csv, multisine.csv, passive-swing.png",
                dir.display()
            );
        }
    }
    Ok(report.all_pass())
}
