//! `testbed rig-emulator`: a scenario's plant behind the rig protocol.

use std::path::PathBuf;

use crate::Error;

use super::load;

#[derive(clap::Args)]
pub struct EmulatorArgs {
    /// Address to listen on, e.g. 127.0.0.1:9870 or localhost:9870 (a name
    /// resolves to its first address, as the rig URL of deploy does; port
    /// 0: any free port; the first line printed names it).
    #[arg(long, value_name = "HOST:PORT", value_parser = resolve_listen)]
    pub listen: std::net::SocketAddr,
    /// Exoskeleton URDF [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// Scenario TOML [default: scenarios/default.toml, embedded]: the
    /// plant, its subject and contact, and `[rig]`.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Set a scenario key over the scenario's: KEY=VALUE with KEY a dotted
    /// key of docs/scenarios.md (`human.height_m=1.8`; `KEY[i]` one entry
    /// of a pair) and VALUE a TOML value; repeatable, checked as a scenario
    /// file is.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// A fault to inject (repeatable): loss=PERCENT, latency=MS,
    /// enable-delay=MS, absent=strap|foot, freeze=JOINT@T, angle=JOINT:RAD@T, velocity=JOINT:RAD_S@T, nan=JOINT@T, estop@T, drive-fault@T, silent@T;
    /// T in s from the session's first datagram.
    #[arg(long, value_name = "SPEC", value_parser = parse_fault)]
    pub fault: Vec<crate::rig::InjectedFault>,
    /// End after S seconds whatever happens.
    #[arg(long, value_name = "S", value_parser = super::bounds::above(0.0, 86400.0, "s"))]
    pub duration: Option<f64>,
    /// End the session when the host has sent nothing for S seconds (and
    /// the rig's watchdog has run out).
    #[arg(long, value_name = "S", default_value_t = crate::rig::emulator::SESSION_IDLE, value_parser = super::bounds::above(0.0, 3600.0, "s"))]
    pub idle: f64,
    /// The longest watchdog granted to a host, S seconds: a host asking for
    /// more gets this.
    #[arg(long, value_name = "S", default_value_t = crate::rig::emulator::MAX_WATCHDOG, value_parser = super::bounds::above(0.0, 60.0, "s"))]
    pub max_watchdog: f64,
    /// The key shared with the host (`testbed rig-keygen FILE`; mode
    /// 0600) [default: the scenario's `[rig] key_file`].
    #[arg(long, value_name = "FILE", conflicts_with = "insecure_no_key")]
    pub key_file: Option<PathBuf>,
    /// No key: the all-zero key of docs/rig-protocol.md, which anyone has.
    /// Only with --listen on loopback.
    #[arg(long)]
    pub insecure_no_key: bool,
}

#[derive(clap::Args)]
pub struct KeygenArgs {
    /// The new key file.
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
}

/// `testbed rig-keygen`.
pub fn rig_keygen(args: KeygenArgs) -> Result<(), Error> {
    crate::wire::auth::LinkKey::write_new(&args.file)?;
    outln!(
        "wrote a new rig key to {} (mode 0600); give the same file to the rig (`rig-emulator --key-file`) and to the host (`deploy --key-file` or [rig] key_file)",
        args.file.display()
    );
    Ok(())
}

fn parse_fault(s: &str) -> Result<crate::rig::InjectedFault, String> {
    s.parse()
}

/// `testbed rig-emulator`.
pub fn rig_emulator(args: EmulatorArgs) -> Result<(), Error> {
    use crate::rig::{Emulator, EmulatorConfig};
    use crate::setup::build_plant;
    use std::io::Write as _;
    let (sc, model) = load(args.scenario.as_deref(), args.urdf.as_deref(), &args.set)?;
    let (key, insecure) = crate::rig::key_file::choose_key(
        args.key_file.as_deref(),
        sc.rig_key_path().as_deref(),
        args.insecure_no_key,
        args.listen,
    )?;
    if insecure {
        eprintln!("warning: --insecure-no-key: any process on this machine can drive this rig");
    }
    let sc = crate::rig::emulator::rig_side(sc);
    let (_, reference) = sc.load_reference(None)?;
    let plant = build_plant(&sc, &model, &reference)?;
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
    let rt = crate::deploy::realtime::enter(sc.rig.priority, false);
    outln!(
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
        spec: sc.rig.clone(),
        faults: args.fault.clone(),
        duration: args.duration,
        idle: args.idle,
        seed: sc.sensors.seed,
        key,
        max_watchdog: args.max_watchdog,
    };
    let report = Emulator::new(plant, cfg, Box::new(std::io::stdout()))
        .serve(&socket)
        .map_err(|e| Error::Rig {
            url: format!("udp://{local}"),
            message: format!("emulator: {e}"),
        })?;
    outln!("{report}");
    Ok(())
}

/// `--listen HOST:PORT`: an address, or a name resolved to its first
/// address (the one `deploy --rig udp://NAME:PORT` picks).
fn resolve_listen(s: &str) -> Result<std::net::SocketAddr, String> {
    use std::net::ToSocketAddrs as _;
    s.to_socket_addrs()
        .map_err(|e| format!("not HOST:PORT ({e})"))?
        .next()
        .ok_or_else(|| "resolves to no address".into())
}
