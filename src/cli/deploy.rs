//! `testbed deploy`: one controller drives a rig over UDP in real time.

use std::path::PathBuf;

use exo_testbed::output::{check_parent, OutDir};
use exo_testbed::record::{record_every, RunRecording};
use exo_testbed::summary::{table, write_outputs, Summary};
use exo_testbed::Error;

use super::{controllers_of, load, print_lengthened, write_recording, ControllerArg};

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
    /// The one controller that drives the rig [default: the scenario's
    /// first]; `all` is refused.
    #[arg(long, value_enum)]
    pub controller: Option<ControllerArg>,
    /// Write DIR/summary.json (with `rig`: timing, link, real time),
    /// DIR/run-<controller>.csv, DIR/rig-events.csv and (unless --record)
    /// DIR/run-<controller>.rrd.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write the Rerun recording to FILE.rrd.
    #[arg(long, value_name = "FILE.rrd")]
    pub record: Option<PathBuf>,
}

/// `testbed deploy`.
pub fn deploy(args: DeployArgs) -> Result<(), Error> {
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
    if let Some(file) = &args.record {
        check_parent("--record", file)?;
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
    println!("real time: {}", r.realtime);
    println!();
    print!("{}", table(std::slice::from_ref(&report.run)));
    println!();
    println!("timing: {}", r.timing);
    println!("link: {}", r.link);
    let mut summary = Summary::new(
        &sc.name,
        "rig",
        sc.disturbance.load.name(),
        std::slice::from_ref(&report.run),
    );
    summary.rig = Some(r.clone());
    if let Some(dir) = &args.out {
        let dir = OutDir::create(dir)?;
        write_outputs(&dir, &summary, std::slice::from_ref(&report.run))?;
        dir.write("rig-events.csv", events_csv(&report))?;
        println!();
        println!(
            "wrote {0}/summary.json, {0}/run-{1}.csv, {0}/rig-events.csv",
            dir.path().display(),
            kind.name()
        );
    }
    if let Some(path) = &rrd {
        let ctx = RunRecording {
            model: &model,
            scenario: &sc,
            every,
        };
        write_recording(path, &ctx, &report.run, &summary)?;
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
