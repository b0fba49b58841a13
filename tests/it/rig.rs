//! The rig protocol's decoder and sequence filter: property tests, no
//! network (the loopback tests are in `tests/rig_loopback/`).

use proptest::prelude::*;

use exo_testbed::wire::auth::{LinkKey, SessionAuth};
use exo_testbed::wire::protocol::{
    authenticate, crc32, decode, decode_authenticated, encode_command, encode_hello,
    encode_hello_ack, encode_measurement, CommandMsg, Datagram, Header, Kind, MeasurementMsg,
    Reject, SequenceFilter, COMMAND_LEN, MAX_LEN, MEASUREMENT_LEN,
};

/// The worked example's key (bytes 0x00 … 0x1f) and nonces (0xa0 … 0xaf,
/// 0xb0 … 0xbf), as docs/rig-protocol.md gives them.
fn example_auth() -> SessionAuth {
    let nonce = |from: u8| std::array::from_fn(|i| from + i as u8);
    SessionAuth::new(
        LinkKey::from_bytes(std::array::from_fn(|i| i as u8)),
        nonce(0xa0),
        nonce(0xb0),
    )
}

/// The hex bytes of the first code block after `heading` in the protocol
/// document (each line's bytes before three spaces).
fn documented_bytes(heading: &str) -> Vec<u8> {
    let doc = std::fs::read_to_string(crate::common::repo("docs/rig-protocol.md")).unwrap();
    let block = doc
        .split(heading)
        .nth(1)
        .and_then(|s| s.split("```").nth(1))
        .expect("the example block");
    block
        .lines()
        .flat_map(|l| l.split("   ").next().unwrap_or("").split_whitespace())
        .map(|h| u8::from_str_radix(h, 16).expect("hex byte"))
        .collect()
}

#[test]
fn crc32_is_crc_32_iso_hdlc() {
    // The check value of the CRC catalogue for "123456789".
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
}

/// The worked example of docs/rig-protocol.md, byte for byte: the hello,
/// its answer and a command, with the document's key and nonces.
#[test]
fn the_documented_example_is_what_the_encoder_writes() {
    let auth = example_auth();
    let hello_auth = SessionAuth::hello(
        LinkKey::from_bytes(std::array::from_fn(|i| i as u8)),
        auth.host_nonce,
    );
    let mut buf = [0u8; MAX_LEN];
    let n = encode_hello(&mut buf, 11, 999_000, &hello_auth);
    let hello = documented_bytes("### The hello");
    assert_eq!(hex(&hello), hex(&buf[..n]), "the hello");
    assert!(authenticate(&hello, &hello_auth).is_ok());
    let n = encode_hello_ack(&mut buf, 1, 0, 11, &auth);
    let ack = documented_bytes("### Its answer");
    assert_eq!(hex(&ack), hex(&buf[..n]), "the answer");
    assert!(decode_authenticated(&ack, &auth).is_ok());
    let bytes = documented_bytes("### A command");
    let mut buf = [0u8; MAX_LEN];
    let c = CommandMsg {
        tick: 7,
        flags: 0x03,
        value: [1.5, -0.25],
        watchdog_us: 50_000,
        damping: [40.0, 0.5],
    };
    let n = encode_command(&mut buf, 12, 1_000_000, &c, &auth);
    assert_eq!(hex(&bytes), hex(&buf[..n]), "the command");
    assert!(
        matches!(decode_authenticated(&bytes, &auth), Ok(Datagram::Command(h, d)) if h.seq == 12 && d == c)
    );
    // Another session's nonces, or no key, do not verify.
    let other = SessionAuth::new(LinkKey::INSECURE, auth.host_nonce, auth.rig_nonce);
    assert_eq!(authenticate(&bytes, &other), Err(Reject::BadMac));
    let next = SessionAuth::new(
        LinkKey::from_bytes(std::array::from_fn(|i| i as u8)),
        auth.host_nonce,
        [0xb1; 16],
    );
    assert_eq!(authenticate(&bytes, &next), Err(Reject::BadMac));
}

/// Bytes as the document writes them: two hex digits each, 16 a line.
fn hex(b: &[u8]) -> String {
    b.chunks(16)
        .map(|l| {
            l.iter()
                .map(|x| format!("{x:02x}"))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// `[rig.current]`: i = τ / (k_t N) and back.
#[test]
fn current_and_torque_convert_both_ways() {
    let c = exo_testbed::scenario::CurrentSpec {
        torque_constant: [0.07, 0.05],
        gear_ratio: [100.0, 80.0],
    };
    assert!((c.current(0, 14.0) - 2.0).abs() < 1e-12);
    assert!((c.current(1, 8.0) - 2.0).abs() < 1e-12);
    for tau in [-60.0, -1.5, 0.0, 3.25, 60.0] {
        assert!((c.torque(1, c.current(1, tau)) - tau).abs() < 1e-12);
    }
}

fn measurement_strategy() -> impl Strategy<Value = MeasurementMsg> {
    (
        any::<u32>(),
        any::<u32>(),
        any::<u16>(),
        any::<[f32; 2]>(),
        any::<[f32; 2]>(),
        any::<[f32; 2]>(),
        any::<f32>(),
    )
        .prop_map(
            |(ack, tick, status, theta, theta_dot, tau_hr, foot_force)| MeasurementMsg {
                ack,
                tick,
                status,
                theta,
                theta_dot,
                tau_hr,
                foot_force,
            },
        )
}

fn command_strategy() -> impl Strategy<Value = CommandMsg> {
    (
        any::<u32>(),
        any::<u8>(),
        any::<[f32; 2]>(),
        any::<u32>(),
        any::<[f32; 2]>(),
    )
        .prop_map(|(tick, flags, value, watchdog_us, damping)| CommandMsg {
            tick,
            flags,
            value,
            watchdog_us,
            damping,
        })
}

/// Bit-exact comparison (NaN payloads included).
fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_are_rejected_without_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        prop_assert!(decode(&bytes).is_err());
    }

    #[test]
    fn random_bytes_behind_a_good_header_are_rejected(
        kind in 0u8..4, body in proptest::collection::vec(any::<u8>(), 0..80)
    ) {
        // Magic and version right, the rest random: the CRC (or the
        // length) still rejects it.
        let mut bytes = b"EXOT\x02".to_vec();
        bytes.push(kind);
        bytes.extend(body);
        prop_assert!(decode(&bytes).is_err());
    }

    #[test]
    fn measurements_round_trip(m in measurement_strategy(), seq in any::<u32>(), ts in any::<u64>()) {
        let mut buf = [0u8; MAX_LEN];
        let n = encode_measurement(&mut buf, seq, ts, &m, &example_auth());
        prop_assert_eq!(n, MEASUREMENT_LEN);
        match decode(&buf[..n]) {
            Ok(Datagram::Measurement(h, d)) => {
                prop_assert_eq!(h, Header { kind: Kind::Measurement, seq, timestamp_us: ts });
                prop_assert_eq!((d.ack, d.tick, d.status), (m.ack, m.tick, m.status));
                prop_assert!(same_bits(&d.theta, &m.theta) && same_bits(&d.theta_dot, &m.theta_dot));
                prop_assert!(same_bits(&d.tau_hr, &m.tau_hr) && same_bits(&[d.foot_force], &[m.foot_force]));
            }
            other => prop_assert!(false, "decoded {:?}", other),
        }
    }

    #[test]
    fn commands_round_trip(c in command_strategy(), seq in any::<u32>(), ts in any::<u64>()) {
        let mut buf = [0u8; MAX_LEN];
        let n = encode_command(&mut buf, seq, ts, &c, &example_auth());
        prop_assert_eq!(n, COMMAND_LEN);
        match decode(&buf[..n]) {
            Ok(Datagram::Command(h, d)) => {
                prop_assert_eq!(h.seq, seq);
                prop_assert_eq!((d.tick, d.flags, d.watchdog_us), (c.tick, c.flags, c.watchdog_us));
                prop_assert!(same_bits(&d.value, &c.value));
            }
            other => prop_assert!(false, "decoded {:?}", other),
        }
    }

    #[test]
    fn any_flipped_bit_is_rejected(m in measurement_strategy(), bit in 0usize..(MEASUREMENT_LEN * 8)) {
        let mut buf = [0u8; MAX_LEN];
        let n = encode_measurement(&mut buf, 7, 9, &m, &example_auth());
        buf[bit / 8] ^= 1 << (bit % 8);
        prop_assert!(decode(&buf[..n]).is_err());
    }

    #[test]
    fn a_flipped_bit_under_a_good_crc_fails_the_mac(m in measurement_strategy(), bit in (20 * 8usize)..((MEASUREMENT_LEN - 4) * 8)) {
        // Past the header (whose checks come first), any changed bit with
        // the CRC made good again: only the tag can tell.
        let mut buf = [0u8; MAX_LEN];
        let n = encode_measurement(&mut buf, 7, 9, &m, &example_auth());
        buf[bit / 8] ^= 1 << (bit % 8);
        let crc = crc32(&buf[..n - 4]);
        buf[n - 4..n].copy_from_slice(&crc.to_le_bytes());
        prop_assert!(decode(&buf[..n]).is_ok());
        prop_assert_eq!(decode_authenticated(&buf[..n], &example_auth()), Err(Reject::BadMac));
    }

    #[test]
    fn truncated_and_padded_datagrams_are_rejected(c in command_strategy(), cut in 0usize..COMMAND_LEN, pad in 1usize..20) {
        let mut buf = [0u8; MAX_LEN];
        let n = encode_command(&mut buf, 1, 2, &c, &example_auth());
        prop_assert_eq!(decode(&buf[..cut]), Err(Reject::Truncated));
        let mut long = buf[..n].to_vec();
        long.extend(std::iter::repeat_n(0u8, pad));
        prop_assert_eq!(decode(&long), Err(Reject::BadLength));
    }

    #[test]
    fn other_versions_are_rejected_even_with_a_good_crc(m in measurement_strategy(), version in any::<u8>()) {
        prop_assume!(version != exo_testbed::wire::protocol::VERSION);
        let mut buf = [0u8; MAX_LEN];
        let n = encode_measurement(&mut buf, 1, 2, &m, &example_auth());
        buf[4] = version;
        let crc = crc32(&buf[..n - 4]);
        buf[n - 4..n].copy_from_slice(&crc.to_le_bytes());
        prop_assert_eq!(decode(&buf[..n]), Err(Reject::BadVersion));
    }

    #[test]
    fn replayed_and_reordered_sequence_numbers_are_rejected(
        start in any::<u32>(), steps in proptest::collection::vec(1u32..5, 2..50), pick in any::<prop::sample::Index>()
    ) {
        // A stream with rising sequence numbers (across the 2^32 wrap) and
        // timestamps is accepted whole; replaying any earlier datagram is
        // then rejected.
        let mut f = SequenceFilter::default();
        let (mut seq, mut ts) = (start, 1_000u64);
        let mut seen = Vec::new();
        for s in &steps {
            seq = seq.wrapping_add(*s);
            ts += 1000;
            let h = Header { kind: Kind::Measurement, seq, timestamp_us: ts };
            prop_assert_eq!(f.accept(&h), Ok(()));
            seen.push(h);
        }
        let old = seen[pick.index(seen.len())];
        let r = f.accept(&old);
        prop_assert!(r == Err(Reject::Duplicate) || r == Err(Reject::OutOfOrder), "{:?}", r);
        let last = seen[seen.len() - 1];
        prop_assert_eq!(f.accept(&last), Err(Reject::Duplicate));
    }
}

/// The document's session start says what `deploy` does before it enables
/// anything: as many drives-off polls as `PREFLIGHT_TRIES`, the pose checked
/// against `[safety] rest` within `rest_tolerance`, and ENABLE never set on
/// a refusal (`tests/rig_loopback/` checks that behaviour on the wire);
/// and its frozen-encoder rule is the monitor's window and speed.
#[test]
fn the_documented_session_start_is_the_hosts() {
    use exo_testbed::deploy::PREFLIGHT_TRIES;
    use exo_testbed::safety::{FROZEN_SPEED, FROZEN_WINDOW};
    let doc = std::fs::read_to_string(crate::common::repo("docs/rig-protocol.md")).unwrap();
    let words = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
    let start = words(
        doc.split("Session start:")
            .nth(1)
            .and_then(|s| s.split("\n\n").next())
            .expect("a session start paragraph"),
    );
    for needle in [
        "polls with ENABLE clear (drives off)".to_string(),
        format!("up to {PREFLIGHT_TRIES} times"),
        "within `[safety] rest_tolerance` of `[safety] rest`".to_string(),
        "never sets ENABLE".to_string(),
    ] {
        assert!(start.contains(&needle), "{needle:?} not in: {start}");
    }
    let rule = format!("for {FROZEN_WINDOW} s while |θ̇| > {FROZEN_SPEED} rad/s");
    assert!(words(&doc).contains(&rule), "{rule:?} not in the document");
    // One drives-off count, the host's (tests/rig_loopback/ counts them
    // at the rig on each kind of stop).
    let offs = format!(
        "sends exactly {} drives-off commands",
        exo_testbed::rig::udp::OFF_REPEATS
    );
    assert!(words(&doc).contains(&offs), "{offs:?} not in the document");
    assert!(
        !words(&doc).contains("three times"),
        "an old count in the document"
    );
}

/// The protocol document's Conventions table is the host's: each joint's
/// limits are the shipped URDF's, its positive angle moves the foot the way
/// the document says (the URDF's kinematics), and positive torque
/// accelerates it that way (the analytic model's dynamics). A rig wired from
/// a document with the knee's sign flipped is unstable within a few ticks.
#[test]
fn the_documented_conventions_are_the_urdfs_and_the_models() {
    use exo_testbed::model::{Dynamics, ExoModel, LinkChain};
    use nalgebra::Vector2;
    let doc = std::fs::read_to_string(crate::common::repo("docs/rig-protocol.md")).unwrap();
    let model = ExoModel::embedded().unwrap();
    let chain = LinkChain::from_robot(&model.robot);
    // The ankle (the foot link's origin) in the world, x forward.
    let foot_x = |hip: f64, knee: f64| {
        let poses = chain.body_poses(|j| match j {
            "hip" => hip,
            "knee" => knee,
            _ => 0.0,
        });
        poses
            .iter()
            .find(|p| p.name == "exo/foot")
            .unwrap()
            .pose
            .translation
            .x
    };
    let number = |cell: &str| -> f64 {
        cell.split_whitespace()
            .next()
            .unwrap()
            .replace('−', "-")
            .parse()
            .unwrap_or_else(|e| panic!("{cell:?}: {e}"))
    };
    for (i, joint) in ["hip", "knee"].into_iter().enumerate() {
        let row = doc
            .lines()
            .find(|l| l.starts_with(&format!("| {joint} |")))
            .unwrap_or_else(|| panic!("no Conventions row for {joint}"));
        let cells: Vec<&str> = row.trim_matches('|').split('|').map(str::trim).collect();
        let [_, zero, positive, lower, upper, torque] = cells[..] else {
            panic!("{joint}: six cells expected: {row}")
        };
        assert!(
            (number(lower) - model.limits.lower[i]).abs() < 1e-4,
            "{joint}: {row}"
        );
        assert!(
            (number(upper) - model.limits.upper[i]).abs() < 1e-4,
            "{joint}: {row}"
        );
        // Which way a positive angle moves the foot, and what that is called.
        let e = 1e-3;
        let dx = if i == 0 {
            foot_x(e, 0.0) - foot_x(0.0, 0.0)
        } else {
            foot_x(0.0, e) - foot_x(0.0, 0.0)
        };
        let forward = dx > 0.0;
        // Forward is flexion at the hip and extension at the knee.
        let word = match (i, forward) {
            (0, true) | (1, false) => "flexion",
            _ => "extension",
        };
        let other = if word == "flexion" {
            "extension"
        } else {
            "flexion"
        };
        assert!(
            positive.starts_with(word)
                && positive.contains(if forward { "forward" } else { "backward" }),
            "{joint}: a positive angle moves the foot {} ({dx:+.2e} m per mrad), so it is {word}; the document says {positive:?}",
            if forward { "forward" } else { "backward" }
        );
        assert!(
            upper.contains(word) && lower.contains(other),
            "{joint}: {row}"
        );
        assert!(!zero.is_empty());
        // Positive torque from rest, gravity held: the angle's acceleration.
        let theta = Vector2::zeros();
        let mut tau = model.params.gravity(&theta);
        tau[i] += 1.0;
        let acc = model
            .params
            .forward_dynamics(&theta, &Vector2::zeros(), &tau);
        let verb = if acc[i] > 0.0 { word } else { other };
        let verb = if verb == "flexion" {
            "flexes"
        } else {
            "extends"
        };
        assert!(
            torque.contains(&format!("{verb} the {joint}")),
            "{joint}: +1 N·m gives θ̈ = {:+.3} rad/s², so positive torque {verb} the {joint}; the document says {torque:?}",
            acc[i]
        );
    }
    // The measurement table and the torque sign say the same as the table.
    let words = doc.split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(words.contains("positive flexes the hip and extends the knee"));
    let knee_row = doc.lines().find(|l| l.contains("| θ knee |")).unwrap();
    assert!(knee_row.contains("flexion **negative**"), "{knee_row}");
}

/// The command flags the document names are the protocol's, bit for bit.
#[test]
fn the_documented_command_flags_are_the_protocols() {
    use exo_testbed::wire::protocol::{
        FLAG_CURRENT, FLAG_ENABLE, FLAG_REQUEST, FLAG_STOPPING, FLAG_VOLTAGE,
    };
    let doc = std::fs::read_to_string(crate::common::repo("docs/rig-protocol.md")).unwrap();
    let row = doc
        .lines()
        .find(|l| l.starts_with("| 24 | 1 | flags |"))
        .expect("the command's flags row");
    for (name, flag) in [
        ("ENABLE", FLAG_ENABLE),
        ("REQUEST", FLAG_REQUEST),
        ("CURRENT", FLAG_CURRENT),
        ("VOLTAGE", FLAG_VOLTAGE),
        ("STOPPING", FLAG_STOPPING),
    ] {
        let bit = flag.trailing_zeros();
        assert!(
            row.contains(&format!("bit {bit} {name}")),
            "{name} = bit {bit}: {row}"
        );
    }
}

/// An independent implementation of version 2 from the document alone
/// (`tests/python/rig_v3_vectors.py`, Python's standard library) prints
/// the document's worked example byte for byte; skipped, saying so, where
/// no Python is on the machine.
#[test]
fn an_independent_implementation_agrees_with_the_document() {
    let script = crate::common::repo("tests/python/rig_v3_vectors.py");
    for (arg, heading) in [
        ("hello", "### The hello"),
        ("answer", "### Its answer"),
        ("command", "### A command"),
    ] {
        let out = match std::process::Command::new("python3")
            .arg(&script)
            .arg(arg)
            .output()
        {
            Ok(o) => o,
            // A check that cannot run fails, unless skipped on purpose.
            Err(e) if std::env::var_os("EXO_TESTBED_SKIP_PYTHON").is_some() => {
                eprintln!("SKIPPED (EXO_TESTBED_SKIP_PYTHON): no python3 ({e}): the independent check did not run");
                return;
            }
            Err(e) => panic!("python3 is needed for the independent check of the protocol's vectors ({e}); install it, or set EXO_TESTBED_SKIP_PYTHON=1 to skip it knowingly"),
        };
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let printed = String::from_utf8(out.stdout).unwrap();
        assert_eq!(printed.trim(), hex(&documented_bytes(heading)), "{arg}");
    }
}

/// The rig's side of the hello (`wire::handshake`): the same hello from the
/// same address is answered again with the first answer's nonces, not
/// sooner than 2 ms after the last; a nonce offered to another address,
/// or answered before (a session begun, an offer replaced), is a replay;
/// an offer younger than 0.1 s is never pushed out, and answering one
/// again does not keep it young.
#[test]
fn hellos_are_answered_once_and_replays_refused() {
    use exo_testbed::wire::handshake::{Hello, Offers};
    let addr = |p: u16| std::net::SocketAddr::from(([127, 0, 0, 1], p));
    let auth = |n: u8| SessionAuth::new(LinkKey::INSECURE, [n; 16], [0x99; 16]);
    let mut o = Offers::default();
    assert_eq!(o.judge(addr(1), [1; 16], 0.0), Hello::New);
    o.offer(addr(1), auth(1), 0.0, ([1; 16], 0.0));
    assert_eq!(
        o.judge(addr(1), [1; 16], 0.001),
        Hello::Refused,
        "again too soon"
    );
    assert!(matches!(o.judge(addr(1), [1; 16], 0.003), Hello::Again(_)));
    assert_eq!(
        o.judge(addr(2), [1; 16], 0.004),
        Hello::Refused,
        "one nonce, two addresses"
    );
    // The host retries with a new nonce: the old one is used from then on.
    assert_eq!(o.judge(addr(1), [2; 16], 0.005), Hello::New);
    o.offer(addr(1), auth(2), 0.0, ([2; 16], 0.005));
    assert_eq!(
        o.judge(addr(3), [1; 16], 0.01),
        Hello::Refused,
        "a replaced offer's nonce"
    );
    // Full of young offers: a new hello is refused, not let push one out,
    // however often the others are answered again.
    for p in 2..=4u8 {
        assert_eq!(
            o.judge(addr(p as u16 + 10), [p + 10; 16], 0.01 * p as f64),
            Hello::New
        );
        o.offer(
            addr(p as u16 + 10),
            auth(p + 10),
            0.0,
            ([p + 10; 16], 0.01 * p as f64),
        );
    }
    assert_eq!(
        o.judge(addr(99), [99; 16], 0.05),
        Hello::Refused,
        "offers full and young"
    );
    assert!(matches!(o.judge(addr(1), [2; 16], 0.09), Hello::Again(_)));
    // At 0.2 s the oldest (first offered at 5 ms, answered again at 90 ms)
    // may go.
    assert_eq!(o.judge(addr(99), [99; 16], 0.2), Hello::New);
    o.offer(addr(99), auth(99), 0.0, ([99; 16], 0.2));
    assert!(o.verify(addr(1), &[]).is_err(), "the oldest offer went");
    // A session began: its nonce and the others' are used.
    o.clear();
    assert_eq!(o.judge(addr(5), [99; 16], 1.0), Hello::Refused);
    assert_eq!(o.judge(addr(5), [12; 16], 1.0), Hello::Refused);
    assert_eq!(o.judge(addr(5), [77; 16], 1.0), Hello::New);
}

/// docs/rig-protocol.md's freshness and handshake rules name the numbers
/// the code runs on: the clocks' drift bound, the emulator's longest
/// watchdog, the handshake's answer gaps, its memory of nonces and how
/// long an offer is held. A rig firmware implements from these.
#[test]
fn the_protocols_freshness_and_handshake_numbers_are_the_codes() {
    use exo_testbed::rig::emulator::{CLOCK_DRIFT, MAX_DAMPING, MAX_WATCHDOG};
    use exo_testbed::wire::handshake::{NEW_ANSWER_GAP, OFFER_HOLD, REANSWER_GAP, USED_NONCES};
    let doc = std::fs::read_to_string(crate::common::repo("docs/rig-protocol.md")).unwrap();
    let doc = doc.split_whitespace().collect::<Vec<_>>().join(" ");
    for phrase in [
        format!("at most {} ppm", CLOCK_DRIFT * 1e6),
        format!("the emulator: {} s, `--max-watchdog S`", MAX_WATCHDOG),
        format!("(the emulator: {MAX_DAMPING} N·m·s/rad)"),
        format!("answered again at most every {} ms", REANSWER_GAP * 1e3),
        format!(
            "answered at most every {} ms over all addresses",
            NEW_ANSWER_GAP * 1e3
        ),
        format!("it remembers the last {USED_NONCES} nonces"),
        format!("An offer younger than {} s is never pushed out", OFFER_HOLD),
    ] {
        assert!(
            doc.contains(&phrase),
            "docs/rig-protocol.md lacks: {phrase}"
        );
    }
}

/// A deploy given a loop clock that does not tick at the scenario's
/// sample time is refused before the rig is touched: the plan, the
/// controller and the monitor all run on that clock. (Nothing listens at
/// the address: a deploy that went on would fail later, on the link,
/// with another error.) On the machine's clocks the deploy makes its own.
#[test]
fn a_deploy_on_a_clock_of_another_period_is_refused_before_the_rig() {
    use exo_testbed::deploy::{deploy, Clocks, DeployController, Deployment, Pacing};
    use exo_testbed::rig::time::RealTime;
    use exo_testbed::runtime::{OperatorStop, WallClock};
    let sc = crate::common::scenario("rig-loopback");
    let model = crate::common::model();
    let reference = crate::common::reference(&sc);
    let d = Deployment {
        scenario: &sc,
        model: &model,
        reference: &reference,
        addr: "127.0.0.1:9".parse().unwrap(),
        pose_every: 0,
    };
    let name = sc.controllers[0].clone();
    let mut slow = WallClock::new(2.0 * sc.time.sample_time);
    let pacing = Pacing {
        clocks: Clocks::Virtual {
            time: Box::new(RealTime::new()),
            clock: &mut slow,
        },
        operator: OperatorStop::new(),
        log: None,
        key: LinkKey::INSECURE,
    };
    let e = deploy(&d, DeployController::Named(name), pacing)
        .map(|_| ())
        .expect_err("refused")
        .to_string();
    assert!(e.contains("not at the scenario's sample time"), "{e}");
}

/// The host's floor of the clocks' offset (docs/rig-protocol.md, the
/// host's period, step 3): a measurement sampled later after its poll than
/// the quickest is that much late, up to its own round trip; a quicker one
/// lowers the floor; the floor rises at most at the drift bound; a rig
/// clock that jumped more than a round trip sets it afresh; a jitter under
/// the timestamps' resolution is none.
#[test]
fn a_measurement_sampled_late_in_its_period_is_told_by_its_stamp() {
    use exo_testbed::rig::udp::{SampleDelay, STAMP_RESOLUTION};
    use exo_testbed::wire::protocol::CLOCK_DRIFT;
    let mut d = SampleDelay::default();
    // The floor may have risen 100 ppm of the time since it moved.
    let within = |d: f64, want: f64, since: f64| (d - (want - CLOCK_DRIFT * since)).abs() < 1e-9;
    // The rig's clock 1000 s ahead of the host's, 80 µs from poll to sample.
    let offset = 1000.0 + 80e-6;
    assert_eq!(
        d.delay(offset, 0.0, 160e-6),
        0.0,
        "the first sets the floor"
    );
    // 1.5 µs over the floor, 0.1 ms later: under the resolution.
    const { assert!(1.5e-6 < STAMP_RESOLUTION) };
    assert_eq!(
        d.delay(1e-4 + offset + 1.5e-6, 1e-4, 160e-6),
        0.0,
        "resolution"
    );
    // Over its own round trip by under the resolution: the round trip.
    assert_eq!(d.delay(2e-4 + offset + 1.501e-3, 2e-4, 1.5e-3), 1.5e-3);
    // Answered 1.08 ms late (a rig preempted): 1.08 ms, within its round trip.
    let late = d.delay(0.02 + offset + 1.08e-3, 0.02, 1.2e-3);
    assert!(within(late, 1.08e-3, 0.02), "{late}");
    // A retry's answer, 1 ms after the first poll, says so by its stamp.
    let retried = d.delay(0.03 + offset + 1e-3, 0.03, 1.1e-3);
    assert!(within(retried, 1e-3, 0.03), "{retried}");
    // Quicker than the floor: the floor falls to it.
    assert_eq!(d.delay(0.05 + offset - 30e-6, 0.05, 100e-6), 0.0);
    let floor = offset - 30e-6;
    let after = d.delay(0.06 + floor + 0.5e-3, 0.06, 0.6e-3);
    assert!(within(after, 0.5e-3, 0.01), "{after}");
    // An hour on, the rig's clock 100 ppm fast: the floor has risen with
    // it, and a sample 0.4 ms late reads 0.4 ms late.
    let hour = 3600.0;
    let drifted = floor + CLOCK_DRIFT * (hour - 0.05);
    let late = d.delay(hour + drifted + 0.4e-3, hour, 0.5e-3);
    assert!((late - 0.4e-3).abs() < 1e-9, "{late}");
    // A rig clock that jumped 5 ms ahead: more than the round trip over the
    // floor, so the floor is set afresh, and the next on-time sample is
    // on time.
    assert_eq!(
        d.delay(hour + 0.01 + drifted + 5e-3, hour + 0.01, 200e-6),
        0.0
    );
    assert_eq!(
        d.delay(hour + 0.02 + drifted + 5e-3, hour + 0.02, 200e-6),
        0.0
    );
    d.reset();
    assert_eq!(
        d.delay(7.0, 0.0, 1e-3),
        0.0,
        "after a reset, the first sets it"
    );
}
