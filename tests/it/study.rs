//! Studies: the ωo sweep (Fig. 5), the paired t-test, sweeps that give the
//! same bytes on any number of threads and shards, bad --param input, and
//! the report's claim table.

use exo_testbed::scenario::ControllerName;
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
    let param: Param = "controller.tsc-ladrc.omega_o=10:60:10".parse().unwrap();
    for plant in [PlantKind::Analytic, PlantKind::Rapier] {
        let mut sc = common::scenario("paper-sim-load-I");
        sc.plant.kind = plant;
        let pts = points(&sc, std::slice::from_ref(&param)).unwrap();
        assert_eq!(pts.len(), 6);
        let res = run_points(pts, &model, &[ControllerName::TSC_LADRC], 2, 0).unwrap();
        let rmse: Vec<[f64; 2]> = res
            .iter()
            .map(|r| [0, 1].map(|j| r.runs[0].metrics.expect("a complete run").joints[j].rmse))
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
        "controller.tsc-ladrc.omega_o=20,40".into(),
        "--param".into(),
        "disturbance.load=I,II,III".into(),
        "--param".into(),
        "time.duration=2".into(),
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
    let controllers = exo_testbed::control::Registry::shipped().tracking().len();
    assert_eq!(text.lines().count(), 1 + 6 * controllers, "{text}");
    assert!(text.starts_with(
        "point,seed,controller.tsc-ladrc.omega_o,disturbance.load,time.duration,controller,rmse_hip"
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
    // Shards draw no plots (in one directory they would overwrite each
    // other's); merge draws the sweep's metric plots, the names the
    // unsharded sweep writes.
    let pngs = |d: &std::path::Path| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".png"))
            .collect();
        v.sort();
        v
    };
    assert_eq!(pngs(&dir.join("shards")), Vec::<String>::new());
    assert_eq!(
        pngs(&dir.join("one")),
        [
            "sweep-controller_tsc-ladrc_omega_o.png",
            "sweep-errors.png",
            "sweep-time_duration.png",
        ]
    );
    assert_eq!(
        pngs(&dir),
        [
            "sweep-controller_tsc-ladrc_omega_o.png",
            "sweep-time_duration.png"
        ]
    );
    // A missing shard is refused.
    let out2 = testbed(&["merge", &shards[0], &shards[2], "-o", &out("bad.csv")]);
    assert_eq!(out2.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out2.stderr).contains("shard 1 of 3 is missing"));
    // A shard cut short, or with a point's rows wrong, is refused naming it.
    let text = std::fs::read_to_string(&shards[2]).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let (rows, trailer) = (&lines[..lines.len() - 1], lines[lines.len() - 1]);
    let refused = |case: &str, body: String, needle: &str| {
        let d = dir.join(case);
        std::fs::create_dir_all(&d).unwrap();
        let f = d.join("sweep.2-of-3.csv");
        std::fs::write(&f, body).unwrap();
        let o = testbed(&[
            "merge",
            &shards[0],
            &shards[1],
            f.to_str().unwrap(),
            "-o",
            &out("bad.csv"),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{case}: {err}");
        assert!(err.contains(needle), "{case}: expected {needle:?} in {err}");
    };
    // Its last point's rows lost with the trailer (a writer killed).
    let cut = rows.len() - controllers;
    refused(
        "cut",
        rows[..cut].join("\n") + "\n",
        "sweep.2-of-3.csv: no trailer line",
    );
    // The last point lost, the trailer kept: the count disagrees.
    refused(
        "last",
        rows[..cut].join("\n") + "\n" + trailer + "\n",
        &format!(
            "sweep.2-of-3.csv: {} rows, its trailer says {}",
            cut - 1,
            rows.len() - 1
        ),
    );
    // The last point lost and the trailer edited to match: the point is missing.
    let edited = trailer.replace(
        &format!(" {} rows", rows.len() - 1),
        &format!(" {} rows", cut - 1),
    );
    refused(
        "edited",
        rows[..cut].join("\n") + "\n" + &edited + "\n",
        "point 5 (shard 2 of 3) is missing",
    );
    // One row of a point twice, the count edited: the point has too many.
    let mut extra = rows.to_vec();
    extra.insert(2, rows[1]);
    let edited = trailer.replace(
        &format!(" {} rows", rows.len() - 1),
        &format!(" {} rows", rows.len()),
    );
    refused(
        "twice",
        extra.join("\n") + "\n" + &edited + "\n",
        &format!(
            "has {} rows, not one per controller ({controllers})",
            controllers + 1
        ),
    );
}

/// A sweep's point count is the product of its value counts, computed
/// without overflow: four keys of 65 536 values are refused (exit 2),
/// not wrapped to an empty sweep.
#[test]
fn a_sweep_too_large_to_count_is_refused() {
    let dir = tmp("sweep-huge").join("out");
    let mut args = vec!["sweep".to_string()];
    for k in [
        "controller.tsc.kp",
        "controller.tsc.ki",
        "controller.tsc.kd",
        "controller.tsc-ladrc.omega_o",
    ] {
        args.extend(["--param".into(), format!("{k}=1:65536:1")]);
    }
    args.extend(["--out".into(), dir.display().to_string()]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = testbed(&refs);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("more than 100000 points"), "{err}");
    assert!(err.contains("controller.tsc.kp (65536 values)"), "{err}");
    assert!(!dir.exists());
}

/// A sweep point whose run stops has no figures in sweep.csv: its metric
/// cells are empty, `complete` false and `stop` says why, beside a point
/// that completed with numbers.
#[test]
fn a_stopped_sweep_point_has_empty_figures() {
    let dir = tmp("sweep-stopped");
    let out = testbed(&[
        "sweep",
        "--param",
        "controller.tsc.kp=950,1000000",
        "--param",
        "time.duration=3",
        "--controller",
        "tsc",
        "--out",
        &dir.display().to_string(),
    ]);
    common::ok(&out);
    let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2, "{csv}");
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |k: &str| head.iter().position(|h| *h == k).unwrap();
    let (good, bad) = (&rows[0], &rows[1]);
    assert_eq!(good[col("complete")], "true", "{csv}");
    assert!(good[col("rmse_hip")].parse::<f64>().unwrap() > 0.0);
    assert_eq!(bad[col("complete")], "false", "{csv}");
    assert_eq!(bad[col("stop")], "safety", "{csv}");
    for k in [
        "rmse_hip",
        "rmse_knee",
        "max_abs_error_hip",
        "energy_hip",
        "energy",
    ] {
        assert_eq!(bad[col(k)], "", "{k} of a stopped point: {csv}");
    }
    // The stop's time and words, quoted where they hold commas.
    let t = exo_testbed::table::read(&csv).unwrap();
    let col = |k: &str| t.header.iter().position(|h| h == k).unwrap();
    let (good, bad) = (&t.rows[0].cells, &t.rows[1].cells);
    assert_eq!(good[col("stop_t")], "");
    assert_eq!(good[col("stop_message")], "");
    let at: f64 = bad[col("stop_t")].parse().unwrap();
    assert!(at > 0.0 && at < 5.0, "{at}");
    let said = &bad[col("stop_message")];
    assert!(
        said.starts_with("safety stop at t = ") && said.contains("over its limit"),
        "{said}"
    );
}

/// A bad --param key, range or value: exit 2 naming it, nothing written.
#[test]
fn bad_params_are_refused_naming_them() {
    let dir = tmp("sweep-bad");
    let cases = [
        ("controller.tsc-ladrc.omega=10,20", "unknown field `omega`"),
        (
            "controller.tsc-ladrc.omega_o=60:10:10",
            "--param controller.tsc-ladrc.omega_o=60:10:10: a range needs STEP > 0 and STOP >= START",
        ),
        ("controller.tsc-ladrc.omega_o=10:20", "a range is START:STOP:STEP"),
        ("controller.tsc-ladrc.omega_o=fast", "controller.tsc-ladrc.omega_o"),
        (
            "controller.tsc-ladrc.omega_o=-5,10",
            "field `controller.tsc-ladrc.omega_o[0]`: must be a finite number in (0, 10000] rad/s, got -5",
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

/// The report (as `testbed report` builds it, at a size smaller than
/// `--quick`'s to keep the suite short): one row per claim of the paper,
/// each judged.
#[test]
fn a_report_has_a_row_per_claim() {
    use exo_testbed::runtime::OperatorStop;
    use exo_testbed::scenario::ControllerName;
    use exo_testbed::study::report::{build_until, Size};
    let dir = tmp("report-small");
    let size = Size {
        duration: Some(3.0),
        omega_o: "10:60:50",
        subjects: 2,
        trials: 1,
        patients: (&["healthy", "mas-3"], &[0.6], 2),
    };
    let out = exo_testbed::output::OutDir::create(&dir).unwrap();
    // PID beside the paper's pair (`report --controller pid`): tabulated in
    // the simulation, judged by no claim.
    let beside = [ControllerName::PID];
    let r = build_until(
        &common::model(),
        &size,
        2,
        &out,
        &beside,
        &OperatorStop::new(),
    )
    .unwrap();
    assert!(r.unfinished.is_empty());
    assert_eq!(r.claims.len(), 33);
    // The future-work rows: one per patient grade, judged.
    let future: Vec<_> = r
        .claims
        .iter()
        .filter(|c| c.source.starts_with("Future work"))
        .collect();
    assert_eq!(future.len(), 2, "{:#?}", r.claims);
    assert!(future[0].testbed.starts_with("healthy: assistance"));
    assert!(future[1].testbed.starts_with("mas-3: assistance"));
    // The tuned-alike rows: the experiment's three claims, on the EC 90
    // flat plant with the gains `testbed tune` found, judged.
    let tuned: Vec<_> = r
        .claims
        .iter()
        .filter(|c| c.source.ends_with("tuned alike"))
        .collect();
    assert_eq!(tuned.len(), 3);
    assert!(md_has_section(
        &dir,
        "## The experiment on a geared plant, every controller tuned alike"
    ));
    // The per-case tuned rows: the experiment's three claims per reading,
    // each case with the gains tuned on it (scenarios/tuned/), judged on
    // subjects no tune trained on.
    let per_case: Vec<_> = r
        .claims
        .iter()
        .filter(|c| c.source.ends_with("tuned per case"))
        .collect();
    assert_eq!(per_case.len(), 6, "{:#?}", r.claims);
    assert!(per_case
        .iter()
        .all(|c| c.why.contains("gear ratios") && c.why.contains("no tune trained on")));
    assert!(md_has_section(
        &dir,
        "## The experiment on a geared plant, tuned per case"
    ));
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert_eq!(md, r.markdown);
    for plant in ["analytic", "rapier"] {
        for load in ["I", "II", "III"] {
            let row = format!("| {plant} | {load} | pid | 0.0");
            assert!(md.contains(&row), "no {row:?} in {md}");
        }
    }
    assert!(
        r.claims.iter().all(|c| !format!("{c:?}").contains("pid")),
        "{:#?}",
        r.claims
    );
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
    // remark, 3 experiment claims, 3 on the geared plant x 2 readings, the
    // same tuned per case, 3 on the geared plant tuned alike, 2 patient
    // grades.
    assert_eq!(table.len(), 33, "{md}");
    assert!(md.contains("## The experiment on a geared plant"), "{md}");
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

/// A run with these figures (or, with `None`, one the monitor stopped).
fn synthetic(
    kind: ControllerName,
    m: Option<([f64; 2], [f64; 2], [f64; 2])>,
) -> exo_testbed::runtime::RunResult {
    use exo_testbed::control::ControllerInfo;
    use exo_testbed::metrics::{JointMetrics, RunMetrics};
    use exo_testbed::plant::ActuatorError;
    use exo_testbed::runtime::{RunResult, Stop};
    let metrics = m.map(|(rmse, max, settled)| RunMetrics {
        joints: [0, 1].map(|j| JointMetrics {
            rmse: rmse[j],
            max_abs_error: max[j],
            max_abs_error_settled: settled[j],
        }),
        energy: 500.0,
        energy_per_joint: [250.0; 2],
        max_foot_normal_force: 0.0,
        contact_fraction: 0.0,
        max_abs_interaction_torque: [2.0; 2],
        rms_interaction_torque: [1.4; 2],
        robot_positive_work: 10.0,
        patient_positive_work: f64::NAN,
        coverage: 1.0,
    });
    RunResult {
        controller: kind.clone(),
        trace: Default::default(),
        drive_train: false,
        stop: metrics.is_none().then(|| {
            Stop::Backend(ActuatorError::LinkLost {
                t: 3.0,
                detail: "a synthetic stop".into(),
            })
        }),
        metrics,
        partial: None,
        controller_info: ControllerInfo::named(kind.name()),
        shapes: vec![],
        during: None,
    }
}

/// A sweep point at ωo = `w` with one TSC-LADRC run of figures `m`
/// (`None`: stopped).
fn omega_point(
    base: &exo_testbed::scenario::Scenario,
    index: usize,
    w: i64,
    m: Option<([f64; 2], [f64; 2], [f64; 2])>,
) -> exo_testbed::study::sweep::PointResult {
    use exo_testbed::study::sweep::{Point, PointResult};
    PointResult {
        point: Point {
            index,
            values: vec![(
                "controller.tsc-ladrc.omega_o".into(),
                toml::Value::Integer(w),
            )],
            scenario: base.clone(),
        },
        runs: vec![synthetic(ControllerName::TSC_LADRC, m)],
    }
}

/// The report's verdicts follow the figures: the claims hold on figures
/// that meet them, each flips when its figure is moved across the paper's
/// bound, and a stopped run is never judged as a complete one (the bound
/// claims do not hold, the comparisons are not comparable).
#[test]
fn report_verdicts_follow_the_figures_and_never_score_a_stopped_run() {
    use exo_testbed::scenario::CohortSpec;
    use exo_testbed::study::cohort::{summarize, PAPER_PAIR};
    use exo_testbed::study::report::{claims, Claim, Verdict};
    use exo_testbed::study::sweep::PointResult;
    let base = exo_testbed::scenario::Scenario::embedded_default().unwrap();
    // (hip settled max|e| of TSC-LADRC at load II, TSC stopped at load III,
    // TSC-LADRC stopped at load I, the sweep's middle RMSE).
    let judge =
        |ladrc_hip_settled: f64, tsc_stops: bool, ladrc_stops: bool, mid: f64| -> Vec<Claim> {
            let mut sims = Vec::new();
            for plant in [PlantKind::Analytic, PlantKind::Rapier] {
                for (i, load) in ["I", "II", "III"].into_iter().enumerate() {
                    let k = (i + 1) as f64;
                    let settled = if load == "II" {
                        ladrc_hip_settled
                    } else {
                        0.013
                    };
                    let ladrc = (!(ladrc_stops && load == "I")).then_some((
                        [0.008, 0.017],
                        [0.029, 0.054],
                        [settled, 0.030],
                    ));
                    let tsc = (!(tsc_stops && load == "III")).then_some((
                        [0.018 * k, 0.038 * k],
                        [0.031 * k, 0.065 * k],
                        [0.03 * k, 0.06 * k],
                    ));
                    sims.push((
                        plant,
                        load,
                        vec![
                            synthetic(ControllerName::TSC_LADRC, ladrc),
                            synthetic(ControllerName::TSC, tsc),
                        ],
                    ));
                }
            }
            let sweeps: Vec<(PlantKind, Vec<PointResult>)> =
                [PlantKind::Analytic, PlantKind::Rapier]
                    .into_iter()
                    .map(|plant| {
                        let pts = [(10, 0.05), (35, mid), (60, 0.003)]
                            .into_iter()
                            .enumerate()
                            .map(|(index, (w, r))| {
                                omega_point(&base, index, w, Some(([r, 2.0 * r], [r; 2], [r; 2])))
                            })
                            .collect();
                        (plant, pts)
                    })
                    .collect();
            let study = summarize(&CohortSpec::default(), 1, 1, &PAPER_PAIR, &[]);
            claims(&sims, &sweeps, &study)
        };
    let verdict = |cs: &[Claim], plant: &str, claim: &str| -> Verdict {
        cs.iter()
            .find(|c| c.testbed.starts_with(plant) && c.claim.contains(claim))
            .unwrap_or_else(|| panic!("no claim {claim:?} on {plant}"))
            .verdict
    };
    let all = [
        "|e| hip",
        "|e| knee",
        "errors grow with the load",
        "maximum errors exceed",
        "more accurately than TSC",
        "the larger ωo",
    ];
    let good = judge(0.013, false, false, 0.01);
    for plant in ["analytic", "rapier"] {
        for c in all {
            assert_eq!(verdict(&good, plant, c), Verdict::Holds, "{plant}: {c}");
        }
    }
    // Each figure across its bound flips its claim, and only that one.
    let hip = judge(0.021, false, false, 0.01);
    assert_eq!(verdict(&hip, "analytic", "|e| hip"), Verdict::DoesNotHold);
    assert_eq!(verdict(&hip, "analytic", "|e| knee"), Verdict::Holds);
    let sweep = judge(0.013, false, false, 0.06);
    assert_eq!(
        verdict(&sweep, "rapier", "the larger ωo"),
        Verdict::DoesNotHold
    );
    assert_eq!(verdict(&sweep, "rapier", "|e| hip"), Verdict::Holds);
    // Stopped runs: no figure of theirs is judged.
    let tsc = judge(0.013, true, false, 0.01);
    for c in [
        "errors grow with the load",
        "maximum errors exceed",
        "more accurately than TSC",
    ] {
        let v = verdict(&tsc, "analytic", c);
        assert_eq!(v, Verdict::NotComparable, "{c}");
    }
    assert_eq!(verdict(&tsc, "analytic", "|e| hip"), Verdict::Holds);
    let ladrc = judge(0.013, false, true, 0.01);
    let c = ladrc.iter().find(|c| c.claim.contains("|e| hip")).unwrap();
    assert_eq!(c.verdict, Verdict::DoesNotHold, "{c:?}");
    assert!(c.testbed.contains("load I: tsc-ladrc stopped"), "{c:?}");
    // The experiment's claims with no complete pair say so.
    for c in good.iter().filter(|c| c.source.starts_with("Experiment")) {
        assert_eq!(c.verdict, Verdict::DoesNotHold);
        assert!(c.testbed.starts_with("no subject-trial"), "{c:?}");
    }
}

/// The sweep plots and experiment.csv never carry a stopped run's figures:
/// the plots' series leave it out and count it, the CSV's cells are empty.
#[test]
fn stopped_runs_are_left_out_of_the_sweep_plots_and_empty_in_experiment_csv() {
    use exo_testbed::study::cohort::{csv, Outcome, Trial, TrialResult, PAPER_PAIR};
    use exo_testbed::study::plots::metric_series;
    let base = exo_testbed::scenario::Scenario::embedded_default().unwrap();
    let point = |index: usize, w: i64, stopped: bool| {
        let m = ([0.01, 0.02], [0.03, 0.04], [0.02, 0.03]);
        omega_point(&base, index, w, (!stopped).then_some(m))
    };
    let results = [point(0, 10, false), point(1, 20, true), point(2, 30, false)];
    let rows = exo_testbed::study::plots::SweepRow::of_results(&results);
    let (series, stopped) = metric_series(0, &rows);
    assert_eq!(stopped, 1);
    assert_eq!(series.len(), 1);
    let xs: Vec<f64> = series[0].1.iter().map(|p| p.0).collect();
    assert_eq!(xs, [10.0, 30.0], "the stopped point is not plotted");
    let trial = Trial {
        subject: 1,
        trial: 1,
        mass_kg: 60.0,
        height_m: 1.7,
        noise_std: 0.0,
        viscous_friction: 0.0,
        strap_stiffness_scale: 1.0,
        seed: 7,
        tone_scale: 1.0,
        threshold_shift: 0.0,
        effort_z: 0.0,
    };
    let done = Outcome {
        rmse_hip: Some(0.01),
        rmse_knee: Some(0.02),
        energy: Some(700.0),
        complete: true,
        stop: String::new(),
    };
    let stopped = Outcome {
        rmse_hip: None,
        rmse_knee: None,
        energy: None,
        complete: false,
        stop: "safety stop at t = 4.990 s".into(),
    };
    let text = csv(
        &PAPER_PAIR,
        &[TrialResult {
            trial,
            a: stopped,
            b: done,
        }],
    );
    let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    let col = |k: &str| row[head.iter().position(|h| *h == k).unwrap()];
    for k in [
        "tsc-ladrc_rmse_hip",
        "tsc-ladrc_rmse_knee",
        "tsc-ladrc_energy",
    ] {
        assert_eq!(col(k), "", "{k}: {text}");
    }
    assert_eq!(col("tsc-ladrc_complete"), "false");
    assert_eq!(col("tsc_rmse_hip"), "0.01");
    assert_eq!(col("tsc-ladrc_stop"), "safety stop at t = 4.990 s");
}

/// Shards edited on another machine (Windows line ends, a byte-order mark,
/// a trailing empty line, quoted cells) merge as the files the sweep wrote
/// do: the csv crate reads them, the merge writes plain CSV.
#[test]
fn shards_saved_by_other_tools_merge() {
    use exo_testbed::study::sweep::merge;
    let header = "point,seed,controller.tsc-ladrc.omega_o[0],controller,rmse_hip,stop";
    let shard = |k: usize, eol: &str, bom: bool| {
        let row = format!("{k},2022,{},tsc-ladrc,0.0{k},", 10 * (k + 1));
        let trailer = format!("# shard {k} of 2: 2 points in the sweep, 1 controller(s), 1 rows");
        let text = [header, &row, &trailer].join(eol) + eol;
        (
            format!("sweep.{k}-of-2.csv"),
            if bom { format!("\u{feff}{text}") } else { text },
        )
    };
    let want = merge(&[shard(0, "\n", false), shard(1, "\n", false)]).unwrap();
    assert_eq!(
        want,
        format!("{header}\n0,2022,10,tsc-ladrc,0.00,\n1,2022,20,tsc-ladrc,0.01,\n")
    );
    let (name, crlf) = shard(0, "\r\n", true);
    let quoted = shard(1, "\n", false)
        .1
        .replace(",tsc-ladrc,", ",\"tsc-ladrc\",")
        + "\n";
    let got = merge(&[(name, crlf), ("sweep.1-of-2.csv".into(), quoted)]).unwrap();
    assert_eq!(got, want);
    // A row cut short names its file and line.
    let cut = shard(1, "\n", false).1.replace(",0.01,", "");
    let e = merge(&[shard(0, "\n", false), ("sweep.1-of-2.csv".into(), cut)]).unwrap_err();
    assert!(e.to_string().contains("sweep.1-of-2.csv:2: "), "{e}");
}

/// Ctrl-C during a sweep: the points that finished are written (sweep.csv
/// holds their rows), none begins after it, and the command says which did
/// not run; exit 130.
#[test]
fn ctrl_c_keeps_the_sweep_points_that_finished() {
    use std::io::{BufRead, BufReader};
    let dir = tmp("sweep-ctrl-c");
    let mut child = crate::common::testbed_command()
        .args([
            "sweep",
            "--scenario",
            &repo("scenarios/paper-sim-load-I.toml")
                .display()
                .to_string(),
            "--param",
            "controller.tsc-ladrc.omega_o=20:80:1",
            "--param",
            "time.duration=1",
            "--controller",
            "tsc-ladrc",
            "--jobs",
            "1",
            "--out",
            &dir.display().to_string(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    // Wait for the second point, then Ctrl-C.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while !seen.contains("2/61 points done") {
        assert!(std::time::Instant::now() < deadline, "{seen}");
        let mut line = String::new();
        if err.read_line(&mut line).unwrap() == 0 {
            break;
        }
        seen += &line;
    }
    common::signal(&child, libc::SIGINT);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    let status = child.wait().unwrap();
    seen += &rest;
    assert_eq!(status.code(), Some(130), "{seen}");
    assert!(
        seen.contains("did not run") && seen.contains("SIGINT"),
        "{seen}"
    );
    let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    assert!((2..61).contains(&rows), "{rows} rows written\n{seen}");
    assert!(
        seen.contains(&format!("{rows} of 61 points finished")),
        "{seen}"
    );
}

/// Ctrl-C during the experiment study: the subject-trials that finished
/// are summarised and written, none begins after it, and the command says
/// how many did not run; exit 130.
#[test]
fn ctrl_c_keeps_the_study_trials_that_finished() {
    let dir = tmp("study-ctrl-c");
    // 30 subject-trials, one at a time: Ctrl-C once the first is done.
    let d = dir.display().to_string();
    let (status, err) = common::testbed_signalled_on(
        &["study", "experiment", "--jobs", "1", "--out", &d],
        false,
        "study: 1/30 subject-trials done",
        0,
        libc::SIGINT,
    );
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(
        err.contains("did not run") && err.contains("SIGINT"),
        "{err}"
    );
    let csv = std::fs::read_to_string(dir.join("experiment.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    assert!((1..30).contains(&rows), "{rows} trials written\n{err}");
    assert!(
        err.contains(&format!("{rows} of 30 subject-trials finished")),
        "{err}"
    );
    assert!(dir.join("experiment.json").exists());
}

/// The geared-plant study stops at a drive train: a stop raised after the
/// first case leaves that row and starts no other.
#[test]
fn a_stopped_sensitivity_study_keeps_the_finished_drive_trains() {
    use exo_testbed::runtime::{OperatorStop, Signal};
    use exo_testbed::study::cohort;
    use exo_testbed::study::sensitivity::{run_until, DriveTrainCase, Reading};
    let model = common::model();
    let mut sc = cohort::embedded_scenario().unwrap();
    sc.time.duration = Some(1.0);
    let trials = cohort::draw(&sc.cohort, 2, 1);
    let cases = DriveTrainCase::grid("ec90-flat-90w-24v", &[50.0, 100.0], 0.8, &[Reading::Torque]);
    let operator = OperatorStop::new();
    let mut seen = 0;
    let (rows, not_run) = run_until(
        &sc,
        &model,
        &cases,
        cohort::DrawnCohort {
            subjects: 2,
            trials_per_subject: 1,
            trials: &trials,
        },
        1,
        |_, _| {
            seen += 1;
            operator.raise(Signal::Int);
        },
        &operator,
    )
    .unwrap();
    assert_eq!(seen, 1);
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].case.gear_ratio, 50.0);
    assert_eq!(not_run.len(), 1);
    assert_eq!(not_run[0].gear_ratio, 100.0);
}

/// A report stopped before its first run writes a report.md that says so
/// and judges no claim; `unfinished` names all five sections.
#[test]
fn a_report_stopped_before_it_began_judges_nothing() {
    use exo_testbed::runtime::{OperatorStop, Signal};
    use exo_testbed::study::report::{build_until, Size};
    let dir = tmp("report-stopped");
    let out = exo_testbed::output::OutDir::create(&dir).unwrap();
    let operator = OperatorStop::new();
    operator.raise(Signal::Term);
    let r = build_until(&common::model(), &Size::QUICK, 1, &out, &[], &operator).unwrap();
    assert!(r.claims.is_empty());
    assert_eq!(r.unfinished.len(), 7, "{:?}", r.unfinished);
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("**Stopped by the operator**"), "{md}");
    assert!(!md.contains("## Simulation"), "{md}");
    assert!(!dir.join("experiment.csv").exists());
}

/// Whether `dir`'s report.md has the heading `heading`.
fn md_has_section(dir: &std::path::Path, heading: &str) -> bool {
    std::fs::read_to_string(dir.join("report.md")).is_ok_and(|md| md.lines().any(|l| l == heading))
}

/// How the output writes its figures (`words`): p-values never `0.000`, a
/// negative reduction as "higher", a count of one singular.
#[test]
fn the_words_read_as_a_person_writes_them() {
    assert_eq!(exo_testbed::words::p_value(0.0004), "< 0.001");
    assert_eq!(exo_testbed::words::p_value(0.0), "< 0.001");
    assert_eq!(exo_testbed::words::p_value(0.034), "0.034");
    assert_eq!(exo_testbed::words::p_value(f64::NAN), "-");
    assert_eq!(exo_testbed::words::p_phrase(0.0), "p < 0.001");
    assert_eq!(exo_testbed::words::p_phrase(0.034), "p = 0.034");
    assert_eq!(exo_testbed::words::lower_or_higher(12.34), "12.3 % lower");
    assert_eq!(
        exo_testbed::words::lower_or_higher(-446.1),
        "446.1 % higher"
    );
    assert_eq!(exo_testbed::words::lower_or_higher(f64::NAN), "-");
    assert_eq!(exo_testbed::words::count(1, "swing", "swings"), "1 swing");
    assert_eq!(
        exo_testbed::words::count(11, "swing", "swings"),
        "11 swings"
    );
}

/// `study patients` writes its figure beside its table: the assistance of
/// each controller per grade and effort (`patients-assistance.png`).
#[test]
fn the_patients_study_draws_its_figure() {
    let dir = tmp("patients-figure");
    let d = dir.display().to_string();
    let out = testbed(&[
        "study",
        "patients",
        "--grades",
        "healthy",
        "--efforts",
        "0",
        "--subjects",
        "2",
        "--set",
        "time.duration=3",
        "--out",
        &d,
    ]);
    let said = common::ok(&out);
    assert!(said.contains("patients-assistance.png"), "{said}");
    for f in ["patients.csv", "patients.json", "patients-assistance.png"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let png = std::fs::read(dir.join("patients-assistance.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

/// Issue 43: `report` counts its controller runs over all seven sections on
/// one overall count with an ETA: every progress line names its section
/// and carries the overall count, which only grows and ends at its total
/// (what `report` said it would run: nothing left out of the count, none
/// counted twice).
#[test]
fn report_counts_its_runs_overall_across_its_sections() {
    let dir = tmp("report-overall");
    let out = common::testbed(&["report", "--quick", "--out", &dir.display().to_string()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.code() == Some(0) || out.status.code() == Some(1),
        "{err}"
    );
    let lines: Vec<&str> = err.lines().filter(|l| l.contains(" done (")).collect();
    assert!(lines.len() > 10, "{err}");
    let mut seen = std::collections::BTreeSet::new();
    let mut total = None;
    let mut sections = std::collections::BTreeSet::new();
    for l in &lines {
        assert!(l.starts_with("report "), "{l}");
        sections.insert(l[..10].to_string());
        let (_, count) = l.split_once("; report overall: ").expect(l);
        let (done, rest) = count.split_once('/').unwrap();
        let n: usize = rest.split_once(' ').unwrap().0.parse().unwrap();
        let done: usize = done.parse().unwrap();
        assert!(seen.insert(done) && done <= n, "{l}");
        assert!(*total.get_or_insert(n) == n, "{l}");
        assert!(l.contains(" elapsed, ~") && l.ends_with(" left"), "{l}");
    }
    assert_eq!(seen.last().copied(), total, "{err}");
    assert_eq!(sections.len(), 7, "{sections:?}");
}

/// Issue 44: the report's per-case tuned gains (`scenarios/tuned/`) are
/// each the tune of the case they are named for: the `--set`s of the
/// command in the file's `# Found by:` line, over the experiment scenario,
/// give that case's drive train and nothing else, and the scenario the
/// tune stamped (its fingerprint) is today's; the command names the
/// experiment scenario and the training subjects the report's held-out
/// draw skips; both controllers of the paper's pair are tuned in it.
#[test]
fn the_shipped_per_case_gains_were_tuned_on_their_case() {
    use exo_testbed::study::{cohort, geared_tuned, param, report, tune};
    let exp = cohort::embedded_scenario().unwrap();
    let cases = report::geared_cases();
    assert_eq!(cases.len(), 8);
    for case in &cases {
        let name = geared_tuned::name(case);
        let text = geared_tuned::shipped(case).unwrap_or_else(|| panic!("{name}: none ships"));
        let command = text
            .lines()
            .find_map(|l| l.strip_prefix("# Found by: "))
            .unwrap_or_else(|| panic!("{name}: no `# Found by:` line"));
        let words: Vec<&str> = command.split_whitespace().collect();
        assert!(
            command.starts_with("testbed tune --scenario scenarios/study-experiment.toml "),
            "{name}: {command}"
        );
        let train = format!("{}/", geared_tuned::TRAIN);
        assert!(
            words
                .windows(2)
                .any(|w| w[0] == "--subjects" && w[1].starts_with(&train)),
            "{name}: {command}"
        );
        let sets: Vec<(String, toml::Value)> = words
            .windows(2)
            .filter(|w| w[0] == "--set")
            .map(|w| {
                let (k, v) = w[1].split_once('=').unwrap();
                let v = format!("v = {v}").parse::<toml::Table>().unwrap()["v"].clone();
                (k.to_string(), v)
            })
            .collect();
        let pairs: Vec<(&str, &toml::Value)> = sets.iter().map(|(k, v)| (k.as_str(), v)).collect();
        // Both resolved, as `tune` fingerprints the scenario it tunes.
        let resolved = |mut sc| {
            exo_testbed::control::Registry::current()
                .resolve(&mut sc)
                .unwrap();
            sc
        };
        let by_command = resolved(param::apply(&exp, &pairs, "the command").unwrap());
        let by_case = resolved(case.apply(&exp).unwrap());
        assert_eq!(
            tune::fingerprint(&by_command, &["tsc-ladrc", "tsc"]),
            tune::fingerprint(&by_case, &["tsc-ladrc", "tsc"]),
            "{name}: its command tunes another plant than the case"
        );
        // And the scenario is still the one tuned: a change to it since
        // (or to what a scenario holds) shows against the file's stamp;
        // tune the case again (docs/studies.md says how).
        let stamp = text
            .lines()
            .find_map(|l| l.strip_prefix("# Scenario fingerprint: "))
            .unwrap_or_else(|| panic!("{name}: no `# Scenario fingerprint:` line"));
        assert_eq!(
            stamp,
            tune::fingerprint(&by_case, &["tsc-ladrc", "tsc"]),
            "{name}: tuned on another scenario than today's case: tune it again"
        );
        for c in ["[controller.tsc-ladrc]", "[controller.tsc]"] {
            assert!(text.contains(c), "{name}: no {c}");
        }
        // The gains merge as `run --gains` merges them.
        geared_tuned::scenario(case, &exp).unwrap();
    }
}

/// The cohort loop takes its pair from a factory (`PairSource`): a source
/// of its own is asked for a fresh controller per run, side by side, and
/// one that says it cannot run in parallel gets one thread, whatever
/// `jobs` says; the registry's source gives what `run_trials` gives.
#[test]
fn the_cohort_loop_builds_its_pair_from_a_factory() {
    use exo_testbed::control::Controller;
    use exo_testbed::model::ExoModel;
    use exo_testbed::runtime::OperatorStop;
    use exo_testbed::scenario::Scenario;
    use exo_testbed::study::cohort;
    use exo_testbed::study::pair::{check_size, PairSource, Registered};
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;

    /// The registry's pid and zero, counting the builds and the threads
    /// they were asked for on.
    struct Counting {
        builds: [AtomicUsize; 2],
        threads: Mutex<std::collections::HashSet<std::thread::ThreadId>>,
    }
    impl PairSource for Counting {
        fn names(&self) -> [ControllerName; 2] {
            [ControllerName::PID, ControllerName::ZERO]
        }
        fn build(
            &self,
            side: usize,
            sc: &Scenario,
            model: &ExoModel,
        ) -> Result<Box<dyn Controller>, exo_testbed::Error> {
            self.builds[side].fetch_add(1, Ordering::SeqCst);
            self.threads
                .lock()
                .unwrap()
                .insert(std::thread::current().id());
            Ok(exo_testbed::setup::build_controller(
                &self.names()[side],
                sc,
                model,
            )?)
        }
        fn parallel(&self) -> bool {
            false
        }
    }
    let model = common::model();
    let mut sc = cohort::embedded_scenario().unwrap();
    sc.time.duration = Some(1.0);
    let trials = cohort::draw(&sc.cohort, 3, 2);
    let source = Counting {
        builds: [AtomicUsize::new(0), AtomicUsize::new(0)],
        threads: Mutex::new(Default::default()),
    };
    let (ours, not_run) =
        cohort::run_trials_until(&sc, &model, &trials, &source, 4, &OperatorStop::new()).unwrap();
    assert!(not_run.is_empty());
    assert_eq!(source.builds[0].load(Ordering::SeqCst), 6);
    assert_eq!(source.builds[1].load(Ordering::SeqCst), 6);
    assert_eq!(
        source.threads.lock().unwrap().len(),
        1,
        "not parallel: one thread"
    );
    let pair = [ControllerName::PID, ControllerName::ZERO];
    let registry = cohort::run_trials(&sc, &model, &trials, &pair, 2).unwrap();
    let figures = |r: &[cohort::TrialResult]| -> Vec<(Option<f64>, Option<f64>)> {
        r.iter().map(|t| (t.a.rmse_hip, t.b.rmse_knee)).collect()
    };
    assert_eq!(figures(&ours), figures(&registry));
    let (same, _) = cohort::run_trials_until(
        &sc,
        &model,
        &trials,
        &Registered(pair),
        2,
        &OperatorStop::new(),
    )
    .unwrap();
    assert_eq!(figures(&same), figures(&registry));
    // One set of bounds.
    assert!(check_size(1000, 100, ["s", "t"]).is_ok());
    for (s, t) in [(0, 5), (1001, 1), (6, 0), (6, 101), (1, 1)] {
        let e = check_size(s, t, ["--subjects", "--trials"]).unwrap_err();
        assert_eq!(e.exit_code(), 2, "{s} x {t}: {e}");
        assert!(
            e.to_string()
                .starts_with(&format!("--subjects {s}, --trials {t}: ")),
            "{e}"
        );
    }
}
