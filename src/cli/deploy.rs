//! `testbed deploy`: one controller drives a rig over UDP in real time.

use std::path::PathBuf;

use crate::deploy::DeployReport;
use crate::output::{check_parent, OutDir};
use crate::record::{record_every, RunRecording};
use crate::runtime::Stop;
use crate::summary::{table, write_deploy};
use crate::Error;

use super::{controllers_of, load, print_lengthened, ControllerArg};

#[derive(clap::Args)]
pub struct DeployArgs {
    /// The rig's address.
    #[arg(long, value_name = "udp://HOST:PORT")]
    pub rig: String,
    /// Exoskeleton URDF [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// Scenario TOML [default: scenarios/default.toml, embedded]; its
    /// `time.sample_time` is the loop's period, `[rig]` the link's settings.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Set a scenario key over the scenario's: KEY=VALUE with KEY a dotted
    /// key of docs/scenarios.md (`human.height_m=1.8`; `KEY[i]` one entry
    /// of a pair) and VALUE a TOML value; repeatable, checked as a scenario
    /// file is.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The one controller that drives the rig [default: the scenario's
    /// first].
    #[arg(long, value_name = "NAME", value_parser = super::controller_arg(false))]
    pub controller: Option<ControllerArg>,
    /// Write DIR/run-<controller>.csv, DIR/rig-events.csv, (unless
    /// --record) DIR/run-<controller>.rrd and DIR/summary.json (with `rig`:
    /// timing, link, real time, drives off) [default: deploy-YYYYMMDD-HHMMSS
    /// in the current directory, UTC, named by the time the command
    /// started]. Created and test-written before the rig is touched.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write the Rerun recording to FILE.rrd.
    #[arg(long, value_name = "FILE.rrd")]
    pub record: Option<PathBuf>,
    /// The key shared with the rig (`testbed rig-keygen FILE`; mode 0600)
    /// [default: the scenario's `[rig] key_file`].
    #[arg(long, value_name = "FILE", conflicts_with = "insecure_no_key")]
    pub key_file: Option<PathBuf>,
    /// No key: the all-zero key of docs/rig-protocol.md, which anyone has.
    /// Only for a rig on loopback (the emulator on this machine).
    #[arg(long)]
    pub insecure_no_key: bool,
}

/// `deploy-YYYYMMDD-HHMMSS` for now, UTC.
fn default_out() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Days since 1970-01-01 to a civil date (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    PathBuf::from(format!(
        "deploy-{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    ))
}

/// `testbed deploy`.
pub fn deploy(args: DeployArgs) -> Result<(), Error> {
    use crate::{deploy, rig};
    let (sc, model) = load(args.scenario.as_deref(), args.urdf.as_deref(), &args.set)?;
    // The named controller, else the scenario's first.
    let kind = controllers_of(args.controller, &sc).swap_remove(0);
    let addr = deploy::parse_rig_url(&args.rig)?;
    // Also checked inside `deploy::deploy`; here too, so the error comes
    // before the reference is fitted and the header printed.
    deploy::check_deployable(&sc, &model)?;
    // No key, no deploy: after the scenario's own refusals, before the
    // reference is fitted.
    let (key, insecure) = rig::key_file::choose_key(
        args.key_file.as_deref(),
        sc.rig_key_path().as_deref(),
        args.insecure_no_key,
        addr,
    )?;
    if insecure {
        eprintln!("warning: --insecure-no-key: any process on this machine can drive this rig");
    }
    let (_, reference) = sc.load_reference(None)?;
    // Also checked inside `deploy::deploy`; here too, before the log
    // directory is made.
    crate::setup::check_torque_need(&sc, &model, &reference)?;
    // A deploy always logs: the directory exists and takes a file before
    // the rig is touched.
    let named = args.out.is_some();
    let dir = OutDir::create(args.out.clone().unwrap_or_else(default_out))?;
    dir.probe()?;
    if !named {
        outln!("logging to {} (no --out given)", dir.path().display());
    }
    let rrd = match &args.record {
        Some(f) => f.clone(),
        None => dir.file(&format!("run-{}.rrd", kind.name())),
    };
    if let Some(file) = &args.record {
        check_parent("--record", file)?;
    }
    let every = record_every(sc.time.sample_time, 100.0).map_err(Error::Usage)?;
    let h = sc.time.sample_time;
    outln!(
        "deploy {} to udp://{addr} | scenario {} | h = {h} s ({:.0} Hz) | {:.1} s trajectory, soft start {} s, soft stop {} s",
        kind.name(),
        sc.name,
        1.0 / h,
        reference.duration(),
        sc.safety.soft_start,
        sc.safety.soft_stop
    );
    print_lengthened(&crate::setup::build_deploy_plan(&sc, &model, &reference));
    let simulated_deck = sc.contact.enabled && sc.plant.kind == crate::scenario::PlantKind::Rapier;
    if simulated_deck && sc.rig.deck_height.is_none() {
        outln!(
            "warning: [contact] simulates a deck at z = {} m, but [rig] deck_height is not set: the moves and stops are planned for a rig without a deck (testbed rig-emulator emulates none); set [rig] deck_height if the rig has one",
            sc.contact.ground_height
        );
    }
    // From here Ctrl-C, SIGTERM and SIGHUP are stops the loop sees.
    let operator = super::operator_stop()?;
    let log = dir.file(&format!("run-{}.csv", kind.name()));
    let report = deploy::deploy(
        &deploy::Deployment {
            scenario: &sc,
            model: &model,
            reference: &reference,
            addr,
            pose_every: every,
        },
        deploy::DeployController::Named(kind),
        deploy::Pacing::real_time(operator, Some(log), key),
    )?;
    let r = &report.rig;
    outln!("real time: {}", r.realtime);
    outln!();
    out!("{}", table(std::slice::from_ref(&report.run)));
    outln!();
    outln!("timing: {}", r.timing);
    outln!("link: {}", r.link);
    if let Some(why) = r.link.explain_retries() {
        outln!("      {why}");
    }
    let ctx = RunRecording {
        model: &model,
        scenario: &sc,
        every,
    };
    let failed = write_all(&dir, &rrd, &ctx, &report);
    outcome(&report, failed)
}

/// Writes a deploy's outputs ([`write_deploy`]), printing each written
/// file and each failure; the failures, the streamed log's included.
fn write_all(
    dir: &OutDir,
    rrd: &std::path::Path,
    ctx: &RunRecording,
    report: &DeployReport,
) -> Vec<Error> {
    let mut failed = Vec::new();
    if let Some(why) = &report.log_failure {
        eprintln!("error: the streamed log: {why}");
    }
    outln!();
    for written in write_deploy(dir, rrd, ctx, report) {
        match written {
            Ok(path) if path == rrd => {
                outln!("wrote {0}; open it with: rerun {0}", path.display())
            }
            Ok(path) => outln!("wrote {}", path.display()),
            Err(e) => {
                eprintln!("error: {e}");
                failed.push(e);
            }
        }
    }
    failed
}

/// The command's end: drives not confirmed off first (exit 3), then an
/// operator's stop (128 + the signal), a stop (1), a failed output (1).
fn outcome(report: &DeployReport, failed: Vec<Error>) -> Result<(), Error> {
    let name = report.run.controller.name();
    if let Some(off) = report.rig.link.drives_off {
        if !off.confirmed {
            return Err(Error::DrivesNotConfirmedOff(format!(
                "the rig did not report its drives disabled within {} s of the stop ({} drives-off polls): check the rig before anyone leaves it",
                crate::rig::link::CONFIRM_TIMEOUT,
                off.polls
            )));
        }
    }
    match &report.run.stop {
        Some(stop @ Stop::Operator { signal, .. }) => Err(Error::Operator {
            signal: signal.number(),
            message: format!("{name}: stopped: {stop}; what it ran was written"),
        }),
        Some(stop) => Err(Error::Stopped(vec![(name.to_string(), stop.to_string())])),
        None if !failed.is_empty() => Err(Error::Outputs(failed)),
        None => Ok(()),
    }
}
