//! `testbed`: the command-line front end of exo-testbed.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use exo_testbed::model::ExoModel;
use exo_testbed::record::{record_every, write_run, RunRecording};
use exo_testbed::reference::GaitReference;
use exo_testbed::scenario::ControllerKind;
use exo_testbed::scenario::LoadCase;
use exo_testbed::scenario::{PlantKind, Scenario};
use exo_testbed::setup::run_scenario_with_poses;
use exo_testbed::summary::{table, write_outputs, Summary};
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
    /// Drive a rig over UDP (docs/rig-protocol.md) with one controller, the
    /// same loop and safety monitor as `run`, in real time. Exit code 0:
    /// complete; 1: stopped by a fault (named); 2: bad input.
    Deploy(DeployArgs),
    /// Emulate a rig: the scenario's plant in real time behind the rig
    /// protocol, with injected faults. Serves one deploy session and ends
    /// when the host has been silent for 1 s, or after --duration.
    RigEmulator(EmulatorArgs),
    /// Run a scenario over the cartesian product of --param values, on all
    /// cores; write DIR/sweep.csv (or DIR/sweep.K-of-N.csv with --shard)
    /// and plots.
    Sweep(SweepArgs),
    /// Join sweep shards (sweep.K-of-N.csv) into the sweep.csv an unsharded
    /// sweep writes.
    Merge(MergeArgs),
    /// Studies of many runs.
    #[command(subcommand)]
    Study(StudyCommand),
    /// Run the paper's simulation, the ωo sweep and the experiment study, and
    /// write DIR/report.md: every quantitative claim of the paper beside the
    /// testbed's figure.
    Report(ReportArgs),
}

#[derive(clap::Args)]
struct SweepArgs {
    /// Scenario TOML [default: scenarios/default.toml, embedded].
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Exoskeleton URDF [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    urdf: Option<PathBuf>,
    /// A swept scenario key by its dotted TOML path: KEY=START:STOP:STEP or
    /// KEY=A,B,C (repeatable; the sweep is the cartesian product).
    #[arg(long = "param", value_name = "KEY=SPEC", required = true)]
    params: Vec<String>,
    /// Controller [default: the scenario's list]; `all` for every one.
    #[arg(long, value_enum)]
    controller: Option<ControllerArg>,
    /// Plant backend [default: the scenario's].
    #[arg(long, value_enum)]
    plant: Option<PlantKind>,
    /// Output directory [default: sweep].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Threads [default: all cores].
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// Run only the K-th (from 0) of N disjoint slices of the points; writes
    /// DIR/sweep.K-of-N.csv.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Also write each run's CSV and recording, DIR/runs/point-<i>-<controller>.{csv,rrd}.
    #[arg(long)]
    keep_runs: bool,
}

#[derive(clap::Args)]
struct MergeArgs {
    /// The shard files, sweep.K-of-N.csv, all N of them.
    #[arg(value_name = "SHARD.csv", required = true)]
    shards: Vec<PathBuf>,
    /// The merged file.
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    output: PathBuf,
}

#[derive(Subcommand)]
enum StudyCommand {
    /// The paper's human experiment as a virtual cohort: subjects x trials,
    /// TSC-LADRC and TSC with Table 1's gains, paired t-tests.
    Experiment(ExperimentArgs),
}

#[derive(clap::Args)]
struct ExperimentArgs {
    /// Scenario TOML with a [cohort] section [default:
    /// scenarios/study-experiment.toml, embedded].
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Exoskeleton URDF [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    urdf: Option<PathBuf>,
    /// Virtual subjects [default: 6, as the paper].
    #[arg(long, value_name = "N")]
    subjects: Option<usize>,
    /// Trials per subject and controller [default: 5, as the paper].
    #[arg(long, value_name = "N")]
    trials: Option<usize>,
    /// Output directory: experiment.csv, experiment.json, experiment-bars.png
    /// [default: experiment].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Threads [default: all cores].
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
}

#[derive(clap::Args)]
struct ReportArgs {
    /// Output directory [default: report].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// A reduced size for CI: 10 s runs, ωo 10/35/60, 2 subjects x 2 trials.
    #[arg(long)]
    quick: bool,
    /// Threads [default: all cores].
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
}

#[derive(clap::Args)]
struct DeployArgs {
    /// The rig's address.
    #[arg(long, value_name = "udp://HOST:PORT")]
    rig: String,
    /// Exoskeleton URDF [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    urdf: Option<PathBuf>,
    /// Scenario TOML [default: scenarios/default.toml, embedded]; its
    /// `time.sample_time` is the loop's period, `[rig]` the link's settings.
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// The one controller that drives the rig [default: the scenario's
    /// first]; `all` is refused.
    #[arg(long, value_enum)]
    controller: Option<ControllerArg>,
    /// Write DIR/summary.json (with `rig`: timing, link, real time),
    /// DIR/run-<controller>.csv, DIR/rig-events.csv and (unless --record)
    /// DIR/run-<controller>.rrd.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write the Rerun recording to FILE.rrd.
    #[arg(long, value_name = "FILE.rrd")]
    record: Option<PathBuf>,
}

#[derive(clap::Args)]
struct EmulatorArgs {
    /// Address to listen on, e.g. 127.0.0.1:9870 (port 0: any free port;
    /// the first line printed names it).
    #[arg(long, value_name = "HOST:PORT")]
    listen: std::net::SocketAddr,
    /// Exoskeleton URDF [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    urdf: Option<PathBuf>,
    /// Scenario TOML [default: scenarios/default.toml, embedded]: the
    /// plant, its subject and contact, and `[rig]`.
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// A fault to inject (repeatable): loss=PERCENT, latency=MS,
    /// enable-delay=MS, absent=strap|foot, freeze=JOINT@T, angle=JOINT:RAD@T, estop@T, drive-fault@T, silent@T;
    /// T in s from the session's first datagram.
    #[arg(long, value_name = "SPEC", value_parser = parse_fault)]
    fault: Vec<exo_testbed::rig::InjectedFault>,
    /// End after S seconds whatever happens.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
}

fn parse_fault(s: &str) -> Result<exo_testbed::rig::InjectedFault, String> {
    s.parse()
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
        Command::Deploy(args) => deploy(args).map(|()| true),
        Command::RigEmulator(args) => rig_emulator(args).map(|()| true),
        Command::Sweep(args) => sweep(args).map(|()| true),
        Command::Merge(args) => merge(args).map(|()| true),
        Command::Study(StudyCommand::Experiment(args)) => experiment(args).map(|()| true),
        Command::Report(args) => report(args).map(|()| true),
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
    let controllers = controllers_of(args.controller, &sc);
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
    print_lengthened(&sc, &model, &reference);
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

fn load(
    scenario: Option<&std::path::Path>,
    urdf: Option<&std::path::Path>,
) -> Result<(Scenario, ExoModel), Error> {
    let sc = match scenario {
        Some(p) => Scenario::from_file(p)?,
        None => Scenario::embedded_default()?,
    };
    let model = match urdf {
        Some(p) => ExoModel::from_urdf_file(p)?,
        None => ExoModel::embedded()?,
    };
    Ok((sc, model))
}

/// A line for each soft move that the plan lengthened to keep the joints'
/// speed down.
fn print_lengthened(sc: &Scenario, model: &ExoModel, reference: &GaitReference) {
    let plan = exo_testbed::setup::build_plan(sc, model, reference);
    for (which, lift) in ["soft start", "soft stop"].into_iter().zip(plan.lift) {
        if lift != 0.0 {
            println!(
                "{which}: the knee flexes {:.2} rad mid-move so that the foot clears the deck",
                -lift
            );
        }
    }
    for l in plan.lengthened() {
        println!("{l}");
    }
}

/// `testbed deploy`.
fn deploy(args: DeployArgs) -> Result<(), Error> {
    use exo_testbed::rig::{self, deploy::events_csv};
    let (sc, model) = load(args.scenario.as_deref(), args.urdf.as_deref())?;
    if matches!(args.controller, Some(ControllerArg::All)) {
        return Err(Error::Usage(
            "--controller all: one controller drives a rig; name one (tsc-ladrc, tsc, pid, zero)"
                .into(),
        ));
    }
    // The named controller, else the scenario's first.
    let kind = controllers_of(args.controller, &sc)[0];
    let addr = rig::parse_rig_url(&args.rig)?;
    // Also checked inside `rig::deploy`; here too, so the error comes
    // before the reference is fitted and the header printed.
    rig::deploy::check_deployable(&sc)?;
    let (_, reference) = sc.load_reference(None)?;
    let rrd = match (&args.record, &args.out) {
        (Some(f), _) => Some(f.clone()),
        (None, Some(dir)) => Some(dir.join(format!("run-{}.rrd", kind.name()))),
        (None, None) => None,
    };
    if let Some(dir) = rrd
        .as_ref()
        .and_then(|f| f.parent())
        .filter(|p| !p.as_os_str().is_empty() && !p.is_dir() && args.record.is_some())
    {
        return Err(Error::Usage(format!(
            "--record: directory {} does not exist",
            dir.display()
        )));
    }
    let every = if rrd.is_some() {
        record_every(sc.time.sample_time, 100.0).map_err(Error::Usage)?
    } else {
        0
    };
    let h = sc.time.sample_time;
    println!(
        "deploy {} to udp://{addr} | scenario {} | h = {h} s ({:.0} Hz) | {:.1} s trajectory, soft start {} s, soft stop {} s",
        kind.name(),
        sc.name,
        1.0 / h,
        reference.duration(),
        sc.safety.soft_start,
        sc.safety.soft_stop
    );
    print_lengthened(&sc, &model, &reference);
    let report = rig::deploy(&sc, &model, &reference, kind, addr, every)?;
    let r = &report.rig;
    println!(
        "real time: SCHED_FIFO {}; mlock {}",
        r.realtime.sched_fifo, r.realtime.mlock
    );
    println!();
    print!("{}", table(std::slice::from_ref(&report.run)));
    let t = &r.timing;
    println!();
    println!(
        "timing: {} ticks at {} s; lateness median {:.0} us, p99 {:.0} us, max {:.0} us; period jitter median {:.0} us, p99 {:.0} us, max {:.0} us; {} late ticks (> 10 % of h), {} missed deadlines",
        t.ticks, t.period, t.lateness_us.median, t.lateness_us.p99, t.lateness_us.max,
        t.jitter_us.median, t.jitter_us.p99, t.jitter_us.max, t.late_ticks, t.missed_deadlines
    );
    let l = &r.link;
    println!(
        "link: {} polls ({} retries), {} commands; {} received, {} accepted, {} rejected (crc {}, stale {}, duplicate {}, out of order {}, other {}); {} missed samples (longest run {}); round trip median {:.0} us, p99 {:.0} us",
        l.polls_sent, l.retries, l.commands_sent, l.received, l.accepted, l.rejected.total(),
        l.rejected.bad_crc, l.rejected.stale, l.rejected.duplicate, l.rejected.out_of_order,
        l.rejected.total() - l.rejected.bad_crc - l.rejected.stale - l.rejected.duplicate - l.rejected.out_of_order,
        l.missed_samples, l.max_missed_in_row, l.round_trip_us.median, l.round_trip_us.p99
    );
    let mut summary = Summary::new(
        &sc.name,
        "rig",
        sc.disturbance.load.name(),
        std::slice::from_ref(&report.run),
    );
    summary.rig = Some(r.clone());
    if let Some(dir) = &args.out {
        write_outputs(dir, &summary, std::slice::from_ref(&report.run))?;
        let p = dir.join("rig-events.csv");
        std::fs::write(&p, events_csv(&report)).map_err(|error| Error::Output {
            path: p.display().to_string(),
            error,
        })?;
        println!();
        println!(
            "wrote {0}/summary.json, {0}/run-{1}.csv, {0}/rig-events.csv",
            dir.display(),
            kind.name()
        );
    }
    if let Some(path) = &rrd {
        let ctx = RunRecording {
            model: &model,
            scenario: &sc,
            every,
        };
        let json = serde_json::to_string_pretty(&summary).expect("summary is plain data");
        write_run(path, &ctx, &report.run, &json)?;
        println!(
            "wrote {}; open it with: rerun {}",
            path.display(),
            path.display()
        );
    }
    if let Some(stop) = &report.run.stop {
        return Err(Error::Stopped(vec![(kind.name(), stop.to_string())]));
    }
    Ok(())
}

/// `testbed rig-emulator`.
fn rig_emulator(args: EmulatorArgs) -> Result<(), Error> {
    use exo_testbed::rig::{Emulator, EmulatorConfig};
    use exo_testbed::setup::build_plant;
    use std::io::Write as _;
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(Error::Usage(format!(
                "--duration {d}: must be a finite number > 0"
            )));
        }
    }
    let (sc, model) = load(args.scenario.as_deref(), args.urdf.as_deref())?;
    let (_, reference) = sc.load_reference(None)?;
    let mut plant = build_plant(&sc, &model, &reference)?;
    let url = format!("udp://{}", args.listen);
    let socket = std::net::UdpSocket::bind(args.listen).map_err(|e| Error::Rig {
        url: url.clone(),
        message: format!("cannot listen: {e}"),
    })?;
    let local = socket.local_addr().map_err(|e| Error::Rig {
        url,
        message: e.to_string(),
    })?;
    let faults: Vec<String> = args.fault.iter().map(|f| f.to_string()).collect();
    // A rig's firmware runs in real time; so does its emulator where the
    // machine lets it (memory is not locked: the plant allocates).
    let rt = exo_testbed::rig::realtime::enter(sc.rig.priority, false);
    println!(
        "rig emulator listening on udp://{local} | plant {} | scenario {} | SCHED_FIFO {} | faults: {}",
        sc.plant.kind.name(),
        sc.name,
        rt.report.sched_fifo,
        if faults.is_empty() {
            "none".to_string()
        } else {
            faults.join(", ")
        }
    );
    let _ = std::io::stdout().flush();
    let cfg = EmulatorConfig {
        period: sc.time.sample_time,
        physics_dt: sc.plant.physics_dt,
        spec: sc.rig,
        faults: args.fault.clone(),
        duration: args.duration,
        seed: sc.sensors.seed,
    };
    let mut out = std::io::stdout();
    let report = Emulator::new(plant.as_mut(), cfg, &mut out)
        .serve(&socket)
        .map_err(|e| Error::Rig {
            url: format!("udp://{local}"),
            message: format!("emulator: {e}"),
        })?;
    println!(
        "emulator ended ({}): received {}, accepted {}, rejected {}, foreign {}, sent {}, dropped by loss {}, drives-off commands after the drives were on {}, simulated {:.3} s, physics lagged real time by at most {:.1} ms",
        report.ended,
        report.received,
        report.accepted,
        report.rejected.total(),
        report.foreign,
        report.sent,
        report.dropped,
        report.drives_off_after_on,
        report.simulated,
        report.max_lag * 1e3
    );
    Ok(())
}

fn controllers_of(arg: Option<ControllerArg>, sc: &Scenario) -> Vec<ControllerKind> {
    match arg {
        None => sc.controllers.clone(),
        Some(ControllerArg::All) => ControllerKind::ALL.to_vec(),
        Some(ControllerArg::TscLadrc) => vec![ControllerKind::TscLadrc],
        Some(ControllerArg::Tsc) => vec![ControllerKind::Tsc],
        Some(ControllerArg::Pid) => vec![ControllerKind::Pid],
        Some(ControllerArg::Zero) => vec![ControllerKind::Zero],
    }
}

fn write_text(path: &std::path::Path, text: &str) -> Result<(), Error> {
    std::fs::write(path, text).map_err(|error| Error::Output {
        path: path.display().to_string(),
        error,
    })
}

fn create_dir(dir: &std::path::Path) -> Result<(), Error> {
    std::fs::create_dir_all(dir).map_err(|error| Error::Output {
        path: dir.display().to_string(),
        error,
    })
}

fn jobs(n: Option<usize>) -> Result<usize, Error> {
    match n {
        Some(0) => Err(Error::Usage("--jobs 0: must be at least 1".into())),
        Some(n) => Ok(n),
        None => Ok(0),
    }
}

/// `testbed sweep`.
fn sweep(args: SweepArgs) -> Result<(), Error> {
    use exo_testbed::study::sweep as sw;
    let params: Vec<exo_testbed::study::Param> = args
        .params
        .iter()
        .map(|p| {
            p.parse()
                .map_err(|e: exo_testbed::study::param::ParamError| Error::Usage(e.to_string()))
        })
        .collect::<Result<_, _>>()?;
    let mut keys: Vec<&str> = params.iter().map(|p| p.key.as_str()).collect();
    keys.sort();
    if let Some(w) = keys.windows(2).find(|w| w[0] == w[1]) {
        return Err(Error::Usage(format!("--param {}: given twice", w[0])));
    }
    let shard = args.shard.as_deref().map(sw::parse_shard).transpose()?;
    let jobs = jobs(args.jobs)?;
    let (mut sc, model) = load(args.scenario.as_deref(), args.urdf.as_deref())?;
    if let Some(p) = args.plant {
        sc.plant.kind = p;
    }
    let controllers = controllers_of(args.controller, &sc);
    // Every point is built and validated before anything runs.
    let all = sw::points(&sc, &params)?;
    let total = all.len();
    let mine: Vec<sw::Point> = match shard {
        Some((k, n)) => all.into_iter().filter(|p| p.index % n == k).collect(),
        None => all,
    };
    let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("sweep"));
    create_dir(&dir)?;
    println!(
        "sweep {} | {} points{} x {} controller(s) | {}",
        sc.name,
        total,
        shard.map_or(String::new(), |(k, n)| format!(
            ", shard {k}/{n}: {} of them",
            mine.len()
        )),
        controllers.len(),
        params
            .iter()
            .map(|p| format!("{} ({} values)", p.key, p.values.len()))
            .collect::<Vec<_>>()
            .join(" x ")
    );
    let every = if args.keep_runs {
        record_every(sc.time.sample_time, 100.0).map_err(Error::Usage)?
    } else {
        0
    };
    let results = sw::run_points(mine, &model, &controllers, jobs, every)?;
    let keys: Vec<&str> = params.iter().map(|p| p.key.as_str()).collect();
    let mut csv = sw::csv_header(&keys) + &sw::csv_rows(&results);
    if let Some((k, n)) = shard {
        let rows = results.iter().map(|r| r.runs.len()).sum();
        csv += &sw::shard_trailer(k, n, total, controllers.len(), rows);
    }
    let name = match shard {
        Some((k, n)) => format!("sweep.{k}-of-{n}.csv"),
        None => "sweep.csv".to_string(),
    };
    write_text(&dir.join(&name), &csv)?;
    if args.keep_runs {
        let runs = dir.join("runs");
        create_dir(&runs)?;
        for r in &results {
            let ctx = RunRecording {
                model: &model,
                scenario: &r.point.scenario,
                every,
            };
            for run in &r.runs {
                let stem = format!("point-{:05}-{}", r.point.index, run.controller.name());
                write_text(
                    &runs.join(format!("{stem}.csv")),
                    &exo_testbed::summary::csv(run),
                )?;
                let summary = Summary::new(
                    &r.point.scenario.name,
                    r.point.scenario.plant.kind.name(),
                    r.point.scenario.disturbance.load.name(),
                    std::slice::from_ref(run),
                );
                let json = serde_json::to_string_pretty(&summary).expect("plain data");
                write_run(&runs.join(format!("{stem}.rrd")), &ctx, run, &json)?;
            }
        }
    }
    let plots = exo_testbed::study::plots::sweep_plots(&dir, &params, &results)?;
    println!(
        "wrote {}/{name}{}",
        dir.display(),
        plots.iter().map(|p| format!(", {p}")).collect::<String>()
    );
    let stopped = results
        .iter()
        .flat_map(|r| &r.runs)
        .filter(|r| r.stop.is_some())
        .count();
    if stopped > 0 {
        println!("{stopped} run(s) stopped early: see the stop column");
    }
    Ok(())
}

/// `testbed merge`.
fn merge(args: MergeArgs) -> Result<(), Error> {
    let shards: Vec<(String, String)> = args
        .shards
        .iter()
        .map(|p| {
            std::fs::read_to_string(p)
                .map(|t| (p.display().to_string(), t))
                .map_err(|e| Error::Usage(format!("{}: cannot read: {e}", p.display())))
        })
        .collect::<Result<_, _>>()?;
    let merged = exo_testbed::study::sweep::merge(&shards)?;
    write_text(&args.output, &merged)?;
    println!(
        "merged {} shards into {}",
        shards.len(),
        args.output.display()
    );
    Ok(())
}

/// `testbed study experiment`.
fn experiment(args: ExperimentArgs) -> Result<(), Error> {
    use exo_testbed::study::cohort;
    let sc = match &args.scenario {
        Some(p) => Scenario::from_file(p)?,
        None => cohort::embedded_scenario()?,
    };
    let model = match &args.urdf {
        Some(p) => ExoModel::from_urdf_file(p)?,
        None => ExoModel::embedded()?,
    };
    let (subjects, trials) = (args.subjects.unwrap_or(6), args.trials.unwrap_or(5));
    if subjects == 0 || trials == 0 || subjects * trials < 2 {
        return Err(Error::Usage(format!(
            "--subjects {subjects} --trials {trials}: a paired t-test needs at least 2 subject-trials"
        )));
    }
    let jobs = jobs(args.jobs)?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("experiment"));
    create_dir(&dir)?;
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
    write_text(&dir.join("experiment.csv"), &cohort::csv(&results))?;
    write_text(
        &dir.join("experiment.json"),
        &(serde_json::to_string_pretty(&summary).expect("plain data") + "\n"),
    )?;
    let png = dir.join("experiment-bars.png");
    exo_testbed::study::report::experiment_bars(&png, &summary).map_err(|e| Error::Output {
        path: png.display().to_string(),
        error: std::io::Error::other(e),
    })?;
    println!(
        "wrote {0}/experiment.csv, experiment.json, experiment-bars.png",
        dir.display()
    );
    Ok(())
}

/// `testbed report`.
fn report(args: ReportArgs) -> Result<(), Error> {
    use exo_testbed::study::report::{build, Size};
    let size = if args.quick { Size::QUICK } else { Size::FULL };
    let jobs = jobs(args.jobs)?;
    let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("report"));
    let model = ExoModel::embedded()?;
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
        dir.display()
    );
    Ok(())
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
