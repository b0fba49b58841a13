//! Studies: the ωo sweep (Fig. 5), the paired t-test, sweeps that give the
//! same bytes on any number of threads and shards, bad --param input, and
//! the report's claim table.

use exo_testbed::control::ControllerKind;
use exo_testbed::scenario::PlantKind;
use exo_testbed::study::stats::{mean_se, paired_t};
use exo_testbed::study::sweep::{points, run_points};
use exo_testbed::study::Param;

use crate::common::{self, repo, testbed, tmp};

/// Fig. 5: TSC-LADRC's RMSE falls at every step of ωo = 10, 20, …, 60 at
/// load I, on both plants and both joints.
#[test]
fn omega_o_sweep_lowers_the_error_monotonically_on_both_plants() {
    let model = common::model();
    let param: Param = "tsc_ladrc.omega_o=10:60:10".parse().unwrap();
    for plant in [PlantKind::Analytic, PlantKind::Rapier] {
        let mut sc = common::scenario("paper-sim-load-I");
        sc.plant.kind = plant;
        let pts = points(&sc, std::slice::from_ref(&param)).unwrap();
        assert_eq!(pts.len(), 6);
        let res = run_points(pts, &model, &[ControllerKind::TscLadrc], 2, 0).unwrap();
        let rmse: Vec<[f64; 2]> = res
            .iter()
            .map(|r| [0, 1].map(|j| r.runs[0].metrics.joints[j].rmse))
            .collect();
        eprintln!("{}: {rmse:?}", plant.name());
        for w in rmse.windows(2) {
            assert!(
                w[1][0] < w[0][0] && w[1][1] < w[0][1],
                "{}: {rmse:?}",
                plant.name()
            );
        }
    }
}

/// The paired t-test against a hand computation: d = a − b = (−0.5, −0.5,
/// 1, −1, −1.5), mean −0.5, s_d = √0.875, t = −0.5 / (s_d/√5) =
/// −1.1952286, df 4; two-sided p from the closed form of Student's t CDF for
/// 4 degrees of freedom, F(t) = 1/2 + (3/4) x (1 − x²/3) with x = t/√(4 +
/// t²): p = 0.2980148 (a numerical integral of the density agrees to 1e-7).
#[test]
fn paired_t_test_matches_a_hand_computed_example() {
    let a = [1.0, 2.0, 3.0, 4.0, 5.0];
    let b = [1.5, 2.5, 2.0, 5.0, 6.5];
    let t = paired_t(&a, &b).unwrap();
    assert!((t.mean_difference + 0.5).abs() < 1e-12);
    assert!((t.t + 1.195_228_609_334_394).abs() < 1e-9, "{t:?}");
    assert_eq!(t.df, 4.0);
    assert!((t.p - 0.298_014_811_731_210_5).abs() < 1e-6, "{t:?}");
    let m = mean_se(&[2.0, 4.0, 9.0]);
    assert!((m.mean - 5.0).abs() < 1e-12 && (m.se - (13.0f64 / 3.0).sqrt()).abs() < 1e-12);
    assert!(paired_t(&[1.0], &[2.0]).is_none());
}

fn sweep(dir: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let sc = dir.join("short.toml");
    if !sc.exists() {
        let text = std::fs::read_to_string(repo("scenarios/paper-sim-load-I.toml")).unwrap();
        std::fs::write(&sc, format!("{text}\n")).unwrap();
    }
    let mut args = vec![
        "sweep".to_string(),
        "--scenario".into(),
        sc.display().to_string(),
        "--param".into(),
        "tsc_ladrc.omega_o=20,40".into(),
        "--param".into(),
        "disturbance.load=I,II,III".into(),
        "--param".into(),
        "time.duration=4".into(),
        "--controller".into(),
        "all".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    testbed(&refs)
}

/// The same sweep gives the same bytes with 1 and 2 threads, and its
/// three shards, merged, give those bytes too.
#[test]
fn sweeps_are_byte_identical_across_jobs_and_shards() {
    let dir = tmp("sweep-identical");
    let out = |name: &str| dir.join(name).display().to_string();
    common::ok(&sweep(&dir, &["--jobs", "1", "--out", &out("one")]));
    common::ok(&sweep(&dir, &["--jobs", "2", "--out", &out("two")]));
    let one = std::fs::read(dir.join("one/sweep.csv")).unwrap();
    let two = std::fs::read(dir.join("two/sweep.csv")).unwrap();
    assert_eq!(one, two, "--jobs 1 and --jobs 2 differ");
    let text = String::from_utf8(one.clone()).unwrap();
    let controllers = exo_testbed::control::ControllerKind::ALL.len();
    assert_eq!(text.lines().count(), 1 + 6 * controllers, "{text}");
    assert!(text.starts_with(
        "point,seed,tsc_ladrc.omega_o,disturbance.load,time.duration,controller,rmse_hip"
    ));
    for k in 0..3 {
        common::ok(&sweep(
            &dir,
            &[
                "--jobs",
                "2",
                "--shard",
                &format!("{k}/3"),
                "--out",
                &out("shards"),
            ],
        ));
    }
    let shards: Vec<String> = (0..3)
        .map(|k| out(&format!("shards/sweep.{k}-of-3.csv")))
        .collect();
    let merged = out("merged.csv");
    let mut args = vec!["merge"];
    args.extend(shards.iter().map(String::as_str));
    args.extend(["-o", &merged]);
    common::ok(&testbed(&args));
    assert_eq!(
        std::fs::read(&merged).unwrap(),
        one,
        "merged shards differ from the unsharded sweep"
    );
    // A missing shard is refused.
    let out2 = testbed(&["merge", &shards[0], &shards[2], "-o", &out("bad.csv")]);
    assert_eq!(out2.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out2.stderr).contains("shard 1 of 3 is missing"));
}

/// A bad --param key, range or value: exit 2 naming it, nothing written.
#[test]
fn bad_params_are_refused_naming_them() {
    let dir = tmp("sweep-bad");
    let cases = [
        ("tsc_ladrc.omega=10,20", "unknown field `omega`"),
        (
            "tsc_ladrc.omega_o=60:10:10",
            "--param tsc_ladrc.omega_o=60:10:10: a range needs STEP > 0 and STOP >= START",
        ),
        ("tsc_ladrc.omega_o=10:20", "a range is START:STOP:STEP"),
        ("tsc_ladrc.omega_o=fast", "tsc_ladrc.omega_o"),
        (
            "tsc_ladrc.omega_o=-5,10",
            "field `tsc_ladrc.omega_o[0]`: must be a finite number > 0, got -5",
        ),
        ("disturbance.load=IV", "disturbance.load"),
        ("omega_o", "expected KEY=START:STOP:STEP or KEY=A,B,C"),
    ];
    for (param, needle) in cases {
        let out_dir = dir.join("out");
        let out = testbed(&[
            "sweep",
            "--param",
            param,
            "--out",
            &out_dir.display().to_string(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{param}: {err}");
        assert!(
            err.contains(needle),
            "{param}: expected `{needle}` in {err}"
        );
        assert!(!out_dir.exists(), "{param}: nothing may be written");
    }
}

/// `testbed report --quick`: one row per claim of the paper, each judged.
#[test]
fn quick_report_has_a_row_per_claim() {
    let dir = tmp("report-quick");
    let out = testbed(&["report", "--quick", "--out", &dir.display().to_string()]);
    common::ok(&out);
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let table: Vec<&str> = md
        .split("## Claims")
        .nth(1)
        .unwrap()
        .split("\n## ")
        .next()
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| #"))
        .collect();
    // 5 simulation claims x 2 plants, Fig. 5 x 2 plants, the ωo = 70
    // remark, 3 experiment claims.
    assert_eq!(table.len(), 16, "{md}");
    for row in &table {
        let cells = row.split(" | ").count();
        assert!(
            row.contains("**holds**")
                || row.contains("**does not hold**")
                || row.contains("**not comparable**"),
            "{row}"
        );
        assert!(cells >= 7, "a broken row: {row}");
    }
    for f in ["omega-o-sweep.png", "experiment-bars.png", "experiment.csv"] {
        assert!(dir.join(f).exists(), "{f}");
    }
}
