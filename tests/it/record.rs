//! Rerun recordings: `testbed run` writes them, `testbed inspect` reads them
//! back with rerun's decoder.

use crate::common;
use crate::common::{ok, testbed};

use std::path::Path;

use nalgebra::Vector2;
use serde_json::Value;

use exo_testbed::model::LinkChain;
use exo_testbed::plant::{RapierPlant, RapierPlantConfig, Simulation};
use exo_testbed::scenario::Scenario;

/// The default scenario (rapier, subject in straps, contact), cut to the
/// first 3 s of its 10 s gait cycle, without soft start and stop (so the
/// recording is the 3 s trajectory alone).
fn three_second_scenario(dir: &Path) -> String {
    let text = std::fs::read_to_string(common::repo("scenarios/default.toml"))
        .unwrap()
        .replace(
            "controllers = [\"tsc-ladrc\", \"tsc\", \"pid\"]",
            "controllers = [\"tsc-ladrc\"]\n\n[time]\nduration = 3.0\n\n[reference]\ncycles = 1\n\n[safety]\nsoft_start = 0.0\nsoft_stop = 0.0",
        );
    assert!(text.contains("cycles = 1"));
    let p = dir.join("three-seconds.toml");
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// `testbed run --scenario <3 s scenario> ARGS...`, which must succeed;
/// returns stdout.
fn three_second_run(dir: &Path, args: &[&str]) -> String {
    let sc = three_second_scenario(dir);
    let mut all = vec!["run", "--scenario", &sc];
    all.extend_from_slice(args);
    ok(&testbed(&all))
}

/// [`three_second_run`] recorded to `rrd`, its CSVs in `dir`.
fn three_second_recording(dir: &Path, rrd: &Path) {
    three_second_run(
        dir,
        &[
            "--record",
            rrd.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ],
    );
}

fn inspect_json(rrd: &Path) -> Value {
    let out = testbed(&["inspect", "--json", rrd.to_str().unwrap()]);
    serde_json::from_str(&ok(&out)).expect("inspect --json prints JSON")
}

/// Rows of `component` at `path` in an inspection.
fn rows(ins: &Value, path: &str, component: &str) -> Option<u64> {
    ins["entities"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["path"] == path)
        .and_then(|e| e["components"][component].as_u64())
}

fn has_entity(ins: &Value, path: &str) -> bool {
    ins["entities"]
        .as_array()
        .unwrap()
        .iter()
        .any(|e| e["path"] == path)
}

/// The entity paths of docs/recordings.md for a rapier run with subject and
/// contact (each a row of the page's table: see
/// `the_documented_entities_are_in_docs_recordings`).
const DOCUMENTED: [&str; 30] = [
    "world",
    "world/exo/frame",
    "world/exo/thigh",
    "world/exo/shank",
    "world/exo/foot",
    "world/exo/frame/visual_0",
    "world/exo/thigh/visual_0",
    "world/exo/thigh/visual_1",
    "world/exo/shank/visual_0",
    "world/exo/foot/visual_0",
    "world/human/thigh",
    "world/human/shank",
    "world/human/foot",
    "world/human/thigh/shape",
    "world/human/shank/shape",
    "world/human/foot/shape",
    "world/ground",
    "world/ground/shape",
    "world/foot_force",
    "contact/foot_normal_force",
    "joints/hip/angle/reference",
    "joints/hip/angle/measured",
    "joints/hip/error",
    "joints/hip/torque",
    "joints/hip/z3",
    "info/scenario",
    "info/controller",
    "info/summary",
    "info/safety",
    "safety/torque_scale",
];

/// Whether one segment of an entity path matches the segment of a path as
/// docs/recordings.md writes it: literal, or with a `<name>` hole standing
/// for the rest of the segment (`visual_<i>`), or `<a\|b>` for one of its
/// words.
fn segment_matches(pattern: &str, segment: &str) -> bool {
    let Some(i) = pattern.find('<') else {
        return pattern == segment;
    };
    let (prefix, hole) = pattern.split_at(i);
    let Some(rest) = segment.strip_prefix(prefix) else {
        return false;
    };
    let words = hole.trim_start_matches('<').trim_end_matches('>');
    if words.contains("\\|") {
        words.split("\\|").any(|w| w == rest)
    } else {
        !rest.is_empty()
    }
}

/// Every entity of [`DOCUMENTED`] is in the entity table of
/// docs/recordings.md (a backticked path in a row's first cell).
#[test]
fn the_documented_entities_are_in_docs_recordings() {
    let page = std::fs::read_to_string(common::repo("docs/recordings.md")).unwrap();
    let start = page
        .find("\n## Entity paths\n")
        .expect("docs/recordings.md has an Entity paths section");
    let section = &page[start + 1..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |e| e + 3)];
    let patterns: Vec<&str> = section
        .lines()
        .filter(|l| l.starts_with("| `"))
        .filter_map(|l| l[1..].split(" | ").next())
        .flat_map(|cell| cell.split('`').skip(1).step_by(2))
        .collect();
    assert!(patterns.len() > 20, "entity table: {patterns:?}");
    for path in DOCUMENTED {
        let segments: Vec<&str> = path.split('/').collect();
        let listed = patterns.iter().any(|p| {
            let want: Vec<&str> = p.split('/').collect();
            want.len() == segments.len()
                && want
                    .iter()
                    .zip(&segments)
                    .all(|(w, s)| segment_matches(w, s))
        });
        assert!(
            listed,
            "{path} is in no row of docs/recordings.md's entity table"
        );
    }
}

#[test]
fn a_three_second_run_records_the_documented_entities_at_the_record_rate() {
    let dir = common::tmp("record-3s");
    let out_dir = dir.join("out");
    three_second_run(&dir, &["--out", out_dir.to_str().unwrap()]);
    let rrd = out_dir.join("run-tsc-ladrc.rrd");
    assert!(rrd.is_file(), "--out DIR writes DIR/run-<controller>.rrd");
    let ins = inspect_json(&rrd);

    assert_eq!(ins["application_id"], "exo-testbed");
    assert!(!ins["recording_id"].as_str().unwrap().is_empty());
    assert_eq!(ins["has_blueprint"], true);
    for p in DOCUMENTED {
        assert!(has_entity(&ins, p), "entity {p} missing: {ins:#}");
    }
    for j in ["hip", "knee"] {
        for leaf in ["angle/reference", "angle/measured", "error", "torque", "z3"] {
            let n = rows(&ins, &format!("joints/{j}/{leaf}"), "Scalars:scalars")
                .unwrap_or_else(|| panic!("joints/{j}/{leaf} has no scalars"));
            // 3 s × 100 Hz, within 1.
            assert!(n.abs_diff(300) <= 1, "joints/{j}/{leaf}: {n} rows");
        }
    }
    for body in [
        "world/exo/thigh",
        "world/exo/foot",
        "world/human/shank",
        "world/ground",
    ] {
        let n = rows(&ins, body, "Transform3D:translation").unwrap();
        assert!(n.abs_diff(300) <= 1, "{body}: {n} transforms");
    }
    assert_eq!(
        rows(&ins, "world/foot_force", "Arrows3D:vectors").map(|n| n.abs_diff(300) <= 1),
        Some(true)
    );
    let r = &ins["time_range"]["sim_time"];
    assert_eq!(r["min"].as_f64(), Some(0.0));
    assert!((r["max"].as_f64().unwrap() - 2.99).abs() < 1e-6, "{r}");

    // The stored summary is the run's summary.json entry.
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(ins["summary"], summary);
    assert_eq!(ins["summary"]["runs"][0]["controller"], "tsc-ladrc");

    // The human-readable form names the same things.
    let table = ok(&testbed(&["inspect", rrd.to_str().unwrap()]));
    assert!(table.contains("application id: exo-testbed"), "{table}");
    assert!(table.contains("joints/knee/z3"), "{table}");
    assert!(table.contains("sim_time 0.000 s to 2.990 s"), "{table}");
}

#[test]
fn record_writes_one_file_per_controller_at_a_decimated_rate() {
    let dir = common::tmp("record-all");
    let file = dir.join("gait.rrd");
    let stdout = three_second_run(
        &dir,
        &[
            "--controller",
            "all",
            "--record",
            file.to_str().unwrap(),
            "--record-hz",
            "50",
        ],
    );
    for c in ["tsc-ladrc", "tsc", "pid"] {
        let rrd = dir.join(format!("gait-{c}.rrd"));
        assert!(stdout.contains(&rrd.display().to_string()), "{stdout}");
        let ins = inspect_json(&rrd);
        assert_eq!(ins["summary"]["runs"][0]["controller"], c);
        let n = rows(&ins, "joints/knee/torque", "Scalars:scalars").unwrap();
        assert!(n.abs_diff(150) <= 1, "{c}: {n} rows at 50 Hz");
        // z3 only for the controller with a LESO.
        assert_eq!(has_entity(&ins, "joints/hip/z3"), c == "tsc-ladrc", "{c}");
    }
    assert!(!file.exists());
}

#[test]
fn no_record_writes_no_recording_and_bad_record_rates_are_input_errors() {
    let dir = common::tmp("no-record");
    let out_dir = dir.join("out");
    three_second_run(&dir, &["--out", out_dir.to_str().unwrap(), "--no-record"]);
    let sc = three_second_scenario(&dir);
    assert!(out_dir.join("summary.json").is_file());
    assert!(!out_dir.join("run-tsc-ladrc.rrd").exists());

    for (hz, why) in [
        ("30", "divide the control rate"),
        ("0", "must be in (0, 1000] Hz"),
        ("400", "divide"),
    ] {
        let out = testbed(&[
            "run",
            "--scenario",
            &sc,
            "--record-hz",
            hz,
            "--record",
            "x.rrd",
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{hz}: {err}");
        assert!(
            err.contains("--record-hz") && err.contains(why),
            "{hz}: {err}"
        );
    }
    let out = testbed(&[
        "run",
        "--scenario",
        &sc,
        "--record",
        dir.join("missing/dir/x.rrd").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("missing/dir"), "{err}");
}

#[test]
fn truncated_or_foreign_files_are_rejected_with_exit_code_2() {
    let dir = common::tmp("record-bad");
    let good = dir.join("good.rrd");
    // 10 Hz is enough: the cuts are at the end, and each inspection of a
    // cut file reads all of it first.
    three_second_run(
        &dir,
        &["--record-hz", "10", "--record", good.to_str().unwrap()],
    );
    let bytes = std::fs::read(&good).unwrap();
    assert!(bytes.len() > 1000);

    let mut cases: Vec<(String, Vec<u8>)> = vec![];
    for frac in [0.1, 0.5, 0.9, 0.999] {
        let n = (bytes.len() as f64 * frac) as usize;
        cases.push((format!("truncated-{frac}.rrd"), bytes[..n].to_vec()));
    }
    // Every cut inside the last 64 bytes (the stream footer and the end of
    // the footer payload).
    for cut in 1..=64 {
        cases.push((
            format!("cut-{cut}.rrd"),
            bytes[..bytes.len() - cut].to_vec(),
        ));
    }
    // Deterministic pseudo-random bytes (xorshift), and an empty file.
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let noise: Vec<u8> = (0..4096)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect();
    cases.push(("random.rrd".into(), noise));
    cases.push(("empty.rrd".into(), vec![]));
    cases.push(("text.rrd".into(), b"t,theta\n0,0\n".to_vec()));

    for (name, data) in cases {
        let p = dir.join(&name);
        std::fs::write(&p, data).unwrap();
        // The 64 cuts through the footer through the library (what the CLI
        // calls, as the other cases show; a process each cost 13 s): an
        // input error (exit code 2) that names the file, no panic.
        if name.starts_with("cut-") {
            let e = exo_testbed::Error::from(exo_testbed::record::inspect(&p).unwrap_err());
            assert!(e.is_input_error() && e.exit_code() == 2, "{name}: {e}");
            assert!(
                e.to_string().contains(&name),
                "{name}: message names the file: {e}"
            );
            continue;
        }
        for json in [false, true] {
            let mut args = vec!["inspect", p.to_str().unwrap()];
            if json {
                args.push("--json");
            }
            let out = testbed(&args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{name}: {err}");
            assert!(!err.contains("panicked"), "{name}: {err}");
            assert!(err.contains(&name), "{name}: message names the file: {err}");
            assert!(out.stdout.is_empty(), "{name}: nothing on stdout");
        }
    }
    let out = testbed(&["inspect", dir.join("absent.rrd").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn rapier_body_poses_follow_the_urdf_kinematic_tree() {
    let model = common::model();
    let chain = LinkChain::from_robot(&model.robot);
    for q in [
        Vector2::new(0.0, 0.0),
        Vector2::new(0.4, -0.9),
        Vector2::new(-0.3, -0.2),
    ] {
        let plant = RapierPlant::new(RapierPlantConfig::bare_exo(
            model.clone(),
            1e-3,
            (q, Vector2::zeros()),
        ))
        .unwrap();
        let from_rapier = plant.body_poses();
        let from_urdf = chain.body_poses(|j| match j {
            "hip" => q[0],
            "knee" => q[1],
            _ => 0.0,
        });
        assert_eq!(from_rapier.len(), from_urdf.len());
        for want in &from_urdf {
            let got = from_rapier
                .iter()
                .find(|p| p.name == want.name)
                .unwrap_or_else(|| panic!("rapier reports no {}", want.name));
            let dp = (got.pose.translation.vector - want.pose.translation.vector).norm();
            let da = got.pose.rotation.angle_to(&want.pose.rotation);
            assert!(
                dp < 1e-5 && da < 1e-5,
                "{} at {q:?}: {dp} m, {da} rad",
                want.name
            );
        }
    }
}

#[test]
fn the_recorded_scenario_text_reads_back_as_the_same_scenario() {
    // `info/scenario` holds `toml::to_string(&scenario)`: a user can save it
    // as a scenario file and rerun the recorded run.
    for name in [
        "default",
        "paper-sim-load-I",
        "paper-experiment",
        "human-strap",
        "contact",
    ] {
        let sc = common::scenario(name);
        let text = toml::to_string(&sc).unwrap();
        let mut back = Scenario::from_toml(&text, "recorded", sc.base_dir.clone(), "x")
            .unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        back.source_name = sc.source_name.clone();
        assert_eq!(back, sc, "{name}");
    }
}

/// A run the safety monitor stops still writes its recording, up to the
/// stop, and the recording says why: `info/safety`, and the stored summary
/// with `complete: false` and the stop.
#[test]
fn a_stopped_run_records_up_to_the_stop_and_says_why() {
    let dir = common::tmp("record-stop");
    let sc = dir.join("s.toml");
    std::fs::write(
        &sc,
        "controllers = [\"tsc\"]\n[controller.tsc]\nkp = [1e6, 1e6]\n",
    )
    .unwrap();
    let rrd = dir.join("stop.rrd");
    let out = testbed(&[
        "run",
        "--scenario",
        sc.to_str().unwrap(),
        "--record",
        rrd.to_str().unwrap(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ins = inspect_json(&rrd);
    assert!(has_entity(&ins, "info/safety"), "{ins}");
    let run = &ins["summary"]["runs"][0];
    assert_eq!(run["complete"], false, "{run}");
    assert_eq!(run["stop"]["reason"], "safety", "{run}");
    let samples = run["samples"].as_u64().unwrap();
    assert_eq!(
        rows(&ins, "joints/hip/error", "Scalars:scalars"),
        Some(samples),
        "every recorded sample, up to the stop"
    );
}

/// Issue 12: the subject's thigh and shank sit beside the exo's bars (not
/// on their axis), the foot-force arrow has a radius, the world is FLU, and
/// the reference ("ghost") leg is recorded under `world/reference`.
#[test]
fn the_limb_sits_beside_the_exo_and_the_arrow_has_a_radius() {
    let sc = Scenario::embedded_default().unwrap();
    let model = common::model();
    let (_, reference) = sc.load_reference(None).unwrap();
    let plant = exo_testbed::setup::build_plant(&sc, &model, &reference).unwrap();
    let poses = plant.body_poses();
    let y = |name: &str| {
        poses
            .iter()
            .find(|p| p.name == name)
            .unwrap_or_else(|| panic!("{name}"))
            .pose
            .translation
            .y
    };
    let seg = exo_testbed::model::winter_segments(59.3, 1.69);
    for (i, (human, exo)) in [("human/thigh", "exo/thigh"), ("human/shank", "exo/shank")]
        .into_iter()
        .enumerate()
    {
        let gap = y(human) - y(exo);
        // Beside the bar: at least the limb's radius plus half the bar (0.015 m).
        assert!(
            gap >= seg[i].radius() + 0.015 - 1e-6,
            "{human} is {gap} m from {exo} in y (radius {})",
            seg[i].radius()
        );
    }
    // The foot is drawn joined to the shank: the shank's capsule reaches
    // the foot's, beside the bar as the shank is (world frame, at rest).
    let pose = |name: &str| poses.iter().find(|p| p.name == name).unwrap().pose;
    let capsule = |name: &str| {
        let shape = plant
            .body_shapes()
            .into_iter()
            .find(|s| s.name == name)
            .unwrap();
        let exo_testbed::plant::Shape::Capsule { from, to, radius } = shape.shape else {
            panic!("{name} is not a capsule")
        };
        let p = |v: [f64; 3]| pose(name) * nalgebra::Point3::from(v);
        (p(from), p(to), radius)
    };
    let (_, shank_end, shank_r) = capsule("human/shank");
    let (heel, toe, foot_r) = capsule("human/foot");
    let gap = (shank_end - heel).norm().min((shank_end - toe).norm());
    assert!(
        gap < shank_r + foot_r,
        "the shank ends {gap} m from the foot's nearer end (radii {shank_r} + {foot_r})"
    );
    assert!(
        (heel.y - shank_end.y).abs() < 1e-6,
        "foot y {} vs shank y {}",
        heel.y,
        shank_end.y
    );
    let dir = common::tmp("record-scene");
    let out_dir = dir.join("out");
    three_second_run(&dir, &["--out", out_dir.to_str().unwrap()]);
    let ins = inspect_json(&out_dir.join("run-tsc-ladrc.rrd"));
    assert_eq!(
        rows(&ins, "world/foot_force", "Arrows3D:radii"),
        Some(1),
        "{ins:#}"
    );
    assert!(rows(&ins, "world", "ViewCoordinates:xyz").is_some());
    // The ghost is nested as the URDF tree; hip and knee rotate at every
    // recorded sample, the ankle (at 0) and the frame do not.
    for (path, moves) in [
        ("frame", false),
        ("frame/thigh", true),
        ("frame/thigh/shank", true),
        ("frame/thigh/shank/foot", false),
    ] {
        let entity = format!("world/reference/{path}");
        let n = rows(&ins, &entity, "Transform3D:quaternion");
        assert_eq!(n.map(|n| n > 1), Some(moves), "{entity}: {n:?}");
        if moves {
            assert!(n.unwrap().abs_diff(300) <= 1, "{entity}: {n:?}");
        }
        assert!(
            has_entity(&ins, &format!("{entity}/visual_0")),
            "{entity}/visual_0"
        );
    }
}

/// The ghost leg's link frames are the URDF's forward kinematics at θr(t):
/// checked against the two-link geometry of eq. (3)-(5) (knee l1 below the
/// hip, ankle l2 below the knee, angles about −y, positive forward), at
/// samples along the shipped gait.
#[test]
fn the_reference_leg_is_the_urdf_kinematics_at_the_reference_angles() {
    let model = common::model();
    let chain = LinkChain::from_robot(&model.robot);
    let reference = common::reference(&common::scenario("paper-sim-load-I"));
    let p = model.params;
    let hip = nalgebra::Vector3::new(0.0, 0.0, 0.92);
    for t in [0.0, 1.3, 2.9, 4.4, 6.0, 7.7, 9.1] {
        let r = reference.sample(t).theta;
        // The recorded tree (poses relative to the parent), composed.
        let mut world: Vec<(String, nalgebra::Isometry3<f64>)> = vec![];
        for (path, rel, _) in exo_testbed::record::reference_tree(&chain, [r[0], r[1]]) {
            let parent = path.rsplit_once('/').map(|(p, _)| p.to_string());
            let up = parent
                .and_then(|p| world.iter().find(|(q, _)| *q == p).map(|(_, pose)| *pose))
                .unwrap_or_else(nalgebra::Isometry3::identity);
            world.push((path, up * rel));
        }
        let poses: Vec<exo_testbed::model::BodyPose> = world
            .into_iter()
            .map(|(path, pose)| exo_testbed::model::BodyPose {
                name: format!("exo/{}", path.rsplit('/').next().unwrap()),
                pose,
            })
            .collect();
        let at = |name: &str| {
            poses
                .iter()
                .find(|b| b.name == name)
                .unwrap_or_else(|| panic!("{name}"))
                .pose
                .translation
                .vector
        };
        let knee = hip + nalgebra::Vector3::new(r[0].sin(), 0.0, -r[0].cos()) * p.l1;
        let ankle =
            knee + nalgebra::Vector3::new((r[0] + r[1]).sin(), 0.0, -(r[0] + r[1]).cos()) * p.l2;
        assert!(
            (at("exo/shank") - knee).norm() < 1e-9,
            "t = {t}: knee {:?} vs {knee:?}",
            at("exo/shank")
        );
        assert!(
            (at("exo/foot") - ankle).norm() < 1e-9,
            "t = {t}: ankle {:?} vs {ankle:?}",
            at("exo/foot")
        );
        assert!((at("exo/thigh") - hip).norm() < 1e-9);
    }
}

/// A run that stopped before its first sample (a backend that failed its
/// first read) still writes a readable recording: no sample to index.
#[test]
fn a_run_stopped_before_its_first_sample_still_records() {
    use exo_testbed::control::ControllerInfo;
    use exo_testbed::plant::ActuatorError;
    use exo_testbed::record::{write_run, RunRecording};
    use exo_testbed::runtime::{RunResult, Stop};
    use exo_testbed::scenario::ControllerName;
    let model = common::model();
    let sc = Scenario::embedded_default().unwrap();
    let trace = exo_testbed::trace::Trace::default();
    let run = RunResult {
        controller: ControllerName::TSC_LADRC,
        metrics: None,
        partial: exo_testbed::metrics::RunMetrics::of(&trace, 0.5),
        trace,
        controller_info: ControllerInfo::named("tsc-ladrc"),
        shapes: vec![],
        drive_train: false,
        stop: Some(Stop::Backend(ActuatorError::LinkLost {
            t: 0.0,
            detail: "no datagram".into(),
        })),
        during: None,
    };
    let dir = common::tmp("record-empty");
    let rrd = dir.join("empty.rrd");
    let ctx = RunRecording {
        model: &model,
        scenario: &sc,
        every: 1,
    };
    write_run(&rrd, &ctx, &run, "{}").unwrap();
    let ins = inspect_json(&rrd);
    assert!(has_entity(&ins, "info/safety"), "{ins:#}");
    assert!(
        has_entity(&ins, "world/reference/frame/thigh/visual_0"),
        "{ins:#}"
    );
}

/// The pose the viewer gives an entity at `t` from its `Transform3D` rows:
/// its latest temporal row at or before `t` is its whole transform (a part
/// that row lacks is identity: the viewer drops the static one), else its
/// static row; identity without rows.
fn viewer_pose(rows: &[exo_testbed::record::TransformRow], t: f64) -> nalgebra::Isometry3<f64> {
    use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
    let temporal = rows
        .iter()
        .filter(|r| r.t.is_some_and(|rt| rt <= t + 1e-9))
        .max_by(|a, b| a.t.partial_cmp(&b.t).unwrap());
    let row = temporal.or_else(|| rows.iter().find(|r| r.t.is_none()));
    let Some(row) = row else {
        return Isometry3::identity();
    };
    let tr = row.translation.unwrap_or([0.0; 3]);
    let q = row.quaternion.unwrap_or([0.0, 0.0, 0.0, 1.0]);
    Isometry3::from_parts(
        Translation3::new(tr[0] as f64, tr[1] as f64, tr[2] as f64),
        UnitQuaternion::from_quaternion(Quaternion::new(
            q[3] as f64,
            q[0] as f64,
            q[1] as f64,
            q[2] as f64,
        )),
    )
}

/// `entity`'s world pose at `t` as the viewer composes it: the transforms
/// of every entity on its path, root first.
fn viewer_world(
    all: &std::collections::BTreeMap<String, Vec<exo_testbed::record::TransformRow>>,
    entity: &str,
    t: f64,
) -> nalgebra::Isometry3<f64> {
    let parts: Vec<&str> = entity.split('/').collect();
    (1..=parts.len()).fold(nalgebra::Isometry3::identity(), |pose, n| {
        let path = parts[..n].join("/");
        pose * all
            .get(&path)
            .map_or(nalgebra::Isometry3::identity(), |rows| viewer_pose(rows, t))
    })
}

/// The reference ("ghost") leg lies on the exo where the tracking is good:
/// composing the transforms decoded from the recording as the viewer does,
/// the ghost's ankle is within 2 cm of the exo's at every sample whose
/// tracking error is under 0.01 rad at both joints (at most 1.3 cm of
/// ankle displacement on these links). (Before, the viewer
/// dropped the ghost's static translations: its hip sat at the world
/// origin, 0.92 m below the exo's.)
#[test]
fn the_ghost_leg_lies_on_the_exo_as_the_viewer_composes_it() {
    let dir = common::tmp("ghost");
    let rrd = dir.join("ghost.rrd");
    three_second_recording(&dir, &rrd);
    let all = exo_testbed::record::transform_rows(&rrd).unwrap();
    let ghost = all
        .keys()
        .find(|k| k.starts_with("world/reference/") && k.ends_with("/foot"))
        .expect("a ghost foot")
        .clone();
    let csv = std::fs::read_to_string(dir.join("run-tsc-ladrc.csv")).unwrap();
    let mut checked = 0;
    for line in csv.lines().skip(1) {
        let c: Vec<f64> = line
            .split(',')
            .map(|x| x.parse().unwrap_or(f64::NAN))
            .collect();
        let (t, e) = (c[0], [c[5], c[6]]);
        if e[0].abs() >= 0.01 || e[1].abs() >= 0.01 || t < 0.05 {
            continue;
        }
        let g = viewer_world(&all, &ghost, t).translation.vector;
        let x = viewer_world(&all, "world/exo/foot", t).translation.vector;
        assert!(
            (g - x).norm() < 0.02,
            "t = {t:.2} s (|e| {:.4}, {:.4} rad): ghost ankle at {g:?}, exo's at {x:?}, {:.3} m apart",
            e[0],
            e[1],
            (g - x).norm()
        );
        checked += 1;
    }
    assert!(checked >= 5, "only {checked} samples with small error");
}

/// The stored layout: the 3D view's eye on the subject's side, and each
/// plot's value range (its data with the legend's headroom above) and
/// legend corner, decoded from the blueprint store as the viewer reads
/// it; two rows of three plots.
#[test]
fn the_layout_stores_the_eye_and_each_plots_range_and_legend() {
    let dir = common::tmp("rec-layout");
    let rrd = dir.join("run.rrd");
    three_second_recording(&dir, &rrd);
    let views = exo_testbed::record::blueprint_views(&rrd).unwrap();
    let scene: Vec<_> = views.iter().filter(|v| v.class == "3D").collect();
    assert_eq!(scene.len(), 1, "{views:?}");
    assert_eq!(
        scene[0].eye_position,
        Some(exo_testbed::record::EYE_POSITION)
    );
    // The eye is on the subject's side (+y, where the limb sits beside
    // the bars), looking at the leg.
    const { assert!(exo_testbed::record::EYE_POSITION[1] > 1.0) };
    let plots: Vec<_> = views.iter().filter(|v| v.class == "TimeSeries").collect();
    assert_eq!(plots.len(), 6, "{views:?}");
    let csv = std::fs::read_to_string(dir.join("run-tsc-ladrc.csv")).unwrap();
    let table = exo_testbed::table::read(&csv).unwrap();
    let column = |name: &str| -> Vec<f64> {
        let i = table.column(name).unwrap();
        table
            .rows
            .iter()
            .map(|r| r.cells[i].parse().unwrap())
            .collect()
    };
    for p in &plots {
        assert!(p.properties.iter().any(|x| x == "PlotLegend"), "{p:?}");
        let [lo, hi] = p.range.unwrap_or_else(|| panic!("{}: no range", p.name));
        let data: Vec<f64> = match p.name.as_str() {
            "hip angle (rad)" => [column("theta_hip"), column("theta_r_hip")].concat(),
            "knee angle (rad)" => [column("theta_knee"), column("theta_r_knee")].concat(),
            "torque (N·m)" => [column("tau_hip"), column("tau_knee")].concat(),
            _ => continue,
        };
        let (dlo, dhi) = data
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        assert!(
            lo <= dlo && hi >= dhi,
            "{}: range {lo}..{hi}, data {dlo}..{dhi}",
            p.name
        );
        // The legend's headroom: above the data, a share of its span.
        let room = (hi - dhi) / (dhi - dlo);
        assert!(
            (room - exo_testbed::record::LEGEND_HEADROOM).abs() < 0.02,
            "{}: {room}",
            p.name
        );
    }
}
