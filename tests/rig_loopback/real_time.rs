//! The loopback tests in real time, for what only wall time shows: the
//! hostile fake rig, the loop's allocations on a wall clock, no rig
//! listening, the rig's clock, the link's key, an independent Python rig
//! and host, and the operator's signals to a `testbed deploy` process
//! against a `testbed rig-emulator` process. Two at a time, never beside a
//! lock-step test ([`super::real_time`]).

use super::*;

#[test]
fn the_backend_rejects_and_counts_every_bad_datagram() {
    let _rt = real_time();
    let rig = UdpSocket::bind("127.0.0.1:0").unwrap();
    rig.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let addr = rig.local_addr().unwrap();
    const PERIODS: u32 = 30;
    // Answers polls until the host disables the drives (or 10 s pass);
    // returns the bursts of bad datagrams it sent.
    let fake = std::thread::spawn(move || {
        let mut rx = [0u8; 256];
        let (mut seq, mut ts) = (100u32, 0u64);
        let mut last_good: Option<Vec<u8>> = None;
        let mut last_poll = 0u32;
        let mut bursts = 0u64;
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            let Some((h, c, host)) = next_command(&rig, &mut rx) else {
                continue;
            };
            use exo_testbed::wire::protocol::{FLAG_ENABLE, FLAG_REQUEST};
            if c.flags & FLAG_ENABLE == 0 && last_good.is_some() {
                break; // the host deactivated
            }
            if c.flags & FLAG_REQUEST == 0 {
                continue;
            }
            let reply = |ack: u32, seq: u32, ts: u64| {
                healthy_reply(ack, c.tick, [0.01 * c.tick as f32, -0.02], seq, ts)
            };
            if let Some(replay) = &last_good {
                let send = |b: &[u8]| rig.send_to(b, host).unwrap();
                send(&[0x5a; 64]); // bad magic
                seq += 1;
                ts += 10;
                let mut bad_crc = reply(h.seq, seq, ts);
                bad_crc[40] ^= 0x10;
                send(&bad_crc);
                let mut other_version = reply(h.seq, seq, ts);
                other_version[4] = exo_testbed::wire::protocol::VERSION + 1;
                let crc = crc32(&other_version[..76]);
                other_version[76..].copy_from_slice(&crc.to_le_bytes());
                send(&other_version); // bad version, good CRC
                let mut forged = reply(h.seq, seq, ts);
                forged[32] ^= 0x01; // the hip angle, the CRC made good
                let crc = crc32(&forged[..76]);
                forged[76..].copy_from_slice(&crc.to_le_bytes());
                send(&forged); // bad MAC
                send(&reply(h.seq, seq, ts)[..30]); // truncated
                send(replay); // replay: a sequence number seen already
                seq += 1;
                ts += 10;
                send(&reply(last_poll, seq, ts)); // answers an older poll: stale
                bursts += 1;
            }
            seq += 1;
            ts += 10;
            let good = reply(h.seq, seq, ts);
            rig.send_to(&good, host).unwrap();
            last_good = Some(good);
            last_poll = h.seq;
        }
        bursts
    });
    // A wide reply window (80 ms): this test is about judging datagrams,
    // not about timing.
    let mut host = UdpRig::connect(UdpRigConfig {
        addr,
        period: 0.1,
        spec: RigSpec {
            reply_timeout: 0.8,
            ..RigSpec::default()
        },
        expected_ticks: 100,
        motors: [None, None],
        key: test_key(),
    })
    .unwrap();
    host.activate().expect("the fake rig enables");
    for k in 1..=PERIODS {
        let m = host.read().expect("a good reply in every period");
        assert!(m.fresh, "period {k}: the good reply was not used");
        assert!(
            (m.theta[0] - 0.01 * k as f64).abs() < 1e-6,
            "period {k}: used {:?}",
            m.theta
        );
        host.write(&DriveCommand::torque(Vector2::zeros())).unwrap();
    }
    host.deactivate().unwrap();
    let bursts = fake.join().unwrap();
    let s = host.stats();
    let r = s.rejected;
    // Every burst before the last read's good reply was judged there or
    // drained at the next read; a retry's burst after the last read may
    // be left unread.
    let judged = (PERIODS - 1) as u64;
    for (what, n) in [
        ("bad magic", r.get(Reject::BadMagic)),
        ("bad crc", r.get(Reject::BadCrc)),
        ("bad version", r.get(Reject::BadVersion)),
        ("bad mac", r.get(Reject::BadMac)),
        ("truncated", r.get(Reject::Truncated)),
        ("duplicate", r.get(Reject::Duplicate)),
    ] {
        assert!(
            n >= judged && n <= bursts,
            "{what}: {n} counted, {bursts} sent; {s:?}"
        );
    }
    // Stale: one per burst, plus any good reply to a retried poll that
    // came after its period's first good reply.
    assert!(r.get(Reject::Stale) >= judged, "{s:?}");
    // The hello's answer and a measurement per period and activation.
    assert_eq!(s.accepted, (PERIODS + 2) as u64, "{s:?}");
    assert_eq!(s.missed_samples, 0, "{s:?}");
    assert_eq!(
        s.received,
        s.accepted + r.total(),
        "every datagram received was used or rejected: {s:?}"
    );
}

/// No rig at the address: the activation gives up after 0.5 s with a
/// `link-lost` stop naming the address; exit 1, nothing moved.
#[test]
fn no_rig_listening_is_a_link_lost_stop() {
    let _rt = real_time();
    // A port that was free a moment ago, on loopback.
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let dir = tmp("rig-absent");
    let started = Instant::now();
    let out = common::testbed_command()
        .args([
            "deploy",
            "--rig",
            &format!("udp://127.0.0.1:{port}"),
            "--scenario",
            &repo("scenarios/rig-loopback.toml").display().to_string(),
            "--key-file",
            &test_key_file().display().to_string(),
            "--out",
            &dir.display().to_string(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    // Refused before enabling: the leg's pose cannot be checked.
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no measurement from the rig backend before enabling the drives"),
        "{err}"
    );
    // And the way out: the address, and what to check.
    assert!(
        err.contains("the rig at udp://127.0.0.1:") && err.contains("is it running"),
        "{err}"
    );
    assert!(started.elapsed() < Duration::from_secs(10));
    assert!(
        !dir.join("summary.json").exists() && !dir.join("run-tsc-ladrc.csv").exists(),
        "nothing ran, nothing written: {:?}",
        std::fs::read_dir(&dir).map(|d| d.count())
    );
}

/// The deploy loop allocates nothing per cycle, on a lossy link too:
/// [`loop_on_fake`] makes as many allocations on its thread in 150 cycles
/// as in 50.
#[test]
fn the_deploy_loop_does_not_allocate_per_cycle_even_on_a_lossy_link() {
    let _rt = real_time();
    let allocations = |cycles: usize| {
        // A lossy rig, so that the loss paths run too: every 5th tick's
        // first poll goes unanswered (the host retries), every 7th tick
        // gets no reply at all (a missed sample: the controller's
        // prediction), and every 3rd reply comes after a datagram with a
        // bad CRC (a rejection, counted).
        let mut ignored: Option<u32> = None;
        let rig = fake_rig(move |h, c, answered| {
            use exo_testbed::wire::protocol::FLAG_ENABLE;
            let running = c.flags & FLAG_ENABLE != 0 && c.tick > 2;
            if running && (c.tick % 7 == 0 || (c.tick % 5 == 0 && ignored != Some(c.tick))) {
                ignored = Some(c.tick);
                return vec![];
            }
            let seq = answered + 1;
            let reply = healthy_reply(h.seq, c.tick, [0.0, -0.1], seq, seq as u64 * 100);
            if running && c.tick % 3 == 0 {
                let mut bad = reply.clone();
                bad[30] ^= 0x01;
                vec![bad, reply]
            } else {
                vec![reply]
            }
        });
        let OnFake {
            out,
            stats,
            allocations,
        } = loop_on_fake(rig, cycles, 50);
        // Through the plan (a tick this machine dropped is one sample
        // fewer: the plan caught up; its last sample always runs).
        assert!(out.stop.is_none(), "{:?}", out.stop);
        let last = (out.trace.t.last().unwrap() / 0.002 + 1e-9).floor() as usize;
        assert!(last >= cycles - 1, "the last sample at tick {last}");
        // The loss paths ran, in proportion to the cycles.
        assert!(stats.retries >= (cycles / 10) as u64, "{stats:?}");
        assert!(stats.missed_samples >= (cycles / 10) as u64, "{stats:?}");
        assert!(stats.rejected.total() >= (cycles / 5) as u64, "{stats:?}");
        allocations
    };
    let (short, long) = (allocations(50), allocations(150));
    eprintln!("allocations on the loop's thread, retries, missed samples and bad datagrams included: {short} in 50 cycles, {long} in 150");
    assert_eq!(short, long, "the loop allocates per cycle");
}

/// The operator's first SIGINT mid-run: the controlled stop is planned and
/// played (0.5 s of move and 0.5 s of ramp at 2 ms) on the loop's thread
/// without an allocation: the run with the stop makes as many on that
/// thread as the same run without it (the trace and the log have room
/// for a stop from anywhere, `Plan::stop_capacity`, and the stop's move
/// is searched on the stack), over a deck too (the move's clearance
/// checked on the foot plate's pose alone, `LinkChain::pose_of`).
#[test]
fn a_signal_stop_allocates_nothing_on_the_loops_thread() {
    let _rt = real_time();
    let run = |at: Option<usize>, deck: bool| {
        FAKE_SIGINT_AT.with(|a| a.set(at));
        FAKE_DECK.with(|d| d.set(deck));
        let rig = fake_rig(move |h, c, answered| {
            let seq = answered + 1;
            vec![healthy_reply(
                h.seq,
                c.tick,
                [0.0, -0.1],
                seq,
                seq as u64 * 100,
            )]
        });
        loop_on_fake(rig, 100, 50)
    };
    for deck in [false, true] {
        let clean = run(None, deck);
        let stopped = run(Some(30), deck);
        assert!(clean.out.stop.is_none(), "{:?}", clean.out.stop);
        let stop = stopped.out.stop.as_ref().expect("the operator's stop");
        assert_eq!(stop.reason(), "operator", "{stop}");
        assert!(
            stopped.out.trace.t.len() > 300,
            "the controlled stop was played: {}",
            stopped.out.trace.t.len()
        );
        assert_eq!(
            clean.allocations, stopped.allocations,
            "deck {deck}: the controlled stop allocates on the loop's thread"
        );
    }
}

/// The rig's clock has its own origin: one 2⁶² µs (146 000 years) ahead
/// runs exactly as one from 0 (the plan on the loop's time, the rig's
/// timestamps only ordered, logged in µs from the session's first), and one that steps back mid-run has its
/// replies rejected as out of order, never used, until the host's
/// watchdog stops the run (the document's "a timestamp no earlier than the
/// last accepted one's").
#[test]
fn a_rig_clock_offset_changes_nothing_and_a_clock_going_back_is_refused() {
    let _rt = real_time();
    let cycles = 60;
    let (zero, _) = run_against(|n| n as u64 * 2_000, cycles);
    let (far, _) = run_against(|n| (1u64 << 62) + n as u64 * 2_000, cycles);
    for (name, o) in [("origin 0", &zero), ("origin 2^62 us", &far)] {
        assert!(o.stop.is_none(), "{name}: {:?}", o.stop);
        // The plan ran to its end (a tick this machine dropped is one
        // sample fewer: the plan caught up; its last sample always runs).
        let last = (o.trace.t.last().unwrap() / 0.002 + 1e-9).floor() as usize;
        assert!(last >= cycles - 1, "{name}: the last sample at tick {last}");
    }
    // `t_backend` is the rig's own clock from the session's first
    // measurement, in integer µs: the far rig's (2⁶² µs out, 146 000 years,
    // where an f64 of seconds resolves 1 ms) is the near one's to the
    // microsecond. Each run's are in order.
    for o in [&zero, &far] {
        let tb = &o.trace.t_backend;
        assert!(tb.iter().all(|t| (0.0..10.0).contains(t)), "{:?}", &tb[..3]);
        assert!(tb.windows(2).all(|w| w[1] >= w[0]));
    }
    // The fake rig stamps reply n at n × 2000 µs (from its origin): from
    // the session's first, every stamp is a whole 2 ms, to the µs (an f64
    // of seconds at the far origin would be off by up to 0.5 ms).
    for o in [&zero, &far] {
        assert!(
            o.trace
                .t_backend
                .iter()
                .all(|t| ((t * 1e6).round() as u64).is_multiple_of(2_000)),
            "{:?}",
            &o.trace.t_backend[..5]
        );
    }
    // And the rig's clock never reaches the control: where both runs kept
    // the loop's time and every reply (no tick or reply lost to the
    // machine), they commanded the very same torques.
    let on_time = |o: &exo_testbed::runtime::LoopOutcome| {
        o.trace
            .t
            .iter()
            .enumerate()
            .all(|(k, t)| (t - k as f64 * 0.002).abs() < 1e-12)
            && o.trace.fresh.iter().all(|f| *f)
    };
    if on_time(&zero) && on_time(&far) {
        assert_eq!(zero.trace.tau, far.trace.tau);
    } else {
        eprintln!("this machine dropped a tick or a reply: the torques are not compared");
    }
    // The rig's clock steps back (a reboot of its clock) at reply 30:
    // every reply after is older than the last one accepted.
    let (back, stats) = run_against(
        |n| {
            if n < 30 {
                1_000_000_000 + n as u64 * 2_000
            } else {
                n as u64 * 2_000
            }
        },
        cycles,
    );
    let stop = back.stop.as_ref().expect("a run on refused replies stops");
    assert_eq!(stop.reason(), "link-lost", "{stop}");
    assert!(back.trace.t.len() < cycles);
    assert!(stats.rejected.get(Reject::OutOfOrder) >= 20, "{stats:?}");
    // (and the hello's answer, and the fake rig's confirmation of the
    // drives off after the stop: `off_reply`)
    let confirmed = stats.drives_off.is_some_and(|d| d.confirmed);
    assert!(
        stats.accepted <= 30 + u64::from(confirmed),
        "only replies 1-29 may be used: {stats:?}"
    );
}

/// The operator's stop, in real time: SIGTERM to a `testbed deploy`
/// process 0.7 s into its loop on `rig-loopback.toml` against a `testbed rig-emulator`
/// process. The deploy stops at once (category 0), the rig receives the
/// drives-off commands from the host before its own watchdog could trip,
/// the drives are confirmed off, and the run CSV, the events and
/// summary.json are on disk with `stop.reason` operator; exit 143.
#[test]
fn sigterm_stops_a_deploy_with_the_drives_off_and_the_run_on_disk() {
    let _rt = real_time();
    // Its session ends 0.5 s after the host's last command, not 1 s: the
    // deploy sends a command every period from its first until its
    // drives-off is confirmed, and with the drives on a pause of 50 ms
    // already trips the rig's watchdog, which this test refuses.
    let emu = EmulatorProc::start("scenarios/rig-loopback.toml", &[], 0.5);
    let dir = tmp("rig-sigterm");
    // About the signal, not the link: a stall must not stop it first.
    let scenario = lenient_loopback(&dir, false);
    let mut deploy = deploy_process_of(&format!("udp://127.0.0.1:{}", emu.port), &dir, &scenario)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Into the loop (its first rows streamed), then 0.7 s on.
    let csv = dir.join("run-tsc-ladrc.csv");
    wait_for_a_streamed_row(&csv);
    std::thread::sleep(Duration::from_millis(700));
    // SAFETY: a signal to our own child.
    unsafe {
        libc::kill(deploy.id() as i32, libc::SIGTERM);
    }
    let deadline = Instant::now() + Duration::from_secs(20);
    let status = loop {
        if let Some(s) = deploy.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "deploy did not end");
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    deploy
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let log = emu.finish();
    assert_eq!(status.code(), Some(143), "{err}\n{log}");
    assert!(err.contains("SIGTERM"), "{err}");
    // The host's drives-off came; the rig's own watchdog never tripped.
    assert!(drives_off_received(&log) >= 3, "{log}");
    assert!(!log.contains("rig watchdog:"), "{log}");
    // An idle longer than the rig's watchdog is the session's end.
    assert!(log.contains("the host was silent for 0.5 s"), "{log}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let stop = &summary["runs"][0]["stop"];
    assert_eq!(stop["reason"], "operator", "{stop}");
    assert!(
        stop["message"].as_str().unwrap().contains("SIGTERM"),
        "{stop}"
    );
    assert_eq!(summary["rig"]["link"]["drives_off"]["confirmed"], true);
    let rows = csv_rows(&dir);
    assert!(rows.len() > 50, "{} rows", rows.len());
    assert!(dir.join("rig-events.csv").exists());
    // The key appears in no output file, nor in what either side printed.
    let key = "5c".repeat(32);
    for f in std::fs::read_dir(&dir).unwrap() {
        let bytes = std::fs::read(f.unwrap().path()).unwrap();
        let text = String::from_utf8_lossy(&bytes).to_lowercase();
        assert!(!text.contains(&key), "the key is in an output file");
        assert!(
            !bytes.windows(32).any(|w| w == [0x5c; 32]),
            "raw key bytes in an output file"
        );
    }
    assert!(!err.contains(&key) && !log.contains(&key));
}

/// An output directory that cannot be made is refused before the rig is
/// touched: a rig listening on loopback receives nothing.
#[test]
fn an_unwritable_out_is_refused_before_the_rig_is_touched() {
    let _rt = real_time();
    let rig = UdpSocket::bind("127.0.0.1:0").unwrap();
    rig.set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    let url = format!("udp://{}", rig.local_addr().unwrap());
    let out = deploy_process(&url, std::path::Path::new("/dev/null/x"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("/dev/null/x") && err.contains("cannot write"),
        "{err}"
    );
    let mut buf = [0u8; 256];
    assert!(
        rig.recv_from(&mut buf).is_err(),
        "the rig was sent a datagram"
    );
}

/// `kill -9` of a deploy 1.3 s into its loop: the streamed run CSV holds
/// the samples up to at most a second before the kill (it is flushed every
/// 0.25 s).
#[test]
fn sigkill_loses_at_most_a_second_of_the_log() {
    let _rt = real_time();
    let emu = EmulatorProc::start("scenarios/rig-loopback.toml", &[], 1.0);
    let dir = tmp("rig-sigkill");
    // What this test is about is the log, not the link: a stall of the
    // emulator must not end the run before the kill (once in five fresh
    // clones here, the log ended at 1.44 s of a run killed at 2.50 s), nor
    // one of the deploy trip the rig's watchdog.
    let scenario = lenient_loopback(&dir, true);
    let mut deploy = deploy_process_of(&format!("udp://127.0.0.1:{}", emu.port), &dir, &scenario)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let csv = dir.join("run-tsc-ladrc.csv");
    // The loop has begun once the first rows are on disk.
    wait_for_a_streamed_row(&csv);
    let begun = Instant::now();
    std::thread::sleep(Duration::from_millis(1300));
    let ran = begun.elapsed().as_secs_f64();
    deploy.kill().unwrap();
    deploy.wait().unwrap();
    drop(emu);
    // Whole rows only: the file ends with a complete line of every column.
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        text.ends_with('\n'),
        "a torn last row: {:?}",
        &text[text.len().saturating_sub(80)..]
    );
    let row = text.lines().last().unwrap();
    assert_eq!(
        row.split(',').count(),
        exo_testbed::trace::RUN_COLUMNS.len(),
        "{row}"
    );
    // The run was still going when it was killed: no stop row, no summary.
    assert!(
        !row.ends_with(",1") && !dir.join("summary.json").exists(),
        "the deploy stopped by itself before the kill: {row}"
    );
    let last: f64 = row.split(',').next().unwrap().parse().unwrap();
    eprintln!("killed {ran:.2} s after the first streamed rows; the log reaches t = {last:.2} s");
    // The first rows were seen at most 0.25 s (a flush) after t = 0.
    assert!(
        last >= ran - 1.0,
        "the log ends at {last} s, {ran} s into the run"
    );
}

/// A second sender on 127.0.0.1 that has read the document but not the
/// key (it signs with the all-zero key of `--insecure-no-key`, its best
/// guess): before the host, during its session and in the host's silence
/// after it, its hellos go unanswered, its enabling commands are dropped
/// as bad-MAC or foreign, and the host's run is unaffected; the drives go
/// on once, for the host. On version 1 its first command opened the
/// session and enabled the drives.
#[test]
fn a_sender_without_the_key_never_enables_the_drives() {
    use exo_testbed::wire::protocol::{encode_command, encode_hello, CommandMsg, FLAG_ENABLE};
    let _rt = real_time();
    // The default 1 s of silence before the session ends: the attacks
    // after the host's last command (about 0.3 s of them) must all reach
    // a live session.
    let emu = EmulatorProc::start("scenarios/rig-loopback.toml", &[], 1.0);
    let rig: std::net::SocketAddr = format!("127.0.0.1:{}", emu.port).parse().unwrap();
    let attacker = UdpSocket::bind("127.0.0.1:0").unwrap();
    attacker
        .set_read_timeout(Some(Duration::from_millis(30)))
        .unwrap();
    let guess = SessionAuth::hello(LinkKey::INSECURE, [0x42; 16]);
    let mut seq = 0u32;
    // A hello and five enabling commands; true if anything came back.
    let attack = |seq: &mut u32| -> bool {
        let mut buf = [0u8; MAX_LEN];
        *seq += 1;
        let n = encode_hello(&mut buf, *seq, *seq as u64, &guess);
        attacker.send_to(&buf[..n], rig).unwrap();
        for _ in 0..5 {
            *seq += 1;
            let c = CommandMsg {
                tick: *seq,
                flags: FLAG_ENABLE | exo_testbed::wire::protocol::FLAG_REQUEST,
                value: [20.0, 20.0],
                watchdog_us: 0,
                damping: [0.0; 2],
            };
            let n = encode_command(&mut buf, *seq, *seq as u64, &c, &guess);
            attacker.send_to(&buf[..n], rig).unwrap();
        }
        let mut rx = [0u8; 256];
        attacker.recv_from(&mut rx).is_ok()
    };
    assert!(
        !attack(&mut seq),
        "the rig answered a sender without the key"
    );
    // A host and rig that wait out 0.2 s of silence, as
    // [`lenient_loopback`]'s do: this test is about the key, not the
    // link's timing, and a stall of this shared machine (two missed
    // periods in a row at the default `watchdog_periods = 2`, 1 run in 15
    // with two CPU hogs) must not end the host's run.
    let spec = RigSpec {
        reply_timeout: 0.8,
        watchdog_periods: 20,
        rig_watchdog_periods: 20,
        ..RigSpec::default()
    };
    let rig_watchdog = Duration::from_secs_f64(0.01 * f64::from(spec.rig_watchdog_periods));
    let mut host = UdpRig::connect(UdpRigConfig {
        addr: rig,
        period: 0.01,
        spec,
        expected_ticks: 100,
        motors: [None, None],
        key: test_key(),
    })
    .unwrap();
    host.activate()
        .expect("the host with the key enables the drives");
    // The attacker tries 4 times during the session (the host's 40
    // periods take about 340 ms) from a thread of its own, so that its
    // waits for an answer (30 ms each) never hold up the host's commands.
    std::thread::scope(|s| {
        let attacks = s.spawn(|| {
            let mut answered = 0;
            for _ in 0..4 {
                std::thread::sleep(Duration::from_millis(40));
                answered += usize::from(attack(&mut seq));
            }
            answered
        });
        for _ in 0..40 {
            // In real time a reply may come late on a loaded machine
            // (counted stale or missed); the attack must cost nothing else.
            host.read().expect("the host's run goes on");
            host.write(&DriveCommand::torque(Vector2::zeros())).unwrap();
            std::thread::sleep(Duration::from_millis(8));
        }
        assert_eq!(attacks.join().unwrap(), 0, "answered during the session");
    });
    host.deactivate().unwrap();
    let stats = host.stats();
    drop(host);
    // The host fell silent: the attacker tries to take over at once, while
    // the rig's session is still live, and again once the rig's watchdog
    // has run out.
    assert!(!attack(&mut seq), "answered as the host fell silent");
    std::thread::sleep(rig_watchdog);
    for _ in 0..2 {
        assert!(!attack(&mut seq), "answered after the host fell silent");
    }
    let log = emu.finish();
    eprintln!("host: {stats:?}");
    assert!(stats.missed_samples <= 2, "{stats:?}");
    let stale = stats.rejected.get(Reject::Stale);
    assert_eq!(stats.rejected.total(), stale, "{stats:?}");
    assert_eq!(log.matches("host command: drives on").count(), 1, "{log}");
    assert!(log.contains("with a bad MAC so far"), "{log}");
    let foreign: u64 = log
        .split("foreign ")
        .nth(1)
        .and_then(|r| r.split(',').next()?.parse().ok())
        .unwrap();
    assert!(foreign >= 6 * 7, "{log}");
}

/// The minimal rig and host of `tests/python/rig_v3_vectors.py`, written
/// from docs/rig-protocol.md alone with Python's standard library,
/// interoperate with `testbed deploy` and `testbed rig-emulator`: every
/// tag each side sends verifies on the other. The Python rig presses its
/// e-stop after 100 polls, so the deploy ends there, drives confirmed off.
/// Skipped, saying so, where no python3 is on the machine.
#[test]
fn an_independent_python_rig_and_host_interoperate() {
    let _rt = real_time();
    let script = repo("tests/python/rig_v3_vectors.py");
    let key = test_key_file();
    let py = Command::new("python3")
        .arg(&script)
        .arg("rig")
        .arg(&key)
        .stdout(Stdio::piped())
        .spawn();
    let mut py = match py {
        Ok(py) => py,
        // A check that cannot run fails, unless skipped on purpose.
        Err(e) if std::env::var_os("EXO_TESTBED_SKIP_PYTHON").is_some() => {
            eprintln!("SKIPPED (EXO_TESTBED_SKIP_PYTHON): no python3 ({e}): the interoperability check did not run");
            return;
        }
        Err(e) => panic!("python3 is needed for the interoperability check ({e}); install it, or set EXO_TESTBED_SKIP_PYTHON=1 to skip it knowingly"),
    };
    let mut out = BufReader::new(py.stdout.take().unwrap());
    let mut first = String::new();
    out.read_line(&mut first).unwrap();
    let url = format!("udp://{}", first.trim().split("udp://").nth(1).unwrap());
    let dir = tmp("rig-python");
    // The Python rig answers in real time from an interpreter, which this
    // shared machine stalls now and then (1 run in 20: 19 re-sent polls,
    // 3 missed samples; once two missed in a row, a link-lost stop): what
    // this test is about is the tags, not the timing.
    let deploy = deploy_process_of(&url, &dir, &lenient_loopback(&dir, false))
        .output()
        .unwrap();
    let mut said = String::new();
    out.read_to_string(&mut said).unwrap();
    let _ = py.wait();
    let err = String::from_utf8_lossy(&deploy.stderr);
    assert_eq!(deploy.status.code(), Some(1), "{err}\n{said}");
    assert!(err.contains("e-stop pressed"), "{err}");
    assert!(said.contains(" 0 refused"), "{said}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let link = &summary["rig"]["link"];
    assert_eq!(link["rejected"]["bad_mac"], 0, "{link}");
    // Every reply verified: accepted, or (answering a re-sent poll whose
    // first reply was used) dropped as stale after its tag was checked.
    let verified = link["accepted"].as_u64().unwrap() + link["rejected"]["stale"].as_u64().unwrap();
    assert!(verified > 90, "{link}");
    assert_eq!(link["drives_off"]["confirmed"], true, "{link}");
    // The Python host against the emulator, which ends 0.5 s after the
    // host's last poll, not 1 s: the host polls every 10 ms from its first
    // poll to its last (about 60 ms), so only a stall of the interpreter
    // over 0.5 s in that span would end the session early.
    let emu = EmulatorProc::start("scenarios/rig-loopback.toml", &[], 0.5);
    let host = Command::new("python3")
        .arg(&script)
        .arg("host")
        .arg(format!("127.0.0.1:{}", emu.port))
        .arg(&key)
        .output()
        .unwrap();
    let log = emu.finish();
    let said = String::from_utf8_lossy(&host.stdout);
    assert!(host.status.success(), "{said}\n{log}");
    assert!(said.contains("5 of 5 measurements verified"), "{said}");
    assert!(log.contains("rejected 0"), "{log}");
}

/// `rig-emulator --idle` ends the session after that much of the host's
/// silence, but never before the rig's watchdog has run out: a host that
/// falls silent with the drives on (here 50 ms of `--idle` against the
/// host's 0.2 s watchdog) sees the watchdog disable them first.
#[test]
fn the_emulators_session_outlasts_its_watchdog() {
    let _rt = real_time();
    let emu = EmulatorProc::start("scenarios/rig-loopback.toml", &[], 0.05);
    let rig: std::net::SocketAddr = format!("127.0.0.1:{}", emu.port).parse().unwrap();
    let spec = RigSpec {
        reply_timeout: 0.8,
        watchdog_periods: 20,
        rig_watchdog_periods: 20,
        ..RigSpec::default()
    };
    let mut host = UdpRig::connect(UdpRigConfig {
        addr: rig,
        period: 0.01,
        spec,
        expected_ticks: 10,
        motors: [None, None],
        key: test_key(),
    })
    .unwrap();
    host.activate().expect("the drives go on");
    for _ in 0..5 {
        host.read().expect("the run goes on");
        host.write(&DriveCommand::torque(Vector2::zeros())).unwrap();
        std::thread::sleep(Duration::from_millis(8));
    }
    // Silent with the drives on: no disabling command (dropping the host
    // would send them), its socket kept open until the emulator is done.
    let started = Instant::now();
    let log = emu.finish();
    eprintln!("{log}");
    assert!(
        log.contains("rig watchdog: no valid command for 200.0 ms; drives off"),
        "{log}"
    );
    assert!(log.contains("the host was silent for 0.2 s"), "{log}");
    assert!(started.elapsed() >= Duration::from_millis(150), "{log}");
    std::mem::forget(host);
}
