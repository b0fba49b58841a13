//! The deploy loop at 1 kHz on loopback against the rig emulator (rapier
//! plant, subject, contact; `testbed rig-emulator`, its own process, as on
//! a real rig): 10 000 control cycles of the trajectory. Prints the loop's lateness and period jitter
//! (median, p99, max), late ticks, missed deadlines and the link's figures.
//! A report, not a test: the machine is shared and noisy.
//!
//! `cargo bench --features bench --bench rig_loop`
#![allow(missing_docs)] // criterion's macros define undocumented public functions

use std::io::{BufRead, BufReader, Read};
use std::net::SocketAddr;
use std::process::{Command, Stdio};

use exo_testbed::deploy::{deploy, DeployController, Deployment, Pacing};
use exo_testbed::model::ExoModel;
use exo_testbed::scenario::ControllerName;
use exo_testbed::scenario::Scenario;

fn main() {
    // `cargo bench` passes `--bench`; any other argument filters by name,
    // as criterion's benches do.
    if std::env::args()
        .skip(1)
        .any(|a| !a.starts_with('-') && !"rig_loop".contains(&a))
    {
        return;
    }
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/rig-loopback.toml");
    let mut sc = Scenario::from_file(path.as_ref()).expect("shipped scenario");
    sc.time.sample_time = 0.001;
    sc.time.duration = Some(10.0);
    // The shipped soft start and stop: deploy refuses a ramp that steps
    // the torque envelope by more than 2 % a sample.
    // The shipped [rig] (a 0.3 ms reply window, 3 retries, a 2 ms
    // watchdog), then one sized for this shared VM, whose stalls of a few
    // ms would trip a 2 ms watchdog: a 0.5 ms window with one retry, a
    // 10 ms host watchdog, a 20 ms rig watchdog.
    run("shipped [rig]", &sc);
    sc.rig.reply_timeout = 0.5;
    sc.rig.retries = 1;
    sc.rig.watchdog_periods = 10;
    sc.rig.rig_watchdog_periods = 20;
    run(
        "[rig] reply_timeout 0.5, retries 1, watchdog_periods 10",
        &sc,
    );
}

fn run(label: &str, sc: &Scenario) {
    let model = ExoModel::embedded().expect("embedded model");
    let (_, reference) = sc.load_reference(None).expect("reference");
    let file = std::env::temp_dir().join(format!("rig-loop-bench-{}.toml", std::process::id()));
    std::fs::write(&file, toml::to_string(sc).expect("scenario serializes")).expect("temp file");
    let mut emu = Command::new(env!("CARGO_BIN_EXE_testbed"))
        .args([
            "rig-emulator",
            "--listen",
            "127.0.0.1:0",
            "--duration",
            "60",
            // The all-zero key: the MAC costs the same with any key.
            "--insecure-no-key",
            "--scenario",
        ])
        .arg(&file)
        .stdout(Stdio::piped())
        .spawn()
        .expect("emulator starts");
    let mut line = String::new();
    let mut out = BufReader::new(emu.stdout.take().expect("stdout"));
    out.read_line(&mut line).expect("first line");
    let addr: SocketAddr = line
        .split("udp://")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|a| a.parse().ok())
        .expect("the emulator names its address");
    let report = deploy(
        &Deployment {
            scenario: sc,
            model: &model,
            reference: &reference,
            addr,
            pose_every: 0,
        },
        DeployController::Named(ControllerName::TSC_LADRC),
        Pacing::real_time(
            exo_testbed::runtime::OperatorStop::new(),
            None,
            exo_testbed::wire::auth::LinkKey::INSECURE,
        ),
    )
    .expect("deploy");
    let mut rest = String::new();
    let _ = out.read_to_string(&mut rest);
    let _ = emu.wait();
    let _ = std::fs::remove_file(&file);
    let ended = rest.lines().last().unwrap_or("").to_string();
    let t = &report.rig.timing;
    let l = &report.rig.link;
    println!("rig_loop, {label}: 1 kHz deploy loop, loopback, testbed rig-emulator process (rapier, subject, contact)");
    println!(
        "  real time: SCHED_FIFO {}; mlock {}",
        report.rig.realtime.sched_fifo, report.rig.realtime.mlock
    );
    println!(
        "  cycles {} | complete {} | stop {:?}",
        t.ticks,
        report.run.stop.is_none(),
        report.run.stop.as_ref().map(|s| s.to_string())
    );
    println!(
        "  lateness us: median {:.1}  p99 {:.1}  max {:.1}",
        t.lateness_us.median, t.lateness_us.p99, t.lateness_us.max
    );
    println!(
        "  period jitter us: median {:.1}  p99 {:.1}  max {:.1}",
        t.jitter_us.median, t.jitter_us.p99, t.jitter_us.max
    );
    println!(
        "  late ticks (> 10 % of 1 ms) {} | missed deadlines {}",
        t.late_ticks, t.missed_deadlines
    );
    println!(
        "  round trip us: median {:.1}  p99 {:.1}  max {:.1} | retries {} | missed samples {} | rejected {}",
        l.round_trip_us.median,
        l.round_trip_us.p99,
        l.round_trip_us.max,
        l.retries,
        l.missed_samples,
        l.rejected.total()
    );
    match &report.run.metrics {
        Some(m) => println!(
            "  TSC-LADRC RMSE hip {:.5} rad, knee {:.5} rad\n  {ended}",
            m.joints[0].rmse, m.joints[1].rmse
        ),
        None => println!("  TSC-LADRC stopped: no figures\n  {ended}"),
    }
}
